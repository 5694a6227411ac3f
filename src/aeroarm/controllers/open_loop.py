"""Open-loop controller: a scripted body wrench and joint torques, from the scenario or a CSV file.

No feedback. The script is a table of rows ``(t, f_x, f_y, f_z, M_x, M_y, M_z, tau_1..tau_n)``
held from each row's time until the next (zero-order hold); before the first row the first row
applies. A base wrench (``hover``: the static hover wrench of the plant; ``zero``) and base
torques (``gravity``: ``G(q_home)``; ``zero``) can be added under the script.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..references.base import Reference
from .base import Command, Measurement


def read_script_csv(path: str | Path, n_joints: int) -> np.ndarray:
    """Read a CSV script; header ``t,f_x,f_y,f_z,M_x,M_y,M_z,tau_1..tau_n`` (units s, N, N m)."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError("controller.open_loop.csv", str(p), "an existing CSV file")
    expected = ["t", "f_x", "f_y", "f_z", "M_x", "M_y", "M_z"] + [f"tau_{i + 1}" for i in range(n_joints)]
    try:
        with p.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except (UnicodeDecodeError, csv.Error) as exc:  # a binary file, or NUL bytes in a line
        raise ConfigError(f"{p.name}", type(exc).__name__, "a UTF-8 text CSV file") from None
    if not rows:
        raise ConfigError(f"{p.name}", "an empty file", f"a header row {','.join(expected)}")
    header = [h.strip() for h in rows[0]]
    if header != expected:
        raise ConfigError(f"{p.name}: header", ",".join(header), ",".join(expected))
    out = []
    for k, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(expected):
            raise ConfigError(f"{p.name}: line {k}", f"{len(row)} values", f"{len(expected)} values")
        try:
            vals = [float(c) for c in row]
        except ValueError:
            raise ConfigError(f"{p.name}: line {k}", ",".join(row), "numbers") from None
        if not all(math.isfinite(v) for v in vals):
            raise ConfigError(f"{p.name}: line {k}", ",".join(row), "finite numbers")
        out.append(vals)
    if not out:
        raise ConfigError(f"{p.name}", "no data rows", "at least one row after the header")
    arr = np.array(out)
    if np.any(np.diff(arr[:, 0]) <= 0):
        raise ConfigError(f"{p.name}: column t", arr[:, 0].tolist()[:6], "strictly increasing times")
    return arr


class OpenLoop:
    """Scripted command (no feedback)."""

    name = "open_loop"

    def __init__(self, *, base_wrench: np.ndarray, base_tau: np.ndarray, script: np.ndarray | None = None,
                 parallel_rotors: bool = False):
        self.base_wrench = np.asarray(base_wrench, dtype=float)
        self.base_tau = np.asarray(base_tau, dtype=float)
        self.n = self.base_tau.size
        if script is not None:
            script = np.asarray(script, dtype=float)
            if script.ndim != 2 or script.shape[1] != 7 + self.n:
                raise ConfigError("controller.open_loop.script", script.shape, f"rows of {7 + self.n} numbers")
        self.script = script
        self.parallel = parallel_rotors

    def reset(self) -> None:
        pass

    def update(self, t: float, meas: Measurement, ref: Reference) -> Command:
        w = self.base_wrench.copy()
        tau = self.base_tau.copy()
        if self.script is not None:
            k = int(np.searchsorted(self.script[:, 0], t, side="right")) - 1
            row = self.script[max(k, 0)]
            w += row[1:7]
            tau += row[7:]
        f = w[:3]
        if self.parallel:
            f = np.array([0.0, 0.0, f[2]])
        return Command(f, w[3:6], tau)

    def log_values(self) -> dict[str, np.ndarray]:
        return {}
