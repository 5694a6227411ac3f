"""The arm: a serial manipulator from a DH table or a URDF, backed by Pinocchio (spec Part 1 B, C.2).

The fixed-base model's root frame is the UAV body frame B (FLU, origin at the UAV CoM); the arm
hangs from it through the mount transform ``B_T_0``. All kinematic outputs of :class:`ArmModel`
are in B unless a name says ``_W``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import ConfigError
from ..geometry import E3, cross, euler_zyx_to_R
from .dh import dh_transform
from .schema import ArmSpec, BodySpec, Pose, _check_inertia, inertia_matrix

EE_FRAME = "ee"

#: A joint whose joint-space inertia ``H_ii(q_home)`` is at most this fraction of the largest diagonal
#: entry moves (next to) nothing; so is a direction of ``H(q_home)`` whose eigenvalue is at most this
#: fraction of the largest. Both are refused when the arm is built.
H_MIN_RATIO = 1e-12


def pose_to_se3(pose: Pose) -> pin.SE3:
    r = [math.radians(x) for x in pose.rpy_deg]
    return pin.SE3(euler_zyx_to_R(r[0], r[1], r[2]), np.array(pose.position, dtype=float))


def _se3_from_matrix(T: np.ndarray) -> pin.SE3:
    return pin.SE3(T[:3, :3].copy(), T[:3, 3].copy())


def _inertia(body: BodySpec, com: list[float] | None = None) -> pin.Inertia:
    c = np.array(body.com if com is None else com, dtype=float)
    return pin.Inertia(float(body.mass), c, inertia_matrix(body.inertia))


@dataclass(frozen=True)
class ArmInfo:
    """What the builders return about an arm attached to a Pinocchio model."""

    joint_ids: tuple[int, ...]
    ee_frame: int
    dh_frames: tuple[int, ...]  # frame ids of DH frames 0..n (DH arms only; empty for URDF)


def attach_arm(
    model: pin.Model, spec: ArmSpec, parent_joint: int, *, base_dir: Path | None = None
) -> tuple[pin.Model, ArmInfo]:
    """Add the arm of ``spec`` under ``parent_joint`` (whose frame is the UAV body frame B).

    Returns the model with the arm (the same object for a DH arm, a new one for a URDF arm) and
    the ids of its joints and frames. Motors on link 0 are not added: they are rigid with the
    UAV and their mass is part of ``uav.mass`` (spec Part 2 Table D).
    """
    X_B0 = pose_to_se3(spec.mount)
    if spec.urdf is not None:
        return _attach_urdf(model, spec, parent_joint, X_B0, base_dir)
    scale = math.pi / 180.0 if spec.angles_in == "deg" else 1.0
    types = spec.joint_types or ["revolute"] * len(spec.dh)
    dh_frames = [model.addFrame(pin.Frame("arm_dh0", parent_joint, X_B0, pin.FrameType.OP_FRAME))]
    joint_ids: list[int] = []
    parent = parent_joint
    placement = X_B0
    L = pin.SE3.Identity()
    for i, (a, alpha, d, theta) in enumerate(spec.dh):
        # i-1_T_i = Joint_z(q_i) * L_i with L_i = Rot_z(theta0) Trans_z(d0) Trans_x(a) Rot_x(alpha) (P6).
        jm = pin.JointModelRZ() if types[i] == "revolute" else pin.JointModelPZ()
        jid = model.addJoint(parent, jm, placement, f"arm_joint{i + 1}")
        joint_ids.append(jid)
        L = _se3_from_matrix(dh_transform(a, alpha * scale, d, theta * scale))
        link = spec.links[i]
        if link.mass > 0:
            model.appendBodyToJoint(jid, L.act(_inertia(link)), pin.SE3.Identity())
        for m in spec.motors:
            if m.link == i + 1 and m.mass > 0:
                c = np.array(m.position) + np.array(m.com)
                model.appendBodyToJoint(jid, L.act(_inertia(m, list(c))), pin.SE3.Identity())
        dh_frames.append(model.addFrame(pin.Frame(f"arm_dh{i + 1}", jid, L, pin.FrameType.OP_FRAME)))
        parent = jid
        placement = L
    X_tool = L * pose_to_se3(spec.tool.offset)
    if spec.tool.body is not None and spec.tool.body.mass > 0:
        model.appendBodyToJoint(parent, X_tool.act(_inertia(spec.tool.body)), pin.SE3.Identity())
    ee = model.addFrame(pin.Frame(EE_FRAME, parent, X_tool, pin.FrameType.OP_FRAME))
    for m in spec.motors:
        # A motor on link k drives joint k+1: its reflected rotor inertia adds to that joint.
        if m.rotor_inertia > 0 and m.link < len(joint_ids):
            model.armature[model.joints[joint_ids[m.link]].idx_v] += m.gear_ratio**2 * m.rotor_inertia
    _set_limits(model, spec, joint_ids, scale, types)
    return model, ArmInfo(tuple(joint_ids), ee, tuple(dh_frames))


def _set_limits(model: pin.Model, spec: ArmSpec, joint_ids, scale: float, types) -> None:
    for i, jid in enumerate(joint_ids):
        iq = model.joints[jid].idx_q
        iv = model.joints[jid].idx_v
        s = scale if types[i] == "revolute" else 1.0
        if spec.joint_limits is not None:
            model.lowerPositionLimit[iq] = spec.joint_limits[i][0] * s
            model.upperPositionLimit[iq] = spec.joint_limits[i][1] * s
        model.effortLimit[iv] = spec.tau_max[i]
        if spec.qd_max is not None:
            model.velocityLimit[iv] = spec.qd_max[i] * s


def load_urdf_arm(spec: ArmSpec, base_dir: Path | None = None) -> pin.Model:
    """Parse the arm's URDF; every failure is a ConfigError on ``arm.urdf``."""
    path = Path(spec.urdf)
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    if not path.is_file():
        raise ConfigError("arm.urdf", str(path), "an existing URDF file")
    try:
        arm = pin.buildModelFromUrdf(str(path))
    except Exception as exc:  # Pinocchio raises ValueError or RuntimeError depending on the fault
        text = str(exc).strip()
        first = text.splitlines()[0] if text else type(exc).__name__
        raise ConfigError("arm.urdf", str(path), f"a URDF file that parses ({first})") from None
    if arm.nq != arm.nv or arm.nv == 0:
        raise ConfigError("arm.urdf", str(path), "a serial arm of 1-DOF revolute or prismatic joints")
    n = arm.nv
    for key, seq in (("q_home", spec.q_home), ("tau_max", spec.tau_max)):
        if len(seq) != n:
            raise ConfigError(f"arm.{key}", seq, f"{n} entries (the URDF has {n} joints)")
    for key, seq in (("joint_limits", spec.joint_limits), ("qd_max", spec.qd_max)):
        if seq is not None and len(seq) != n:
            raise ConfigError(f"arm.{key}", seq, f"{n} entries (the URDF has {n} joints)")
    _check_serial(arm, spec, path)
    ee_name = spec.urdf_ee_frame or arm.frames[len(arm.frames) - 1].name
    if not arm.existFrame(ee_name):
        raise ConfigError("arm.urdf_ee_frame", ee_name, "the name of a frame of the URDF")
    _check_urdf_inertials(path)
    return arm


