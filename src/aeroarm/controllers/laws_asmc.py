"""The ASMC laws as pure functions of arrays (spec Part 2 A, B; paper eqs. 38-66, as corrected).

Every function takes parameters, state and inputs (floats, ndarrays, tuples) and returns the
command and the next internal state; nothing is hidden, nothing is mutated. The controller
classes (:mod:`~aeroarm.controllers.asmc`, :mod:`~aeroarm.controllers.asmc_arm`) keep the state
and call these once per control period. Integrators (``chi``, ``Delta_hat``, command filters) are
forward Euler at the control period ``dt``.

Sign convention (spec A.3, correction): ``Delta_hat`` estimates the disturbance itself, enters
the control with ``-Delta_hat`` and adapts with ``+Gamma S``. ``adapt_sign=-1`` flips the
adaptation law (the printed, positive-feedback reading); it exists for the tests that show it fails.

Frames and units: inertial z-up, gravity ``-g e3``; body FLU; ``w`` body rates [rad/s];
``Delta_p`` inertial force [N], ``Delta_o`` body moment [N m], ``Delta_m`` joint torques [N m].
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..geometry import R_to_euler_zyx, cross, euler_rate_matrix

E3 = np.array([0.0, 0.0, 1.0])
TWO_PI = 2.0 * math.pi
#: Freeze position adaptation on inertial axis i when sum_k sat_k |R_ik| exceeds this (A.7 + C.3).
FREEZE_COUPLING = 0.1


def wrap(a: float) -> float:
    """Wrap a scalar angle to ``(-pi, pi]`` [rad]."""
    a = math.fmod(a + math.pi, TWO_PI)
    if a <= 0.0:
        a += TWO_PI
    return a - math.pi


# -- gain rule (Table D) ------------------------------------------------------------------------------
def cubic_pole_gains(inertia, pole: float, lam: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gains that place the ASMC closed loop at a triple pole (spec Part 2 Table D rules).

    With ``I s^3 + (I lam + K_v) s^2 + (K_p + Gamma) s + Gamma lam = I (s + p)^3`` per axis:
    ``K_v = I (3p - lam)``, ``Gamma = I p^3 / lam``, ``K_p = 3 I p^2 - Gamma``.

    Parameters
    ----------
    inertia : float or (k,) array
        Mass [kg], principal inertia [kg m^2] or joint inertia ``H_ii`` per axis.
    pole, lam : float
        Triple pole ``p`` [1/s] and surface slope ``Lambda`` [1/s]; need ``p/3 < lam < 3p``.

    Returns
    -------
    k_v, k_p, gamma : (k,) arrays, in the units of ``inertia`` times s^-1, s^-2, s^-2
    """
    I = np.atleast_1d(np.asarray(inertia, dtype=float))
    k_v = I * (3.0 * pole - lam)
    gamma = I * pole**3 / lam
    k_p = 3.0 * I * pole**2 - gamma
    return k_v, k_p, gamma


# -- small laws -------------------------------------------------------------------------------------
def desired_roll_pitch(A: np.ndarray, psi_d: float) -> tuple[float, float]:
    """Roll and pitch that align ``R e3`` with ``a = A / |A|`` at heading ``psi_d`` (A.4, eqs. 46-47).

    ``phi_d = asin(a_x sin psi_d - a_y cos psi_d)``, ``theta_d = atan2(a_x cos psi_d + a_y sin psi_d, a_z)``
    (atan2 form; ``A/|A|``, not ``A/f``: spec A.4 corrections). Angles in rad.
    """
    ax, ay, az = float(A[0]), float(A[1]), float(A[2])
    n = math.sqrt(ax * ax + ay * ay + az * az)
    ax, ay, az = ax / n, ay / n, az / n
    s, c = math.sin(psi_d), math.cos(psi_d)
    phi_d = math.asin(max(-1.0, min(1.0, ax * s - ay * c)))  # (46) corrected
    theta_d = math.atan2(ax * c + ay * s, az)  # (47) atan2 form
    return phi_d, theta_d


