"""Per-step law of the end-effector-first arm controller ``ee_first`` (issue 13), as plain functions.

Task-space inverse dynamics of the end-effector *point* on a moving base (docs/controllers.md,
"End-effector-first arm control"). Frames: W inertial (z up), B the UAV body frame (FLU, origin at the
UAV CoM), both as in spec Part 1 A. Every function takes floats and arrays and returns arrays; the
functions are registered with :func:`aeroarm._jit.jitable`, so that a compiled kernel can call them. The
class
:class:`~aeroarm.controllers.ee_first.EEFirstArm` evaluates the arm's model (forward kinematics,
Jacobian, ``H``, the bias torques) with Pinocchio and calls :func:`ee_first_step`; the compiled engine's
loop calls :func:`ee_first_packed`, which evaluates the same terms on the flat model
(:mod:`aeroarm.dynamics.algorithms`) and runs the same step on the packed parameters and state
(:data:`EE_PARAMS`, :data:`EE_STATE`, :data:`EE_OUT`).

Equation tags ``(EE n)`` refer to docs/controllers.md, section "End-effector-first arm control".
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import jitable
from ..dynamics.algorithms import (add_joint_motion, frame_kinematics_into, frame_work, motion_to_child,
                                   placements_into, rnea_into, rnea_work, world_placements)
from ..dynamics.flat import FRAME_FLOAT, JOINT_INT
from ..layout import Layout
from .laws_ndob import _cross, arm_observer_rate_into

#: Modes of the base-acceleration estimate (``base_accel``): filtered differences of the measured
#: velocities, the UAV reference's acceleration (no angular part), nothing.
BASE_OBSERVED, BASE_COMMANDED, BASE_NONE = 0, 1, 2


# -- kinematics of a point carried by a moving frame ------------------------------------------------
# The cores take and return floats (3-tuples; arrays or tuples as inputs) and make no array, so that the
# compiled loop runs them per step; the wrappers return arrays for the Python callers.
@jitable
def _rv(R, x):
    """``R x`` for a (3, 3) array ``R`` and a 3-vector (array or tuple) ``x``, as a 3-tuple."""
    return (R[0, 0] * x[0] + R[0, 1] * x[1] + R[0, 2] * x[2], R[1, 0] * x[0] + R[1, 1] * x[1] + R[1, 2] * x[2],
            R[2, 0] * x[0] + R[2, 1] * x[1] + R[2, 2] * x[2])


@jitable
def point_velocity_t(R_WB, w_B, v_B_W, r_B, rd_B):
    """:func:`point_velocity` as a 3-tuple."""
    c = _cross(w_B, r_B)
    u = _rv(R_WB, (c[0] + rd_B[0], c[1] + rd_B[1], c[2] + rd_B[2]))
    return (v_B_W[0] + u[0], v_B_W[1] + u[1], v_B_W[2] + u[2])


@jitable
def point_bias_acceleration_t(R_WB, w_B, wd_B, a_B_W, r_B, rd_B, drift_B):
    """:func:`point_bias_acceleration` as a 3-tuple."""
    a = _cross(wd_B, r_B)
    b = _cross(w_B, _cross(w_B, r_B))
    c = _cross(w_B, rd_B)
    u = _rv(R_WB, (a[0] + b[0] + 2.0 * c[0] + drift_B[0], a[1] + b[1] + 2.0 * c[1] + drift_B[1],
                   a[2] + b[2] + 2.0 * c[2] + drift_B[2]))
    return (a_B_W[0] + u[0], a_B_W[1] + u[1], a_B_W[2] + u[2])


@jitable
def point_velocity(R_WB, w_B, v_B_W, r_B, rd_B):
    """``v_W = v_B + R (w x r + r_dot)`` (EE 1): the world velocity of a point at ``r_B`` [m] in a frame
    B moving with origin velocity ``v_B_W`` [m/s] (W) and body rate ``w_B`` [rad/s] (B); ``rd_B`` [m/s]
    is the point's velocity relative to B, in B (for the end effector ``J_p(q) qd``)."""
    x = point_velocity_t(R_WB, w_B, v_B_W, r_B, rd_B)
    return np.array([x[0], x[1], x[2]])


