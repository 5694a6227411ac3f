"""Per-step law of the end-effector-first arm controller ``ee_first`` (issue 13), as plain functions.

Task-space inverse dynamics of the end-effector *point* on a moving base (docs/controllers.md,
"End-effector-first arm control"). Frames: W inertial (z up), B the UAV body frame (FLU, origin at the
UAV CoM), both as in spec Part 1 A. Every function takes floats and arrays and returns arrays; the
functions are registered with :func:`aeroarm._jit.jitable`, so that a compiled kernel can call them
(the compiled engine does not run ``ee_first`` yet: ``sim.engine: compiled`` refuses it). The class
:class:`~aeroarm.controllers.ee_first.EEFirstArm` evaluates the arm's model (forward kinematics,
Jacobian, ``H``, the bias torques) and calls :func:`ee_first_step`.

Equation tags ``(EE n)`` refer to docs/controllers.md, section "End-effector-first arm control".
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import jitable
from ..geometry import cross
from .laws_ndob import arm_observer_rate

cross = jitable(cross)  # (the project's 3-vector cross product, made callable from kernels too)

#: Modes of the base-acceleration estimate (``base_accel``): filtered differences of the measured
#: velocities, the UAV reference's acceleration (no angular part), nothing.
BASE_OBSERVED, BASE_COMMANDED, BASE_NONE = 0, 1, 2


# -- kinematics of a point carried by a moving frame ------------------------------------------------
@jitable
def point_velocity(R_WB, w_B, v_B_W, r_B, rd_B):
    """``v_W = v_B + R (w x r + r_dot)`` (EE 1): the world velocity of a point at ``r_B`` [m] in a frame
    B moving with origin velocity ``v_B_W`` [m/s] (W) and body rate ``w_B`` [rad/s] (B); ``rd_B`` [m/s]
    is the point's velocity relative to B, in B (for the end effector ``J_p(q) qd``)."""
    return v_B_W + R_WB @ (cross(w_B, r_B) + rd_B)


@jitable
def point_bias_acceleration(R_WB, w_B, wd_B, a_B_W, r_B, rd_B, drift_B):
    """The world acceleration of the point without its ``J_p qdd`` part (EE 2):
    ``a_B + R (wd x r + w x (w x r) + 2 w x r_dot + Jdot qd)`` [m/s^2]; ``a_B_W`` is the frame origin's
    acceleration (W), ``wd_B`` its angular acceleration (B), ``drift_B = Jdot_p(q, qd) qd`` (B)."""
    return a_B_W + R_WB @ (cross(wd_B, r_B) + cross(w_B, cross(w_B, r_B)) + 2.0 * cross(w_B, rd_B) + drift_B)


@jitable
def point_acceleration(R_WB, w_B, wd_B, a_B_W, r_B, rd_B, drift_B, rdd_B):
    """``a_W = bias (EE 2) + R J_p qdd`` (EE 3); ``rdd_B = J_p qdd`` [m/s^2] (B)."""
    return point_bias_acceleration(R_WB, w_B, wd_B, a_B_W, r_B, rd_B, drift_B) + R_WB @ rdd_B


@jitable
def rot_z(psi):
    """``R_z(psi)``, the rotation about the world z axis."""
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@jitable
def ee_target_motion(P_d, v_d, a_d, psi, psi_d, psi_dd, r_d_B, rd_d_B, rdd_d_B):
    """The end-effector target of spec E.2 and its rates (EE 4): ``p_ee,d = P_d + R_z(psi_d) fk(q_d)``,
    differentiated with the same point kinematics on the level frame ``R_z(psi_d)``, which turns at
    ``psi_dot e3`` about its origin ``P_d``. ``r_d_B = fk(q_d)``, ``rd_d_B = J_p(q_d) qd_d`` and
    ``rdd_d_B = Jdot_p qd_d + J_p qdd_d`` [m, m/s, m/s^2], level frame. Returns ``(p, v, a)`` in W."""
    Rz = rot_z(psi)
    w = np.array([0.0, 0.0, psi_d])
    wd = np.array([0.0, 0.0, psi_dd])
    p = P_d + Rz @ r_d_B
    v = point_velocity(Rz, w, v_d, r_d_B, rd_d_B)
    a = point_acceleration(Rz, w, wd, a_d, r_d_B, rd_d_B, rdd_d_B, np.zeros(3))
    return p, v, a


