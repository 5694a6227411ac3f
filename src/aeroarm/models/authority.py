"""Wrench authority of a rotor layout: how far each axis can be pushed while the others hold."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog

from .multirotor import Multirotor

AXES = ("f_x", "f_y", "f_z", "M_x", "M_y", "M_z")


def wrench_authority(uav: Multirotor, w0: np.ndarray) -> dict[str, tuple[float, float]]:
    """For each commanded axis k: the range of ``w_k - w0_k`` reachable with the other commanded
    axes held at ``w0`` and thrusts within limits (a linear program per direction).

    Returns ``{axis: (most negative, most positive)}``; axes the layout cannot command are omitted.
    Raises nothing: an infeasible ``w0`` gives ``(nan, nan)``.
    """
    rows = uav.wrench_rows
    B = uav.B[rows]
    bounds = list(zip(uav.T_min, uav.T_max))
    out = {}
    n = uav.n_rotors
    for j, k in enumerate(rows):
        others = [i for i in range(len(rows)) if i != j]
        res = []
        for sign in (-1.0, 1.0):
            c = np.zeros(n)
            c[:] = -sign * B[j]
            A_eq = B[others]
            b_eq = w0[rows][others]
            sol = linprog(c, A_eq=A_eq, b_eq=b_eq, bounds=bounds, method="highs")
            res.append(float(B[j] @ sol.x - w0[k]) if sol.status == 0 else float("nan"))
        out[AXES[k]] = (res[0], res[1])
    return out
