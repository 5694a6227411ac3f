"""Independent reference computations for the arm, from the DH table alone (NumPy only)."""

import math

import numpy as np

from aeroarm.geometry import E3, euler_zyx_to_R
from aeroarm.models.dh import dh_chain, dh_geometric_jacobian
from aeroarm.models.schema import inertia_matrix


def table_rad(spec):
    s = math.pi / 180.0 if spec.angles_in == "deg" else 1.0
    return np.array([[a, al * s, d, th * s] for a, al, d, th in spec.dh])


def T_B0(spec):
    T = np.eye(4)
    T[:3, :3] = euler_zyx_to_R(*[math.radians(x) for x in spec.mount.rpy_deg])
    T[:3, 3] = spec.mount.position
    return T


def T_tool(spec):
    T = np.eye(4)
    T[:3, :3] = euler_zyx_to_R(*[math.radians(x) for x in spec.tool.offset.rpy_deg])
    T[:3, 3] = spec.tool.offset.position
    return T


def frames(spec, q):
    types = spec.joint_types or ["revolute"] * len(spec.dh)
    return dh_chain(table_rad(spec), types, q, T_B0(spec)), types


def ee(spec, q):
    F, _ = frames(spec, q)
    T = F[-1] @ T_tool(spec)
    return T[:3, 3], T[:3, :3]


def bodies(spec, q):
    """(link index k, mass, CoM in B, inertia about CoM in B) of every moving body."""
    F, _ = frames(spec, q)
    out = []
    for k, link in enumerate(spec.links, start=1):
        R = F[k][:3, :3]
        out.append((k, link.mass, F[k][:3, 3] + R @ np.array(link.com), R @ inertia_matrix(link.inertia) @ R.T))
    for m in spec.motors:
        if m.link == 0:
            continue
        R = F[m.link][:3, :3]
        c = F[m.link][:3, 3] + R @ (np.array(m.position) + np.array(m.com))
        out.append((m.link, m.mass, c, R @ inertia_matrix(m.inertia) @ R.T))
    if spec.tool.body is not None:
        T = F[-1] @ T_tool(spec)
        R = T[:3, :3]
        out.append((len(spec.dh), spec.tool.body.mass, T[:3, 3] + R @ np.array(spec.tool.body.com),
                    R @ inertia_matrix(spec.tool.body.inertia) @ R.T))
    return out


def H_formula(spec, q):
    """Spec Part 1 C.2, eq. (16): sum of m Jp^T Jp + Jo^T R I R^T Jo over the bodies."""
    F, types = frames(spec, q)
    n = len(spec.dh)
    H = np.zeros((n, n))
    for k, m, c, I_B in bodies(spec, q):
        Jp, Jo = dh_geometric_jacobian(F, types, c, upto=k)
        H += m * Jp.T @ Jp + Jo.T @ I_B @ Jo
    return H


def potential(spec, q, R_WB, g=9.81):
    """Spec (P17), z-up: U = sum m g e3^T R p_c (UAV at the origin)."""
    return sum(m * g * (E3 @ (R_WB @ c)) for _, m, c, _ in bodies(spec, q))
