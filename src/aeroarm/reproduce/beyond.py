"""The section "Beyond the paper" (issue 13): the paper's controllers and end-effector-first control on the
same disturbed runs, side by side.

Two comparisons per plant, each on one scenario's disturbed run (the same references, disturbances,
uncertainty and seed):

- the under-actuated octorotor's helix: the paper's NDOBC + NDOB arm and ASMC + ASMC arm against NDOBC +
  the end-effector-first arm (``helix_under_ee_first``: ``controller.arm: ee_first``);
- the under-actuated helix's first 10 s (one turn): the paper's NDOBC + NDOB arm against the two end-effector-first
  arms, ``ee_first`` and the model-predictive ``ee_mpc`` (``helix_under_ee_mpc``, the Python engine; 10 s keep the
  reproduction's time, :data:`~.jobs.BEYOND_CASES`);
- the fully actuated hexarotor's helix on the coupled plant: NDOBC as the paper runs it (level platform,
  spec C.3's yaw-last allocator) against the same controller with the saturation-aware full pose
  (``controller.uav_gains.lateral: tilt``, which tilts the platform when the lateral force runs out and lets
  the allocator hold the attitude).

Every number comes from the runs' logs: the end-effector error of spec E.2 (``e_ee = p_ee - p_ee,d``, the
level task target, the nominal arm model; the tables' :meth:`~aeroarm.reproduce.data.RunData.ee`), the
UAV's position error and its yaw error against the reference. These runs do not enter the paper's claims.
"""

from __future__ import annotations

import numpy as np

from ..reporting import plot_ee_error
from .jobs import DISTURBED, DISTURBED_10S, DISTURBED_TILT, HELIX, HELIX_EE_FIRST, HELIX_EE_MPC

_NDOB_UNDER, _NDOB_FULL = "NDOBC + NDOB arm (paper)", "NDOBC, level (paper)"
#: (comparison, [(controller label, scenario, case, the paper's run it is compared with)]), in the order of
#: the table (a paper's run is compared with itself).
COMPARISONS = (
    ("under-actuated helix", (
        (_NDOB_UNDER, HELIX["under", "ndobc"], DISTURBED, _NDOB_UNDER),
        ("ASMC + ASMC arm (paper)", HELIX["under", "asmc"], DISTURBED, "ASMC + ASMC arm (paper)"),
        ("NDOBC + ee_first", HELIX_EE_FIRST, DISTURBED, _NDOB_UNDER),
    )),
    ("under-actuated helix, first 10 s", (
        (_NDOB_UNDER, HELIX["under", "ndobc"], DISTURBED_10S, _NDOB_UNDER),
        ("NDOBC + ee_first", HELIX_EE_FIRST, DISTURBED_10S, _NDOB_UNDER),
        ("NDOBC + ee_mpc", HELIX_EE_MPC, DISTURBED_10S, _NDOB_UNDER),
    )),
    ("fully actuated helix", (
        (_NDOB_FULL, HELIX["full", "ndobc"], DISTURBED, _NDOB_FULL),
        ("NDOBC, lateral: tilt", HELIX["full", "ndobc"], DISTURBED_TILT, _NDOB_FULL),
    )),
)
#: The figures: (comparison, the two controller labels drawn against each other).
FIGURES = (("under-actuated helix", (_NDOB_UNDER, "NDOBC + ee_first")),
           ("fully actuated helix", (_NDOB_FULL, "NDOBC, lateral: tilt")))
TABLE_TITLE = "Beyond the paper: end-effector error per controller, disturbed helix"
SECTION = "Beyond the paper"
RATIO = "mean||e_ee|| / paper's"


def beyond_keys(*, drawn: bool = False) -> list[tuple[str, str]]:
    """The ``(scenario, case)`` of every run the section reads (``drawn``: that its figures draw), in the order
    of the table."""
    shown = {label for _, labels in FIGURES for label in labels}
    return list(dict.fromkeys((scen, case) for _, members in COMPARISONS for label, scen, case, _ in members
                              if not drawn or label in shown))


def _yaw_error_deg(run) -> np.ndarray:
    d = run.col("yaw") - run.col("ref_psi")
    return np.degrees(np.abs(np.angle(np.exp(1j * d))))  # wrapped to [0, 180]


