"""The coupled plant: UAV + arm as one floating-base tree (spec Part 1 C.3), the ground truth.

``M(xi) nu_dot + h(xi, nu) = Q_u + Q_d + J_ee^T w_ext`` with Pinocchio's free-flyer root at the UAV
CoM (FLU axes): ``q_pin = [p_W, quat_xyzw, q]``, ``v_pin = nu = [v_B, w_B, qd]``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .. import _jit
from ..geometry import quat_to_R, R_to_quat
from ..models.platform import Platform
from .base import PlantInput, PlantState
from .integrators import INTEGRATORS, FlatStepper


class CoupledPlant:
    """Floating-base multibody plant: the arm's weight, reaction and contact reach the UAV."""

    name = "coupled"

    def __init__(self, platform: Platform, *, integrator: str = "rk4", engine: str | None = None):
        self.platform = platform
        self.model, self.info = platform.coupled_model()
        self.data = self.model.createData()
        #: ``compiled``: each step is one kernel on the flat model; ``python``: RK4 around Pinocchio's ABA.
        self.engine = _jit.resolve_engine(engine)
        self._flat = FlatStepper(self.model, integrator, what="platform") if self.engine == "compiled" else None
        self._gravity = None if self._flat is None else self._flat.flat.gravity_rows()
        self.n_joints = self.model.nv - 6
        self.ee_frame = None if self.info is None else self.info.ee_frame
        self._step = INTEGRATORS[integrator]
        self.q = pin.neutral(self.model)
        self._R = quat_to_R(self.q[3:7])  # R_WB of q, updated with it (read several times a step)
        self.v = np.zeros(self.model.nv)
        self._Q = np.zeros(self.model.nv)

    # -- state ------------------------------------------------------------------------------------
    def reset(self, s: PlantState) -> None:
        R = s.R_WB
        self.q = np.concatenate([s.p_W, R_to_quat(R), s.q]).astype(float)
        self._R = quat_to_R(self.q[3:7])
        self.v = np.concatenate([R.T @ s.v_W, s.w_B, s.qd]).astype(float)

    def state(self) -> PlantState:
        q, v, R = self.q, self.v, self._R
        return PlantState(q[:3].copy(), R.copy(), R @ v[:3], v[3:6].copy(), q[7:].copy(), v[6:].copy())

    # -- dynamics ---------------------------------------------------------------------------------
    def generalized_force(self, u: PlantInput) -> np.ndarray:
        """``Q = [f_B + R^T Delta_p; M + Delta_o; tau + Delta_m] + J_ee^T [F_ee; tau_ee]`` at the current state."""
        Q = self._Q
        Q[:3] = u.f_B
        Q[3:6] = u.M_B
        if u.dist_p_W is not None:
            Q[:3] += self._R.T @ u.dist_p_W
        if u.dist_o_B is not None:
            Q[3:6] += u.dist_o_B
        if self.n_joints:
            Q[6:] = u.tau if u.dist_m is None else u.tau + u.dist_m
            if ((u.F_ee_W is not None and any(u.F_ee_W.tolist()))
                    or (u.tau_ee_W is not None and any(u.tau_ee_W.tolist()))):  # (nonzero or NaN)
                J = pin.computeFrameJacobian(self.model, self.data, self.q, self.ee_frame, pin.LOCAL_WORLD_ALIGNED)
                F = u.F_ee_W if u.F_ee_W is not None else np.zeros(3)
                T = u.tau_ee_W if u.tau_ee_W is not None else np.zeros(3)
                Q = Q + J.T @ np.concatenate([F, T])
        return Q.copy()

    def set_gravity(self, g_W) -> None:
        """The gravity vector [m/s^2], inertial (both engines; default ``(0, 0, -g)``)."""
        g_W = np.asarray(g_W, dtype=float).reshape(3)
        self.model.gravity = pin.Motion(g_W, np.zeros(3))
        if self._flat is not None:
            self._gravity = self._flat.flat.gravity_rows(g_W)

    def step(self, dt: float, u: PlantInput) -> None:
        Q = self.generalized_force(u)
        if self._flat is not None:
            self.q, self.v = self._flat.step(self.q, self.v, Q, dt, self._gravity)
        else:
            self.q, self.v = self._step(self.model, self.data, self.q, self.v, Q, dt, True)
        self._R = quat_to_R(self.q[3:7])

    def acceleration(self, u: PlantInput) -> np.ndarray:
        """``nu_dot`` at the current state (ABA)."""
        return pin.aba(self.model, self.data, self.q, self.v, self.generalized_force(u)).copy()

    def ee(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """End-effector position, orientation and linear velocity in the inertial frame."""
        pin.forwardKinematics(self.model, self.data, self.q, self.v)
        pin.updateFramePlacement(self.model, self.data, self.ee_frame)
        M = self.data.oMf[self.ee_frame]
        vel = pin.getFrameVelocity(self.model, self.data, self.ee_frame, pin.LOCAL_WORLD_ALIGNED)
        return M.translation.copy(), M.rotation.copy(), vel.linear.copy()

    def ee_point(self) -> tuple[np.ndarray, np.ndarray]:
        """End-effector position and linear velocity, inertial (:meth:`ee` without the orientation)."""
        pin.forwardKinematics(self.model, self.data, self.q, self.v)
        M = pin.updateFramePlacement(self.model, self.data, self.ee_frame)
        vel = pin.getFrameVelocity(self.model, self.data, self.ee_frame, pin.LOCAL_WORLD_ALIGNED)
        return M.translation.copy(), vel.linear.copy()

    # -- invariants (for tests and diagnostics) ---------------------------------------------------
    def momentum(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Total linear momentum [kg m/s], angular momentum about the system CoM [kg m^2/s], CoM [m]."""
        pin.computeCentroidalMomentum(self.model, self.data, self.q, self.v)
        hg = self.data.hg
        return hg.linear.copy(), hg.angular.copy(), self.data.com[0].copy()

    def energy(self) -> float:
        """Kinetic plus gravitational potential energy [J]."""
        ke = pin.computeKineticEnergy(self.model, self.data, self.q, self.v)
        pe = pin.computePotentialEnergy(self.model, self.data, self.q)
        return float(ke + pe)