def clamp_force(A: np.ndarray, az_min: float, tan_tilt_max: float) -> tuple[np.ndarray, bool]:
    """Safety clamps of A.2 (beyond the paper): ``A_z >= az_min``, tilt of ``A`` from e3 at most
    ``atan(tan_tilt_max)`` by scaling ``A_x, A_y``. Returns the clamped force and whether a clamp acted."""
    ax, ay, az = float(A[0]), float(A[1]), float(A[2])
    clamped = False
    if az < az_min:
        az, clamped = az_min, True
    lat = math.sqrt(ax * ax + ay * ay)
    lat_max = tan_tilt_max * az
    if lat > lat_max:
        k = lat_max / lat
        ax, ay, clamped = ax * k, ay * k, True
    if not clamped:
        return A, False
    return np.array([ax, ay, az]), True


def adapt(dhat: np.ndarray, rate: np.ndarray, dt: float, bound: np.ndarray, freeze) -> np.ndarray:
    """Forward-Euler adaptation ``dhat + dt rate`` held on frozen axes, projected on ``|dhat_i| <= bound_i``.

    ``freeze`` is a bool array (True = hold that axis) or ``None`` (nothing frozen)."""
    nxt = dhat + dt * rate
    if freeze is not None:
        nxt = np.where(freeze, dhat, nxt)
    return np.minimum(np.maximum(nxt, -bound), bound)


def position_asmc(m, g, lam, k_v, k_p, gamma, k_s, eps, bound, dt, p, v, p_d, v_d, a_d, dhat, freeze,
                  adapt_sign=1.0):
    """Position ASMC, spec A.1-A.3 (paper eqs. 38-40, corrected): desired total rotor force ``A``.

    Parameters
    ----------
    m, g : float
        Nominal mass [kg], gravity [m/s^2].
    lam, k_v, k_p, gamma : (3,)
        ``Lambda_p`` [1/s], force gains ``K_v`` [N s/m], ``K_p`` [N/m], ``Gamma_p`` [N/(m s)].
    k_s, eps : (3,) or None, float
        Boundary-layer gain [N] and width [m/s] (``None``: no switching term, the paper's law).
    bound : (3,)
        Projection bound on ``|Delta_hat_p|`` [N] (``inf``: none).
    dt : float
        Control period [s].
    p, v, p_d, v_d, a_d : (3,)
        Position, velocity (inertial) and their references.
    dhat : (3,)
        ``Delta_hat_p`` [N], inertial.
    freeze : (3,) bool or None
        Axes whose adaptation is held (saturation); ``None``: none.

    Returns
    -------
    A : (3,) desired rotor force, inertial [N]; S : (3,) surface [m/s]; e : (3,) position error [m];
    dhat_next : (3,) ``Delta_hat_p`` at the next period.
    """
    e = p - p_d  # (38)
    ed = v - v_d  # (38)
    xr_dd = a_d - lam * ed  # (39) x_r'' = a_d - Lambda_p e'
    S = ed + lam * e  # (39) S_p = e' + Lambda_p e = v - x_r'
    # (40) corrected: A = m g e3 + m x_r'' - K_v e' - K_p e - Delta_hat
    A = m * xr_dd - k_v * ed - k_p * e - dhat
    A[2] += m * g
    if k_s is not None:
        A -= k_s * np.minimum(np.maximum(S / eps, -1.0), 1.0)  # boundary layer -K_s sat(S/eps) (A.3 option)
    dhat_next = adapt(dhat, adapt_sign * gamma * S, dt, bound, freeze)  # (40) Delta_hat' = +Gamma_p S_p
    return A, S, e, dhat_next


