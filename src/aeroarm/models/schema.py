"""Typed description of a platform: multirotor (mass, inertia, rotor layout) and arm (DH or URDF).

Angles in files are in degrees (keys end in ``_deg``); lengths in m, masses in kg, inertias in
kg m^2, thrusts in N, torques in N m. Frames: body frame FLU at the UAV centre of mass.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Optional, Union

import numpy as np
from pydantic import Discriminator, Field, Tag, field_validator, model_validator

from ..config import Strict

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Vec3 = Annotated[list[Finite], Field(min_length=3, max_length=3)]


def inertia_matrix(value) -> np.ndarray:
    """Inertia from a scalar (isotropic), a 3-list (principal) or a 3x3 nested list."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        return float(a) * np.eye(3)
    if a.shape == (3,):
        return np.diag(a)
    return a


def _check_inertia(value, *, allow_zero: bool = False):
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        if not (a > 0 or (allow_zero and a == 0)):
            raise ValueError("a positive moment of inertia [kg m^2]")
        return value
    if a.shape not in ((3,), (3, 3)):
        raise ValueError("a scalar, 3 principal moments or a 3x3 matrix [kg m^2]")
    if not np.all(np.isfinite(a)):
        raise ValueError("finite numbers")
    J = inertia_matrix(a)
    if not np.allclose(J, J.T, atol=1e-12 * max(1.0, np.abs(J).max())):
        raise ValueError("a symmetric 3x3 matrix [kg m^2]")
    ev = np.linalg.eigvalsh(J)
    if allow_zero and np.all(np.abs(ev) <= 1e-15):
        return value
    if ev[0] <= 0:
        raise ValueError("a positive definite inertia (eigenvalues > 0) [kg m^2]")
    tol = 1e-9 * ev[-1]
    if ev[0] + ev[1] < ev[2] - tol:
        raise ValueError(
            "principal moments that satisfy the triangle inequality (I1 + I2 >= I3), "
            f"got principal moments {[float(f'{x:.9g}') for x in ev]}"
        )
    return value


InertiaSpec = Union[Finite, Vec3, Annotated[list[Vec3], Field(min_length=3, max_length=3)]]


class Pose(Strict):
    """A rigid transform: position [m] and roll-pitch-yaw (ZYX) in degrees."""

    position: Vec3 = [0.0, 0.0, 0.0]  # m
    rpy_deg: Vec3 = [0.0, 0.0, 0.0]  # deg, roll-pitch-yaw (ZYX)


class RotorSpec(Strict):
    """One rotor: centre [m] in the body frame, thrust axis, spin, drag/thrust ratio, limits.

    The thrust axis is given as ``axis`` (a vector, normalised) or as ``cant_deg``: ``e3`` rotated
    by that angle about the rotor's outward arm axis (its position projected on the body xy plane),
    right-hand rule, as in spec Part 2 C.2.
    """

    position: Vec3  # m, rotor centre in the body frame (FLU)
    axis: Vec3 = [0.0, 0.0, 1.0]  # thrust axis in the body frame (normalised)
    # deg, instead of axis
    cant_deg: Optional[Annotated[float, Field(ge=-90.0, le=90.0, allow_inf_nan=False)]] = None
    spin: Literal["cw", "ccw"]  # propeller turning clockwise or counter-clockwise, seen from above
    c_tau: NonNeg = 0.02  # m, drag torque / thrust
    thrust_min: NonNeg = 0.0  # N
    thrust_max: Positive  # N

    @field_validator("axis")
    @classmethod
    def _unit(cls, v):
        n = math.sqrt(sum(x * x for x in v))
        if n < 1e-9:
            raise ValueError("a non-zero thrust axis")
        return v

    @model_validator(mode="after")
    def _limits(self):
        if self.thrust_min >= self.thrust_max:
            raise ValueError(f"thrust_min < thrust_max, got {self.thrust_min} >= {self.thrust_max}")
        if self.cant_deg is not None:
            if "axis" in self.model_fields_set:
                raise ValueError("either 'axis' or 'cant_deg', not both")
            if math.hypot(self.position[0], self.position[1]) < 1e-9:
                raise ValueError("a rotor off the body z axis for 'cant_deg' (its arm axis is undefined)")
        return self

    def thrust_axis(self) -> np.ndarray:
        """Unit thrust axis in the body frame."""
        if self.cant_deg is None:
            a = np.array(self.axis, dtype=float)
            return a / np.linalg.norm(a)
        arm = np.array([self.position[0], self.position[1], 0.0])
        arm /= np.linalg.norm(arm)
        t = np.array([-arm[1], arm[0], 0.0])  # e3 x arm
        c = math.radians(self.cant_deg)
        return math.cos(c) * np.array([0.0, 0.0, 1.0]) - math.sin(c) * t


