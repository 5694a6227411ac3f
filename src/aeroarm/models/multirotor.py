"""The multirotor: mass, inertia, rotor layout and its allocation matrix (spec Part 2 C).

Column ``i`` of the 6 x n allocation matrix ``B`` is ``[u_i; p_i x u_i + sigma_i c_tau u_i]``: the
body-frame force and moment (about the UAV CoM) of one newton of thrust of rotor ``i``, where
``sigma_i = +1`` for a clockwise propeller seen from above.
"""

from __future__ import annotations

import numpy as np

from .schema import UAVSpec, inertia_matrix

#: Relative rank threshold of the force rows of B: above it the vehicle is fully actuated.
FULL_ACTUATION_SV = 1e-6


class Multirotor:
    """Rigid multirotor (paper m_q, J_q) and its rotors.

    Attributes
    ----------
    mass : float  [kg]
    J : (3, 3) ndarray  [kg m^2], body frame, about the CoM
    positions, axes : (n, 3) ndarray  rotor centres [m] and unit thrust axes, body frame
    spin : (n,) ndarray  +1 clockwise, -1 counter-clockwise (seen from above)
    c_tau : (n,) ndarray  drag/thrust ratio [m]
    T_min, T_max : (n,) ndarray  thrust limits [N]
    B : (6, n) ndarray  allocation matrix, rows ``[f_x, f_y, f_z, M_x, M_y, M_z]``
    """

    def __init__(self, spec: UAVSpec):
        self.spec = spec
        self.mass = float(spec.mass)
        self.J = inertia_matrix(spec.inertia)
        rotors = spec.rotor_list()
        self.n_rotors = len(rotors)
        self.positions = np.array([r.position for r in rotors], dtype=float)
        self.axes = np.array([r.thrust_axis() for r in rotors], dtype=float)
        self.spin = np.array([1.0 if r.spin == "cw" else -1.0 for r in rotors])
        self.c_tau = np.array([r.c_tau for r in rotors], dtype=float)
        self.T_min = np.array([r.thrust_min for r in rotors], dtype=float)
        self.T_max = np.array([r.thrust_max for r in rotors], dtype=float)
        self.B = allocation_matrix(self.positions, self.axes, self.spin, self.c_tau)
        sv = np.linalg.svd(self.B[:3], compute_uv=False)
        self.fully_actuated = bool(sv[-1] > FULL_ACTUATION_SV * sv[0])
        self.lateral_force_max = spec.lateral_force_max

    @property
    def wrench_rows(self) -> np.ndarray:
        """Rows of B that the controller commands: ``[f_z, M]`` (under-actuated) or all six."""
        return np.arange(6) if self.fully_actuated else np.array([2, 3, 4, 5])

    def wrench(self, T: np.ndarray) -> np.ndarray:
        """Body wrench ``[f; M]`` (6,) of rotor thrusts ``T`` (n,)."""
        return self.B @ T


def allocation_matrix(positions, axes, spin, c_tau) -> np.ndarray:
    """Allocation matrix ``B`` (6 x n), spec Part 2 C: column ``[u_i; p_i x u_i + sigma_i c_tau u_i]``."""
    forces = axes.T
    moments = np.cross(positions, axes).T + (spin * c_tau) * axes.T
    return np.vstack([forces, moments])