def position_freeze(sat_f: np.ndarray, R: np.ndarray, fully_actuated: bool):
    """Which inertial axes of ``A`` to freeze given the saturated body force rows ``sat_f`` (3,) bool.

    Under-actuated: all three when ``f_z`` is saturated (``f = A^T R e3`` mixes all of them).
    Fully actuated (``A = R f``): axis i when ``sum_k sat_k |R_ik| > FREEZE_COUPLING``.
    Returns a (3,) bool array (all False when nothing is frozen).
    """
    if not fully_actuated:
        return np.full(3, bool(sat_f[2]))
    return (np.abs(R) @ sat_f.astype(np.float64)) > FREEZE_COUPLING


def command_filter(wn: float, zeta: float, dt: float, x: np.ndarray, xd: np.ndarray, u: np.ndarray):
    """Second-order command filter ``x'' = wn^2 (u - x) - 2 zeta wn x'`` (A.5), one forward-Euler step.

    Returns ``(x_next, xd_next)``; the outputs at this period are the current ``(x, xd)``.
    """
    return x + dt * xd, xd + dt * (wn * wn * (u - x) - 2.0 * zeta * wn * xd)


def attitude_outer_consistent(k_phi: np.ndarray, rpy: np.ndarray, rpy_d: np.ndarray, rpy_d_dot: np.ndarray):
    """Desired body rate, spec A.5 (correction of eq. 48): ``w_d = W(Phi) [Phi_d' + K_Phi (Phi_d - Phi)]``,
    yaw error wrapped to ``(-pi, pi]``."""
    e = rpy_d - rpy
    e[2] = wrap(float(e[2]))
    return euler_rate_matrix(rpy[0], rpy[1]) @ (rpy_d_dot + k_phi * e)  # (48) corrected


def attitude_outer_paper(rpy: np.ndarray, rpy_d: np.ndarray):
    """Eq. (48) literally: ``w_d = W(Phi) (Phi_d - Phi)`` (unit gain, no feedforward; yaw error wrapped)."""
    e = rpy_d - rpy
    e[2] = wrap(float(e[2]))
    return euler_rate_matrix(rpy[0], rpy[1]) @ e  # (48) as printed (the matrix shown is W^-1)


def attitude_asmc(J, lam, k_po, k_i, gamma, k_s, eps, bound, dt, w, w_d, w_d_dot, chi, dhat, freeze,
                  adapt_sign=1.0):
    """Attitude ASMC, spec A.6 (paper eqs. 49-53, corrected): body moment ``M``.

    Parameters
    ----------
    J : (3, 3)
        Nominal inertia [kg m^2], body frame.
    lam, k_po, k_i, gamma : (3,)
        ``Lambda_o`` [1/s], ``K_po`` [N m s], ``K_i`` [N m], ``Gamma_o`` [N m].
    k_s, eps : (3,) or None, float
        Boundary-layer gain [N m] and width [rad/s] (``None``: none).
    freeze : (3,) bool or None
        Moment axes saturated last period: ``Delta_hat_o`` and ``chi`` are held there (anti-windup).
    bound : (3,)
        Projection bound on ``|Delta_hat_o|`` [N m].
    w, w_d, w_d_dot : (3,)
        Body rate, desired body rate, its derivative.
    chi : (3,)
        Integral state ``int e_w dt`` [rad].
    dhat : (3,)
        ``Delta_hat_o`` [N m], body frame.

    Returns
    -------
    M : (3,) [N m]; S : (3,) surface [rad/s]; e_w : (3,) rate error; chi_next, dhat_next : (3,)
    """
    e_w = w - w_d  # (49)
    wr_dot = w_d_dot - lam * e_w  # (50) corrected: w_r = w_d - Lambda_o chi
    S = e_w + lam * chi  # (51) S_o = w - w_r
    Jw = J @ w
    M = J @ wr_dot + cross(w, Jw) - k_po * e_w - k_i * chi - dhat  # (52)-(53) corrected (-Delta_hat)
    if k_s is not None:
        M -= k_s * np.minimum(np.maximum(S / eps, -1.0), 1.0)  # boundary layer (A.3 option)
    chi_next = chi + dt * e_w  # chi' = e_w
    if freeze is not None:
        chi_next = np.where(freeze, chi, chi_next)  # anti-windup: hold chi on saturated moment axes
    dhat_next = adapt(dhat, adapt_sign * gamma * S, dt, bound, freeze)  # (53) Delta_hat_o' = +Gamma_o S_o
    return M, S, e_w, chi_next, dhat_next


