"""Actuator models between a command and the plant (spec Part 2 C).

``ideal_wrench`` (the paper's mode): the body wrench is applied as commanded; only the total
thrust is bounded by the rotors' limits, and an under-actuated UAV produces no lateral body force
(a commanded one is dropped and logged as unallocated). ``rotors``: the wrench is allocated to rotor thrusts
within their limits (:mod:`~aeroarm.controllers.allocation`) and the plant receives ``B T``.
Joint torques are clipped to ``+-tau_max`` in both modes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _jit
from .._jit import jitable, kernel
from ..models.platform import Platform
from .allocation import allocate_into
from .base import Command


@dataclass
class Applied:
    """What reaches the plant over one control period."""

    f_B: np.ndarray
    M_B: np.ndarray
    tau: np.ndarray
    thrusts: np.ndarray
    unallocated: np.ndarray
    saturated: bool
    axis_saturated: np.ndarray
    joint_saturated: np.ndarray


@jitable
def lateral_unallocated(fully_actuated, f, applied, unalloc, axis_sat, saturated):
    """An under-actuated layout makes no lateral body force: a commanded one is logged as unallocated
    (``f[:2] - applied[:2]``) and its axes flagged. Returns the saturation flag."""
    if not fully_actuated and (f[0] != 0.0 or f[1] != 0.0):
        for k in range(2):
            unalloc[k] = f[k] - applied[k]
            axis_sat[k] = f[k] != 0.0
        return True
    return saturated


@jitable
def actuate_into(rotors, fully_actuated, f_max, tau_max, B, Br, rows, K, k0, A, sqrtW, b_reg, T_min, T_max, lo, hi,
                 res_floor, w_ref, f, M, tau, app_f, app_M, app_tau, T, unalloc, axis_sat, joint_sat):
    """One command ``(f, M, tau)`` through the actuators into ``app_f, app_M, app_tau``, the thrusts ``T``
    (NaN in ``ideal_wrench`` mode), the unallocated wrench and the saturation flags (the module
    docstring). ``rotors``: allocate (:func:`~aeroarm.controllers.allocation.allocate_into`, its arrays
    as :class:`~aeroarm.controllers.allocation.Allocator` holds them); else the ideal wrench. Returns
    ``(saturated, settled)``; ``settled`` False: the allocation's active set did not settle, nothing is
    written but the joints, and the caller solves with :meth:`Allocator.solve`."""
    for i in range(tau.shape[0]):  # joint torques clipped to +-tau_max, both modes
        x = tau[i]
        joint_sat[i] = abs(x) > tau_max[i]
        app_tau[i] = min(max(x, -tau_max[i]), tau_max[i]) if joint_sat[i] else x
    if rotors:
        w_d = (f[0], f[1], f[2], M[0], M[1], M[2])
        sat, _, settled = allocate_into(B, Br, rows, K, k0, A, sqrtW, b_reg, T_min, T_max, lo, hi, res_floor, w_ref,
                                        w_d, T, unalloc, axis_sat)
        if not settled:
            return False, False
        for k in range(3):  # B T
            sf = 0.0
            sm = 0.0
            for i in range(T.shape[0]):
                sf += B[k, i] * T[i]
                sm += B[3 + k, i] * T[i]
            app_f[k] = sf
            app_M[k] = sm
        return lateral_unallocated(fully_actuated, f, app_f, unalloc, axis_sat, sat), True
    for k in range(6):
        unalloc[k] = 0.0
        axis_sat[k] = False
    for k in range(3):
        app_f[k] = f[k]
        app_M[k] = M[k]
    for i in range(T.shape[0]):
        T[i] = np.nan
    if not fully_actuated and (f[0] != 0.0 or f[1] != 0.0):
        for k in range(2):  # no lateral body force without tilted rotors: what is dropped is logged
            unalloc[k] = f[k]
            axis_sat[k] = f[k] != 0.0
            app_f[k] = 0.0
    fz = min(max(f[2], 0.0), f_max)
    if fz != f[2]:
        unalloc[2] = f[2] - fz
        axis_sat[2] = True
        app_f[2] = fz
    sat = False
    for k in range(6):
        sat = sat or axis_sat[k]
    return sat, True


@kernel("fffvmmimvmvvvvvvvvvvvbbbbbb")
def ACTUATE(rotors, fully_actuated, f_max, tau_max, B, Br, rows, K, k0, A, sqrtW, b_reg, T_min, T_max, lo, hi,
            res_floor, w_ref, f, M, tau, app_f, app_M, app_tau, T, unalloc, flags):
    """:func:`actuate_into`; ``flags``: the six axis flags, the n joint flags, then saturated and settled."""
    n = tau.shape[0]
    axis_sat = np.zeros(6, dtype=np.bool_)
    joint_sat = np.zeros(n, dtype=np.bool_)
    sat, settled = actuate_into(rotors != 0.0, fully_actuated != 0.0, f_max, tau_max, B, Br, rows, K, k0, A, sqrtW,
                                b_reg, T_min, T_max, lo, hi, res_floor, w_ref, f, M, tau, app_f, app_M, app_tau, T,
                                unalloc, axis_sat, joint_sat)
    for k in range(6):
        flags[k] = 1.0 if axis_sat[k] else 0.0
    for i in range(n):
        flags[6 + i] = 1.0 if joint_sat[i] else 0.0
    flags[6 + n] = 1.0 if sat else 0.0
    flags[7 + n] = 1.0 if settled else 0.0


class Actuators:
    """Turns a :class:`Command` into the wrench and torques the plant receives: :func:`actuate_into`,
    as Python or as the kernel :data:`ACTUATE` (``compiled``)."""

    def __init__(self, platform: Platform, mode: str = "rotors", *, compiled: bool = False,
                 priority: str = "yaw_last"):
        """``priority``: the allocator's priority order (``sim.allocation_priority``, fully actuated rotors)."""
        if mode not in ("rotors", "ideal_wrench"):
            raise ValueError(f"actuator_model: got {mode!r}, expected 'rotors' or 'ideal_wrench'")
        self.mode = mode
        self.uav = platform.uav
        self.compiled = bool(compiled) and _jit.ENABLED
        self.allocator = platform.allocator(compiled=compiled, priority=priority) if mode == "rotors" else None
        n = platform.n_joints
        self.tau_max = np.asarray(platform.arm.tau_max, dtype=float) if platform.arm is not None else np.zeros(0)
        self.f_max = float(np.sum(self.uav.T_max * np.maximum(self.uav.axes[:, 2], 0.0)))
        self.n = n
        m = self.uav.n_rotors
        if self.allocator is not None:
            self.alloc_args = self.allocator._args
        else:  # (not read in ideal_wrench mode; typed placeholders for the kernel)
            z1, z2 = np.zeros(1), np.zeros((1, 1))
            self.alloc_args = (np.zeros((6, m)), z2, np.zeros(1, dtype=np.int64), z2, z1, z2, z1, z1, z1, z1, z1, z1,
                               z1, np.ones(6))
        self._flags = np.zeros(8 + n)

    def apply(self, cmd: Command) -> Applied:
        n, m = self.n, self.uav.n_rotors
        f, M, tau = (np.asarray(x, dtype=float) for x in (cmd.f_B, cmd.M_B, cmd.tau))
        app_f, app_M, app_tau, T, unalloc = np.empty(3), np.empty(3), np.empty(n), np.empty(m), np.empty(6)
        rotors, fully = self.mode == "rotors", bool(self.uav.fully_actuated)
        if self.compiled:
            fl = self._flags
            ACTUATE.get()(float(rotors), float(fully), self.f_max, self.tau_max, *self.alloc_args, f, M, tau,
                          app_f, app_M, app_tau, T, unalloc, fl)
            axis_sat, joint_sat = fl[:6] != 0.0, fl[6:6 + n] != 0.0
            sat, settled = fl[6 + n] != 0.0, fl[7 + n] != 0.0
        else:
            axis_sat, joint_sat = np.zeros(6, dtype=bool), np.zeros(n, dtype=bool)
            sat, settled = actuate_into(rotors, fully, self.f_max, self.tau_max, *self.alloc_args, f, M, tau,
                                        app_f, app_M, app_tau, T, unalloc, axis_sat, joint_sat)
        if not settled:  # the allocator's own fallback (SciPy's BVLS), then the same lateral check
            sol = self.allocator.solve(np.concatenate([f, M]))
            T, unalloc, axis_sat = sol.thrusts, sol.unallocated.copy(), sol.axis_saturated.copy()
            app_f, app_M = sol.applied[:3].copy(), sol.applied[3:].copy()
            sat = lateral_unallocated(fully, f, sol.applied, unalloc, axis_sat, sol.saturated)
        return Applied(app_f, app_M, app_tau, T, unalloc, bool(sat), axis_sat, joint_sat)
