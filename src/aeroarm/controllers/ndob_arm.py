"""Arm controllers: the paper's NDOB controller (spec Part 1 E, eqs. 33-35) and two baselines.

* :class:`NDOBArm` (``ndob``): ``tau = H qdd_r + C qd_r + G - gamma_p e - gamma_v e_dot - Delta_hat`` (33)
  with the Chen-type observer ``Delta_hat = y + X^-1 qd``, ``y_dot = X^-1 H^-1 (C qd + G - tau -
  Delta_hat)`` (34)-(35, corrected). ``observer: nominal_inertia`` (default, Table D ``ndobc.arm``)
  uses ``X^-1 = omega_o H(q_nom)``, so ``Delta_tilde_dot ~= -omega_o Delta_tilde``; ``observer:
  paper`` uses ``X^-1 = diag(k_m)``.
* :class:`ComputedTorque` (``computed_torque``): ``H (qdd_d - K_v e_dot - K_p e) + C qd + G``.
* :class:`PDGravity` (``pd_gravity``): ``-K_p e - K_v e_dot + G``.

Each holds its own *nominal* :class:`~aeroarm.models.arm.ArmModel` (the plant's may be scaled).
``G`` uses the measured UAV attitude (``gravity: attitude``, spec Part 1 C.2) or a level base
(``gravity: level``). The observer is fed ``meas.applied_tau`` (after clipping). Arm controllers for
:class:`~aeroarm.controllers.composite.DecoupledController`: ``reset()``,
``update(t, meas, ref) -> tau``, ``log_values()``.
"""

from __future__ import annotations

from typing import Literal, Optional, Union

import numpy as np
from pydantic import PositiveFloat

from .. import _jit
from ..config import Strict
from ..errors import ConfigError
from . import laws_ndob as laws
from .base import Measurement, check_dt

#: Forward-Euler observers need ``dt * lambda_max(L) <= EULER_MAX`` (spec D.4, E).
EULER_MAX = 0.2

GainN = Union[PositiveFloat, list[PositiveFloat]]
Gravity = Literal["attitude", "level"]


