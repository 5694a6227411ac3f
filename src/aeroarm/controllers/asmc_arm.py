"""Adaptive sliding-mode control of the arm, Slotine-Li form (spec Part 2 B; paper eqs. 59-66, corrected).

``tau = H^ q_r'' + C^ q_r' + G^ - K_vq e' - K_pq e - Delta_hat_m``, ``Delta_hat_m' = +Gamma_q S_q``.
The hats are the controller's OWN nominal model (an :class:`~aeroarm.models.arm.ArmModel` given
to the constructor; the plant may differ). ``G^`` uses the measured UAV attitude
(``gravity: attitude``, default) or a level base (``gravity: level``). The actuators clip ``tau``
to ``+-tau_max``; adaptation is frozen on the joints they clipped in the last period.

The law is :func:`~aeroarm.controllers.laws_asmc.arm_asmc` (pure); :class:`ArmASMC` keeps its state.
"""

from __future__ import annotations

from typing import Annotated, Literal, Optional, Union

import numpy as np
from pydantic import Discriminator, Field, Tag, model_validator

from .. import _jit
from ..config import Strict
from ..errors import ConfigError
from ..references.base import Reference
from . import laws_asmc as _laws
from .base import check_dt
from .base import Measurement

Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
PosVec = Union[Positive, tuple[Positive, ...]]  # one value for every joint, or one per joint
NonNegVec = Union[NonNeg, tuple[NonNeg, ...]]


class ArmASMCOptions(Strict):
    """Options shared by :class:`ArmASMCPoles` and :class:`ArmASMCGains`."""

    gravity: Literal["attitude", "level"] = "attitude"  # G^ with the measured UAV attitude, or level (spec B)
    # N m, |Delta_hat_m,i|; None -> max(Table D's 2 N m, bound_accel H_ii) per joint (H_ii = diag H(q_home))
    bound: Optional[PosVec] = None
    bound_accel: Positive = 40.0  # rad/s^2, rule for bound (40 * 0.0424 kg m^2 < Table D's 2 N m)
    projection: bool = True  # bound |Delta_hat_m,i| by projection
    freeze_on_saturation: bool = True  # hold the adaptation on the joints clipped last period
    k_s: NonNegVec = 0.0  # N m, boundary-layer gain (0 = paper)
    eps: Positive = 0.1  # rad/s, boundary-layer width


class ArmASMCGains(ArmASMCOptions):
    """Explicit arm ASMC gains, per joint (one value for all, or one each):
    ``lambda_q`` [1/s], ``k_v`` [N m s], ``k_p`` [N m], ``gamma`` [N m]."""

    lambda_q: PosVec  # 1/s
    k_v: PosVec  # N m s
    k_p: PosVec  # N m
    gamma: PosVec  # N m


class ArmASMCPoles(ArmASMCOptions):
    """Gains from the Table D ``asmc.arm`` rule: triple pole ``pole`` [1/s], slope ``lambda_q`` [1/s];
    ``K_vq = H_ii (3p - lambda)``, ``Gamma_q = H_ii p^3 / lambda``, ``K_pq = 3 H_ii p^2 - Gamma_q`` with
    ``H_ii = diag H(q_home)`` of the controller's nominal model."""

    pole: Positive = 12.0  # 1/s, triple pole
    lambda_q: Positive = 10.0  # 1/s, slope Lambda_q

    @model_validator(mode="after")
    def _slope(self):
        if not (self.pole / 3.0 < self.lambda_q < 3.0 * self.pole):
            raise ValueError(
                f"lambda_q between pole/3 and 3*pole so that K_vq, K_pq > 0 (got pole {self.pole:g}, "
                f"lambda_q {self.lambda_q:g})"
            )
        return self

    def gains(self, H_diag) -> ArmASMCGains:
        """Explicit gains for the joint inertias ``H_diag`` (n,) [kg m^2 or kg]."""
        k_v, k_p, gamma = _laws.cubic_pole_gains(H_diag, self.pole, self.lambda_q)
        opts = {k: getattr(self, k) for k in ArmASMCOptions.model_fields}
        t = lambda a: tuple(float(x) for x in a)  # noqa: E731
        opts["bound"] = t(joint_bounds(self, H_diag))
        return ArmASMCGains(lambda_q=self.lambda_q, k_v=t(k_v), k_p=t(k_p), gamma=t(gamma), **opts)