@jitable
def point_bias_acceleration(R_WB, w_B, wd_B, a_B_W, r_B, rd_B, drift_B):
    """The world acceleration of the point without its ``J_p qdd`` part (EE 2):
    ``a_B + R (wd x r + w x (w x r) + 2 w x r_dot + Jdot qd)`` [m/s^2]; ``a_B_W`` is the frame origin's
    acceleration (W), ``wd_B`` its angular acceleration (B), ``drift_B = Jdot_p(q, qd) qd`` (B)."""
    x = point_bias_acceleration_t(R_WB, w_B, wd_B, a_B_W, r_B, rd_B, drift_B)
    return np.array([x[0], x[1], x[2]])


@jitable
def point_acceleration(R_WB, w_B, wd_B, a_B_W, r_B, rd_B, drift_B, rdd_B):
    """``a_W = bias (EE 2) + R J_p qdd`` (EE 3); ``rdd_B = J_p qdd`` [m/s^2] (B)."""
    return point_bias_acceleration(R_WB, w_B, wd_B, a_B_W, r_B, rd_B, drift_B) + R_WB @ rdd_B


@jitable
def ee_target_into(P_d, v_d, a_d, psi, psi_d, psi_dd, r_d_B, rd_d_B, rdd_d_B, p, v, a):
    """The end-effector target of spec E.2 and its rates (EE 4) into ``p, v, a`` (W):
    ``p_ee,d = P_d + R_z(psi_d) fk(q_d)``, differentiated with the same point kinematics on the level frame
    ``R_z(psi_d)``, which turns at ``psi_dot e3`` about its origin ``P_d``. ``r_d_B = fk(q_d)``,
    ``rd_d_B = J_p(q_d) qd_d`` and ``rdd_d_B = Jdot_p qd_d + J_p qdd_d`` [m, m/s, m/s^2], level frame."""
    c, s = math.cos(psi), math.sin(psi)
    Rz = ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0))
    x0, x1, x2 = r_d_B[0], r_d_B[1], r_d_B[2]
    for k in range(3):
        p[k] = P_d[k] + Rz[k][0] * x0 + Rz[k][1] * x1 + Rz[k][2] * x2
    # v = v_d + Rz (w x r + rd), a = a_d + Rz (wd x r + w x (w x r) + 2 w x rd + rdd), w = (0, 0, psi_d)
    wr0, wr1 = -psi_d * x1, psi_d * x0  # w x r (z part 0)
    u0, u1, u2 = wr0 + rd_d_B[0], wr1 + rd_d_B[1], rd_d_B[2]
    wwr0, wwr1 = -psi_d * wr1, psi_d * wr0  # w x (w x r)
    wrd0, wrd1 = -psi_d * rd_d_B[1], psi_d * rd_d_B[0]  # w x rd
    b0 = -psi_dd * x1 + wwr0 + 2.0 * wrd0 + rdd_d_B[0]
    b1 = psi_dd * x0 + wwr1 + 2.0 * wrd1 + rdd_d_B[1]
    b2 = rdd_d_B[2]
    for k in range(3):
        v[k] = v_d[k] + Rz[k][0] * u0 + Rz[k][1] * u1 + Rz[k][2] * u2
        a[k] = a_d[k] + Rz[k][0] * b0 + Rz[k][1] * b1 + Rz[k][2] * b2


@jitable
def ee_target_motion(P_d, v_d, a_d, psi, psi_d, psi_dd, r_d_B, rd_d_B, rdd_d_B):
    """:func:`ee_target_into` as new arrays ``(p, v, a)`` (W)."""
    p, v, a = np.empty(3), np.empty(3), np.empty(3)
    ee_target_into(P_d, v_d, a_d, psi, psi_d, psi_dd, r_d_B, rd_d_B, rdd_d_B, p, v, a)
    return p, v, a


