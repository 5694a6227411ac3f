"""Adaptive sliding-mode control (ASMC) of the UAV (spec Part 2 A; paper eqs. 38-58, as corrected).

The law itself is :func:`~aeroarm.controllers.laws_asmc.uav_asmc_step` (a pure function);
:class:`ASMC` keeps its state, restores it in :meth:`ASMC.reset` and calls the law once per
control period. Under-actuated (parallel rotors, A.1-A.6): desired force ``A``, thrust
``f = A^T R e3``, desired roll/pitch from ``A/|A|`` (A.4), outer attitude law (A.5) and attitude
ASMC (A.6). Fully actuated (A.7): body force ``f = R^T A``, ``Phi_d`` from the reference
(level by default). Which applies follows from ``uav.fully_actuated``.

Gains: :class:`ASMCPoles` (Table D rules evaluated with the controller's nominal mass and inertia;
the default) or :class:`ASMCGains` (explicit). Both carry the same options.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Optional, Union

import numpy as np
from pydantic import Discriminator, Field, Tag, model_validator

from .. import _jit
from ..references.base import Reference
from . import laws_asmc as _laws
from .base import FloatParamsCache, Measurement, attitude_target, check_dt, saturation_mask, uav_model
from .ndobc import LateralMixin, lateral_limit

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
PosVec3 = tuple[Positive, Positive, Positive]
NonNegVec3 = tuple[NonNeg, NonNeg, NonNeg]


class ASMCOptions(LateralMixin):
    """Options shared by :class:`ASMCPoles` and :class:`ASMCGains` (spec A.2-A.5, Table D)."""

    attitude_outer: Literal["consistent", "paper"] = "consistent"  # A.5; "paper" = eq. (48) literally
    thrust_mode: Literal["projection", "norm"] = "projection"  # A.2: f = A^T R e3, or |A|
    filter_wn: Positive = 40.0  # rad/s, command filters on Phi_d and w_d (A.5)
    filter_zeta: Positive = 1.0  # damping ratio of the command filters
    # Projection bounds |Delta_hat_p,i| [N], |Delta_hat_o,i| [N m]; None -> the rule of projection_bounds:
    # Table D's 30 N and 5 N m, raised to bound_accel_p * m and bound_accel_o * lambda_max(J) on heavier UAVs.
    bound_p: Optional[PosVec3] = None
    bound_o: Optional[PosVec3] = None
    bound_accel_p: Positive = 4.0  # m/s^2, rule for bound_p (4 * 7.5 kg = Table D's 30 N)
    bound_accel_o: Positive = 8.0  # rad/s^2, rule for bound_o (8 * 0.62 kg m^2 < Table D's 5 N m)
    projection: bool = True  # A.3 option (default on)
    # A.3 / C.3 anti-windup: hold Delta_hat on saturated axes, chi on saturated moment axes (beyond the
    # spec: without it chi winds up and the octorotor flips), Delta_hat_p while a clamp of A acts.
    freeze_on_saturation: bool = True
    k_s_p: NonNegVec3 = (0.0, 0.0, 0.0)  # N, boundary-layer gain (A.3 option; 0 = paper)
    eps_p: Positive = 0.1  # m/s, boundary-layer width
    k_s_o: NonNegVec3 = (0.0, 0.0, 0.0)  # N m
    eps_o: Positive = 0.1  # rad/s
    az_min_ratio: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.3  # A_z >= ratio * m g (A.2 clamp)
    tilt_max_deg: Annotated[float, Field(gt=0.0, lt=90.0)] = 35.0  # deg, angle(A, e3) (A.2 clamp)


class ASMCGains(ASMCOptions):
    """Explicit ASMC gains, per axis (diagonal matrices), spec A.1-A.6.

    lambda_p [1/s], k_v [N s/m], k_p [N/m], gamma_p [N/(m s)]: position loop (38)-(40), force gains.
    k_phi [1/s]: outer attitude gain (A.5, consistent mode).
    lambda_o [1/s], k_po [N m s], k_i [N m], gamma_o [N m]: attitude loop (49)-(53).
    """

    lambda_p: PosVec3  # 1/s
    k_v: PosVec3  # N s/m
    k_p: PosVec3  # N/m
    gamma_p: PosVec3  # N/(m s)
    k_phi: PosVec3  # 1/s
    lambda_o: PosVec3  # 1/s
    k_po: PosVec3  # N m s
    k_i: PosVec3  # N m
    gamma_o: PosVec3  # N m


#: Table D ``adapt.bounds`` of the UAV (force [N], moment [N m]): the floor of the projection-bound rule.
TABLE_D_BOUND_P, TABLE_D_BOUND_O = 30.0, 5.0


def projection_bounds(opts: ASMCOptions, mass: float, J) -> tuple[tuple, tuple]:
    """``(bound_p, bound_o)``: as given, or the rule ``max(30 N, bound_accel_p m)`` and
    ``max(5 N m, bound_accel_o lambda_max(J))`` per axis. Table D's bounds hold the paper's disturbed runs
    (arm weight, 20 % mass error and the sinusoids: about 28 N of the 30) on its 7.5 kg UAV; the disturbance a
    heavier UAV meets scales with its mass and inertia, so the bound does too (a lighter one keeps Table D's)."""
    J = np.asarray(J, dtype=float)
    lam_max = float(np.max(np.linalg.eigvalsh(J))) if J.ndim == 2 else float(np.max(J))
    bp = opts.bound_p if opts.bound_p is not None else (max(TABLE_D_BOUND_P, opts.bound_accel_p * float(mass)),) * 3
    bo = opts.bound_o if opts.bound_o is not None else (max(TABLE_D_BOUND_O, opts.bound_accel_o * lam_max),) * 3
    return tuple(float(x) for x in bp), tuple(float(x) for x in bo)


def _check_slope(pole: float, lam: float, what: str) -> None:
    if not (pole / 3.0 < lam < 3.0 * pole):
        raise ValueError(
            f"{what}: lambda between pole/3 and 3*pole so that K_v, K_p > 0 "
            f"(got pole {pole:g}, lambda {lam:g}: allowed ({pole / 3.0:g}, {3.0 * pole:g}))"
        )


class ASMCPoles(ASMCOptions):
    """ASMC gains from pole choices (spec Part 2 Table D ``asmc.pos``, ``asmc.att`` rules).

    Position: triple pole ``pos_pole`` [1/s] with ``Lambda_p = pos_lambda``; attitude (rate loop with
    the integral state chi): triple pole ``att_pole`` with ``Lambda_o = att_lambda``; ``k_phi`` the
    outer attitude gain [1/s] (keep ``k_phi >= 3 pos_pole``). :meth:`gains` evaluates the rules.
    """

    pos_pole: Positive = 5.0  # 1/s, triple pole of the position loop
    pos_lambda: Positive = 3.0  # 1/s, Lambda_p
    att_pole: Positive = 25.0  # 1/s, triple pole of the attitude loop
    att_lambda: Positive = 15.0  # 1/s, Lambda_o
    k_phi: PosVec3 = (15.0, 15.0, 5.0)  # 1/s, outer attitude gain

    @model_validator(mode="after")
    def _slopes(self):
        _check_slope(self.pos_pole, self.pos_lambda, "pos_lambda")
        _check_slope(self.att_pole, self.att_lambda, "att_lambda")
        return self

    def gains(self, mass: float, J) -> ASMCGains:
        """The explicit gains for nominal ``mass`` [kg] and inertia ``J`` [kg m^2] (3x3 or principal (3,))."""
        J = np.asarray(J, dtype=float)
        Jd = np.diag(J) if J.ndim == 2 else np.broadcast_to(J, (3,))
        k_v, k_p, gamma_p = _laws.cubic_pole_gains(np.full(3, float(mass)), self.pos_pole, self.pos_lambda)
        k_po, k_i, gamma_o = _laws.cubic_pole_gains(Jd, self.att_pole, self.att_lambda)
        opts = {k: getattr(self, k) for k in ASMCOptions.model_fields}
        opts["bound_p"], opts["bound_o"] = projection_bounds(self, mass, J)
        t = lambda a: tuple(float(x) for x in a)  # noqa: E731
        return ASMCGains(lambda_p=(self.pos_lambda,) * 3, k_v=t(k_v), k_p=t(k_p), gamma_p=t(gamma_p),
                         k_phi=self.k_phi, lambda_o=(self.att_lambda,) * 3, k_po=t(k_po), k_i=t(k_i),
                         gamma_o=t(gamma_o), **opts)


_EXPLICIT_ONLY = frozenset(ASMCGains.model_fields) - frozenset(ASMCPoles.model_fields)


def _gains_form(v) -> str:
    if isinstance(v, dict):
        return "explicit" if _EXPLICIT_ONLY & set(v) else "poles"
    return "explicit" if isinstance(v, ASMCGains) else "poles"


#: What a scenario may give for the UAV ASMC gains: explicit gains when any explicit-only key
#: (``k_v``, ``k_p``, ``gamma_p``, ``lambda_p``, ``k_po``, ``k_i``, ``gamma_o``, ``lambda_o``) is
#: present, else poles (an empty mapping = Table D).
ASMCGainsSpec = Annotated[
    Union[Annotated[ASMCGains, Tag("explicit")], Annotated[ASMCPoles, Tag("poles")]],
    Discriminator(_gains_form),
]


def resolve_gains(gains: Union[ASMCGains, ASMCPoles, None], mass: float, J) -> ASMCGains:
    """``ASMCGains`` as given, the rules of ``ASMCPoles`` evaluated, or the Table D default."""
    if gains is None:
        gains = ASMCPoles()
    if isinstance(gains, ASMCPoles):
        return gains.gains(mass, J)
    if isinstance(gains, ASMCGains):
        return gains
    raise TypeError(f"gains: expected ASMCGains, ASMCPoles or None, got {type(gains).__name__}")


class ASMC:
    """ASMC of the UAV (spec Part 2 A); a UAV controller of
    :class:`~aeroarm.controllers.composite.DecoupledController`.

    Parameters
    ----------
    model : Platform or Multirotor
        The controller's nominal model (``mass``, ``J``, ``fully_actuated``, rotor limits).
    gains : ASMCPoles or ASMCGains, optional
        Default ``ASMCPoles()`` (Table D), evaluated with ``uav.mass`` and ``uav.J``.
    dt : float
        Control period [s]; the integrators (``chi``, ``Delta_hat``, command filters) are forward Euler at it.
    g : float, optional
        Gravity [m/s^2]; default the platform's (9.81 for a bare Multirotor).
    """

    name = "asmc"
    #: True: the compiled kernel, False: the Python law, None: as :data:`aeroarm._jit.ENABLED` at reset.
    compiled: bool | None = None

    def __init__(self, model, gains: Union[ASMCGains, ASMCPoles, None] = None, *, dt: float,
                 g: Optional[float] = None):
        self.dt = check_dt(dt)
        uav, g = uav_model(model, g)
        self.uav = uav
        self.gains = resolve_gains(gains, uav.mass, uav.J)
        gn = self.gains
        bound_p, bound_o = projection_bounds(gn, uav.mass, uav.J)
        a = lambda x: np.array(x, dtype=float)  # noqa: E731
        inf3 = np.full(3, np.inf)
        f_max = float(np.sum(np.asarray(uav.T_max) * np.maximum(np.asarray(uav.axes)[:, 2], 0.0)))
        m = float(uav.mass)
        #: The lateral force limit of ``lateral: tilt`` (:func:`~aeroarm.controllers.ndobc.lateral_limit`)
        self.lateral = lat = lateral_limit(model, uav, float(g), gn)
        self.params = _laws.UAVParams(
            m=m, g=float(g), J=np.array(uav.J, dtype=float), fully_actuated=bool(uav.fully_actuated),
            thrust_norm=gn.thrust_mode == "norm", paper_outer=gn.attitude_outer == "paper",
            lam_p=a(gn.lambda_p), k_v=a(gn.k_v), k_p=a(gn.k_p), gamma_p=a(gn.gamma_p),
            k_s_p=a(gn.k_s_p) if any(gn.k_s_p) else None,
            eps_p=float(gn.eps_p), bound_p=a(bound_p) if gn.projection else inf3, k_phi=a(gn.k_phi),
            lam_o=a(gn.lambda_o), k_po=a(gn.k_po), k_i=a(gn.k_i), gamma_o=a(gn.gamma_o),
            k_s_o=a(gn.k_s_o) if any(gn.k_s_o) else None,
            eps_o=float(gn.eps_o), bound_o=a(bound_o) if gn.projection else inf3,
            cmd_filter=(float(gn.filter_wn), float(gn.filter_zeta), self.dt), dt=self.dt, f_max=f_max,
            az_min=gn.az_min_ratio * m * float(g),
            tan_tilt_max=math.tan(math.radians(gn.tilt_max_deg)), freeze=bool(gn.freeze_on_saturation),
            lateral=((lat.f_lat_max - lat.slope * lat.f_hover, lat.slope, float(gn.lateral_soft)) if lat.tilt
                     else (0.0, 0.0, 0.0)),
        )
        self._psi_ref = np.zeros(3)
        self.reset()

    @property
    def fully_actuated(self) -> bool:
        return self.params.fully_actuated

    @property
    def state(self) -> _laws.UAVState:
        """The internal state (``Delta_hat_p``, ``Delta_hat_o``, ``chi``, command filters)."""
        return _laws.unpack_uav_state(self._Sa) if self._compiled else self._st

    @property
    def dhat_p(self) -> np.ndarray:
        """Current ``Delta_hat_p`` (3,) [N], inertial (estimates the force disturbance itself)."""
        return self.state.dhat_p.copy()

    @property
    def dhat_o(self) -> np.ndarray:
        """Current ``Delta_hat_o`` (3,) [N m], body frame."""
        return self.state.dhat_o.copy()

    @property
    def diag(self) -> _laws.UAVDiag | None:
        """The diagnostics of the last period (None before the first)."""
        if self._compiled:
            return None if self._o is None else _laws.unpack_uav_diag(self._o)
        return self._diag

    def reset(self) -> None:
        """Restore every internal state: estimates, integral state, command filters."""
        self._compiled = _jit.resolve(self.compiled)
        self._st = _laws.UAVState.initial()
        self._diag = None
        self._floats = FloatParamsCache()
        self._packed_of = None
        self._o = None
        if self._compiled:
            self._kernel = _laws.UAV_KERNEL.get()
            self._Sa = _laws.pack_uav_state(self._st)
            self._buf = np.zeros(_laws.UAV_OUT.size())

    def update(self, t: float, meas: Measurement, ref: Reference) -> tuple[np.ndarray, np.ndarray]:
        """Body force ``f_B`` (3,) [N] and moment ``M_B`` (3,) [N m] for this control period."""
        sat = saturation_mask(meas)
        rpy_ref = attitude_target(ref, self.params.fully_actuated, self._psi_ref)
        if self._compiled:
            prm = self.params
            if self._packed_of is not prm:
                self._Pa, self._packed_of = _laws.pack_uav_params(prm), prm
            args = (self._Pa, self._Sa, meas.p_W, meas.v_W, meas.R_WB, meas.w_B,
                    _NO_SAT if sat is None else sat, 0.0 if sat is None else 1.0,
                    ref.p, ref.v, ref.a, rpy_ref, self._buf)
            _laws.UAV_KERNEL.call(self._kernel, args)
            o = self._o = self._buf.copy()  # this period's outputs (the buffer is the next period's)
            return o[_F_B], o[_M_B]
        f_B, M_B, self._st, self._diag = _laws.uav_asmc_step(
            self._floats(self.params), self._st, meas.p_W, meas.v_W, meas.R_WB, meas.w_B, sat, ref.p, ref.v, ref.a,
            rpy_ref)
        return f_B, M_B

    def log_vector(self) -> np.ndarray:
        """The values of :meth:`log_values` in one array, in their order (what the log stores)."""
        if self._compiled and self._o is not None:
            return self._o[_LOG_INDEX]
        return np.concatenate(list(self.log_values().values()))

    def log_values(self) -> dict[str, np.ndarray]:
        """Values used by the last command: ``Delta_p_hat`` [N] (inertial), ``Delta_o_hat`` [N m] (body),
        ``A`` [N], ``S_p`` [m/s], ``rpy_d`` [rad] (filtered), ``omega_d`` [rad/s], ``S_o`` [rad/s],
        ``chi`` [rad]."""
        if self._compiled and self._o is not None:
            o = self._o
            return {name: o[_laws.UAV_OUT.slice(key)] for name, key in _LOGGED}
        d = self._diag
        if d is None:
            z = np.zeros(3)
            return {k: z for k in LOG_KEYS}
        return {"Delta_p_hat": d.dhat_p, "Delta_o_hat": d.dhat_o, "A": d.A, "S_p": d.S_p, "rpy_d": d.rpy_d,
                "omega_d": d.w_d, "S_o": d.S_o, "chi": d.chi}


_NO_SAT = np.zeros(6, dtype=bool)
#: The logged values of ASMC (log name, output field), in their order; where they lie in the compiled
#: step's outputs.
_LOGGED = (("Delta_p_hat", "dhat_p"), ("Delta_o_hat", "dhat_o"), ("A", "A"), ("S_p", "S_p"), ("rpy_d", "rpy_d"),
           ("omega_d", "w_d"), ("S_o", "S_o"), ("chi", "chi"))
_LOG_INDEX = _laws.UAV_OUT.indices(*(key for _, key in _LOGGED))
_F_B, _M_B = _laws.UAV_OUT.slice("f_B"), _laws.UAV_OUT.slice("M_B")

#: Keys of :meth:`ASMC.log_values` (each a 3-vector).
LOG_KEYS = tuple(name for name, _ in _LOGGED)