class RingSpec(Strict):
    """A ring of identical rotors (spec Part 2 C): arm azimuth gamma_i = first + i*360/count.

    ``cant_deg`` rotates each rotor about its own outward arm axis (alternating sign when
    ``alternate_cant``); spins alternate starting with ``first_spin``.
    """

    count: Annotated[int, Field(ge=3, le=24)]  # number of rotors
    radius: Positive  # m, rotor centres from the body z axis
    first_azimuth_deg: Finite = 0.0  # deg, azimuth of rotor 0 from body x
    # deg, about each arm axis
    cant_deg: Annotated[float, Field(ge=-60.0, le=60.0, allow_inf_nan=False)] = 0.0
    alternate_cant: bool = True  # the cant alternates in sign around the ring
    first_spin: Literal["cw", "ccw"] = "cw"  # spin of rotor 0 (then alternating)
    c_tau: NonNeg = 0.02  # m, drag torque / thrust
    thrust_min: NonNeg = 0.0  # N
    thrust_max: Positive  # N
    height: Finite = 0.0  # m, rotor plane above the CoM (body z)

    @model_validator(mode="after")
    def _limits(self):
        if self.thrust_min >= self.thrust_max:
            raise ValueError(f"thrust_min < thrust_max, got {self.thrust_min} >= {self.thrust_max}")
        return self

    def expand(self) -> list[RotorSpec]:
        out = []
        for i in range(self.count):
            g = math.radians(self.first_azimuth_deg) + 2.0 * math.pi * i / self.count
            alpha = math.radians(self.cant_deg) * ((-1) ** i if self.alternate_cant else 1.0)
            a = np.array([math.cos(g), math.sin(g), 0.0])
            t = np.array([-math.sin(g), math.cos(g), 0.0])  # e3 x a
            u = math.cos(alpha) * np.array([0.0, 0.0, 1.0]) - math.sin(alpha) * t
            spin = self.first_spin if i % 2 == 0 else ("ccw" if self.first_spin == "cw" else "cw")
            out.append(
                RotorSpec(
                    position=[float(self.radius * a[0]), float(self.radius * a[1]), self.height],
                    axis=[float(x) for x in u],
                    spin=spin,
                    c_tau=self.c_tau,
                    thrust_min=self.thrust_min,
                    thrust_max=self.thrust_max,
                )
            )
        return out


class RotorRing(Strict):
    """``rotors: {ring: {...}}``: a generated ring of identical rotors."""

    ring: RingSpec


def _rotor_kind(v) -> str:
    return "ring" if isinstance(v, dict) else "list"


RotorsSpec = Annotated[
    Union[Annotated[RotorRing, Tag("ring")], Annotated[list[RotorSpec], Field(min_length=1), Tag("list")]],
    Discriminator(_rotor_kind),
]


#: The UAV's smallest principal moment of inertia must be at least this fraction of its largest: a
#: smaller one is positive definite only in name (J^-1 w blows up about that axis).
UAV_INERTIA_MIN_RATIO = 1e-6


#: The lightest UAV accepted [kg]: 1 g (the lightest multirotors weigh tens of grams). A mass of
#: 1e-300 kg made the controllers' thrust vector m (a + g e3) underflow to zero and divide by it.
UAV_MASS_MIN = 1e-3


