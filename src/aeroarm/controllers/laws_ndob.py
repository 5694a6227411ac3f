"""Per-step laws of the NDOB-based controllers as pure functions of arrays (spec Part 1 D, E).

Every function here takes parameters, state and inputs (floats, ndarrays and tuples only) and
returns the command and the new internal state; nothing is hidden. The classes in
:mod:`~aeroarm.controllers.ndobc` and :mod:`~aeroarm.controllers.ndob_arm` hold the state between
calls and evaluate the models (``H``, ``C``, ``G``) that these functions take as inputs.

Equation numbers ``(n)`` are the paper's [Pn] as corrected in the spec (z-up, Part 1 A).

Sampled data. The controller runs every ``dt``; the wrench applied over ``[t_{k-1}, t_k]`` is
the measured ``applied_*`` of step ``k``. Each observer state is advanced by forward Euler over
that interval *at its start*: ``y_k = y_{k-1} + dt * ydot(x_{k-1}, u_applied)``, with the
observer inputs of step ``k-1`` kept in the state (``prev_*``). This is exact forward Euler of
the observer ODE with the command actually applied (spec D: "feed the observers the applied
force"), not a mix of ``x_k`` with ``u_{k-1}``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import get3, get33, jitable, kernel, matvec, put3, put33
from ..geometry import as_floats as _v  # arrays in, floats computed on
from ..geometry import euler_zyx_of, quat_of
from ..layout import Layout

#: ``|A|`` and ``|b3d x b1c|`` below this are degenerate (D.2 guards).
EPS_DEGENERATE = 1e-6
#: Modes of the desired body rate (D.2): analytic (default), filtered log-difference, flatness only.
OMEGA_ANALYTIC, OMEGA_NUMERIC, OMEGA_FF = 0, 1, 2

_Z3 = np.zeros(3)
#: Body directions at which ``lateral: tilt`` samples the lateral authority (every 5 deg; the least is used).
N_LAT = 72
_Z3T = (0.0, 0.0, 0.0)


# ------------------------------------------------------------------------------------------------
# Small building blocks. The desired-attitude chain works on 3-tuples of floats: a few dozen
# 3-vector operations per step cost ~0.3 us each this way, against ~1-3 us as NumPy calls.
# ------------------------------------------------------------------------------------------------
@jitable
def _t(x):
    """A 3-vector (array or 3-sequence) as a 3-tuple of floats."""
    return (float(x[0]), float(x[1]), float(x[2]))


@jitable
def _scale(s, a):
    return (s * a[0], s * a[1], s * a[2])


@jitable
def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@jitable
def _lin(sa, a, sb, b):
    """``sa a + sb b``."""
    return (sa * a[0] + sb * b[0], sa * a[1] + sb * b[1], sa * a[2] + sb * b[2])


@jitable
def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@jitable
def _mul(a, b):
    """Per-axis product (a gain vector times a vector)."""
    return (a[0] * b[0], a[1] * b[1], a[2] * b[2])


@jitable
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@jitable
def _mv(M, x):
    """``M x`` for ``M`` given as three rows."""
    r0, r1, r2 = M
    return (r0[0] * x[0] + r0[1] * x[1] + r0[2] * x[2], r1[0] * x[0] + r1[1] * x[1] + r1[2] * x[2],
            r2[0] * x[0] + r2[1] * x[1] + r2[2] * x[2])


@jitable
def _mtv(M, x):
    """``M^T x`` for ``M`` given as three rows."""
    r0, r1, r2 = M
    return (r0[0] * x[0] + r1[0] * x[1] + r2[0] * x[2], r0[1] * x[0] + r1[1] * x[1] + r2[1] * x[2],
            r0[2] * x[0] + r1[2] * x[1] + r2[2] * x[2])


@jitable
def _mtm(A, B):
    """``A^T B`` for matrices given as three rows (rows of the result)."""
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = A
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = B
    return ((a00 * b00 + a10 * b10 + a20 * b20, a00 * b01 + a10 * b11 + a20 * b21, a00 * b02 + a10 * b12 + a20 * b22),
            (a01 * b00 + a11 * b10 + a21 * b20, a01 * b01 + a11 * b11 + a21 * b21, a01 * b02 + a11 * b12 + a21 * b22),
            (a02 * b00 + a12 * b10 + a22 * b20, a02 * b01 + a12 * b11 + a22 * b21, a02 * b02 + a12 * b12 + a22 * b22))


@jitable
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@jitable
def _cross_rates(a, a_d, a_dd, b, b_d, b_dd):
    """``a x b`` and its first two time derivatives (product rule)."""
    c = _cross(a, b)
    c_d = _add(_cross(a_d, b), _cross(a, b_d))
    c_dd = _add(_add(_cross(a_dd, b), _scale(2.0, _cross(a_d, b_d))), _cross(a, b_dd))
    return c, c_d, c_dd


@jitable
def unit_rates(a, a_d, a_dd):
    """``u = a / |a|`` and its first two time derivatives (spec D.2); 3-sequences in, 3-tuples out.

    ``u_d = (a_d - u alpha_d) / alpha``, ``u_dd = (a_dd - u alpha_dd - 2 u_d alpha_d) / alpha`` with
    ``alpha = |a|``, ``alpha_d = u . a_d`` and ``alpha_dd = u_d . a_d + u . a_dd``.
    """
    alpha = math.sqrt(_dot(a, a))
    ia = 1.0 / alpha
    u = (a[0] * ia, a[1] * ia, a[2] * ia)
    alpha_d = _dot(u, a_d)
    u_d = _lin(ia, a_d, -alpha_d * ia, u)
    alpha_dd = _dot(u_d, a_d) + _dot(u, a_dd)
    u_dd = _add(_lin(ia, a_dd, -alpha_dd * ia, u), _scale(-2.0 * alpha_d * ia, u_d))
    return u, u_d, u_dd


@jitable
def tilt_clip(A, A_d, A_dd, tan_max: float, Az_min: float):
    """Clip the tilt of the force demand ``A`` to ``atan(tan_max)`` and its vertical part to ``Az_min``.

    3-sequences in, 3-tuples out: the clipped ``A`` and the time derivatives of the clipped map
    (chain rule), so that the analytic ``omega_d`` stays consistent while the clip is active (D.2
    guard). Also returns whether the clip was active.
    """
    a, a_d, a_dd = _t(A), _t(A_d), _t(A_dd)
    Az, Az_d, Az_dd = a[2], a_d[2], a_dd[2]
    active = Az < Az_min
    if active:
        Az, Az_d, Az_dd = Az_min, 0.0, 0.0
    lim = tan_max * Az
    if a[0] * a[0] + a[1] * a[1] <= lim * lim:
        return (a[0], a[1], Az), (a_d[0], a_d[1], Az_d), (a_dd[0], a_dd[1], Az_dd), active
    # A_xy,c = tan_max Az u with u = A_xy / |A_xy|.
    u, u_d, u_dd = unit_rates((a[0], a[1], 0.0), (a_d[0], a_d[1], 0.0), (a_dd[0], a_dd[1], 0.0))
    h = _scale(lim, u)
    h_d = _lin(tan_max * Az_d, u, tan_max * Az, u_d)
    h_dd = _add(_lin(tan_max * Az_dd, u, 2.0 * tan_max * Az_d, u_d), _scale(tan_max * Az, u_dd))
    return (h[0], h[1], Az), (h_d[0], h_d[1], Az_d), (h_dd[0], h_dd[1], Az_dd), True


@jitable
def _force_rates(m, g, kx, kv, A, Dp_hat, R, w, e_v, a_d, j_d, s_d, clipped, tan_max, Az_min, A_raw):
    """``A_dot`` and ``A_ddot`` from the model-predicted acceleration (spec D.2, steps 1-4).

    The force law is written in PD form, ``A = m (a_d + g e3) - kx e_P - kv e_v - Dp_hat``; NDOBC's
    (20) is this with ``kx = k1 k2``, ``kv = m k1 + k2`` (D.1), Lee's with ``Dp_hat = 0``. ``A`` (3,)
    is the (clipped) demand whose projection is commanded; ``clipped``: the tilt clip
    ``(tan_max, Az_min)`` is active on the raw demand ``A_raw``. ``Dp_hat_dot`` is neglected (D.2).
    Vectors are arrays or 3-sequences, ``R`` an array or three rows. Returns ``(A_d, A_dd)`` as 3-tuples.
    """
    A, Dp_hat, e_v, a_d, j_d, s_d = _v(A), _v(Dp_hat), _v(e_v), _v(a_d), _v(j_d), _v(s_d)
    kx, kv, (w0, w1, _) = _v(kx), _v(kv), _v(w)
    Rr = _v(R)
    b3 = (Rr[0][2], Rr[1][2], Rr[2][2])
    f = _dot(A, b3)  # (21)
    im = 1.0 / m
    a_hat = ((f * b3[0] + Dp_hat[0]) / m, (f * b3[1] + Dp_hat[1]) / m, (f * b3[2] + Dp_hat[2]) / m - g)  # step 1
    ev_d = _sub(a_hat, a_d)  # step 2
    A_d = (m * j_d[0] - kx[0] * e_v[0] - kv[0] * ev_d[0],  # step 2
           m * j_d[1] - kx[1] * e_v[1] - kv[1] * ev_d[1],
           m * j_d[2] - kx[2] * e_v[2] - kv[2] * ev_d[2])
    A_d_raw = A_d
    if clipped:
        A_d = tilt_clip(A_raw, A_d_raw, _Z3T, tan_max, Az_min)[1]
    Rwe3 = _mv(Rr, (w1, -w0, 0.0))  # R hat(w) e3
    f_d = _dot(A_d, b3) + _dot(A, Rwe3)  # step 3
    ev_dd = ((f_d * b3[0] + f * Rwe3[0]) * im - j_d[0],  # step 4
             (f_d * b3[1] + f * Rwe3[1]) * im - j_d[1],
             (f_d * b3[2] + f * Rwe3[2]) * im - j_d[2])
    A_dd = (m * s_d[0] - kx[0] * ev_d[0] - kv[0] * ev_dd[0],  # step 4
            m * s_d[1] - kx[1] * ev_d[1] - kv[1] * ev_dd[1],
            m * s_d[2] - kx[2] * ev_d[2] - kv[2] * ev_dd[2])
    if clipped:
        A_dd = tilt_clip(A_raw, A_d_raw, A_dd, tan_max, Az_min)[2]
    return A_d, A_dd


@jitable
def _desired_attitude(A, A_d, A_dd, psi, psi_d, psi_dd, b1_prev):
    """``R_d`` of (24) and its body rate and acceleration (25), with the D.2 guards.

    ``b3d = A/|A|``, ``b2d = (b3d x b1c)/|b3d x b1c|``, ``b1d = b2d x b3d``; if ``|b3d x b1c|`` is
    degenerate the previous ``b1d`` replaces ``b1c`` (its rates taken as zero). ``A`` and its rates
    are 3-sequences. Returns ``R_d`` (three rows), ``w_d``, ``w_d_dot`` and ``b1d`` (3-tuples).
    """
    b3, b3_d, b3_dd = unit_rates(_t(A), _t(A_d), _t(A_dd))  # (24) b3d = A / |A| (z-up)
    cp, sp = math.cos(psi), math.sin(psi)
    b1c = (cp, sp, 0.0)
    b1c_d = (-sp * psi_d, cp * psi_d, 0.0)
    b1c_dd = (-sp * psi_dd - cp * psi_d * psi_d, cp * psi_dd - sp * psi_d * psi_d, 0.0)
    c = _cross(b3, b1c)
    if _dot(c, c) < EPS_DEGENERATE**2:
        b1c, b1c_d, b1c_dd = _t(b1_prev), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)  # guard: keep the previous b1d
    c, c_d, c_dd = _cross_rates(b3, b3_d, b3_dd, b1c, b1c_d, b1c_dd)
    b2, b2_d, b2_dd = unit_rates(c, c_d, c_dd)  # (24) b2d = b3d x b1c / |b3d x b1c|
    b1, b1_d, b1_dd = _cross_rates(b2, b2_d, b2_dd, b3, b3_d, b3_dd)  # (24) b1d = b2d x b3d (corrected sign)
    # (25) w_d = (R_d^T R_d_dot)^vee, entries (R_d^T R_d_dot)_ij = b_i . b_j_dot.
    w_d = (0.5 * (_dot(b3, b2_d) - _dot(b2, b3_d)),
           0.5 * (_dot(b1, b3_d) - _dot(b3, b1_d)),
           0.5 * (_dot(b2, b1_d) - _dot(b1, b2_d)))
    # (25) w_d_dot = (R_d^T R_d_ddot - hat(w_d)^2)^vee; hat(w_d)^2 is symmetric, so its vee is zero
    # and only the skew part of R_d^T R_d_ddot remains.
    w_d_dot = (0.5 * (_dot(b3, b2_dd) - _dot(b2, b3_dd)),
               0.5 * (_dot(b1, b3_dd) - _dot(b3, b1_dd)),
               0.5 * (_dot(b2, b1_dd) - _dot(b1, b2_dd)))
    R_d = ((b1[0], b2[0], b3[0]), (b1[1], b2[1], b3[1]), (b1[2], b2[2], b3[2]))  # columns b1, b2, b3
    return R_d, w_d, w_d_dot, b1


@jitable
def _desired_frame(A, psi, b1_prev):
    """``R_d`` of (24) and ``b1d`` without the rates: the same operations as :func:`_desired_attitude`
    on ``A`` alone (option ``numeric`` differentiates ``R_d`` itself). Returns three rows and a 3-tuple."""
    a = _t(A)
    ia = 1.0 / math.sqrt(_dot(a, a))
    b3 = (a[0] * ia, a[1] * ia, a[2] * ia)  # (24) b3d = A / |A|
    b1c = (math.cos(psi), math.sin(psi), 0.0)
    c = _cross(b3, b1c)
    if _dot(c, c) < EPS_DEGENERATE**2:
        c = _cross(b3, _t(b1_prev))  # guard: keep the previous b1d
    ic = 1.0 / math.sqrt(_dot(c, c))
    b2 = (c[0] * ic, c[1] * ic, c[2] * ic)  # (24) b2d
    b1 = _cross(b2, b3)  # (24) b1d = b2d x b3d
    return ((b1[0], b2[0], b3[0]), (b1[1], b2[1], b3[1]), (b1[2], b2[2], b3[2])), b1


@jitable
def _attitude_from_euler(rpy, rpy_d, rpy_dd):
    """Fully actuated target: ``R_d = R(eta_d)`` (1), ``w_d = W eta_d_dot``,
    ``w_d_dot = W eta_dd + W_dot eta_d`` (spec D.2). ``R_d`` as three rows, the rates as 3-tuples."""
    phi, th, psi = _v(rpy)
    fd, td, pd = _v(rpy_d)
    fdd, tdd, pdd = _v(rpy_dd)
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(th), math.sin(th)
    cp, sp = math.cos(psi), math.sin(psi)
    R_d = ((cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf),  # (1) = euler_zyx_to_R
           (sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf),
           (-st, ct * sf, ct * cf))
    # omega = W(phi, theta) eta_dot (A), W = [[1, 0, -st], [0, cf, sf ct], [0, -sf, cf ct]]
    w_d = (fd - st * pd, cf * td + sf * ct * pd, -sf * td + cf * ct * pd)
    # W_dot = [[0, 0, -ct td], [0, -sf fd, cf ct fd - sf st td], [0, -cf fd, -sf ct fd - cf st td]]
    w_d_dot = (fdd - st * pdd - ct * td * pd,
               cf * tdd + sf * ct * pdd - sf * fd * td + (cf * ct * fd - sf * st * td) * pd,
               -sf * tdd + cf * ct * pdd - cf * fd * td + (-sf * ct * fd - cf * st * td) * pd)
    return R_d, w_d, w_d_dot


@jitable
def soft_limit(x: float, x_max: float, soft: float) -> float:
    """A saturation of ``x >= 0`` at ``x_max`` with two continuous derivatives: ``x`` up to
    ``x0 = (1 - soft) x_max``, then ``x0 + (x_max - x0) tanh((x - x0) / (x_max - x0))`` (slope 1 and
    curvature 0 at ``x0``, tending to ``x_max``). ``soft = 0``: the hard ``min(x, x_max)``."""
    x0 = (1.0 - soft) * x_max
    if x <= x0:
        return x
    w = x_max - x0
    if w <= 0.0:
        return x_max
    return x0 + w * math.tanh((x - x0) / w)


@jitable
def lateral_limit_at(F, f_lat_hover: float, slope: float, f_hover: float) -> float:
    """``f_lat_max`` [N] for the force demand ``F`` (3-sequence) [N]: the lateral authority, linear in the
    thrust ``|F|`` about the hover thrust ``f_hover`` (``f_lat_hover + slope (|F| - f_hover)``, ``slope``
    [N/N] < 0 on tilted rotors: more thrust leaves less room for lateral force), at least 0. ``|F|``
    bounds the thrust along any ``b3d``, so the value is on the safe side."""
    n = math.sqrt(float(F[0]) ** 2 + float(F[1]) ** 2 + float(F[2]) ** 2)
    return max(0.0, f_lat_hover + slope * (n - f_hover))


@jitable
def lateral_tilt(F, psi: float, f_lat_max: float, soft: float):
    """Saturation-aware full pose (option ``lateral: tilt``): roll and pitch that tilt ``b3`` toward the
    desired force ``F`` (inertial, 3-sequence) [N] just enough that its lateral part fits.

    With ``h = |F_xy|`` and ``phi = atan2(h, F_z)`` the angle of ``F`` from ``e3``, the lateral part left
    in the tilted frame is ``L = soft_limit(h, f_lat_max, soft)`` (``<= f_lat_max``); the tilt
    ``theta = phi - asin(L / |F|)`` toward ``u = F_xy / h`` gives ``|F| sin(phi - theta) = L``, i.e.
    ``b3d = cos(theta) e3 + sin(theta) u``. ``theta = 0`` while ``h <= (1 - soft) f_lat_max``; with
    ``soft = 0`` it is the smallest tilt with ``|F| sin(phi - theta) <= f_lat_max``. Roll and pitch are
    those of ``b3d`` at heading ``psi`` (ZYX, as (46)-(47)): ``R(roll, pitch, psi) e3 = b3d``, so the
    yaw of ``R_d`` is ``psi`` itself. Returns ``(roll, pitch, theta, L)`` [rad, rad, rad, N].
    """
    Fx, Fy, Fz = float(F[0]), float(F[1]), float(F[2])
    h = math.sqrt(Fx * Fx + Fy * Fy)
    L = soft_limit(h, f_lat_max, soft)
    if h <= L:  # it fits: level
        return 0.0, 0.0, 0.0, h
    n = math.sqrt(h * h + Fz * Fz)
    theta = math.atan2(h, Fz) - math.asin(min(1.0, L / n))  # |F| sin(phi - theta) = L
    st = math.sin(theta)
    b3x, b3y, b3z = st * Fx / h, st * Fy / h, math.cos(theta)
    c, s = math.cos(psi), math.sin(psi)
    bx, by = c * b3x + s * b3y, -s * b3x + c * b3y  # b3d in the heading frame Rz(psi)^T b3d
    roll = math.asin(max(-1.0, min(1.0, -by)))  # (46) form
    pitch = math.atan2(bx, b3z)  # (47) form
    return roll, pitch, theta, L


@jitable
def filtered_rates(x, x_prev, xd_f, xdd_f, dt, alpha, first):
    """First and second time derivatives of a 3-vector signal by filtered differences (as
    :func:`numeric_rates`, on a vector): ``xd_k = xd_{k-1} + alpha ((x_k - x_{k-1}) / dt - xd_{k-1})``,
    ``xdd_k = xdd_{k-1} + alpha ((xd_k - xd_{k-1}) / dt - xdd_{k-1})``; zero on the first sample."""
    if first:
        return _Z3T, _Z3T
    xd = (xd_f[0] + alpha * ((x[0] - x_prev[0]) / dt - xd_f[0]), xd_f[1] + alpha * ((x[1] - x_prev[1]) / dt - xd_f[1]),
          xd_f[2] + alpha * ((x[2] - x_prev[2]) / dt - xd_f[2]))
    xdd = (xdd_f[0] + alpha * ((xd[0] - xd_f[0]) / dt - xdd_f[0]),
           xdd_f[1] + alpha * ((xd[1] - xd_f[1]) / dt - xdd_f[1]),
           xdd_f[2] + alpha * ((xd[2] - xd_f[2]) / dt - xdd_f[2]))
    return xd, xdd


@jitable
def _log_rows(Rr):
    """:func:`aeroarm.geometry.so3_log` of three rows of floats, special cases included (angle near 0:
    the skew part; near pi: the axis from the symmetric part, as there). Returns a 3-tuple."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = Rr
    th = math.acos(max(-1.0, min(1.0, 0.5 * (r00 + r11 + r22 - 1.0))))
    v = (0.5 * (r21 - r12), 0.5 * (r02 - r20), 0.5 * (r10 - r01))
    if th < 1e-8:
        return v
    if math.pi - th < 1e-6:
        d0, d1, d2 = 0.5 * (r00 + 1.0), 0.5 * (r11 + 1.0), 0.5 * (r22 + 1.0)  # diag of B = (R + I) / 2
        if d0 >= d1 and d0 >= d2:  # the first largest, as numpy.argmax
            col, dk = (d0, 0.5 * r10, 0.5 * r20), d0
        elif d1 >= d2:
            col, dk = (0.5 * r01, d1, 0.5 * r21), d1
        else:
            col, dk = (0.5 * r02, 0.5 * r12, d2), d2
        s = math.sqrt(max(dk, 1e-300))
        ax = (col[0] / s, col[1] / s, col[2] / s)
        n = math.sqrt(_dot(ax, ax))
        return (th * ax[0] / n, th * ax[1] / n, th * ax[2] / n)
    k = th / math.sin(th)
    return (k * v[0], k * v[1], k * v[2])


