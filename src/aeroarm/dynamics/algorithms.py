"""Recursive rigid-body algorithms on a :class:`~aeroarm.dynamics.flat.FlatModel`, compiled.

Forward kinematics, the recursive Newton-Euler algorithm (RNEA: inverse dynamics), the composite
rigid-body algorithm (CRBA: the joint-space inertia ``M(q)``), the articulated-body algorithm (ABA:
forward dynamics), the Christoffel-consistent Coriolis matrix and frame kinematics (point, linear
velocity, Jacobian), for trees of free-flyer, revolute and prismatic joints. They follow
Featherstone's *Rigid Body Dynamics Algorithms* (2008), ch. 5-7, in Pinocchio's conventions, so that
they give Pinocchio's numbers (the tests compare them state by state, to 1e-12):

- spatial vectors are ``[linear; angular]``; a joint's velocity is expressed in its own frame, at its
  origin (Pinocchio's "local" convention); a free flyer's ``q = [p_W; quat_xyzw]`` and ``v`` is its
  body twist;
- ``M_i = (R_i, p_i)`` places joint ``i``'s frame in its parent's: ``x_parent = R_i x + p_i``; a
  motion goes to the child frame by ``X^-1 m = (R^T (v - p x w), R^T w)`` and a force to the parent
  frame by ``X f = (R f, R n + p x R f)``;
- ``v x m = (w x m_v + v x m_w, w x m_w)`` and ``v x* f = (w x f, w x n + v x f)`` are the motion and
  force cross products, for ``v = (v, w)``, ``m = (m_v, m_w)``, ``f = (f, n)`` (docs/models.md,
  "Spatial algebra");
- gravity enters as the acceleration ``-g`` of the world (Featherstone's trick), per subtree: the
  row of ``gravity`` of each root joint is the gravity that its subtree feels, in world coordinates
  (the decoupled plant gives its arm ``R_WB^T g``; every row is the model's gravity otherwise).

Each function works in arrays it is given or allocates, has no Python objects, and is callable from
other kernels (:func:`~aeroarm._jit.jitable`); the thin :class:`~aeroarm._jit.Kernel` wrappers at the
end serve Python callers and the tests.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import jitable, kernel, unit
from .flat import FRAME_FLOAT, FREE_FLYER, JOINT_FLOAT, JOINT_INT, PRISMATIC, REVOLUTE

# Column offsets (compile-time constants of the kernels), from the layouts of flat.py.
_PARENT, _TYPE, _IQ, _IV, _NVJ = JOINT_INT.parent, JOINT_INT.type, JOINT_INT.iq, JOINT_INT.iv, JOINT_INT.nv
_AXIS, _RT, _PT, _INER = JOINT_FLOAT.axis, JOINT_FLOAT.R, JOINT_FLOAT.p, JOINT_FLOAT.inertia
_FR, _FP = FRAME_FLOAT.R, FRAME_FLOAT.p
_FF, _REV, _PRI = FREE_FLYER, REVOLUTE, PRISMATIC


# -- small spatial algebra on 3- and 6-vectors (arrays) -------------------------------------------
@jitable
def quat_to_rot(x, y, z, w, R):
    """``R`` (3, 3) of the quaternion ``(x, y, z, w)``, normalised first (Pinocchio's algorithms take
    a unit quaternion as it is; the two agree on unit quaternions, which the integrators keep)."""
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - z * w)
    R[0, 2] = 2.0 * (x * z + y * w)
    R[1, 0] = 2.0 * (x * y + z * w)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - x * w)
    R[2, 0] = 2.0 * (x * z - y * w)
    R[2, 1] = 2.0 * (y * z + x * w)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@jitable
def axis_angle_rot(a0, a1, a2, angle, R):
    """``R = exp(angle [a]x)`` for the unit axis ``a`` (Rodrigues)."""
    c = math.cos(angle)
    s = math.sin(angle)
    t = 1.0 - c
    R[0, 0] = c + t * a0 * a0
    R[0, 1] = t * a0 * a1 - s * a2
    R[0, 2] = t * a0 * a2 + s * a1
    R[1, 0] = t * a0 * a1 + s * a2
    R[1, 1] = c + t * a1 * a1
    R[1, 2] = t * a1 * a2 - s * a0
    R[2, 0] = t * a0 * a2 - s * a1
    R[2, 1] = t * a1 * a2 + s * a0
    R[2, 2] = c + t * a2 * a2


@jitable
def motion_to_child(R, p, i, src, si, dst, di):
    """``dst[di] = X_i^-1 src[si]``: the motion in row ``si`` of ``src`` (the parent frame's) in the frame
    of joint ``i``, placed at ``(R[i], p[i])``: ``w' = R^T w``, ``v' = R^T (v - p x w)``. Rows and
    indices, not views: the kernels make no array per call."""
    w0, w1, w2 = src[si, 3], src[si, 4], src[si, 5]
    u0 = src[si, 0] - (p[i, 1] * w2 - p[i, 2] * w1)
    u1 = src[si, 1] - (p[i, 2] * w0 - p[i, 0] * w2)
    u2 = src[si, 2] - (p[i, 0] * w1 - p[i, 1] * w0)
    for r in range(3):
        dst[di, r] = R[i, 0, r] * u0 + R[i, 1, r] * u1 + R[i, 2, r] * u2
        dst[di, 3 + r] = R[i, 0, r] * w0 + R[i, 1, r] * w1 + R[i, 2, r] * w2


@jitable
def force_to_parent(R, p, i, src, si, dst, di):
    """``dst[di] += X_i src[si]``: the force in row ``si`` (joint ``i``'s frame) in the parent frame,
    *added*: ``f' = R f``, ``n' = R n + p x f'``."""
    f0, f1, f2 = src[si, 0], src[si, 1], src[si, 2]
    n0, n1, n2 = src[si, 3], src[si, 4], src[si, 5]
    g0 = R[i, 0, 0] * f0 + R[i, 0, 1] * f1 + R[i, 0, 2] * f2
    g1 = R[i, 1, 0] * f0 + R[i, 1, 1] * f1 + R[i, 1, 2] * f2
    g2 = R[i, 2, 0] * f0 + R[i, 2, 1] * f1 + R[i, 2, 2] * f2
    dst[di, 0] += g0
    dst[di, 1] += g1
    dst[di, 2] += g2
    dst[di, 3] += R[i, 0, 0] * n0 + R[i, 0, 1] * n1 + R[i, 0, 2] * n2 + (p[i, 1] * g2 - p[i, 2] * g1)
    dst[di, 4] += R[i, 1, 0] * n0 + R[i, 1, 1] * n1 + R[i, 1, 2] * n2 + (p[i, 2] * g0 - p[i, 0] * g2)
    dst[di, 5] += R[i, 2, 0] * n0 + R[i, 2, 1] * n1 + R[i, 2, 2] * n2 + (p[i, 0] * g1 - p[i, 1] * g0)


@jitable
def motion_cross(a, ai, b, bi, out, oi):
    """``out[oi] = a[ai] x b[bi]`` (motion cross product): ``(w_a x v_b + v_a x w_b, w_a x w_b)``."""
    out[oi, 0] = a[ai, 4] * b[bi, 2] - a[ai, 5] * b[bi, 1] + a[ai, 1] * b[bi, 5] - a[ai, 2] * b[bi, 4]
    out[oi, 1] = a[ai, 5] * b[bi, 0] - a[ai, 3] * b[bi, 2] + a[ai, 2] * b[bi, 3] - a[ai, 0] * b[bi, 5]
    out[oi, 2] = a[ai, 3] * b[bi, 1] - a[ai, 4] * b[bi, 0] + a[ai, 0] * b[bi, 4] - a[ai, 1] * b[bi, 3]
    out[oi, 3] = a[ai, 4] * b[bi, 5] - a[ai, 5] * b[bi, 4]
    out[oi, 4] = a[ai, 5] * b[bi, 3] - a[ai, 3] * b[bi, 5]
    out[oi, 5] = a[ai, 3] * b[bi, 4] - a[ai, 4] * b[bi, 3]


@jitable
def force_cross(a, ai, f, fi, out, oi):
    """``out[oi] = a[ai] x* f[fi]`` (force cross product): ``(w_a x f, w_a x n + v_a x f)``."""
    out[oi, 0] = a[ai, 4] * f[fi, 2] - a[ai, 5] * f[fi, 1]
    out[oi, 1] = a[ai, 5] * f[fi, 0] - a[ai, 3] * f[fi, 2]
    out[oi, 2] = a[ai, 3] * f[fi, 1] - a[ai, 4] * f[fi, 0]
    out[oi, 3] = a[ai, 4] * f[fi, 5] - a[ai, 5] * f[fi, 4] + a[ai, 1] * f[fi, 2] - a[ai, 2] * f[fi, 1]
    out[oi, 4] = a[ai, 5] * f[fi, 3] - a[ai, 3] * f[fi, 5] + a[ai, 2] * f[fi, 0] - a[ai, 0] * f[fi, 2]
    out[oi, 5] = a[ai, 3] * f[fi, 4] - a[ai, 4] * f[fi, 3] + a[ai, 0] * f[fi, 1] - a[ai, 1] * f[fi, 0]


@jitable
def joint_subspace(ji, jf, i, S):
    """``S`` (6, nv_i): the motion subspace of joint ``i`` in its own frame."""
    typ = ji[i, _TYPE]
    if typ == _FF:
        for r in range(6):
            for c in range(6):
                S[r, c] = 1.0 if r == c else 0.0
    else:
        for r in range(6):
            S[r, 0] = 0.0
        off = 3 if typ == _REV else 0
        for r in range(3):
            S[off + r, 0] = jf[i, _AXIS + r]


@jitable
def placements(ji, jf, q, Rl, pl):
    """``(Rl[i], pl[i])``: joint ``i``'s frame in its parent's at ``q`` (tree placement times the
    joint's own motion)."""
    placements_into(ji, jf, q, Rl, pl, np.empty((3, 3)), np.empty(3))


@jitable
def placements_into(ji, jf, q, Rl, pl, RJ, pJ):
    """:func:`placements` with its scratch ``RJ`` (3, 3) and ``pJ`` (3,) given."""
    for i in range(ji.shape[0]):
        typ = ji[i, _TYPE]
        iq = ji[i, _IQ]
        if typ == _FF:
            quat_to_rot(q[iq + 3], q[iq + 4], q[iq + 5], q[iq + 6], RJ)
            pJ[0], pJ[1], pJ[2] = q[iq], q[iq + 1], q[iq + 2]
        elif typ == _REV:
            axis_angle_rot(jf[i, _AXIS], jf[i, _AXIS + 1], jf[i, _AXIS + 2], q[iq], RJ)
            pJ[0] = pJ[1] = pJ[2] = 0.0
        else:
            for r in range(3):
                for c in range(3):
                    RJ[r, c] = 1.0 if r == c else 0.0
            for r in range(3):
                pJ[r] = jf[i, _AXIS + r] * q[iq]
        for r in range(3):
            for c in range(3):
                Rl[i, r, c] = (jf[i, _RT + 3 * r] * RJ[0, c] + jf[i, _RT + 3 * r + 1] * RJ[1, c]
                               + jf[i, _RT + 3 * r + 2] * RJ[2, c])
            pl[i, r] = (jf[i, _RT + 3 * r] * pJ[0] + jf[i, _RT + 3 * r + 1] * pJ[1]
                        + jf[i, _RT + 3 * r + 2] * pJ[2] + jf[i, _PT + r])


@jitable
def world_placements(ji, Rl, pl, oR, op):
    """``(oR[i], op[i])``: joint ``i``'s frame in the world, from the local placements."""
    for i in range(ji.shape[0]):
        par = ji[i, _PARENT]
        if par < 0:
            for r in range(3):
                op[i, r] = pl[i, r]
                for c in range(3):
                    oR[i, r, c] = Rl[i, r, c]
        else:
            for r in range(3):
                op[i, r] = (oR[par, r, 0] * pl[i, 0] + oR[par, r, 1] * pl[i, 1] + oR[par, r, 2] * pl[i, 2]
                            + op[par, r])
                for c in range(3):
                    oR[i, r, c] = (oR[par, r, 0] * Rl[i, 0, c] + oR[par, r, 1] * Rl[i, 1, c]
                                   + oR[par, r, 2] * Rl[i, 2, c])


@jitable
def _add_subspace(ji, jf, i, x, out, oi):
    """``out[oi] += S_i x[iv : iv + nv]`` (a joint's motion from its rates)."""
    iv = ji[i, _IV]
    if ji[i, _TYPE] == _FF:
        for r in range(6):
            out[oi, r] += x[iv + r]
    else:
        off = 3 if ji[i, _TYPE] == _REV else 0
        for r in range(3):
            out[oi, off + r] += jf[i, _AXIS + r] * x[iv]


@jitable
def _project(ji, jf, i, f, out):
    """``out[iv : iv + nv] = S_i^T f``."""
    iv = ji[i, _IV]
    if ji[i, _TYPE] == _FF:
        for r in range(6):
            out[iv + r] = f[r]
    else:
        off = 3 if ji[i, _TYPE] == _REV else 0
        out[iv] = jf[i, _AXIS] * f[off] + jf[i, _AXIS + 1] * f[off + 1] + jf[i, _AXIS + 2] * f[off + 2]


@jitable
def _world_acceleration(gravity, i, out, oi):
    """``out[oi]``: the world's acceleration ``-g`` as root joint ``i``'s subtree sees it (spatial, world axes)."""
    for r in range(3):
        out[oi, r] = -gravity[i, r]
        out[oi, 3 + r] = 0.0


@jitable
def _inertia_of(jf, i, out):
    """``out`` (6, 6): the spatial inertia of joint ``i``'s body (its row of the flat model)."""
    for r in range(6):
        for c in range(6):
            out[r, c] = jf[i, _INER + 6 * r + c]


@jitable
def _mat6_vec(I, x, out):
    for r in range(6):
        s = 0.0
        for k in range(6):
            s += I[r, k] * x[k]
        out[r] = s


@jitable
def add_joint_motion(ji, jf, i, v, a, vel, acc, sc):
    """Joint ``i``'s own motion added to the velocity and acceleration it has from its parent (RNEA's forward
    pass): ``vel_i += S_i v_i``, ``acc_i += S_i a_i + vel_i x (S_i v_i)`` (``sc`` rows 0 and 1: scratch)."""
    for r in range(6):
        sc[0, r] = 0.0
    _add_subspace(ji, jf, i, v, sc, 0)
    _add_subspace(ji, jf, i, v, vel, i)
    _add_subspace(ji, jf, i, a, acc, i)
    motion_cross(vel, i, sc, 0, sc, 1)
    for r in range(6):  # (a loop: Numba's in-place add of two views allocates a temporary each time)
        acc[i, r] += sc[1, r]


@jitable
def rnea_work(nj):
    """The arrays :func:`rnea_into` works in, for ``nj`` joints: local placements, velocities, accelerations,
    forces, scratch rows, a body inertia and the placement's scratch."""
    return (np.empty((nj, 3, 3)), np.empty((nj, 3)), np.empty((nj, 6)), np.empty((nj, 6)), np.empty((nj, 6)),
            np.empty((4, 6)), np.empty((6, 6)), np.empty((3, 3)), np.empty(3))


@jitable
def rnea(ji, jf, q, v, a, gravity, tau):
    """``tau = M(q) a + b(q, v) + g(q)``: RNEA (Featherstone 5.3), every joint's generalised force."""
    rnea_into(ji, jf, q, v, a, gravity, tau, rnea_work(ji.shape[0]))


@jitable
def rnea_into(ji, jf, q, v, a, gravity, tau, work):
    """:func:`rnea` in the arrays ``work`` (:func:`rnea_work`): it makes no array."""
    nj = ji.shape[0]
    Rl, pl, vel, acc, f, sc, Ii, RJ, pJ = work
    placements_into(ji, jf, q, Rl, pl, RJ, pJ)
    for i in range(nj):
        for r in range(6):
            vel[i, r] = acc[i, r] = f[i, r] = 0.0
    for r in range(6):
        for k in range(4):
            sc[k, r] = 0.0  # rows: the joint's own motion, two products, the world's acceleration
    for i in range(nj):
        par = ji[i, _PARENT]
        if par < 0:
            _world_acceleration(gravity, i, sc, 3)
            motion_to_child(Rl, pl, i, sc, 3, acc, i)
        else:
            motion_to_child(Rl, pl, i, vel, par, vel, i)
            motion_to_child(Rl, pl, i, acc, par, acc, i)
        add_joint_motion(ji, jf, i, v, a, vel, acc, sc)
        _inertia_of(jf, i, Ii)
        _mat6_vec(Ii, acc[i], f[i])
        _mat6_vec(Ii, vel[i], sc[1])
        force_cross(vel, i, sc, 1, sc, 2)
        for r in range(6):
            f[i, r] += sc[2, r]
    for i in range(nj - 1, -1, -1):
        _project(ji, jf, i, f[i], tau)
        par = ji[i, _PARENT]
        if par >= 0:
            force_to_parent(Rl, pl, i, f, i, f, par)


@jitable
def crba(ji, jf, q, M):
    """``M`` (nv, nv): the joint-space inertia (CRBA, Featherstone 6.2), both triangles filled."""
    nj = ji.shape[0]
    Rl = np.empty((nj, 3, 3))
    pl = np.empty((nj, 3))
    placements(ji, jf, q, Rl, pl)
    Ic = np.empty((nj, 6, 6))
    for i in range(nj):
        _inertia_of(jf, i, Ic[i])
    T = np.empty((6, 6))
    for i in range(nj - 1, -1, -1):
        par = ji[i, _PARENT]
        if par >= 0:
            inertia_to_parent(Rl, pl, i, Ic[i], Ic, par, T)
    S = np.empty((6, 6))
    Ft = np.empty((6, 6))  # row c: the force I^c S e_c, carried up the ancestors
    Fp = np.empty((6, 6))
    Sj = np.empty((6, 6))
    M[:, :] = 0.0
    for i in range(nj):
        ni = ji[i, _NVJ]
        iv = ji[i, _IV]
        joint_subspace(ji, jf, i, S)
        for c in range(ni):
            for r in range(6):
                s = 0.0
                for k in range(6):
                    s += Ic[i, r, k] * S[k, c]
                Ft[c, r] = s
        for c in range(ni):
            for c2 in range(ni):
                s = 0.0
                for k in range(6):
                    s += S[k, c2] * Ft[c, k]
                M[iv + c2, iv + c] = s
        j = i
        while ji[j, _PARENT] >= 0:
            for c in range(ni):  # each force to the parent frame
                Fp[c, :] = 0.0
                force_to_parent(Rl, pl, j, Ft, c, Fp, c)
                Ft[c, :] = Fp[c, :]
            j = ji[j, _PARENT]
            nj_ = ji[j, _NVJ]
            jv = ji[j, _IV]
            joint_subspace(ji, jf, j, Sj)
            for c in range(ni):
                for c2 in range(nj_):
                    s = 0.0
                    for k in range(6):
                        s += Sj[k, c2] * Ft[c, k]
                    M[jv + c2, iv + c] = s
                    M[iv + c, jv + c2] = s


@jitable
def aba_work(nj):
    """The arrays :func:`aba` works in, for ``nj`` joints (allocate once, reuse every call): local and
    world placements, world-frame joint subspaces, velocities, velocity-product accelerations,
    accelerations, bias forces, articulated inertias, ``U = IA S``, ``D = S^T U``, ``u``, and scratch."""
    return (np.empty((nj, 3, 3)), np.empty((nj, 3)), np.empty((nj, 3, 3)), np.empty((nj, 3)), np.empty((nj, 6)),
            np.empty((nj, 6)), np.empty((nj, 6)), np.empty((nj, 6)), np.empty((nj, 6)), np.empty((nj, 6, 6)),
            np.empty((nj, 6)), np.empty(nj), np.empty((nj, 6)), np.empty((3, 3)), np.empty(3), np.empty((4, 6)),
            np.empty((6, 6)))


@jitable
def body_inertia_world(jf, i, oR, op, out, oi):
    """``out[oi]`` (6, 6): the spatial inertia of joint ``i``'s body in the world frame (about the world's
    origin, world axes), its joint frame placed at ``(oR[i], op[i])`` (docs/models.md, "The
    algorithms"). From the body's row of the flat model, its mass ``m``, first moment ``h = m c`` and rotational
    inertia ``I_o`` about the joint origin: with ``h' = R h``, ``h_W = h' + m p``,
    ``I_W = R I_o R^T - (p h'^T + h' p^T - 2 (h'.p) 1) - m (p p^T - |p|^2 1)`` and
    ``Y_W = [[m 1, -[h_W]x], [[h_W]x, I_W]]``: the rigid body's structure makes it about a third of the
    general ``X^T Y X``."""
    b = _INER
    m = jf[i, b]
    h0, h1, h2 = jf[i, b + 31], jf[i, b + 20], jf[i, b + 24]  # the [h]x block: (5, 1), (3, 2), (4, 0)
    px, py, pz = op[i, 0], op[i, 1], op[i, 2]
    g0 = oR[i, 0, 0] * h0 + oR[i, 0, 1] * h1 + oR[i, 0, 2] * h2  # h' = R h
    g1 = oR[i, 1, 0] * h0 + oR[i, 1, 1] * h1 + oR[i, 1, 2] * h2
    g2 = oR[i, 2, 0] * h0 + oR[i, 2, 1] * h1 + oR[i, 2, 2] * h2
    d2 = 2.0 * (g0 * px + g1 * py + g2 * pz) + m * (px * px + py * py + pz * pz)  # (the diagonal's share)
    hw0, hw1, hw2 = g0 + m * px, g1 + m * py, g2 + m * pz
    for r in range(3):  # A = R I_o (row r), then I_W = A R^T on and above the diagonal
        a0 = oR[i, r, 0] * jf[i, b + 21] + oR[i, r, 1] * jf[i, b + 27] + oR[i, r, 2] * jf[i, b + 33]
        a1 = oR[i, r, 0] * jf[i, b + 22] + oR[i, r, 1] * jf[i, b + 28] + oR[i, r, 2] * jf[i, b + 34]
        a2 = oR[i, r, 0] * jf[i, b + 23] + oR[i, r, 1] * jf[i, b + 29] + oR[i, r, 2] * jf[i, b + 35]
        pr = op[i, r]
        gr = g0 if r == 0 else (g1 if r == 1 else g2)
        for c in range(r, 3):
            pc = op[i, c]
            gc = g0 if c == 0 else (g1 if c == 1 else g2)
            x = a0 * oR[i, c, 0] + a1 * oR[i, c, 1] + a2 * oR[i, c, 2] - (pr * gc + gr * pc) - m * pr * pc
            if r == c:
                x += d2
            out[oi, 3 + r, 3 + c] = x
            out[oi, 3 + c, 3 + r] = x
    for r in range(3):
        for c in range(3):
            out[oi, r, c] = m if r == c else 0.0
    # [h_W]x (lower left) and its transpose -[h_W]x (upper right)
    out[oi, 3, 0], out[oi, 3, 1], out[oi, 3, 2] = 0.0, -hw2, hw1
    out[oi, 4, 0], out[oi, 4, 1], out[oi, 4, 2] = hw2, 0.0, -hw0
    out[oi, 5, 0], out[oi, 5, 1], out[oi, 5, 2] = -hw1, hw0, 0.0
    for r in range(3):
        for c in range(3):
            out[oi, c, 3 + r] = out[oi, 3 + r, c]


@jitable
def inertia_to_parent(R, p, i, Ia, IA, par, T):
    """``IA[par] += X_i^T Ia X_i``, by blocks: with ``Ia = [[A, B], [B^T, C]]`` and ``A', B', C'``
    the blocks turned by ``R`` (``R A R^T``, ...), the moved inertia is
    ``[[A', B' - A' [p]x], [B'^T + [p]x A', C' + [p]x B' - B'^T [p]x - [p]x A' [p]x]]`` (``T``: (6, 6) scratch)."""
    # T = R Ia R^T blockwise (the same R on every 3 x 3 block; the lower-left block is B'^T)
    for bi, bj in ((0, 0), (0, 1), (1, 1)):
        for k in range(3):  # P = X R^T (kept in the lower-left block of T, free until the end)
            for c in range(3):
                T[3 + k, c] = (Ia[3 * bi + k, 3 * bj] * R[i, c, 0] + Ia[3 * bi + k, 3 * bj + 1] * R[i, c, 1]
                               + Ia[3 * bi + k, 3 * bj + 2] * R[i, c, 2])
        for r in range(3):
            for c in range(3):
                T[3 * bi + r, 3 * bj + c] = R[i, r, 0] * T[3, c] + R[i, r, 1] * T[4, c] + R[i, r, 2] * T[5, c]
    for r in range(3):  # (the (1, 1) block was written over the scratch last; the lower-left is B'^T)
        for c in range(3):
            T[3 + r, c] = T[c, 3 + r]
    px, py, pz = p[i, 0], p[i, 1], p[i, 2]
    # upper blocks: A' and B' - A' [p]x
    for r in range(3):
        a0, a1, a2 = T[r, 0], T[r, 1], T[r, 2]
        # row r of A' [p]x: (a1 pz - a2 py, a2 px - a0 pz, a0 py - a1 px)
        ap0 = a1 * pz - a2 * py
        ap1 = a2 * px - a0 * pz
        ap2 = a0 * py - a1 * px
        IA[par, r, 0] += T[r, 0]
        IA[par, r, 1] += T[r, 1]
        IA[par, r, 2] += T[r, 2]
        IA[par, r, 3] += T[r, 3] - ap0
        IA[par, r, 4] += T[r, 4] - ap1
        IA[par, r, 5] += T[r, 5] - ap2
    # lower blocks: L = B'^T + [p]x A' (3 x 3), then the lower-right block
    for r in range(3):
        for c in range(3):
            # ([p]x A')[r, c] = (p x A'[:, c])[r]
            if r == 0:
                pa = py * T[2, c] - pz * T[1, c]
            elif r == 1:
                pa = pz * T[0, c] - px * T[2, c]
            else:
                pa = px * T[1, c] - py * T[0, c]
            IA[par, 3 + r, c] += T[3 + r, c] + pa
    # lower right: C' + [p]x B' - [p]x A' [p]x here, and - B'^T [p]x = ([p]x B')^T below
    for c in range(3):
        b0, b1, b2 = T[0, 3 + c], T[1, 3 + c], T[2, 3 + c]  # column c of B'
        pb = (py * b2 - pz * b1, pz * b0 - px * b2, px * b1 - py * b0)  # column c of [p]x B'
        if c == 0:  # column c of [p]x, then of A' [p]x
            e0, e1, e2 = 0.0, pz, -py
        elif c == 1:
            e0, e1, e2 = -pz, 0.0, px
        else:
            e0, e1, e2 = py, -px, 0.0
        ac0 = T[0, 0] * e0 + T[0, 1] * e1 + T[0, 2] * e2
        ac1 = T[1, 0] * e0 + T[1, 1] * e1 + T[1, 2] * e2
        ac2 = T[2, 0] * e0 + T[2, 1] * e1 + T[2, 2] * e2
        # [p]x (A' [p]x)[:, c]
        pac = (py * ac2 - pz * ac1, pz * ac0 - px * ac2, px * ac1 - py * ac0)
        for r in range(3):
            IA[par, 3 + r, 3 + c] += T[3 + r, 3 + c] + pb[r] - pac[r]
    for r in range(3):  # - B'^T [p]x = ([p]x B')^T
        for c in range(3):
            b0, b1, b2 = T[0, 3 + r], T[1, 3 + r], T[2, 3 + r]
            if c == 0:
                v = py * b2 - pz * b1
            elif c == 1:
                v = pz * b0 - px * b2
            else:
                v = px * b1 - py * b0
            IA[par, 3 + r, 3 + c] += v


@jitable
def _world_subspace(ji, jf, i, oR, op, S):
    """``S[i]``: the motion subspace of one-axis joint ``i`` in the world frame (about the world's origin):
    ``(p x w, w)`` with ``w = R e`` for a revolute joint, ``(R e, 0)`` for a prismatic one."""
    e0, e1, e2 = jf[i, _AXIS], jf[i, _AXIS + 1], jf[i, _AXIS + 2]
    w0 = oR[i, 0, 0] * e0 + oR[i, 0, 1] * e1 + oR[i, 0, 2] * e2
    w1 = oR[i, 1, 0] * e0 + oR[i, 1, 1] * e1 + oR[i, 1, 2] * e2
    w2 = oR[i, 2, 0] * e0 + oR[i, 2, 1] * e1 + oR[i, 2, 2] * e2
    if ji[i, _TYPE] == _REV:
        px, py, pz = op[i, 0], op[i, 1], op[i, 2]
        S[i, 0], S[i, 1], S[i, 2] = py * w2 - pz * w1, pz * w0 - px * w2, px * w1 - py * w0
        S[i, 3], S[i, 4], S[i, 5] = w0, w1, w2
    else:
        S[i, 0], S[i, 1], S[i, 2] = w0, w1, w2
        S[i, 3] = S[i, 4] = S[i, 5] = 0.0


@jitable
def aba(ji, jf, q, v, tau, gravity, qdd, work):
    """``qdd = M(q)^-1 (tau - b(q, v) - g(q))``: the articulated-body algorithm (Featherstone 7.3) in the
    world frame (docs/models.md, "The algorithms": every spatial quantity about the world's origin, so
    that nothing is moved from a child to its parent), for free-flyer roots and one-axis joints, in the
    arrays ``work`` (:func:`aba_work`). A free flyer's rates are its body twist and its ``tau`` its body
    wrench, as Pinocchio's; it must be a root (no parent)."""
    nj = ji.shape[0]
    Rl, pl, oR, op, S, vel, c, acc, pA, IA, U, D, u, RJ, pJ, sc, T = work
    placements_into(ji, jf, q, Rl, pl, RJ, pJ)
    world_placements(ji, Rl, pl, oR, op)
    # pass 1 (root to leaves): velocities, velocity-product accelerations c = v x vJ, inertias, bias forces
    for i in range(nj):
        par = ji[i, _PARENT]
        iv = ji[i, _IV]
        if ji[i, _TYPE] == _FF:  # a root: v = X v_B (w = R w_B, v_O = R v_B + p x w); c = v x v = 0
            w0 = oR[i, 0, 0] * v[iv + 3] + oR[i, 0, 1] * v[iv + 4] + oR[i, 0, 2] * v[iv + 5]
            w1 = oR[i, 1, 0] * v[iv + 3] + oR[i, 1, 1] * v[iv + 4] + oR[i, 1, 2] * v[iv + 5]
            w2 = oR[i, 2, 0] * v[iv + 3] + oR[i, 2, 1] * v[iv + 4] + oR[i, 2, 2] * v[iv + 5]
            px, py, pz = op[i, 0], op[i, 1], op[i, 2]
            for r in range(3):
                vel[i, r] = oR[i, r, 0] * v[iv] + oR[i, r, 1] * v[iv + 1] + oR[i, r, 2] * v[iv + 2]
            vel[i, 0] += py * w2 - pz * w1
            vel[i, 1] += pz * w0 - px * w2
            vel[i, 2] += px * w1 - py * w0
            vel[i, 3], vel[i, 4], vel[i, 5] = w0, w1, w2
            for r in range(6):
                c[i, r] = 0.0
        else:
            _world_subspace(ji, jf, i, oR, op, S)
            x = v[iv]
            for r in range(6):
                sc[0, r] = S[i, r] * x  # the joint's own motion v_J
                vel[i, r] = (vel[par, r] if par >= 0 else 0.0) + sc[0, r]
            motion_cross(vel, i, sc, 0, c, i)
        body_inertia_world(jf, i, oR, op, IA, i)
        for r in range(6):
            s = 0.0
            for k in range(6):
                s += IA[i, r, k] * vel[i, k]
            sc[1, r] = s
        force_cross(vel, i, sc, 1, pA, i)
    # pass 2 (leaves to root): articulated inertias and bias forces, added to the parents'
    for i in range(nj - 1, -1, -1):
        iv = ji[i, _IV]
        par = ji[i, _PARENT]
        if ji[i, _TYPE] == _FF:  # a root: u = X^-T tau - pA (f_W = R f_B, n_O = R n_B + p x f_W); solved in pass 3
            px, py, pz = op[i, 0], op[i, 1], op[i, 2]
            for r in range(3):
                u[i, r] = oR[i, r, 0] * tau[iv] + oR[i, r, 1] * tau[iv + 1] + oR[i, r, 2] * tau[iv + 2]
                u[i, 3 + r] = oR[i, r, 0] * tau[iv + 3] + oR[i, r, 1] * tau[iv + 4] + oR[i, r, 2] * tau[iv + 5]
            u[i, 3] += py * u[i, 2] - pz * u[i, 1]
            u[i, 4] += pz * u[i, 0] - px * u[i, 2]
            u[i, 5] += px * u[i, 1] - py * u[i, 0]
            for r in range(6):
                u[i, r] -= pA[i, r]
            continue
        d = 0.0
        sp = 0.0
        for r in range(6):  # U = IA S, D = S^T U, u = tau - S^T pA
            s = 0.0
            for k in range(6):
                s += IA[i, r, k] * S[i, k]
            U[i, r] = s
            d += S[i, r] * s
            sp += S[i, r] * pA[i, r]
        D[i] = d
        u[i, 0] = tau[iv] - sp
        if par >= 0:  # IA_par += IA - U U^T / D, pA_par += pA + IA c - U (U^T c - u) / D
            inv_d = 1.0 / d
            uc = 0.0
            for k in range(6):
                uc += U[i, k] * c[i, k]
            w = (uc - u[i, 0]) * inv_d
            for r in range(6):
                ur = U[i, r] * inv_d
                s = pA[i, r] - U[i, r] * w
                for k in range(6):
                    s += IA[i, r, k] * c[i, k]
                    IA[par, r, k] += IA[i, r, k] - ur * U[i, k]
                pA[par, r] += s
    # pass 3 (root to leaves): accelerations, the world's -g at each root
    for i in range(nj):
        iv = ji[i, _IV]
        par = ji[i, _PARENT]
        if par < 0:
            for r in range(3):
                sc[3, r] = -gravity[i, r]
                sc[3, 3 + r] = 0.0
        else:
            for r in range(6):
                sc[3, r] = acc[par, r]
        if ji[i, _TYPE] == _FF:  # IA x = u - IA a_par (a Cholesky solve); qdd = X^-1 x, acc = a_par + x
            for r in range(6):
                s = u[i, r]
                for k in range(6):
                    s -= IA[i, r, k] * sc[3, k]
                sc[0, r] = s
            for j in range(6):
                s = IA[i, j, j]
                for k in range(j):
                    s -= T[j, k] * T[j, k]
                T[j, j] = math.sqrt(s)
                for r in range(j + 1, 6):
                    s = IA[i, r, j]
                    for k in range(j):
                        s -= T[r, k] * T[j, k]
                    T[r, j] = s / T[j, j]
            for r in range(6):
                s = sc[0, r]
                for k in range(r):
                    s -= T[r, k] * sc[1, k]
                sc[1, r] = s / T[r, r]
            for r in range(5, -1, -1):
                s = sc[1, r]
                for k in range(r + 1, 6):
                    s -= T[k, r] * sc[2, k]
                sc[2, r] = s / T[r, r]
            for r in range(6):
                acc[i, r] = sc[3, r] + sc[2, r]
            px, py, pz = op[i, 0], op[i, 1], op[i, 2]  # x at the body's origin: v_p = v_O - p x w
            x0 = sc[2, 0] - (py * sc[2, 5] - pz * sc[2, 4])
            x1 = sc[2, 1] - (pz * sc[2, 3] - px * sc[2, 5])
            x2 = sc[2, 2] - (px * sc[2, 4] - py * sc[2, 3])
            for r in range(3):
                qdd[iv + r] = oR[i, 0, r] * x0 + oR[i, 1, r] * x1 + oR[i, 2, r] * x2
                qdd[iv + 3 + r] = oR[i, 0, r] * sc[2, 3] + oR[i, 1, r] * sc[2, 4] + oR[i, 2, r] * sc[2, 5]
        else:
            s = u[i, 0]
            for r in range(6):
                acc[i, r] = sc[3, r] + c[i, r]
                s -= U[i, r] * acc[i, r]
            x = s / D[i]
            qdd[iv] = x
            for r in range(6):
                acc[i, r] += S[i, r] * x


@jitable
def frame_work(nj):
    """The arrays :func:`frame_kinematics_into` works in, for ``nj`` joints (allocate once, reuse every
    call): local and world placements, placement scratch, joint velocities, a joint subspace."""
    return (np.empty((nj, 3, 3)), np.empty((nj, 3)), np.empty((nj, 3, 3)), np.empty((nj, 3)), np.empty((3, 3)),
            np.empty(3), np.empty((nj, 6)), np.empty((6, 6)))


@unit
def frame_kinematics(ji, jf, fjoint, ff, q, v, frame, p_W, v_W, J):
    """The frame ``frame``: ``p_W`` its origin in the world, ``v_W`` that point's linear velocity
    (world axes) and ``J`` (6, nv) its Jacobian in Pinocchio's LOCAL_WORLD_ALIGNED convention
    (linear velocity of the frame origin and angular velocity, world axes)."""
    frame_kinematics_into(ji, jf, fjoint, ff, q, v, frame, p_W, v_W, J, frame_work(ji.shape[0]))


@unit(allocates=False)
def frame_kinematics_into(ji, jf, fjoint, ff, q, v, frame, p_W, v_W, J, work):
    """:func:`frame_kinematics` in the arrays ``work`` (:func:`frame_work`): it makes no array."""
    nj = ji.shape[0]
    Rl, pl, oR, op, RJ, pJ, vel, S = work
    placements_into(ji, jf, q, Rl, pl, RJ, pJ)
    world_placements(ji, Rl, pl, oR, op)
    jnt = fjoint[frame]
    pf0, pf1, pf2 = ff[frame, _FP], ff[frame, _FP + 1], ff[frame, _FP + 2]
    for r in range(J.shape[0]):
        for c in range(J.shape[1]):
            J[r, c] = 0.0
    if jnt < 0:
        p_W[0], p_W[1], p_W[2] = pf0, pf1, pf2
        for r in range(3):
            v_W[r] = 0.0
        return
    for r in range(3):
        p_W[r] = oR[jnt, r, 0] * pf0 + oR[jnt, r, 1] * pf1 + oR[jnt, r, 2] * pf2 + op[jnt, r]
    # the joint's velocity (local), then the frame point's: v + w x pf, turned to the world axes
    for i in range(nj):
        par = ji[i, _PARENT]
        if par >= 0:
            motion_to_child(Rl, pl, i, vel, par, vel, i)
        else:
            for r in range(6):
                vel[i, r] = 0.0
        _add_subspace(ji, jf, i, v, vel, i)
    w0, w1, w2 = vel[jnt, 3], vel[jnt, 4], vel[jnt, 5]
    lin0 = vel[jnt, 0] + w1 * pf2 - w2 * pf1
    lin1 = vel[jnt, 1] + w2 * pf0 - w0 * pf2
    lin2 = vel[jnt, 2] + w0 * pf1 - w1 * pf0
    for r in range(3):
        v_W[r] = oR[jnt, r, 0] * lin0 + oR[jnt, r, 1] * lin1 + oR[jnt, r, 2] * lin2
    # columns: for each joint on the path, its subspace in world axes, shifted to the frame point
    j = jnt
    while j >= 0:
        joint_subspace(ji, jf, j, S)
        iv = ji[j, _IV]
        for cc in range(ji[j, _NVJ]):
            sl0 = oR[j, 0, 0] * S[0, cc] + oR[j, 0, 1] * S[1, cc] + oR[j, 0, 2] * S[2, cc]
            sl1 = oR[j, 1, 0] * S[0, cc] + oR[j, 1, 1] * S[1, cc] + oR[j, 1, 2] * S[2, cc]
            sl2 = oR[j, 2, 0] * S[0, cc] + oR[j, 2, 1] * S[1, cc] + oR[j, 2, 2] * S[2, cc]
            w0 = oR[j, 0, 0] * S[3, cc] + oR[j, 0, 1] * S[4, cc] + oR[j, 0, 2] * S[5, cc]
            w1 = oR[j, 1, 0] * S[3, cc] + oR[j, 1, 1] * S[4, cc] + oR[j, 1, 2] * S[5, cc]
            w2 = oR[j, 2, 0] * S[3, cc] + oR[j, 2, 1] * S[4, cc] + oR[j, 2, 2] * S[5, cc]
            d0 = p_W[0] - op[j, 0]
            d1 = p_W[1] - op[j, 1]
            d2 = p_W[2] - op[j, 2]
            J[0, iv + cc] = sl0 + w1 * d2 - w2 * d1
            J[1, iv + cc] = sl1 + w2 * d0 - w0 * d2
            J[2, iv + cc] = sl2 + w0 * d1 - w1 * d0
            J[3, iv + cc] = w0
            J[4, iv + cc] = w1
            J[5, iv + cc] = w2
        j = ji[j, _PARENT]


@jitable
def _world_motion(R, p, m, out):
    """``out``: the motion ``m`` of a frame placed at ``(R, p)`` in the world, in world axes at the
    world origin: ``w = R w_m``, ``v = R v_m + p x w``."""
    w0 = R[0, 0] * m[3] + R[0, 1] * m[4] + R[0, 2] * m[5]
    w1 = R[1, 0] * m[3] + R[1, 1] * m[4] + R[1, 2] * m[5]
    w2 = R[2, 0] * m[3] + R[2, 1] * m[4] + R[2, 2] * m[5]
    out[0] = R[0, 0] * m[0] + R[0, 1] * m[1] + R[0, 2] * m[2] + p[1] * w2 - p[2] * w1
    out[1] = R[1, 0] * m[0] + R[1, 1] * m[1] + R[1, 2] * m[2] + p[2] * w0 - p[0] * w2
    out[2] = R[2, 0] * m[0] + R[2, 1] * m[1] + R[2, 2] * m[2] + p[0] * w1 - p[1] * w0
    out[3] = w0
    out[4] = w1
    out[5] = w2


@jitable
def coriolis_matrix(ji, jf, q, v, C):
    """``C`` (nv, nv): the Christoffel-consistent Coriolis matrix, ``C v = b(q, v)`` and
    ``dM/dt = C + C^T``. In world coordinates (Echeandia and Wensing, 2021, eq. 21):
    ``C = sum_i J_i^T (I_i dJ_i/dt + B_i J_i)`` with ``B_i = 1/2 (v_i x* I_i - I_i v_i x + (I_i v_i) xbar)``,
    where ``(f xbar) m = m x* f``; the columns of ``J_i`` are the subspaces of joint ``i``'s
    ancestors in world coordinates and those of ``dJ_i/dt`` are ``v_j x S_j`` (docs/models.md).
    (:func:`joint_space_terms`, its ``M`` and ``g`` left aside.)"""
    nv = C.shape[0]
    joint_space_terms(ji, jf, q, v, np.zeros(3), np.empty((nv, nv)), C, np.empty(nv))


@jitable
def joint_space_work(nj, nv):
    """The arrays :func:`joint_space_terms_into` works in, for ``nj`` joints and ``nv`` velocities
    (allocate once, reuse every call): the local and world placements, the world-frame subspaces, their
    rates, the body velocities and inertias, and scratch."""
    return (np.empty((nj, 3, 3)), np.empty((nj, 3)), np.empty((nj, 3, 3)), np.empty((nj, 3)), np.empty((3, 3)),
            np.empty(3), np.empty((nv, 6)), np.empty((nv, 6)), np.empty((nj, 6)), np.empty((nj, 6, 6)),
            np.empty((6, 6)), np.empty(6), np.empty(6), np.empty((6, nv)), np.empty(6), np.empty((5, 6)),
            np.empty((6, nv)), np.empty(nv, dtype=np.bool_))


@unit
def joint_space_terms(ji, jf, q, v, g_W, M, C, g):
    """The joint-space inertia ``M``, the Coriolis matrix ``C`` (:func:`coriolis_matrix`) and the
    gravity torques ``g`` of a tree in a uniform gravity ``g_W`` (3,), in one pass over the world-frame
    Jacobians: ``M = sum_i J_i^T I_i J_i``, ``g = sum_i J_i^T I_i [-g_W; 0]`` (the force that holds
    body ``i`` against gravity; docs/models.md). What an arm controller needs at each step, at about
    the cost of ``C`` alone (the tests hold ``M`` to CRBA and ``g`` to RNEA)."""
    joint_space_terms_into(ji, jf, q, v, g_W, M, C, g, joint_space_work(ji.shape[0], C.shape[0]))


@unit(allocates=False)
def joint_space_terms_into(ji, jf, q, v, g_W, M, C, g, work):
    """:func:`joint_space_terms` in the arrays ``work`` (:func:`joint_space_work`): it makes no array."""
    nj = ji.shape[0]
    nv = C.shape[0]
    Rl, pl, oR, op, RJ, pJ, SWt, dSWt, vW, IW, S, col, ag, IJ, fg, sc, Mi, anc = work
    placements_into(ji, jf, q, Rl, pl, RJ, pJ)
    world_placements(ji, Rl, pl, oR, op)
    # world-frame subspaces S^W (a row per column of J), their rates dS^W = v_j x S^W, body velocities v^W,
    # inertias I^W
    SWt[:, :] = 0.0
    dSWt[:, :] = 0.0
    vW[:, :] = 0.0
    for i in range(nj):
        joint_subspace(ji, jf, i, S)
        iv = ji[i, _IV]
        par = ji[i, _PARENT]
        for r in range(6):
            vW[i, r] = vW[par, r] if par >= 0 else 0.0
        for cc in range(ji[i, _NVJ]):
            _world_motion(oR[i], op[i], S[:, cc], col)
            for r in range(6):
                SWt[iv + cc, r] = col[r]
                vW[i, r] += col[r] * v[iv + cc]
        for cc in range(ji[i, _NVJ]):
            motion_cross(vW, i, SWt, iv + cc, dSWt, iv + cc)
        body_inertia_world(jf, i, oR, op, IW, i)
    C[:, :] = 0.0
    M[:, :] = 0.0
    for r in range(nv):
        g[r] = 0.0
    for r in range(3):  # the acceleration that holds a body against gravity: [-g_W; 0]
        ag[r] = -g_W[r]
        ag[3 + r] = 0.0
    IJ[:, :] = 0.0
    sc[:, :] = 0.0  # rows: I u, u x* (I v), v x* (I u), v x u, I v
    Mi[:, :] = 0.0
    for i in range(nj):
        _mat6_vec(IW[i], vW[i], sc[4])  # I v
        anc[:] = False
        j = i
        while j >= 0:
            for cc in range(ji[j, _NVJ]):
                anc[ji[j, _IV] + cc] = True
            j = ji[j, _PARENT]
        for c in range(nv):  # on the ancestor columns u = J e_c: I J and M_i = I dJ + B J, with B u (no B formed)
            if anc[c]:
                for r in range(6):
                    s = 0.0
                    s2 = 0.0
                    for m in range(6):
                        s += IW[i, r, m] * dSWt[c, m]
                        s2 += IW[i, r, m] * SWt[c, m]
                    Mi[r, c] = s
                    IJ[r, c] = s2
                    sc[0, r] = s2
                # B u = 1/2 (v x* (I u) - I (v x u) + u x* (I v))
                force_cross(vW, i, sc, 0, sc, 2)
                motion_cross(vW, i, SWt, c, sc, 3)
                force_cross(SWt, c, sc, 4, sc, 1)
                for r in range(6):
                    s = 0.0
                    for m in range(6):
                        s += IW[i, r, m] * sc[3, m]
                    Mi[r, c] += 0.5 * (sc[2, r] - s + sc[1, r])
        _mat6_vec(IW[i], ag, fg)
        for r in range(nv):
            if anc[r]:
                s = 0.0
                for m in range(6):
                    s += SWt[r, m] * fg[m]
                g[r] += s
                for c in range(nv):
                    if anc[c]:
                        s = 0.0
                        s2 = 0.0
                        for m in range(6):
                            s += SWt[r, m] * Mi[m, c]
                            s2 += SWt[r, m] * IJ[m, c]
                        C[r, c] += s
                        M[r, c] += s2


# -- kernels for Python callers (the tests; the plants call aba from their own kernels) ---------------
@kernel("Imvvvmb")
def ABA(ji, jf, q, v, tau, gravity, qdd):
    """:func:`aba` into ``qdd``."""
    aba(ji, jf, q, v, tau, gravity, qdd, aba_work(ji.shape[0]))


@kernel("Imvvvmb")
def RNEA(ji, jf, q, v, a, gravity, tau):
    """:func:`rnea` into ``tau``."""
    rnea(ji, jf, q, v, a, gravity, tau)


@kernel("Imvw")
def CRBA(ji, jf, q, M):
    """:func:`crba` into ``M``."""
    crba(ji, jf, q, M)


@kernel("Imvvw")
def CORIOLIS(ji, jf, q, v, C):
    """:func:`coriolis_matrix` into ``C``."""
    coriolis_matrix(ji, jf, q, v, C)


@kernel("Imvvvwww")
def JOINT_SPACE_TERMS(ji, jf, q, v, g_W, M, C, g):
    """:func:`joint_space_terms` into ``M``, ``C``, ``g`` (``g`` as a (1, nv) array)."""
    joint_space_terms(ji, jf, q, v, g_W, M, C, g[0])


@kernel("Imimvvnbbw")
def FRAME(ji, jf, fjoint, ff, q, v, frame, p_W, v_W, J):
    """:func:`frame_kinematics` of frame ``frame`` (its Pinocchio id) into ``p_W``, ``v_W``, ``J``."""
    frame_kinematics(ji, jf, fjoint, ff, q, v, frame, p_W, v_W, J)
