"""The scenario file: a typed schema (unknown keys refused), defaults from spec Part 2 Table D.

A scenario names its platform (a preset or a file, or inline data), the plant, timing, limits,
initial state, reference, controller and disturbances, and a seed.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal, Optional, Union

from pydantic import Field, model_validator

from ..config import Strict
from ..disturbances.schema import DisturbanceSpec

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
Vec3 = Annotated[list[Finite], Field(min_length=3, max_length=3)]


class SimSpec(Strict):
    """Timing and plant (Table D ``sim.*``)."""

    # coupled: UAV and arm as one multibody; decoupled: apart
    plant: Literal["decoupled", "coupled"] = "coupled"
    actuator_model: Literal["rotors", "ideal_wrench"] = "rotors"  # rotors: allocation and thrust limits
    # Fully actuated rotors: which axes the allocator gives up first when the demand is outside the thrust
    # limits (controllers.allocation.PRIORITIES_FULL): yaw_last (spec C.3: yaw, then the lateral force),
    # attitude_first (the lateral force; roll, pitch and yaw held), position_first (the attitude goes first).
    # auto: attitude_first when the UAV controller runs lateral: tilt, else yaw_last (the paper's).
    allocation_priority: Literal["auto", "yaw_last", "attitude_first", "position_first"] = "auto"
    integrator: Literal["rk4", "euler"] = "rk4"  # fixed-step integrator of the plant
    # compiled: the plant step in one kernel on flat arrays (aeroarm.dynamics); python: the readable
    # reference on Pinocchio. None: compiled when the kernels are on (Numba, AEROARM_JIT), else python.
    engine: Optional[Literal["compiled", "python"]] = None
    dt: Annotated[float, Field(gt=0.0, le=0.1, allow_inf_nan=False)] = 0.001  # s
    duration: Annotated[float, Field(gt=0.0, le=3600.0, allow_inf_nan=False)] = 10.0  # s
    ctrl_rate: Positive = 1000.0  # Hz, a whole number of plant steps per control period
    log_rate: Positive = 1000.0  # Hz, a whole number of plant steps per logged sample
    reaction: bool = False  # decoupled plant: EE forces also reach the UAV (spec Part 1 F)
    arm_gravity: Literal["attitude", "level"] = "attitude"  # decoupled plant: arm gravity from the UAV attitude
    # A joint past its position limit or qd_max (arm.joint_limits / arm.qd_max or the URDF's): "log" flags
    # it in the log (joint_limit_i) and counts it in summary.json; "end" ends the run (status joint_limit);
    # "stop" flags it and a hard stop (a stiff one-sided spring and damper) pushes it back within its limits.
    joint_limits: Literal["log", "end", "stop"] = "log"
    # The hard stops of joint_limits: stop, every joint [N m/rad or N/m; N m s/rad or N s/m]. None: from each
    # joint's inertia M_ii at q_home, k = M_ii (0.2 / dt)^2 and c = 2 M_ii (0.2 / dt) (critically damped, a
    # period of 31 plant steps: stiff, and stable under the step's held torque).
    joint_stop_stiffness: Optional[Annotated[float, Field(gt=0.0, allow_inf_nan=False)]] = None
    joint_stop_damping: Optional[Annotated[float, Field(ge=0.0, allow_inf_nan=False)]] = None

    @model_validator(mode="after")
    def _rates(self):
        for key in ("ctrl_rate", "log_rate"):
            rate = getattr(self, key)
            product = rate * self.dt  # (a tiny rate underflows it to 0, a huge one overflows the ratio)
            ratio = 1.0 / product if product > 0.0 else math.inf
            if not math.isfinite(ratio) or ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
                raise ValueError(
                    f"{key} = {rate:g} Hz such that 1/({key} * dt) is a whole number of plant steps "
                    f"(dt = {self.dt:g} s gives {ratio:.6g})"
                )
        n = self.duration / self.dt
        if not math.isfinite(n) or abs(n - round(n)) > 1e-6:
            raise ValueError(f"duration a whole number of plant steps dt = {self.dt:g} s, got {self.duration:g} s")
        return self


class LimitsSpec(Strict):
    """Thresholds that end a run with a status."""

    tilt_max_deg: Annotated[float, Field(gt=0.0, le=180.0, allow_inf_nan=False)] = 80.0  # deg, ends the run
    ground_z: Optional[Finite] = None  # m; None: no ground
    position_bound: Positive = 1.0e3  # m
    velocity_bound: Positive = 1.0e2  # m/s
    rate_bound: Positive = 1.0e2  # rad/s
    joint_rate_bound: Positive = 1.0e3  # rad/s


class InitialSpec(Strict):
    """Initial state; ``q`` in the arm's angle unit (``arm.angles_in``), default ``q_home``."""

    position: Vec3 = [0.0, 0.0, 0.0]  # m, inertial
    velocity: Vec3 = [0.0, 0.0, 0.0]  # m/s, inertial
    rpy_deg: Vec3 = [0.0, 0.0, 0.0]  # ZYX Euler angles, deg
    omega: Vec3 = [0.0, 0.0, 0.0]  # body rates, rad/s
    q: Optional[list[Finite]] = None  # arm angle unit; None: q_home
    qd: Optional[list[Finite]] = None  # arm angle unit per second; None: zero