@jitable
def numeric_rates(R_d, R_d_prev, w_f, wd_f, dt, alpha, first):
    """Option ``numeric`` (D.2): ``w_k = Log(R_{d,k-1}^T R_{d,k})^vee / dt``, first-order filtered, and a
    filtered difference for ``w_d_dot``. ``alpha = dt / (tau_f + dt)``. Matrices are arrays or three
    rows, vectors arrays or 3-sequences. Returns ``w_d, w_d_dot`` (3-tuples)."""
    if first:
        return _Z3T, _Z3T
    Rr = _mtm(_v(R_d_prev), _v(R_d))
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = Rr
    c = 0.5 * (r00 + r11 + r22 - 1.0)
    th = math.acos(max(-1.0, min(1.0, c)))
    if 1e-8 <= th <= math.pi - 1e-6:  # so3_log away from its special cases, on floats
        k = th / math.sin(th) * 0.5 / dt
        w_raw = (k * (r21 - r12), k * (r02 - r20), k * (r10 - r01))
    else:
        lg = _log_rows(Rr)
        w_raw = (lg[0] / dt, lg[1] / dt, lg[2] / dt)
    w_f, wd_f = _v(w_f), _v(wd_f)
    w_new = (w_f[0] + alpha * (w_raw[0] - w_f[0]), w_f[1] + alpha * (w_raw[1] - w_f[1]),
             w_f[2] + alpha * (w_raw[2] - w_f[2]))
    wd_new = (wd_f[0] + alpha * ((w_new[0] - w_f[0]) / dt - wd_f[0]),
              wd_f[1] + alpha * ((w_new[1] - w_f[1]) / dt - wd_f[1]),
              wd_f[2] + alpha * ((w_new[2] - w_f[2]) / dt - wd_f[2]))
    return w_new, wd_new


