"""Baseline: the standard cascaded multirotor PID (position -> attitude -> rate), the paper's refs. 8-9.

Position PID with acceleration feedforward gives a desired acceleration ``a_c``; the desired rotor
force is ``F = m (a_c + g e3)`` (the same safety clamps as ASMC, spec A.2). Under-actuated: thrust
``f = F^T R e3`` and roll/pitch from ``F/|F|`` at the reference heading (spec A.4); fully actuated:
``f = R^T F`` and the commanded attitude from the reference. Attitude P on the ZYX Euler error
(yaw wrapped), mapped to a body-rate command through ``W(Phi)``; rate PID with the derivative on
the measurement (first-order filtered) and gyroscopic compensation. Gains are normalised by the
nominal mass and inertia (units of acceleration), so they carry over between platforms.

Anti-windup: each integrator is bounded (``|k_i * integral| <= i_max``) and held while its axis is
saturated (allocation flags of the last period, or a controller-side clamp).

The law is the pure function :func:`pid_step`; :class:`PID` keeps its state.
"""

from __future__ import annotations

import math
from typing import Annotated, NamedTuple, Optional

import numpy as np
from pydantic import Field

from ..config import Strict
from ..geometry import R_to_euler_zyx, cross, euler_rate_matrix
from ..references.base import Reference
from .base import attitude_target, check_dt, saturation_mask, uav_model
from .base import Measurement
from .laws_asmc import clamp_force, desired_roll_pitch, position_freeze, wrap

Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
PosVec3 = tuple[Positive, Positive, Positive]
NonNegVec3 = tuple[NonNeg, NonNeg, NonNeg]


class PIDGains(Strict):
    """Gains of the cascaded PID, per axis (x, y, z / roll, pitch, yaw).

    Defaults: position ``s^3 + k_d s^2 + k_p s + k_i = (s + 3)^3``; attitude P 8 s^-1 (yaw 3);
    rate loop ``30 s^-1`` P with a slow integrator (roll/pitch), giving attitude poles near
    ``-14 +- 6j`` rad/s, about five times the position bandwidth.
    """

    pos_kp: PosVec3 = (27.0, 27.0, 27.0)  # 1/s^2
    pos_ki: NonNegVec3 = (27.0, 27.0, 27.0)  # 1/s^3
    pos_kd: PosVec3 = (9.0, 9.0, 9.0)  # 1/s
    pos_i_max: PosVec3 = (2.0, 2.0, 2.0)  # m/s^2, bound on |k_i int e|
    att_kp: PosVec3 = (8.0, 8.0, 3.0)  # 1/s, Euler error -> rate command
    rate_kp: PosVec3 = (30.0, 30.0, 10.0)  # 1/s
    rate_ki: NonNegVec3 = (40.0, 40.0, 10.0)  # 1/s^2
    rate_kd: NonNegVec3 = (0.01, 0.01, 0.0)  # s, on the measured angular acceleration
    rate_i_max: PosVec3 = (10.0, 10.0, 5.0)  # rad/s^2, bound on |k_i int e_w|
    d_cutoff_hz: Positive = 30.0  # Hz, first-order filter of the rate derivative
    gyro_compensation: bool = True  # add w x J w
    freeze_on_saturation: bool = True
    az_min_ratio: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.3  # F_z >= ratio * m g
    tilt_max_deg: Annotated[float, Field(gt=0.0, lt=90.0)] = 35.0  # angle(F, e3)


class PIDParams(NamedTuple):
    m: float
    g: float
    J: np.ndarray
    fully_actuated: bool
    kp: np.ndarray
    ki: np.ndarray
    kd: np.ndarray
    ip_max: np.ndarray  # bound on the position integral [m s]
    k_att: np.ndarray
    kp_r: np.ndarray
    ki_r: np.ndarray
    kd_r: np.ndarray
    ir_max: np.ndarray  # bound on the rate integral [rad]
    alpha_d: float  # derivative filter step dt / tau
    gyro: bool
    freeze: bool
    dt: float
    f_max: float
    az_min: float
    tan_tilt_max: float


class PIDState(NamedTuple):
    i_p: np.ndarray  # (3,) int e_p dt [m s]
    i_r: np.ndarray  # (3,) int e_w dt [rad]
    w_prev: np.ndarray  # (3,) last body rate [rad/s]
    d: np.ndarray  # (3,) filtered angular acceleration [rad/s^2]
    started: bool

    @classmethod
    def initial(cls) -> "PIDState":
        z = np.zeros
        return cls(z(3), z(3), z(3), z(3), False)


class PIDDiag(NamedTuple):
    F: np.ndarray
    rpy_d: np.ndarray
    w_c: np.ndarray
    i_p: np.ndarray
    i_r: np.ndarray


