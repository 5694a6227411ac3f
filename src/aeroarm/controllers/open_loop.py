"""Open-loop controller: a scripted body wrench and joint torques, from the scenario or a CSV file.

No feedback. The script is a table of rows ``(t, f_x, f_y, f_z, M_x, M_y, M_z, tau_1..tau_n)``
held from each row's time until the next (zero-order hold); before the first row the first row
applies. A base wrench (``hover``: the static hover wrench of the plant; ``zero``) and base
torques (``gravity``: ``G(q_home)``; ``zero``) can be added under the script.

Written once for both engines: :meth:`OpenLoop.packed` gives the command's parameters as one float
array and :func:`open_loop_into` writes the command at ``t`` from it (jitable); :meth:`OpenLoop.update`
runs that function (compiled as :data:`OPEN_LOOP` when the kernels are on).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from .._jit import jitable, kernel
from ..errors import ConfigError
from ..layout import Layout
from ..references.base import Reference
from .base import Command, Measurement

#: The packed parameters of :func:`open_loop_into` (``n`` joints): parallel rotors (only ``f_z`` of
#: the force applies), the number of script rows, the base wrench [N, N m] and torques [N m]; then the
#: script's rows, ``rows x (7 + n)`` floats row-major (``t, f_x, f_y, f_z, M_x, M_y, M_z, tau_1..n``),
#: which a Layout cannot declare (its count of rows is a second run-time size).
OPEN_LOOP_PARAMS = Layout(name="open_loop_params", parallel="bool", rows="int", base_f=3, base_M=3, base_tau="n")
#: The command :func:`open_loop_into` writes.
OPEN_LOOP_OUT = Layout(name="open_loop_out", f_B=3, M_B=3, tau="n")
_PAR, _ROWS, _BF, _BM, _BT = (OPEN_LOOP_PARAMS.offset(k) for k in ("parallel", "rows", "base_f", "base_M", "base_tau"))
_HEAD = (OPEN_LOOP_PARAMS.size(0), OPEN_LOOP_PARAMS.size(1) - OPEN_LOOP_PARAMS.size(0))  # the script starts at c + a n
_OUT = (OPEN_LOOP_OUT.size(0), OPEN_LOOP_OUT.size(1) - OPEN_LOOP_OUT.size(0))
_OF, _OM, _OT = (OPEN_LOOP_OUT.offset(k) for k in ("f_B", "M_B", "tau"))
assert all(OPEN_LOOP_PARAMS.offset(k, 0) == OPEN_LOOP_PARAMS.offset(k, 4) for k in ("base_tau", "base_M"))
assert all(OPEN_LOOP_OUT.offset(k, 0) == OPEN_LOOP_OUT.offset(k, 4) for k in ("tau", "M_B"))


@jitable
def open_loop_into(Pa, n, t, out):
    """The scripted command at ``t`` [s] from the packed parameters ``Pa`` (:data:`OPEN_LOOP_PARAMS`
    and the script, :meth:`OpenLoop.packed`), ``n`` joints, into ``out`` (:data:`OPEN_LOOP_OUT`):
    ``f_B`` [N], ``M_B`` [N m], ``tau`` [N m]. The row in force is the last one whose time is at most
    ``t`` (zero-order hold; the first before it; the last for a NaN ``t``, as NumPy's searchsorted)."""
    rows = int(Pa[_ROWS])
    s0 = _HEAD[0] + _HEAD[1] * n
    width = 7 + n
    if rows < 0 or Pa.shape[0] != s0 + rows * width:
        raise ValueError("open_loop_into: the packed parameters do not fit n joints and their count of rows")
    if out.shape[0] != _OUT[0] + _OUT[1] * n:
        raise ValueError("open_loop_into: out is not the size of an open-loop command of n joints")
    for i in range(3):
        out[_OF + i] = Pa[_BF + i]
        out[_OM + i] = Pa[_BM + i]
    for i in range(n):
        out[_OT + i] = Pa[_BT + i]
    if rows > 0:
        if t != t:
            k = rows - 1
        else:  # k = searchsorted(times, t, side="right") - 1, at least 0
            lo, hi = 0, rows
            while lo < hi:
                mid = (lo + hi) // 2
                if Pa[s0 + mid * width] <= t:
                    lo = mid + 1
                else:
                    hi = mid
            k = max(lo - 1, 0)
        row = s0 + k * width
        for i in range(3):
            out[_OF + i] += Pa[row + 1 + i]
            out[_OM + i] += Pa[row + 4 + i]
        for i in range(n):
            out[_OT + i] += Pa[row + 7 + i]
    if Pa[_PAR] != 0.0:  # parallel rotors: only the thrust
        out[_OF] = 0.0
        out[_OF + 1] = 0.0


@kernel("vnfb")
def OPEN_LOOP(Pa, n, t, out):
    """:func:`open_loop_into` as a kernel (the class's compiled path, and the tests')."""
    open_loop_into(Pa, n, t, out)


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
        if self.base_wrench.shape != (6,):
            raise ConfigError("controller.open_loop.wrench", self.base_wrench.shape, "6 numbers (f_B, M_B)")
        if script is not None:
            script = np.asarray(script, dtype=float)
            if script.ndim != 2 or script.shape[1] != 7 + self.n or script.shape[0] == 0:
                raise ConfigError("controller.open_loop.script", script.shape,
                                  f"at least one row of {7 + self.n} numbers")
        self.script = script
        self.parallel = parallel_rotors
        self._Pa = None
        self._fn = None

    def packed(self) -> np.ndarray:
        """The parameters of :func:`open_loop_into`: :data:`OPEN_LOOP_PARAMS`, then the script's rows."""
        rows = 0 if self.script is None else self.script.shape[0]
        head = OPEN_LOOP_PARAMS.pack((bool(self.parallel), rows, self.base_wrench[:3], self.base_wrench[3:],
                                      self.base_tau), self.n)
        return head if self.script is None else np.concatenate([head, self.script.ravel()])

    def reset(self) -> None:
        pass

    def update(self, t: float, meas: Measurement, ref: Reference) -> Command:
        if self._fn is None:  # first call: pack once and pick the path (compiled when the kernels are on)
            self._Pa = self.packed()
            self._Pa.setflags(write=False)
            self._size = OPEN_LOOP_OUT.size(self.n)
            self._fn = OPEN_LOOP.get()
        out = np.empty(self._size)
        self._fn(self._Pa, self.n, float(t), out)
        return Command(out[_OF:_OF + 3], out[_OM:_OM + 3], out[_OT:_OT + self.n])

    def log_values(self) -> dict[str, np.ndarray]:
        return {}
