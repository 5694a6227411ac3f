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

from .._jit import get3, get33, jitable, kernel, put3, some
from ..geometry import as_floats as _v  # arrays in, floats computed on
from ..geometry import euler_zyx_of
from ..layout import Layout
from .laws_ndob import lateral_limit_at, lateral_tilt

E3 = np.array([0.0, 0.0, 1.0])
TWO_PI = 2.0 * math.pi
#: Freeze position adaptation on inertial axis i when sum_k sat_k |R_ik| exceeds this (A.7 + C.3).
FREEZE_COUPLING = 0.1


@jitable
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
@jitable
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


@jitable
def _clamp_force_t(A, az_min: float, tan_tilt_max: float):
    """:func:`clamp_force` on a 3-sequence: the (clamped) force as a 3-tuple and whether a clamp acted."""
    ax, ay, az = float(A[0]), float(A[1]), float(A[2])
    clamped = False
    if az < az_min:
        az, clamped = az_min, True
    lat = math.sqrt(ax * ax + ay * ay)
    lat_max = tan_tilt_max * az
    if lat > lat_max:
        k = lat_max / lat
        ax, ay, clamped = ax * k, ay * k, True
    return (ax, ay, az), clamped


def clamp_force(A: np.ndarray, az_min: float, tan_tilt_max: float) -> tuple[np.ndarray, bool]:
    """Safety clamps of A.2 (beyond the paper): ``A_z >= az_min``, tilt of ``A`` from e3 at most
    ``atan(tan_tilt_max)`` by scaling ``A_x, A_y``. Returns the clamped force and whether a clamp acted
    (``A`` itself when none did)."""
    Ac, clamped = _clamp_force_t(A, az_min, tan_tilt_max)
    return (np.array(Ac), True) if clamped else (A, False)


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
    A, S, e, dhat_next = _position_asmc_t(m, g, _v(lam), _v(k_v), _v(k_p), _v(gamma),
                                          None if k_s is None else _v(k_s),
                                          eps, _v(bound), dt, _v(p), _v(v), _v(p_d), _v(v_d), _v(a_d), _v(dhat),
                                          None if freeze is None else _v(freeze), adapt_sign)
    return np.array(A), np.array(S), np.array(e), np.array(dhat_next)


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
    x_next, xd_next = _filter_t(wn, zeta, dt, _v(x), _v(xd), _v(u))
    return np.array(x_next), np.array(xd_next)


def attitude_outer_consistent(k_phi: np.ndarray, rpy: np.ndarray, rpy_d: np.ndarray, rpy_d_dot: np.ndarray):
    """Desired body rate, spec A.5 (correction of eq. 48): ``w_d = W(Phi) [Phi_d' + K_Phi (Phi_d - Phi)]``,
    yaw error wrapped to ``(-pi, pi]``."""
    return np.array(_outer_t(_v(k_phi), _v(rpy), _v(rpy_d), _v(rpy_d_dot)))


def attitude_outer_paper(rpy: np.ndarray, rpy_d: np.ndarray):
    """Eq. (48) literally: ``w_d = W(Phi) (Phi_d - Phi)`` (unit gain, no feedforward; yaw error wrapped)."""
    return np.array(_outer_t(None, _v(rpy), _v(rpy_d), None))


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
    out = _attitude_asmc_t(_v(J), _v(lam), _v(k_po), _v(k_i), _v(gamma), None if k_s is None else _v(k_s), eps,
                           _v(bound), dt, _v(w), _v(w_d), _v(w_d_dot), _v(chi), _v(dhat),
                           None if freeze is None else _v(freeze), adapt_sign)
    return tuple(np.array(x) for x in out)


@jitable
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
    n = q.shape[0]
    tau, S, e, dhat_next = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    arm_asmc_into(H, C, G, lam, k_v, k_p, gamma, k_s, eps, bound, dt, q, qd, q_d, qd_d, qdd_d, dhat, freeze,
                  adapt_sign, tau, S, e, dhat_next)
    return tau, S, e, dhat_next


