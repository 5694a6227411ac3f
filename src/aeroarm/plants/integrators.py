"""Fixed-step integrators on the configuration manifold of a Pinocchio model.

RK4 for a model whose root may be a free flyer (SE(3)): Runge-Kutta-Munthe-Kaas with the
``dexp^-1`` series truncated after the second commutator, which keeps the method fourth order on
SE(3) (Munthe-Kaas 1998; Iserles et al., Acta Numerica 2000). Pinocchio's free-flyer velocity is
the body twist, so ``q(t) = q0 * exp(theta(t))`` with
``theta_dot = v + 1/2 [theta, v] + 1/12 [theta, [theta, v]] + O(theta^3)``.
Joints other than the root are Euclidean and need no correction.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .. import _jit
from .._jit import jitable, kernel


@jitable
def _dexpinv_terms(r0, r1, r2, p0, p1, p2, u0, u1, u2, w0, w1, w2):
    """The free-flyer block of ``dexp^-1_theta v``, ``theta = (rho, phi)``, ``v = (u, w)``, on floats."""
    b0 = p1 * w2 - p2 * w1  # a1 = [theta, v], angular part
    b1 = p2 * w0 - p0 * w2
    b2 = p0 * w1 - p1 * w0
    a0 = p1 * u2 - p2 * u1 + r1 * w2 - r2 * w1  # a1, linear part
    a1 = p2 * u0 - p0 * u2 + r2 * w0 - r0 * w2
    a2 = p0 * u1 - p1 * u0 + r0 * w1 - r1 * w0
    c0 = p1 * b2 - p2 * b1  # [theta, a1], angular part
    c1 = p2 * b0 - p0 * b2
    c2 = p0 * b1 - p1 * b0
    d0 = p1 * a2 - p2 * a1 + r1 * b2 - r2 * b1  # [theta, a1], linear part
    d1 = p2 * a0 - p0 * a2 + r2 * b0 - r0 * b2
    d2 = p0 * a1 - p1 * a0 + r0 * b1 - r1 * b0
    k = 1.0 / 12.0
    return (u0 + (0.5 * a0 + k * d0), u1 + (0.5 * a1 + k * d1), u2 + (0.5 * a2 + k * d2),
            w0 + (0.5 * b0 + k * c0), w1 + (0.5 * b1 + k * c1), w2 + (0.5 * b2 + k * c2))


def _dexpinv_ff(theta: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Apply the truncated ``dexp^-1`` to the free-flyer block (first 6 entries) of ``v``.

    With ``theta = (rho, phi)`` and ``v = (u, w)`` (linear, angular), the se(3) bracket is
    ``[theta, v] = (phi x u + rho x w, phi x w)``; written out in scalars, which is several times
    faster than building ``pinocchio.Motion`` objects (the tests compare the two).
    """
    out = v.tolist()
    out[:6] = _dexpinv_terms(*theta[:6].tolist(), *out[:6])
    return np.array(out)


@jitable
def _dexpinv_into(theta, v, out):
    """``out = dexp^-1_theta v`` (free-flyer block corrected, the rest copied), in a kernel."""
    t = _dexpinv_terms(theta[0], theta[1], theta[2], theta[3], theta[4], theta[5],
                       v[0], v[1], v[2], v[3], v[4], v[5])
    for i in range(6):
        out[i] = t[i]
    for i in range(6, v.shape[0]):
        out[i] = v[i]