class HoldRef(Strict):
    type: Literal["hold"]  # hold a position, heading and arm configuration
    position: Optional[Vec3] = None  # default: the initial position
    psi_deg: Finite = 0.0
    q: Optional[list[Finite]] = None  # default q_home, arm angle unit


class HelixRef(Strict):
    """Table D ``helix``: ``x = v t, y = r sin(w t), z = r (1 - cos(w t))`` from the start point."""

    type: Literal["helix"]  # the paper's helix, with sinusoidal joint references
    speed: Finite = 0.4  # m/s
    radius: Positive = 1.5  # m
    period: Positive = 10.0  # s
    psi_deg: Finite = 0.0
    arm_amplitude: Optional[list[Finite]] = None  # arm angle unit; Table D: 10 deg each
    arm_period: Optional[list[Positive]] = None  # s; Table D: [12, 10, 8]


class QuinticRef(Strict):
    """Rest-to-rest quintic from the initial position to ``end`` over ``duration``, then hold."""

    type: Literal["quintic"]  # rest-to-rest move to end, then hold
    end: Vec3  # m, inertial
    duration: Positive  # s
    start_time: Annotated[float, Field(ge=0.0, allow_inf_nan=False)] = 0.0  # s
    psi_deg: Finite = 0.0  # deg, heading


ReferenceSpec = Annotated[Union[HoldRef, HelixRef, QuinticRef], Field(discriminator="type")]


class OpenLoopSpec(Strict):
    """Scripted command: base wrench and torques plus an optional script (inline rows or CSV).

    ``hover``: the total weight through the system CoM (coupled plant) or the UAV weight
    (decoupled), and ``gravity``: ``G(q)``, both at the initial arm configuration.
    """

    # N, N m
    wrench: Union[Literal["hover", "zero"], Annotated[list[Finite], Field(min_length=6, max_length=6)]] = "hover"
    tau: Union[Literal["gravity", "zero"], list[Finite]] = "gravity"  # N m, one per joint
    script: Optional[Annotated[list[list[Finite]], Field(min_length=1)]] = None  # rows t, f_x, f_y, f_z, M_x, M_y, M_z, tau_1..n
    csv: Optional[str] = None  # same columns, with a header row

    @model_validator(mode="after")
    def _one(self):
        if self.script is not None and self.csv is not None:
            raise ValueError("at most one of 'script' and 'csv'")
        return self


class ControllerSpec(Strict):
    """UAV and arm controllers, chosen independently (the paper's decoupled architecture).

    ``uav_gains`` and ``arm_gains`` are validated against the chosen controller's gain schema
    (:mod:`aeroarm.controllers.registry`); empty means the Table D defaults.
    """

    uav: Literal["open_loop", "ndobc", "asmc", "geometric", "pid"] = "open_loop"  # the UAV controller
    # the arm controller
    arm: Literal["open_loop", "ndob", "asmc", "computed_torque", "pd_gravity", "ee_first", "ee_mpc"] = "open_loop"
    uav_gains: dict[str, Any] = {}  # the chosen UAV controller's gains (aeroarm gains show NAME)
    arm_gains: dict[str, Any] = {}  # the chosen arm controller's gains (aeroarm gains show NAME)
    open_loop: OpenLoopSpec = OpenLoopSpec()  # the scripted command of an open_loop side


class UncertaintySpec(Strict):
    """The plant = nominal x factor; controllers keep the nominal model (Table D ``uncertain``)."""

    uav_mass: Positive = 1.0  # factor on uav.mass
    uav_inertia: Positive = 1.0  # factor on uav.inertia
    arm_mass: Positive = 1.0  # link and motor masses and inertias
    tool_mass: Positive = 1.0  # the tool body (cutter): mass and inertia


class ScenarioSpec(Strict):
    """A whole scenario."""

    name: str = "scenario"  # the run's name in summaries and reports
    description: str = ""  # one line, shown by aeroarm scenarios list
    seed: Annotated[int, Field(ge=0, le=2**63 - 1)] = 0  # the random seed (same seed, same run)
    # a preset (octo, hexa), a platform file, or the platform inline
    platform: Union[str, dict[str, Any]] = "hexa"
    sim: SimSpec = SimSpec()
    limits: LimitsSpec = LimitsSpec()
    initial: InitialSpec = InitialSpec()
    reference: ReferenceSpec = HoldRef(type="hold")  # what the controllers track
    controller: ControllerSpec = ControllerSpec()
    # each with a type: constant, sinusoid, gust, branch, cutting_load
    disturbances: list[DisturbanceSpec] = []
    uncertainty: UncertaintySpec = UncertaintySpec()  # plant = nominal x factor
    aeroarm_version: Optional[str] = None  # written into resolved scenarios; informational