@jitable
def arm_asmc_into(H, C, G, lam, k_v, k_p, gamma, k_s, eps, bound, dt, q, qd, q_d, qd_d, qdd_d, dhat, freeze,
                  adapt_sign, tau, S, e, dhat_next):
    """:func:`arm_asmc` into the arrays ``tau, S, e, dhat_next``, making none. ``dhat_next`` may be
    ``dhat``'s memory (each entry is read before it is written)."""
    n = q.shape[0]
    for i in range(n):
        e[i] = q[i] - q_d[i]  # (59)
        S[i] = (qd[i] - qd_d[i]) + lam[i] * e[i]  # (61) S_q = q' - q_r'
    for r in range(n):
        Hq = 0.0  # H q_r'', (60) q_r'' = q_d'' - Lambda_q e'
        Cq = 0.0  # C q_r', (60) q_r' = q_d' - Lambda_q e
        for c in range(n):
            Hq += H[r, c] * (qdd_d[c] - lam[c] * (qd[c] - qd_d[c]))
            Cq += C[r, c] * (qd_d[c] - lam[c] * e[c])
        tau[r] = Hq + Cq + G[r] - k_v[r] * (qd[r] - qd_d[r]) - k_p[r] * e[r] - dhat[r]  # (62) corrected (-Delta_hat)
    if k_s is not None:  # boundary layer (A.3 option)
        ks = some(k_s)
        for i in range(n):
            tau[i] = tau[i] - ks[i] * min(max(S[i] / eps, -1.0), 1.0)
    # (63) Delta_hat_m' = +Gamma_q S_q: forward Euler, held on frozen joints, projected on |Delta_hat_i| <= bound_i
    for i in range(n):
        dhat_next[i] = dhat[i] + dt * (adapt_sign * gamma[i] * S[i])
    if freeze is not None:
        fr = some(freeze)
        for i in range(n):
            if fr[i]:
                dhat_next[i] = dhat[i]
    for i in range(n):
        dhat_next[i] = min(max(dhat_next[i], -bound[i]), bound[i])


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
    cmd_filter: tuple  # A.5 command filter: (natural frequency [rad/s], damping ratio, its step dt [s])
    dt: float  # control period [s]
    f_max: float  # largest total thrust [N] (under-actuated clamp)
    az_min: float  # A_z lower clamp [N]
    tan_tilt_max: float  # tilt clamp of A
    freeze: bool  # freeze adaptation on saturation
    adapt_sign_p: float = 1.0
    adapt_sign_o: float = 1.0
    # Fully actuated, `lateral: tilt`: (c0 [N], k [N/N], soft), the limit f_lat_max = max(0, c0 + k |A|) of
    # laws_ndob.lateral_limit_at (c0 = f_lat_max - k f_hover) and the width of laws_ndob.soft_limit; c0 = 0:
    # level (the paper). (One field: a record of more than 30 fields is not readable in a kernel.)
    lateral: tuple = (0.0, 0.0, 0.0)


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


# -- the step on floats and 3-tuples ------------------------------------------------------------------
# uav_asmc_step does its arithmetic on floats and 3-tuples: a few hundred scalar operations, each far
# cheaper than a NumPy call on a 3-vector. The array laws above (position_asmc, attitude_asmc,
# command_filter, attitude_outer_*) are these with array inputs and results.
@jitable
def _adapt_t(dhat, rate, dt, bound, freeze):
    """:func:`adapt` on 3-sequences; ``freeze`` a 3-sequence of bools or None. Returns a 3-tuple."""
    x0, x1, x2 = dhat[0] + dt * rate[0], dhat[1] + dt * rate[1], dhat[2] + dt * rate[2]
    if freeze is not None:
        fr = some(freeze)
        x0, x1, x2 = (dhat[0] if fr[0] else x0), (dhat[1] if fr[1] else x1), (dhat[2] if fr[2] else x2)
    b0, b1, b2 = bound
    return min(max(x0, -b0), b0), min(max(x1, -b1), b1), min(max(x2, -b2), b2)


