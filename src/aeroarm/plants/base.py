"""What a plant is: state, inputs, and the interface both plants share (spec Part 1 C.3)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass
class PlantState:
    """Snapshot of the UAV + arm state.

    p_W : (3,) UAV CoM position, inertial [m]
    R_WB : (3, 3) attitude, body to inertial
    v_W : (3,) UAV CoM velocity, inertial [m/s]
    w_B : (3,) angular velocity, body frame [rad/s]
    q, qd : (n,) joint positions [rad or m] and rates
    """

    p_W: np.ndarray
    R_WB: np.ndarray
    v_W: np.ndarray
    w_B: np.ndarray
    q: np.ndarray
    qd: np.ndarray


@dataclass
class PlantInput:
    """Everything that acts on the plant during one step (held constant over it).

    f_B : (3,) rotor force, body frame [N] (``f e3`` for parallel rotors)
    M_B : (3,) rotor moment about the UAV CoM, body frame [N m]
    tau : (n,) joint torques [N m]
    dist_p_W : (3,) force on the UAV CoM, inertial (Delta_p and any external force) [N]
    dist_o_B : (3,) moment on the UAV, body frame (Delta_o) [N m]
    dist_m : (n,) joint torque disturbance (Delta_m) [N m]
    F_ee_W, tau_ee_W : (3,) force and moment at the end-effector point, inertial [N, N m]

    A disturbance field left ``None`` is zero (and costs nothing in the step).
    """

    f_B: np.ndarray
    M_B: np.ndarray
    tau: np.ndarray
    dist_p_W: np.ndarray | None = None
    dist_o_B: np.ndarray | None = None
    dist_m: np.ndarray | None = None
    F_ee_W: np.ndarray | None = None
    tau_ee_W: np.ndarray | None = None


class Plant(Protocol):
    """Both plants: ``decoupled`` (the paper's) and ``coupled`` (floating-base ground truth)."""

    name: str
    n_joints: int

    def reset(self, state: PlantState) -> None: ...

    def step(self, dt: float, u: PlantInput) -> None: ...

    def state(self) -> PlantState: ...

    def ee(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """End-effector position, orientation and linear velocity, inertial."""
        ...
