"""Run folders read back for the analysis, and the time windows of the claims.

Everything is read from the run folders (``log.parquet``, the resolved ``scenario.yaml``), so the
report describes exactly what ran; the platforms come from the resolved scenario: ``platform``
(the controllers' nominal model) and ``plant_platform`` (the truth, scaled by ``uncertainty``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path

import numpy as np

from ..disturbances.schema import SinusoidSpec
from ..metrics import ee_error, lumped_force_eq, lumped_joint_torque_eq, lumped_moment_eq
from ..scenarios.build import build, load_platform, load_scenario, scaled_platform
from ..simulation.result import COMPLETED, SimResult
from .jobs import RunRecord

#: The scenarios' own length [s] (Table D ``helix.duration``; hover to 30 s).
NOMINAL_DURATION = 30.0


@dataclass(frozen=True)
class Windows:
    """Time windows of E.1 and E.3 [s]; scaled by ``duration / 30 s`` for shortened runs.

    settle : the ``t >= 5`` s variant of Tables 1-4 and items 7, 10, 13;
    hover : ``[6, 30]`` s of item 17; early, late : item 9's ``t < 3`` s and ``t > 5`` s.
    """

    settle: float = 5.0
    hover_start: float = 6.0
    hover_end: float = 30.0
    early: float = 3.0
    late: float = 5.0
    factor: float = 1.0

    @classmethod
    def for_duration(cls, duration: float | None) -> Windows:
        if duration is None or duration >= NOMINAL_DURATION:
            return cls()
        f = duration / NOMINAL_DURATION
        w = cls()
        return replace(w, settle=w.settle * f, hover_start=w.hover_start * f, hover_end=w.hover_end * f,
                       early=w.early * f, late=w.late * f, factor=f)


class RunData:
    """One finished run: its record, log, resolved scenario and platforms (loaded lazily)."""

    def __init__(self, record: RunRecord, result: SimResult | None = None):
        """``result``: the run's log when the caller has it in memory (the columns as
        ``log.parquet`` holds them); else it is read from the folder when first asked for."""
        self.record = record
        self.path = Path(record.path)
        self.name = record.job.name
        if result is not None:
            self.__dict__["result"] = result  # (the cached property's value)

    @cached_property
    def result(self) -> SimResult:
        return SimResult.load_parquet(self.path / "log.parquet")

    @cached_property
    def scenario_text(self) -> str:
        return (self.path / "scenario.yaml").read_text(encoding="utf-8")

    @cached_property
    def summary(self) -> dict:
        return json.loads((self.path / "summary.json").read_text(encoding="utf-8"))

    @cached_property
    def _scenario(self):
        return load_scenario(self.path / "scenario.yaml")  # (spec, folder)

    @cached_property
    def _loaded(self):
        spec, base = self._scenario
        platform = load_platform(spec, base)
        return spec, platform, scaled_platform(platform, spec.uncertainty)

    @cached_property
    def built(self):
        """The run rebuilt from its resolved scenario: the controllers (with their gains) and plant."""
        return build(*self._scenario)

    @property
    def spec(self):
        return self._loaded[0]

    @property
    def platform(self):
        """The controllers' nominal platform."""
        return self._loaded[1]

    @property
    def plant_platform(self):
        """The plant's platform (the nominal one scaled by ``uncertainty``)."""
        return self._loaded[2]

    @property
    def n_joints(self) -> int:
        return int(self.platform.n_joints)

    @property
    def completed(self) -> bool:
        return self.record.status == COMPLETED

    @property
    def t(self) -> np.ndarray:
        return np.asarray(self.result.columns["t"], dtype=float)

    def col(self, name: str) -> np.ndarray:
        return np.asarray(self.result.columns[name], dtype=float)

    def cols(self, names) -> np.ndarray:
        return np.column_stack([self.col(n) for n in names])

    @cached_property
    def ee(self):
        """End-effector error (E.2) against the level task target, with the nominal arm model."""
        return ee_error(self.result, self.platform)

    @cached_property
    def lumped(self) -> dict[str, np.ndarray]:
        """The lumped disturbances in the controller's model (E.3 item 10), from plant data.

        ``p``: ``Delta_p^eq`` (N, 3) [N] inertial, with the nominal UAV mass; ``o``:
        ``Delta_o^eq`` (N, 3) [N m] body, nominal inertia; ``m``: ``Delta_m^eq`` (N, n) [N m],
        nominal arm with gravity from the UAV attitude (as the arm controllers use it).
        """
        p = self.platform
        out = {"p": lumped_force_eq(self.result, float(p.uav.mass), g=p.g),
               "o": lumped_moment_eq(self.result, np.asarray(p.uav.J, dtype=float))}
        if p.n_joints:
            out["m"] = lumped_joint_torque_eq(self.result, p)
        return out

    def position_error_norm(self) -> np.ndarray:
        """``||P - P_d||`` per sample [m]."""
        return np.linalg.norm(self.cols(["p_x", "p_y", "p_z"]) - self.cols(["ref_p_x", "ref_p_y", "ref_p_z"]),
                              axis=1)

    def uav_force_sinusoid(self) -> tuple[np.ndarray, np.ndarray]:
        """``(amplitude [N] x scale, frequency [Hz])`` of the scenario's ``uav_force`` sinusoid(s).

        Several ``uav_force`` sinusoids must share their frequencies (their amplitudes add).
        """
        found = [d for d in self.spec.disturbances if isinstance(d, SinusoidSpec) and d.target == "uav_force"]
        if not found:
            raise ValueError(f"{self.name}: no uav_force sinusoid in the scenario (E.3 items 6, 7 need one)")
        amp = np.zeros(3)
        freq = None
        for d in found:
            A, f, _ = d.resolved()
            if freq is not None and not np.allclose(freq, f):
                raise ValueError(f"{self.name}: uav_force sinusoids at different frequencies {freq} and {f}")
            freq = np.asarray(f, float)
            amp += np.abs(np.asarray(A, float)) * d.scale
        return amp, freq


def require(*runs: RunData) -> None:
    """Raise ``ValueError`` naming the runs that did not complete (their claims cannot be evaluated)."""
    bad = [f"{r.name} ({r.record.status}: {r.record.message})" for r in runs if not r.completed]
    if bad:
        raise ValueError("run(s) ended early: " + "; ".join(bad))