# -- damped least squares and the posture task -------------------------------------------------------
@jitable
def dls_inverse(J, sigma_eps, lam_max):
    """Damped right inverse of the task Jacobian ``J`` (m x n, m <= n) (EE 6):
    ``J# = J^T (J J^T + lambda^2 I)^-1`` with ``lambda^2 = lam_max^2 (1 - (sigma_min / sigma_eps)^2)``
    while the smallest singular value ``sigma_min`` of ``J`` is below ``sigma_eps``, else 0 (then ``J#``
    is the exact minimum-norm inverse). Returns ``(J#, lambda^2, sigma_min)``."""
    JJt = J @ J.T
    ev = np.linalg.eigvalsh(JJt)  # ascending: sigma_i^2
    sigma_min = math.sqrt(max(ev[0], 0.0))
    lam2 = 0.0
    if sigma_min < sigma_eps:
        ratio = sigma_min / sigma_eps
        lam2 = lam_max * lam_max * (1.0 - ratio * ratio)
    m = JJt.shape[0]
    A = JJt + lam2 * np.eye(m)
    # J# = J^T A^-1 (A symmetric): solve A X = J, J# = X^T
    X = np.linalg.solve(A, np.ascontiguousarray(J))
    return np.ascontiguousarray(X.T), lam2, sigma_min


@jitable
def limit_accel(q, qd, q_lo, q_hi, margin, k_lim):
    """A joint acceleration [rad/s^2] that pushes joints out of the band ``margin`` inside their limits
    (EE 8): ``-k_lim (q - (q_hi - margin))`` above ``q_hi - margin``, ``+k_lim ((q_lo + margin) - q)``
    below ``q_lo + margin``, with a damping ``-2 sqrt(k_lim) qd`` on those joints; 0 elsewhere."""
    n = q.shape[0]
    out = np.zeros(n)
    kd = 2.0 * math.sqrt(k_lim)
    for i in range(n):
        top = q_hi[i] - margin[i]
        bottom = q_lo[i] + margin[i]
        if q[i] > top:
            out[i] = -k_lim * (q[i] - top) - kd * max(qd[i], 0.0)
        elif q[i] < bottom:
            out[i] = k_lim * (bottom - q[i]) - kd * min(qd[i], 0.0)
    return out


# -- the step -----------------------------------------------------------------------------------------
class EEParams(NamedTuple):
    """Constant parameters of :func:`ee_first_step` (n joints)."""

    K_p: np.ndarray  # (3,) [1/s^2] task stiffness (per world axis)
    K_d: np.ndarray  # (3,) [1/s] task damping
    K_pn: np.ndarray  # (n,) [1/s^2] posture stiffness (null space)
    K_dn: np.ndarray  # (n,) [1/s] posture damping
    sigma_eps: float  # [m/rad] DLS threshold on sigma_min(J_p)
    lam_max: float  # [m/rad] largest damping
    q_lo: np.ndarray  # (n,) [rad or m] position limits
    q_hi: np.ndarray
    margin: np.ndarray  # (n,) band inside the limits where limit_accel acts
    k_lim: float  # [1/s^2]
    K_o: np.ndarray  # (n, n) [N m s/rad] observer gain X^-1 (as the NDOB arm's)
    observer: bool  # estimate the joint-torque disturbance
    dt: float  # [s] control period
    accel_mode: int  # BASE_OBSERVED, BASE_COMMANDED, BASE_NONE
    accel_alpha: float  # first-order filter factor dt / (tau + dt) of the observed base acceleration


class EEState(NamedTuple):
    started: bool
    y: np.ndarray  # (n,) observer state [N m]
    prev_H: np.ndarray  # (n, n) inputs of the observer at the previous sample
    prev_h: np.ndarray  # (n,) bias torques
    prev_Dm: np.ndarray  # (n,)
    prev_v_W: np.ndarray  # (3,) measured UAV velocity at the previous sample [m/s]
    prev_w_B: np.ndarray  # (3,) measured body rate [rad/s]
    a_W: np.ndarray  # (3,) filtered base acceleration estimate [m/s^2], W
    wd_B: np.ndarray  # (3,) filtered angular acceleration estimate [rad/s^2], B


class EEOut(NamedTuple):
    tau: np.ndarray  # (n,) [N m]
    qdd: np.ndarray  # (n,) commanded joint acceleration
    e_ee: np.ndarray  # (3,) p_ee - p_ee,d [m], W
    ed_ee: np.ndarray  # (3,) v_ee - v_ee,d [m/s], W
    damping: float  # lambda^2 of the DLS [m^2/rad^2] (0: exact solve)
    sigma_min: float  # smallest singular value of J_p [m/rad]
    singular: float  # 1.0 while damped, else 0.0
    Dm_hat: np.ndarray  # (n,) joint-torque disturbance estimate [N m]


