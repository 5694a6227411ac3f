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

from .. import _jit
from ..geometry import R_to_quat, quat_to_R
from ..models.platform import Platform
from .base import PlantInput, PlantState
from .integrators import INTEGRATORS, FlatStepper


class DecoupledPlant:
    """UAV on SE(3) plus a fixed-base arm, coupled only through the disturbances.

    Both are integrated in one Pinocchio model whose two subtrees do not touch: the UAV's free
    flyer and the arm fixed to the world (``pinocchio.appendModel`` at the universe). Its mass
    matrix is block diagonal, so one ABA per RK4 stage gives the two separate dynamics of C.1 and
    C.2 at the cost of one integrator instead of two (the tests compare it with the two models
    integrated apart). With ``arm_gravity="attitude"`` the arm's root placement is turned by
    ``R_WB`` (held over the step), so that the world's gravity reads ``R^T (-g e3)`` in the arm base.
    """

    name = "decoupled"

    def __init__(self, platform: Platform, *, integrator: str = "rk4", reaction: bool = False,
                 arm_gravity: str = "attitude", engine: str | None = None):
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
        self.arm = platform.arm
        self.n_joints = 0 if self.arm is None else self.arm.n
        self._arm_roots: list[tuple[int, pin.SE3]] = []
        if self.arm is not None:
            arm = self.arm.model.copy()
            for x in (m, arm):  # Pinocchio's default lower velocity limit (+max) fails appendModel's check
                x.lowerVelocityLimit = -x.upperVelocityLimit
            m = pin.appendModel(m, arm, 0, pin.SE3.Identity())
            self._arm_roots = [(j, pin.SE3(m.jointPlacements[j])) for j in range(2, m.njoints) if m.parents[j] == 0]
        m.gravity = pin.Motion(np.array([0.0, 0.0, -platform.g]), np.zeros(3))
        self.model = m
        self.data = m.createData()
        self._step = INTEGRATORS[integrator]
        #: ``compiled``: each step is one kernel on the flat model, the arm's gravity given per subtree
        #: (nothing written into the model); ``python``: RK4 around Pinocchio's ABA, the arm's root
        #: placement turned by ``R_WB`` (the Pinocchio model has one gravity).
        self.engine = _jit.resolve_engine(engine)
        self._flat = FlatStepper(m, integrator, what="platform") if self.engine == "compiled" else None
        self._gravity = None if self._flat is None else self._flat.flat.gravity_rows()
        self._g_W = np.array([0.0, 0.0, -platform.g])
        self._Z3 = np.zeros(3)
        self.q = pin.neutral(m)
        self._R = quat_to_R(self.q[3:7])  # R_WB of q, updated with it (read several times a step)
        self.v = np.zeros(m.nv)

    @property
    def qa(self) -> np.ndarray:
        """Joint positions (a view of the configuration)."""
        return self.q[7:]

    @property
    def va(self) -> np.ndarray:
        """Joint rates (a view of the velocity)."""
        return self.v[6:]

    def reset(self, s: PlantState) -> None:
        R = s.R_WB
        self.q = np.concatenate([s.p_W, R_to_quat(R), np.asarray(s.q, dtype=float)]).astype(float)
        self._R = quat_to_R(self.q[3:7])
        self.v = np.concatenate([R.T @ s.v_W, s.w_B, np.asarray(s.qd, dtype=float)]).astype(float)

    def state(self) -> PlantState:
        q, v, R = self.q, self.v, self._R
        return PlantState(q[:3].copy(), R.copy(), R @ v[:3], v[3:6].copy(), q[7:].copy(), v[6:].copy())

    def _forces(self, u: PlantInput) -> np.ndarray:
        R = self._R
        F_W = u.dist_p_W
        M_B = u.M_B if u.dist_o_B is None else u.M_B + u.dist_o_B
        Q = np.empty(6 + self.n_joints)
        if self.n_joints:
            Qa = u.tau if u.dist_m is None else u.tau + u.dist_m
            F_ee = u.F_ee_W if u.F_ee_W is not None else self._Z3
            T_ee = u.tau_ee_W if u.tau_ee_W is not None else self._Z3
            if any(F_ee.tolist()) or any(T_ee.tolist()):  # (nonzero or NaN; cheaper than ndarray.any)
                qa = self.q[7:]
                # The arm's own model (base = body frame) gives the EE Jacobian (spec Part 1 F).
                J = pin.computeFrameJacobian(self.arm.model, self.arm.data, qa, self.arm.ee_frame,
                                             pin.LOCAL_WORLD_ALIGNED)
                F_B = R.T @ F_ee
                T_B = R.T @ T_ee
                Qa = Qa + J[:3].T @ F_B + J[3:].T @ T_B
                if self.reaction:
                    p_ee_B = self.arm.data.oMf[self.arm.ee_frame].translation
                    F_W = F_ee if F_W is None else F_W + F_ee
                    M_B = M_B + np.cross(p_ee_B, F_B) + T_B
            Q[6:] = Qa
        Q[:3] = u.f_B if F_W is None else u.f_B + R.T @ F_W
        Q[3:6] = M_B
        return Q

    def set_gravity(self, g_W) -> None:
        """The gravity vector [m/s^2], inertial (both engines; default ``(0, 0, -g)``)."""
        self._g_W = np.asarray(g_W, dtype=float).reshape(3).copy()
        self.model.gravity = pin.Motion(self._g_W, np.zeros(3))
        if self._flat is not None:
            self._gravity = self._flat.flat.gravity_rows(self._g_W)

    def step(self, dt: float, u: PlantInput) -> None:
        if self._flat is not None:
            G = self._gravity
            if self._arm_roots and self.arm_gravity == "attitude":
                g_B = self._R.T @ self._g_W  # the arm base turned by R_WB (held over the step)
                for j, _ in self._arm_roots:
                    G[j - 1] = g_B
            self.q, self.v = self._flat.step(self.q, self.v, self._forces(u), dt, G)
            self._R = quat_to_R(self.q[3:7])
            return
        if self._arm_roots and self.arm_gravity == "attitude":
            # The arm base turned by R_WB (held over the step): gravity in the base is R^T (-g e3).
            turn = pin.SE3(self._R, self._Z3)
            for j, X0 in self._arm_roots:
                self.model.jointPlacements[j] = turn * X0
        Q = self._forces(u)
        self.q, self.v = self._step(self.model, self.data, self.q, self.v, Q, dt, True)
        self._R = quat_to_R(self.q[3:7])

    def ee(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        R = self._R
        q, v = self.q, self.v
        p_ee, R_ee, v_ee, _ = self.arm.ee_world(q[:3], R, R @ v[:3], v[3:6], q[7:], v[6:])
        return p_ee, R_ee, v_ee

    def ee_point(self) -> tuple[np.ndarray, np.ndarray]:
        """End-effector position and linear velocity, inertial: :meth:`ee` without the orientation,
        on floats (``p + R p_ee^B``, ``R (v_B + w x p_ee^B + J_p qd)``; the loop asks every step)."""
        arm = self.arm
        pin.forwardKinematics(arm.model, arm.data, self.q[7:], self.v[6:])
        M = pin.updateFramePlacement(arm.model, arm.data, arm.ee_frame)
        rel = pin.getFrameVelocity(arm.model, arm.data, arm.ee_frame, pin.LOCAL_WORLD_ALIGNED)
        b0, b1, b2 = M.translation.tolist()
        l0, l1, l2 = rel.linear.tolist()
        x, y, z, u0, u1, u2, w0, w1, w2 = self.q[:3].tolist() + self.v[:6].tolist()
        c0 = u0 + (w1 * b2 - w2 * b1) + l0  # body frame: v_B + w x p_ee^B + J_p qd
        c1 = u1 + (w2 * b0 - w0 * b2) + l1
        c2 = u2 + (w0 * b1 - w1 * b0) + l2
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = self._R.tolist()
        return (np.array([x + r00 * b0 + r01 * b1 + r02 * b2, y + r10 * b0 + r11 * b1 + r12 * b2,
                          z + r20 * b0 + r21 * b1 + r22 * b2]),
                np.array([r00 * c0 + r01 * c1 + r02 * c2, r10 * c0 + r11 * c1 + r12 * c2,
                          r20 * c0 + r21 * c1 + r22 * c2]))