def _frame_ancestors(model: pin.Model, fid: int) -> list[int]:
    """The frames above frame ``fid`` up to the root, nearest first."""
    out = []
    while fid != 0:
        fid = model.frames[fid].parentFrame
        out.append(fid)
    return out


def _check_serial(arm: pin.Model, spec: ArmSpec, path: Path) -> None:
    """Refuse a URDF tree that is not a serial arm: a link (or the root) from which two moving joints
    branch, at once or through fixed joints. A branch of fixed joints only (a camera, a bracket) is
    allowed: Pinocchio merges its bodies into the link it hangs from, so the arm's dynamics are those
    of a serial arm. The end-effector is then ambiguous: such a tree needs ``urdf_ee_frame``."""
    children: dict[int, list[int]] = {}
    for j in range(1, arm.njoints):
        children.setdefault(arm.parents[j], []).append(j)
    for kids in children.values():
        if len(kids) < 2:
            continue
        a, b = (arm.getFrameId(arm.names[k], pin.FrameType.JOINT) for k in kids[:2])
        above_b = set(_frame_ancestors(arm, b))
        fork = next((f for f in _frame_ancestors(arm, a)
                     if f in above_b and arm.frames[f].type == pin.FrameType.BODY), 0)
        raise ConfigError(
            f"arm.urdf ({path.name}) link '{arm.frames[fork].name}'",
            f"{len(kids)} moving joints below it ({', '.join(repr(arm.names[k]) for k in kids)})",
            "a serial arm: one chain of moving joints (only branches of fixed joints may hang off a link)")
    parents = {f.parentFrame for i, f in enumerate(arm.frames) if i > 0}
    leaves = [f.name for i, f in enumerate(arm.frames) if f.type == pin.FrameType.BODY and i not in parents]
    if len(leaves) > 1 and spec.urdf_ee_frame is None:
        raise ConfigError("arm.urdf_ee_frame", "nothing",
                          f"the end-effector's frame: the URDF ends in {len(leaves)} links ({', '.join(leaves)}; "
                          "a branch of fixed joints hangs off the arm)")