# -- damped least squares and the posture task -------------------------------------------------------
@jitable
def sym_eig_min(E):
    """The smallest eigenvalue of the symmetric matrix ``E`` (m, m), which it overwrites: cyclic Jacobi
    rotations until the off-diagonal part is below round-off (a few sweeps for m = 3). Jacobi keeps small
    eigenvalues to high relative accuracy, which is what the damping near a singularity reads; it makes
    no array."""
    m = E.shape[0]
    for _ in range(60):
        off = 0.0
        diag = 0.0
        for r in range(m):
            diag += E[r, r] * E[r, r]
            for c in range(r + 1, m):
                off += E[r, c] * E[r, c]
        if off <= 1e-36 * diag or off == 0.0:
            break
        for pp in range(m - 1):
            for qq in range(pp + 1, m):
                apq = E[pp, qq]
                if apq == 0.0:
                    continue
                theta = (E[qq, qq] - E[pp, pp]) / (2.0 * apq)  # the rotation that zeroes E[p, q]
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                sn = t * c
                for k in range(m):
                    if k != pp and k != qq:
                        akp, akq = E[k, pp], E[k, qq]
                        E[k, pp] = E[pp, k] = c * akp - sn * akq
                        E[k, qq] = E[qq, k] = sn * akp + c * akq
                E[pp, pp] -= t * apq
                E[qq, qq] += t * apq
                E[pp, qq] = E[qq, pp] = 0.0
    lo = E[0, 0]
    for r in range(1, m):
        lo = min(lo, E[r, r])
    return lo


@jitable
def dls_inverse_into(J, sigma_eps, lam_max, Jp, work):
    """:func:`dls_inverse` into ``Jp`` (n, m); ``work`` (2 m, m) scratch. Returns ``(lambda^2, sigma_min)``;
    makes no array. ``J# = J^T A^-1`` with ``A = J J^T + lambda^2 I`` symmetric positive definite: a
    Cholesky factorization of ``A``, then ``J#[j] = A^-1 J[:, j]`` for each column of ``J``."""
    m, n = J.shape[0], J.shape[1]
    L, E = work[0:m], work[m:2 * m]
    for r in range(m):
        for c in range(r, m):
            s = 0.0
            for k in range(n):
                s += J[r, k] * J[c, k]
            L[r, c] = L[c, r] = E[r, c] = E[c, r] = s
    sigma_min = math.sqrt(max(sym_eig_min(E), 0.0))  # (E: sigma_i^2)
    lam2 = 0.0
    if sigma_min < sigma_eps:
        ratio = sigma_min / sigma_eps
        lam2 = lam_max * lam_max * (1.0 - ratio * ratio)
    for r in range(m):
        L[r, r] += lam2
    for c in range(m):  # A = L L^T, in place (lower triangle)
        s = L[c, c]
        for k in range(c):
            s -= L[c, k] * L[c, k]
        if not s > 0.0:
            raise np.linalg.LinAlgError("dls_inverse: J J^T + lambda^2 I is not positive definite")
        L[c, c] = math.sqrt(s)
        for r in range(c + 1, m):
            s = L[r, c]
            for k in range(c):
                s -= L[r, k] * L[c, k]
            L[r, c] = s / L[c, c]
    for j in range(n):  # L y = J[:, j], then L^T x = y, x into Jp[j]
        for r in range(m):
            s = J[r, j]
            for k in range(r):
                s -= L[r, k] * Jp[j, k]
            Jp[j, r] = s / L[r, r]
        for r in range(m - 1, -1, -1):
            s = Jp[j, r]
            for k in range(r + 1, m):
                s -= L[k, r] * Jp[j, k]
            Jp[j, r] = s / L[r, r]
    return lam2, sigma_min


@jitable
def dls_inverse(J, sigma_eps, lam_max):
    """Damped right inverse of the task Jacobian ``J`` (m x n, m <= n) (EE 6):
    ``J# = J^T (J J^T + lambda^2 I)^-1`` with ``lambda^2 = lam_max^2 (1 - (sigma_min / sigma_eps)^2)``
    while the smallest singular value ``sigma_min`` of ``J`` is below ``sigma_eps``, else 0 (then ``J#``
    is the exact minimum-norm inverse). Returns ``(J#, lambda^2, sigma_min)`` (:func:`dls_inverse_into`)."""
    m, n = J.shape[0], J.shape[1]
    Jp = np.empty((n, m))
    lam2, sigma_min = dls_inverse_into(J, sigma_eps, lam_max, Jp, np.empty((2 * m, m)))
    return Jp, lam2, sigma_min