def ee_initial_state(n: int) -> EEState:
    z = np.zeros(n)
    z3 = np.zeros(3)
    return EEState(False, z, np.eye(n), z, z, z3, z3, z3, z3)


@jitable
def base_accel_estimate(mode, alpha, dt, started, prev_v_W, prev_w_B, a_prev_W, wd_prev_B, v_W, w_B, a_ref_W):
    """The base acceleration the law uses (EE 5): ``(a_W, wd_B)``.

    ``BASE_OBSERVED``: the measured velocities differenced over the control period and low-passed,
    ``a_k = a_{k-1} + alpha ((v_k - v_{k-1}) / dt - a_{k-1})`` (the same for ``w_B``), zero at the first
    sample; ``BASE_COMMANDED``: the UAV reference's acceleration ``a_ref_W`` and no angular
    acceleration; ``BASE_NONE``: zeros."""
    if mode == BASE_COMMANDED:
        return a_ref_W.copy(), np.zeros(3)
    if mode == BASE_NONE or not started:
        return np.zeros(3), np.zeros(3)
    a = a_prev_W + alpha * ((v_W - prev_v_W) / dt - a_prev_W)
    wd = wd_prev_B + alpha * ((w_B - prev_w_B) / dt - wd_prev_B)
    return a, wd


@jitable
def ee_first_step(P: EEParams, S: EEState, a_W, wd_B, p_W, R_WB, v_W, w_B, q, qd, r_B, J_B, drift_B, H, h,
                  p_d, v_d, a_d, q_post, qd_post, qdd_post, tau_app):
    """One step of ``ee_first``. Inputs: the base acceleration estimate ``a_W``, ``wd_B`` (from
    :func:`base_accel_estimate`); the measured UAV pose and twist ``p_W, R_WB, v_W, w_B``; the joints
    ``q, qd``; the arm's model at ``(q, qd)``: ``r_B = fk(q)``, ``J_B = J_p(q)`` (3 x n), ``drift_B =
    Jdot_p qd`` (B), ``H(q)`` and the bias torques ``h`` (``C qd + G`` and, on a moving base, the
    base-motion terms); the target ``p_d, v_d, a_d`` (:func:`ee_target_motion`); the posture
    ``q_post, qd_post, qdd_post``; the torque applied over the last period ``tau_app``.

    Returns ``tau``, the new state (which keeps ``v_W``, ``w_B``, ``a_W``, ``wd_B`` for the next
    :func:`base_accel_estimate`) and an :class:`EEOut`."""
    rd_B = J_B @ qd
    p_ee = p_W + R_WB @ r_B  # (E.2) p_ee = P + R fk(q)
    v_ee = point_velocity(R_WB, w_B, v_W, r_B, rd_B)  # (EE 1)
    e = p_ee - p_d
    ed = v_ee - v_d
    a_star = a_d - P.K_d * ed - P.K_p * e  # (EE 7) desired EE acceleration
    bias = point_bias_acceleration(R_WB, w_B, wd_B, a_W, r_B, rd_B, drift_B)  # (EE 2)
    b_B = R_WB.T @ (a_star - bias)  # (EE 3) J_p qdd = R^T (a* - bias)
    J_pinv, lam2, smin = dls_inverse(J_B, P.sigma_eps, P.lam_max)  # (EE 6)
    qdd_task = J_pinv @ b_B
    qdd_0 = (qdd_post - P.K_dn * (qd - qd_post) - P.K_pn * (q - q_post)
             + limit_accel(q, qd, P.q_lo, P.q_hi, P.margin, P.k_lim))  # (EE 8) posture and limits
    n = q.shape[0]
    N = np.eye(n) - J_pinv @ J_B  # (EE 8) null-space projector of the task
    qdd = qdd_task + N @ qdd_0
    y = S.y
    if S.started and P.observer:
        y = y + P.dt * arm_observer_rate(P.K_o, S.prev_H, S.prev_h, tau_app, S.prev_Dm)  # (EE 10), as (35)
    p_x = P.K_o @ qd
    if not S.started:
        y = -p_x  # the estimate starts at 0
    Dm_hat = y + p_x if P.observer else np.zeros(n)  # (EE 10), as (34)
    tau = H @ qdd + h - Dm_hat  # (EE 9)
    S_new = EEState(True, y, H.copy(), h.copy(), Dm_hat, v_W.copy(), w_B.copy(), a_W, wd_B)
    return tau, S_new, EEOut(tau, qdd, e, ed, lam2, smin, 1.0 if lam2 > 0.0 else 0.0, Dm_hat)
