"""Reference trajectories: hold, the helix of Table D, and a quintic rest-to-rest move.

Each returns a :class:`~aeroarm.references.base.Reference` with position derivatives to snap and
joint derivatives to the second. Joint references are either held at ``q0`` or, for the helix
scenario, ``q0 + A sin(2 pi t / T_q)`` (Table D ``helix.arm``).
"""

from __future__ import annotations

import math

import numpy as np

from .. import _jit
from .._jit import kernel
from .base import Reference

_Z3 = np.zeros(3)
_Z3.setflags(write=False)


class JointSine:
    """``q_d = q0 + A sin(2 pi t / T)`` per joint (Table D ``helix.arm``); A and T per joint."""

    def __init__(self, q0, amplitude, period):
        self.q0 = np.asarray(q0, dtype=float)
        self.A = np.broadcast_to(np.asarray(amplitude, dtype=float), self.q0.shape).copy()
        self.w = 2.0 * math.pi / np.broadcast_to(np.asarray(period, dtype=float), self.q0.shape)
        self._Aw, self._mAw2 = self.A * self.w, -self.A * self.w**2  # (per call: ~40 % fewer NumPy calls)

    def __call__(self, t):
        if _jit.ENABLED:  # the same products in a kernel (NumPy's sin and cos are C's, as math's)
            n = self.q0.shape[0]
            out = np.empty(3 * n)
            _JOINT_SINE.get()(self.q0, self.A, self.w, self._Aw, self._mAw2, t, out)
            return out[:n], out[n:2 * n], out[2 * n:]
        wt = self.w * t
        s, c = np.sin(wt), np.cos(wt)
        return self.q0 + self.A * s, self._Aw * c, self._mAw2 * s


@kernel("vvvvvfb")
def _JOINT_SINE(q0, A, w, Aw, mAw2, t, out):
    """:meth:`JointSine.__call__` into ``out`` = ``[q, qd, qdd]``."""
    n = q0.shape[0]
    for i in range(n):
        wt = w[i] * t
        s, c = math.sin(wt), math.cos(wt)
        out[i] = q0[i] + A[i] * s
        out[n + i] = Aw[i] * c
        out[2 * n + i] = mAw2[i] * s


class JointHold:
    def __init__(self, q0):
        self.q0 = np.asarray(q0, dtype=float)
        self._z = np.zeros_like(self.q0)

    def __call__(self, t):
        return self.q0, self._z, self._z


class _Base:
    def __init__(self, joints, psi: float = 0.0, rpy: tuple[float, float] = (0.0, 0.0)):
        self.joints = joints
        self.psi = float(psi)
        self.roll_pitch = (float(rpy[0]), float(rpy[1]))
        # Constant attitude targets, shared by every Reference (read-only: a consumer cannot alter them).
        self._rpy = np.array([self.roll_pitch[0], self.roll_pitch[1], self.psi])
        self._rpy.setflags(write=False)

    def _ref(self, t, p, v, a, j, s) -> Reference:
        q, qd, qdd = self.joints(t)
        return Reference(p, v, a, j, s, self.psi, 0.0, 0.0, self._rpy, _Z3, _Z3, q, qd, qdd)


class Hold(_Base):
    """Hold a position and heading."""

    def __init__(self, position, joints, psi: float = 0.0, rpy=(0.0, 0.0)):
        super().__init__(joints, psi, rpy)
        self.p = np.asarray(position, dtype=float)

    def __call__(self, t: float) -> Reference:
        return self._ref(t, self.p, _Z3, _Z3, _Z3, _Z3)


class Helix(_Base):
    """``x = v t, y = r sin(w t), z = r (1 - cos(w t))`` about ``origin`` (Table D ``helix``)."""

    def __init__(self, joints, *, speed=0.4, radius=1.5, period=10.0, origin=(0.0, 0.0, 0.0), psi=0.0):
        super().__init__(joints, psi)
        self.vx, self.r, self.w = float(speed), float(radius), 2.0 * math.pi / float(period)
        self.origin = np.asarray(origin, dtype=float)
        w = self.w
        self._w234 = np.array([w**2, w**3, w**4])  # Python's powers, for the kernel

    def __call__(self, t: float) -> Reference:
        if _jit.ENABLED:
            out = np.empty((5, 3))
            _HELIX.get()(self.origin, self.vx, self.r, self.w, self._w234, t, out)
            return self._ref(t, out[0], out[1], out[2], out[3], out[4])
        r, w = self.r, self.w
        s, c = math.sin(w * t), math.cos(w * t)
        p = self.origin + np.array([self.vx * t, r * s, r * (1.0 - c)])
        v = np.array([self.vx, r * w * c, r * w * s])
        a = np.array([0.0, -r * w**2 * s, r * w**2 * c])
        j = np.array([0.0, -r * w**3 * c, -r * w**3 * s])
        sn = np.array([0.0, r * w**4 * s, -r * w**4 * c])
        return self._ref(t, p, v, a, j, sn)


@kernel("vfffvfw")
def _HELIX(origin, vx, r, w, w234, t, out):
    """:meth:`Helix.__call__`'s ``p, v, a, j, s`` as the rows of ``out`` (5, 3), the same products."""
    w2, w3, w4 = w234[0], w234[1], w234[2]
    s, c = math.sin(w * t), math.cos(w * t)
    out[0, 0] = origin[0] + vx * t
    out[0, 1] = origin[1] + r * s
    out[0, 2] = origin[2] + r * (1.0 - c)
    out[1, 0] = vx
    out[1, 1] = r * w * c
    out[1, 2] = r * w * s
    out[2, 0] = 0.0
    out[2, 1] = -r * w2 * s
    out[2, 2] = r * w2 * c
    out[3, 0] = 0.0
    out[3, 1] = -r * w3 * c
    out[3, 2] = -r * w3 * s
    out[4, 0] = 0.0
    out[4, 1] = r * w4 * s
    out[4, 2] = -r * w4 * c


class Quintic(_Base):
    """Rest-to-rest quintic ``p0 -> p1`` over ``[t0, t0 + T]``, then hold (Table D ``hover``)."""

    def __init__(self, joints, *, start, end, duration, t0=0.0, psi=0.0, rpy=(0.0, 0.0)):
        super().__init__(joints, psi, rpy)
        self.p0 = np.asarray(start, dtype=float)
        self.d = np.asarray(end, dtype=float) - self.p0
        self.T = float(duration)
        self.t0 = float(t0)

    def __call__(self, t: float) -> Reference:
        T = self.T
        tau = min(max((t - self.t0) / T, 0.0), 1.0)
        inside = 0.0 < (t - self.t0) < T
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T if inside else 0.0
        dds = (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2 if inside else 0.0
        ddds = (60 - 360 * tau + 360 * tau**2) / T**3 if inside else 0.0
        dddds = (-360 + 720 * tau) / T**4 if inside else 0.0
        d = self.d
        return self._ref(t, self.p0 + s * d, ds * d, dds * d, ddds * d, dddds * d)