def beyond_rows(plant: str, runs: dict) -> list[dict]:
    """The table's rows of one plant (``runs``: (scenario, case) -> RunData; a run not made is left out):
    per controller the mean and max ``||e_ee||`` [cm] (E.2), the mean's ratio to that of the paper's run it
    is compared with (NaN if that run was not made), the mean ``||P - P_d||`` [cm] and the max yaw error [deg]."""
    rows = []
    for comp, members in COMPARISONS:
        if not any(label != base and (scen, case) in runs for label, scen, case, base in members):
            continue  # (no run beyond the paper's on this plant)
        mean_of = {}
        for label, scen, case, base in members:
            run = runs.get((scen, case))
            if run is None or len(run.t) < 1:
                continue
            s = run.ee.summary()
            mean_cm, max_cm = 100.0 * s["mean_norm_m"], 100.0 * s["max_norm_m"]
            mean_of[label] = mean_cm
            b = mean_of.get(base, float("nan"))
            rows.append({
                "plant": plant, "helix": comp, "controller": label, "run": run.name, "status": run.record.status,
                "compared with": base, "mean||e_ee|| [cm]": mean_cm, "max||e_ee|| [cm]": max_cm,
                RATIO: mean_cm / b if b > 0 else float("nan"),
                "mean||P-P_d|| [cm]": 100.0 * float(run.position_error_norm().mean()),
                "max|yaw error| [deg]": float(_yaw_error_deg(run).max()),
            })
    return rows


def _fmt(x: float) -> str:
    return f"{x:.3g}"


def beyond_text(rows: list[dict]) -> str:
    """The section's text: what was run and, per plant and comparison, the measured numbers of ``rows``."""
    out = [
        "The same disturbed runs (references, Table D disturbances and uncertainty, seed) with the paper's "
        "controllers and with end-effector-first control (issue 13). Under-actuated octorotor: NDOBC flies the "
        "helix and the arm runs ee_first (controller.arm: ee_first, task-space inverse dynamics of the end-"
        "effector point on the moving base, docs/controllers.md) instead of the paper's NDOB arm; the UAV must "
        "roll and pitch to reject the forces and the paper's arm, tracking its joint reference, lets the end "
        "effector swing with it. On the helix's first 10 s (one turn) the second end-effector-first "
        "arm, ee_mpc (controller.arm: ee_mpc, a quadratic program on the end-effector error over a short "
        "horizon with the torque and joint limits as constraints, solved by OSQP at every control step; the "
        "Python engine), runs beside ee_first and the paper's NDOB arm. Fully actuated hexarotor (coupled "
        "plant): NDOBC with the saturation-aware full pose "
        "(controller.uav_gains.lateral: tilt: when the lateral force the tilted rotors can give runs out, the "
        "platform tilts for the rest and yaw is kept) against the paper's level platform, whose allocator gives "
        "yaw up first at the lateral demand peaks. The end-effector error is E.2's (e_ee = p_ee - p_ee,d, the "
        "level task target, nominal arm model), as in the table 'End-effector error, E.2 (all runs)'; these runs "
        "do not enter the claims.",
    ]
    by = {}
    for r in rows:
        by.setdefault((r["plant"], r["helix"]), []).append(r)
    for (plant, comp), rs in by.items():
        parts = [f"{r['controller']}: mean {_fmt(r['mean||e_ee|| [cm]'])} cm, max {_fmt(r['max||e_ee|| [cm]'])} cm"
                 + (f" ({_fmt(r[RATIO])} x the mean of {r['compared with']})" if r["controller"] != r["compared with"]
                    else "")
                 + f", max yaw error {_fmt(r['max|yaw error| [deg]'])} deg"
                 + (f" ({r['status']})" if r["status"] != "completed" else "") for r in rs]
        out.append(f"{plant} plant, disturbed {comp}, end-effector error: " + "; ".join(parts) + ".")
    out.append(f"Table: '{TABLE_TITLE}' (tables/, CSV and Markdown); figures: 'beyond ... end-effector "
               "error', the paper's NDOBC against ee_first (under-actuated) and against lateral: tilt (fully "
               "actuated) on the same run.")
    return "\n\n".join(out)


def beyond_figures(plant: str, runs: dict, *, max_points: int) -> list[tuple[str, tuple]]:
    """The end-effector error over time of each comparison of :data:`FIGURES` (both runs present)."""
    out = []
    for comp, labels in FIGURES:
        members = {label: (scen, case) for label, scen, case, _ in dict(COMPARISONS)[comp]}
        have = {label: runs[members[label]] for label in labels
                if members[label] in runs and len(runs[members[label]].t) >= 2}
        if len(have) < 2:
            continue
        out.append((f"beyond {plant} {comp} end-effector error",
                    (plot_ee_error({k: r.ee for k, r in have.items()},
                                   title=f"End-effector error, disturbed {comp}, {plant} plant: "
                                         + " vs ".join(have), max_points=max_points, legends="first")[0],
                     "e_ee = p_ee - p_ee,d against the level task target (E.2), inertial, cm; the same disturbed "
                     "run (references, disturbances, uncertainty, seed) with the paper's controller (solid) and "
                     "beyond it (dashed)")))
    return out
