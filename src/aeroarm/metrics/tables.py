"""The statistic of the paper's Tables 1-4 (spec Part 2 E.1): ideal vs disturbed run, per state.

For a state ``s`` logged on identical time grids in an *ideal* and a *disturbed* run,
``d_k = s_dist(t_k) - s_ideal(t_k)`` (angles wrapped to ``(-pi, pi]``), reported in cm for
positions and deg for angles::

    Mean = 1/N sum |d_k|                      (mean of the absolute difference)
    SD   = (1/N sum (d_k - mean(d))^2)^(1/2)  (population SD of the signed difference)
    RMS  = (1/N sum d_k^2)^(1/2)

A zero-mean sinusoidal difference gives ``SD / Mean = pi / (2 sqrt 2) = 1.11`` (E.1, "Why this
reading"). Everything here is a pure function of :class:`~aeroarm.simulation.result.SimResult`
objects (or of plain arrays); nothing is plotted or written.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..geometry import wrap_angle

#: Metres to centimetres, radians to degrees: the units of Tables 1-4.
CM_PER_M = 100.0
DEG_PER_RAD = 180.0 / math.pi

#: Absolute tolerance on two runs' time stamps to count as the same grid [s].
TIME_GRID_ATOL = 1e-9

#: Samples with ``t >= t_min - TIME_WINDOW_EPS`` are inside a window starting at ``t_min`` [s]
#: (logged times are ``k * dt`` in floating point).
TIME_WINDOW_EPS = 1e-9

#: State names of Tables 1-4 -> log columns (README, "Log columns") and their kind.
STATE_COLUMNS: dict[str, str] = {
    "x": "p_x", "y": "p_y", "z": "p_z",
    "roll": "roll", "pitch": "pitch", "yaw": "yaw",
    "phi": "roll", "theta": "pitch", "psi": "yaw",
}
UAV_STATES = ("x", "y", "z", "roll", "pitch", "yaw")
LENGTH, ANGLE = "length", "angle"
UNITS = {LENGTH: "cm", ANGLE: "deg"}
_SCALE = {LENGTH: CM_PER_M, ANGLE: DEG_PER_RAD}
_JOINT = re.compile(r"^q_?(\d+)$")
_ANGLE_COLUMNS = {"roll", "pitch", "yaw", "ref_psi", "ref_roll", "ref_pitch", "ref_yaw"}


def joint_states(n: int) -> tuple[str, ...]:
    """``("q1", ..., "qn")``: the state names of Tables 3-4 for an ``n``-joint arm."""
    return tuple(f"q{i + 1}" for i in range(n))


def state_column(state: str) -> str:
    """Log column of a state name: ``x -> p_x``, ``roll``/``phi -> roll``, ``q1``/``q_1 -> q_1``.

    A name that is already a log column of a position, angle or joint (``p_x``, ``ee_y``) is
    returned unchanged.
    """
    if state in STATE_COLUMNS:
        return STATE_COLUMNS[state]
    m = _JOINT.match(state)
    if m:
        return f"q_{int(m.group(1))}"
    if re.match(r"^(p|ee|ref_p)_[xyz]$", state) or state in _ANGLE_COLUMNS or re.match(r"^ref_q_\d+$", state):
        return state
    raise ValueError(
        f"unknown state {state!r}: expected one of x, y, z, roll, pitch, yaw (phi, theta, psi), q1..qn, "
        "or a log column such as p_x, roll, q_1"
    )


def state_kind(state: str) -> str:
    """``"length"`` (reported in cm) or ``"angle"`` (deg) for a state name.

    Joints are taken as revolute; pass ``kinds={"q3": "length"}`` to :func:`paper_table` for a
    prismatic joint.
    """
    col = state_column(state)
    if col.startswith(("p_", "ee_", "ref_p_")):
        return LENGTH
    return ANGLE


@dataclass(frozen=True)
class DiffStats:
    """E.1 statistics of one difference series, in ``unit``.

    mean : mean of ``|d|``; sd : population SD of the signed ``d``; rms : RMS of ``d``;
    n : number of samples; mean_signed : mean of ``d``; max_abs : largest ``|d|``.
    """

    state: str
    column: str
    unit: str
    mean: float
    sd: float
    rms: float
    n: int
    mean_signed: float
    max_abs: float

    @property
    def sd_over_mean(self) -> float:
        """``SD / Mean`` (NaN when Mean is 0): 1.11 for a zero-mean sinusoid (E.1, E.3 item 13)."""
        return sd_over_mean(self.mean, self.sd)

    def as_row(self) -> dict:
        return {"state": self.state, "column": self.column, "unit": self.unit, "Mean": self.mean,
                "SD": self.sd, "RMS": self.rms, "N": self.n, "SD/Mean": self.sd_over_mean}


@dataclass(frozen=True)
class PaperTable:
    """Tables 1-4 analogue: one :class:`DiffStats` per state, over samples with ``t >= t_min``."""

    rows: tuple[DiffStats, ...]
    t_min: float

    def __getitem__(self, state: str) -> DiffStats:
        for r in self.rows:
            if r.state == state:
                return r
        col = state_column(state)
        for r in self.rows:
            if r.column == col:
                return r
        raise KeyError(f"no state {state!r} in the table (states: {[r.state for r in self.rows]})")

    def __iter__(self):
        return iter(self.rows)

    def __len__(self) -> int:
        return len(self.rows)

    @property
    def states(self) -> tuple[str, ...]:
        return tuple(r.state for r in self.rows)

    def as_rows(self) -> list[dict]:
        """One dict per state (``state, column, unit, Mean, SD, RMS, N, SD/Mean``), for tables."""
        return [r.as_row() for r in self.rows]


def sd_over_mean(mean: float, sd: float) -> float:
    """The sanity ratio ``SD / Mean`` of E.3 item 13 (NaN when ``mean == 0``)."""
    return float(sd / mean) if mean != 0 else float("nan")


def difference_stats(d: np.ndarray, *, scale: float = 1.0, state: str = "", column: str = "",
                     unit: str = "") -> DiffStats:
    """E.1 statistics of a difference series ``d`` (1-D), after multiplying by ``scale``.

    Raises ``ValueError`` on an empty series or a non-finite entry.
    """
    d = np.asarray(d, dtype=float).ravel() * scale
    if d.size == 0:
        raise ValueError(f"difference of {state or 'a state'}: no samples (expected at least one)")
    if not np.all(np.isfinite(d)):
        k = int(np.flatnonzero(~np.isfinite(d))[0])
        raise ValueError(f"difference of {state or 'a state'}: non-finite value at sample {k}")
    absd = np.abs(d)
    return DiffStats(state=state, column=column, unit=unit, mean=float(np.mean(absd)), sd=float(np.std(d)),
                     rms=float(np.sqrt(np.mean(d * d))), n=int(d.size), mean_signed=float(np.mean(d)),
                     max_abs=float(np.max(absd)))


def check_same_grid(t_a: np.ndarray, t_b: np.ndarray, *,
                    names: tuple[str, str] = ("ideal", "disturbed")) -> None:
    """Raise ``ValueError`` unless two runs were logged at the same times (to ``TIME_GRID_ATOL``)."""
    t_a = np.asarray(t_a, dtype=float)
    t_b = np.asarray(t_b, dtype=float)
    if t_a.shape != t_b.shape:
        end_a = f"{t_a[-1]:g}" if t_a.size else "-"
        end_b = f"{t_b[-1]:g}" if t_b.size else "-"
        raise ValueError(
            f"time grids differ: {names[0]} has {t_a.size} samples (to t = {end_a} s), {names[1]} has "
            f"{t_b.size} (to t = {end_b} s); expected identical grids (same sim.duration, sim.log_rate, "
            "and both runs completed)"
        )
    bad = np.flatnonzero(np.abs(t_a - t_b) > TIME_GRID_ATOL)
    if bad.size:
        k = int(bad[0])
        raise ValueError(
            f"time grids differ at sample {k}: {names[0]} t = {t_a[k]!r} s, {names[1]} t = {t_b[k]!r} s; "
            "expected identical grids (same sim.dt and sim.log_rate)"
        )


def window_mask(t: np.ndarray, t_min: float | None = None, t_max: float | None = None) -> np.ndarray:
    """Boolean mask of the samples with ``t_min <= t <= t_max`` (either bound optional) [s]."""
    t = np.asarray(t, dtype=float)
    m = np.ones(t.shape, dtype=bool)
    if t_min is not None:
        m &= t >= t_min - TIME_WINDOW_EPS
    if t_max is not None:
        m &= t <= t_max + TIME_WINDOW_EPS
    return m


def paper_table(ideal, disturbed, states: Sequence[str] = UAV_STATES, t_min: float = 0.0, *,
                t_max: float | None = None, kinds: Mapping[str, str] | None = None) -> PaperTable:
    """The statistic of Tables 1-4 (spec Part 2 E.1) for ``states`` of two runs.

    Parameters
    ----------
    ideal, disturbed : SimResult
        Runs with identical references, initial state and seeds, logged on the same time grid.
    states : sequence of str
        ``x y z`` (positions, reported in cm), ``roll pitch yaw`` (or ``phi theta psi``, deg),
        ``q1 .. qn`` (joints, deg); see :data:`STATE_COLUMNS` and :func:`state_column`.
    t_min, t_max : float
        Use samples with ``t_min <= t <= t_max`` [s] (E.1 also reports ``t >= 5`` s).
    kinds : mapping, optional
        Override ``"length"``/``"angle"`` for a state (a prismatic joint: ``{"q3": "length"}``).

    Returns
    -------
    PaperTable
        Mean of ``|d|``, population SD of ``d``, RMS and N per state, with ``d = disturbed - ideal``
        and angle differences wrapped to ``(-pi, pi]`` before scaling.

    Raises
    ------
    ValueError
        If the time grids differ, a state is unknown or missing from a log, or the window is empty.
    """
    t = np.asarray(ideal.columns["t"], dtype=float)
    check_same_grid(t, disturbed.columns["t"])
    mask = window_mask(t, t_min, t_max)
    if not np.any(mask):
        end = t[-1] if t.size else 0.0
        raise ValueError(f"no samples with {t_min} <= t <= {t_max} s (the runs span 0 .. {end} s)")
    kinds = dict(kinds or {})
    rows = []
    for s in states:
        col = state_column(s)
        for name, r in (("ideal", ideal), ("disturbed", disturbed)):
            if col not in r.columns:
                raise ValueError(f"state {s!r}: column {col!r} is not in the {name} run's log")
        kind = kinds.get(s, state_kind(s))
        if kind not in _SCALE:
            raise ValueError(f"kinds[{s!r}] = {kind!r}: expected 'length' or 'angle'")
        d = np.asarray(disturbed.columns[col], float) - np.asarray(ideal.columns[col], float)
        if kind == ANGLE:
            d = np.asarray(wrap_angle(d), dtype=float)
        rows.append(difference_stats(d[mask], scale=_SCALE[kind], state=s, column=col, unit=UNITS[kind]))
    return PaperTable(tuple(rows), float(t_min))


def tables_rows(tables: Mapping[str, PaperTable] | Iterable[tuple[str, PaperTable]]) -> list[dict]:
    """Several tables as one list of rows with a leading ``table`` column (for CSV/Markdown)."""
    items = tables.items() if isinstance(tables, Mapping) else tables
    return [{"table": name, **row} for name, tab in items for row in tab.as_rows()]