@jitable
def _attitude_law(J, K_R, K_w, R, w, R_d, w_d, w_d_dot, Do_hat, RtRd=None):
    """Moment (28) and the errors (26)-(27). Returns ``M, e_R, e_w, n_o`` (3-tuples) where
    ``n_o = w x J w - J (hat(w) R^T R_d w_d - R^T R_d w_d_dot)`` (the model part, reused by (30)).
    Vectors are arrays or 3-sequences, matrices arrays or three rows; ``RtRd``: ``R^T R_d`` if the
    caller has it already."""
    J, K_R, K_w, w, w_d, w_d_dot, Do_hat = _v(J), _v(K_R), _v(K_w), _v(w), _v(w_d), _v(w_d_dot), _v(Do_hat)
    if RtRd is None:
        RtRd = _mtm(_v(R), _v(R_d))
    (_, m01, m02), (m10, _, m12), (m20, m21, _) = RtRd
    e_R = (0.5 * (m12 - m21), 0.5 * (m20 - m02), 0.5 * (m01 - m10))  # (26) e_R = 1/2 (R_d^T R - R^T R_d)^vee
    wd_B = _mv(RtRd, w_d)
    e_w = _sub(w, wd_B)  # (27) e_w = w - R^T R_d w_d
    n_o = _sub(_cross(w, _mv(J, w)), _mv(J, _sub(_cross(w, wd_B), _mv(RtRd, w_d_dot))))
    M = (n_o[0] - K_R[0] * e_R[0] - K_w[0] * e_w[0] - Do_hat[0],
         n_o[1] - K_R[1] * e_R[1] - K_w[1] * e_w[1] - Do_hat[1],
         n_o[2] - K_R[2] * e_R[2] - K_w[2] * e_w[2] - Do_hat[2])  # (28)
    return M, e_R, e_w, n_o


