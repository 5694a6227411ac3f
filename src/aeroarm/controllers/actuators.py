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

from ..models.platform import Platform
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


class Actuators:
    """Turns a :class:`Command` into the wrench and torques the plant receives."""

    def __init__(self, platform: Platform, mode: str = "rotors", *, compiled: bool = False):
        if mode not in ("rotors", "ideal_wrench"):
            raise ValueError(f"actuator_model: got {mode!r}, expected 'rotors' or 'ideal_wrench'")
        self.mode = mode
        self.uav = platform.uav
        self.allocator = platform.allocator(compiled=compiled) if mode == "rotors" else None
        n = platform.n_joints
        self.tau_max = platform.arm.tau_max if platform.arm is not None else np.zeros(0)
        self._nan_thrusts = np.full(self.uav.n_rotors, np.nan)
        self.f_max = float(np.sum(self.uav.T_max * np.maximum(self.uav.axes[:, 2], 0.0)))
        self._zero6 = np.zeros(6, dtype=bool)
        self.n = n
        self._tau_max_list = self.tau_max.tolist()
        self._no_joint_sat = np.zeros(n, dtype=bool)
        self._no_joint_sat.setflags(write=False)

    def apply(self, cmd: Command) -> Applied:
        # Most periods clip no joint: that case is decided on floats and shares one all-False array.
        if any(abs(x) > m for x, m in zip(cmd.tau.tolist(), self._tau_max_list)):
            joint_sat = np.abs(cmd.tau) > self.tau_max
            tau = np.minimum(np.maximum(cmd.tau, -self.tau_max), self.tau_max)
        else:
            joint_sat, tau = self._no_joint_sat, cmd.tau
        if self.mode == "rotors":
            sol = self.allocator.solve(np.concatenate([cmd.f_B, cmd.M_B]))
            w = sol.applied
            unalloc, sat, axis_sat = sol.unallocated, sol.saturated, sol.axis_saturated
            if not self.uav.fully_actuated and (cmd.f_B[0] != 0.0 or cmd.f_B[1] != 0.0):
                # A lateral force is not among the commanded rows of an under-actuated layout: log it.
                unalloc, axis_sat = unalloc.copy(), axis_sat.copy()
                unalloc[:2] = cmd.f_B[:2] - w[:2]
                axis_sat[:2] = cmd.f_B[:2] != 0.0
                sat = True
            return Applied(w[:3], w[3:], tau, sol.thrusts, unalloc, sat, axis_sat, joint_sat)
        f = cmd.f_B.copy()
        unalloc = np.zeros(6)
        axis_sat = self._zero6.copy()
        if not self.uav.fully_actuated and (f[0] != 0.0 or f[1] != 0.0):
            unalloc[:2] = f[:2]  # no lateral body force without tilted rotors: what is dropped is logged
            axis_sat[:2] = f[:2] != 0.0
            f[:2] = 0.0
        fz = min(max(f[2], 0.0), self.f_max)
        if fz != f[2]:
            unalloc[2] = f[2] - fz
            axis_sat[2] = True
            f[2] = fz
        return Applied(f, cmd.M_B.copy(), tau, self._nan_thrusts, unalloc, bool(axis_sat.any()), axis_sat, joint_sat)