def arm_asmc(H, C, G, lam, k_v, k_p, gamma, k_s, eps, bound, dt, q, qd, q_d, qd_d, qdd_d, dhat, freeze,
             adapt_sign=1.0):
    """Arm ASMC, Slotine-Li form, spec B (paper eqs. 59-63, corrected).

    Parameters
    ----------
    H, C : (n, n)
        Nominal ``H(q)`` [kg m^2] and Christoffel-consistent ``C(q, qd)`` [kg m^2/s].
    G : (n,)
        Nominal gravity torques at the measured (or level) UAV attitude [N m].
    lam, k_v, k_p, gamma : (n,)
        ``Lambda_q`` [1/s], ``K_vq`` [N m s], ``K_pq`` [N m], ``Gamma_q`` [N m].
    k_s, eps : (n,) or None, float
        Boundary-layer gain [N m] and width [rad/s] (``None``: none).
    bound : (n,)
        Projection bound on ``|Delta_hat_m|`` [N m].
    q, qd, q_d, qd_d, qdd_d : (n,)
        Joint state and reference.
    dhat : (n,)
        ``Delta_hat_m`` [N m].
    freeze : (n,) bool or None
        Joints whose adaptation is held (torque clipped last period); ``None``: none.

    Returns
    -------
    tau : (n,) [N m]; S : (n,) surface [rad/s]; e : (n,) [rad]; dhat_next : (n,)
    """
    e = q - q_d  # (59)
    ed = qd - qd_d  # (59)
    qr_d = qd_d - lam * e  # (60) q_r' = q_d' - Lambda_q e
    qr_dd = qdd_d - lam * ed  # (60) q_r'' = q_d'' - Lambda_q e'
    S = ed + lam * e  # (61) S_q = q' - q_r'
    tau = H @ qr_dd + C @ qr_d + G - k_v * ed - k_p * e - dhat  # (62) corrected (-Delta_hat)
    if k_s is not None:
        tau = tau - k_s * np.minimum(np.maximum(S / eps, -1.0), 1.0)  # boundary layer (A.3 option)
    dhat_next = adapt(dhat, adapt_sign * gamma * S, dt, bound, freeze)  # (63) Delta_hat_m' = +Gamma_q S_q
    return tau, S, e, dhat_next


# -- Lyapunov functions (for tests and diagnostics) -------------------------------------------------
def lyapunov_position(m, lam, k_v, k_p, gamma, e, S, dtilde) -> float:
    """``L_p = 1/2 [S^T m S + D~^T Gamma^-1 D~ + e^T (Lambda K_v + K_p) e]`` (42)."""
    return 0.5 * float(m * S @ S + dtilde @ (dtilde / gamma) + e @ ((lam * k_v + k_p) * e))


def lyapunov_attitude(J, lam, k_po, k_i, gamma, chi, S, dtilde) -> float:
    """``L_o = 1/2 [S^T J S + D~^T Gamma^-1 D~ + chi^T (Lambda K_po + K_i) chi]`` (54)."""
    return 0.5 * float(S @ (J @ S) + dtilde @ (dtilde / gamma) + chi @ ((lam * k_po + k_i) * chi))


def lyapunov_arm(H, lam, k_v, k_p, gamma, e, S, dtilde) -> float:
    """``L_q = 1/2 [S^T H S + D~^T Gamma^-1 D~ + e^T (Lambda K_vq + K_pq) e]`` (64)."""
    return 0.5 * float(S @ (H @ S) + dtilde @ (dtilde / gamma) + e @ ((lam * k_v + k_p) * e))