@jitable
def limit_accel_into(q, qd, q_lo, q_hi, margin, k_lim, out):
    """:func:`limit_accel` into ``out`` (n)."""
    kd = 2.0 * math.sqrt(k_lim)
    for i in range(q.shape[0]):
        top = q_hi[i] - margin[i]
        bottom = q_lo[i] + margin[i]
        out[i] = 0.0
        if q[i] > top:
            out[i] = -k_lim * (q[i] - top) - kd * max(qd[i], 0.0)
        elif q[i] < bottom:
            out[i] = k_lim * (bottom - q[i]) - kd * min(qd[i], 0.0)


@jitable
def limit_accel(q, qd, q_lo, q_hi, margin, k_lim):
    """A joint acceleration [rad/s^2] that pushes joints out of the band ``margin`` inside their limits
    (EE 8): ``-k_lim (q - (q_hi - margin))`` above ``q_hi - margin``, ``+k_lim ((q_lo + margin) - q)``
    below ``q_lo + margin``, with a damping ``-2 sqrt(k_lim) qd`` on those joints; 0 elsewhere."""
    out = np.empty(q.shape[0])
    limit_accel_into(q, qd, q_lo, q_hi, margin, k_lim, out)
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
def base_accel_into(mode, alpha, dt, started, prev_v_W, prev_w_B, a_prev_W, wd_prev_B, v_W, w_B, a_ref_W, a_W, wd_B):
    """:func:`base_accel_estimate` into ``a_W``, ``wd_B`` (3); the inputs arrays or 3-tuples."""
    for k in range(3):
        if mode == BASE_COMMANDED:
            a_W[k], wd_B[k] = a_ref_W[k], 0.0
        elif mode == BASE_NONE or not started:
            a_W[k], wd_B[k] = 0.0, 0.0
        else:
            a_W[k] = a_prev_W[k] + alpha * ((v_W[k] - prev_v_W[k]) / dt - a_prev_W[k])
            wd_B[k] = wd_prev_B[k] + alpha * ((w_B[k] - prev_w_B[k]) / dt - wd_prev_B[k])


@jitable
def base_accel_estimate(mode, alpha, dt, started, prev_v_W, prev_w_B, a_prev_W, wd_prev_B, v_W, w_B, a_ref_W):
    """The base acceleration the law uses (EE 5): ``(a_W, wd_B)``.

    ``BASE_OBSERVED``: the measured velocities differenced over the control period and low-passed,
    ``a_k = a_{k-1} + alpha ((v_k - v_{k-1}) / dt - a_{k-1})`` (the same for ``w_B``), zero at the first
    sample; ``BASE_COMMANDED``: the UAV reference's acceleration ``a_ref_W`` and no angular
    acceleration; ``BASE_NONE``: zeros."""
    a_W, wd_B = np.empty(3), np.empty(3)
    base_accel_into(mode, alpha, dt, started, prev_v_W, prev_w_B, a_prev_W, wd_prev_B, v_W, w_B, a_ref_W, a_W, wd_B)
    return a_W, wd_B


@jitable
def ee_step_work(n):
    """The arrays :func:`ee_first_into` works in for ``n`` joints: ``J#`` (n, 3), the DLS's scratch, the
    posture's acceleration, the observer's rate and its scratch."""
    return np.empty((n, 3)), np.empty((6, 3)), np.empty(n), np.empty(n), np.empty((n + 2, n))


