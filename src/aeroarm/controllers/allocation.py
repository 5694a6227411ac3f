"""Control allocation: body wrench -> rotor thrusts within limits (spec Part 2 C.3).

Solves the box-constrained weighted least squares

    T* = argmin_{T_min <= T <= T_max} ||W^(1/2) (B_r T - w_d)||^2 + eps ||T - T_hov||^2

with ``B_r`` the commanded rows of the allocation matrix (``[f_z, M]`` for under-actuated
layouts, all six for fully actuated ones). First the eps -> 0 limit is tried: the least-squares
thrusts nearest ``T_hov``, ``T = T_hov + B_r^+ (w_r - B_r T_hov)`` (``B^+ w_d`` for a feasible
demand, as spec C.3 asks); if they lie inside the box they are the answer. Otherwise the
box-constrained weighted problem above is solved (active set, SciPy's BVLS as the fallback).

Either way the part of the demand that the thrusts do not produce, ``w_r - B_r T``, is returned as
the unallocated wrench. Inside the box it is the least-squares residual ``(I - B_r B_r^+) w_r``:
zero up to rounding when ``B_r`` has full row rank, the part of the demand outside the range of
``B_r`` otherwise (a layout that cannot produce some axis: a 3-rotor ring, a quadrotor whose rotors
all spin the same way), which is flagged once it exceeds ``RESIDUAL_TOL`` of the demand.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dgels as _dgels
from scipy.optimize import linprog, lsq_linear

from .. import _jit
from .._jit import jitable, kernel, matvec
from ..models.multirotor import Multirotor

#: Tikhonov weight toward hover thrusts (spec C.3).
EPS_REG = 1e-6
#: An axis whose unallocated wrench exceeds this fraction of its reference is "saturated".
SATURATION_FRACTION = 1e-3
#: A least-squares residual above this fraction of ``max(|w_k|, w_ref_k)`` on an axis means the demand
#: lies outside the range of ``B_r`` ("unallocatable"); the residual of an exact solve is rounding,
#: about 1e-15 of that scale, so 1e-9 separates the two by six orders of magnitude either way.
RESIDUAL_TOL = 1e-9
#: Priorities (spec C.3): under-actuated (f, Mx, My, Mz); fully actuated (fx, fy, fz, Mx, My, Mz).
PRIORITY_UNDER = np.array([100.0, 100.0, 100.0, 1.0])
PRIORITY_FULL = np.array([10.0, 10.0, 100.0, 100.0, 100.0, 1.0])
#: The priority orders a fully actuated layout may use (``sim.allocation_priority``), as weights on
#: ``[fx, fy, fz, Mx, My, Mz]``: which axes the allocator gives up first when the demand lies outside
#: the thrust box. ``yaw_last``: spec C.3 (yaw first, then the lateral force; :data:`PRIORITY_FULL`);
#: ``attitude_first``: the lateral force goes first and the whole attitude, yaw included, is held (for a
#: controller that keeps its lateral demand feasible, ``lateral: tilt``); ``position_first``: the
#: attitude goes before the position (the user asks the allocator to give up attitude).
PRIORITIES_FULL = {
    "yaw_last": PRIORITY_FULL,
    "attitude_first": np.array([1.0, 1.0, 100.0, 100.0, 100.0, 100.0]),
    "position_first": np.array([100.0, 100.0, 100.0, 10.0, 10.0, 1.0]),
}
#: A bound's multiplier counts as negative below ``-MULTIPLIER_TOL max|A^T b|`` (active set).
MULTIPLIER_TOL = 1e-12


def lstsq_cols_into(A, cols, k, b, x, QR):
    """``x[:k] = argmin ||A[:, cols[:k]] x - b||`` for columns of full rank; ``QR`` (m + 2, max(m, n)) scratch. In
    Python LAPACK's ``dgels``; in a kernel a Householder QR of its own in ``QR`` (the columns' copy, then the
    reflectors below the diagonal and R above it, R's diagonal in row ``m``, ``Q^T b`` in row ``m + 1``),
    which makes no array: for the allocator's few columns a LAPACK call, with its copies, costs more than
    the solve. Rank-deficient columns raise ``numpy.linalg.LinAlgError``."""
    _, sol, info = _dgels(A[:, cols[:k]], b)
    if info != 0:
        raise np.linalg.LinAlgError(f"lstsq_cols_into: rank-deficient columns (dgels info {info})")
    x[:k] = sol[:k]


def _lstsq_cols_householder(A, cols, k, b, x, QR):
    """:func:`lstsq_cols_into` in a kernel: Householder QR (Golub and Van Loan, alg. 5.3.2) in ``QR``."""
    m = A.shape[0]
    d, y = QR[m, :k], QR[m + 1, :m]
    for j in range(k):
        for i in range(m):
            QR[i, j] = A[i, cols[j]]
    for i in range(m):
        y[i] = b[i]
    for j in range(k):
        nrm = 0.0
        for i in range(j, m):
            nrm += QR[i, j] * QR[i, j]
        nrm = np.sqrt(nrm)
        if not nrm > 0.0:
            raise np.linalg.LinAlgError("lstsq_cols_into: rank-deficient columns")
        alpha = -nrm if QR[j, j] >= 0.0 else nrm  # R_jj; v = x - alpha e_1 (no cancellation)
        QR[j, j] -= alpha
        vtv = 0.0
        for i in range(j, m):
            vtv += QR[i, j] * QR[i, j]
        d[j] = alpha
        for c in range(j + 1, k):  # (I - 2 v v^T / v^T v) on the columns right of j, then on b
            t = 0.0
            for i in range(j, m):
                t += QR[i, j] * QR[i, c]
            t = 2.0 * t / vtv
            for i in range(j, m):
                QR[i, c] -= t * QR[i, j]
        t = 0.0
        for i in range(j, m):
            t += QR[i, j] * y[i]
        t = 2.0 * t / vtv
        for i in range(j, m):
            y[i] -= t * QR[i, j]
    for j in range(k - 1, -1, -1):  # R x = (Q^T b)[:k]
        t = y[j]
        for c in range(j + 1, k):
            t -= QR[j, c] * x[c]
        x[j] = t / d[j]


if _jit.ENABLED:
    @_jit.overload(lstsq_cols_into)
    def _lstsq_cols_into_compiled(A, cols, k, b, x, QR):
        return _lstsq_cols_householder


@jitable
def bounded_lsq_into(A, b, lo, hi, x0, max_iter, x):
    """``x = argmin ||A x - b||`` subject to ``lo <= x <= hi`` for ``A`` of full column rank (primal
    active set, Lawson & Hanson ch. 23; Haerkegaard's form for control allocation); True when it
    settled.

    ``x0`` is the starting point (it may be ``x``'s memory); it is clipped into the box, and the entries it
    puts on a bound start in the working set. Each iteration solves the least-squares problem of the free
    entries (:func:`lstsq_cols_into`) with the others held on their bounds: a feasible solution whose
    multipliers all have the right sign is the minimiser; otherwise the most negative multiplier frees its
    entry, or a blocking bound joins the working set. False if the working set has not settled after
    ``max_iter`` iterations. It makes two arrays (its working set and its scratch), not one per iteration.
    """
    m, n = A.shape
    state = np.zeros(2 * n, dtype=np.int64)  # -1: held at its lower bound, 1: at its upper bound, 0: free
    free = state[n:]  # the free entries' indices
    wk = np.empty((m + 4, max(m, n)))  # the least squares' scratch (m + 2 rows), the step p, the residual r
    QR, p, r = wk[:m + 2], wk[m + 2, :n], wk[m + 3, :m]
    tol = 0.0  # MULTIPLIER_TOL max |A^T b|
    for i in range(n):
        x[i] = min(max(x0[i], lo[i]), hi[i])
        state[i] = -1 if x[i] <= lo[i] else (1 if x[i] >= hi[i] else 0)
        t = 0.0
        for j in range(m):
            t += A[j, i] * b[j]
        tol = max(tol, abs(t))
    tol *= MULTIPLIER_TOL
    for _ in range(max_iter):
        nf = 0
        for i in range(n):
            if state[i] == 0:
                free[nf] = i
                nf += 1
        for j in range(m):  # r = b - A x
            t = b[j]
            for i in range(n):
                t -= A[j, i] * x[i]
            r[j] = t
        if nf:
            lstsq_cols_into(A, free, nf, r, p, QR)
        # The longest step along p that keeps the free entries in the box, and what blocks it.
        alpha, block, side = 1.0, -1, 0
        for k in range(nf):
            i, pi = free[k], p[k]
            target = x[i] + pi
            if target > hi[i] and pi > 0.0:
                a = (hi[i] - x[i]) / pi
                if a < alpha:
                    alpha, block, side = a, i, 1
            elif target < lo[i] and pi < 0.0:
                a = (lo[i] - x[i]) / pi
                if a < alpha:
                    alpha, block, side = a, i, -1
        if block >= 0:
            for k in range(nf):
                x[free[k]] += alpha * p[k]
            x[block] = hi[block] if side > 0 else lo[block]
            state[block] = side
            for i in range(n):
                x[i] = min(max(x[i], lo[i]), hi[i])
            continue
        for k in range(nf):
            x[free[k]] += p[k]
        # Multipliers of the bounds held, g = A^T (A x - b): g_i >= 0 at a lower bound, g_i <= 0 at an upper one.
        for j in range(m):
            t = -b[j]
            for i in range(n):
                t += A[j, i] * x[i]
            r[j] = t
        worst, worst_m = -1, -tol
        for i in range(n):
            if state[i] != 0:
                g = 0.0
                for j in range(m):
                    g += A[j, i] * r[j]
                mult = g if state[i] < 0 else -g
                if mult < worst_m:
                    worst, worst_m = i, mult
        if worst < 0:
            return True
        state[worst] = 0
    return False


def lateral_authority(uav: Multirotor, w_hover: np.ndarray, n_directions: int = 72) -> np.ndarray:
    """The largest lateral body force [N] the rotors give in each of ``n_directions`` horizontal body
    directions ``beta_k = 2 pi k / n_directions`` (from the body x axis toward y) while they also produce
    ``w_hover``'s ``f_z`` and moment (6,) within their thrust limits: ``max s`` with
    ``B T = w_hover + s [cos beta_k, sin beta_k, 0, 0, 0, 0]``, ``T_min <= T <= T_max`` (a linear program
    per direction). 0 where no such thrusts exist (a layout whose rotors give no lateral force)."""
    n = uav.n_rotors
    B = np.asarray(uav.B, dtype=float)
    w_hover = np.asarray(w_hover, dtype=float)
    bounds = [(float(lo), float(hi)) for lo, hi in zip(uav.T_min, uav.T_max)] + [(0.0, None)]
    c = np.zeros(n + 1)
    c[-1] = -1.0  # maximise s
    out = np.zeros(n_directions)
    for k in range(n_directions):
        a = 2.0 * np.pi * k / n_directions
        d = np.array([np.cos(a), np.sin(a), 0.0, 0.0, 0.0, 0.0])
        res = linprog(c, A_eq=np.hstack([B, -d[:, None]]), b_eq=w_hover, bounds=bounds, method="highs")
        out[k] = float(res.x[-1]) if res.status == 0 else 0.0
    return out


def bounded_lsq(A: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray, x0: np.ndarray,
                max_iter: int | None = None) -> np.ndarray | None:
    """:func:`bounded_lsq_into` returning the minimiser, or ``None`` if it did not settle (default
    ``max_iter``: ``3 n + 3``)."""
    n = A.shape[1]
    x = np.empty(n)
    ok = bounded_lsq_into(A, b, lo, hi, np.asarray(x0, dtype=float), 3 * n + 3 if max_iter is None else max_iter, x)
    return x if ok else None


@jitable
def allocate_into(B, Br, rows, K, k0, A, sqrtW, b_reg, T_min, T_max, lo, hi, res_floor, w_ref, w_d,
                  T, unalloc, axis_sat):
    """One allocation of ``w_d`` (the module docstring) into ``T``, ``unalloc`` and ``axis_sat``;
    returns ``(saturated, unallocatable, settled)``. ``settled`` False: the active set did not settle
    (the caller solves with SciPy's BVLS instead)."""
    nr = rows.shape[0]
    n = k0.shape[0]
    for i in range(n):  # T0 = K w_r + k0 (into T: the interior answer, or the active set's start)
        s = 0.0
        for j in range(nr):
            s += K[i, j] * w_d[rows[j]]
        T[i] = s + k0[i]
    for k in range(6):
        unalloc[k] = 0.0
        axis_sat[k] = False
    # Least-squares residual w_r - B_r T0 = (I - B_r B_r^+) w_r: the demand outside the range of B_r.
    unallocatable = False
    for j in range(nr):
        s = 0.0
        for i in range(n):
            s += Br[j, i] * T[i]
        res = w_d[rows[j]] - s
        unalloc[rows[j]] = res
        if abs(res) > RESIDUAL_TOL * abs(w_d[rows[j]]) and abs(res) > res_floor[j]:
            axis_sat[rows[j]] = True
            unallocatable = True
    inside = True
    for i in range(n):
        if not (lo[i] <= T[i] <= hi[i]):
            inside = False
    if inside:  # interior: the least-squares thrusts; what they leave is logged, flagged beyond rounding
        return unallocatable, unallocatable, True
    b = np.empty(nr + b_reg.shape[0])
    for j in range(nr):
        b[j] = sqrtW[j] * w_d[rows[j]]
    for j in range(b_reg.shape[0]):
        b[nr + j] = b_reg[j]
    if not bounded_lsq_into(A, b, T_min, T_max, T, 3 * n + 3, T):  # (x0 = T0 read before T is written)
        return False, unallocatable, False
    for i in range(n):
        T[i] = min(max(T[i], T_min[i]), T_max[i])
    saturated = False
    for k in range(6):
        unalloc[k] = 0.0
    for j in range(nr):  # w_r - B_r T
        s = 0.0
        for i in range(n):
            s += B[rows[j], i] * T[i]
        unalloc[rows[j]] = w_d[rows[j]] - s
    for k in range(6):
        axis_sat[k] = abs(unalloc[k]) > SATURATION_FRACTION * w_ref[k]
        saturated = saturated or axis_sat[k]
    return saturated, unallocatable, True


@kernel("mmimvmvvvvvvvvvbbb")
def ALLOCATE(B, Br, rows, K, k0, A, sqrtW, b_reg, T_min, T_max, lo, hi, res_floor, w_ref, w_d, T, unalloc, flags):
    """:func:`allocate_into`; ``flags`` (9,): the six axis flags, then saturated, unallocatable, settled
    (1.0 or 0.0)."""
    axis_sat = np.zeros(6, dtype=np.bool_)
    sat, unab, settled = allocate_into(B, Br, rows, K, k0, A, sqrtW, b_reg, T_min, T_max, lo, hi, res_floor, w_ref,
                                       w_d, T, unalloc, axis_sat)
    for k in range(6):
        flags[k] = 1.0 if axis_sat[k] else 0.0
    flags[6] = 1.0 if sat else 0.0
    flags[7] = 1.0 if unab else 0.0
    flags[8] = 1.0 if settled else 0.0


@dataclass(frozen=True)
class Allocation:
    """Result of one allocation.

    thrusts : (n,) rotor thrusts [N]
    applied : (6,) body wrench ``B T`` actually produced [N, N m]
    unallocated : (6,) ``w_d - B T`` on the commanded rows (0 on the others), in both branches
    saturated : bool, True when the demand is not met on some axis (``axis_saturated``)
    axis_saturated : (6,) bool, per axis: ``|unallocated| > 1e-3 w_ref`` where a thrust limit is
        active; where none is, ``|unallocated| > RESIDUAL_TOL max(|w_d|, w_ref)`` (the demand is
        outside the range of ``B_r``: no thrusts within any limits produce it)
    unallocatable : bool, True when part of the demand lies outside the range of ``B_r``
        (least-squares residual above ``RESIDUAL_TOL``), whatever the thrust limits
    """

    thrusts: np.ndarray
    applied: np.ndarray
    unallocated: np.ndarray
    saturated: bool
    axis_saturated: np.ndarray
    unallocatable: bool = False


class Allocator:
    """Wrench to rotor thrusts for a :class:`Multirotor` (immutable after construction)."""

    def __init__(self, uav: Multirotor, *, hover_thrusts: np.ndarray | None = None, compiled: bool = False,
                 priority: str = "yaw_last"):
        """``priority``: the order of :data:`PRIORITIES_FULL` (fully actuated layouts; an under-actuated
        one always uses :data:`PRIORITY_UNDER`)."""
        if priority not in PRIORITIES_FULL:
            raise ValueError(f"allocation priority: got {priority!r}, expected one of {', '.join(PRIORITIES_FULL)}")
        self.uav = uav
        self.priority = priority
        #: True: :meth:`solve` runs :data:`ALLOCATE` (the compiled engine); False: the same source in Python.
        self.compiled = bool(compiled) and _jit.ENABLED
        self.rows = uav.wrench_rows
        B = uav.B
        self.Br = B[self.rows]
        # Reference magnitude per axis: half the sum of |B_ki| T_max (a hover-authority scale).
        w_ref = 0.5 * np.abs(B) @ uav.T_max
        w_ref = np.where(w_ref > 1e-12, w_ref, 1.0)
        self.w_ref = w_ref
        prio = PRIORITIES_FULL[priority] if uav.fully_actuated else PRIORITY_UNDER
        self.sqrtW = np.sqrt(prio / w_ref[self.rows] ** 2)
        n = uav.n_rotors
        if hover_thrusts is None:
            hover_thrusts = np.full(n, 0.5 * (uav.T_min + uav.T_max).mean())
        self.T_hov = np.clip(np.asarray(hover_thrusts, dtype=float), uav.T_min, uav.T_max)
        A = self.sqrtW[:, None] * self.Br
        self._A = np.vstack([A, np.sqrt(EPS_REG) * np.eye(n)])
        self._b_reg = np.sqrt(EPS_REG) * self.T_hov
        # Interior solution (eps -> 0): the thrusts closest to T_hov that meet the demand exactly,
        # T = T_hov + B_r^+ (w - B_r T_hov) = K w + k0; equals B^+ w when T_hov is in B's row space.
        self._K = np.linalg.pinv(self.Br)
        self._k0 = self.T_hov - self._K @ (self.Br @ self.T_hov)
        # Tolerance of the least-squares residual per commanded axis: RESIDUAL_TOL max(|w_k|, w_ref_k).
        self._res_floor = RESIDUAL_TOL * w_ref[self.rows]
        self._lo = uav.T_min - 1e-12
        self._hi = uav.T_max + 1e-12
        self._rows = np.asarray(self.rows, dtype=np.int64)
        self._false6 = np.zeros(6, dtype=bool)
        self._false6.setflags(write=False)
        self._args = (uav.B, self.Br, self._rows, self._K, self._k0, self._A, self.sqrtW, self._b_reg, uav.T_min,
                      uav.T_max, self._lo, self._hi, self._res_floor, self.w_ref)
        self._flags = np.zeros(9)

    def solve(self, w_d: np.ndarray) -> Allocation:
        """Allocate a desired body wrench ``w_d`` (6,) ``[f_x, f_y, f_z, M_x, M_y, M_z]``."""
        uav = self.uav
        w_d = np.asarray(w_d, dtype=float)
        T = np.empty(uav.n_rotors)
        unalloc = np.empty(6)
        if self.compiled:
            f = self._flags
            ALLOCATE.get()(*self._args, w_d, T, unalloc, f)
            axis_sat = f[:6] != 0.0
            sat, unallocatable, settled = f[6] != 0.0, f[7] != 0.0, f[8] != 0.0
        else:
            axis_sat = np.zeros(6, dtype=bool)
            sat, unallocatable, settled = allocate_into(*self._args, w_d, T, unalloc, axis_sat)
        if not settled:  # the active set did not settle (degenerate multipliers): SciPy's BVLS
            wr = w_d[self.rows]
            b = np.concatenate([self.sqrtW * wr, self._b_reg])
            T = np.clip(lsq_linear(self._A, b, bounds=(uav.T_min, uav.T_max), method="bvls", tol=1e-12).x,
                        uav.T_min, uav.T_max)
            applied = uav.B @ T
            unalloc = np.zeros(6)
            unalloc[self.rows] = wr - applied[self.rows]
            axis_sat = np.abs(unalloc) > SATURATION_FRACTION * self.w_ref
            return Allocation(T, applied, unalloc, bool(np.any(axis_sat)), axis_sat, bool(unallocatable))
        if not sat:
            axis_sat = self._false6
        return Allocation(T, matvec(uav.B, T), unalloc, bool(sat), axis_sat, bool(unallocatable))