@jitable
def _sat_t(k_s, S, eps):
    return (k_s[0] * min(max(S[0] / eps, -1.0), 1.0),
            k_s[1] * min(max(S[1] / eps, -1.0), 1.0),
            k_s[2] * min(max(S[2] / eps, -1.0), 1.0))


@jitable
def _position_asmc_t(m, g, lam, k_v, k_p, gamma, k_s, eps, bound, dt, p, v, p_d, v_d, a_d, dhat, freeze,
                     adapt_sign):
    """:func:`position_asmc` on 3-sequences (3-tuples out)."""
    e = (p[0] - p_d[0], p[1] - p_d[1], p[2] - p_d[2])  # (38)
    ed = (v[0] - v_d[0], v[1] - v_d[1], v[2] - v_d[2])  # (38)
    S = (ed[0] + lam[0] * e[0], ed[1] + lam[1] * e[1], ed[2] + lam[2] * e[2])  # (39)
    A = (m * (a_d[0] - lam[0] * ed[0]) - k_v[0] * ed[0] - k_p[0] * e[0] - dhat[0],
         m * (a_d[1] - lam[1] * ed[1]) - k_v[1] * ed[1] - k_p[1] * e[1] - dhat[1],
         (m * (a_d[2] - lam[2] * ed[2]) - k_v[2] * ed[2] - k_p[2] * e[2] - dhat[2]) + m * g)  # (40)
    if k_s is not None:
        sw = _sat_t(some(k_s), S, eps)
        A = (A[0] - sw[0], A[1] - sw[1], A[2] - sw[2])
    rate = (adapt_sign * gamma[0] * S[0], adapt_sign * gamma[1] * S[1], adapt_sign * gamma[2] * S[2])
    dhat_next = _adapt_t(dhat, rate, dt, bound, freeze)
    return A, S, e, dhat_next


