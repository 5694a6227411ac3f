"""What a controller is (spec Part 2, issue 3): ``reset()`` and ``update(t, measurement, reference)``.

The simulation loop calls :meth:`Controller.update` at ``sim.ctrl_rate`` and holds the command
between updates (zero-order hold). The measurement carries the wrench that was *applied* at the
previous update (after allocation and saturation), which observers must use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..errors import ConfigError
from ..references.base import Reference


@dataclass
class Measurement:
    """What the controller sees at time ``t``.

    p_W, R_WB, v_W, w_B, q, qd : as :class:`~aeroarm.plants.base.PlantState`
    applied_f_B, applied_M_B, applied_tau : the command that was actually applied over the last
        control period (after allocation and saturation) [N, N m, N m]
    axis_saturated : (6,) bool, allocation could not meet that axis last period
    joint_saturated : (n,) bool, that joint's torque was clipped last period
    """

    t: float
    p_W: np.ndarray
    R_WB: np.ndarray
    v_W: np.ndarray
    w_B: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    applied_f_B: np.ndarray
    applied_M_B: np.ndarray
    applied_tau: np.ndarray
    axis_saturated: np.ndarray = field(default_factory=lambda: np.zeros(6, dtype=bool))
    joint_saturated: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))


@dataclass
class Command:
    """Body wrench demand and joint torques.

    f_B : (3,) body force [N] (``[0, 0, f]`` for parallel rotors)
    M_B : (3,) body moment about the UAV CoM [N m]
    tau : (n,) joint torques [N m]
    """

    f_B: np.ndarray
    M_B: np.ndarray
    tau: np.ndarray

    @property
    def wrench(self) -> np.ndarray:
        return np.concatenate([self.f_B, self.M_B])


class Controller(Protocol):
    """A controller of the whole platform (UAV and arm)."""

    name: str

    def reset(self) -> None:
        """Restore every internal state (observers, adaptive estimates, integrators, filters)."""
        ...

    def update(self, t: float, meas: Measurement, ref: Reference) -> Command: ...

    def log_values(self) -> dict[str, np.ndarray]:
        """Internal state for the log: ``{column_prefix: array}`` (estimates, surfaces, ...)."""
        ...


def check_dt(dt) -> float:
    """The control period as a float; anything but a positive finite number is a ConfigError."""
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not math.isfinite(dt) or dt <= 0:
        raise ConfigError("dt", dt, "a positive control period in seconds")
    return float(dt)


def uav_model(model, g):
    """``(uav, g)`` from a Platform (its ``uav`` and ``g``) or a Multirotor (``g`` default 9.81)."""
    uav = getattr(model, "uav", model)
    if g is None:
        g = getattr(model, "g", 9.81)
    if isinstance(g, bool) or not isinstance(g, (int, float)) or not math.isfinite(g) or g <= 0:
        raise ConfigError("g", g, "a positive gravity in m/s^2")
    return uav, float(g)


def attitude_target(ref: Reference, fully_actuated: bool, buf: np.ndarray) -> np.ndarray:
    """The attitude reference a UAV law uses: the full ``rpy`` (fully actuated) or only the heading
    (under-actuated: roll and pitch follow from the thrust direction). ``buf`` is a (3,) scratch array."""
    if fully_actuated:
        return ref.rpy
    buf[2] = ref.psi
    return buf


def saturation_mask(meas: Measurement):
    """``meas.axis_saturated`` as a bool array, or ``None`` when no axis is saturated."""
    sat = np.asarray(meas.axis_saturated, dtype=bool)
    return sat if any(sat.tolist()) else None  # (any() on the list: cheaper than ndarray.any per step)


def float_params(P):
    """A parameter NamedTuple with its arrays as (nested) lists of floats: what the per-step UAV laws
    compute on, converted once instead of at every step (the laws take either form, same bits)."""
    return P._replace(**{k: v.tolist() for k, v in zip(P._fields, P) if type(v) is np.ndarray})


class FloatParamsCache:
    """``float_params`` of one parameter tuple, redone only when the tuple is replaced."""

    __slots__ = ("_of", "_floats")

    def __init__(self):
        self._of = self._floats = None

    def __call__(self, P):
        if self._of is not P:
            self._of, self._floats = P, float_params(P)
        return self._floats
