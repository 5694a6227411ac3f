"""Controller names of the scenario file, their classes and gain schemas.

``controller.uav`` and ``controller.arm`` are chosen independently (the paper's decoupled
architecture). Whether the UAV law is the under- or fully actuated one follows from the
platform's rotors, not from the name. Gains are YAML data validated against the schema of the
chosen controller (defaults: spec Part 2 Table D).
"""

from __future__ import annotations

from typing import Any

from pydantic import create_model

from ..config import Strict, validate
from ..errors import ConfigError, renamed
from .base import Measurement
from .composite import DecoupledController
from .open_loop import OpenLoop


def _uav_entries():
    from .asmc import ASMC, ASMCGainsSpec
    from .ndobc import NDOBC, Geometric, GeometricGains, NDOBCGains
    from .pid import PID, PIDGains

    return {"ndobc": (NDOBC, NDOBCGains), "asmc": (ASMC, ASMCGainsSpec), "geometric": (Geometric, GeometricGains),
            "pid": (PID, PIDGains)}


def _arm_entries():
    from .asmc_arm import ArmASMC, ArmASMCGainsSpec
    from .ee_first import EEFirstArm, EEFirstGains
    from .ee_mpc import EEMPCArm, EEMPCGains
    from .ndob_arm import ComputedTorque, ComputedTorqueGains, NDOBArm, NDOBArmGains, PDGravity, PDGravityGains

    return {"ndob": (NDOBArm, NDOBArmGains), "asmc": (ArmASMC, ArmASMCGainsSpec),
            "computed_torque": (ComputedTorque, ComputedTorqueGains), "pd_gravity": (PDGravity, PDGravityGains),
            "ee_first": (EEFirstArm, EEFirstGains), "ee_mpc": (EEMPCArm, EEMPCGains)}


UAV_CONTROLLERS = ("open_loop", "ndobc", "asmc", "geometric", "pid")
ARM_CONTROLLERS = ("open_loop", "ndob", "asmc", "computed_torque", "pd_gravity", "ee_first", "ee_mpc")


def validate_gains(schema: Any, data: dict, field: str):
    """Validate ``data`` against a gains schema (a model or an annotated union)."""
    holder = create_model("Gains", __base__=Strict, gains=(schema, ...))
    try:
        return validate(holder, {"gains": data or {}}).gains
    except ConfigError as exc:
        raise renamed(exc, lambda f: f"{field}.{f[len('gains'):].lstrip('.')}" if f != "gains" else field) from None


def construct(cls, model, gains, field: str, **kw):
    """``cls(model, gains, **kw)``; an error about a gain names it as the scenario file does
    (``gains.c`` of the constructor becomes ``controller.uav_gains.c`` for ``field = "controller.uav_gains"``)."""
    try:
        return cls(model, gains, **kw)
    except ConfigError as exc:
        sub = exc.field[len("gains"):].lstrip(".") if exc.field.startswith("gains") else exc.field
        raise ConfigError(f"{field}.{sub}" if sub else field, exc.value, exc.expected) from None


class _OpenLoopUAV:
    """The UAV half of an open-loop script."""

    name = "open_loop"

    def __init__(self, ol: OpenLoop):
        self.ol = ol

    def reset(self):
        self.ol.reset()

    def update(self, t: float, meas: Measurement, ref):
        c = self.ol.update(t, meas, ref)
        return c.f_B, c.M_B

    def log_values(self):
        return {}


class _OpenLoopArm(_OpenLoopUAV):
    def update(self, t: float, meas: Measurement, ref):
        return self.ol.update(t, meas, ref).tau


def build_controller(uav_name: str, arm_name: str, *, platform, dt: float, uav_gains: dict | None = None,
                     arm_gains: dict | None = None, open_loop: OpenLoop | None = None):
    """The controller of a scenario; ``platform`` is the nominal model the controllers hold."""
    if uav_name == "open_loop" and (arm_name == "open_loop" or platform.arm is None):
        return open_loop
    if uav_name == "open_loop":
        uav = _OpenLoopUAV(open_loop)
    else:
        cls, schema = _uav_entries()[uav_name]
        gains = validate_gains(schema, uav_gains, "controller.uav_gains")
        uav = construct(cls, platform, gains, "controller.uav_gains", dt=dt, g=platform.g)
    arm = None
    if platform.arm is not None:
        if arm_name == "open_loop":
            arm = _OpenLoopArm(open_loop)
        else:
            cls, schema = _arm_entries()[arm_name]
            if hasattr(cls, "check_arm"):  # a controller that needs more of the arm (ee_first: 3 joints)
                cls.check_arm(platform.arm)
            gains = validate_gains(schema, arm_gains, "controller.arm_gains")
            arm = construct(cls, platform.arm, gains, "controller.arm_gains", dt=dt)
    return DecoupledController(uav, arm)


def gains_schema(side: str, name: str) -> Any:
    """The gain schema of controller ``name`` on ``side`` (``"uav"`` or ``"arm"``): what
    ``controller.<side>_gains`` is validated against; ``None`` for ``open_loop`` (it has no gains)."""
    names = UAV_CONTROLLERS if side == "uav" else ARM_CONTROLLERS
    if side not in ("uav", "arm") or name not in names:
        raise ConfigError(f"controller.{side}", name, f"one of {', '.join(names)}")
    if name == "open_loop":
        return None
    entries = _uav_entries() if side == "uav" else _arm_entries()
    return entries[name][1]
