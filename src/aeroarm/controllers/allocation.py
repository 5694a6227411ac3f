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
from scipy.optimize import lsq_linear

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
#: A bound's multiplier counts as negative below ``-MULTIPLIER_TOL max|A^T b|`` (active set).
MULTIPLIER_TOL = 1e-12


def bounded_lsq(A: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray, x0: np.ndarray,
                max_iter: int | None = None) -> np.ndarray | None:
    """``argmin ||A x - b||`` subject to ``lo <= x <= hi`` for ``A`` of full column rank (primal
    active set, Lawson & Hanson ch. 23; Haerkegaard's form for control allocation).

    ``x0`` is the starting point; it is clipped into the box, and the entries it puts on a bound
    start in the working set. Each iteration solves the least-squares problem of the free entries
    (LAPACK ``dgels``, QR) with the others held on their bounds: a feasible solution whose
    multipliers all have the right sign is the minimiser; otherwise the most negative multiplier
    frees its entry, or a blocking bound joins the working set. Returns ``None`` if the working
    set has not settled after ``max_iter`` iterations (default ``3 n + 3``).
    """
    n = A.shape[1]
    max_iter = 3 * n + 3 if max_iter is None else max_iter
    x = np.minimum(np.maximum(x0, lo), hi)
    lo_l, hi_l = lo.tolist(), hi.tolist()
    state = [(-1 if v <= l else (1 if v >= h else 0)) for v, l, h in zip(x.tolist(), lo_l, hi_l)]
    tol = MULTIPLIER_TOL * float(np.max(np.abs(A.T @ b)))
    for _ in range(max_iter):
        free = [i for i in range(n) if state[i] == 0]
        r = b - A @ x
        if free:
            _, sol, info = _dgels(A[:, free], r)
            if info != 0:
                return None
            p = sol[:len(free)].tolist()
        else:
            p = []
        xl = x.tolist()
        # The longest step along p that keeps the free entries in the box, and what blocks it.
        alpha, block = 1.0, None
        for i, pi in zip(free, p):
            target = xl[i] + pi
            if target > hi_l[i] and pi > 0.0:
                a = (hi_l[i] - xl[i]) / pi
                if a < alpha:
                    alpha, block = a, (i, 1)
            elif target < lo_l[i] and pi < 0.0:
                a = (lo_l[i] - xl[i]) / pi
                if a < alpha:
                    alpha, block = a, (i, -1)
        if block is not None:
            for i, pi in zip(free, p):
                xl[i] += alpha * pi
            i, side = block
            xl[i] = hi_l[i] if side > 0 else lo_l[i]
            state[i] = side
            x = np.minimum(np.maximum(np.array(xl), lo), hi)
            continue
        for i, pi in zip(free, p):
            xl[i] += pi
        x = np.array(xl)
        # Multipliers of the bounds held: g_i >= 0 at a lower bound, g_i <= 0 at an upper one.
        g = (A.T @ (A @ x - b)).tolist()
        worst, worst_m = None, -tol
        for i in range(n):
            if state[i]:
                m = g[i] if state[i] < 0 else -g[i]
                if m < worst_m:
                    worst, worst_m = i, m
        if worst is None:
            return x
        state[worst] = 0
    return None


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

    def __init__(self, uav: Multirotor, *, hover_thrusts: np.ndarray | None = None):
        self.uav = uav
        self.rows = uav.wrench_rows
        B = uav.B
        self.Br = B[self.rows]
        # Reference magnitude per axis: half the sum of |B_ki| T_max (a hover-authority scale).
        w_ref = 0.5 * np.abs(B) @ uav.T_max
        w_ref = np.where(w_ref > 1e-12, w_ref, 1.0)
        self.w_ref = w_ref
        prio = PRIORITY_FULL if uav.fully_actuated else PRIORITY_UNDER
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
        self._res_floor = (RESIDUAL_TOL * w_ref[self.rows]).tolist()
        self._lo = uav.T_min - 1e-12
        self._hi = uav.T_max + 1e-12
        self._lo_list, self._hi_list = self._lo.tolist(), self._hi.tolist()
        self._false6 = np.zeros(6, dtype=bool)
        self._false6.setflags(write=False)

    def solve(self, w_d: np.ndarray) -> Allocation:
        """Allocate a desired body wrench ``w_d`` (6,) ``[f_x, f_y, f_z, M_x, M_y, M_z]``."""
        uav = self.uav
        wr = w_d[self.rows]
        T = self._K @ wr + self._k0
        # Least-squares residual w_r - B_r T = (I - B_r B_r^+) w_r: the demand outside the range of B_r.
        res = wr - self.Br @ T
        off = [abs(r) > RESIDUAL_TOL * abs(w) and abs(r) > f
               for r, w, f in zip(res.tolist(), wr.tolist(), self._res_floor)]
        unallocatable = any(off)
        if all(lo <= x <= hi for x, lo, hi in zip(T.tolist(), self._lo_list, self._hi_list)):
            # Interior: the least-squares thrusts; what they leave is logged, flagged beyond rounding.
            unalloc = np.zeros(6)
            unalloc[self.rows] = res
            if not unallocatable:
                return Allocation(T, uav.B @ T, unalloc, False, self._false6)
            axis_sat = np.zeros(6, dtype=bool)
            axis_sat[self.rows] = off
            return Allocation(T, uav.B @ T, unalloc, True, axis_sat, True)
        b = np.concatenate([self.sqrtW * wr, self._b_reg])
        T = bounded_lsq(self._A, b, uav.T_min, uav.T_max, T)
        if T is None:  # the active set did not settle (degenerate multipliers): SciPy's BVLS
            T = lsq_linear(self._A, b, bounds=(uav.T_min, uav.T_max), method="bvls", tol=1e-12).x
        T = np.clip(T, uav.T_min, uav.T_max)
        applied = uav.B @ T
        unalloc = np.zeros(6)
        unalloc[self.rows] = wr - applied[self.rows]
        axis_sat = np.abs(unalloc) > SATURATION_FRACTION * self.w_ref
        return Allocation(T, applied, unalloc, bool(np.any(axis_sat)), axis_sat, unallocatable)