# The same laws with array results (the public forms, for tests and users); uav_step uses the
# tuple forms above.
def force_rates(m, g, kx, kv, A, Dp_hat, R, w, e_v, a_d, j_d, s_d, clipped, tan_max, Az_min, A_raw):
    """:func:`_force_rates` with array results: ``(A_d, A_dd)``."""
    A_d, A_dd = _force_rates(m, g, kx, kv, A, Dp_hat, R, w, e_v, a_d, j_d, s_d, clipped, tan_max, Az_min, A_raw)
    return np.array(A_d), np.array(A_dd)


def desired_attitude(A, A_d, A_dd, psi, psi_d, psi_dd, b1_prev):
    """:func:`_desired_attitude` with array results: ``R_d`` (3, 3), ``w_d``, ``w_d_dot`` (3,) and ``b1d``
    (3-tuple)."""
    R_d, w_d, w_d_dot, b1 = _desired_attitude(A, A_d, A_dd, psi, psi_d, psi_dd, b1_prev)
    return np.array(R_d), np.array(w_d), np.array(w_d_dot), b1


def attitude_from_euler(rpy, rpy_d, rpy_dd):
    """:func:`_attitude_from_euler` with array results: ``R_d`` (3, 3), ``w_d``, ``w_d_dot`` (3,)."""
    R_d, w_d, w_d_dot = _attitude_from_euler(rpy, rpy_d, rpy_dd)
    return np.array(R_d), np.array(w_d), np.array(w_d_dot)


def attitude_law(J, K_R, K_w, R, w, R_d, w_d, w_d_dot, Do_hat):
    """:func:`_attitude_law` with array results: ``M, e_R, e_w, n_o`` (3,)."""
    return tuple(np.array(x) for x in _attitude_law(J, K_R, K_w, R, w, R_d, w_d, w_d_dot, Do_hat))


@jitable
def position_observer_rate(K_dp, beta_p, m, g, k1, F_u, e_v, a_d, Dp_hat, e):
    """``y_p_dot`` of (23)/(32), with the corrected ``+beta_p e`` term (D.1); a 3-tuple.

    ``F_u`` is the applied force, inertial. Vectors are arrays or 3-sequences."""
    K_dp, beta_p, k1, F_u, e_v, a_d, Dp_hat, e = (_v(K_dp), _v(beta_p), _v(k1), _v(F_u), _v(e_v), _v(a_d),
                                                  _v(Dp_hat), _v(e))
    mg = m * g
    return (-K_dp[0] * (F_u[0] + m * (k1[0] * e_v[0] - a_d[0]) + Dp_hat[0]) + beta_p[0] * e[0],
            -K_dp[1] * (F_u[1] + m * (k1[1] * e_v[1] - a_d[1]) + Dp_hat[1]) + beta_p[1] * e[1],
            -K_dp[2] * (F_u[2] - mg + m * (k1[2] * e_v[2] - a_d[2]) + Dp_hat[2]) + beta_p[2] * e[2])  # (23)


@jitable
def attitude_observer_rate(K_do, beta_o, c, J_inv, M, n_o, Do_hat, e_w, e_R):
    """``y_o_dot`` of (30): ``-K_do (M - n_o + Do_hat) + beta_o (e_w + c J^-1 e_R)``; a 3-tuple.

    ``M`` is the applied moment (body frame). Vectors are arrays or 3-sequences."""
    K_do, beta_o, M, n_o, Do_hat, e_w = _v(K_do), _v(beta_o), _v(M), _v(n_o), _v(Do_hat), _v(e_w)
    Je = _mv(_v(J_inv), _v(e_R))
    return (-K_do[0] * (M[0] - n_o[0] + Do_hat[0]) + beta_o[0] * (e_w[0] + c * Je[0]),
            -K_do[1] * (M[1] - n_o[1] + Do_hat[1]) + beta_o[1] * (e_w[1] + c * Je[1]),
            -K_do[2] * (M[2] - n_o[2] + Do_hat[2]) + beta_o[2] * (e_w[2] + c * Je[2]))  # (30)


