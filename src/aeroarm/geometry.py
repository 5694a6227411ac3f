"""Rotations: hat/vee, SO(3) exp/log, ZYX Euler angles, quaternions (spec Part 1 A).

Quaternions are ``(x, y, z, w)`` (Pinocchio and SciPy order) unless a name says ``wxyz``.
"""

from __future__ import annotations

import math

import numpy as np

from . import _jit
from ._jit import jitable

E3 = np.array([0.0, 0.0, 1.0])


def as_floats(x):
    """An array as (nested) lists of floats, anything else as it is: the per-step code computes on
    floats, and takes arrays, tuples or lists alike."""
    return x.tolist() if type(x) is np.ndarray else x


if _jit.ENABLED:
    # In a compiled kernel the laws see tuples and arrays: as_floats is the identity on a tuple and turns
    # an array (3,) or (3, 3) into a 3-tuple or three rows (the laws only ever ask it for those shapes).
    @_jit.overload(as_floats)
    def _as_floats_compiled(x):
        if isinstance(x, _jit.types.Array) and x.ndim == 1:
            return lambda x: (x[0], x[1], x[2])
        if isinstance(x, _jit.types.Array) and x.ndim == 2:
            return lambda x: ((x[0, 0], x[0, 1], x[0, 2]), (x[1, 0], x[1, 1], x[1, 2]), (x[2, 0], x[2, 1], x[2, 2]))
        return lambda x: x


def hat(a: np.ndarray) -> np.ndarray:
    """Skew matrix of a 3-vector: ``hat(a) @ b == a x b`` (P14)."""
    a0, a1, a2 = as_floats(a)
    return np.array([[0.0, -a2, a1], [a2, 0.0, -a0], [-a1, a0, 0.0]])


def vee(S: np.ndarray) -> np.ndarray:
    """Inverse of :func:`hat` (takes the skew part of ``S``)."""
    (_, s01, s02), (s10, _, s12), (s20, s21, _) = S.tolist()
    return np.array([0.5 * (s21 - s12), 0.5 * (s02 - s20), 0.5 * (s10 - s01)])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (several times faster than ``np.cross`` on 3-vectors)."""
    a0, a1, a2 = as_floats(a)
    b0, b1, b2 = as_floats(b)
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def so3_exp(w: np.ndarray) -> np.ndarray:
    """Rodrigues' formula: ``exp(hat(w))``."""
    th = math.sqrt(float(w @ w))
    W = hat(w)
    if th < 1e-8:
        return np.eye(3) + W + 0.5 * W @ W
    return np.eye(3) + (math.sin(th) / th) * W + ((1.0 - math.cos(th)) / th**2) * (W @ W)


def so3_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector ``w`` with ``so3_exp(w) == R`` (angle in [0, pi])."""
    c = max(-1.0, min(1.0, 0.5 * (np.trace(R) - 1.0)))
    th = math.acos(c)
    if th < 1e-8:
        return vee(R)
    if math.pi - th < 1e-6:
        # Near pi: axis from the symmetric part.
        B = 0.5 * (R + np.eye(3))
        k = int(np.argmax(np.diag(B)))
        axis = B[:, k] / math.sqrt(max(B[k, k], 1e-300))
        return th * axis / np.linalg.norm(axis)
    return th / math.sin(th) * vee(R)


def Rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def Ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def Rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def euler_zyx_to_R(phi: float, theta: float, psi: float) -> np.ndarray:
    """``R = Rz(psi) Ry(theta) Rx(phi)`` (P1), body to inertial (the product written out)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array([[cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
                     [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
                     [-st, ct * sf, ct * cf]])


@jitable
def euler_zyx_of(R) -> tuple[float, float, float]:
    """Roll, pitch, yaw of ``R`` (an array or three rows) as floats; see :func:`R_to_euler_zyx`."""
    (r00, _, _), (r10, _, _), (r20, r21, r22) = as_floats(R)
    return math.atan2(r21, r22), -math.asin(max(-1.0, min(1.0, r20))), math.atan2(r10, r00)


def R_to_euler_zyx(R: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw ``[phi, theta, psi]`` of ``R`` (inverse of P1, valid for ``|theta| < pi/2``)."""
    return np.array(euler_zyx_of(R))


def euler_rate_matrix(phi: float, theta: float) -> np.ndarray:
    """``W`` with ``w_B = W(phi, theta) @ eta_dot`` for ZYX Euler angles (spec Part 2 A.5)."""
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    return np.array([[1.0, 0.0, -st], [0.0, cf, sf * ct], [0.0, -sf, cf * ct]])


@jitable
def rot_of_quat(x, y, z, w):
    """The rotation of the quaternion ``(x, y, z, w)`` as three rows of floats, normalised first."""
    n = x * x + y * y + z * z + w * w
    if n != 1.0:
        s = 1.0 / math.sqrt(n)
        x, y, z, w = x * s, y * s, z * s, w * s
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
            (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
            (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)))


def quat_to_R(q_xyzw: np.ndarray) -> np.ndarray:
    """Rotation matrix of a quaternion ``(x, y, z, w)``; the quaternion is normalised first."""
    x, y, z, w = q_xyzw.tolist() if type(q_xyzw) is np.ndarray else map(float, q_xyzw)
    return np.array(rot_of_quat(x, y, z, w))


@jitable
def quat_of(R) -> tuple[float, float, float, float]:
    """Unit quaternion ``(x, y, z, w)`` of ``R`` (an array or three rows) as floats, with ``w >= 0``
    (Shepperd's method); see :func:`R_to_quat`."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = as_floats(R)
    tr = r00 + r11 + r22
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        x, y, z, w = (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s, 0.25 * s
    elif r00 > r11 and r00 > r22:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        x, y, z, w = 0.25 * s, (r01 + r10) / s, (r02 + r20) / s, (r21 - r12) / s
    elif r11 > r22:
        s = 2.0 * math.sqrt(1.0 + r11 - r00 - r22)
        x, y, z, w = (r01 + r10) / s, 0.25 * s, (r12 + r21) / s, (r02 - r20) / s
    else:
        s = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
        x, y, z, w = (r02 + r20) / s, (r12 + r21) / s, 0.25 * s, (r10 - r01) / s
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if w / n < 0:
        return -(x / n), -(y / n), -(z / n), -(w / n)
    return x / n, y / n, z / n, w / n


def R_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion ``(x, y, z, w)`` of ``R``, with ``w >= 0`` (Shepperd's method)."""
    return np.array(quat_of(R))


def xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    """Quaternion order ``(x, y, z, w)`` (Pinocchio, SciPy) to ``(w, x, y, z)`` (MuJoCo)."""
    return np.array([q[3], q[0], q[1], q[2]])


def wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """Quaternion order ``(w, x, y, z)`` (MuJoCo) to ``(x, y, z, w)`` (Pinocchio, SciPy)."""
    return np.array([q[1], q[2], q[3], q[0]])


def wrap_angle(a):
    """Wrap angles to ``(-pi, pi]``."""
    out = np.mod(np.asarray(a, dtype=float) + np.pi, 2.0 * np.pi) - np.pi
    out = np.where(out == -np.pi, np.pi, out)
    return float(out) if np.ndim(out) == 0 else out


def orthonormalize(R: np.ndarray) -> np.ndarray:
    """Nearest rotation matrix (SVD projection onto SO(3))."""
    U, _, Vt = np.linalg.svd(R)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt
