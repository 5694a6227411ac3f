"""End-effector-first arm control, ``controller.arm: ee_first`` (issue 13, first approach).

Task-space inverse dynamics of the end-effector point on the moving UAV: the arm makes the end
effector track the task target of spec E.2, ``p_ee,d = P_d + R_z(psi_d) fk(q_d)``, whatever the UAV's
attitude and motion, instead of tracking the joint reference. The law (docs/controllers.md,
"End-effector-first arm control"; :func:`~aeroarm.controllers.laws_ee.ee_first_step`):

* the EE acceleration on the moving base, ``a_ee = a_B + R (wd x r + w x (w x r) + 2 w x J qd +
  Jdot qd) + R J qdd`` (EE 2-3), with the measured pose and twist and an estimate of the base
  acceleration (``base_accel``: filtered differences of the measured velocities by default);
* a PD on the EE error with the target's velocity and acceleration feed-forward (EE 7), solved for
  ``qdd`` by damped least squares near singularities (EE 6; the damping is logged);
* a posture task (the joint reference) and a joint-limit push in the null space (EE 8);
* the torques of the arm's own model on the moving base, ``tau = H qdd + h - Delta_hat`` (EE 9), with
  ``h = C qd + G(q, R)`` plus the base-motion terms (``base_dynamics``), and the NDOB arm's
  disturbance observer (EE 10).

The model terms are evaluated here with Pinocchio (the Python engine); the law itself takes them as
arrays. The compiled engine runs the same law in its loop with the terms from the flat model
(:func:`~aeroarm.controllers.laws_ee.ee_first_packed`, on :meth:`EEFirstArm.packed`).
"""

from __future__ import annotations

from typing import Annotated, Literal, Optional, Union

import numpy as np
import pinocchio as pin
from pydantic import Field, PositiveFloat

from ..config import Strict
from ..errors import ConfigError
from ..geometry import R_to_quat
from . import laws_ee as laws
from .base import Measurement, check_dt
from .ndob_arm import EULER_MAX, _ArmController, _vecn

#: The task is the end-effector point: three coordinates, so at least three joints.
TASK_DIM = 3

Gain3 = Union[PositiveFloat, Annotated[list[PositiveFloat], Field(min_length=3, max_length=3)]]


class EEFirstGains(Strict):
    """``ee_first`` gains. The task loop per world axis is ``e'' + K_d e' + K_p e = 0`` with
    ``K_p = omega_task^2``, ``K_d = 2 zeta_task omega_task`` unless given; the posture loop (null space)
    likewise with ``omega_posture`` (critically damped)."""

    omega_task: PositiveFloat = 30.0  # rad/s, task-space bandwidth
    zeta_task: PositiveFloat = 1.0  # task-space damping ratio
    K_p: Optional[Gain3] = None  # 1/s^2, per world axis; None -> omega_task^2
    K_d: Optional[Gain3] = None  # 1/s; None -> 2 zeta_task omega_task
    omega_posture: PositiveFloat = 4.0  # rad/s, posture task in the null space (redundant arms)
    # base acceleration estimate: observed (filtered differences of the measured v_W, w_B), commanded
    # (the UAV reference's acceleration, no angular part), none
    base_accel: Literal["observed", "commanded", "none"] = "observed"
    accel_tau: PositiveFloat = 0.005  # s, time constant of the observed estimate's low-pass filter
    base_dynamics: bool = True  # torques include the base-motion terms of the arm on the moving base
    observer: bool = True  # joint-torque disturbance observer (the NDOB arm's, X^-1 = omega_o H0)
    omega_o: PositiveFloat = 40.0  # rad/s, observer bandwidth
    sigma_eps: PositiveFloat = 0.02  # m/rad, damped least squares while sigma_min(J_p) is below this
    damping_max: PositiveFloat = 0.05  # m/rad, the largest DLS damping lambda
    limit_margin: Annotated[float, Field(gt=0.0, lt=0.5)] = 0.1  # fraction of each joint's range
    limit_gain: PositiveFloat = 400.0  # 1/s^2, push out of the band inside the limits


def _floating_arm(arm) -> tuple[pin.Model, pin.Data]:
    """The arm hung from a massless free-flyer base (the UAV body frame B): its RNEA with the base's
    twist and acceleration gives the joint torques on the moving base (EE 9)."""
    m = pin.Model()
    m.name = "arm_on_moving_base"
    root = m.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    frame = m.addFrame(pin.Frame("base", root, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    a = arm.model.copy()
    for x in (m, a):  # Pinocchio's default lower velocity limit (+max) fails appendModel's check
        x.lowerVelocityLimit = -x.upperVelocityLimit
    m = pin.appendModel(m, a, frame, pin.SE3.Identity())
    m.armature[6:] = arm.model.armature  # (reflected rotor inertias: appendModel does not carry them)
    m.gravity = pin.Motion(np.array([0.0, 0.0, -arm.g]), np.zeros(3))
    return m, m.createData()


def check_point_task_arm(arm, controller: str) -> None:
    """Refuse (ConfigError naming ``controller.arm``) an arm that cannot move its end-effector point in three
    directions, for the end-effector arm controller ``controller``."""
    if arm.n < TASK_DIM:
        raise ConfigError("controller.arm", controller,
                          f"an arm of at least {TASK_DIM} joints for the end-effector point task (this arm "
                          f"has {arm.n}); ndob, asmc, computed_torque or pd_gravity track joint references")


class EEFirstArm(_ArmController):
    """End-effector-first arm controller (module docstring).

    Parameters
    ----------
    arm : ArmModel
        The controller's nominal arm model (kinematics, ``H``, ``C``, ``G``, limits).
    gains : EEFirstGains, optional
    dt : float
        Controller period [s] (the observer and the base-acceleration filter run at it).

    Raises
    ------
    ConfigError
        An arm with fewer than three joints (``controller.arm``), or an observer gain too fast for
        forward Euler at ``dt`` (``gains.omega_o``).
    """

    name = "ee_first"

    @staticmethod
    def check_arm(arm) -> None:
        """Refuse an arm that cannot move its end-effector point in three directions."""
        check_point_task_arm(arm, "ee_first")

    def __init__(self, arm, gains: EEFirstGains | None = None, *, dt: float):
        gains = EEFirstGains() if gains is None else gains
        dt = check_dt(dt)
        self.check_arm(arm)
        self._setup_model(arm, "attitude")
        n = self.n
        w = gains.omega_task
        K_p = _vecn(gains.K_p, 3, "gains.K_p") if gains.K_p is not None else np.full(3, w * w)
        K_d = _vecn(gains.K_d, 3, "gains.K_d") if gains.K_d is not None else np.full(3, 2.0 * gains.zeta_task * w)
        wp = gains.omega_posture
        if dt * gains.omega_o > EULER_MAX:  # X^-1 H0^-1 = omega_o I
            raise ConfigError("gains.omega_o", gains.omega_o,
                              f"dt * omega_o <= {EULER_MAX} for forward Euler (dt = {dt:g} s)")
        H0 = arm.H(arm.q_home)
        lo, hi = arm.position_limits()
        big = np.finfo(float).max
        finite = (lo > -big) & (hi < big)
        span = np.where(finite, hi - lo, 0.0)
        margin = np.where(finite, gains.limit_margin * span, 0.0)
        lo = np.where(finite, lo, -np.inf)
        hi = np.where(finite, hi, np.inf)
        mode = {"observed": laws.BASE_OBSERVED, "commanded": laws.BASE_COMMANDED, "none": laws.BASE_NONE}
        self.gains = gains
        self.dt = dt
        self.P = laws.EEParams(
            K_p=K_p, K_d=K_d, K_pn=np.full(n, wp * wp), K_dn=np.full(n, 2.0 * wp),
            sigma_eps=float(gains.sigma_eps), lam_max=float(gains.damping_max), q_lo=lo, q_hi=hi, margin=margin,
            k_lim=float(gains.limit_gain), K_o=gains.omega_o * H0, observer=bool(gains.observer), dt=dt,
            accel_mode=mode[gains.base_accel], accel_alpha=dt / (gains.accel_tau + dt))
        self._fmodel, self._fdata = _floating_arm(arm) if gains.base_dynamics else (None, None)
        self._kin = arm.model.createData()  # kinematics at (q, qd); arm.data serves H, C, G
        self._zn = np.zeros(n)
        self.reset()

    def reset(self) -> None:
        self._S = laws.ee_initial_state(self.n)
        self._out: laws.EEOut | None = None

    # -- the model terms the law takes ------------------------------------------------------------
    def ee_kinematics(self, q, qd, qdd=None):
        """``(r_B, J_B, Jdot qd + J qdd, J qd)`` of the end-effector point at ``(q, qd, qdd)`` (B): its
        position, position Jacobian, classical acceleration and velocity relative to B."""
        model, data, f = self.arm.model, self._kin, self.arm.ee_frame
        pin.forwardKinematics(model, data, q, qd, self._zn if qdd is None else qdd)
        acc = pin.getFrameClassicalAcceleration(model, data, f, pin.LOCAL_WORLD_ALIGNED).linear.copy()
        vel = pin.getFrameVelocity(model, data, f, pin.LOCAL_WORLD_ALIGNED).linear.copy()
        J = pin.computeFrameJacobian(model, data, q, f, pin.LOCAL_WORLD_ALIGNED)[:3].copy()
        r = data.oMf[f].translation.copy()  # (computeFrameJacobian updated the frame placement)
        return r, J, acc, vel

    def bias_torques(self, q, qd, R_WB, w_B, a_W, wd_B) -> np.ndarray:
        """``h``: the joint torques at ``qdd = 0`` (EE 9): ``C qd + G(q, R)`` on a base that does not move,
        plus the base-motion terms when ``base_dynamics`` (RNEA of the arm on a massless free-flyer base
        with the body rate ``w_B``, the angular acceleration ``wd_B`` and the origin's acceleration
        ``a_W``; a uniform velocity of the base changes nothing, so the base's linear velocity is 0)."""
        if self._fmodel is None:
            return self.arm.C(q, qd) @ qd + self.arm.G(q, R_WB)
        qf = np.concatenate([np.zeros(3), R_to_quat(R_WB), q])
        vf = np.concatenate([np.zeros(3), w_B, qd])
        af = np.concatenate([R_WB.T @ a_W, wd_B, self._zn])  # spatial = classical at zero linear velocity
        return pin.rnea(self._fmodel, self._fdata, qf, vf, af)[6:].copy()

    def update(self, t: float, meas: Measurement, ref) -> np.ndarray:
        P, S = self.P, self._S
        q, qd, R, w = meas.q, meas.qd, meas.R_WB, meas.w_B
        a_W, wd_B = laws.base_accel_estimate(P.accel_mode, P.accel_alpha, P.dt, S.started, S.prev_v_W, S.prev_w_B,
                                             S.a_W, S.wd_B, meas.v_W, w, np.asarray(ref.a, dtype=float))
        r_B, J_B, drift_B, _ = self.ee_kinematics(q, qd)
        r_d, _, rdd_d, rd_d = self.ee_kinematics(ref.q, ref.qd, ref.qdd)
        p_d, v_d, a_d = laws.ee_target_motion(np.asarray(ref.p, float), np.asarray(ref.v, float),
                                              np.asarray(ref.a, float), float(ref.psi), float(ref.psi_d),
                                              float(ref.psi_dd), r_d, rd_d, rdd_d)
        H = self.arm.H(q)
        h = self.bias_torques(q, qd, R, w, a_W, wd_B)
        tau, self._S, self._out = laws.ee_first_step(
            P, S, a_W, wd_B, meas.p_W, R, meas.v_W, w, q, qd, r_B, J_B, drift_B, H, h, p_d, v_d, a_d,
            ref.q, ref.qd, ref.qdd, meas.applied_tau)
        return tau

    def packed(self) -> tuple[np.ndarray, np.ndarray]:
        """The compiled engine's parameters (the EE frame, ``base_dynamics``, :class:`~aeroarm.controllers.
        laws_ee.EEParams`) and initial state, packed (:func:`~aeroarm.controllers.laws_ee.pack_params`)."""
        return (laws.pack_params(self.arm.ee_frame, self._fmodel is not None, self.P),
                laws.pack_state(laws.ee_initial_state(self.n)))

    @property
    def out(self) -> laws.EEOut | None:
        """What the last step produced (None before the first)."""
        return self._out

    def log_values(self) -> dict[str, np.ndarray]:
        """``e_ee`` (3) [m] the EE error in W, ``damping`` (1) the DLS ``lambda^2`` (0: exact solve),
        ``singular`` (1) 1 while damped, ``sigma_min`` (1) [m/rad], ``Delta_m_hat`` (n) [N m],
        ``a_base`` (3) [m/s^2] the base acceleration estimate (W)."""
        o = self._out
        if o is None:
            z = np.zeros(1)
            return {"e_ee": np.zeros(3), "damping": z, "singular": z, "sigma_min": z,
                    "Delta_m_hat": np.zeros(self.n), "a_base": np.zeros(3)}
        return {"e_ee": o.e_ee, "damping": np.array([o.damping]), "singular": np.array([o.singular]),
                "sigma_min": np.array([o.sigma_min]), "Delta_m_hat": o.Dm_hat, "a_base": self._S.a_W}