def _check_urdf_inertials(path: Path) -> None:
    """Every ``<inertial>`` of the URDF as a DH body's (:class:`~.schema.BodySpec`): a massless link has
    no inertia; a link with mass has a valid one (symmetric, positive definite, triangle inequality).
    Pinocchio takes either as it comes (a massless link's inertia would be kept or dropped silently)."""
    try:
        links = ET.parse(path).getroot().findall("link")
    except ET.ParseError as exc:
        raise ConfigError("arm.urdf", str(path), f"a URDF file that parses ({exc})") from None
    for link in links:
        inertial = link.find("inertial")
        if inertial is None:
            continue
        field = f"arm.urdf ({path.name}) link '{link.get('name')}'"
        try:
            m = inertial.find("mass")
            mass = float(m.get("value", "0")) if m is not None else 0.0
            el = inertial.find("inertia")
            c = {k: float(el.get(k, "0")) if el is not None else 0.0
                 for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        except ValueError as exc:
            raise ConfigError(field, str(exc), "numbers in <mass> and <inertia>") from None
        I = [[c["ixx"], c["ixy"], c["ixz"]], [c["ixy"], c["iyy"], c["iyz"]], [c["ixz"], c["iyz"], c["izz"]]]
        shown = f"mass {mass:g} kg, inertia (ixx, iyy, izz, ixy, ixz, iyz) = " \
                f"({c['ixx']:g}, {c['iyy']:g}, {c['izz']:g}, {c['ixy']:g}, {c['ixz']:g}, {c['iyz']:g}) kg m^2"
        if not mass >= 0.0:
            raise ConfigError(field, shown, "a mass >= 0 kg")
        if mass == 0.0 and any(v != 0.0 for v in c.values()):
            raise ConfigError(field, shown, "a positive mass for a link with inertia (a massless link has none)")
        try:
            _check_inertia(I, allow_zero=True)
        except ValueError as exc:
            raise ConfigError(field, shown, str(exc)) from None


def joint_type(jm) -> str:
    """``"revolute"`` or ``"prismatic"`` for a 1-DOF Pinocchio joint model."""
    name = jm.shortname()
    if name.startswith("JointModelP"):
        return "prismatic"
    if name.startswith("JointModelR"):
        return "revolute"
    raise ConfigError("arm.urdf", name, "revolute or prismatic joints")


def _attach_urdf(model, spec, parent_joint, X_B0, base_dir):
    arm = load_urdf_arm(spec, base_dir)
    ee_name = spec.urdf_ee_frame or arm.frames[len(arm.frames) - 1].name
    # Prefer the link (BODY) frame when a link and a joint share the name.
    ee_type = pin.FrameType.BODY if arm.existFrame(ee_name, pin.FrameType.BODY) else arm.frames[arm.getFrameId(ee_name)].type
    ee_local = arm.getFrameId(ee_name, ee_type)
    # Keep the toolkit's end-effector frame name unique: rename URDF frames that use it.
    for i in range(len(arm.frames)):
        if arm.frames[i].name == EE_FRAME:
            f = pin.Frame(arm.frames[i])
            f.name = f"urdf_{EE_FRAME}"
            arm.frames[i] = f
    ee_name = arm.frames[ee_local].name
    # Mass on the URDF's root link is rigid with the UAV: like a motor on link 0 it is part of
    # uav.mass, so it is not added again.
    arm.inertias[0] = pin.Inertia.Zero()
    mount = model.addFrame(pin.Frame("arm_mount", parent_joint, X_B0, pin.FrameType.OP_FRAME))
    njoints_before = model.njoints
    model = pin.appendModel(model, arm, mount, pin.SE3.Identity())
    joint_ids = tuple(range(njoints_before, model.njoints))
    f = model.frames[model.getFrameId(ee_name, ee_type)]
    X_tool = f.placement * pose_to_se3(spec.tool.offset)
    if spec.tool.body is not None and spec.tool.body.mass > 0:
        model.appendBodyToJoint(f.parentJoint, X_tool.act(_inertia(spec.tool.body)), pin.SE3.Identity())
    ee = model.addFrame(pin.Frame(EE_FRAME, f.parentJoint, X_tool, pin.FrameType.OP_FRAME))
    scale = math.pi / 180.0 if spec.angles_in == "deg" else 1.0
    types = [joint_type(model.joints[j]) for j in joint_ids]
    _set_limits(model, spec, joint_ids, scale, types)
    return model, ArmInfo(joint_ids, ee, ())


def build_fixed_base(spec: ArmSpec, *, base_dir: Path | None = None) -> tuple[pin.Model, ArmInfo]:
    """The arm on a fixed base whose root frame is the UAV body frame."""
    model = pin.Model()
    model.name = "arm"
    return attach_arm(model, spec, 0, base_dir=base_dir)


class ArmModel:
    """Fixed-base arm dynamics and kinematics in the UAV body frame (spec Part 1 B, C.2).

    Parameters
    ----------
    spec : ArmSpec
        The arm's description.
    g : float
        Gravity [m/s^2].
    """

    def __init__(self, spec: ArmSpec, *, g: float = 9.81, base_dir: Path | None = None):
        self.spec = spec
        self.g = float(g)
        self.model, self.info = build_fixed_base(spec, base_dir=base_dir)
        self.data = self.model.createData()
        self.n = self.model.nv
        self.ee_frame = self.info.ee_frame
        scale = math.pi / 180.0 if spec.angles_in == "deg" else 1.0
        types = self.joint_types
        self.q_home = np.array(
            [x * (scale if types[i] == "revolute" else 1.0) for i, x in enumerate(spec.q_home)], dtype=float
        )
        self.tau_max = np.array(spec.tau_max, dtype=float)
        self._mg = self.moving_mass * self.g
        self.check_in_limits(self.q_home, spec.q_home, "arm.q_home")
        self._check_moves_mass()

    def body_name(self, i: int) -> str:
        """The body that joint ``i`` moves, as the user wrote it (``arm.links[i]`` or the URDF link)."""
        if self.spec.urdf is None:
            return f"arm.links[{i}]"
        jid = self.info.joint_ids[i]
        for f in self.model.frames:
            if f.type == pin.FrameType.BODY and f.parentJoint == jid:
                return f"arm.urdf ({Path(self.spec.urdf).name}) link '{f.name}'"
        return f"arm.urdf joint '{self.model.names[jid]}'"

    def _check_moves_mass(self) -> None:
        """Refuse an arm whose ``H(q_home)`` is singular: a joint that moves nothing (its link and all that
        it carries massless, or their mass on its axis), or joints that move the same bodies alike.

        Such an arm has no joint dynamics (``H^-1`` does not exist): a run would end "diverged" at its
        first step and the hover and authority computations would fail on NaN."""
        H = self.H(self.q_home)
        d = np.diag(H)
        top = float(d.max())
        for i in range(self.n):
            if not d[i] > H_MIN_RATIO * top:  # (also when every entry is 0)
                unit = "kg" if self.joint_types[i] == "prismatic" else "kg m^2"
                beyond = "and every body after it (links, motors, tool) " if i < self.n - 1 else ""
                raise ConfigError(
                    self.body_name(i), f"H(q_home)[{i}, {i}] = {d[i]:.3g} {unit}",
                    f"a body that joint {i + 1} moves: this link {beyond}is massless, or its mass lies on "
                    f"the joint axis with no inertia about it; give it a positive mass (and inertia)")
        ev, vec = np.linalg.eigh(H)
        if not ev[0] > H_MIN_RATIO * ev[-1]:
            v = np.abs(vec[:, 0])
            joints = [i for i in range(self.n) if v[i] > 0.1 * v.max()]
            massless = [self.body_name(i) for i in joints
                        if self.model.inertias[self.info.joint_ids[i]].mass == 0.0]
            raise ConfigError(
                ", ".join(massless) or "arm", f"H(q_home) with eigenvalues {np.round(ev, 12).tolist()}",
                f"a positive definite H(q_home): joints {', '.join(str(i + 1) for i in joints)} move the same "
                f"bodies alike{' (a massless link between them)' if massless else ''}")

    # -- joint units and limits ---------------------------------------------------------------------
    def joint_unit(self, i: int) -> tuple[str, float]:
        """The unit joint ``i``'s values are read in (``deg``, ``rad`` or ``m``) and its factor from SI."""
        if self.joint_types[i] == "prismatic":
            return "m", 1.0
        return ("deg", 180.0 / math.pi) if self.spec.angles_in == "deg" else ("rad", 1.0)

    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper position limits [rad or m] per joint (``arm.joint_limits`` or the URDF's);
        the largest double where there is none."""
        iq = [self.model.joints[j].idx_q for j in self.info.joint_ids]
        return self.model.lowerPositionLimit[iq].copy(), self.model.upperPositionLimit[iq].copy()

    def rate_limits(self) -> np.ndarray:
        """``|qd|`` limit [rad/s or m/s] per joint (``arm.qd_max`` or the URDF's velocity limit)."""
        iv = [self.model.joints[j].idx_v for j in self.info.joint_ids]
        return self.model.velocityLimit[iv].copy()

    def limit_source(self, i: int) -> str:
        """Where joint ``i``'s position limits come from, in words."""
        if self.spec.joint_limits is not None:
            return f"arm.joint_limits[{i}]"
        return f"the URDF's limits of joint '{self.model.names[self.info.joint_ids[i]]}'"

    def check_in_limits(self, q: np.ndarray, given, field: str) -> None:
        """Refuse joint values ``q`` [rad or m] outside the position limits: a ConfigError naming
        ``field[i]``, the value as the user wrote it (``given[i]``) with its unit, and the range."""
        lo, hi = self.position_limits()
        for i in range(self.n):
            if lo[i] <= q[i] <= hi[i]:
                continue
            unit, k = self.joint_unit(i)
            if self.spec.joint_limits is not None:  # the range as written
                a, b = self.spec.joint_limits[i]
            else:
                a, b = lo[i] * k, hi[i] * k
            rng = f"[{a:.6g}, {b:.6g}] {unit}"
            if unit == "deg":
                rng += f" = [{lo[i]:.6g}, {hi[i]:.6g}] rad"
            default = "" if "angles_in" in self.spec.model_fields_set else " (not set: the default)"
            note = f" (angles in {unit}, as arm.angles_in{default} says)" if unit != "m" else ""
            raise ConfigError(f"{field}[{i}]", f"{given[i]:g} {unit}",
                              f"a value inside {self.limit_source(i)} = {rng}{note}")

    @property
    def joint_types(self) -> list[str]:
        """``"revolute"`` or ``"prismatic"`` for each joint."""
        return [joint_type(self.model.joints[j]) for j in self.info.joint_ids]

    # -- kinematics (body frame) ---------------------------------------------------------------
    def fk(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """End-effector position ``p_ee_B`` [m] and orientation ``R_B_ee`` (P4-P5)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        M = self.data.oMf[self.ee_frame]
        return M.translation.copy(), M.rotation.copy()

    def jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Geometric Jacobian of the end-effector in B (P9-P11): ``(J_p, J_o)``, each 3 x n."""
        J = pin.computeFrameJacobian(self.model, self.data, q, self.ee_frame, pin.LOCAL_WORLD_ALIGNED)
        return J[:3].copy(), J[3:].copy()

    def ee_world(self, p_W, R_WB, v_W, w_B, q, qd):
        """Inertial end-effector position and velocities (P2-P3, P12-P13 as corrected).

        Returns ``p_ee_W``, ``R_W_ee``, ``v_ee_W`` and ``w_ee_W`` where
        ``v_ee_W = v + R (w x p_ee_B) + R J_p qd`` and ``w_ee_W = R (w + J_o qd)``.
        """
        # One kinematics pass: the EE frame velocity in B (world-aligned) is (J_p qd, J_o qd).
        pin.forwardKinematics(self.model, self.data, q, qd)
        M = pin.updateFramePlacement(self.model, self.data, self.ee_frame)
        rel = pin.getFrameVelocity(self.model, self.data, self.ee_frame, pin.LOCAL_WORLD_ALIGNED)
        p_B = M.translation
        p_ee = p_W + R_WB @ p_B
        v_ee = v_W + R_WB @ (cross(w_B, p_B) + rel.linear)
        w_ee = R_WB @ (w_B + rel.angular)
        return p_ee, R_WB @ M.rotation, v_ee, w_ee

    # -- dynamics ---------------------------------------------------------------------------------
    def H(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix ``H(q)`` [kg m^2] (P16), symmetric."""
        M = pin.crba(self.model, self.data, q)  # CRBA fills the upper triangle of its buffer, data.M
        for i in range(1, self.n):
            for j in range(i):
                M[i, j] = M[j, i]
        return M.copy()

    def C(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Christoffel-consistent Coriolis matrix (P19): ``H_dot - 2 C`` is skew-symmetric."""
        return pin.computeCoriolisMatrix(self.model, self.data, q, qd).copy()

    def G(self, q: np.ndarray, R_WB: np.ndarray | None = None) -> np.ndarray:
        """Gravity torques ``G = sum m_k g J_pck^T R^T e3`` [N m] (P17, z-up) for UAV attitude ``R_WB``.

        Computed as ``m g J_com^T R^T e3`` with the arm's centre-of-mass Jacobian (one Pinocchio
        call); the tests check it against ``dU/dq`` and against RNEA.
        """
        Jc = pin.jacobianCenterOfMass(self.model, self.data, q)
        g_B = E3 if R_WB is None else R_WB[2]  # R^T e3 is the third row of R
        return (self._mg * g_B) @ Jc
    def potential(self, q: np.ndarray, R_WB: np.ndarray | None = None) -> float:
        """``U = sum m_k g e3^T R p_ck`` [J] (P17, z-up, UAV position at the origin)."""
        R = np.eye(3) if R_WB is None else R_WB
        pin.centerOfMass(self.model, self.data, q)
        return float(self.moving_mass * self.g * (E3 @ (R @ self.data.com[0])))

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """RNEA: ``H qdd + C qd + G`` with level gravity."""
        return pin.rnea(self.model, self.data, q, qd, qdd).copy()

    @property
    def moving_mass(self) -> float:
        """Mass of everything that moves with the joints [kg]."""
        return float(sum(self.model.inertias[j].mass for j in range(1, self.model.njoints)))

    def reach(self) -> float:
        """Largest distance from the arm base to the end-effector over a grid of joint values [m]."""
        rng = np.random.default_rng(0)
        lo = np.where(np.isfinite(self.model.lowerPositionLimit), self.model.lowerPositionLimit, -np.pi)
        hi = np.where(np.isfinite(self.model.upperPositionLimit), self.model.upperPositionLimit, np.pi)
        lo = np.maximum(lo, -np.pi)
        hi = np.minimum(hi, np.pi)
        base = pose_to_se3(self.spec.mount).translation
        best = 0.0
        for q in rng.uniform(lo, hi, size=(2000, self.n)):
            best = max(best, float(np.linalg.norm(self.fk(q)[0] - base)))
        return best
