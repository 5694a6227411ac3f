"""Export a platform (UAV + arm) or its arm alone as a URDF, from its Pinocchio models.

The URDF is written from the Pinocchio models that the toolkit itself simulates, so that DH-built
and URDF-built arms export alike and the file reproduces the model exactly (no inertia
balancing, every number printed with 17 significant digits):

- :func:`platform_to_urdf`: one tree rooted at the link ``uav`` (the UAV body, frame B: FLU with
  its origin at the UAV centre of mass, spec Part 1 A), with the fixed link ``arm_base`` at the
  mount ``B_T_0``, the arm's moving links with their inertias, a massless fixed link ``ee`` at the
  tool frame and massless fixed links ``rotor_<i>`` (origin at the rotor centre, z along its
  thrust axis). Load it with a free-flyer root for the coupled model (spec Part 1 C.3):
  ``pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer())``.
- :func:`arm_to_urdf`: the arm alone, its root link ``arm_base`` being the arm base frame 0 (the
  mount frame). It is a valid ``arm: {urdf: ..., urdf_ee_frame: ee}`` for a platform file with the
  same ``mount`` and no ``tool`` (the tool's offset and body are already in the file).

Each URDF link frame is the frame of the Pinocchio joint that moves it, so a joint's ``origin``
is the joint placement in its parent joint's frame and a link's ``inertial`` is the joint's
inertia (mass [kg], CoM [m] and rotational inertia about the CoM [kg m^2], both in the link
frame). Joint limits (position [rad or m], effort [N m or N], velocity [rad/s or m/s]) are those
of the model; an unbounded value is written as the largest double, which both Pinocchio and
MuJoCo read back.

The file carries a ``<mujoco><compiler .../></mujoco>`` element (ignored by Pinocchio) so that
MuJoCo keeps the massless fixed links as bodies (``fusestatic="false"``) and takes the inertias
as written. MuJoCo's URDF importer welds the root link ``uav`` to the world; add a free joint to
it for the floating base (``spec = mujoco.MjSpec.from_file(path);
spec.body("uav").add_freejoint()``).

URDF has no joint armature: a model with a non-zero ``armature`` (motor ``rotor_inertia``) is
refused unless ``drop_armature=True``. MuJoCo also refuses moving links of zero mass; Pinocchio
does not.
"""

from __future__ import annotations

import math
import os
from typing import TYPE_CHECKING
from xml.sax.saxutils import quoteattr

import numpy as np
import pinocchio as pin

from ..config import atomic_write_text
from ..errors import ConfigError
from .arm import pose_to_se3

if TYPE_CHECKING:
    from .platform import Platform

#: Names of the fixed links written by the exporters.
UAV_LINK = "uav"
ARM_BASE_LINK = "arm_base"
EE_LINK = "ee"

#: A joint placement whose rotation cannot be written as URDF roll-pitch-yaw to this accuracy is
#: refused (it can only happen through a bug: ``matrixToRpy`` is exact up to rounding).
RPY_TOLERANCE = 1e-12

_UNIT_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


# -- public API --
def platform_to_urdf(platform: Platform, *, drop_armature: bool = False) -> str:
    """URDF text of the whole platform: the UAV body ``uav`` as the root link and the arm below it.

    Parameters
    ----------
    platform : aeroarm.models.platform.Platform
        The platform; its coupled model (``platform.coupled_model()``) is what is written.
    drop_armature : bool
        Export even if the model has joint armature (reflected rotor inertia), which URDF cannot
        hold; by default such a model is refused with a :class:`ConfigError`.

    Returns
    -------
    str
        The URDF document. Loaded with a free-flyer root it gives the same mass matrix, gravity
        torques and ``ee`` frame as ``platform.coupled_model()``.
    """
    model, info = platform.coupled_model()
    _check_armature(model, drop_armature)
    w = _Writer(platform.spec.name)
    root = model.getJointId("uav_root")
    w.link(UAV_LINK, model.inertias[root])
    for i, (p, u) in enumerate(zip(platform.uav.positions, platform.uav.axes)):
        name = f"rotor_{i}"
        w.link(name, None)
        w.fixed(f"{name}_joint", UAV_LINK, name, pin.SE3(_rotation_z_to(u), np.asarray(p, dtype=float)))
    if info is not None:
        X_B0 = pose_to_se3(platform.spec.arm.mount)
        w.link(ARM_BASE_LINK, None)
        w.fixed(f"{ARM_BASE_LINK}_joint", UAV_LINK, ARM_BASE_LINK, X_B0)
        _write_arm(w, model, root, X_B0.inverse(), info.ee_frame)
    return w.text()


