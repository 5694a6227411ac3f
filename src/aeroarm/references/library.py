"""Reference trajectories: hold, the helix of Table D, and a quintic rest-to-rest move.

Each returns a :class:`~aeroarm.references.base.Reference` with position derivatives to snap and
joint derivatives to the second. Joint references are either held at ``q0`` or, for the helix
scenario, ``q0 + A sin(2 pi t / T_q)`` (Table D ``helix.arm``).

Written once for both engines: a trajectory packs itself (:meth:`Hold.packed` and the others) into a
kind code and a float array (its part, then its joints' part, each declared by a :class:`Layout`),
and :func:`reference_into` writes the reference at ``t`` as the flat record :data:`REF_OUT`. The
classes build their :class:`Reference` from that record (through the compiled :data:`REFERENCE` when
the kernels are on, the Python function otherwise); a compiled whole-loop kernel calls
:func:`reference_into` itself.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import jitable, kernel
from ..layout import Layout
from .base import Reference

#: The reference at one instant, flat: the fields of :class:`Reference`, in its order (``n`` joints).
REF_OUT = Layout(name="reference", p=3, v=3, a=3, j=3, s=3, psi=(), psi_d=(), psi_dd=(), rpy=3, rpy_d=3, rpy_dd=3,
                 q="n", qd="n", qdd="n")

#: Kind codes of :func:`reference_into` (the trajectory) and of the joints' part of its parameters.
REF_HOLD, REF_HELIX, REF_QUINTIC = 0, 1, 2
JOINT_HOLD, JOINT_SINE = 0, 1

#: The trajectory parts of the packed parameters; each begins with the attitude target ``rpy``
#: (roll, pitch [rad], then the heading ``psi`` [rad]). Helix: ``w = 2 pi / period`` [rad/s] and its
#: powers as Python computes them (``w**k``: C's ``pow``, which a kernel's ``w * w * w`` is not).
HOLD_PARAMS = Layout(name="ref_hold", rpy=3, p=3)
HELIX_PARAMS = Layout(name="ref_helix", rpy=3, origin=3, vx=(), r=(), w=(), w2=(), w3=(), w4=())
QUINTIC_PARAMS = Layout(name="ref_quintic", rpy=3, p0=3, d=3, T=(), t0=())
#: The joints' part, after the trajectory's: its kind code, then per joint (``n``) ``q0`` [rad] and,
#: for the sine, the amplitude ``A`` [rad] and ``w = 2 pi / T_q`` [rad/s].
JOINT_HOLD_PARAMS = Layout(name="joint_hold", kind="int", q0="n")
JOINT_SINE_PARAMS = Layout(name="joint_sine", kind="int", q0="n", A="n", w="n")


def _affine(layout: Layout, key: str) -> tuple[int, int]:
    """``(c, a)`` with ``layout.offset(key, n) == c + a n`` (the field lies after ``n``-sized ones)."""
    c = layout.offset(key, 0)
    a = layout.offset(key, 1) - c
    assert all(layout.offset(key, n) == c + a * n for n in range(8)), (layout.name, key)
    return c, a


# Offsets, from the declarations above (module constants: a kernel compiles them in).
_P, _V, _A, _J, _S = (REF_OUT.offset(k) for k in ("p", "v", "a", "j", "s"))
_PSI, _PSI_D, _PSI_DD, _RPY, _RPY_D, _RPY_DD = (REF_OUT.offset(k) for k in ("psi", "psi_d", "psi_dd", "rpy", "rpy_d",
                                                                               "rpy_dd"))
_OQ, _OQD, _OQDD = (_affine(REF_OUT, k) for k in ("q", "qd", "qdd"))
_JKIND = JOINT_HOLD_PARAMS.offset("kind")
_JH_SIZE = (JOINT_HOLD_PARAMS.size(0), JOINT_HOLD_PARAMS.size(1) - JOINT_HOLD_PARAMS.size(0))  # c + a n
_JS_SIZE = (JOINT_SINE_PARAMS.size(0), JOINT_SINE_PARAMS.size(1) - JOINT_SINE_PARAMS.size(0))
_JH_Q0 = _affine(JOINT_HOLD_PARAMS, "q0")
_JS_Q0, _JS_A, _JS_W = (_affine(JOINT_SINE_PARAMS, k) for k in ("q0", "A", "w"))
assert HOLD_PARAMS.rpy == HELIX_PARAMS.rpy == QUINTIC_PARAMS.rpy == 0 and JOINT_SINE_PARAMS.offset("kind") == _JKIND
assert all(REF_OUT.offset(k, 0) == REF_OUT.offset(k, 5) for k in ("p", "rpy_dd"))  # the sized fields come first
assert _OQD == (_OQ[0], _OQ[1] + 1) and _OQDD == (_OQ[0], _OQ[1] + 2)  # q, qd, qdd one after the other (joints_into)
_HO_P = HOLD_PARAMS.p
_HX_O, _HX_VX, _HX_R, _HX_W, _HX_W2, _HX_W3, _HX_W4 = (HELIX_PARAMS.offset(k) for k in ("origin", "vx", "r", "w", "w2",
                                                                                     "w3", "w4"))
_QU_P0, _QU_D, _QU_T, _QU_T0 = (QUINTIC_PARAMS.offset(k) for k in ("p0", "d", "T", "t0"))
_OUT_SIZE = (REF_OUT.size(0), REF_OUT.size(1) - REF_OUT.size(0))
_HOLD_SIZE, _HELIX_SIZE, _QUINTIC_SIZE = HOLD_PARAMS.size(), HELIX_PARAMS.size(), QUINTIC_PARAMS.size()
#: The Layouts of the parts of the packed parameters, by kind code.
JOINT_PARAMS = {JOINT_HOLD: JOINT_HOLD_PARAMS, JOINT_SINE: JOINT_SINE_PARAMS}
TRAJECTORY_PARAMS = {REF_HOLD: HOLD_PARAMS, REF_HELIX: HELIX_PARAMS, REF_QUINTIC: QUINTIC_PARAMS}


# -- the packed path: one source for both engines -------------------------------------------------------
@jitable
def _put(out, i, x, y, z):
    out[i] = x
    out[i + 1] = y
    out[i + 2] = z


@jitable
def joints_into(params, j, n, t, out, o):
    """The joint references at ``t`` from the joints' part of ``params`` (starting at ``j``, the last
    part): ``q``, ``qd``, ``qdd`` (each ``n``) into ``out`` from ``o`` on, one after the other. A joints'
    part whose size does not fit its kind and ``n`` is refused (ValueError), not read past its end."""
    kind = int(params[j + _JKIND])
    if kind == JOINT_HOLD:
        if params.shape[0] != j + _JH_SIZE[0] + _JH_SIZE[1] * n:
            raise ValueError("joints_into: the packed parameters do not fit a joint hold of n joints")
        q0 = j + _JH_Q0[0] + _JH_Q0[1] * n
        for i in range(n):
            out[o + i] = params[q0 + i]
            out[o + n + i] = 0.0
            out[o + 2 * n + i] = 0.0
    elif kind == JOINT_SINE:  # q = q0 + A sin(w t), qd = A w cos(w t), qdd = -A w^2 sin(w t) (Table D helix.arm)
        if params.shape[0] != j + _JS_SIZE[0] + _JS_SIZE[1] * n:
            raise ValueError("joints_into: the packed parameters do not fit a joint sine of n joints")
        q0 = j + _JS_Q0[0] + _JS_Q0[1] * n
        ka = j + _JS_A[0] + _JS_A[1] * n
        kw = j + _JS_W[0] + _JS_W[1] * n
        for i in range(n):
            A, w = params[ka + i], params[kw + i]
            wt = w * t
            s, c = math.sin(wt), math.cos(wt)
            out[o + i] = params[q0 + i] + A * s
            out[o + n + i] = A * w * c
            out[o + 2 * n + i] = -A * (w * w) * s
    else:
        raise ValueError("joints_into: unknown joint reference kind")


@jitable
def _hold_into(params, out):
    _put(out, _P, params[_HO_P], params[_HO_P + 1], params[_HO_P + 2])
    for k in range(3):
        out[_V + k] = 0.0
        out[_A + k] = 0.0
        out[_J + k] = 0.0
        out[_S + k] = 0.0


@jitable
def _helix_pvajs_into(params, t, out):
    """``x = v t, y = r sin(w t), z = r (1 - cos(w t))`` about ``origin`` and its derivatives to snap."""
    o = _HX_O
    vx, r, w = params[_HX_VX], params[_HX_R], params[_HX_W]
    w2, w3, w4 = params[_HX_W2], params[_HX_W3], params[_HX_W4]
    s, c = math.sin(w * t), math.cos(w * t)
    _put(out, _P, params[o] + vx * t, params[o + 1] + r * s, params[o + 2] + r * (1.0 - c))
    _put(out, _V, vx, r * w * c, r * w * s)
    _put(out, _A, 0.0, -r * w2 * s, r * w2 * c)
    _put(out, _J, 0.0, -r * w3 * c, -r * w3 * s)
    _put(out, _S, 0.0, r * w4 * s, -r * w4 * c)


@jitable
def _quintic_into(params, t, out):
    """Rest-to-rest ``p0 -> p0 + d`` over ``[t0, t0 + T]``, ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5``,
    then held. Powers as ``math.pow`` (C's ``pow``, as Python's ``**`` on floats, in both engines)."""
    T, t0 = params[_QU_T], params[_QU_T0]
    tau = min(max((t - t0) / T, 0.0), 1.0)
    inside = 0.0 < (t - t0) < T
    pw = math.pow
    s = 10 * pw(tau, 3.0) - 15 * pw(tau, 4.0) + 6 * pw(tau, 5.0)
    ds = (30 * pw(tau, 2.0) - 60 * pw(tau, 3.0) + 30 * pw(tau, 4.0)) / T if inside else 0.0
    dds = (60 * tau - 180 * pw(tau, 2.0) + 120 * pw(tau, 3.0)) / pw(T, 2.0) if inside else 0.0
    ddds = (60 - 360 * tau + 360 * pw(tau, 2.0)) / pw(T, 3.0) if inside else 0.0
    dddds = (-360 + 720 * tau) / pw(T, 4.0) if inside else 0.0
    for k in range(3):
        dk = params[_QU_D + k]
        out[_P + k] = params[_QU_P0 + k] + s * dk
        out[_V + k] = ds * dk
        out[_A + k] = dds * dk
        out[_J + k] = ddds * dk
        out[_S + k] = dddds * dk


@jitable
def reference_into(kind, params, n, t, out):
    """The reference at ``t`` [s] of the trajectory packed as ``(kind, params)`` (its ``packed()``),
    ``n`` joints, written into ``out`` (float64, ``REF_OUT.size(n)``) as the record :data:`REF_OUT`.
    An unknown kind, or parameters or ``out`` whose size does not fit, raise ValueError."""
    if out.shape[0] != _OUT_SIZE[0] + _OUT_SIZE[1] * n:
        raise ValueError("reference_into: out is not the size of a reference record of n joints")
    if kind == REF_HOLD:
        _hold_into(params, out)
        j = _HOLD_SIZE
    elif kind == REF_HELIX:
        _helix_pvajs_into(params, t, out)
        j = _HELIX_SIZE
    elif kind == REF_QUINTIC:
        _quintic_into(params, t, out)
        j = _QUINTIC_SIZE
    else:
        raise ValueError("reference_into: unknown reference kind")
    out[_PSI] = params[2]  # rpy[2], the heading (every trajectory part begins with rpy)
    out[_PSI_D] = 0.0
    out[_PSI_DD] = 0.0
    _put(out, _RPY, params[0], params[1], params[2])
    _put(out, _RPY_D, 0.0, 0.0, 0.0)
    _put(out, _RPY_DD, 0.0, 0.0, 0.0)
    joints_into(params, j, n, t, out, _OQ[0] + _OQ[1] * n)


@kernel("nvnfb")
def REFERENCE(kind, params, n, t, out):
    """:func:`reference_into` as a kernel (the classes' compiled path, and the tests')."""
    reference_into(kind, params, n, t, out)


_VECTORS = ("p", "v", "a", "j", "s", "rpy", "rpy_d", "rpy_dd", "q", "qd", "qdd")
_SLICES: dict[int, tuple[slice, ...]] = {}  # n -> the slices of _VECTORS


def unpack_reference(out: np.ndarray, n: int) -> Reference:
    """The :class:`Reference` of a :data:`REF_OUT` record (its vectors are views of ``out``)."""
    sl = _SLICES.get(n)
    if sl is None:
        sl = _SLICES[n] = tuple(REF_OUT.slice(k, n) for k in _VECTORS)
    p, v, a, j, s, rpy, rpy_d, rpy_dd, q, qd, qdd = (out[x] for x in sl)
    return Reference(p, v, a, j, s, float(out[_PSI]), float(out[_PSI_D]), float(out[_PSI_DD]), rpy, rpy_d, rpy_dd,
                     q, qd, qdd)


# -- the classes ------------------------------------------------------------------------------------------
class JointSine:
    """``q_d = q0 + A sin(2 pi t / T)`` per joint (Table D ``helix.arm``); A and T per joint."""

    kind = JOINT_SINE

    def __init__(self, q0, amplitude, period):
        self.q0 = np.asarray(q0, dtype=float)
        self.A = np.broadcast_to(np.asarray(amplitude, dtype=float), self.q0.shape).copy()
        self.w = 2.0 * math.pi / np.broadcast_to(np.asarray(period, dtype=float), self.q0.shape)

    def packed(self) -> np.ndarray:
        """The joints' part of a trajectory's packed parameters (:data:`JOINT_SINE_PARAMS`)."""
        return JOINT_SINE_PARAMS.pack((JOINT_SINE, self.q0, self.A, self.w), self.q0.size)

    def __call__(self, t):
        return _joints_at(self, t)


class JointHold:
    """``q_d = q0`` (rates zero)."""

    kind = JOINT_HOLD

    def __init__(self, q0):
        self.q0 = np.asarray(q0, dtype=float)

    def packed(self) -> np.ndarray:
        """The joints' part of a trajectory's packed parameters (:data:`JOINT_HOLD_PARAMS`)."""
        return JOINT_HOLD_PARAMS.pack((JOINT_HOLD, self.q0), self.q0.size)

    def __call__(self, t):
        return _joints_at(self, t)


def _joints_at(joints, t):
    """``(q, qd, qdd)`` of a joints' reference at ``t``, from :func:`joints_into` (Python)."""
    n = joints.q0.size
    out = np.empty(3 * n)
    joints_into(joints.packed(), 0, n, float(t), out, 0)
    return out[:n], out[n:2 * n], out[2 * n:]