# ------------------------------------------------------------------------------------------------
# UAV: NDOBC (D.1-D.4, P31-P32) and Lee's geometric controller (observers off)
# ------------------------------------------------------------------------------------------------
class UAVParams(NamedTuple):
    """Constant parameters of :func:`uav_step` (arrays are per axis, (3,))."""

    m: float  # [kg] UAV alone
    g: float  # [m/s^2]
    J: np.ndarray  # (3, 3) [kg m^2]
    J_inv: np.ndarray
    k1: np.ndarray  # [1/s] (NDOBC only)
    k2: np.ndarray  # [N s/m] (NDOBC only)
    kx: np.ndarray  # [N/m] PD form: k1 k2 (NDOBC) or Lee's k_x
    kv: np.ndarray  # [N s/m] PD form: m k1 + k2 (NDOBC) or Lee's k_v
    K_dp: np.ndarray  # [1/s]
    beta_p: np.ndarray  # [N/m]
    K_R: np.ndarray  # [N m/rad]
    K_w: np.ndarray  # [N m s/rad]
    K_do: np.ndarray  # [1/s]
    beta_o: np.ndarray  # [N m/rad]
    c: float  # [kg m^2/s]
    Dp0: np.ndarray  # initial estimates [N], [N m]
    Do0: np.ndarray
    dt: float  # [s] controller period
    fully_actuated: bool
    observers: bool  # False: Lee's geometric controller
    omega_mode: int  # OMEGA_ANALYTIC | OMEGA_NUMERIC | OMEGA_FF
    tan_tilt: float  # tan of the tilt clip
    Az_min: float  # [N] floor of the vertical force demand (under-actuated)
    alpha_f: float  # numeric-mode filter coefficient dt / (tau_f + dt)
    lateral_tilt: bool = False  # fully actuated: `lateral: tilt` (lateral_tilt) instead of the level R_d
    f_lat_max: float = 0.0  # [N] lateral body force the law asks the rotors for at most, at hover (tilt)
    lateral_soft: float = 0.0  # width of soft_limit, a fraction of f_lat_max
    f_lat_slope: float = 0.0  # [N/N] d f_lat_max / d|F| (lateral_limit_at)
    f_hover: float = 0.0  # [N] the thrust at which f_lat_max holds


class UAVState(NamedTuple):
    """Everything that evolves: observer states, the observer inputs of the last step, guards, filters.

    The observer states and estimates are arrays; the other inputs of the last step are kept as the
    step computed them (arrays, or tuples and rows of floats)."""

    started: bool
    y_p: np.ndarray  # (22) observer state [N]
    y_o: np.ndarray  # (29) observer state [N m]
    prev_R: np.ndarray  # inputs of (23) and (30) at the previous sample
    prev_e_v: np.ndarray
    prev_a_d: np.ndarray
    prev_e: np.ndarray
    prev_Dp: np.ndarray
    prev_n_o: np.ndarray
    prev_Do: np.ndarray
    prev_e_w: np.ndarray
    prev_e_R: np.ndarray
    b1_prev: tuple  # last b1d (D.2 guard)
    R_d_prev: np.ndarray  # numeric mode: last R_d and filter states
    w_f: np.ndarray
    wd_f: np.ndarray
    tilt: tuple = _Z3T  # `lateral: tilt`: the last (roll, pitch, 0) of lateral_tilt [rad] and its rates
    tilt_d: tuple = _Z3T
    tilt_dd: tuple = _Z3T


class UAVOut(NamedTuple):
    """What one step produced (for logs and tests)."""

    f_B: np.ndarray
    M_B: np.ndarray
    Dp_hat: np.ndarray
    Do_hat: np.ndarray
    A: np.ndarray
    R_d: np.ndarray
    w_d: np.ndarray
    w_d_dot: np.ndarray
    e_P: np.ndarray
    e_v: np.ndarray
    e_R: np.ndarray
    e_w: np.ndarray


def uav_initial_state() -> UAVState:
    z = np.zeros(3)
    return UAVState(False, z, z, np.eye(3), z, z, z, z, z, z, z, z, (1.0, 0.0, 0.0), np.eye(3), z, z, _Z3T, _Z3T,
                    _Z3T)


@jitable
def uav_step(P: UAVParams, S: UAVState, x: tuple, u_app: tuple, r: tuple):
    """One control step of NDOBC (``P.observers``) or of Lee's geometric controller: :func:`uav_step_floats`
    with its results as arrays (``f_B, M_B``, the new state, a :class:`UAVOut` of arrays)."""
    f_B, M_B, N, o = uav_step_floats(P, S, x, u_app, r)
    Dp_a, Do_a = np.array(o.Dp_hat), np.array(o.Do_hat)
    S_new = UAVState(True, np.array(N.y_p), np.array(N.y_o), N.prev_R, N.prev_e_v, N.prev_a_d, N.prev_e, Dp_a,
                     N.prev_n_o, Do_a, N.prev_e_w, N.prev_e_R, N.b1_prev, N.R_d_prev, N.w_f, N.wd_f, N.tilt, N.tilt_d,
                     N.tilt_dd)
    f_B, M_B = np.array(f_B), np.array(M_B)
    out = UAVOut(f_B, M_B, Dp_a, Do_a, np.array(o.A), np.array(o.R_d), np.array(o.w_d), np.array(o.w_d_dot),
                 np.array(o.e_P), np.array(o.e_v), np.array(o.e_R), np.array(o.e_w))
    return f_B, M_B, S_new, out