def _vecn(x, n: int, field: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim == 0:
        return np.full(n, float(a))
    if a.shape != (n,):
        raise ConfigError(field, list(a), f"a number or {n} numbers (one per joint)")
    return a.copy()


class NDOBArmGains(Strict):
    """Arm NDOB gains (spec Part 2 Table D ``ndobc.arm``: the PD of ``asmc.arm``).

    ``gamma_v`` and ``gamma_p`` default to the pole rule of Table D ``asmc.arm`` with
    ``H_ii = diag H(q_nom)``: ``gamma_v = (3 p_q - gamma) H_ii`` and
    ``gamma_p = (3 p_q^2 - p_q^3/gamma) H_ii``
    (``p_q = 12``, ``gamma = 10``: ``26 H_ii`` = [0.952, 1.101, 0.355] N m s/rad and ``259.2 H_ii`` =
    [9.49, 10.98, 3.54] N m/rad). Per joint, with ``H`` diagonal, the tracking loop is then
    ``H_ii (s^2 + 3 p_q s + 3 p_q^2 - p_q^3/gamma)``.
    """

    gamma: GainN = 10.0  # 1/s, Lambda_q
    p_q: PositiveFloat = 12.0  # 1/s, pole of the rule for gamma_v, gamma_p
    gamma_v: Optional[GainN] = None  # N m s/rad
    gamma_p: Optional[GainN] = None  # N m/rad
    observer: Literal["nominal_inertia", "paper"] = "nominal_inertia"  # X^-1 = omega_o H(q_nom), or diag(k_m)
    omega_o: PositiveFloat = 40.0  # rad/s, observer bandwidth (nominal_inertia; and the k_m rule)
    k_m: Optional[GainN] = None  # N m s/rad, paper's X^-1 = diag(k_m); None -> omega_o diag H(q_nom)
    q_nom: Optional[list[float]] = None  # rad, where H0 = H(q_nom) is taken; None -> the arm's q_home
    gravity: Gravity = "attitude"  # G with the measured UAV attitude, or a level base
    Delta_m_hat0: Optional[list[float]] = None  # N m, initial estimate; None -> 0


class ComputedTorqueGains(Strict):
    """Computed-torque gains; the defaults give NDOB's nominal poles, ``s^2 + 36 s + 259.2`` (-10, -26)."""

    K_p: GainN = 259.2  # 1/s^2
    K_v: GainN = 36.0  # 1/s
    gravity: Gravity = "attitude"


class PDGravityGains(Strict):
    """PD + gravity gains; ``None`` -> ``kp_over_H H_ii``, ``kv_over_H H_ii`` (NDOB's poles at q_nom)."""

    K_p: Optional[GainN] = None  # N m/rad
    K_v: Optional[GainN] = None  # N m s/rad
    kp_over_H: PositiveFloat = 259.2  # 1/s^2
    kv_over_H: PositiveFloat = 36.0  # 1/s
    q_nom: Optional[list[float]] = None  # rad; None -> q_home
    gravity: Gravity = "attitude"


def _q_nom(arm, q_nom) -> np.ndarray:
    if q_nom is None:
        return np.array(arm.q_home, dtype=float)
    return _vecn(q_nom, arm.n, "gains.q_nom")


class _ArmController:
    name = "arm"

    def _setup_model(self, arm, gravity: str) -> None:
        self.arm = arm
        self.n = int(arm.n)
        self.level = gravity == "level"

    def _G(self, q, R_WB) -> np.ndarray:
        return self.arm.G(q) if self.level else self.arm.G(q, R_WB)

    def _ref(self, ref):
        return ref.q, ref.qd, ref.qdd


class NDOBArm(_ArmController):
    """The paper's arm controller with a nonlinear disturbance observer (spec Part 1 E).

    Parameters
    ----------
    arm : ArmModel
        The controller's nominal arm model (``H``, ``C``, ``G``, ``q_home``, ``n``).
    gains : NDOBArmGains, optional
        Table D defaults if omitted.
    dt : float
        Controller period [s]; the observer is integrated by forward Euler at this period.

    Raises
    ------
    ConfigError (a ValueError)
        If ``dt * lambda_max(X^-1 H^-1(q_nom)) > 0.2`` (names ``omega_o`` or ``k_m``).
    """

    name = "ndob"

    def __init__(self, arm, gains: NDOBArmGains | None = None, *, dt: float):
        gains = NDOBArmGains() if gains is None else gains
        dt = check_dt(dt)
        self._setup_model(arm, gains.gravity)
        n = self.n
        q0 = _q_nom(arm, gains.q_nom)
        H0 = arm.H(q0)
        Hd = np.diag(H0).copy()
        gamma = _vecn(gains.gamma, n, "gains.gamma")
        p = gains.p_q
        gamma_v = (_vecn(gains.gamma_v, n, "gains.gamma_v") if gains.gamma_v is not None
                   else (3 * p - gamma) * Hd)
        gamma_p = (_vecn(gains.gamma_p, n, "gains.gamma_p") if gains.gamma_p is not None
                   else (3 * p**2 - p**3 / gamma) * Hd)
        for name, val in (("gamma_v", gamma_v), ("gamma_p", gamma_p)):
            if np.any(val <= 0.0):
                raise ConfigError(f"gains.{name}", val.tolist(),
                                  "positive gains (check the rule: 3 p_q > gamma, 3 p_q^2 > p_q^3 / gamma)")
        if gains.observer == "nominal_inertia":
            K_o = gains.omega_o * H0  # X^-1 = omega_o H0 (E, option nominal_inertia)
            which, val = "omega_o", gains.omega_o
        else:
            k_m = _vecn(gains.k_m, n, "gains.k_m") if gains.k_m is not None else gains.omega_o * Hd
            K_o = np.diag(k_m)  # X^-1 = k_m (paper: k_m I)
            which, val = "k_m", k_m.tolist()
        lam = float(np.max(np.real(np.linalg.eigvals(K_o @ np.linalg.inv(H0)))))
        if dt * lam > EULER_MAX:
            raise ConfigError(f"gains.{which}", val,
                              f"dt * lambda_max(X^-1 H^-1) <= {EULER_MAX} for forward Euler "
                              f"(dt = {dt:g} s, lambda_max = {lam:.4g} 1/s at q_nom)")
        Dm0 = (np.zeros(n) if gains.Delta_m_hat0 is None
               else _vecn(gains.Delta_m_hat0, n, "gains.Delta_m_hat0"))
        self.gains = gains
        self.dt = dt
        self.H0 = H0
        self.P = laws.ArmParams(gamma=gamma, gamma_v=gamma_v, gamma_p=gamma_p, K_o=K_o, Dm0=Dm0, dt=dt)
        self.reset()

    #: True: the compiled kernel, False: the Python law, None: as :data:`aeroarm._jit.ENABLED` at reset.
    compiled: bool | None = None

    def reset(self) -> None:
        """Restore the initial observer state."""
        self._compiled = _jit.resolve(self.compiled)
        self._S = laws.arm_initial_state(self.n)
        self._out: laws.ArmOut | None = None
        self._o = None
        self._packed_of = None
        if self._compiled:
            self._kernel = laws.ARM_KERNEL.get()
            self._Sa = laws.pack_arm_state(self._S)
            self._buf = np.zeros(laws.ARM_OUT.size(self.n))
            self._tau_at = laws.ARM_OUT.slice("tau", self.n)  # (n is fixed: the places once)
            self._log_index = laws.ARM_OUT.indices(*(key for _, key in _LOGGED), n=self.n)

    @property
    def S(self) -> laws.ArmState:
        """The observer state after the last step."""
        return laws.unpack_arm_state(self._Sa, self.n) if self._compiled else self._S

    @property
    def out(self) -> laws.ArmOut | None:
        """What the last step produced (None before the first)."""
        if self._compiled:
            return None if self._o is None else laws.unpack_arm_out(self._o, self.n)
        return self._out

    def update(self, t: float, meas: Measurement, ref) -> np.ndarray:
        q, qd = meas.q, meas.qd
        q_d, qd_d, qdd_d = self._ref(ref)
        H = self.arm.H(q)
        C = self.arm.C(q, qd)
        G = self._G(q, meas.R_WB)
        if self._compiled:
            P = self.P
            if self._packed_of is not P:
                self._Pa, self._packed_of = laws.pack_arm_params(P), P
            args = (self._Pa, self._Sa, H, C, G, q, qd, q_d, qd_d, qdd_d, meas.applied_tau, self._buf)
            laws.ARM_KERNEL.call(self._kernel, args)
            o = self._o = self._buf.copy()  # this step's outputs (the buffer is the next step's)
            return o[self._tau_at]
        tau, self._S, self._out = laws.ndob_arm_step(self.P, self._S, H, C, G, q, qd, q_d, qd_d, qdd_d,
                                                     meas.applied_tau)
        return tau

    def log_vector(self) -> np.ndarray:
        """The values of :meth:`log_values` in one array, in their order (what the log stores)."""
        if self._compiled and self._o is not None:
            return self._o[self._log_index]
        return np.concatenate(list(self.log_values().values()))

    def log_values(self) -> dict[str, np.ndarray]:
        """``Delta_m_hat`` (n) [N m], ``e_q`` (n) [rad], ``s`` (n) [rad/s]."""
        if self._compiled and self._o is not None:
            return {name: self._o[laws.ARM_OUT.slice(key, self.n)] for name, key in _LOGGED}
        o = self._out
        if o is None:
            z = np.zeros(self.n)
            return {"Delta_m_hat": z, "e_q": z, "s": z}
        return {"Delta_m_hat": o.Dm_hat, "e_q": o.e_q, "s": o.s}


#: The logged values of the NDOB arm controller (log name, output field), in their order.
_LOGGED = (("Delta_m_hat", "Dm_hat"), ("e_q", "e_q"), ("s", "s"))


class ComputedTorque(_ArmController):
    """Computed-torque baseline: ``tau = H(q)(qdd_d - K_v e_dot - K_p e) + C qd + G``.

    ``dt`` is accepted (and unused: no internal state) so that all arm controllers share one signature.
    """

    name = "computed_torque"

    def __init__(self, arm, gains: ComputedTorqueGains | None = None, *, dt: float | None = None):
        gains = ComputedTorqueGains() if gains is None else gains
        self._setup_model(arm, gains.gravity)
        self.gains = gains
        self.K_p = _vecn(gains.K_p, self.n, "gains.K_p")
        self.K_v = _vecn(gains.K_v, self.n, "gains.K_v")
        self.reset()

    def reset(self) -> None:
        self._e = np.zeros(self.n)

    def update(self, t: float, meas: Measurement, ref) -> np.ndarray:
        q, qd = meas.q, meas.qd
        q_d, qd_d, qdd_d = self._ref(ref)
        tau, self._e, _ = laws.computed_torque_law(self.K_p, self.K_v, self.arm.H(q), self.arm.C(q, qd),
                                                   self._G(q, meas.R_WB), q, qd, q_d, qd_d, qdd_d)
        return tau

    def log_values(self) -> dict[str, np.ndarray]:
        return {"e_q": self._e}


class PDGravity(_ArmController):
    """PD with gravity compensation: ``tau = -K_p e - K_v e_dot + G(q)``. ``dt`` accepted, unused."""

    name = "pd_gravity"

    def __init__(self, arm, gains: PDGravityGains | None = None, *, dt: float | None = None):
        gains = PDGravityGains() if gains is None else gains
        self._setup_model(arm, gains.gravity)
        Hd = np.diag(arm.H(_q_nom(arm, gains.q_nom))).copy()
        self.gains = gains
        self.K_p = _vecn(gains.K_p, self.n, "gains.K_p") if gains.K_p is not None else gains.kp_over_H * Hd
        self.K_v = _vecn(gains.K_v, self.n, "gains.K_v") if gains.K_v is not None else gains.kv_over_H * Hd
        self.reset()

    def reset(self) -> None:
        self._e = np.zeros(self.n)

    def update(self, t: float, meas: Measurement, ref) -> np.ndarray:
        q, qd = meas.q, meas.qd
        q_d, qd_d, _ = self._ref(ref)
        tau, self._e, _ = laws.pd_gravity_law(self.K_p, self.K_v, self._G(q, meas.R_WB), q, qd, q_d, qd_d)
        return tau

    def log_values(self) -> dict[str, np.ndarray]:
        return {"e_q": self._e}
