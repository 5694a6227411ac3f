"""The decoupled plant (the paper's simulation, spec Part 1 C.3).

The UAV rigid body (C.1) and the fixed-base arm (C.2) are integrated separately; all coupling
lives in the disturbance terms Delta_p, Delta_o, Delta_m. The arm's base does not accelerate.
Its gravity follows the UAV attitude by default (``arm_gravity="attitude"``: the arm feels
``g`` in the body frame, ``G(q, R)``), so that a controller with the attitude-dependent ``G`` of
spec Part 2 B has the plant's own model; ``arm_gravity="level"`` keeps a level base (``R = I``)
and the tilt's gravity change then acts as a disturbance. (Spec Part 2 B says that on the
decoupled plant the two forms "coincide"; they do only with the first choice, see the tests.)
End-effector forces reach the arm as ``Delta_m += J_p^T R^T F_ee`` (spec Part 1 F); with
``reaction=True`` the UAV also feels them.
The end-effector pose is still composed from both states, ``p_ee = p + R p_ee^B(q)``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..geometry import R_to_quat, quat_to_R
from ..models.platform import Platform
from .base import PlantInput, PlantState
from .integrators import INTEGRATORS


class DecoupledPlant:
    """UAV on SE(3) plus a fixed-base arm, coupled only through the disturbances."""

    name = "decoupled"

    def __init__(self, platform: Platform, *, integrator: str = "rk4", reaction: bool = False,
                 arm_gravity: str = "attitude"):
        if arm_gravity not in ("attitude", "level"):
            raise ValueError(f"arm_gravity: got {arm_gravity!r}, expected 'attitude' or 'level'")
        self.platform = platform
        self.reaction = bool(reaction)
        self.arm_gravity = arm_gravity
        self._g = float(platform.g)
        uav = platform.uav
        m = pin.Model()
        m.name = "uav"
        root = m.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "uav_root")
        m.appendBodyToJoint(root, pin.Inertia(uav.mass, np.zeros(3), uav.J), pin.SE3.Identity())
        m.gravity = pin.Motion(np.array([0.0, 0.0, -platform.g]), np.zeros(3))
        self.uav_model = m
        self.uav_data = m.createData()
        self.arm = platform.arm
        self.n_joints = 0 if self.arm is None else self.arm.n
        if self.arm is not None:
            self.arm_model = self.arm.model.copy()
            self.arm_model.gravity = pin.Motion(np.array([0.0, 0.0, -platform.g]), np.zeros(3))
            self.arm_data = self.arm_model.createData()
        self._step = INTEGRATORS[integrator]
        self.qu = pin.neutral(m)
        self._R = quat_to_R(self.qu[3:7])  # R_WB of qu, updated with it (read several times a step)
        self.vu = np.zeros(6)
        self.qa = np.zeros(self.n_joints)
        self.va = np.zeros(self.n_joints)

    def reset(self, s: PlantState) -> None:
        R = s.R_WB
        self.qu = np.concatenate([s.p_W, R_to_quat(R)]).astype(float)
        self._R = quat_to_R(self.qu[3:7])
        self.vu = np.concatenate([R.T @ s.v_W, s.w_B]).astype(float)
        self.qa = np.array(s.q, dtype=float)
        self.va = np.array(s.qd, dtype=float)

    def state(self) -> PlantState:
        R = self._R
        return PlantState(self.qu[:3].copy(), R.copy(), R @ self.vu[:3], self.vu[3:6].copy(), self.qa.copy(),
                          self.va.copy())

    def _forces(self, u: PlantInput) -> tuple[np.ndarray, np.ndarray]:
        R = self._R
        F_W = u.dist_p_W if u.dist_p_W is not None else np.zeros(3)
        M_B = u.M_B if u.dist_o_B is None else u.M_B + u.dist_o_B
        Qa = None
        F_ee = u.F_ee_W if u.F_ee_W is not None else np.zeros(3)
        T_ee = u.tau_ee_W if u.tau_ee_W is not None else np.zeros(3)
        if self.n_joints:
            Qa = u.tau if u.dist_m is None else u.tau + u.dist_m
            if F_ee.any() or T_ee.any():
                J = pin.computeFrameJacobian(self.arm_model, self.arm_data, self.qa, self.arm.ee_frame,
                                             pin.LOCAL_WORLD_ALIGNED)
                F_B = R.T @ F_ee
                T_B = R.T @ T_ee
                Qa = Qa + J[:3].T @ F_B + J[3:].T @ T_B
                if self.reaction:
                    p_ee_B = self.arm_data.oMf[self.arm.ee_frame].translation
                    F_W = F_W + F_ee
                    M_B = M_B + np.cross(p_ee_B, F_B) + T_B
        Qu = np.concatenate([u.f_B + R.T @ F_W, M_B])
        return Qu, Qa

    def step(self, dt: float, u: PlantInput) -> None:
        if self.n_joints and self.arm_gravity == "attitude":
            # Gravity in the arm base (body) frame, R^T (-g e3), held over the step.
            self.arm_model.gravity = pin.Motion(-self._g * self._R[2], np.zeros(3))
        Qu, Qa = self._forces(u)
        self.qu, self.vu = self._step(self.uav_model, self.uav_data, self.qu, self.vu, Qu, dt, True)
        self._R = quat_to_R(self.qu[3:7])
        if self.n_joints:
            self.qa, self.va = self._step(self.arm_model, self.arm_data, self.qa, self.va, Qa, dt, False)

    def ee(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        R = self._R
        p_W = self.qu[:3]
        v_W = R @ self.vu[:3]
        w_B = self.vu[3:6]
        p_ee, R_ee, v_ee, _ = self.arm.ee_world(p_W, R, v_W, w_B, self.qa, self.va)
        return p_ee, R_ee, v_ee