class _Base:
    kind: int

    def __init__(self, joints, psi: float = 0.0, rpy: tuple[float, float] = (0.0, 0.0)):
        if not isinstance(joints, (JointHold, JointSine)):
            raise TypeError(f"joints: expected JointHold or JointSine, got {type(joints).__name__}")
        self.joints = joints
        self.psi = float(psi)
        self.roll_pitch = (float(rpy[0]), float(rpy[1]))
        self._fn = None

    def _rpy(self) -> np.ndarray:
        return np.array([self.roll_pitch[0], self.roll_pitch[1], self.psi])

    def _part(self) -> np.ndarray:
        raise NotImplementedError

    def packed(self) -> tuple[int, np.ndarray]:
        """``(kind, params)`` for :func:`reference_into`: the trajectory's part (its kind's Layout),
        then the joints' part (the joints' kind and values)."""
        return self.kind, np.concatenate([self._part(), self.joints.packed()])

    @property
    def n(self) -> int:
        """The number of joints."""
        return self.joints.q0.size

    def __call__(self, t: float) -> Reference:
        if self._fn is None:  # first call: pack once (a trajectory is fixed once made) and pick the path
            self._kind, self._params = self.packed()
            self._params.setflags(write=False)
            self._size = REF_OUT.size(self.n)
            self._fn = REFERENCE.get()  # compiled when the kernels are on, else reference_into itself
        out = np.empty(self._size)
        self._fn(self._kind, self._params, self.n, float(t), out)
        return unpack_reference(out, self.n)