@jitable
def uav_step_floats(P: UAVParams, S: UAVState, x: tuple, u_app: tuple, r: tuple):
    """One control step of NDOBC (``P.observers``) or of Lee's geometric controller, on floats: its
    results are 3-tuples and rows of floats (what the compiled loop writes into its buffers without
    making an array; :func:`uav_step` gives them as arrays).

    Parameters
    ----------
    P, S : parameters and state
    x : ``(p_W, v_W, R_WB, w_B)`` measured state
    u_app : ``(f_B, M_B)`` applied over the last period (body frame) [N, N m]
    r : ``(p, v, a, j, s, psi, psi_d, psi_dd, rpy, rpy_d, rpy_dd)`` reference

    Returns
    -------
    f_B, M_B : command (body frame, 3-tuples); new state; :class:`UAVOut` (of tuples)

    The arithmetic is on floats and 3-tuples (a step is a few hundred scalar operations, each far
    cheaper than a NumPy call on a 3-vector); no array is made.
    """
    p, v, R, w = _v(x[0]), _v(x[1]), _v(x[2]), _v(x[3])
    p_d, v_d, a_d, j_d, s_d, psi, psi_d, psi_dd, rpy, rpy_d, rpy_dd = r
    p_d, v_d, a_d = _v(p_d), _v(v_d), _v(a_d)
    m, g, dt = P.m, P.g, P.dt
    k1 = _v(P.k1)
    y_p, y_o = _v(S.y_p), _v(S.y_o)
    # -- observers: forward Euler over the last period with the applied wrench --------------------
    if P.observers and S.started:
        F_u = _mv(S.prev_R, _v(u_app[0]))  # F_u = R f (C.1), applied
        yd = position_observer_rate(P.K_dp, P.beta_p, m, g, k1, F_u, S.prev_e_v, S.prev_a_d, S.prev_Dp,
                                    S.prev_e)  # (23)/(32)
        y_p = (y_p[0] + dt * yd[0], y_p[1] + dt * yd[1], y_p[2] + dt * yd[2])
        yd = attitude_observer_rate(P.K_do, P.beta_o, P.c, P.J_inv, u_app[1], S.prev_n_o, S.prev_Do, S.prev_e_w,
                                    S.prev_e_R)  # (30)
        y_o = (y_o[0] + dt * yd[0], y_o[1] + dt * yd[1], y_o[2] + dt * yd[2])
    # -- position loop (D.1) ----------------------------------------------------------------------
    e_P = _sub(p, p_d)
    e_v = _sub(v, v_d)
    if P.observers:
        e = (e_v[0] + k1[0] * e_P[0], e_v[1] + k1[1] * e_P[1], e_v[2] + k1[2] * e_P[2])  # D.1
        K_dp, k2 = _v(P.K_dp), _v(P.k2)
        if not S.started:
            Dp0 = _v(P.Dp0)
            y_p = (Dp0[0] - K_dp[0] * m * e[0],  # y_p(0): estimate starts at Dp0
                   Dp0[1] - K_dp[1] * m * e[1],
                   Dp0[2] - K_dp[2] * m * e[2])
        Dp_hat = (y_p[0] + K_dp[0] * m * e[0], y_p[1] + K_dp[1] * m * e[1], y_p[2] + K_dp[2] * m * e[2])  # (22)
        A = (m * (a_d[0] - k1[0] * e_v[0]) - k2[0] * e[0] - Dp_hat[0],
             m * (a_d[1] - k1[1] * e_v[1]) - k2[1] * e[1] - Dp_hat[1],
             m * (a_d[2] - k1[2] * e_v[2] + g) - k2[2] * e[2] - Dp_hat[2])  # (20)
    else:
        e = _Z3T
        Dp_hat = _Z3T
        kx, kv = _v(P.kx), _v(P.kv)
        A = (m * a_d[0] - kx[0] * e_P[0] - kv[0] * e_v[0],  # Lee 2010 (12), z-up
             m * a_d[1] - kx[1] * e_P[1] - kv[1] * e_v[1],
             m * (a_d[2] + g) - kx[2] * e_P[2] - kv[2] * e_v[2])
    # -- desired attitude (D.2 under-actuated; P31 fully actuated) -------------------------------
    tilt, tilt_d, tilt_dd = S.tilt, S.tilt_d, S.tilt_dd
    if P.fully_actuated and P.lateral_tilt:  # saturation-aware full pose (lateral_tilt)
        rpy, rpy_d, rpy_dd = _v(rpy), _v(rpy_d), _v(rpy_dd)
        f_lat = lateral_limit_at(A, P.f_lat_max, P.f_lat_slope, P.f_hover)
        roll_t, pitch_t, _, _ = lateral_tilt(A, rpy[2], f_lat, P.lateral_soft)
        tilt = (roll_t, pitch_t, 0.0)
        tilt_d, tilt_dd = filtered_rates(tilt, S.tilt, S.tilt_d, S.tilt_dd, dt, P.alpha_f, not S.started)
        R_d, w_d, w_d_dot = _attitude_from_euler(_add(rpy, tilt), _add(rpy_d, tilt_d), _add(rpy_dd, tilt_dd))
        f_B = _mtv(R, A)  # (31): F itself; its lateral part in the body fits once R follows the tilted R_d
        b1_prev = S.b1_prev
    elif P.fully_actuated:
        f_B = _mtv(R, A)  # (31)
        R_d, w_d, w_d_dot = _attitude_from_euler(rpy, rpy_d, rpy_dd)
        b1_prev = S.b1_prev
    else:
        A_raw = A
        A, _, _, clipped = tilt_clip(A_raw, _Z3T, _Z3T, P.tan_tilt, P.Az_min)
        if P.omega_mode == OMEGA_NUMERIC:  # R_d alone: the rates come from its log-difference below
            R_d, b1_prev = _desired_frame(A, psi, S.b1_prev)
            w_d = w_d_dot = _Z3T  # (overwritten below)
        else:
            if P.omega_mode == OMEGA_ANALYTIC:
                A_d, A_dd = _force_rates(m, g, P.kx, P.kv, A, Dp_hat, R, w, e_v, a_d, j_d, s_d, clipped,
                                         P.tan_tilt, P.Az_min, A_raw)
            else:  # ff: the flatness rates only
                j_d, s_d = _v(j_d), _v(s_d)
                A_d, A_dd = _scale(m, j_d), _scale(m, s_d)
                if clipped:
                    _, A_d, A_dd, _ = tilt_clip(A_raw, A_d, A_dd, P.tan_tilt, P.Az_min)
            R_d, w_d, w_d_dot, b1_prev = _desired_attitude(A, A_d, A_dd, psi, psi_d, psi_dd, S.b1_prev)
        f_B = (0.0, 0.0, A[0] * R[0][2] + A[1] * R[1][2] + A[2] * R[2][2])  # (21) f = A^T R e3
    w_f, wd_f = S.w_f, S.wd_f
    if P.omega_mode == OMEGA_NUMERIC:
        w_f, wd_f = numeric_rates(R_d, S.R_d_prev, S.w_f, S.wd_f, dt, P.alpha_f, not S.started)
        w_d, w_d_dot = w_f, wd_f
    # -- attitude loop (D.3-D.4) ------------------------------------------------------------------
    RtRd = _mtm(R, R_d)
    if P.observers:
        J, K_do = _v(P.J), _v(P.K_do)
        e_w0 = _sub(w, _mv(RtRd, w_d))  # (27), needed for y_o(0)
        Je = _mv(J, e_w0)
        if not S.started:
            Do0 = _v(P.Do0)
            y_o = (Do0[0] - K_do[0] * Je[0],  # y_o(0): estimate starts at Do0
                   Do0[1] - K_do[1] * Je[1],
                   Do0[2] - K_do[2] * Je[2])
        Do_hat = (y_o[0] + K_do[0] * Je[0], y_o[1] + K_do[1] * Je[1], y_o[2] + K_do[2] * Je[2])  # (29)
    else:
        Do_hat = _Z3T
    M_B, e_R, e_w, n_o = _attitude_law(P.J, P.K_R, P.K_w, R, w, R_d, w_d, w_d_dot, Do_hat, RtRd)  # (26)-(28)
    S_new = UAVState(True, y_p, y_o, R, e_v, a_d, e, Dp_hat, n_o, Do_hat, e_w, e_R, b1_prev, R_d, w_f, wd_f, tilt,
                     tilt_d, tilt_dd)
    return f_B, M_B, S_new, UAVOut(f_B, M_B, Dp_hat, Do_hat, A, R_d, w_d, w_d_dot, e_P, e_v, e_R, e_w)


