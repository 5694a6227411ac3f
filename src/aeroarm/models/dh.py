"""Plain NumPy forward kinematics and geometric Jacobian from a DH table (spec Part 1 B, P6 and P11).

Independent of Pinocchio: the tests check the Pinocchio-backed :class:`~aeroarm.models.arm.ArmModel`
against these formulas, built from the same table.
"""

from __future__ import annotations

import math

import numpy as np


def dh_transform(a: float, alpha: float, d: float, theta: float) -> np.ndarray:
    """``Rot_z(theta) Trans_z(d) Trans_x(a) Rot_x(alpha)`` (P6), 4x4."""
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def dh_chain(table: np.ndarray, types: list[str], q: np.ndarray, T_B0: np.ndarray) -> list[np.ndarray]:
    """Frames ``B_T_0, B_T_1, ..., B_T_n`` of the DH chain (P4-P6). ``table`` rows: a, alpha, d, theta (rad)."""
    frames = [T_B0]
    T = T_B0
    for i, (a, alpha, d, theta) in enumerate(table):
        if types[i] == "revolute":
            T = T @ dh_transform(a, alpha, d, theta + q[i])
        else:
            T = T @ dh_transform(a, alpha, d + q[i], theta)
        frames.append(T)
    return frames


def dh_geometric_jacobian(frames: list[np.ndarray], types: list[str], point: np.ndarray, upto: int | None = None):
    """Geometric Jacobian (P11) of a point in the body frame; columns ``i > upto`` are zero.

    Returns ``(J_p, J_o)``, each 3 x n.
    """
    n = len(frames) - 1
    upto = n if upto is None else upto
    Jp = np.zeros((3, n))
    Jo = np.zeros((3, n))
    for i in range(min(upto, n)):
        z = frames[i][:3, 2]
        o = frames[i][:3, 3]
        if types[i] == "revolute":
            Jp[:, i] = np.cross(z, point - o)
            Jo[:, i] = z
        else:
            Jp[:, i] = z
    return Jp, Jo
