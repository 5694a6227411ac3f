"""Typed description of disturbances, one schema per type, discriminated by ``type``.

``DisturbanceSpec`` is usable as ``list[DisturbanceSpec]`` in a scenario schema;
:func:`build_disturbance` turns one spec into a :class:`~aeroarm.disturbances.base.Disturbance`.

Units: forces in N, moments and joint torques in N m, times in s, frequencies in Hz, lengths in
m, stiffness in N m/rad (torsional) or N/m (axial), damping in N m s/rad. Phases are in radians;
a key ending in ``_deg`` is in degrees. Vectors ``uav_force``, ``ee_force`` and every position or
direction are inertial; ``uav_moment`` is in the body frame; ``joint`` has one entry per joint
(its length is checked by :func:`build_disturbance`, which knows the arm).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal, Optional, Union

import numpy as np
from pydantic import Field, ValidationInfo, field_validator, model_validator

from ..config import Strict, validate
from ..errors import ConfigError
from .base import Disturbance
from .models import (
    K_AX_MAX,
    TABLE_D_SINUSOIDS,
    Branch,
    Constant,
    CuttingLoad,
    Gust,
    Sinusoid,
    cantilever_params,
)

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Vec3 = Annotated[list[Finite], Field(min_length=3, max_length=3)]
#: A 2x2 torsional matrix over (theta, phi): a scalar (isotropic), a diagonal pair or a 2x2 list.
Mat2 = Union[
    NonNeg,
    Annotated[list[NonNeg], Field(min_length=2, max_length=2)],
    Annotated[
        list[Annotated[list[Finite], Field(min_length=2, max_length=2)]], Field(min_length=2, max_length=2)
    ],
]


def _nonzero(v: list[float] | None) -> list[float] | None:
    if v is not None and math.sqrt(sum(x * x for x in v)) < 1e-12:
        raise ValueError("a non-zero 3-vector (it is normalised)")
    return v


def _check_window(t_start: float, t_stop: Optional[float]) -> None:
    if t_stop is not None and not t_stop > t_start:
        raise ValueError(f"t_stop after t_start, got t_stop = {t_stop} <= t_start = {t_start}")


class ConstantSpec(Strict):
    """``type: constant``: a constant wrench on ``[t_start, t_stop)`` s, times ``scale``.

    uav_force : Delta_p [N], inertial; uav_moment : Delta_o [N m], body; joint : Delta_m [N m],
    one per joint; ee_force : force at the end effector [N], inertial. At least one is needed.
    """

    type: Literal["constant"]
    name: Optional[str] = None  # the name in the log; None: the type
    uav_force: Optional[Vec3] = None  # N, inertial
    uav_moment: Optional[Vec3] = None  # N m, body frame
    joint: Optional[list[Finite]] = None  # N m (N for prismatic), one per joint
    ee_force: Optional[Vec3] = None  # N, inertial, at the end effector
    t_start: Finite = 0.0  # s
    t_stop: Optional[Finite] = None  # s; None: to the end
    scale: NonNeg = 1.0  # multiplies every component

    @model_validator(mode="after")
    def _check(self):
        if all(v is None for v in (self.uav_force, self.uav_moment, self.joint, self.ee_force)):
            raise ValueError("at least one of uav_force, uav_moment, joint, ee_force")
        _check_window(self.t_start, self.t_stop)
        return self


class SinusoidSpec(Strict):
    """``type: sinusoid``: ``scale * amplitude * sin(2 pi frequency_hz t + phase) + offset`` per axis.

    target : uav_force [N] inertial | uav_moment [N m] body | joint [N m] | ee_force [N] inertial.
    amplitude, frequency_hz [Hz] : give both, or neither for the Table D values of the target
    (``dist.uav_force``, ``dist.uav_moment``, ``dist.arm``; not for ee_force).
    phase : [rad], default 0 (Table D phases when the amplitudes are Table D's).
    offset : added, not scaled, default 0. t_start, t_stop : active window [s].
    scale : multiplies the amplitudes (Table D ``dist.scale``).
    """

    type: Literal["sinusoid"]
    name: Optional[str] = None
    target: Literal["uav_force", "uav_moment", "joint", "ee_force"]  # where it acts
    amplitude: Optional[list[Finite]] = None  # N, N m per axis or joint; None: Table D's
    frequency_hz: Optional[list[Positive]] = None  # Hz, one per amplitude; None: Table D's
    phase: Optional[list[Finite]] = None  # rad; None: 0 (Table D's with Table D amplitudes)
    offset: Optional[list[Finite]] = None  # added, not scaled; None: 0
    t_start: Finite = 0.0  # s
    t_stop: Optional[Finite] = None  # s; None: to the end
    scale: NonNeg = 1.0  # multiplies the amplitudes (Table D dist.scale)

    @field_validator("amplitude")
    @classmethod
    def _amplitude(cls, v, info: ValidationInfo):
        target = info.data.get("target")
        if v is not None and target is not None and target != "joint" and len(v) != 3:
            raise ValueError(f"3 amplitudes for target {target}, got {len(v)}")
        return v

    @field_validator("frequency_hz", "phase", "offset")
    @classmethod
    def _same_length(cls, v, info: ValidationInfo):
        if v is None:
            return v
        A = info.data.get("amplitude")
        target = info.data.get("target")
        if A is not None:
            k = len(A)
        elif target in TABLE_D_SINUSOIDS:
            k = len(TABLE_D_SINUSOIDS[target][0])
        else:
            k = 3
        if len(v) != k:
            raise ValueError(f"{k} entries (as many as the amplitudes), got {len(v)}")
        return v

    @model_validator(mode="after")
    def _check(self):
        if (self.amplitude is None) != (self.frequency_hz is None):
            raise ValueError("both amplitude and frequency_hz, or neither (Table D values)")
        if self.amplitude is None and self.target not in TABLE_D_SINUSOIDS:
            raise ValueError(f"amplitude and frequency_hz for target {self.target} (Table D has no default)")
        _check_window(self.t_start, self.t_stop)
        return self

    def resolved(self) -> tuple[list[float], list[float], list[float]]:
        """(amplitude, frequency [Hz], phase [rad]) with the Table D defaults filled in."""
        if self.amplitude is None:
            A, f, ph = TABLE_D_SINUSOIDS[self.target]
            phase = list(ph) if self.phase is None else list(self.phase)
            return list(A), list(f), phase
        phase = [0.0] * len(self.amplitude) if self.phase is None else list(self.phase)
        return list(self.amplitude), list(self.frequency_hz), phase


class GustSpec(Strict):
    """``type: gust``: discrete 1-cos gust (Table D ``hover.gust``; the defaults are Table D's).

    ``(peak_force/2)(1 - cos(2 pi (t - t_start)/duration)) * direction/|direction|`` on
    ``[t_start, t_start + duration]``; peak_force [N], direction inertial, times [s].
    """

    type: Literal["gust"]
    name: Optional[str] = None
    target: Literal["uav_force", "ee_force"] = "uav_force"  # where it acts
    peak_force: Finite = 10.0  # N
    direction: Vec3 = [2.0, 1.0, 0.0]  # inertial, normalised
    t_start: Finite = 8.0  # s
    duration: Positive = 3.0  # s
    scale: NonNeg = 1.0  # multiplies the force

    @field_validator("direction")
    @classmethod
    def _dir(cls, v):
        return _nonzero(v)


class CuttingLoadSpec(Strict):
    """``type: cutting_load``: ``force`` [N] inertial, linear onset over ``onset`` [s] from ``t_start``,
    released at ``t_stop`` [s] (defaults: Table D ``hover.branch``, +6 N along x on [16, 20) s, 0.5 s)."""

    type: Literal["cutting_load"]
    name: Optional[str] = None
    target: Literal["ee_force", "uav_force"] = "ee_force"  # where it acts
    force: Vec3 = [6.0, 0.0, 0.0]  # N, inertial
    t_start: Finite = 16.0  # s
    t_stop: Optional[Finite] = 20.0  # s, released; None: never
    onset: NonNeg = 0.5  # s, linear ramp from t_start
    scale: NonNeg = 1.0  # multiplies the force

    @model_validator(mode="after")
    def _check(self):
        _check_window(self.t_start, self.t_stop)
        if self.t_stop is not None and self.onset > self.t_stop - self.t_start:
            raise ValueError(
                f"onset <= t_stop - t_start = {self.t_stop - self.t_start} s, got onset = {self.onset} s"
            )
        return self


class CantileverSpec(Strict):
    """A branch as an equivalent cantilever (spec Part 1 F): K = 3EI/L, C = 2 zeta sqrt(K I_b).

    diameter [m]; length L [m], hinge to contact (default: |base_offset|; required with ``base``);
    youngs_modulus E [Pa]; density rho [kg/m^3]; damping_ratio zeta [-]; foliage_factor multiplies I_b.
    """

    diameter: Positive  # m
    length: Optional[Positive] = None  # m, hinge to contact; None: |base_offset|
    youngs_modulus: Positive = 8.0e9  # Pa
    density: Positive = 900.0  # kg/m^3
    damping_ratio: NonNeg = 0.05  # zeta
    foliage_factor: Annotated[float, Field(ge=1.0, allow_inf_nan=False)] = 1.0  # multiplies the inertia I_b


class BranchSpec(Strict):
    """``type: branch``: the branch interaction model of spec Part 1 F.

    model : ``paper`` ([P36-P37] corrected) or ``isotropic``.
    mode : ``grasp`` (bilateral from contact_time) or ``push`` (unilateral, needs ``approach``).
    contact_time t_c [s]; cut_time [s] (no force from then on; None = never).
    base : hinge p_B [m], inertial; or base_offset [m]: p_B = p_ee(t_c) + base_offset (at rest at contact).
    rest_direction u0 (inertial, normalised; default: at rest at contact).
    stiffness K_b [N m/rad] and damping C_b [N m s/rad] (scalar, [theta, phi] pair or 2x2), or
    ``cantilever`` to derive them. axial_stiffness k_ax [N/m] (grasp only, <= 1e4).
    approach n_c (inertial) for push. theta_max_deg: clamp of |theta_b| in sec(theta_b) [deg].
    """

    type: Literal["branch"]
    name: Optional[str] = None
    model: Literal["paper", "isotropic"] = "paper"  # paper: [P36-P37] corrected
    mode: Literal["grasp", "push"] = "grasp"  # grasp: bilateral; push: unilateral (needs approach)
    contact_time: Finite = 0.0  # s
    cut_time: Optional[Finite] = None  # s, no force from then on; None: never
    base: Optional[Vec3] = None  # m, inertial hinge p_B; or base_offset
    base_offset: Optional[Vec3] = None  # m, p_B = p_ee(contact_time) + base_offset
    rest_direction: Optional[Vec3] = None  # inertial, normalised; None: at rest at contact
    stiffness: Optional[Mat2] = None  # N m/rad, scalar, [theta, phi] pair or 2x2; or cantilever
    damping: Optional[Mat2] = None  # N m s/rad, as stiffness
    cantilever: Optional[CantileverSpec] = None  # derive stiffness and damping from the branch
    # N/m, grasp only
    axial_stiffness: Annotated[float, Field(ge=0.0, le=K_AX_MAX, allow_inf_nan=False)] = 0.0
    approach: Optional[Vec3] = None  # inertial approach direction n_c (push)
    # deg, clamp in sec(theta_b)
    theta_max_deg: Annotated[float, Field(gt=0.0, lt=90.0, allow_inf_nan=False)] = 80.0

    @field_validator("base_offset", "rest_direction", "approach")
    @classmethod
    def _nonzero(cls, v):
        return _nonzero(v)

    @field_validator("stiffness", "damping")
    @classmethod
    def _mat(cls, v):
        if v is None or not isinstance(v, list) or not isinstance(v[0], list):
            return v
        M = np.array(v, dtype=float)
        if abs(M[0, 1] - M[1, 0]) > 1e-12 * max(1.0, float(np.abs(M).max())):
            raise ValueError("a symmetric 2x2 matrix")
        if np.linalg.eigvalsh(M)[0] < -1e-12 * max(1.0, float(np.abs(M).max())):
            raise ValueError("a positive semi-definite 2x2 matrix (eigenvalues >= 0)")
        return v

    @model_validator(mode="after")
    def _check(self):
        if (self.base is None) == (self.base_offset is None):
            raise ValueError(
                "exactly one of 'base' (hinge p_B) or 'base_offset' (p_B = p_ee(contact_time) + offset)"
            )
        if (self.stiffness is None) == (self.cantilever is None):
            raise ValueError("exactly one of 'stiffness' (with optional 'damping') or 'cantilever'")
        if self.cantilever is not None and self.damping is not None:
            raise ValueError("'damping' only with 'stiffness' ('cantilever' derives the damping)")
        if self.cut_time is not None and not self.cut_time > self.contact_time:
            raise ValueError(f"cut_time after contact_time = {self.contact_time} s, got {self.cut_time}")
        if self.mode == "push" and self.approach is None:
            raise ValueError("an 'approach' direction for mode push")
        if self.axial_stiffness > 0.0 and self.mode != "grasp":
            raise ValueError("axial_stiffness 0 unless mode is grasp")
        if self.model == "isotropic":
            for key in ("stiffness", "damping"):
                v = getattr(self, key)
                if v is not None and not _is_isotropic(v):
                    raise ValueError(f"an isotropic (scalar) '{key}' for model isotropic, got {v}")
        if self.base_offset is not None:
            L0 = math.sqrt(sum(x * x for x in self.base_offset))
            if self.rest_direction is not None:
                u = np.array(self.rest_direction) / np.linalg.norm(self.rest_direction)
                u_rest = -np.array(self.base_offset) / L0
                if float(np.abs(u - u_rest).max()) > 1e-6:
                    raise ValueError(
                        f"rest_direction = -base_offset/|base_offset| = {np.round(u_rest, 6).tolist()} "
                        f"(the branch is at rest at contact), got {self.rest_direction}; or omit it"
                    )
            if self.cantilever is not None and self.cantilever.length is not None:
                if abs(self.cantilever.length - L0) > 1e-3 * L0:
                    raise ValueError(
                        f"cantilever.length = |base_offset| = {L0:.6g} m (the lever arm), "
                        f"got {self.cantilever.length}; or omit it"
                    )
        elif self.cantilever is not None and self.cantilever.length is None:
            raise ValueError("cantilever.length (the lever arm) when the hinge is given by 'base'")
        if self.model == "paper" and self.rest_direction is not None:
            u = self.rest_direction
            th0 = math.degrees(math.atan2(u[2], math.hypot(u[0], u[1])))
            if abs(th0) > self.theta_max_deg:
                raise ValueError(
                    f"a rest_direction within +-{self.theta_max_deg} deg of horizontal for model paper "
                    f"(elevation {th0:.3g} deg; use model isotropic)"
                )
        return self

    def gains(self) -> tuple[Any, Any]:
        """(K_b [N m/rad], C_b [N m s/rad]) as given or from the cantilever."""
        if self.cantilever is None:
            return self.stiffness, 0.0 if self.damping is None else self.damping
        c = self.cantilever
        L = c.length if c.length is not None else math.sqrt(sum(x * x for x in self.base_offset))
        p = cantilever_params(
            c.diameter,
            L,
            youngs_modulus=c.youngs_modulus,
            density=c.density,
            damping_ratio=c.damping_ratio,
            foliage_factor=c.foliage_factor,
        )
        return p.K, p.C


def _is_isotropic(v) -> bool:
    if not isinstance(v, list):
        return True
    if not isinstance(v[0], list):
        return v[0] == v[1]
    return v[0][1] == 0.0 and v[1][0] == 0.0 and v[0][0] == v[1][1]


DisturbanceSpec = Annotated[
    Union[ConstantSpec, SinusoidSpec, GustSpec, BranchSpec, CuttingLoadSpec],
    Field(discriminator="type"),
]

#: ``type`` name -> schema class.
DISTURBANCE_SPECS: dict[str, type[Strict]] = {
    "constant": ConstantSpec,
    "sinusoid": SinusoidSpec,
    "gust": GustSpec,
    "branch": BranchSpec,
    "cutting_load": CuttingLoadSpec,
}


def parse_disturbance(data: Any, *, prefix: str = "disturbance") -> Strict:
    """Validate one mapping into its spec (by ``type``); errors name ``prefix.key``.

    Unlike validating through the discriminated union, the field path does not carry the
    union tag, and an unknown key lists the keys of the right type.
    """
    if not isinstance(data, dict):
        raise ConfigError(prefix, data, "a mapping with a 'type' key")
    kind = data.get("type")
    if kind not in DISTURBANCE_SPECS:
        field = f"{prefix}.type" if prefix else "type"
        raise ConfigError(field, kind, f"one of {', '.join(DISTURBANCE_SPECS)}")
    return validate(DISTURBANCE_SPECS[kind], data, prefix=prefix)


# Class argument -> schema key, to name the right field when a constructor refuses a value.
_ARG_TO_KEY = {
    "force_W": "uav_force",
    "moment_B": "uav_moment",
    "F_ee_W": "ee_force",
    "K_b": "stiffness",
    "C_b": "damping",
    "t_contact": "contact_time",
    "p_B_W": "base",
    "offset_W": "base_offset",
    "u0": "rest_direction",
    "k_ax": "axial_stiffness",
    "n_c": "approach",
    "theta_max": "theta_max_deg",
}


def build_disturbance(spec, n_joints: int, *, prefix: str = "") -> Disturbance:
    """The disturbance described by ``spec`` for an arm of ``n_joints`` joints.

    Raises
    ------
    ConfigError
        For input the schema cannot check alone (a joint vector whose length is not ``n_joints``).
    """

    def key(k: str) -> str:
        return f"{prefix}.{k}" if prefix else k

    def joint_len(k: str, v, note: str = "") -> None:
        if v is not None and len(v) != n_joints:
            raise ConfigError(key(k), list(v), f"{n_joints} values (one per joint){note}")

    # Lengths that only the arm knows, checked before anything is built.
    if isinstance(spec, ConstantSpec):
        joint_len("joint", spec.joint)
    elif isinstance(spec, SinusoidSpec) and spec.target == "joint":
        if spec.amplitude is None:
            joint_len(
                "amplitude", spec.resolved()[0], "; the Table D default is for 3 joints, give amplitude"
            )
        else:
            joint_len("amplitude", spec.amplitude)
    try:
        return _construct(spec)
    except ConfigError as exc:
        # A constructor names its own argument: translate it to the schema key.
        raise ConfigError(key(_ARG_TO_KEY.get(exc.field, exc.field)), exc.value, exc.expected) from None


def _construct(spec) -> Disturbance:
    if isinstance(spec, ConstantSpec):
        return Constant(
            force_W=spec.uav_force,
            moment_B=spec.uav_moment,
            joint=spec.joint,
            F_ee_W=spec.ee_force,
            t_start=spec.t_start,
            t_stop=spec.t_stop,
            scale=spec.scale,
            name=spec.name or "constant",
        )
    if isinstance(spec, SinusoidSpec):
        A, f, ph = spec.resolved()
        return Sinusoid(
            spec.target,
            A,
            f,
            ph,
            offset=spec.offset,
            scale=spec.scale,
            t_start=spec.t_start,
            t_stop=spec.t_stop,
            name=spec.name,
        )
    if isinstance(spec, GustSpec):
        return Gust(
            spec.peak_force,
            spec.direction,
            spec.t_start,
            spec.duration,
            scale=spec.scale,
            target=spec.target,
            name=spec.name or "gust",
        )
    if isinstance(spec, CuttingLoadSpec):
        return CuttingLoad(
            spec.force,
            spec.t_start,
            spec.t_stop,
            spec.onset,
            scale=spec.scale,
            target=spec.target,
            name=spec.name or "cutting_load",
        )
    if isinstance(spec, BranchSpec):
        K, C = spec.gains()
        return Branch(
            K_b=K,
            C_b=C,
            model=spec.model,
            mode=spec.mode,
            t_contact=spec.contact_time,
            cut_time=spec.cut_time,
            p_B_W=spec.base,
            offset_W=spec.base_offset,
            u0=spec.rest_direction,
            k_ax=spec.axial_stiffness,
            n_c=spec.approach,
            theta_max=math.radians(spec.theta_max_deg),
            name=spec.name or "branch",
        )
    raise ConfigError("type", type(spec).__name__, f"a disturbance spec ({', '.join(DISTURBANCE_SPECS)})")


def build_disturbances(specs, n_joints: int, *, prefix: str = "disturbances") -> list[Disturbance]:
    """:func:`build_disturbance` for each spec of a list; errors name ``prefix[i].key``."""
    return [build_disturbance(s, n_joints, prefix=f"{prefix}[{i}]") for i, s in enumerate(specs)]