class UAVSpec(Strict):
    """The multirotor alone (paper m_q, J_q): mass [kg], inertia about its CoM [kg m^2], rotors."""

    mass: Positive  # kg, the UAV alone (with the motors on link 0, not the arm's links); at least UAV_MASS_MIN
    inertia: InertiaSpec  # kg m^2, about the CoM: a scalar, 3 principal moments or a 3x3 matrix
    rotors: RotorsSpec  # a list of rotors, or {ring: ...}
    lateral_force_max: Optional[Positive] = None  # N; read but not used by any model or controller yet

    @field_validator("mass")
    @classmethod
    def _mass(cls, v):
        if v < UAV_MASS_MIN:
            raise ValueError(f"a UAV mass of at least {UAV_MASS_MIN:g} kg (1 g)")
        return v

    @field_validator("inertia")
    @classmethod
    def _inertia(cls, v):
        _check_inertia(v)
        ev = np.linalg.eigvalsh(inertia_matrix(v))
        if ev[0] < UAV_INERTIA_MIN_RATIO * ev[-1]:
            raise ValueError(
                f"a positive definite inertia whose smallest principal moment is at least "
                f"{UAV_INERTIA_MIN_RATIO:g} of its largest, got principal moments {ev.tolist()} kg m^2"
            )
        return v

    def rotor_list(self) -> list[RotorSpec]:
        return self.rotors.ring.expand() if isinstance(self.rotors, RotorRing) else list(self.rotors)


class BodySpec(Strict):
    """A rigid body on a link: mass [kg], CoM [m] and inertia about the CoM [kg m^2], in the link's frame.

    A massless body (``mass: 0``) has no inertia either: a rotational inertia without mass is no
    rigid body (its principal moments come from the mass distribution), and it is refused.
    """

    mass: NonNeg  # kg
    com: Vec3 = [0.0, 0.0, 0.0]  # m, in the link's frame
    inertia: InertiaSpec = 0.0  # kg m^2, about the CoM: a scalar, 3 principal moments or a 3x3 matrix

    @field_validator("inertia")
    @classmethod
    def _inertia(cls, v):
        return _check_inertia(v, allow_zero=True)

    @model_validator(mode="after")
    def _massless(self):
        if self.mass == 0.0 and np.any(inertia_matrix(self.inertia) != 0.0):
            raise ValueError(
                f"a positive mass for a body with inertia (a massless body has none), got mass 0 kg with "
                f"inertia {self.inertia} kg m^2"
            )
        return self


class MotorSpec(BodySpec):
    """A joint motor: a body on link ``link`` (0 = the UAV body, whose mass already counts it).

    ``position`` is in DH frame ``link``. ``rotor_inertia`` [kg m^2] and ``gear_ratio`` add the
    reflected inertia ``gear_ratio**2 * rotor_inertia`` to the driven joint (Siciliano 7.2).
    """

    link: Annotated[int, Field(ge=0)]  # the DH frame it sits in (0: the UAV body)
    position: Vec3 = [0.0, 0.0, 0.0]  # m, in DH frame `link`
    com: Vec3 = [0.0, 0.0, 0.0]  # m, relative to position
    rotor_inertia: NonNeg = 0.0  # kg m^2, about the motor axis
    gear_ratio: Positive = 1.0  # reflected inertia gear_ratio**2 * rotor_inertia


class ToolSpec(Strict):
    """End-effector: the tool frame in the last DH frame, and the tool's rigid body (if any)."""

    offset: Pose = Pose()  # the tool frame in the last DH frame
    body: Optional[BodySpec] = None  # the tool's rigid body; None: massless


