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

The law is the pure function :func:`pid_step`; :class:`PID` keeps its state. The same law on packed
arrays is :func:`pid_packed_step` (what a compiled whole-loop kernel calls, and the class's compiled
path through :data:`PID_KERNEL`).
"""

from __future__ import annotations

import math
from typing import Annotated, NamedTuple, Optional

import numpy as np
from pydantic import Field

from .. import _jit
from .._jit import get3, jitable, kernel, some
from ..config import Strict
from ..geometry import as_floats as _v  # arrays in, floats computed on
from ..geometry import euler_zyx_of
from ..layout import Layout
from ..references.base import Reference
from ..references.library import REF_OUT
from .base import FloatParamsCache, Measurement, attitude_target, check_dt, saturation_mask, uav_model
from .laws_asmc import FREEZE_COUPLING, _clamp_force_t, _euler_rates_t, _sat_row_sum, desired_roll_pitch, wrap

Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
PosVec3 = tuple[Positive, Positive, Positive]
NonNegVec3 = tuple[NonNeg, NonNeg, NonNeg]


class PIDGains(Strict):
    """Gains of the cascaded PID, per axis (x, y, z / roll, pitch, yaw).

    Defaults: position ``s^3 + k_d s^2 + k_p s + k_i = (s + 5)^3`` (the triple pole of ASMC's Table D
    position loop); attitude P 13.3 s^-1 (yaw 5); rate loop ``50 s^-1`` P with a slow integrator
    (roll/pitch), giving attitude poles near ``-24 +- 10j`` rad/s, about five times the position
    bandwidth. The gains are accelerations per unit error (the law multiplies by the nominal mass and
    inertia), so these poles hold on any UAV. The integrator bound ``pos_i_max`` (about g / 2) covers a
    weight the nominal model misses by up to half (a 20 % mass error and an arm the UAV model leaves
    out ask about 0.3 g): a lower bound leaves a steady offset ``(bias - pos_i_max) / k_p`` (docs/findings.md).
    """

    pos_kp: PosVec3 = (75.0, 75.0, 75.0)  # 1/s^2, 3 p^2 for the triple pole p = 5 1/s
    pos_ki: NonNegVec3 = (125.0, 125.0, 125.0)  # 1/s^3, p^3
    pos_kd: PosVec3 = (15.0, 15.0, 15.0)  # 1/s, 3 p
    pos_i_max: PosVec3 = (5.0, 5.0, 5.0)  # m/s^2, bound on |k_i int e| (about g / 2)
    att_kp: PosVec3 = (13.3, 13.3, 5.0)  # 1/s, Euler error -> rate command
    rate_kp: PosVec3 = (50.0, 50.0, 16.7)  # 1/s
    rate_ki: NonNegVec3 = (111.0, 111.0, 27.8)  # 1/s^2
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


@jitable
def _bound3(x, b):
    """``x`` projected on ``|x_i| <= b_i`` (3-sequences; a 3-tuple out)."""
    return min(max(x[0], -b[0]), b[0]), min(max(x[1], -b[1]), b[1]), min(max(x[2], -b[2]), b[2])


@jitable
def pid_step(prm: PIDParams, st: PIDState, p, v, R, w, axis_sat, p_d, v_d, a_d, rpy_ref):
    """One control period of the cascaded PID; arguments and returns as
    :func:`~aeroarm.controllers.laws_asmc.uav_asmc_step` (``axis_sat`` None when nothing is saturated).

    Computed on floats and 3-tuples (a kernel compiles it as it is; the Python path takes ``prm`` as
    lists, :func:`~aeroarm.controllers.base.float_params`)."""
    p, v, w, p_d, v_d, a_d, Rr = _v(p), _v(v), _v(w), _v(p_d), _v(v_d), _v(a_d), _v(R)
    kp, ki, kd, i_p0, i_r0 = _v(prm.kp), _v(prm.ki), _v(prm.kd), _v(st.i_p), _v(st.i_r)
    m = prm.m
    e = (p[0] - p_d[0], p[1] - p_d[1], p[2] - p_d[2])
    ed = (v[0] - v_d[0], v[1] - v_d[1], v[2] - v_d[2])
    a_c = (a_d[0] - kd[0] * ed[0] - kp[0] * e[0] - ki[0] * i_p0[0],  # position PID + feedforward
           a_d[1] - kd[1] * ed[1] - kp[1] * e[1] - ki[1] * i_p0[1],
           a_d[2] - kd[2] * ed[2] - kp[2] * e[2] - ki[2] * i_p0[2])
    F = (m * a_c[0], m * a_c[1], m * a_c[2] + m * prm.g)  # F = m (a_c + g e3)
    F, clamped = _clamp_force_t(F, prm.az_min, prm.tan_tilt_max)  # A.2 safety clamps
    psi_ref = float(rpy_ref[2])
    if prm.fully_actuated:
        f_B = (Rr[0][0] * F[0] + Rr[1][0] * F[1] + Rr[2][0] * F[2],  # f = R^T F
               Rr[0][1] * F[0] + Rr[1][1] * F[1] + Rr[2][1] * F[2],
               Rr[0][2] * F[0] + Rr[1][2] * F[1] + Rr[2][2] * F[2])
        rpy_d = (float(rpy_ref[0]), float(rpy_ref[1]), psi_ref)
    else:
        f = F[0] * Rr[0][2] + F[1] * Rr[1][2] + F[2] * Rr[2][2]  # f = F^T R e3
        if f > prm.f_max or f < 0.0:
            f, clamped = min(max(f, 0.0), prm.f_max), True
        f_B = (0.0, 0.0, f)
        phi_d, theta_d = desired_roll_pitch(F, psi_ref)  # spec A.4
        rpy_d = (phi_d, theta_d, psi_ref)
    fp0 = fp1 = fp2 = False  # position axes whose integrator is held (allocation saturation, A.7)
    fo0 = fo1 = fo2 = False  # moment axes whose integrator is held
    if prm.freeze and axis_sat is not None:
        sa = some(axis_sat)
        sat = [bool(sa[k]) for k in range(6)]
        if prm.fully_actuated:  # laws_asmc.position_freeze: axis i when sum_k sat_k |R_ik| > FREEZE_COUPLING
            fp0 = _sat_row_sum(Rr[0], sat) > FREEZE_COUPLING
            fp1 = _sat_row_sum(Rr[1], sat) > FREEZE_COUPLING
            fp2 = _sat_row_sum(Rr[2], sat) > FREEZE_COUPLING
        else:
            fp0 = fp1 = fp2 = sat[2]
        fo0, fo1, fo2 = sat[3], sat[4], sat[5]
    dt = prm.dt
    if clamped and prm.freeze:
        i_p = i_p0  # conditional integration: hold while a controller-side clamp acts
    else:
        i_p = (i_p0[0] if fp0 else i_p0[0] + dt * e[0], i_p0[1] if fp1 else i_p0[1] + dt * e[1],
               i_p0[2] if fp2 else i_p0[2] + dt * e[2])
    i_p = _bound3(i_p, _v(prm.ip_max))
    rpy = euler_zyx_of(Rr)
    k_att = _v(prm.k_att)
    e_att = (k_att[0] * (rpy_d[0] - rpy[0]), k_att[1] * (rpy_d[1] - rpy[1]), k_att[2] * wrap(rpy_d[2] - rpy[2]))
    w_c = _euler_rates_t(rpy[0], rpy[1], e_att)  # attitude P -> body-rate command, W(Phi) K e
    e_w = (w_c[0] - w[0], w_c[1] - w[1], w_c[2] - w[2])
    w_prev = _v(st.w_prev) if st.started else w
    d0, al = _v(st.d), prm.alpha_d
    d = (d0[0] + al * ((w[0] - w_prev[0]) / dt - d0[0]),  # filtered measured angular acceleration
         d0[1] + al * ((w[1] - w_prev[1]) / dt - d0[1]),
         d0[2] + al * ((w[2] - w_prev[2]) / dt - d0[2]))
    kp_r, ki_r, kd_r = _v(prm.kp_r), _v(prm.ki_r), _v(prm.kd_r)
    u = (kp_r[0] * e_w[0] + ki_r[0] * i_r0[0] - kd_r[0] * d[0],  # rate PID [rad/s^2]
         kp_r[1] * e_w[1] + ki_r[1] * i_r0[1] - kd_r[1] * d[1],
         kp_r[2] * e_w[2] + ki_r[2] * i_r0[2] - kd_r[2] * d[2])
    (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = _v(prm.J)
    M_B = (j00 * u[0] + j01 * u[1] + j02 * u[2], j10 * u[0] + j11 * u[1] + j12 * u[2],
           j20 * u[0] + j21 * u[1] + j22 * u[2])  # J u
    if prm.gyro:
        w0, w1, w2 = w
        Jw = (j00 * w0 + j01 * w1 + j02 * w2, j10 * w0 + j11 * w1 + j12 * w2, j20 * w0 + j21 * w1 + j22 * w2)
        M_B = (M_B[0] + (w1 * Jw[2] - w2 * Jw[1]), M_B[1] + (w2 * Jw[0] - w0 * Jw[2]),
               M_B[2] + (w0 * Jw[1] - w1 * Jw[0]))  # + w x J w
    i_r = (i_r0[0] if fo0 else i_r0[0] + dt * e_w[0], i_r0[1] if fo1 else i_r0[1] + dt * e_w[1],
           i_r0[2] if fo2 else i_r0[2] + dt * e_w[2])
    i_r = _bound3(i_r, _v(prm.ir_max))
    st_next = PIDState(np.array(i_p), np.array(i_r), np.array(w), np.array(d), True)
    diag = PIDDiag(np.array(F), np.array(rpy_d), np.array(w_c), np.array(i_p0), np.array(i_r0))
    return np.array(f_B), np.array(M_B), st_next, diag


# -- the packed path: pid_step on flat arrays, one signature for every UAV controller ------------------
#: The packed parameters, state and outputs of :func:`pid_packed_step` (:mod:`aeroarm.layout`). The
#: outputs: the command, then the logged values in the order of :meth:`PID.log_values`.
PID_PARAMS = Layout(PIDParams, name="pid_params", m=(), g=(), J=(3, 3), fully_actuated="bool", kp=3, ki=3, kd=3,
                    ip_max=3, k_att=3, kp_r=3, ki_r=3, kd_r=3, ir_max=3, alpha_d=(), gyro="bool", freeze="bool",
                    dt=(), f_max=(), az_min=(), tan_tilt_max=())
PID_STATE = Layout(PIDState, name="pid_state", i_p=3, i_r=3, w_prev=3, d=3, started="bool")
PID_OUT = Layout(name="pid_out", f_B=3, M_B=3, F=3, rpy_d=3, omega_c=3, i_p=3, i_r=3)
#: The logged values (log name, output field), in the order of :meth:`PID.log_values`.
_LOGGED = (("F", "F"), ("rpy_d", "rpy_d"), ("omega_c", "omega_c"), ("i_p", "i_p"), ("i_r", "i_r"))
_LOG_INDEX = PID_OUT.indices(*(key for _, key in _LOGGED))
_F_B, _M_B = PID_OUT.slice("f_B"), PID_OUT.slice("M_B")
_read_params, _read_state, _write_state = PID_PARAMS.reader(), PID_STATE.reader(), PID_STATE.writer()
_write_out = PID_OUT.writer()
# Where the PID reads its reference in a REF_OUT record (fields before the joints': the same for every n).
_R_P, _R_V, _R_A, _R_PSI, _R_RPY = (REF_OUT.offset(k) for k in ("p", "v", "a", "psi", "rpy"))
assert REF_OUT.offset("rpy", 0) == REF_OUT.offset("rpy", 7)
_REF_SIZE = REF_OUT.size(0)  # the record of a platform without joints holds every field the PID reads


@jitable
def _any_set(flags) -> bool:
    for k in range(flags.shape[0]):
        if flags[k]:
            return True
    return False


@jitable
def pid_packed_step(Pa, Sa, t, p, v, R, w, f_app, M_app, axis_sat, ref, out):
    """:func:`pid_step` on packed arrays: parameters ``Pa`` (:data:`PID_PARAMS`), state ``Sa``
    (:data:`PID_STATE`, updated in place), the measurement ``p, v, R, w`` (inertial position [m] and
    velocity [m/s], attitude body to inertial, body rate [rad/s]), the wrench applied over the last
    period ``f_app, M_app`` (unused by the PID, which has no observer), the allocation's saturated axes
    of the last period ``axis_sat`` (6,) bool, the reference ``ref`` (a :data:`REF_OUT` record) and
    ``t`` [s] (unused). ``out`` receives :data:`PID_OUT`: ``f_B`` [N], ``M_B`` [N m], then the logged
    values. The attitude target: the reference's ``rpy`` (fully actuated) or only its heading ``psi``."""
    prm = _read_params(Pa, 0)
    sat = axis_sat if _any_set(axis_sat) else None
    if prm.fully_actuated:
        rpy_ref = (ref[_R_RPY], ref[_R_RPY + 1], ref[_R_RPY + 2])
    else:
        rpy_ref = (0.0, 0.0, ref[_R_PSI])  # (controllers.base.attitude_target)
    f_B, M_B, nxt, d = pid_step(prm, _read_state(Sa, 0), p, v, R, w, sat, get3(ref, _R_P), get3(ref, _R_V),
                                get3(ref, _R_A), rpy_ref)
    _write_state(Sa, nxt, 0)
    _write_out(out, (f_B, M_B, d.F, d.rpy_d, d.w_c, d.i_p, d.i_r), 0)


