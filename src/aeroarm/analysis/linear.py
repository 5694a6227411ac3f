"""Closed-loop sensitivities of the paper's controllers, linearised about hover (closed forms).

Each loop, per axis (or per arm, with matrices), about a constant reference with small errors, is
written as ``Z(s) e = N(s) D``: ``e`` the error (position [m], attitude [rad] or joints [rad]),
``D`` an additive disturbance at the plant input (force [N], body moment [N m], joint torque
[N m]). The *plant* inertia ``I'`` (mass, principal inertia, ``H(q)``) may differ from the
controller's nominal ``I``: the NDOB then observes the lumped ``D - (I' - I) s^2 e``, the ASMC
sees the larger inertia in its loop. The derivations follow the laws of
:mod:`aeroarm.controllers.laws_ndob` and :mod:`aeroarm.controllers.laws_asmc` (controller at
1 kHz is treated as continuous).

Position, NDOBC (spec Part 1 D.1), ``e = e_v + k1 e_P``, observer ``D_hat' = K (D_eq - D_hat) + beta e``::

    [I' s^2 + I k1 s + k2 (s + k1) + (beta (s + k1) - K (I' - I) s^2) / (s + K)] e_P = s / (s + K) D

(nominal: ``(s + k1) [(I s + k2)(s + K) + beta] e_P = s D``, poles ``-k1, -k2/I, -K`` for small beta).

Attitude, NDOBC, fully actuated, level reference (D.3-D.4), ``e_R ~ angle``::

    [J' s^2 + K_w s + K_R + (beta (s + c/J) - K (J' - J) s^2) / (s + K)] phi = s / (s + K) D

Position, ASMC (A.1-A.3): ``Z = I' s^2 + (I Lambda + K_v) s + K_p + Gamma (s + Lambda) / s``,
``N = 1`` (nominal: ``s Z = I (s + p)^3`` with the Table D rule).

Attitude, ASMC, fully actuated, level reference: the outer loop ``w_d = -K_Phi Phi`` (A.5), the
command filter ``F(s) = wn^2 / (s^2 + 2 zeta wn s + wn^2)`` giving ``w_d' = s F w_d``, the inner
surface on ``e_w = (s + K_Phi) phi`` with ``chi = e_w / s`` (49)-(53)::

    Z = J' s^2 + J K_Phi s F + (J Lambda + K_po)(s + K_Phi) + K_i (s + K_Phi) / s
        + Gamma (s + K_Phi)(s + Lambda) / s^2

Arm, ASMC (B) and NDOB (E), matrices at ``q_home`` (Coriolis terms vanish to first order; the
gravity model error is a constant the integral action removes): time responses to a step of
joint torque come from the state-space forms and the matrix exponential
(:func:`arm_step_response`).

A sinusoid ``D = F sin(w t)`` gives ``e = |G(jw)| F sin(w t + .)``, whose mean ``|e|`` is
``(2/pi) |G(jw)| F`` (:func:`mean_abs_sinusoid`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm


def _s(omega) -> np.ndarray:
    return 1j * np.asarray(omega, dtype=float)


def ndob_sensitivity(omega, I_plant: float, I_nom: float, k1: float, k2: float, K: float, beta: float):
    """``e / D`` of the NDOBC position loop of one axis at ``s = j omega`` [m/N].

    ``k1`` [1/s], ``k2`` [N s/m], ``K`` = K_dp [1/s], ``beta`` = beta_p [N/m]."""
    s = _s(omega)
    Z = I_plant * s**2 + I_nom * k1 * s + k2 * (s + k1) + (beta * (s + k1) - K * (I_plant - I_nom) * s**2) / (s + K)
    return (s / (s + K)) / Z


def ndob_attitude_sensitivity(omega, J_plant: float, J_nom: float, K_R: float, K_w: float, K: float,
                              beta: float, c: float):
    """``angle / moment`` of the fully actuated NDOBC attitude loop of one body axis [rad/(N m)]."""
    s = _s(omega)
    Z = J_plant * s**2 + K_w * s + K_R + (beta * (s + c / J_nom) - K * (J_plant - J_nom) * s**2) / (s + K)
    return (s / (s + K)) / Z


def asmc_sensitivity(omega, I_plant: float, I_nom: float, lam: float, k_v: float, k_p: float, gamma: float):
    """``e / D`` of the ASMC position loop of one axis [m/N] (also a decoupled arm joint)."""
    s = _s(omega)
    return 1.0 / (I_plant * s**2 + (I_nom * lam + k_v) * s + k_p + gamma * (s + lam) / s)


def asmc_attitude_sensitivity(omega, J_plant: float, J_nom: float, k_phi: float, lam: float, k_po: float,
                              k_i: float, gamma: float, wn: float, zeta: float):
    """``angle / moment`` of the fully actuated ASMC attitude cascade of one body axis [rad/(N m)]."""
    s = _s(omega)
    F = wn**2 / (s**2 + 2.0 * zeta * wn * s + wn**2)
    Z = (J_plant * s**2 + J_nom * k_phi * s * F + (J_nom * lam + k_po) * (s + k_phi)
         + k_i * (s + k_phi) / s + gamma * (s + k_phi) * (s + lam) / s**2)
    return 1.0 / Z


def mean_abs_sinusoid(G, amplitude) -> np.ndarray:
    """Mean of ``|e(t)|`` for ``e = |G| amplitude sin(.)``: ``(2/pi) |G| amplitude``."""
    return (2.0 / np.pi) * np.abs(G) * np.abs(np.asarray(amplitude, dtype=float))


def mean_norm_of_sinusoids(G, amplitude, freq_hz, phase, *, duration: float = 30.0, n: int = 30001) -> float:
    """Mean over ``[0, duration]`` of ``|| e(t) ||`` with ``e_i = |G_i| A_i sin(2 pi f_i t + phi_i + arg G_i)``
    (the steady-state response of three axes to three sinusoids)."""
    t = np.linspace(0.0, duration, n)
    G = np.asarray(G)
    A = np.abs(G) * np.asarray(amplitude, dtype=float)
    arg = (2.0 * np.pi * np.asarray(freq_hz, dtype=float)[:, None] * t[None, :]
           + np.asarray(phase, dtype=float)[:, None] + np.angle(G)[:, None])
    e = A[:, None] * np.sin(arg)
    return float(np.mean(np.linalg.norm(e, axis=0)))


# -- per-controller helpers (the gains are read from the controller objects) ----------------------------
def uav_position_sensitivity(uav_ctrl, mass_plant: float, omega) -> np.ndarray:
    """(3,) complex ``e_P / D_p`` of a UAV controller (NDOBC or ASMC) per axis at ``omega`` (3,)."""
    omega = np.asarray(omega, dtype=float)
    name = getattr(uav_ctrl, "name", "")
    if name == "ndobc":
        P = uav_ctrl.P
        return np.array([ndob_sensitivity(omega[i], mass_plant, P.m, P.k1[i], P.k2[i], P.K_dp[i], P.beta_p[i])
                         for i in range(3)])
    if name == "asmc":
        P = uav_ctrl.params
        return np.array([asmc_sensitivity(omega[i], mass_plant, P.m, P.lam_p[i], P.k_v[i], P.k_p[i],
                                          P.gamma_p[i]) for i in range(3)])
    raise ValueError(f"controller {name!r}: expected ndobc or asmc")


def uav_attitude_sensitivity(uav_ctrl, J_plant, omega) -> np.ndarray:
    """(3,) complex ``angle / D_o`` of a fully actuated UAV controller per body axis at ``omega`` (3,)."""
    omega = np.asarray(omega, dtype=float)
    Jp = np.diag(np.asarray(J_plant, dtype=float))
    name = getattr(uav_ctrl, "name", "")
    if name == "ndobc":
        P = uav_ctrl.P
        Jn = np.diag(P.J)
        return np.array([ndob_attitude_sensitivity(omega[i], Jp[i], Jn[i], P.K_R[i], P.K_w[i], P.K_do[i],
                                                   P.beta_o[i], P.c) for i in range(3)])
    if name == "asmc":
        P = uav_ctrl.params
        Jn = np.diag(P.J)
        wn, zeta = P.cmd_filter[0], P.cmd_filter[1]  # A.5 command filter
        return np.array([asmc_attitude_sensitivity(omega[i], Jp[i], Jn[i], P.k_phi[i], P.lam_o[i], P.k_po[i],
                                                   P.k_i[i], P.gamma_o[i], wn, zeta) for i in range(3)])
    raise ValueError(f"controller {name!r}: expected ndobc or asmc")


# -- the arm: state space and step responses --------------------------------------------------------
@dataclass(frozen=True)
class LinearArm:
    """``x' = A x + B d`` with ``x = (e, e', z)``: ``z`` the ASMC ``Delta_hat`` or the NDOB estimate."""

    A: np.ndarray
    B: np.ndarray
    n: int


def arm_asmc_linear(H_plant, H_nom, lam, k_v, k_p, gamma) -> LinearArm:
    """The arm ASMC (62)-(63) about a constant reference: ``H' e'' = -H Lambda e' - K_v e' - K_p e - Dh + d``,
    ``Dh' = Gamma (e' + Lambda e)``."""
    Hp = np.asarray(H_plant, dtype=float)
    Hn = np.asarray(H_nom, dtype=float)
    n = Hp.shape[0]
    L, Kv, Kp, Gm = (np.diag(np.broadcast_to(np.asarray(x, dtype=float), (n,))) for x in (lam, k_v, k_p, gamma))
    Hi = np.linalg.inv(Hp)
    A = np.zeros((3 * n, 3 * n))
    A[:n, n:2 * n] = np.eye(n)
    A[n:2 * n, :n] = -Hi @ Kp
    A[n:2 * n, n:2 * n] = -Hi @ (Hn @ L + Kv)
    A[n:2 * n, 2 * n:] = -Hi
    A[2 * n:, :n] = Gm @ L
    A[2 * n:, n:2 * n] = Gm
    B = np.zeros((3 * n, n))
    B[n:2 * n] = Hi
    return LinearArm(A, B, n)


def arm_ndob_linear(H_plant, H_nom, gamma, gamma_v, gamma_p, K_o) -> LinearArm:
    """The arm NDOB controller (33)-(35) about a constant reference:
    ``tau = -H gamma e' - gamma_v e' - gamma_p e - Dh``, ``Dh' = K_o H^-1 (D_eq - Dh)`` with
    ``D_eq = H e'' - tau`` (the nominal model's residual: ``d + (H - H') e''``)."""
    Hp = np.asarray(H_plant, dtype=float)
    Hn = np.asarray(H_nom, dtype=float)
    n = Hp.shape[0]
    Gm, Gv, Gp = (np.diag(np.broadcast_to(np.asarray(x, dtype=float), (n,))) for x in (gamma, gamma_v, gamma_p))
    Hi = np.linalg.inv(Hp)
    T_x = np.hstack([-Gp, -(Hn @ Gm + Gv), -np.eye(n)])  # tau = T_x x
    acc_x = Hi @ T_x  # e'' = H'^-1 (tau + d)
    acc_d = Hi
    W = np.asarray(K_o, dtype=float) @ np.linalg.inv(Hn)
    # D_eq - Dh = H e'' - tau - Dh
    res_x = Hn @ acc_x - T_x - np.hstack([np.zeros((n, 2 * n)), np.eye(n)])
    res_d = Hn @ acc_d
    A = np.zeros((3 * n, 3 * n))
    A[:n, n:2 * n] = np.eye(n)
    A[n:2 * n] = acc_x
    A[2 * n:] = W @ res_x
    B = np.zeros((3 * n, n))
    B[n:2 * n] = acc_d
    B[2 * n:] = W @ res_d
    return LinearArm(A, B, n)


def arm_step_response(sys: LinearArm, d, t) -> np.ndarray:
    """Joint errors ``e(t)`` (len(t), n) after a step ``d`` [N m] of joint torque at ``t = 0`` from rest:
    ``x(t) = int_0^t expm(A s) ds B d``, from the exponential of the augmented matrix
    ``[[A, B d], [0, 0]]``. On a uniform grid ``t`` one exponential is taken and stepped."""
    t = np.asarray(t, dtype=float)
    n3 = sys.A.shape[0]
    M = np.zeros((n3 + 1, n3 + 1))
    M[:n3, :n3] = sys.A
    M[:n3, n3] = sys.B @ np.asarray(d, dtype=float)
    out = np.empty((len(t), sys.n))
    steps = np.diff(t)
    if len(t) > 1 and np.allclose(steps, steps[0], rtol=1e-9, atol=0.0) and steps[0] > 0:
        x = expm(M * t[0])[:, n3]
        Phi = expm(M * steps[0])
        for k in range(len(t)):
            out[k] = x[:sys.n]
            x = Phi @ x
        return out
    for k, tk in enumerate(t):
        out[k] = expm(M * tk)[:sys.n, n3]
    return out


def stable(sys: LinearArm) -> bool:
    return bool(np.all(np.real(np.linalg.eigvals(sys.A)) < 0.0))
