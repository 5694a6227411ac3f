"""The multirotor: mass, inertia, rotor layout and its allocation matrix (spec Part 2 C).

Column ``i`` of the 6 x n allocation matrix ``B`` is ``[u_i; p_i x u_i + sigma_i c_tau u_i]``: the
body-frame force and moment (about the UAV CoM) of one newton of thrust of rotor ``i``, where
``sigma_i = +1`` for a clockwise propeller seen from above.

What a layout can do follows from ``B`` itself, 6 x n: its rank (at most ``min(6, n)``) is the
number of wrench axes it can command independently. It is fully actuated when ``rank B = 6``;
under-actuated (the multirotor tilts to make a lateral force) when ``f_z`` and the three moments
are controllable; otherwise no UAV controller can hold it (a 3-rotor ring: rank 3; a coplanar
quadrotor whose rotors all spin the same way: ``M_z = c_tau f_z``, rank 3).
"""

from __future__ import annotations

import numpy as np

from .schema import UAVSpec, inertia_matrix

#: Wrench axes, the rows of B.
WRENCH_AXES = ("f_x", "f_y", "f_z", "M_x", "M_y", "M_z")
#: Order in which axes are claimed when B is rank-deficient: hover thrust, attitude, yaw, then lateral force.
CONTROL_ORDER = (2, 3, 4, 5, 0, 1)
#: A row of B counts as independent of the rows before it when the smallest singular value of the
#: row-normalised block is above this fraction of the largest (units: rows are N/N and N m/N).
RANK_TOL = 1e-6
#: Axes every UAV feedback law needs: thrust and the three moments (under-actuated), all six (fully actuated).
UNDER_ACTUATED_AXES = (2, 3, 4, 5)
FULL_AXES = (0, 1, 2, 3, 4, 5)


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
        #: (6,) bool per wrench axis, and rank B (see :func:`controllable_axes`).
        self.controllable = controllable_axes(self.B)
        self.rank = int(np.count_nonzero(self.controllable))
        # The 6 x n matrix decides (not its 3 x n force rows, which have rank 3 for any 3 rotors
        # with independent axes, a tilted quadrotor among them): fully actuated iff rank B = 6.
        self.fully_actuated = self.rank == 6
        self.lateral_force_max = spec.lateral_force_max

    @property
    def wrench_rows(self) -> np.ndarray:
        """Rows of B that the controller commands: ``[f_z, M]`` (under-actuated) or all six."""
        return np.arange(6) if self.fully_actuated else np.array([2, 3, 4, 5])

    @property
    def needed_axes(self) -> tuple[int, ...]:
        """Axes the UAV feedback law of this layout commands: all six if fully actuated, else ``f_z, M``."""
        return FULL_AXES if self.fully_actuated else UNDER_ACTUATED_AXES

    def missing_axes(self, needed=None) -> list[str]:
        """Names of the axes of ``needed`` (default :attr:`needed_axes`) this layout cannot control."""
        needed = self.needed_axes if needed is None else needed
        return [WRENCH_AXES[k] for k in needed if not self.controllable[k]]

    def describe_axes(self) -> str:
        """``rank 3: controls f_z, M_x, M_y; not M_z, f_x, f_y`` (axes in CONTROL_ORDER)."""
        yes = [WRENCH_AXES[k] for k in CONTROL_ORDER if self.controllable[k]]
        no = [WRENCH_AXES[k] for k in CONTROL_ORDER if not self.controllable[k]]
        text = f"rank {self.rank}: controls {', '.join(yes) or 'nothing'}"
        return text + (f"; not {', '.join(no)}" if no else "")

    def wrench(self, T: np.ndarray) -> np.ndarray:
        """Body wrench ``[f; M]`` (6,) of rotor thrusts ``T`` (n,)."""
        return self.B @ T


def allocation_matrix(positions, axes, spin, c_tau) -> np.ndarray:
    """Allocation matrix ``B`` (6 x n), spec Part 2 C: column ``[u_i; p_i x u_i + sigma_i c_tau u_i]``."""
    forces = axes.T
    moments = np.cross(positions, axes).T + (spin * c_tau) * axes.T
    return np.vstack([forces, moments])


def controllable_axes(B: np.ndarray, order=CONTROL_ORDER, tol: float = RANK_TOL) -> np.ndarray:
    """Which wrench axes a 6 x n allocation matrix controls, (6,) bool.

    Axes are taken in ``order``; axis ``k`` is controllable when its row of ``B`` is linearly
    independent of the rows of the controllable axes before it (smallest singular value of the
    block of unit-normalised rows above ``tol`` of the largest). The controllable axes can then be
    commanded together and independently (ignoring thrust limits), each other axis follows from
    them, and their number is ``rank B``. A zero row (no rotor acts on that axis) is never controllable.
    """
    norms = np.linalg.norm(B, axis=1)
    scale = float(np.max(norms)) if norms.size else 0.0
    out = np.zeros(6, dtype=bool)
    chosen: list[int] = []
    for k in order:
        if norms[k] <= tol * scale:
            continue
        rows = B[chosen + [k]] / norms[chosen + [k], None]
        sv = np.linalg.svd(rows, compute_uv=False)
        if sv.size == len(chosen) + 1 and sv[-1] > tol * sv[0]:
            chosen.append(k)
            out[k] = True
    return out