@jitable
def _attitude_asmc_t(J, lam, k_po, k_i, gamma, k_s, eps, bound, dt, w, w_d, w_d_dot, chi, dhat, freeze,
                     adapt_sign):
    """:func:`attitude_asmc` on 3-sequences, ``J`` as three rows (3-tuples out)."""
    e_w = (w[0] - w_d[0], w[1] - w_d[1], w[2] - w_d[2])  # (49)
    wr_dot = (w_d_dot[0] - lam[0] * e_w[0], w_d_dot[1] - lam[1] * e_w[1], w_d_dot[2] - lam[2] * e_w[2])  # (50)
    S = (e_w[0] + lam[0] * chi[0], e_w[1] + lam[1] * chi[1], e_w[2] + lam[2] * chi[2])  # (51)
    (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = J
    w0, w1, w2 = w
    Jw = (j00 * w0 + j01 * w1 + j02 * w2, j10 * w0 + j11 * w1 + j12 * w2, j20 * w0 + j21 * w1 + j22 * w2)
    Jr = (j00 * wr_dot[0] + j01 * wr_dot[1] + j02 * wr_dot[2], j10 * wr_dot[0] + j11 * wr_dot[1] + j12 * wr_dot[2],
          j20 * wr_dot[0] + j21 * wr_dot[1] + j22 * wr_dot[2])
    wJw = (w1 * Jw[2] - w2 * Jw[1], w2 * Jw[0] - w0 * Jw[2], w0 * Jw[1] - w1 * Jw[0])
    M = (Jr[0] + wJw[0] - k_po[0] * e_w[0] - k_i[0] * chi[0] - dhat[0],
         Jr[1] + wJw[1] - k_po[1] * e_w[1] - k_i[1] * chi[1] - dhat[1],
         Jr[2] + wJw[2] - k_po[2] * e_w[2] - k_i[2] * chi[2] - dhat[2])  # (52)-(53)
    if k_s is not None:
        sw = _sat_t(some(k_s), S, eps)
        M = (M[0] - sw[0], M[1] - sw[1], M[2] - sw[2])
    if freeze is not None:
        fr = some(freeze)
        chi_next = (chi[0] if fr[0] else chi[0] + dt * e_w[0], chi[1] if fr[1] else chi[1] + dt * e_w[1],
                    chi[2] if fr[2] else chi[2] + dt * e_w[2])
    else:
        chi_next = (chi[0] + dt * e_w[0], chi[1] + dt * e_w[1], chi[2] + dt * e_w[2])
    rate = (adapt_sign * gamma[0] * S[0], adapt_sign * gamma[1] * S[1], adapt_sign * gamma[2] * S[2])
    dhat_next = _adapt_t(dhat, rate, dt, bound, freeze)
    return M, S, e_w, chi_next, dhat_next


@jitable
def _euler_rates_t(phi, theta, x):
    """``W(phi, theta) x`` (spec Part 2 A.5) on floats."""
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    return (x[0] - st * x[2], cf * x[1] + sf * ct * x[2], -sf * x[1] + cf * ct * x[2])


def _filter_t(wn, zeta, dt, x, xd, u):
    """:func:`command_filter` on sequences (tuples out)."""
    if len(x) == 3:
        return _filter3_t(wn, zeta, dt, x, xd, u)
    k = wn * wn
    c = 2.0 * zeta * wn
    n = len(x)
    return (tuple(x[i] + dt * xd[i] for i in range(n)),
            tuple(xd[i] + dt * (k * (u[i] - x[i]) - c * xd[i]) for i in range(n)))


@jitable
def _filter3_t(wn, zeta, dt, x, xd, u):
    """:func:`_filter_t` on 3-sequences."""
    k = wn * wn
    c = 2.0 * zeta * wn
    return ((x[0] + dt * xd[0], x[1] + dt * xd[1], x[2] + dt * xd[2]),
            (xd[0] + dt * (k * (u[0] - x[0]) - c * xd[0]), xd[1] + dt * (k * (u[1] - x[1]) - c * xd[1]),
             xd[2] + dt * (k * (u[2] - x[2]) - c * xd[2])))


@jitable
def _outer_t(k_phi, rpy, rpy_d, rpy_d_dot):
    """The outer attitude law on 3-sequences: ``W(Phi) [Phi_d' + K_Phi e]`` with ``e = Phi_d - Phi`` (yaw
    wrapped), A.5's correction of (48); ``k_phi = None`` is (48) as printed, ``W(Phi) e`` (the matrix shown
    there is W^-1)."""
    e = (rpy_d[0] - rpy[0], rpy_d[1] - rpy[1], wrap(rpy_d[2] - rpy[2]))  # (tuples: no list is made)
    if k_phi is not None:
        e = (rpy_d_dot[0] + k_phi[0] * e[0], rpy_d_dot[1] + k_phi[1] * e[1], rpy_d_dot[2] + k_phi[2] * e[2])
    return _euler_rates_t(rpy[0], rpy[1], e)


@jitable
def _sat_row_sum(row, sat):
    """``sum_k sat_k |row_k|`` over the saturated force rows ``k < 3``, added left to right."""
    total = 0.0
    for k in range(3):
        if sat[k]:
            total = total + abs(row[k])
    return total


@jitable
def uav_asmc_step(prm: UAVParams, st: UAVState, p, v, R, w, axis_sat, p_d, v_d, a_d, rpy_ref):
    """One control period of the UAV ASMC: :func:`uav_asmc_step_floats` with its results as arrays."""
    f_B, M_B, N, d = uav_asmc_step_floats(prm, st, p, v, R, w, axis_sat, p_d, v_d, a_d, rpy_ref)
    st_next = UAVState(np.array(N.dhat_p), np.array(N.dhat_o), np.array(N.chi), np.array(N.f1_x), np.array(N.f1_v),
                       np.array(N.f2_x), np.array(N.f2_v), True)
    diag = UAVDiag(np.array(d.A), np.array(d.S_p), np.array(d.e_p), d.dhat_p, np.array(d.rpy_d), np.array(d.w_d),
                   np.array(d.S_o), d.chi, d.dhat_o, d.clamped)
    return np.array(f_B), np.array(M_B), st_next, diag


@jitable
def uav_asmc_step_floats(prm: UAVParams, st: UAVState, p, v, R, w, axis_sat, p_d, v_d, a_d, rpy_ref):
    """One control period of the UAV ASMC (spec A.1-A.7), on floats: its results are 3-tuples (no array is
    made; :func:`uav_asmc_step` gives them as arrays).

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
    Rr = _v(R)
    freeze_p = freeze_o = None  # nothing held: the adaptation runs on every axis
    if axis_sat is not None and prm.freeze:
        sa = some(axis_sat)
        sat = (bool(sa[0]), bool(sa[1]), bool(sa[2]), bool(sa[3]), bool(sa[4]), bool(sa[5]))
        if prm.fully_actuated:  # position_freeze: axis i when sum_k sat_k |R_ik| > FREEZE_COUPLING
            freeze_p = (_sat_row_sum(Rr[0], sat) > FREEZE_COUPLING, _sat_row_sum(Rr[1], sat) > FREEZE_COUPLING,
                        _sat_row_sum(Rr[2], sat) > FREEZE_COUPLING)
        else:
            freeze_p = (sat[2], sat[2], sat[2])
        freeze_o = (sat[3], sat[4], sat[5])
    dhat_p0, dhat_o0, chi0 = _v(st.dhat_p), _v(st.dhat_o), _v(st.chi)
    A, S_p, e_p, dhat_p = _position_asmc_t(prm.m, prm.g, _v(prm.lam_p), _v(prm.k_v), _v(prm.k_p), _v(prm.gamma_p),
                                           None if prm.k_s_p is None else _v(prm.k_s_p), prm.eps_p,
                                           _v(prm.bound_p), prm.dt, _v(p), _v(v), _v(p_d), _v(v_d), _v(a_d),
                                           dhat_p0, freeze_p, prm.adapt_sign_p)  # (38)-(40)
    A, clamped = _clamp_force_t(A, prm.az_min, prm.tan_tilt_max)  # A.2 safety clamps
    psi_ref = float(rpy_ref[2])
    if prm.fully_actuated:
        f_B = (Rr[0][0] * A[0] + Rr[1][0] * A[1] + Rr[2][0] * A[2],  # (58) f = R^T A
               Rr[0][1] * A[0] + Rr[1][1] * A[1] + Rr[2][1] * A[2],
               Rr[0][2] * A[0] + Rr[1][2] * A[1] + Rr[2][2] * A[2])
        rpy_raw = (float(rpy_ref[0]), float(rpy_ref[1]), psi_ref)  # A.7: Phi_d (level by default)
        c0, k_lat, soft = prm.lateral
        if c0 > 0.0:  # saturation-aware full pose: tilt toward A until its lateral part fits
            f_lat = lateral_limit_at(A, c0, k_lat, 0.0)
            roll_t, pitch_t, _, _ = lateral_tilt(A, psi_ref, f_lat, soft)
            rpy_raw = (rpy_raw[0] + roll_t, rpy_raw[1] + pitch_t, psi_ref)
            # f_B stays (58) R^T A: its lateral part in the body fits once R follows the tilted Phi_d
    else:
        if prm.thrust_norm:
            f = math.sqrt(A[0] * A[0] + A[1] * A[1] + A[2] * A[2])
        else:
            f = A[0] * Rr[0][2] + A[1] * Rr[1][2] + A[2] * Rr[2][2]  # (40) f = A^T R e3
        if f > prm.f_max or f < 0.0:
            f, clamped = min(max(f, 0.0), prm.f_max), True  # f in [0, f_max]
        f_B = (0.0, 0.0, f)
        phi_d, theta_d = desired_roll_pitch(A, psi_ref)  # (46)-(47)
        rpy_raw = (phi_d, theta_d, psi_ref)
    if clamped and prm.freeze:
        dhat_p = dhat_p0  # anti-windup: a controller-side clamp acts like a saturation
    rpy = euler_zyx_of(Rr)
    if prm.paper_outer:
        w_d = _outer_t(None, rpy, rpy_raw, None)  # (48) literal
        w_d_dot = (0.0, 0.0, 0.0)
        rpy_df = rpy_raw
        f1_x, f1_v, f2_x, f2_v = _v(st.f1_x), _v(st.f1_v), _v(st.f2_x), _v(st.f2_v)  # held
    else:
        if st.started:
            f1_x, f1_v = _v(st.f1_x), _v(st.f1_v)
            u1 = (rpy_raw[0], rpy_raw[1], f1_x[2] + wrap(rpy_raw[2] - f1_x[2]))  # filter the wrapped heading
        else:
            f1_x, f1_v, u1 = rpy_raw, (0.0, 0.0, 0.0), rpy_raw
        rpy_df = f1_x
        w_d = _outer_t(_v(prm.k_phi), rpy, f1_x, f1_v)  # (48) corrected
        f2_x, f2_v = (_v(st.f2_x), _v(st.f2_v)) if st.started else (w_d, (0.0, 0.0, 0.0))
        w_d_dot = f2_v  # the w_d filter supplies only w_d'
        wn, zeta, dt_f = prm.cmd_filter
        f1_x, f1_v = _filter3_t(wn, zeta, dt_f, f1_x, f1_v, u1)
        f2_x, f2_v = _filter3_t(wn, zeta, dt_f, f2_x, f2_v, w_d)
    M_B, S_o, e_w, chi, dhat_o = _attitude_asmc_t(_v(prm.J), _v(prm.lam_o), _v(prm.k_po), _v(prm.k_i),
                                                  _v(prm.gamma_o), None if prm.k_s_o is None else _v(prm.k_s_o),
                                                  prm.eps_o, _v(prm.bound_o), prm.dt, _v(w), w_d, w_d_dot, chi0,
                                                  dhat_o0, freeze_o, prm.adapt_sign_o)  # (49)-(53)
    st_next = UAVState(dhat_p, dhat_o, chi, f1_x, f1_v, f2_x, f2_v, True)
    return f_B, M_B, st_next, UAVDiag(A, S_p, e_p, st.dhat_p, rpy_df, w_d, S_o, st.chi, st.dhat_o, clamped)


# -- the compiled path: uav_asmc_step on packed arrays ------------------------------------------------
#: The packed parameters, state and outputs of :data:`UAV_KERNEL` (:mod:`aeroarm.layout`); each optional
#: switching gain is a presence flag and three floats.
UAV_PARAMS = Layout(UAVParams, name="asmc_uav_params", m=(), g=(), J=(3, 3), fully_actuated="bool",
                    thrust_norm="bool", paper_outer="bool", lam_p=3, k_v=3, k_p=3, gamma_p=3, k_s_p="optional3",
                    eps_p=(), bound_p=3, k_phi=3, lam_o=3, k_po=3, k_i=3, gamma_o=3, k_s_o="optional3", eps_o=(),
                    bound_o=3, cmd_filter="tuple3", dt=(), f_max=(), az_min=(), tan_tilt_max=(), freeze="bool",
                    adapt_sign_p=(), adapt_sign_o=(), lateral="tuple3")
UAV_STATE = Layout(UAVState, name="asmc_uav_state", dhat_p=3, dhat_o=3, chi=3, f1_x=3, f1_v=3, f2_x=3, f2_v=3,
                   started="bool")
#: The outputs: the command, then :class:`UAVDiag`.
UAV_OUT = Layout(name="asmc_uav_out", f_B=3, M_B=3, A=3, S_p=3, e_p=3, dhat_p=3, rpy_d=3, w_d=3, S_o=3, chi=3,
                 dhat_o=3, clamped="bool")
_read_params, _read_state, _write_state = UAV_PARAMS.reader(), UAV_STATE.reader(), UAV_STATE.writer()
_write_command, _write_diag = UAV_OUT.writer(("f_B", "M_B")), UAV_OUT.writer(UAVDiag._fields)


def pack_uav_params(prm: UAVParams) -> np.ndarray:
    """``prm`` as the float array :data:`UAV_KERNEL` reads (:data:`UAV_PARAMS`)."""
    return UAV_PARAMS.pack(prm)


def pack_uav_state(st: UAVState) -> np.ndarray:
    """``st`` as the float array :data:`UAV_KERNEL` updates in place (:data:`UAV_STATE`)."""
    return UAV_STATE.pack(st)


def unpack_uav_state(a: np.ndarray) -> UAVState:
    """The :class:`UAVState` of a packed state (arrays)."""
    return UAV_STATE.unpack(a)


def unpack_uav_diag(o: np.ndarray) -> UAVDiag:
    """The :class:`UAVDiag` of a packed output buffer (copies)."""
    out = UAV_OUT.unpack(o)
    return UAVDiag(*out[2:])


@kernel("bbvvmvsfvvvvb")
def UAV_KERNEL(Pa, Sa, p, v, R, w, axis_sat, has_sat, p_d, v_d, a_d, rpy_ref, out):
    """:func:`uav_asmc_step` with its parameters ``Pa`` and state ``Sa`` packed (:data:`UAV_PARAMS`,
    :data:`UAV_STATE`); ``axis_sat`` (6,) bool, read when ``has_sat`` is nonzero. ``Sa`` is
    updated in place and ``out`` receives the command and the diagnostics (:data:`UAV_OUT`)."""
    sat = axis_sat if has_sat != 0.0 else None
    f_B, M_B, nxt, d = uav_asmc_step_floats(_read_params(Pa, 0), _read_state(Sa, 0), p, v, R, w, sat, p_d, v_d, a_d,
                                            rpy_ref)
    _write_state(Sa, nxt, 0)
    _write_command(out, (f_B, M_B), 0)
    _write_diag(out, d, 0)


# -- the compiled path: arm_asmc on packed arrays -------------------------------------------------------
class ArmParams(NamedTuple):
    """The arm ASMC's parameters, as :func:`arm_asmc` takes them (per joint, (n,), unless noted)."""

    lam: np.ndarray
    k_v: np.ndarray
    k_p: np.ndarray
    gamma: np.ndarray
    k_s: np.ndarray | None  # None: no boundary layer
    eps: float
    bound: np.ndarray
    dt: float
    adapt_sign: float


ARM_PARAMS = Layout(ArmParams, name="asmc_arm_params", lam="n", k_v="n", k_p="n", gamma="n", k_s="optional_n",
                    eps=(), bound="n", dt=(), adapt_sign=())
#: The outputs of :data:`ARM_KERNEL`: ``tau``, the surface ``S`` and the next ``Delta_hat_m``.
ARM_OUT = Layout(name="asmc_arm_out", tau="n", S="n", dhat_next="n")
_read_arm_params, _write_arm_out = ARM_PARAMS.reader(), ARM_OUT.writer()


def pack_arm_params(lam, k_v, k_p, gamma, k_s, eps, bound, dt, adapt_sign) -> np.ndarray:
    """The arm ASMC's parameters as the float array :data:`ARM_KERNEL` reads (:data:`ARM_PARAMS`)."""
    return ARM_PARAMS.pack((lam, k_v, k_p, gamma, k_s, eps, bound, dt, adapt_sign), np.size(lam))


@kernel("bvmmvvvvvvsfb")
def ARM_KERNEL(Pa, dhat, H, C, G, q, qd, q_d, qd_d, qdd_d, freeze, has_freeze, out):
    """:func:`arm_asmc` with its parameters packed (:data:`ARM_PARAMS`): ``out`` receives :data:`ARM_OUT`;
    ``freeze`` (n,) bool is read when ``has_freeze`` is nonzero."""
    n = q.shape[0]
    P = _read_arm_params(Pa, n)
    fr = freeze if has_freeze != 0.0 else None
    tau, S, _, dhat_next = arm_asmc(H, C, G, P.lam, P.k_v, P.k_p, P.gamma, P.k_s, P.eps, P.bound, P.dt, q, qd, q_d,
                                    qd_d, qdd_d, dhat, fr, P.adapt_sign)
    _write_arm_out(out, (tau, S, dhat_next), n)