class Hold(_Base):
    """Hold a position and heading."""

    kind = REF_HOLD

    def __init__(self, position, joints, psi: float = 0.0, rpy=(0.0, 0.0)):
        super().__init__(joints, psi, rpy)
        self.p = np.asarray(position, dtype=float)

    def _part(self) -> np.ndarray:
        return HOLD_PARAMS.pack((self._rpy(), self.p))


class Helix(_Base):
    """``x = v t, y = r sin(w t), z = r (1 - cos(w t))`` about ``origin`` (Table D ``helix``)."""

    kind = REF_HELIX

    def __init__(self, joints, *, speed=0.4, radius=1.5, period=10.0, origin=(0.0, 0.0, 0.0), psi=0.0):
        super().__init__(joints, psi)
        self.vx, self.r, self.w = float(speed), float(radius), 2.0 * math.pi / float(period)
        self.origin = np.asarray(origin, dtype=float)

    def _part(self) -> np.ndarray:
        w = self.w
        return HELIX_PARAMS.pack((self._rpy(), self.origin, self.vx, self.r, w, w**2, w**3, w**4))


class Quintic(_Base):
    """Rest-to-rest quintic ``p0 -> p1`` over ``[t0, t0 + T]``, then hold (Table D ``hover``)."""

    kind = REF_QUINTIC

    def __init__(self, joints, *, start, end, duration, t0=0.0, psi=0.0, rpy=(0.0, 0.0)):
        super().__init__(joints, psi, rpy)
        self.p0 = np.asarray(start, dtype=float)
        self.d = np.asarray(end, dtype=float) - self.p0
        self.T = float(duration)
        self.t0 = float(t0)

    def _part(self) -> np.ndarray:
        return QUINTIC_PARAMS.pack((self._rpy(), self.p0, self.d, self.T, self.t0))