def export_urdf(platform: Platform, path: str | os.PathLike, *, drop_armature: bool = False) -> None:
    """Write :func:`platform_to_urdf` of ``platform`` to ``path`` atomically (UTF-8)."""
    atomic_write_text(path, platform_to_urdf(platform, drop_armature=drop_armature))


def arm_to_urdf(platform: Platform, *, drop_armature: bool = False) -> str:
    """URDF text of the arm alone, its root link ``arm_base`` at the arm base frame 0 (the mount).

    The tool frame is the fixed link ``ee`` and the tool's body is inside the last link's inertia,
    so the file is used as ``arm: {urdf: <file>, urdf_ee_frame: ee, mount: <same mount>}`` with no
    ``tool``. Motors on link 0 (rigid with the UAV, counted in ``uav.mass``) are not in it.

    Raises
    ------
    ConfigError
        If the platform has no arm, or has armature and ``drop_armature`` is false.
    """
    if platform.arm is None:
        raise ConfigError("arm", None, "a platform with an arm (this platform has none)")
    model = platform.arm.model
    _check_armature(model, drop_armature)
    w = _Writer(f"{platform.spec.name}_arm")
    X_0B = pose_to_se3(platform.spec.arm.mount).inverse()
    # Anything rigid with the arm base (e.g. a URDF arm's root link) stays on it.
    w.link(ARM_BASE_LINK, X_0B.act(model.inertias[0]))
    _write_arm(w, model, 0, X_0B, platform.arm.ee_frame)
    return w.text()


def export_arm_urdf(platform: Platform, path: str | os.PathLike, *, drop_armature: bool = False) -> None:
    """Write :func:`arm_to_urdf` of ``platform`` to ``path`` atomically (UTF-8)."""
    atomic_write_text(path, arm_to_urdf(platform, drop_armature=drop_armature))


# -- the arm's subtree --
def _write_arm(w: _Writer, model: pin.Model, root: int, X_base_root: pin.SE3, ee_frame: int) -> None:
    """Links and joints of every joint below ``root``; the frame of ``root`` is seen from ``arm_base``
    through ``X_base_root`` (arm_base_T_root)."""
    taken = {UAV_LINK, ARM_BASE_LINK, EE_LINK} | set(w.names)
    link_of = {root: ARM_BASE_LINK}
    for j in range(root + 1, model.njoints):
        parent = model.parents[j]
        if parent not in link_of:  # not below root (cannot happen for the models built here)
            continue
        link = _unique(_link_name(model, j), taken)
        link_of[j] = link
        placement = model.jointPlacements[j]
        if parent == root:
            placement = X_base_root * placement
        w.link(link, model.inertias[j])
        w.moving(model, j, link_of[parent], link, placement)
    f = model.frames[ee_frame]
    if f.parentJoint not in link_of:
        raise ConfigError("arm", model.frames[ee_frame].name, "an end-effector frame on the arm")
    placement = f.placement if f.parentJoint != root else X_base_root * f.placement
    w.link(EE_LINK, None)
    w.fixed(f"{EE_LINK}_joint", link_of[f.parentJoint], EE_LINK, placement)


def _link_name(model: pin.Model, j: int) -> str:
    """The URDF link name of joint ``j``: its body frame (URDF arms), else derived from its name."""
    for f in model.frames:
        if f.type == pin.FrameType.BODY and f.parentJoint == j and f.placement.isIdentity(1e-12):
            return f.name
    name = model.names[j]
    if "joint" in name:
        return name.replace("joint", "link")
    return f"{name}_link"


def _unique(name: str, taken: set[str]) -> str:
    out, k = name, 1
    while out in taken:
        out = f"{name}_{k}"
        k += 1
    taken.add(out)
    return out


def _check_armature(model: pin.Model, drop: bool) -> None:
    arm = np.asarray(model.armature, dtype=float)
    if not drop and np.any(arm != 0.0):
        raise ConfigError(
            "arm.motors.rotor_inertia",
            f"joint armature {arm.tolist()} kg m^2",
            "zero armature (URDF cannot hold reflected rotor inertia; "
            "pass drop_armature=True to export without it)",
        )


def _rotation_z_to(u: np.ndarray) -> np.ndarray:
    """A rotation whose third column is the unit vector ``u`` (the smallest one from e3)."""
    u = np.asarray(u, dtype=float) / np.linalg.norm(u)
    return pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), u).matrix()


# -- XML --
def _num(x: float) -> str:
    x = float(x)
    if not math.isfinite(x):
        x = math.copysign(np.finfo(float).max, x)
    if x == 0.0:
        x = 0.0  # no "-0.0"
    return repr(x)