# -- the whole UAV law -------------------------------------------------------------------------------
class UAVParams(NamedTuple):
    """Parameters of :func:`uav_asmc_step` (a tuple; see :class:`~aeroarm.controllers.asmc.ASMC`)."""

    m: float  # nominal mass [kg]
    g: float  # [m/s^2]
    J: np.ndarray  # (3, 3) nominal inertia [kg m^2]
    fully_actuated: bool
    thrust_norm: bool  # f = |A| instead of A^T R e3 (under-actuated)
    paper_outer: bool  # attitude_outer: paper (eq. 48 literally)
    lam_p: np.ndarray
    k_v: np.ndarray
    k_p: np.ndarray
    gamma_p: np.ndarray
    k_s_p: np.ndarray | None  # None: no boundary layer
    eps_p: float
    bound_p: np.ndarray
    k_phi: np.ndarray
    lam_o: np.ndarray
    k_po: np.ndarray
    k_i: np.ndarray
    gamma_o: np.ndarray
    k_s_o: np.ndarray | None
    eps_o: float
    bound_o: np.ndarray
    wn: float  # command filter natural frequency [rad/s]
    zeta: float
    dt: float  # control period [s]
    f_max: float  # largest total thrust [N] (under-actuated clamp)
    az_min: float  # A_z lower clamp [N]
    tan_tilt_max: float  # tilt clamp of A
    freeze: bool  # freeze adaptation on saturation
    adapt_sign_p: float = 1.0
    adapt_sign_o: float = 1.0


class UAVState(NamedTuple):
    """Internal state of :func:`uav_asmc_step` (all restored by ``reset``)."""

    dhat_p: np.ndarray  # (3,) Delta_hat_p [N], inertial
    dhat_o: np.ndarray  # (3,) Delta_hat_o [N m], body
    chi: np.ndarray  # (3,) int e_w dt [rad]
    f1_x: np.ndarray  # (3,) filtered Phi_d [rad]
    f1_v: np.ndarray  # (3,) its rate [rad/s]
    f2_x: np.ndarray  # (3,) filtered w_d [rad/s]
    f2_v: np.ndarray  # (3,) w_d' [rad/s^2]
    started: bool  # filters initialised on the first command

    @classmethod
    def initial(cls) -> "UAVState":
        z = np.zeros
        return cls(z(3), z(3), z(3), z(3), z(3), z(3), z(3), False)


class UAVDiag(NamedTuple):
    """Values at this period, for the log (the ones the command used)."""

    A: np.ndarray
    S_p: np.ndarray
    e_p: np.ndarray
    dhat_p: np.ndarray
    rpy_d: np.ndarray
    w_d: np.ndarray
    S_o: np.ndarray
    chi: np.ndarray
    dhat_o: np.ndarray
    clamped: bool