@kernel("vbfvvmvvvsvb")
def PID_KERNEL(Pa, Sa, t, p, v, R, w, f_app, M_app, axis_sat, ref, out):
    """:func:`pid_packed_step` as a kernel (the PID's compiled path, and the tests')."""
    pid_packed_step(Pa, Sa, t, p, v, R, w, f_app, M_app, axis_sat, ref, out)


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

    #: True: the compiled kernel, False: the Python law, None: as :data:`aeroarm._jit.ENABLED` at reset.
    compiled: bool | None = None

    @property
    def state(self) -> PIDState:
        """The integrators and the derivative filter after the last period."""
        return PID_STATE.unpack(self._Sa) if self._compiled else self._st

    def reset(self) -> None:
        """Restore the integrators and the derivative filter."""
        self._compiled = _jit.resolve(self.compiled)
        self._st = PIDState.initial()
        self._diag = None
        self._floats = FloatParamsCache()
        self._packed_of = None
        self._o = None
        if self._compiled:
            self._kernel = PID_KERNEL.get()
            self._Sa = PID_STATE.pack(self._st)
            self._ref = np.zeros(_REF_SIZE)
            self._buf = np.zeros(PID_OUT.size())

    def packed(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(Pa, Sa, log_index)`` for :func:`pid_packed_step`: the parameters (:data:`PID_PARAMS`), the
        state now (:data:`PID_STATE`, a copy) and the entries of :data:`PID_OUT` that
        :meth:`log_values` gives, in its order (flattened)."""
        return PID_PARAMS.pack(self.params), PID_STATE.pack(self.state), _LOG_INDEX.copy()

    def update(self, t: float, meas: Measurement, ref: Reference) -> tuple[np.ndarray, np.ndarray]:
        if self._compiled:
            prm = self.params
            if self._packed_of is not prm:
                self._Pa, self._packed_of = PID_PARAMS.pack(prm), prm
            r = self._ref  # the fields of the reference the PID reads, as a REF_OUT record
            r[_R_P:_R_P + 3] = ref.p
            r[_R_V:_R_V + 3] = ref.v
            r[_R_A:_R_A + 3] = ref.a
            r[_R_PSI] = ref.psi
            r[_R_RPY:_R_RPY + 3] = ref.rpy
            args = (self._Pa, self._Sa, t, meas.p_W, meas.v_W, meas.R_WB, meas.w_B, meas.applied_f_B,
                    meas.applied_M_B, meas.axis_saturated, r, self._buf)
            PID_KERNEL.call(self._kernel, args)
            o = self._o = self._buf.copy()  # this period's outputs (the buffer is the next period's)
            return o[_F_B], o[_M_B]
        sat = saturation_mask(meas)
        rpy_ref = attitude_target(ref, self.params.fully_actuated, self._psi_ref)
        f_B, M_B, self._st, self._diag = pid_step(self._floats(self.params), self._st, meas.p_W, meas.v_W,
                                                  meas.R_WB, meas.w_B, sat, ref.p, ref.v, ref.a, rpy_ref)
        return f_B, M_B

    def log_vector(self) -> np.ndarray:
        """The values of :meth:`log_values` in one array, in their order (what the log stores)."""
        if self._compiled and self._o is not None:
            return self._o[_LOG_INDEX]
        return np.concatenate(list(self.log_values().values()))

    def log_values(self) -> dict[str, np.ndarray]:
        """``F`` [N] desired force, ``rpy_d`` [rad], ``omega_c`` [rad/s] rate command, integrals
        ``i_p`` [m s], ``i_r`` [rad]."""
        if self._compiled and self._o is not None:
            o = self._o
            return {name: o[PID_OUT.slice(key)] for name, key in _LOGGED}
        d = self._diag
        if d is None:
            z = np.zeros(3)
            return {"F": z, "rpy_d": z, "omega_c": z, "i_p": z, "i_r": z}
        return {"F": d.F, "rpy_d": d.rpy_d, "omega_c": d.w_c, "i_p": d.i_p, "i_r": d.i_r}
