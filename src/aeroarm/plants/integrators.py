"""Fixed-step integrators on the configuration manifold of a Pinocchio model.

RK4 for a model whose root may be a free flyer (SE(3)): Runge-Kutta-Munthe-Kaas with the
``dexp^-1`` series truncated after the second commutator, which keeps the method fourth order on
SE(3) (Munthe-Kaas 1998; Iserles et al., Acta Numerica 2000). Pinocchio's free-flyer velocity is
the body twist, so ``q(t) = q0 * exp(theta(t))`` with
``theta_dot = v + 1/2 [theta, v] + 1/12 [theta, [theta, v]] + O(theta^3)``.
Joints other than the root are Euclidean and need no correction.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .._jit import jitable, kernel, unit
from ..dynamics.algorithms import aba, aba_work
from ..dynamics.flat import FREE_FLYER, JOINT_INT, flatten

_TYPE, _IQ, _IV, _FF = JOINT_INT.type, JOINT_INT.iq, JOINT_INT.iv, FREE_FLYER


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


@jitable
def _increment_into(th, vs, ff, k):
    """``k = dexp^-1_th vs`` with a free flyer (``ff`` nonzero), else ``k = vs``."""
    if ff != 0.0:
        _dexpinv_into(th, vs, k)
    else:
        for i in range(vs.shape[0]):
            k[i] = vs[i]


def rk4_step(model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray, Q: np.ndarray, h: float,
             free_flyer: bool) -> tuple[np.ndarray, np.ndarray]:
    """One RK4 step of ``M(q) v_dot + h(q, v) = Q`` with ``Q`` held over the step.

    Returns the new ``(q, v)``. Accelerations come from Pinocchio's ABA. Stage ``i`` uses the
    configuration ``q * exp(theta_i)`` and the velocity ``v + c_i h a_{i-1}``; the configuration
    increments ``k_i`` carry the ``dexp^-1`` correction (module docstring). This is the Python
    engine's step, the reference of the compiled one (:func:`rk4_flat`).
    """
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


# -- the compiled engine: the whole step in one kernel, on the flat model (aeroarm.dynamics) -------------
@jitable
def _integrate_flat(ji, q, dv, out):
    """``out = q (+) dv`` on the configuration manifold: a free flyer moves by the SE(3) exponential
    of its body twist, ``(R, p) * exp(dv)`` (docs/models.md, "Integrator"), with its quaternion
    renormalised; every other joint adds its increment."""
    for i in range(ji.shape[0]):
        iq = ji[i, _IQ]
        iv = ji[i, _IV]
        if ji[i, _TYPE] == _FF:
            r0, r1, r2 = dv[iv], dv[iv + 1], dv[iv + 2]
            w0, w1, w2 = dv[iv + 3], dv[iv + 4], dv[iv + 5]
            t2 = w0 * w0 + w1 * w1 + w2 * w2
            t = math.sqrt(t2)
            if t < 1e-4:  # series of the coefficients below (error below 1e-17)
                a = 0.5 - t2 / 24.0  # (1 - cos t) / t^2
                b = 1.0 / 6.0 - t2 / 120.0  # (t - sin t) / t^3
                sh = 0.5 - t2 / 48.0  # sin(t/2) / t
                ch = 1.0 - t2 / 8.0 + t2 * t2 / 384.0  # cos(t/2)
            else:
                a = (1.0 - math.cos(t)) / t2
                b = (t - math.sin(t)) / (t2 * t)
                sh = math.sin(0.5 * t) / t
                ch = math.cos(0.5 * t)
            # V rho = rho + a (w x rho) + b (w x (w x rho))
            c0 = w1 * r2 - w2 * r1
            c1 = w2 * r0 - w0 * r2
            c2 = w0 * r1 - w1 * r0
            d0 = w1 * c2 - w2 * c1
            d1 = w2 * c0 - w0 * c2
            d2 = w0 * c1 - w1 * c0
            u0 = r0 + a * c0 + b * d0
            u1 = r1 + a * c1 + b * d1
            u2 = r2 + a * c2 + b * d2
            x, y, z, w = q[iq + 3], q[iq + 4], q[iq + 5], q[iq + 6]
            R = _R_of_quat(x, y, z, w)
            for r in range(3):
                out[iq + r] = q[iq + r] + (R[r][0] * u0 + R[r][1] * u1 + R[r][2] * u2)
            ex, ey, ez, ew = sh * w0, sh * w1, sh * w2, ch  # quat(exp(w)); then q (x) it
            nx = w * ex + x * ew + y * ez - z * ey
            ny = w * ey - x * ez + y * ew + z * ex
            nz = w * ez + x * ey - y * ex + z * ew
            nw = w * ew - x * ex - y * ey - z * ez
            n = math.sqrt(nx * nx + ny * ny + nz * nz + nw * nw)
            out[iq + 3] = nx / n
            out[iq + 4] = ny / n
            out[iq + 5] = nz / n
            out[iq + 6] = nw / n
        else:
            out[iq] = q[iq] + dv[iv]


@jitable
def _R_of_quat(x, y, z, w):
    return ((1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)),
            (2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)),
            (2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)))


@unit(allocates=False)
def rk4_flat(ji, jf, q, v, Q, gravity, h, q_new, v_new, work, rows, qs):
    """One RK4 step (Runge-Kutta-Munthe-Kaas, the module docstring) of ``M(q) v_dot + b = Q`` on the
    flat model, ``Q`` held: :func:`~aeroarm.dynamics.algorithms.aba` at four stages. ``work``:
    :func:`~aeroarm.dynamics.algorithms.aba_work`; ``rows`` (10, nv) and ``qs`` (nq,) scratch.
    A free flyer must be joint 0 (its twist is ``v[0:6]``, where ``dexp^-1`` applies)."""
    n = v.shape[0]
    ff = 1.0 if (ji.shape[0] > 0 and ji[0, _TYPE] == _FF) else 0.0
    # rows: a1 .. a4, then k1 = v, k2, k3, k4, then the stage velocity vs and increment th
    a_at, k_at, vs, th = 0, 4, rows[8], rows[9]
    for i in range(n):
        rows[k_at, i] = v[i]
    aba(ji, jf, q, v, Q, gravity, rows[a_at], work)  # stage 1
    for st in range(3):  # stages 2, 3, 4: q exp(c h k_st), v + c h a_st, with c = 1/2, 1/2, 1
        ch = (0.5 * h) if st < 2 else h
        for i in range(n):
            vs[i] = v[i] + ch * rows[a_at + st, i]
            th[i] = ch * rows[k_at + st, i]
        _integrate_flat(ji, q, th, qs)
        aba(ji, jf, qs, vs, Q, gravity, rows[a_at + st + 1], work)
        _increment_into(th, vs, ff, rows[k_at + st + 1])  # k = dexp^-1_th vs
    h6 = h / 6.0
    a1, a2, a3, a4 = rows[0], rows[1], rows[2], rows[3]
    k2, k3, k4 = rows[5], rows[6], rows[7]
    for i in range(n):
        th[i] = h6 * (v[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        v_new[i] = v[i] + h6 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i])
    _integrate_flat(ji, q, th, q_new)


@unit(allocates=False)
def euler_flat(ji, jf, q, v, Q, gravity, h, q_new, v_new, work, rows, qs):
    """Semi-implicit Euler on the manifold: ``v' = v + h a(q, v)``, ``q' = q (+) h v'`` (the same
    arguments as :func:`rk4_flat`)."""
    a = rows[0]
    aba(ji, jf, q, v, Q, gravity, a, work)
    th = rows[1]
    for i in range(v.shape[0]):
        v_new[i] = v[i] + h * a[i]
        th[i] = h * v_new[i]
    _integrate_flat(ji, q, th, q_new)


@kernel("Imvvvmfbb")
def RK4_FLAT(ji, jf, q, v, Q, gravity, h, q_new, v_new):
    """:func:`rk4_flat` into ``q_new``, ``v_new`` (its scratch allocated here)."""
    rk4_flat(ji, jf, q, v, Q, gravity, h, q_new, v_new, aba_work(ji.shape[0]), np.empty((10, v.shape[0])),
             np.empty(q.shape[0]))


@kernel("Imvvvmfbb")
def EULER_FLAT(ji, jf, q, v, Q, gravity, h, q_new, v_new):
    """:func:`euler_flat` into ``q_new``, ``v_new``."""
    euler_flat(ji, jf, q, v, Q, gravity, h, q_new, v_new, aba_work(ji.shape[0]), np.empty((2, v.shape[0])),
               np.empty(q.shape[0]))


#: The compiled steps by integrator name (:class:`FlatStepper`).
FLAT_INTEGRATORS = {"rk4": RK4_FLAT, "euler": EULER_FLAT}


class FlatStepper:
    """The compiled engine's plant step: one kernel call per step on the flat model of ``model``.

    ``step(q, v, Q, h, gravity)`` returns new ``(q, v)`` arrays; ``gravity`` (nj, 3) is the gravity that
    each root joint's subtree feels (:meth:`~aeroarm.dynamics.flat.FlatModel.gravity_rows`)."""

    def __init__(self, model: pin.Model, integrator: str = "rk4", *, what: str = "model"):
        self.flat = flatten(model, what=what)
        ji = self.flat.joint_int
        if any(int(t) == FREE_FLYER for t in ji[1:, JOINT_INT.type]):
            raise ValueError("FlatStepper: a free flyer must be the first joint of the model")
        self.integrator = integrator
        self._fn = FLAT_INTEGRATORS[integrator].get()
        self._ji = ji
        self._jf = self.flat.joint_float

    def step(self, q, v, Q, h, gravity):
        q_new = np.empty_like(q)
        v_new = np.empty_like(v)
        try:
            self._fn(self._ji, self._jf, q, v, Q, gravity, float(h), q_new, v_new)
        except ZeroDivisionError:  # (compiled code raises where NumPy gives inf or NaN: a degenerate state)
            q_new.fill(np.nan)
            v_new.fill(np.nan)  # the loop's state check ends the run as diverged
        return q_new, v_new
