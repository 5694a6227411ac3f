"""Disturbances: seeded, time-keyed sources of wrench, ``wrench(t, ctx)`` (spec Part 1 F, Part 2 D).

Each disturbance adds its contribution into a :class:`DisturbanceWrench`. A random disturbance takes
its ``numpy.random.Generator`` in :meth:`Disturbance.reset` (from the scenario seed) and gives the
same answer when asked twice at the same ``t``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


@dataclass
class DisturbanceContext:
    """What a disturbance may read at time ``t``.

    p_W, v_W : UAV CoM position and velocity, inertial [m, m/s]
    R_WB : attitude (body to inertial)
    w_B : body rates [rad/s]
    q, qd : joint positions and rates
    p_ee_W, v_ee_W : end-effector point position and velocity, inertial [m, m/s]
    """

    t: float
    p_W: np.ndarray
    R_WB: np.ndarray
    v_W: np.ndarray
    w_B: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    p_ee_W: np.ndarray
    v_ee_W: np.ndarray


@dataclass
class DisturbanceWrench:
    """Accumulated disturbance for one step.

    force_W : (3,) Delta_p, on the UAV CoM, inertial [N]
    moment_B : (3,) Delta_o, body frame [N m]
    joint : (n,) Delta_m [N m]
    F_ee_W, tau_ee_W : (3,) wrench at the end-effector point, inertial [N, N m]
    """

    n_joints: int
    force_W: np.ndarray = field(default=None)
    moment_B: np.ndarray = field(default=None)
    joint: np.ndarray = field(default=None)
    F_ee_W: np.ndarray = field(default=None)
    tau_ee_W: np.ndarray = field(default=None)

    def __post_init__(self):  # (written out: this runs once per plant step)
        if self.force_W is None:
            self.force_W = np.zeros(3)
        if self.moment_B is None:
            self.moment_B = np.zeros(3)
        if self.joint is None:
            self.joint = np.zeros(self.n_joints)
        if self.F_ee_W is None:
            self.F_ee_W = np.zeros(3)
        if self.tau_ee_W is None:
            self.tau_ee_W = np.zeros(3)


class Disturbance(Protocol):
    """One source of disturbance."""

    name: str

    def reset(self, rng: np.random.Generator) -> None:
        """Restore the initial state; draw any random parameters from ``rng``."""
        ...

    def add_to(self, t: float, ctx: DisturbanceContext, out: DisturbanceWrench) -> None:
        """Add this disturbance's wrench at time ``t`` into ``out``."""
        ...


def total_wrench(disturbances, t: float, ctx: DisturbanceContext, n_joints: int) -> DisturbanceWrench:
    """Sum of every disturbance's wrench at ``t``."""
    out = DisturbanceWrench(n_joints)
    for d in disturbances:
        d.add_to(t, ctx, out)
    return out


class DisturbanceBase:
    """Shared behaviour: ``wrench(t, ctx)`` returns this disturbance's own wrench.

    ``needs_ee`` tells the loop to compute the end-effector position and velocity for the
    context (it costs a forward-kinematics pass per step).
    """

    needs_ee = False

    def wrench(self, t: float, ctx: DisturbanceContext) -> DisturbanceWrench:
        out = DisturbanceWrench(ctx.q.size)
        self.add_to(t, ctx, out)
        return out