# -- the compiled path: uav_step on packed arrays -----------------------------------------------------
#: The packed parameters, state and outputs of :data:`UAV_KERNEL` (:mod:`aeroarm.layout`).
UAV_PARAMS = Layout(UAVParams, m=(), g=(), J=(3, 3), J_inv=(3, 3), k1=3, k2=3, kx=3, kv=3, K_dp=3, beta_p=3,
                    K_R=3, K_w=3, K_do=3, beta_o=3, c=(), Dp0=3, Do0=3, dt=(), fully_actuated="bool",
                    observers="bool", omega_mode="int", tan_tilt=(), Az_min=(), alpha_f=(), lateral_tilt="bool",
                    f_lat_max=(), lateral_soft=(), f_lat_slope=(), f_hover=())
UAV_STATE = Layout(UAVState, started="bool", y_p=3, y_o=3, prev_R=(3, 3), prev_e_v=3, prev_a_d=3, prev_e=3,
                   prev_Dp=3, prev_n_o=3, prev_Do=3, prev_e_w=3, prev_e_R=3, b1_prev="tuple3", R_d_prev=(3, 3),
                   w_f=3, wd_f=3, tilt="tuple3", tilt_d="tuple3", tilt_dd="tuple3")
#: The outputs: :class:`UAVOut`, then the desired attitude as roll, pitch, yaw and as a quaternion.
UAV_OUT = Layout(name="ndobc_out", f_B=3, M_B=3, Dp_hat=3, Do_hat=3, A=3, R_d=(3, 3), w_d=3, w_d_dot=3, e_P=3,
                 e_v=3, e_R=3, e_w=3, rpy_d=3, quat_d=4)
_read_params, _read_state = UAV_PARAMS.reader(), UAV_STATE.reader()
_write_state, _write_out = UAV_STATE.writer(), UAV_OUT.writer(UAVOut._fields + ("rpy_d", "quat_d"))


def pack_uav_params(P: UAVParams) -> np.ndarray:
    """``P`` as the float array :data:`UAV_KERNEL` reads (:data:`UAV_PARAMS`)."""
    return UAV_PARAMS.pack(P)


def pack_uav_state(S: UAVState) -> np.ndarray:
    """``S`` as the float array :data:`UAV_KERNEL` updates in place (:data:`UAV_STATE`)."""
    return UAV_STATE.pack(S)


def unpack_uav_state(a: np.ndarray) -> UAVState:
    """The :class:`UAVState` of a packed state (arrays; rows as (3, 3) arrays)."""
    return UAV_STATE.unpack(a)


def unpack_uav_out(o: np.ndarray) -> UAVOut:
    """The :class:`UAVOut` of a packed output buffer (copies)."""
    return UAVOut(*[UAV_OUT.unpack(o)[i] for i in range(len(UAVOut._fields))])


@kernel("bbvvmvvvvvvvvfffvvvb")
def UAV_KERNEL(Pa, Sa, p, v, R, w, f_app, M_app, r_p, r_v, r_a, r_j, r_s, psi, psi_d, psi_dd, rpy, rpy_d, rpy_dd,
               out):
    """:func:`uav_step` with its parameters ``Pa`` and state ``Sa`` packed (:data:`UAV_PARAMS`,
    :data:`UAV_STATE`): ``Sa`` is updated in place and ``out`` receives the outputs (:data:`UAV_OUT`),
    the desired attitude's roll, pitch, yaw and quaternion included."""
    _, _, N, o = uav_step_floats(_read_params(Pa, 0), _read_state(Sa, 0), (p, v, R, w), (f_app, M_app),
                          (r_p, r_v, r_a, r_j, r_s, psi, psi_d, psi_dd, rpy, rpy_d, rpy_dd))
    _write_state(Sa, N, 0)  # (N.started is True: the step has run)
    _write_out(out, (o.f_B, o.M_B, o.Dp_hat, o.Do_hat, o.A, o.R_d, o.w_d, o.w_d_dot, o.e_P, o.e_v, o.e_R, o.e_w,
                     euler_zyx_of(o.R_d), quat_of(o.R_d)), 0)


# ------------------------------------------------------------------------------------------------
# Arm: NDOB controller (E, P33-P35) and the baselines
# ------------------------------------------------------------------------------------------------
class ArmParams(NamedTuple):
    """Constant parameters of :func:`ndob_arm_step` (per joint, (n,), unless noted)."""

    gamma: np.ndarray  # [1/s] Lambda_q
    gamma_v: np.ndarray  # [N m s/rad]
    gamma_p: np.ndarray  # [N m/rad]
    K_o: np.ndarray  # (n, n) X^-1 [N m s/rad]: omega_o H0 (nominal_inertia) or diag(k_m) (paper)
    Dm0: np.ndarray  # initial estimate [N m]
    dt: float  # [s]


class ArmState(NamedTuple):
    started: bool
    y: np.ndarray  # (34) observer state [N m]
    prev_H: np.ndarray  # inputs of (35) at the previous sample
    prev_n: np.ndarray  # C qd + G
    prev_Dm: np.ndarray


class ArmOut(NamedTuple):
    tau: np.ndarray
    Dm_hat: np.ndarray
    e_q: np.ndarray
    ed_q: np.ndarray
    s: np.ndarray


def arm_initial_state(n: int) -> ArmState:
    z = np.zeros(n)
    return ArmState(False, z, np.eye(n), z, z)


@jitable
def solve_small_into(H, b, x, lu):
    """``x = H^-1 b`` for a small ``H`` (n, n); ``lu`` (n, n) scratch: an LU factorization with partial
    pivoting (the algorithm of LAPACK's ``dgesv``, unblocked), making no array. For the few joints of an
    arm a LAPACK call costs more than the solve, with its copies of ``H`` and ``b``; one function for both
    engines gives them the same bits. A singular ``H`` raises ``numpy.linalg.LinAlgError``."""
    n = b.shape[0]
    for r in range(n):
        x[r] = b[r]
        for c in range(n):
            lu[r, c] = H[r, c]
    for k in range(n):
        p = k  # the pivot: the largest |entry| of column k on or below the diagonal
        big = abs(lu[k, k])
        for r in range(k + 1, n):
            if abs(lu[r, k]) > big:
                p, big = r, abs(lu[r, k])
        if not big > 0.0:  # (zero or NaN)
            raise np.linalg.LinAlgError("solve_small_into: singular matrix")
        if p != k:
            for c in range(n):
                lu[k, c], lu[p, c] = lu[p, c], lu[k, c]
            x[k], x[p] = x[p], x[k]
        for r in range(k + 1, n):
            f = lu[r, k] / lu[k, k]
            for c in range(k + 1, n):
                lu[r, c] -= f * lu[k, c]
            x[r] -= f * x[k]
    for r in range(n - 1, -1, -1):
        s = x[r]
        for c in range(r + 1, n):
            s -= lu[r, c] * x[c]
        x[r] = s / lu[r, r]


@jitable
def arm_observer_rate_into(K_o, H, n_qd, tau, Dm_hat, y_dot, work):
    """``y_dot`` of (35), corrected: ``X^-1 H^-1 (C qd + G - tau - Dm_hat)``; ``tau`` is the applied torque.
    ``work`` (n + 2, n) scratch; makes no array in a kernel."""
    n = y_dot.shape[0]
    b, x, lu = work[0], work[1], work[2:]
    for i in range(n):
        b[i] = n_qd[i] - tau[i] - Dm_hat[i]
    solve_small_into(H, b, x, lu)
    for r in range(n):  # (35)
        s = 0.0
        for c in range(n):
            s += K_o[r, c] * x[c]
        y_dot[r] = s