class ArmSpec(Strict):
    """A serial arm: a standard DH table (P6) or a URDF file, mounted on the UAV by ``mount``.

    ``dh`` rows are ``[a (m), alpha, d (m), theta]``; ``theta`` (revolute) or ``d`` (prismatic) is
    the offset added to the joint variable. Every angle of the arm (``alpha``, ``theta``,
    ``q_home``, ``joint_limits``, ``qd_max`` per second) is in the unit ``angles_in`` (default
    degrees, also for a URDF arm, whose own values are in rad); prismatic joint values are in m.

    For a URDF arm, ``joint_limits`` and ``qd_max`` (when given) replace the URDF's own limits; either
    way ``q_home`` must lie inside the limits in force. A URDF arm is one chain of moving joints; a branch of fixed joints only may hang off a link (its
    bodies count as part of that link), and ``urdf_ee_frame`` must then name the end effector.
    """

    mount: Pose = Pose()  # the arm's base frame 0 in the UAV body frame
    dh: Optional[list[list[Finite]]] = None  # rows [a (m), alpha, d (m), theta], standard DH; or urdf
    joint_types: Optional[list[Literal["revolute", "prismatic"]]] = None  # one per DH row; None: all revolute
    links: Optional[list[BodySpec]] = None  # one body per DH row, in DH frame i
    motors: list[MotorSpec] = []  # joint motors (bodies and reflected rotor inertia)
    tool: ToolSpec = ToolSpec()  # end effector
    urdf: Optional[str] = None  # a URDF file (relative to the platform file); or dh
    urdf_ee_frame: Optional[str] = None  # the URDF link of the end effector; None: the chain's last link
    q_home: list[Finite]  # home configuration, one per joint (unit angles_in; m for prismatic)
    angles_in: Literal["deg", "rad"] = "deg"  # the unit of every arm angle in this file
    # [lower, upper] per joint
    joint_limits: Optional[list[Annotated[list[Finite], Field(min_length=2, max_length=2)]]] = None
    tau_max: list[Positive]  # N m (N for prismatic), actuator limit per joint
    qd_max: Optional[list[Positive]] = None  # per second (unit angles_in), joint speed limit

    @model_validator(mode="after")
    def _shape(self):
        if (self.dh is None) == (self.urdf is None):
            raise ValueError("exactly one of 'dh' (a DH table) or 'urdf' (a file path)")
        if self.dh is not None:
            n = len(self.dh)
            if n == 0:
                raise ValueError("a DH table with at least one row")
            for i, row in enumerate(self.dh):
                if len(row) != 4:
                    raise ValueError(
                        f"DH row {i} with 4 entries [a, alpha, d, theta], got {len(row)} entries"
                    )
            if self.links is None or len(self.links) != n:
                got = None if self.links is None else len(self.links)
                raise ValueError(f"'links' with one body per DH row ({n}), got {got}")
            if self.joint_types is not None and len(self.joint_types) != n:
                raise ValueError(f"'joint_types' with {n} entries, got {len(self.joint_types)}")
            for m in self.motors:
                if m.link >= n:
                    raise ValueError(f"motor on a link 0..{n - 1}, got link {m.link}")
            self._check_len("q_home", self.q_home, n)
            self._check_len("tau_max", self.tau_max, n)
            if self.joint_limits is not None:
                self._check_len("joint_limits", self.joint_limits, n)
            if self.qd_max is not None:
                self._check_len("qd_max", self.qd_max, n)
        if self.joint_limits is not None:
            for i, (lo, hi) in enumerate(self.joint_limits):
                if lo >= hi:
                    raise ValueError(f"joint_limits[{i}] with lower < upper, got [{lo}, {hi}]")
        # q_home inside the limits (these or a URDF's): checked when the arm is built (ArmModel).
        return self

    @staticmethod
    def _check_len(name, seq, n):
        if len(seq) != n:
            raise ValueError(f"'{name}' with {n} entries (one per joint), got {len(seq)}")


class PlatformSpec(Strict):
    """A platform: the multirotor and (optionally) its arm."""

    name: str = "platform"
    # m/s^2, gravity: from 0.1 (below the Moon's 1.62) to 100 (four times Jupiter's 24.8); a g of 5e-324 made the
    # controllers divide by a thrust that underflows to zero
    g: Annotated[float, Field(ge=0.1, le=100.0, allow_inf_nan=False)] = 9.81
    uav: UAVSpec
    arm: Optional[ArmSpec] = None  # None: a UAV without an arm