def _vec(v) -> str:
    return " ".join(_num(x) for x in v)


def _origin(X: pin.SE3) -> str:
    rpy = pin.rpy.matrixToRpy(X.rotation)
    err = float(np.abs(pin.rpy.rpyToMatrix(rpy) - X.rotation).max())
    if err > RPY_TOLERANCE:
        raise ConfigError(
            "urdf origin", X.rotation.tolist(), f"a rotation that rpy reproduces (error {err:.1e})"
        )
    return f'<origin xyz="{_vec(X.translation)}" rpy="{_vec(rpy)}"/>'


def _joint_kind(jm) -> tuple[str, tuple[float, float, float]]:
    """URDF type and axis (in the child link frame) of a 1-DOF Pinocchio joint."""
    short = jm.shortname()
    body = short.removeprefix("JointModel")
    if body in ("RX", "RY", "RZ"):
        return "revolute", _UNIT_AXES[body[1]]
    if body in ("PX", "PY", "PZ"):
        return "prismatic", _UNIT_AXES[body[1]]
    if body in ("RUBX", "RUBY", "RUBZ"):
        return "continuous", _UNIT_AXES[body[3]]
    if body == "RevoluteUnaligned":
        return "revolute", tuple(float(x) for x in jm.extract().axis)
    if body == "RevoluteUnboundedUnaligned":
        return "continuous", tuple(float(x) for x in jm.extract().axis)
    if body == "PrismaticUnaligned":
        return "prismatic", tuple(float(x) for x in jm.extract().axis)
    raise ConfigError("arm", short, "revolute or prismatic 1-DOF joints (URDF export)")


class _Writer:
    def __init__(self, name: str):
        self.name = name
        self.names: list[str] = []
        self.lines: list[str] = []

    def link(self, name: str, inertia: pin.Inertia | None) -> None:
        self.names.append(name)
        if inertia is None or inertia.mass <= 0.0:
            self.lines.append(f"  <link name={quoteattr(name)}/>")
            return
        I = inertia.inertia
        self.lines += [
            f"  <link name={quoteattr(name)}>",
            "    <inertial>",
            f'      <origin xyz="{_vec(inertia.lever)}" rpy="0 0 0"/>',
            f'      <mass value="{_num(inertia.mass)}"/>',
            (
                f'      <inertia ixx="{_num(I[0, 0])}" ixy="{_num(I[0, 1])}" ixz="{_num(I[0, 2])}" '
                f'iyy="{_num(I[1, 1])}" iyz="{_num(I[1, 2])}" izz="{_num(I[2, 2])}"/>'
            ),
            "    </inertial>",
            "  </link>",
        ]

    def fixed(self, name: str, parent: str, child: str, X: pin.SE3) -> None:
        self.lines += [
            f'  <joint name={quoteattr(name)} type="fixed">',
            f"    <parent link={quoteattr(parent)}/>",
            f"    <child link={quoteattr(child)}/>",
            f"    {_origin(X)}",
            "  </joint>",
        ]

    def moving(self, model: pin.Model, j: int, parent: str, child: str, X: pin.SE3) -> None:
        jm = model.joints[j]
        kind, axis = _joint_kind(jm)
        iq, iv = jm.idx_q, jm.idx_v
        limit = f'effort="{_num(model.effortLimit[iv])}" velocity="{_num(model.velocityLimit[iv])}"'
        if kind != "continuous":
            limit = (
                f'lower="{_num(model.lowerPositionLimit[iq])}" upper="{_num(model.upperPositionLimit[iq])}" '
                + limit
            )
        self.lines += [
            f"  <joint name={quoteattr(model.names[j])} type={quoteattr(kind)}>",
            f"    <parent link={quoteattr(parent)}/>",
            f"    <child link={quoteattr(child)}/>",
            f"    {_origin(X)}",
            f'    <axis xyz="{_vec(axis)}"/>',
            f"    <limit {limit}/>",
            "  </joint>",
        ]

    def text(self) -> str:
        head = [
            '<?xml version="1.0" encoding="utf-8"?>',
            (
                "<!-- Written by aeroarm.models.urdf_export from the platform's Pinocchio model. "
                "SI units; body frame FLU at the UAV centre of mass. -->"
            ),
            f"<robot name={quoteattr(self.name)}>",
            "  <mujoco>",
            (
                '    <compiler fusestatic="false" balanceinertia="false" discardvisual="false" '
                'strippath="false" angle="radian"/>'
            ),
            "  </mujoco>",
        ]
        return "\n".join(head + self.lines + ["</robot>", ""])