_EXPLICIT_ONLY = frozenset(ArmASMCGains.model_fields) - frozenset(ArmASMCPoles.model_fields)


def _gains_form(v) -> str:
    if isinstance(v, dict):
        return "explicit" if _EXPLICIT_ONLY & set(v) else "poles"
    return "explicit" if isinstance(v, ArmASMCGains) else "poles"


#: What a scenario may give for the arm ASMC gains: explicit gains when ``k_v``, ``k_p`` or
#: ``gamma`` is present, else poles (an empty mapping = Table D).
ArmASMCGainsSpec = Annotated[
    Union[Annotated[ArmASMCGains, Tag("explicit")], Annotated[ArmASMCPoles, Tag("poles")]],
    Discriminator(_gains_form),
]


#: Table D ``adapt.bounds`` of a joint [N m]: the floor of the projection-bound rule.
TABLE_D_BOUND_JOINT = 2.0


def joint_bounds(opts: ArmASMCOptions, H_diag) -> np.ndarray:
    """Projection bound per joint: as given, or ``max(2 N m, bound_accel H_ii)``. Table D's 2 N m covers
    the paper's arm (disturbance, gravity-model error); the torque a heavier joint needs to reject the same
    accelerations grows with its inertia, so the bound does too."""
    H_diag = np.asarray(H_diag, dtype=float)
    if opts.bound is not None:
        return _per_joint("bound", opts.bound, H_diag.size)
    return np.maximum(TABLE_D_BOUND_JOINT, opts.bound_accel * H_diag)


def _per_joint(name: str, value, n: int) -> np.ndarray:
    a = np.atleast_1d(np.asarray(value, dtype=float))
    if a.size == 1:
        return np.full(n, float(a[0]))
    if a.size != n:
        raise ConfigError(f"gains.{name}", a.tolist(), f"one value or {n} values (one per joint), not {a.size}")
    return a.copy()