@jitable
def ee_first_into(P, S, a_W, wd_B, p_W, R_WB, v_W, w_B, q, qd, r_B, J_B, drift_B, H, h, p_d, v_d, a_d, q_post,
                  qd_post, qdd_post, tau_app, tau, qdd, e, ed, y, Dm_hat, work):
    """One step of ``ee_first`` into ``tau, qdd`` (n), the EE errors ``e, ed`` (3), the observer's next state
    ``y`` (n; it may be ``S.y`` itself) and ``Dm_hat`` (n); ``work``: :func:`ee_step_work`. Returns
    ``(lambda^2, sigma_min)`` of the DLS. The inputs are those of :func:`ee_first_step` (3-vectors as arrays
    or tuples); it makes no array."""
    n = q.shape[0]
    Jp, dwork, v0, ydot, owork = work
    rd0 = rd1 = rd2 = 0.0
    for k in range(n):
        rd0 += J_B[0, k] * qd[k]
        rd1 += J_B[1, k] * qd[k]
        rd2 += J_B[2, k] * qd[k]
    rd = (rd0, rd1, rd2)
    x = _rv(R_WB, r_B)
    v_ee = point_velocity_t(R_WB, w_B, v_W, r_B, rd)  # (EE 1)
    bias = point_bias_acceleration_t(R_WB, w_B, wd_B, a_W, r_B, rd, drift_B)  # (EE 2)
    d0 = d1 = d2 = 0.0
    for k in range(3):
        e[k] = p_W[k] + x[k] - p_d[k]  # (E.2) p_ee = P + R fk(q)
        ed[k] = v_ee[k] - v_d[k]
        a_star = a_d[k] - P.K_d[k] * ed[k] - P.K_p[k] * e[k]  # (EE 7) desired EE acceleration
        c = a_star - bias[k]  # (EE 3) J_p qdd = R^T (a* - bias): column k of R^T's sum
        d0 += R_WB[k, 0] * c
        d1 += R_WB[k, 1] * c
        d2 += R_WB[k, 2] * c
    lam2, smin = dls_inverse_into(J_B, P.sigma_eps, P.lam_max, Jp, dwork)  # (EE 6)
    limit_accel_into(q, qd, P.q_lo, P.q_hi, P.margin, P.k_lim, v0)  # (EE 8) posture and limits
    for i in range(n):
        v0[i] += qdd_post[i] - P.K_dn[i] * (qd[i] - qd_post[i]) - P.K_pn[i] * (q[i] - q_post[i])
    j0 = j1 = j2 = 0.0  # qdd = J# b + (I - J# J) qdd_0 = qdd_0 + J# (b - J qdd_0)   (EE 8)
    for k in range(n):
        j0 += J_B[0, k] * v0[k]
        j1 += J_B[1, k] * v0[k]
        j2 += J_B[2, k] * v0[k]
    for i in range(n):
        qdd[i] = v0[i] + Jp[i, 0] * (d0 - j0) + Jp[i, 1] * (d1 - j1) + Jp[i, 2] * (d2 - j2)
    if S.started and P.observer:  # (EE 10), as (35)
        arm_observer_rate_into(P.K_o, S.prev_H, S.prev_h, tau_app, S.prev_Dm, ydot, owork)
        for i in range(n):
            y[i] = S.y[i] + P.dt * ydot[i]
    else:
        for i in range(n):
            y[i] = S.y[i]
    for i in range(n):
        p_x = 0.0
        for k in range(n):
            p_x += P.K_o[i, k] * qd[k]
        if not S.started:
            y[i] = -p_x  # the estimate starts at 0
        Dm_hat[i] = y[i] + p_x if P.observer else 0.0  # (EE 10), as (34)
    for i in range(n):  # (EE 9)
        s = h[i] - Dm_hat[i]
        for k in range(n):
            s += H[i, k] * qdd[k]
        tau[i] = s
    return lam2, smin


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
    :func:`base_accel_estimate`) and an :class:`EEOut` (:func:`ee_first_into` into new arrays)."""
    n = q.shape[0]
    tau, qdd, e, ed, y, Dm_hat = np.empty(n), np.empty(n), np.empty(3), np.empty(3), np.empty(n), np.empty(n)
    lam2, smin = ee_first_into(P, S, a_W, wd_B, p_W, R_WB, v_W, w_B, q, qd, r_B, J_B, drift_B, H, h, p_d, v_d, a_d,
                               q_post, qd_post, qdd_post, tau_app, tau, qdd, e, ed, y, Dm_hat, ee_step_work(n))
    S_new = EEState(True, y, H.copy(), h.copy(), Dm_hat, v_W.copy(), w_B.copy(), a_W, wd_B)
    return tau, S_new, EEOut(tau, qdd, e, ed, lam2, smin, 1.0 if lam2 > 0.0 else 0.0, Dm_hat)


# -- the compiled engine: the model terms on the flat arm and the step on packed arrays ---------------------
_PARENT, _FP = JOINT_INT.offset("parent"), FRAME_FLOAT.offset("p")


@jitable
def frame_acceleration_into(ji, jf, fjoint, ff, q, v, a, frame, work, out):
    """``out`` (3): the classical acceleration of frame ``frame``'s origin at ``(q, v, a)`` of a fixed-base
    tree, world axes: ``J a + Jdot v`` (Pinocchio's ``getFrameClassicalAcceleration``, LOCAL_WORLD_ALIGNED).
    The forward pass of RNEA without gravity (Featherstone 5.3): ``a_i = X_i a_par + S_i a + v_i x S_i v``
    (joint frames), then the point's ``a_p = a_lin + wd x p_f + w x (v_lin + w x p_f)`` turned to the world.
    ``work``: ``(Rl, pl, oR, op, vel, acc, sc, RJ, pJ)`` of :func:`ee_work`."""
    Rl, pl, oR, op, vel, acc, sc, RJ, pJ = work
    placements_into(ji, jf, q, Rl, pl, RJ, pJ)
    world_placements(ji, Rl, pl, oR, op)
    for i in range(ji.shape[0]):
        par = ji[i, _PARENT]
        if par >= 0:
            motion_to_child(Rl, pl, i, vel, par, vel, i)
            motion_to_child(Rl, pl, i, acc, par, acc, i)
        else:
            vel[i, :] = 0.0
            acc[i, :] = 0.0
        add_joint_motion(ji, jf, i, v, a, vel, acc, sc)
    j = fjoint[frame]
    if j < 0:  # a frame on the base: it does not move
        out[:] = 0.0
        return
    p0, p1, p2 = ff[frame, _FP], ff[frame, _FP + 1], ff[frame, _FP + 2]  # the frame's origin, joint frame
    w0, w1, w2 = vel[j, 3], vel[j, 4], vel[j, 5]
    u0 = vel[j, 0] + w1 * p2 - w2 * p1  # the point's velocity, joint frame
    u1 = vel[j, 1] + w2 * p0 - w0 * p2
    u2 = vel[j, 2] + w0 * p1 - w1 * p0
    c0 = acc[j, 0] + acc[j, 4] * p2 - acc[j, 5] * p1 + w1 * u2 - w2 * u1
    c1 = acc[j, 1] + acc[j, 5] * p0 - acc[j, 3] * p2 + w2 * u0 - w0 * u2
    c2 = acc[j, 2] + acc[j, 3] * p1 - acc[j, 4] * p0 + w0 * u1 - w1 * u0
    for r in range(3):
        out[r] = oR[j, r, 0] * c0 + oR[j, r, 1] * c1 + oR[j, r, 2] * c2


class EEModel(NamedTuple):
    """What :func:`ee_first_packed` reads before :class:`EEParams` (in the same packed array)."""

    ee_frame: int  # the end-effector frame of the controller's arm model (Pinocchio id = flat index)
    base_dynamics: bool  # h from RNEA of the arm on its moving base (the flat model of ee_first._floating_arm)


EE_MODEL = Layout(EEModel, name="ee_model", ee_frame="int", base_dynamics="bool")
EE_PARAMS = Layout(EEParams, name="ee_params", K_p=3, K_d=3, K_pn="n", K_dn="n", sigma_eps=(), lam_max=(), q_lo="n",
                   q_hi="n", margin="n", k_lim=(), K_o=("n", "n"), observer="bool", dt=(), accel_mode="int",
                   accel_alpha=())
EE_STATE = Layout(EEState, name="ee_state", started="bool", y="n", prev_H=("n", "n"), prev_h="n", prev_Dm="n",
                  prev_v_W=3, prev_w_B=3, a_W=3, wd_B=3)
EE_OUT = Layout(EEOut, name="ee_out", tau="n", qdd="n", e_ee=3, ed_ee=3, damping=(), sigma_min=(), singular=(),
                Dm_hat="n")
#: The logged values (``EEFirstArm.log_values``, in its order): e_ee, damping, singular, sigma_min, Delta_m_hat,
#: a_base.
EE_LOG = Layout(name="ee_log", e_ee=3, damping=(), singular=(), sigma_min=(), Delta_m_hat="n", a_base=3)
_MODEL_SIZE = EE_MODEL.size()
_read_model, _read_params, _read_state = EE_MODEL.reader(), EE_PARAMS.reader(), EE_STATE.reader()
_read_out = EE_OUT.reader()
# (the law writes y, tau, qdd and Dm_hat into their views itself; these write the rest)
_write_state_rest = EE_STATE.writer(("started", "prev_H", "prev_h", "prev_Dm", "prev_v_W", "prev_w_B", "a_W", "wd_B"))
_write_out_rest = EE_OUT.writer(("e_ee", "ed_ee", "damping", "sigma_min", "singular"))
_write_log = EE_LOG.writer()


def pack_params(ee_frame: int, base_dynamics: bool, P: EEParams) -> np.ndarray:
    """The array :func:`ee_first_packed` reads: :data:`EE_MODEL`, then :data:`EE_PARAMS`."""
    n = int(np.size(P.K_pn))
    return np.concatenate([EE_MODEL.pack(EEModel(int(ee_frame), bool(base_dynamics))), EE_PARAMS.pack(P, n)])


def pack_state(S: EEState) -> np.ndarray:
    """``S`` as the array :func:`ee_first_packed` updates in place (:data:`EE_STATE`)."""
    return EE_STATE.pack(S, int(np.size(S.y)))


@jitable
def ee_work(n, nj, nb):
    """The arrays :func:`ee_first_packed` works in, for an arm of ``n`` joints in ``nj`` flat joints and its
    moving-base model of ``nb`` (made once per chunk): the EE point, its velocity, Jacobian (6, n) and
    acceleration, at ``q`` and at the reference; zeros (n); the moving-base model's ``q, v, a``, gravity
    rows and torques; the base acceleration estimate ``a_W, wd_B``; the target ``p, v, a``; the bias torques ``h``; the EE errors;
    :func:`ee_step_work`; the scratch of :func:`~aeroarm.dynamics.algorithms.rnea_into`, of
    :func:`~aeroarm.dynamics.algorithms.frame_kinematics_into` and of
    :func:`frame_acceleration_into`."""
    kin = (np.empty((nj, 3, 3)), np.empty((nj, 3)), np.empty((nj, 3, 3)), np.empty((nj, 3)), np.empty((nj, 6)),
           np.empty((nj, 6)), np.empty((2, 6)), np.empty((3, 3)), np.empty(3))
    return (np.empty(3), np.empty(3), np.empty((6, n)), np.empty(3), np.empty(3), np.empty(3), np.empty((6, n)),
            np.empty(3), np.zeros(n), np.zeros(7 + n), np.zeros(6 + n), np.zeros(6 + n), np.zeros((nb, 3)),
            np.empty(6 + n), np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(n), np.empty(3),
            np.empty(3), ee_step_work(n), rnea_work(nb), frame_work(nj), kin)


@jitable
def ee_first_packed(Pa, Sa, out, log, ji, jf, fjoint, ff, bji, bjf, work, H, C, G, g_B, p_W, R_WB, v_W, w_B, q, qd,
                    ref_p, ref_v, ref_a, psi, psi_d, psi_dd, q_d, qd_d, qdd_d, tau_app):
    """One ``ee_first`` step of the compiled engine: what :meth:`EEFirstArm.update
    <aeroarm.controllers.ee_first.EEFirstArm.update>` does, with the model terms from the flat model of the
    controller's arm (``ji, jf, fjoint, ff``) instead of Pinocchio: the EE point, Jacobian and classical
    acceleration (:func:`~aeroarm.dynamics.algorithms.frame_kinematics_into`, :func:`frame_acceleration_into`) at
    ``(q, qd, 0)`` and at the reference ``(q_d, qd_d, qdd_d)``; ``H``, ``C``, ``G`` (``G`` with the gravity
    ``g_B = R^T g_W`` of the measured attitude) as the loop computed them; ``h = C qd + G``, or with
    ``base_dynamics`` RNEA on the moving-base model ``bji, bjf`` (its base at the origin, level, with the body
    rate ``w_B``, the acceleration ``(R^T a_W, wd_B)`` and the gravity ``g_B``: the base's attitude enters
    only through gravity). ``Pa`` (:data:`EE_MODEL`, :data:`EE_PARAMS`) is read, ``Sa`` (:data:`EE_STATE`)
    updated, ``out`` receives :data:`EE_OUT` and ``log`` :data:`EE_LOG`."""
    n = q.shape[0]
    M = _read_model(Pa, 0)
    P = _read_params(Pa[_MODEL_SIZE:], n)  # (its 3-vectors as tuples, its n-vectors as views: the law indexes both)
    S = _read_state(Sa, n)  # (y, prev_H, prev_h, prev_Dm: views of Sa)
    (r_B, rd_B, J6, drift_B, r_d, rd_d, J6_d, rdd_d, zn, qf, vf, af, gf, tf, a_W, wd_B, p_d, v_d, a_d, hn, e, ed, step,
     rwork, fwk, kin) = work
    base_accel_into(P.accel_mode, P.accel_alpha, P.dt, S.started, S.prev_v_W, S.prev_w_B, S.a_W, S.wd_B, v_W, w_B,
                    ref_a, a_W, wd_B)  # (EE 5)
    frame_kinematics_into(ji, jf, fjoint, ff, q, qd, M.ee_frame, r_B, rd_B, J6, fwk)
    frame_acceleration_into(ji, jf, fjoint, ff, q, qd, zn, M.ee_frame, kin, drift_B)  # Jdot_p qd
    frame_kinematics_into(ji, jf, fjoint, ff, q_d, qd_d, M.ee_frame, r_d, rd_d, J6_d, fwk)
    frame_acceleration_into(ji, jf, fjoint, ff, q_d, qd_d, qdd_d, M.ee_frame, kin, rdd_d)
    ee_target_into(ref_p, ref_v, ref_a, psi, psi_d, psi_dd, r_d, rd_d, rdd_d, p_d, v_d, a_d)  # (EE 4)
    if M.base_dynamics:  # (EE 9) h: RNEA of the arm on its moving base at qdd = 0
        qf[6] = 1.0  # (the base level at the origin; its attitude is in g_B)
        for k in range(3):
            vf[3 + k] = w_B[k]
            af[k] = R_WB[0, k] * a_W[0] + R_WB[1, k] * a_W[1] + R_WB[2, k] * a_W[2]  # R^T a_W
            af[3 + k] = wd_B[k]
            gf[0, k] = g_B[k]
        for i in range(n):
            qf[7 + i] = q[i]
            vf[6 + i] = qd[i]
        rnea_into(bji, bjf, qf, vf, af, gf, tf, rwork)
        for i in range(n):
            hn[i] = tf[6 + i]
    else:
        for i in range(n):  # h = C qd + G
            s = G[i]
            for k in range(n):
                s += C[i, k] * qd[k]
            hn[i] = s
    o = _read_out(out, n)  # (tau, qdd, Dm_hat: views of out)
    lam2, smin = ee_first_into(P, S, a_W, wd_B, p_W, R_WB, v_W, w_B, q, qd, r_B, J6[0:3], drift_B, H, hn, p_d, v_d,
                               a_d, q_d, qd_d, qdd_d, tau_app, o.tau, o.qdd, e, ed, S.y, o.Dm_hat, step)
    singular = 1.0 if lam2 > 0.0 else 0.0
    _write_state_rest(Sa, (True, H, hn, o.Dm_hat, v_W, w_B, a_W, wd_B), n)
    _write_out_rest(out, (e, ed, lam2, smin, singular), n)
    _write_log(log, (e, lam2, singular, smin, o.Dm_hat, a_W), n)