def _bound(x: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.minimum(np.maximum(x, -b), b)


def pid_step(prm: PIDParams, st: PIDState, p, v, R, w, axis_sat, p_d, v_d, a_d, rpy_ref):
    """One control period of the cascaded PID; arguments and returns as
    :func:`~aeroarm.controllers.laws_asmc.uav_asmc_step`."""
    e = p - p_d
    ed = v - v_d
    a_c = a_d - prm.kd * ed - prm.kp * e - prm.ki * st.i_p  # position PID + feedforward
    F = prm.m * a_c
    F[2] += prm.m * prm.g  # F = m (a_c + g e3)
    F, clamped = clamp_force(F, prm.az_min, prm.tan_tilt_max)
    if prm.fully_actuated:
        f_B = R.T @ F
        rpy_d = np.array(rpy_ref, dtype=float)
    else:
        f = float(F @ R[:, 2])
        if f > prm.f_max or f < 0.0:
            f, clamped = min(max(f, 0.0), prm.f_max), True
        f_B = np.array([0.0, 0.0, f])
        phi_d, theta_d = desired_roll_pitch(F, float(rpy_ref[2]))  # spec A.4
        rpy_d = np.array([phi_d, theta_d, float(rpy_ref[2])])
    freeze_p = None
    if prm.freeze and axis_sat is not None:
        freeze_p = position_freeze(axis_sat[:3], R, prm.fully_actuated)
    if clamped and prm.freeze:
        i_p = st.i_p  # conditional integration: hold while a controller-side clamp acts
    else:
        i_p = st.i_p + prm.dt * e
        if freeze_p is not None:
            i_p = np.where(freeze_p, st.i_p, i_p)
    i_p = _bound(i_p, prm.ip_max)
    rpy = R_to_euler_zyx(R)
    e_att = rpy_d - rpy
    e_att[2] = wrap(float(e_att[2]))
    W = euler_rate_matrix(rpy[0], rpy[1])
    w_c = W @ (prm.k_att * e_att)  # attitude P -> body-rate command
    e_w = w_c - w
    w_prev = st.w_prev if st.started else w
    d = st.d + prm.alpha_d * ((w - w_prev) / prm.dt - st.d)  # filtered measured angular acceleration
    u = prm.kp_r * e_w + prm.ki_r * st.i_r - prm.kd_r * d  # rate PID [rad/s^2]
    Jw = prm.J @ w
    M_B = prm.J @ u
    if prm.gyro:
        M_B = M_B + cross(w, Jw)
    i_r = st.i_r + prm.dt * e_w
    if prm.freeze and axis_sat is not None and axis_sat[3:6].any():
        i_r = np.where(axis_sat[3:6], st.i_r, i_r)
    i_r = _bound(i_r, prm.ir_max)
    return f_B, M_B, PIDState(i_p, i_r, w, d, True), PIDDiag(F, rpy_d, w_c, st.i_p, st.i_r)


class PID:
    """Cascaded PID baseline for either platform (a UAV controller of ``DecoupledController``).

    Parameters
    ----------
    model : Platform or Multirotor
        Nominal model (``mass``, ``J``, ``fully_actuated``, rotor limits).
    gains : PIDGains, optional
    dt : float
        Control period [s].
    g : float, optional
        Gravity [m/s^2]; default the platform's.
    """

    name = "pid"

    def __init__(self, model, gains: Optional[PIDGains] = None, *, dt: float, g: Optional[float] = None):
        dt = check_dt(dt)
        uav, g = uav_model(model, g)
        gains = PIDGains() if gains is None else gains
        if not isinstance(gains, PIDGains):
            raise TypeError(f"gains: expected PIDGains or None, got {type(gains).__name__}")
        self.gains = gains
        self.uav = uav
        a = lambda x: np.array(x, dtype=float)  # noqa: E731
        with np.errstate(divide="ignore"):
            ip_max = np.where(a(gains.pos_ki) > 0, a(gains.pos_i_max) / a(gains.pos_ki), np.inf)
            ir_max = np.where(a(gains.rate_ki) > 0, a(gains.rate_i_max) / a(gains.rate_ki), np.inf)
        tau_d = 1.0 / (2.0 * math.pi * gains.d_cutoff_hz)
        m = float(uav.mass)
        f_max = float(np.sum(np.asarray(uav.T_max) * np.maximum(np.asarray(uav.axes)[:, 2], 0.0)))
        self.dt = float(dt)
        self.params = PIDParams(
            m=m, g=float(g), J=np.array(uav.J, dtype=float), fully_actuated=bool(uav.fully_actuated),
            kp=a(gains.pos_kp), ki=a(gains.pos_ki), kd=a(gains.pos_kd), ip_max=ip_max, k_att=a(gains.att_kp),
            kp_r=a(gains.rate_kp), ki_r=a(gains.rate_ki), kd_r=a(gains.rate_kd), ir_max=ir_max,
            alpha_d=min(1.0, self.dt / tau_d), gyro=bool(gains.gyro_compensation),
            freeze=bool(gains.freeze_on_saturation), dt=self.dt, f_max=f_max,
            az_min=gains.az_min_ratio * m * float(g), tan_tilt_max=math.tan(math.radians(gains.tilt_max_deg)),
        )
        self._psi_ref = np.zeros(3)
        self.reset()

    @property
    def state(self) -> PIDState:
        return self._st

    def reset(self) -> None:
        """Restore the integrators and the derivative filter."""
        self._st = PIDState.initial()
        self._diag = None

    def update(self, t: float, meas: Measurement, ref: Reference) -> tuple[np.ndarray, np.ndarray]:
        sat = saturation_mask(meas)
        rpy_ref = attitude_target(ref, self.params.fully_actuated, self._psi_ref)
        f_B, M_B, self._st, self._diag = pid_step(self.params, self._st, meas.p_W, meas.v_W, meas.R_WB,
                                                  meas.w_B, sat, ref.p, ref.v, ref.a, rpy_ref)
        return f_B, M_B

    def log_values(self) -> dict[str, np.ndarray]:
        """``F`` [N] desired force, ``rpy_d`` [rad], ``omega_c`` [rad/s] rate command, integrals
        ``i_p`` [m s], ``i_r`` [rad]."""
        d = self._diag
        if d is None:
            z = np.zeros(3)
            return {"F": z, "rpy_d": z, "omega_c": z, "i_p": z, "i_r": z}
        return {"F": d.F, "rpy_d": d.rpy_d, "omega_c": d.w_c, "i_p": d.i_p, "i_r": d.i_r}