@jitable
def arm_observer_rate(K_o, H, n_qd, tau, Dm_hat):
    """:func:`arm_observer_rate_into` as a new array."""
    n = np.shape(H)[0]
    y_dot = np.empty(n)
    arm_observer_rate_into(K_o, H, n_qd, tau, Dm_hat, y_dot, np.empty((n + 2, n)))
    return y_dot


@jitable
def ndob_arm_step(P: ArmParams, S: ArmState, H, C, G, q, qd, q_d, qd_d, qdd_d, tau_app):
    """One step of the arm NDOB controller. ``H, C, G`` are the controller's model at ``(q, qd, R)``.

    Returns ``tau``, the new state and an :class:`ArmOut` (:func:`ndob_arm_into` into new arrays).
    """
    n = q.shape[0]
    o = ArmOut(np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n))
    y, n_qd = np.empty(n), np.empty(n)
    ndob_arm_into(P, S, H, C, G, q, qd, q_d, qd_d, qdd_d, tau_app, o, y, n_qd, np.empty((n + 3, n)))
    return o.tau, ArmState(True, y, H, n_qd, o.Dm_hat), o


@jitable
def ndob_arm_into(P: ArmParams, S: ArmState, H, C, G, q, qd, q_d, qd_d, qdd_d, tau_app, o: ArmOut, y, n_qd, work):
    """One step of the arm NDOB controller into arrays, making none: ``o`` (an :class:`ArmOut` of arrays)
    its outputs, ``y`` the new observer state and ``n_qd = C qd + G``; the next state is
    ``(True, y, H, n_qd, o.Dm_hat)``. ``work`` (n + 3, n) scratch. ``S`` is read before anything is
    written (its arrays may be the outputs')."""
    n = q.shape[0]
    y_dot = work[0]
    if S.started:
        arm_observer_rate_into(P.K_o, S.prev_H, S.prev_n, tau_app, S.prev_Dm, y_dot, work[1:])  # (35)
        for i in range(n):
            y[i] = S.y[i] + P.dt * y_dot[i]
    for i in range(n):
        o.e_q[i] = q[i] - q_d[i]  # E: e_q
        o.ed_q[i] = qd[i] - qd_d[i]
        o.s[i] = o.ed_q[i] + P.gamma[i] * o.e_q[i]  # s = qd - qd_r
    for r in range(n):
        p_x = 0.0  # p(qd) = X^-1 qd
        Hq = 0.0  # H qdd_r, qdd_r = qdd_d - gamma ed_q
        Cq = 0.0  # C qd_r, qd_r = qd_d - gamma e_q
        Cqd = 0.0
        for c in range(n):
            p_x += P.K_o[r, c] * qd[c]
            Hq += H[r, c] * (qdd_d[c] - P.gamma[c] * o.ed_q[c])
            Cq += C[r, c] * (qd_d[c] - P.gamma[c] * o.e_q[c])
            Cqd += C[r, c] * qd[c]
        if not S.started:
            y[r] = P.Dm0[r] - p_x  # estimate starts at Dm0
        o.Dm_hat[r] = y[r] + p_x  # (34)
        o.tau[r] = Hq + Cq + G[r] - P.gamma_p[r] * o.e_q[r] - P.gamma_v[r] * o.ed_q[r] - o.Dm_hat[r]  # (33)
        n_qd[r] = Cqd + G[r]


@jitable
def computed_torque_law(K_p, K_v, H, C, G, q, qd, q_d, qd_d, qdd_d):
    """Computed torque: ``H (qdd_d - K_v ed - K_p e) + C qd + G``.

    Closed loop with an exact model: ``e_dd + K_v e_d + K_p e = 0``."""
    e = q - q_d
    ed = qd - qd_d
    return matvec(H, qdd_d - K_v * ed - K_p * e) + matvec(C, qd) + G, e, ed


@jitable
def pd_gravity_law(K_p, K_v, G, q, qd, q_d, qd_d):
    """PD plus gravity compensation: ``-K_p e - K_v ed + G(q)``."""
    e = q - q_d
    ed = qd - qd_d
    return -K_p * e - K_v * ed + G, e, ed


# -- the compiled path: ndob_arm_step on packed arrays --------------------------------------------------
#: The packed parameters, state and outputs of :data:`ARM_KERNEL` (``n`` joints: sizes follow ``n``).
ARM_PARAMS = Layout(ArmParams, gamma="n", gamma_v="n", gamma_p="n", K_o=("n", "n"), Dm0="n", dt=())
ARM_STATE = Layout(ArmState, started="bool", y="n", prev_H=("n", "n"), prev_n="n", prev_Dm="n")
ARM_OUT = Layout(ArmOut, tau="n", Dm_hat="n", e_q="n", ed_q="n", s="n")
_read_arm_params, _read_arm_state, _read_arm_out = ARM_PARAMS.reader(), ARM_STATE.reader(), ARM_OUT.reader()
_write_arm_started = ARM_STATE.writer(("started",))


@jitable
def ndob_arm_packed(Pa, Sa, out, H, C, G, q, qd, q_d, qd_d, qdd_d, tau_app, work):
    """:func:`ndob_arm_into` on the packed parameters ``Pa``, state ``Sa`` and outputs ``out``
    (:data:`ARM_PARAMS`, :data:`ARM_STATE`, :data:`ARM_OUT`): the law writes into views of them, and the
    state becomes ``(True, y, H, C qd + G, Dm_hat)``. ``work`` (n + 3, n) scratch; makes no array."""
    n = q.shape[0]
    S, o = _read_arm_state(Sa, n), _read_arm_out(out, n)
    ndob_arm_into(_read_arm_params(Pa, n), S, H, C, G, q, qd, q_d, qd_d, qdd_d, tau_app, o, S.y, S.prev_n, work)
    _write_arm_started(Sa, (True,), n)
    for r in range(n):
        S.prev_Dm[r] = o.Dm_hat[r]
        for c in range(n):
            S.prev_H[r, c] = H[r, c]


def pack_arm_params(P: ArmParams) -> np.ndarray:
    """``P`` as the float array :data:`ARM_KERNEL` reads (:data:`ARM_PARAMS`)."""
    return ARM_PARAMS.pack(P, np.size(P.gamma))


def pack_arm_state(S: ArmState) -> np.ndarray:
    """``S`` as the float array :data:`ARM_KERNEL` updates in place (:data:`ARM_STATE`)."""
    return ARM_STATE.pack(S, np.size(S.prev_Dm))


def unpack_arm_state(a: np.ndarray, n: int) -> ArmState:
    """The :class:`ArmState` of a packed state (copies)."""
    return ARM_STATE.unpack(a, n)


def unpack_arm_out(o: np.ndarray, n: int) -> ArmOut:
    """The :class:`ArmOut` of a packed output buffer (copies)."""
    return ARM_OUT.unpack(o, n)


@kernel("bbmmvvvvvvvb")
def ARM_KERNEL(Pa, Sa, H, C, G, q, qd, q_d, qd_d, qdd_d, tau_app, out):
    """:func:`ndob_arm_step` with its parameters ``Pa`` and state ``Sa`` packed (:data:`ARM_PARAMS`,
    :data:`ARM_STATE`); ``Sa`` is updated in place and ``out`` receives :data:`ARM_OUT`
    (:func:`ndob_arm_packed`, as the compiled loop runs it)."""
    n = q.shape[0]
    ndob_arm_packed(Pa, Sa, out, H, C, G, q, qd, q_d, qd_d, qdd_d, tau_app, np.empty((n + 3, n)))
