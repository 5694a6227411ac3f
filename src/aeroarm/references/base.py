"""References with their derivatives: position to snap, heading to its second derivative, joints
to their second derivative (spec Part 1 D.2, Part 2 D)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass
class Reference:
    """Desired values at one instant.

    p, v, a, j, s : (3,) UAV position [m] and its derivatives to snap, inertial
    psi, psi_d, psi_dd : heading [rad] and its rates
    rpy, rpy_d, rpy_dd : (3,) commanded attitude (ZYX Euler) and rates, for the fully actuated UAV;
        ``rpy[2]`` equals ``psi``
    q, qd, qdd : (n,) joint angles and their rates
    """

    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    j: np.ndarray
    s: np.ndarray
    psi: float
    psi_d: float
    psi_dd: float
    rpy: np.ndarray
    rpy_d: np.ndarray
    rpy_dd: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


class Trajectory(Protocol):
    """A reference as a function of time."""

    def __call__(self, t: float) -> Reference: ...