def uav_asmc_step(prm: UAVParams, st: UAVState, p, v, R, w, axis_sat, p_d, v_d, a_d, rpy_ref):
    """One control period of the UAV ASMC (spec A.1-A.7).

    Parameters
    ----------
    prm : UAVParams
    st : UAVState
    p, v : (3,) position [m], velocity [m/s], inertial
    R : (3, 3) attitude, body to inertial
    w : (3,) body rate [rad/s]
    axis_sat : (6,) bool or None, allocation saturation flags of the last period
        ``[f_x, f_y, f_z, M_x, M_y, M_z]`` (``None``: nothing saturated)
    p_d, v_d, a_d : (3,) reference
    rpy_ref : (3,) commanded attitude (fully actuated); only the heading ``rpy_ref[2]`` (under-actuated)

    Returns
    -------
    f_B : (3,) body force [N]; M_B : (3,) body moment [N m]; st_next : UAVState; diag : UAVDiag
    """
    freeze_p = np.zeros(3, dtype=np.bool_)  # nothing held: the adaptation runs on every axis
    freeze_o = np.zeros(3, dtype=np.bool_)
    if axis_sat is not None:
        if prm.freeze:
            freeze_p = position_freeze(axis_sat[:3], R, prm.fully_actuated)
            freeze_o = axis_sat[3:6] > 0
    A, S_p, e_p, dhat_p = position_asmc(prm.m, prm.g, prm.lam_p, prm.k_v, prm.k_p, prm.gamma_p, prm.k_s_p,
                                        prm.eps_p, prm.bound_p, prm.dt, p, v, p_d, v_d, a_d, st.dhat_p,
                                        freeze_p, prm.adapt_sign_p)  # (38)-(40)
    A, clamped = clamp_force(A, prm.az_min, prm.tan_tilt_max)  # A.2 safety clamps
    if prm.fully_actuated:
        f_B = R.T @ A  # (58) f = R^T A
        rpy_raw = np.array([float(rpy_ref[0]), float(rpy_ref[1]), float(rpy_ref[2])])  # A.7: Phi_d (level by default)
    else:
        if prm.thrust_norm:
            f = math.sqrt(float(A @ A))
        else:
            f = A[0] * R[0, 2] + A[1] * R[1, 2] + A[2] * R[2, 2]  # (40) f = A^T R e3
        if f > prm.f_max or f < 0.0:
            f, clamped = min(max(f, 0.0), prm.f_max), True  # f in [0, f_max]
        f_B = np.array([0.0, 0.0, f])
        phi_d, theta_d = desired_roll_pitch(A, float(rpy_ref[2]))  # (46)-(47)
        rpy_raw = np.array([phi_d, theta_d, float(rpy_ref[2])])
    if clamped and prm.freeze:
        dhat_p = st.dhat_p  # anti-windup: a controller-side clamp acts like a saturation
    rpy = R_to_euler_zyx(R)
    if prm.paper_outer:
        w_d = attitude_outer_paper(rpy, rpy_raw)  # (48) literal
        w_d_dot = np.zeros(3)
        rpy_df = rpy_raw
        f1_x, f1_v, f2_x, f2_v = st.f1_x, st.f1_v, st.f2_x, st.f2_v
    else:
        if st.started:
            f1_x, f1_v = st.f1_x, st.f1_v
            u1 = rpy_raw.copy()
            u1[2] = float(f1_x[2]) + wrap(float(rpy_raw[2] - f1_x[2]))  # filter the wrapped heading
        else:
            f1_x, f1_v, u1 = rpy_raw, np.zeros(3), rpy_raw
        rpy_df = f1_x
        w_d = attitude_outer_consistent(prm.k_phi, rpy, f1_x, f1_v)  # (48) corrected
        f2_x, f2_v = (st.f2_x, st.f2_v) if st.started else (w_d, np.zeros(3))
        w_d_dot = f2_v  # the w_d filter supplies only w_d'
        f1_x, f1_v = command_filter(prm.wn, prm.zeta, prm.dt, f1_x, f1_v, u1)
        f2_x, f2_v = command_filter(prm.wn, prm.zeta, prm.dt, f2_x, f2_v, w_d)
    M_B, S_o, e_w, chi, dhat_o = attitude_asmc(prm.J, prm.lam_o, prm.k_po, prm.k_i, prm.gamma_o, prm.k_s_o,
                                               prm.eps_o, prm.bound_o, prm.dt, w, w_d, w_d_dot, st.chi,
                                               st.dhat_o, freeze_o, prm.adapt_sign_o)  # (49)-(53)
    st_next = UAVState(dhat_p, dhat_o, chi, f1_x, f1_v, f2_x, f2_v, True)
    diag = UAVDiag(A, S_p, e_p, st.dhat_p, rpy_df, w_d, S_o, st.chi, st.dhat_o, clamped)
    return f_B, M_B, st_next, diag
