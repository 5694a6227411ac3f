"""NDOBC for the UAV (spec Part 1 D, paper eqs. 20-32) and Lee's geometric SE(3) baseline.

:class:`NDOBC` is the paper's controller: the position loop (20) with a nonlinear disturbance
observer for ``Delta_p`` (22)-(23), the desired attitude (24)-(25), the moment law (28) and an
attitude observer for ``Delta_o`` (29)-(30). The law that applies follows from the platform:
parallel rotors (under-actuated) command a thrust ``f = A^T R e3`` (21) and track ``R_d`` built
from ``A``; tilted rotors (fully actuated) command the body force ``R^T A`` (31) and hold the
attitude of the reference's ``rpy`` (level by default).

:class:`Geometric` is Lee, Leok & McClamroch (CDC 2010) without observers: the same loop with
``Delta_hat = 0`` written with Lee's gains ``k_x = k1 k2``, ``k_v = m k1 + k2`` (D.1).

Both are UAV controllers for :class:`~aeroarm.controllers.composite.DecoupledController`:
``reset()``, ``update(t, meas, ref) -> (f_B, M_B)``, ``log_values()``. The per-step law is the pure
function :func:`~aeroarm.controllers.laws_ndob.uav_step`; these classes hold its state.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, NamedTuple, Optional, Union

import numpy as np
from pydantic import Field, NonNegativeFloat, PositiveFloat, model_validator

from .. import _jit
from ..config import Strict
from ..errors import ConfigError
from ..geometry import R_to_euler_zyx, R_to_quat
from . import laws_ndob as laws
from .base import FloatParamsCache, Measurement, check_dt, uav_model

#: Forward-Euler observers need ``dt * lambda_max <= EULER_MAX`` (spec D.4, E).
EULER_MAX = 0.2
#: The vertical force demand is kept above this fraction of ``m g`` (under-actuated guard).
AZ_MIN_FRACTION = 0.1

Gain3 = Union[PositiveFloat, Annotated[list[PositiveFloat], Field(min_length=3, max_length=3)]]
NonNeg3 = Union[NonNegativeFloat, Annotated[list[NonNegativeFloat], Field(min_length=3, max_length=3)]]
Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
OmegaMode = Literal["analytic", "numeric", "ff"]
_OMEGA = {"analytic": laws.OMEGA_ANALYTIC, "numeric": laws.OMEGA_NUMERIC, "ff": laws.OMEGA_FF}


def _vec3(x) -> np.ndarray:
    return np.broadcast_to(np.asarray(x, dtype=float), (3,)).copy()


class AttitudeGainsMixin(Strict):
    """Attitude PD gains: explicit, or from per-axis natural frequency and damping and ``J``."""

    omega_n: Gain3 = [20.0, 20.0, 8.0]  # rad/s, attitude loop natural frequency per axis
    zeta: Gain3 = 0.9  # damping ratio per axis

    def _attitude_gains(self, J: np.ndarray, K_R, K_w) -> tuple[np.ndarray, np.ndarray]:
        if (K_R is None) != (K_w is None):
            raise ValueError("give both attitude gains or neither (then they follow from omega_n, zeta, J)")
        Jd = np.diag(J)
        wn, z = _vec3(self.omega_n), _vec3(self.zeta)
        if K_R is None:
            return Jd * wn**2, 2.0 * z * wn * Jd  # K_R = J w_n^2, K_w = 2 zeta w_n J
        return _vec3(K_R), _vec3(K_w)


LateralMode = Literal["level", "tilt"]


class LateralMixin(Strict):
    """The saturation-aware full pose of a fully actuated UAV (docs/controllers.md, "Saturation-aware full
    pose"). ``level`` (the paper, P31 / A.7): ``R_d`` from the reference (level by default) and the whole
    force demand asked of the rotors in the body frame. ``tilt``: where the lateral part of the demand
    exceeds ``f_lat_max = lateral_margin`` times the lateral force the rotors give in every direction at
    hover (:func:`lateral_limit`), ``b3d`` tilts toward the demand just enough that the rest fits
    (:func:`~aeroarm.controllers.laws_ndob.lateral_tilt`), yaw kept; level again when it fits."""

    lateral: LateralMode = "level"  # fully actuated: level (the paper) or tilt (saturation-aware full pose)
    lateral_margin: Annotated[float, Field(gt=0.0, le=1.0)] = 1.0  # fraction of the lateral authority used
    lateral_soft: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.2  # smooth-saturation width / f_lat_max


#: ``lateral_limit`` takes the slope of the lateral authority between the hover thrust and this multiple of it.
LATERAL_SLOPE_SPAN = 1.2


class LateralLimit(NamedTuple):
    """What ``lateral: tilt`` knows of the rotors (:func:`lateral_limit`); ``tilt`` False: level."""

    tilt: bool
    f_lat_max: float  # [N] in every body direction at the hover thrust f_hover, margin applied
    slope: float  # [N/N] d f_lat_max / d thrust, margin applied
    f_hover: float  # [N]


def lateral_limit(model, uav, g: float, gains: LateralMixin, field: str = "gains.lateral") -> LateralLimit:
    """The lateral force limit of ``lateral: tilt``: ``lateral_margin`` times
    :func:`~aeroarm.controllers.allocation.lateral_authority` (the least over the body directions) at the hover wrench ``w_h`` of the controller's
    model (a Platform's :meth:`static_hover_wrench`, else ``m g`` through the CoM), and its slope in the thrust
    (the secant to ``LATERAL_SLOPE_SPAN w_h``: the law evaluates the limit at the thrust it asks for, as a
    heavier or disturbed UAV needs more). ``tilt`` on an under-actuated UAV, or on a layout without lateral
    authority, is refused (ConfigError naming ``field``)."""
    if gains.lateral == "level":
        return LateralLimit(False, 0.0, 0.0, 0.0)
    if not uav.fully_actuated:
        raise ConfigError(field, gains.lateral, "level on an under-actuated UAV (its attitude follows the thrust)")
    from .allocation import lateral_authority

    hover = getattr(model, "static_hover_wrench", None)
    w = np.asarray(hover(), dtype=float) if hover is not None else np.array([0.0, 0.0, uav.mass * g, 0.0, 0.0, 0.0])
    a0 = float(np.min(lateral_authority(uav, w, laws.N_LAT)))  # the least over the body directions
    a1 = float(np.min(lateral_authority(uav, LATERAL_SLOPE_SPAN * w, laws.N_LAT)))
    if not a0 > 0.0:
        raise ConfigError(field, gains.lateral, "level: the rotors give no lateral force at hover")
    f_hover = float(np.linalg.norm(w[:3]))
    k = gains.lateral_margin
    slope = min(0.0, (a1 - a0) / ((LATERAL_SLOPE_SPAN - 1.0) * f_hover))  # never more room with more thrust
    return LateralLimit(True, k * a0, k * slope, f_hover)


class NDOBCGains(AttitudeGainsMixin, LateralMixin):
    """NDOBC gains (spec Part 2 Table D ``ndobc.pos``, ``ndobc.att``; Part 1 D names). Per axis.

    ``k2`` defaults to ``k2_over_m * m`` (Table D: ``8 m`` = 60 N s/m for 7.5 kg). ``K_R``,
    ``K_omega`` default to ``J omega_n^2`` and ``2 zeta omega_n J`` (Table D: [144, 144, 39.7] N m/rad,
    [12.96, 12.96, 8.93] N m s/rad). ``c`` defaults to ``lambda_min(J) / c_time`` (Table D: 1.0 kg m^2/s):
    with the attitude gains proportional to ``J``, the D.4 bound on ``c`` is proportional to ``J`` too,
    so the rule keeps ``c`` at the same fraction of its bound (0.38 for the paper's ``J``) on any UAV.
    Per-axis closed-loop poles of the fully actuated position loop:
    ``-k1`` and the roots of ``s^2 + (k2/m + K_dp) s + (k2 K_dp + beta_p)/m`` (D.1).
    """

    k1: Gain3 = 4.0  # 1/s
    k2: Optional[Gain3] = None  # N s/m; None -> k2_over_m * m
    k2_over_m: PositiveFloat = 8.0  # 1/s, rule for k2
    K_dp: Gain3 = 20.0  # 1/s, position observer gain (paper k_p)
    beta_p: NonNeg3 = 1.0  # N/m (Delta_hat_p rate per unit e), cross-term weight (0: pure Chen NDOB)
    K_R: Optional[Gain3] = None  # N m/rad
    K_omega: Optional[Gain3] = None  # N m s/rad
    K_do: Gain3 = 40.0  # 1/s, attitude observer gain (paper k_o)
    beta_o: NonNeg3 = 1.0  # N m/rad, cross-term weight (0: pure Chen NDOB)
    c: Optional[NonNegativeFloat] = None  # kg m^2/s, paper k_3 (D.4 bound checked); None -> lambda_min(J) / c_time
    c_time: PositiveFloat = 0.36  # s, rule for c: c J^-1 = 1/c_time on the lightest axis (Table D: 0.36/0.36 = 1)
    omega_d: OmegaMode = "analytic"  # desired body rate: analytic (D.2 steps 1-4), numeric, ff
    numeric_tau: Optional[PositiveFloat] = None  # s, filter time constant of `numeric`; None -> 3 dt
    tilt_max_deg: Annotated[float, Field(gt=0.0, lt=90.0)] = 35.0  # deg, clip of the tilt of A
    Delta_p_hat0: Vec3 = [0.0, 0.0, 0.0]  # N, initial estimate (e.g. a known arm weight), inertial
    Delta_o_hat0: Vec3 = [0.0, 0.0, 0.0]  # N m, initial estimate, body frame

    @model_validator(mode="after")
    def _pairs(self):
        if (self.K_R is None) != (self.K_omega is None):
            raise ValueError("give both K_R and K_omega or neither")
        return self


class GeometricGains(AttitudeGainsMixin, LateralMixin):
    """Gains of Lee's geometric controller; the defaults equal NDOBC's loop without observers.

    ``k_x`` and ``k_v`` default to ``k1 k2 = 32 m`` [N/m] and ``m k1 + k2 = 12 m`` [N s/m] (NDOBC's
    ``k1 = 4``, ``k2 = 8 m``; D.1); ``k_R``, ``k_Omega`` to ``J omega_n^2``, ``2 zeta omega_n J``.
    """

    k_x: Optional[Gain3] = None  # N/m
    k_v: Optional[Gain3] = None  # N s/m
    k_x_over_m: PositiveFloat = 32.0  # 1/s^2, rule for k_x
    k_v_over_m: PositiveFloat = 12.0  # 1/s, rule for k_v
    k_R: Optional[Gain3] = None  # N m/rad
    k_Omega: Optional[Gain3] = None  # N m s/rad
    omega_d: OmegaMode = "analytic"
    numeric_tau: Optional[PositiveFloat] = None  # s; None -> 3 dt
    tilt_max_deg: Annotated[float, Field(gt=0.0, lt=90.0)] = 35.0

    @model_validator(mode="after")
    def _pairs(self):
        if (self.k_R is None) != (self.k_Omega is None):
            raise ValueError("give both k_R and k_Omega or neither")
        return self


def c_bound(K_R, K_w, J: np.ndarray) -> float:
    """Upper bound on ``c`` of D.4 with the smallest gains (``W > 0`` and ``V_o > 0``)."""
    kR, kw = float(np.min(K_R)), float(np.min(K_w))
    lam = np.linalg.eigvalsh(J)
    lm, lM = float(lam[0]), float(lam[-1])
    return min(kw, 4.0 * kw * kR * lm**2 / (kw**2 * lM + 4.0 * kR * lm**2), math.sqrt(kR * lm))


class _UAVController:
    """Shared machinery: state handling around :func:`laws.uav_step`.

    With :data:`aeroarm._jit.ENABLED` (the default when Numba is installed) the step runs as the
    compiled :data:`laws.UAV_KERNEL` on packed parameters and state; otherwise as the Python law.
    Both run the same source and give the same bits (tests). ``compiled`` may be set per instance
    before :meth:`reset`.
    """

    name = "uav"
    P: laws.UAVParams
    #: True: the compiled kernel, False: the Python law, None: as :data:`aeroarm._jit.ENABLED` at reset.
    compiled: bool | None = None

    def reset(self) -> None:
        """Restore the initial state (observers, guards, filters)."""
        self._compiled = _jit.resolve(self.compiled)
        self._S = laws.uav_initial_state()
        self._out: laws.UAVOut | None = None
        self._floats = FloatParamsCache()
        self._packed_of = None
        self._o = None
        if self._compiled:
            self._kernel = laws.UAV_KERNEL.get()
            self._Sa = laws.pack_uav_state(self._S)
            self._buf = np.zeros(laws.UAV_OUT.size())

    @property
    def S(self) -> laws.UAVState:
        """The internal state after the last step."""
        return laws.unpack_uav_state(self._Sa) if self._compiled else self._S

    @property
    def out(self) -> laws.UAVOut | None:
        """What the last step produced (None before the first)."""
        if self._compiled:
            return None if self._o is None else laws.unpack_uav_out(self._o)
        return self._out

    def update(self, t: float, meas: Measurement, ref) -> tuple[np.ndarray, np.ndarray]:
        if self._compiled:
            P = self.P
            if self._packed_of is not P:
                self._Pa, self._packed_of = laws.pack_uav_params(P), P
            args = (self._Pa, self._Sa, meas.p_W, meas.v_W, meas.R_WB, meas.w_B, meas.applied_f_B, meas.applied_M_B,
                    ref.p, ref.v, ref.a, ref.j, ref.s, ref.psi, ref.psi_d, ref.psi_dd, ref.rpy, ref.rpy_d, ref.rpy_dd,
                    self._buf)
            laws.UAV_KERNEL.call(self._kernel, args)
            o = self._o = self._buf.copy()  # this step's outputs (the buffer is the next step's)
            return o[_F_B], o[_M_B]
        r = (ref.p, ref.v, ref.a, ref.j, ref.s, ref.psi, ref.psi_d, ref.psi_dd,
             ref.rpy, ref.rpy_d, ref.rpy_dd)
        x = (meas.p_W, meas.v_W, meas.R_WB, meas.w_B)
        f_B, M_B, self._S, self._out = laws.uav_step(self._floats(self.P), self._S, x,
                                                     (meas.applied_f_B, meas.applied_M_B), r)
        return f_B, M_B

    def log_vector(self) -> np.ndarray:
        """The values of :meth:`log_values` in one array, in their order (what the log stores)."""
        if self._compiled and self._o is not None:
            return self._o[_LOG_INDEX]
        return np.concatenate(list(self.log_values().values()))

    def log_values(self) -> dict[str, np.ndarray]:
        """Estimates, desired attitude (ZYX rpy and quaternion xyzw), desired rate and errors."""
        if self._compiled and self._o is not None:
            o = self._o
            return {name: o[laws.UAV_OUT.slice(key)] for name, key in _LOGGED}
        o = self._out
        if o is None:
            z = np.zeros(3)
            return {"Delta_p_hat": z, "Delta_o_hat": z, "rpy_d": z, "quat_d": np.array([0.0, 0.0, 0.0, 1.0]),
                    "omega_d": z, "e_R": z, "e_omega": z, "e_p": z}
        return {"Delta_p_hat": o.Dp_hat, "Delta_o_hat": o.Do_hat, "rpy_d": R_to_euler_zyx(o.R_d),
                "quat_d": R_to_quat(o.R_d), "omega_d": o.w_d, "e_R": o.e_R, "e_omega": o.e_w, "e_p": o.e_P}


#: The logged values (log name, output field), in their order; where they lie in the compiled step's outputs.
_LOGGED = (("Delta_p_hat", "Dp_hat"), ("Delta_o_hat", "Do_hat"), ("rpy_d", "rpy_d"), ("quat_d", "quat_d"),
           ("omega_d", "w_d"), ("e_R", "e_R"), ("e_omega", "e_w"), ("e_p", "e_P"))
_LOG_INDEX = laws.UAV_OUT.indices(*(key for _, key in _LOGGED))
_F_B, _M_B = laws.UAV_OUT.slice("f_B"), laws.UAV_OUT.slice("M_B")


class NDOBC(_UAVController):
    """The paper's NDOB-based controller of the UAV (spec Part 1 D.1-D.4; P31-P32 when fully actuated).

    Parameters
    ----------
    model : Platform or Multirotor
        The controller's *nominal* UAV: ``mass`` [kg], ``J`` (3, 3) [kg m^2] and
        ``fully_actuated`` (which law applies). A Platform also gives ``g``.
    gains : NDOBCGains, optional
        Table D defaults if omitted.
    dt : float
        Controller period [s]; the observers are integrated by forward Euler at this period.
    g : float, optional
        Gravity [m/s^2] (default: the platform's, else 9.81).

    Raises
    ------
    ConfigError (a ValueError)
        If ``dt * K_dp`` or ``dt * K_do`` exceeds 0.2 (explicit Euler), or ``c`` breaks the D.4 bound.
    """

    name = "ndobc"

    def __init__(self, model, gains: NDOBCGains | None = None, *, dt: float, g: float | None = None):
        uav, g = uav_model(model, g)
        gains = NDOBCGains() if gains is None else gains
        dt = check_dt(dt)
        m = float(uav.mass)
        J = np.array(uav.J, dtype=float)
        k1 = _vec3(gains.k1)
        k2 = _vec3(gains.k2) if gains.k2 is not None else _vec3(gains.k2_over_m * m)
        K_dp, K_do = _vec3(gains.K_dp), _vec3(gains.K_do)
        K_R, K_w = gains._attitude_gains(J, gains.K_R, gains.K_omega)
        for name, K in (("K_dp", K_dp), ("K_do", K_do)):
            if dt * float(np.max(K)) > EULER_MAX:
                raise ConfigError(f"gains.{name}", float(np.max(K)),
                                  f"dt * {name} <= {EULER_MAX} for forward Euler (dt = {dt:g} s, so "
                                  f"{name} <= {EULER_MAX / dt:g} 1/s)")
        beta_o = _vec3(gains.beta_o)
        lam_min = float(np.linalg.eigvalsh(J)[0])
        c = float(gains.c) if gains.c is not None else lam_min / gains.c_time  # rule: c J^-1 ~ 1/c_time
        if np.any(beta_o > 0.0):
            cb = c_bound(K_R, K_w, J)
            if c >= cb:
                if gains.c is not None:
                    raise ConfigError("gains.c", gains.c,
                                      f"c < {cb:.4g} kg m^2/s (D.4 bound with the smallest K_R, K_omega; "
                                      f"leave c out for the rule lambda_min(J) / c_time = {lam_min / gains.c_time:.4g})")
                raise ConfigError("gains.c_time", gains.c_time,
                                  f"c_time > {lam_min / cb:.4g} s, so that c = lambda_min(J) / c_time stays below "
                                  f"the D.4 bound {cb:.4g} kg m^2/s")
        self.gains = gains
        self.dt = dt
        self.fully_actuated = bool(uav.fully_actuated)
        tau_f = gains.numeric_tau if gains.numeric_tau is not None else 3.0 * dt
        #: The lateral force limit of ``lateral: tilt`` (:func:`lateral_limit`)
        self.lateral = lat = lateral_limit(model, uav, g, gains)
        self.P = laws.UAVParams(
            m=m, g=g, J=J, J_inv=np.linalg.inv(J), k1=k1, k2=k2, kx=k1 * k2, kv=m * k1 + k2,
            K_dp=K_dp, beta_p=_vec3(gains.beta_p), K_R=K_R, K_w=K_w, K_do=K_do, beta_o=beta_o,
            c=c,
            Dp0=np.array(gains.Delta_p_hat0, dtype=float), Do0=np.array(gains.Delta_o_hat0, dtype=float),
            dt=dt, fully_actuated=self.fully_actuated, observers=True, omega_mode=_OMEGA[gains.omega_d],
            tan_tilt=math.tan(math.radians(gains.tilt_max_deg)), Az_min=AZ_MIN_FRACTION * m * g,
            alpha_f=dt / (tau_f + dt), lateral_tilt=lat.tilt, f_lat_max=lat.f_lat_max, lateral_soft=float(gains.lateral_soft),
            f_lat_slope=lat.slope, f_hover=lat.f_hover,
        )
        self.reset()


class Geometric(_UAVController):
    """Lee, Leok & McClamroch (2010) geometric tracking on SE(3), z-up, without observers.

    ``A = m (a_d + g e3) - k_x e_P - k_v e_v``; thrust ``A^T R e3`` and ``R_d`` from ``A`` (parallel
    rotors) or body force ``R^T A`` with the reference's attitude (tilted rotors); moment (28) with
    ``Delta_hat_o = 0``. Same signature as :class:`NDOBC` (``dt`` is used by ``omega_d: numeric``).
    """

    name = "geometric"

    def __init__(self, model, gains: GeometricGains | None = None, *, dt: float, g: float | None = None):
        uav, g = uav_model(model, g)
        gains = GeometricGains() if gains is None else gains
        dt = check_dt(dt)
        m = float(uav.mass)
        J = np.array(uav.J, dtype=float)
        kx = _vec3(gains.k_x) if gains.k_x is not None else _vec3(gains.k_x_over_m * m)
        kv = _vec3(gains.k_v) if gains.k_v is not None else _vec3(gains.k_v_over_m * m)
        K_R, K_w = gains._attitude_gains(J, gains.k_R, gains.k_Omega)
        self.gains = gains
        self.dt = dt
        self.fully_actuated = bool(uav.fully_actuated)
        tau_f = gains.numeric_tau if gains.numeric_tau is not None else 3.0 * dt
        nan3 = np.full(3, np.nan)
        z = np.zeros(3)
        self.lateral = lat = lateral_limit(model, uav, g, gains)
        self.P = laws.UAVParams(
            m=m, g=g, J=J, J_inv=np.linalg.inv(J), k1=nan3, k2=nan3, kx=kx, kv=kv, K_dp=z, beta_p=z,
            K_R=K_R, K_w=K_w, K_do=z, beta_o=z, c=0.0, Dp0=z, Do0=z, dt=dt,
            fully_actuated=self.fully_actuated, observers=False, omega_mode=_OMEGA[gains.omega_d],
            tan_tilt=math.tan(math.radians(gains.tilt_max_deg)),
            Az_min=AZ_MIN_FRACTION * m * g, alpha_f=dt / (tau_f + dt), lateral_tilt=lat.tilt, f_lat_max=lat.f_lat_max,
            lateral_soft=float(gains.lateral_soft), f_lat_slope=lat.slope, f_hover=lat.f_hover,
        )
        self.reset()