def dexpinv_reference(theta: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The same series with Pinocchio's motion cross product (reference for the tests)."""
    th = pin.Motion(theta[:6])
    a1 = th.cross(pin.Motion(v[:6]))
    a2 = th.cross(a1)
    out = v.copy()
    out[:6] += 0.5 * a1.vector + (1.0 / 12.0) * a2.vector
    return out


# -- the compiled path: the arithmetic between Pinocchio's calls, in three kernels ---------------------
@kernel("vvfbb")
def _RK4_FIRST(v, a1, hh, v2, th):
    """``v2 = v + hh a1``, ``th = hh v``."""
    for i in range(v.shape[0]):
        v2[i] = v[i] + hh * a1[i]
        th[i] = hh * v[i]


@jitable
def _increment_into(th, vs, ff, k):
    """``k = dexp^-1_th vs`` with a free flyer (``ff`` nonzero), else ``k = vs``."""
    if ff != 0.0:
        _dexpinv_into(th, vs, k)
    else:
        for i in range(vs.shape[0]):
            k[i] = vs[i]


@kernel("vvvvfffbbb")
def _RK4_NEXT(th, vs, v, a, c, cn, ff, k, vn, thn):
    """``k = dexp^-1_th vs`` (``vs`` when ``ff`` is 0), ``vn = v + c a``, ``thn = cn k``."""
    _increment_into(th, vs, ff, k)
    for i in range(v.shape[0]):
        vn[i] = v[i] + c * a[i]
        thn[i] = cn * k[i]


@kernel("vvvvvvvvvffbb")
def _RK4_LAST(th, v4, v, k2, k3, a1, a2, a3, a4, h6, ff, dq, v_new):
    """``k4 = dexp^-1_th v4``, ``dq = h6 (v + 2 k2 + 2 k3 + k4)``, ``v_new = v + h6 (a1 + 2 a2 + 2 a3 + a4)``,
    each sum left to right as NumPy evaluates it."""
    k4 = np.empty(v4.shape[0])
    _increment_into(th, v4, ff, k4)
    for i in range(v.shape[0]):
        dq[i] = h6 * (((v[i] + 2.0 * k2[i]) + 2.0 * k3[i]) + k4[i])
        v_new[i] = v[i] + h6 * (((a1[i] + 2.0 * a2[i]) + 2.0 * a3[i]) + a4[i])


def _rk4_step_compiled(model, data, q, v, Q, h, free_flyer):
    """:func:`rk4_step` with its vector arithmetic in kernels: the same operations, the same bits."""
    aba, integrate = pin.aba, pin.integrate
    first, nxt, last = _RK4_FIRST.get(), _RK4_NEXT.get(), _RK4_LAST.get()
    n = v.shape[0]
    ff = 1.0 if free_flyer else 0.0
    hh = 0.5 * h
    v2, th, k2, v3, th3, k3, v4, th4, dq, v_new = np.empty((10, n))  # rows: contiguous, one allocation
    a1 = aba(model, data, q, v, Q).copy()  # stage 1 (aba returns Pinocchio's buffer: copied)
    first(v, a1, hh, v2, th)
    a2 = aba(model, data, integrate(model, q, th), v2, Q).copy()  # stage 2
    nxt(th, v2, v, a2, hh, hh, ff, k2, v3, th3)
    a3 = aba(model, data, integrate(model, q, th3), v3, Q).copy()  # stage 3
    nxt(th3, v3, v, a3, h, h, ff, k3, v4, th4)
    a4 = aba(model, data, integrate(model, q, th4), v4, Q)  # stage 4
    last(th4, v4, v, k2, k3, a1, a2, a3, a4, h / 6.0, ff, dq, v_new)
    q_new = integrate(model, q, dq)
    if free_flyer:
        q_new = pin.normalize(model, q_new)  # the quaternion back on the unit sphere (round-off)
    return q_new, v_new


def rk4_step(model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray, Q: np.ndarray, h: float,
             free_flyer: bool) -> tuple[np.ndarray, np.ndarray]:
    """One RK4 step of ``M(q) v_dot + h(q, v) = Q`` with ``Q`` held over the step.

    Returns the new ``(q, v)``. Accelerations come from Pinocchio's ABA. Stage ``i`` uses the
    configuration ``q * exp(theta_i)`` and the velocity ``v + c_i h a_{i-1}``; the configuration
    increments ``k_i`` carry the ``dexp^-1`` correction (module docstring). With the compiled
    kernels on (:data:`aeroarm._jit.ENABLED`) the vector arithmetic runs in them, with the same bits.
    """
    if _jit.ENABLED:
        return _rk4_step_compiled(model, data, q, v, Q, h, free_flyer)
    aba = pin.aba
    integrate = pin.integrate
    dexpinv = _dexpinv_ff if free_flyer else _identity
    hh = 0.5 * h
    a1 = aba(model, data, q, v, Q).copy()  # stage 1 (aba returns Pinocchio's buffer: copied)
    v2 = v + hh * a1
    th = hh * v
    a2 = aba(model, data, integrate(model, q, th), v2, Q).copy()  # stage 2
    k2 = dexpinv(th, v2)
    v3 = v + hh * a2
    th = hh * k2
    a3 = aba(model, data, integrate(model, q, th), v3, Q).copy()  # stage 3
    k3 = dexpinv(th, v3)
    v4 = v + h * a3
    th = h * k3
    a4 = aba(model, data, integrate(model, q, th), v4, Q)  # stage 4
    k4 = dexpinv(th, v4)
    h6 = h / 6.0
    # Weighted sums evaluated left to right: ((x1 + 2 x2) + 2 x3) + x4.
    q_new = integrate(model, q, h6 * (v + 2.0 * k2 + 2.0 * k3 + k4))
    v_new = v + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    if free_flyer:
        q_new = pin.normalize(model, q_new)  # the quaternion back on the unit sphere (round-off)
    return q_new, v_new


def _identity(theta, v):
    return v


def euler_step(model, data, q, v, Q, h, free_flyer):
    """Semi-implicit Euler (for comparison and cheap runs): ``v += h a; q = q + h v``."""
    a = pin.aba(model, data, q, v, Q)
    v_new = v + h * a
    q_new = pin.integrate(model, q, h * v_new)
    if free_flyer:
        q_new = pin.normalize(model, q_new)
    return q_new, v_new


INTEGRATORS = {"rk4": rk4_step, "euler": euler_step}