class ArmASMC:
    """ASMC of the arm (spec Part 2 B). An arm controller for ``DecoupledController``.

    Parameters
    ----------
    arm : ArmModel
        The controller's nominal model (``H``, ``C``, ``G``, ``q_home``).
    gains : ArmASMCPoles or ArmASMCGains, optional
        Default ``ArmASMCPoles()`` (Table D: ``p_q = 12``, ``Lambda_q = 10``), evaluated with
        ``diag H(q_home)`` of ``arm``.
    dt : float
        Control period [s] (forward-Euler adaptation).
    """

    name = "asmc"

    def __init__(self, arm, gains: Union[ArmASMCGains, ArmASMCPoles, None] = None, *, dt: float):
        self.dt = check_dt(dt)
        self.arm = arm
        self.n = n = int(arm.n)
        self.H_home_diag = np.diag(arm.H(arm.q_home)).copy()
        if gains is None:
            gains = ArmASMCPoles()
        if isinstance(gains, ArmASMCPoles):
            gains = gains.gains(self.H_home_diag)
        if not isinstance(gains, ArmASMCGains):
            raise TypeError(f"gains: expected ArmASMCGains, ArmASMCPoles or None, got {type(gains).__name__}")
        self.gains = gains
        self.lam = _per_joint("lambda_q", gains.lambda_q, n)
        self.k_v = _per_joint("k_v", gains.k_v, n)
        self.k_p = _per_joint("k_p", gains.k_p, n)
        self.gamma = _per_joint("gamma", gains.gamma, n)
        k_s = _per_joint("k_s", gains.k_s, n)
        self.k_s = k_s if k_s.any() else None
        self.bound = joint_bounds(gains, self.H_home_diag) if gains.projection else np.full(n, np.inf)
        self.eps = float(gains.eps)
        self.attitude_gravity = gains.gravity == "attitude"
        self.freeze = bool(gains.freeze_on_saturation)
        self.adapt_sign = 1.0  # +1: spec B (63) as corrected; tests set -1 to show the printed sign fails
        self.reset()

    @property
    def dhat(self) -> np.ndarray:
        """Current ``Delta_hat_m`` (n,) [N m]."""
        return self._dhat.copy()

    #: True: the compiled kernel, False: the Python law, None: as :data:`aeroarm._jit.ENABLED` at reset.
    compiled: bool | None = None

    def reset(self) -> None:
        """Restore ``Delta_hat_m = 0``."""
        self._compiled = _jit.resolve(self.compiled)
        self._dhat = np.zeros(self.n)
        self._S = np.zeros(self.n)
        self._dhat_used = self._dhat
        self._packed_of = None
        if self._compiled:
            self._kernel = _laws.ARM_KERNEL.get()
            self._buf = np.zeros(_laws.ARM_OUT.size(self.n))
            self._out_at = tuple(_laws.ARM_OUT.slice(k, self.n) for k in ("tau", "S", "dhat_next"))

    def _packed(self) -> np.ndarray:
        """The packed parameters, redone when one of them is replaced (tests flip ``adapt_sign``)."""
        key = (self.lam, self.k_v, self.k_p, self.gamma, self.k_s, self.eps, self.bound, self.dt, self.adapt_sign)
        if self._packed_of is None or any(a is not b for a, b in zip(key, self._packed_of)):
            self._Pa, self._packed_of = _laws.pack_arm_params(*key), key
        return self._Pa

    def update(self, t: float, meas: Measurement, ref: Reference) -> np.ndarray:
        """Joint torques ``tau`` (n,) [N m] (before the actuators' clip)."""
        q, qd = meas.q, meas.qd
        arm = self.arm
        H = arm.H(q)
        C = arm.C(q, qd)
        G = arm.G(q, meas.R_WB) if self.attitude_gravity else arm.G(q)
        freeze = None
        if self.freeze:
            js = np.asarray(meas.joint_saturated, dtype=bool)
            if js.size == self.n and any(js.tolist()):
                freeze = js
        if self._compiled:
            args = (self._packed(), self._dhat, H, C, G, q, qd, ref.q, ref.qd, ref.qdd,
                    _NO_FREEZE if freeze is None else freeze, 0.0 if freeze is None else 1.0, self._buf)
            _laws.ARM_KERNEL.call(self._kernel, args)
            o = self._buf.copy()  # this period's outputs (the buffer is the next period's)
            tau, S, dhat_next = (o[at] for at in self._out_at)
        else:
            tau, S, _, dhat_next = _laws.arm_asmc(H, C, G, self.lam, self.k_v, self.k_p, self.gamma, self.k_s,
                                                  self.eps, self.bound, self.dt, q, qd, ref.q, ref.qd, ref.qdd,
                                                  self._dhat, freeze, self.adapt_sign)  # (59)-(63)
        self._dhat_used, self._S, self._dhat = self._dhat, S, dhat_next
        return tau

    def log_values(self) -> dict[str, np.ndarray]:
        """``Delta_m_hat`` [N m] and the surface ``S_q`` [rad/s] used by the last command."""
        return {"Delta_m_hat": self._dhat_used, "S_q": self._S}

    def log_vector(self) -> np.ndarray:
        """The values of :meth:`log_values` in one array, in their order (what the log stores)."""
        return np.concatenate([self._dhat_used, self._S])


_NO_FREEZE = np.zeros(0, dtype=bool)  # (read only with has_freeze)
