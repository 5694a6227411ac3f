"""Tables 1-4 in the paper's form (spec Part 2 E.1) with the paper's numbers beside ours (E.3 items 1-4),
and the end-effector statistics of E.2.

Tables 1-2 are the UAV states of the under-actuated helix (NDOBC, ASMC); Tables 3-4 the arm joints
of the *same* runs (see :data:`ARM_TABLE_SOURCE`). Our parameters are Table D's, not the paper's
(unknown) ones, so the paper columns are for comparison only.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..metrics import UAV_STATES, PaperTable, ee_difference_table, joint_states, paper_table

#: The paper's Tables 1-4 (spec Part 2 E.3 items 1-4): state -> (Mean, SD), cm / deg.
PAPER_TABLES: dict[str, dict[str, tuple[float, float]]] = {
    "1": {"x": (0.133, 0.169), "y": (0.418, 0.505), "z": (0.132, 0.202),
          "roll": (13.624, 16.156), "pitch": (8.001, 9.186), "yaw": (2.683, 3.528)},
    "2": {"x": (0.471, 0.558), "y": (1.716, 1.913), "z": (2.226, 2.405),
          "roll": (13.071, 15.206), "pitch": (9.557, 11.395), "yaw": (0.693, 0.895)},
    "3": {"q1": (0.1584, 0.1766), "q2": (0.1750, 0.1950), "q3": (0.0574, 0.0650)},
    "4": {"q1": (0.1918, 1.3336), "q2": (0.9528, 1.0661), "q3": (1.0383, 1.1556)},
}

#: Which runs each table comes from: (actuation, controller, states).
TABLE_SOURCES = {
    "1": ("under", "ndobc", "uav"),
    "2": ("under", "asmc", "uav"),
    "3": ("under", "ndobc", "arm"),
    "4": ("under", "asmc", "arm"),
}
TABLE_TITLES = {
    "1": "NDOBC, under-actuated helix, UAV states",
    "2": "ASMC, under-actuated helix, UAV states",
    "3": "NDOB arm, under-actuated helix, joints",
    "4": "ASMC arm, under-actuated helix, joints",
}

ARM_TABLE_SOURCE = (
    "Tables 3-4 (arm joints) are taken from the under-actuated helix runs, the same runs as Tables 1-2. "
    "The paper's section 4.1 reports Tables 1-4 for one helix simulation, which is flown by the "
    "under-actuated platform first; the arm sweep q_d = q_home + 10 deg sin(2 pi t / T_q) is the same in "
    "the under- and fully actuated scenarios (spec E.4 'arm helix sweep'), and the under-actuated runs are "
    "the harder case for the arm, whose gravity torques follow the tilting UAV (G(q, R)). The same "
    "statistic for the fully actuated runs is in the 'Fully actuated helix' tables; the two are compared "
    "below."
)


@dataclass(frozen=True)
class PaperTables:
    """Our Tables 1-4 of one plant on one window: number -> :class:`PaperTable`."""

    plant: str
    t_min: float
    tables: dict[str, PaperTable]


def states_of(kind: str, n_joints: int) -> tuple[str, ...]:
    return UAV_STATES if kind == "uav" else joint_states(n_joints)


def compute_table(ideal, disturbed, kind: str, t_min: float) -> PaperTable:
    """E.1 statistic of ``kind`` (``uav`` or ``arm``) states between two :class:`RunData`."""
    n = ideal.platform.n_joints
    return paper_table(ideal.result, disturbed.result, states_of(kind, n), t_min)


def with_paper(table: PaperTable, number: str | None) -> list[dict]:
    """Rows of ``table`` with the paper's Mean and SD (and ratios) beside ours."""
    paper = PAPER_TABLES.get(number or "", {})
    rows = []
    for r in table:
        pm, ps = paper.get(r.state, (float("nan"), float("nan")))
        rows.append({
            "state": r.state, "unit": r.unit, "Mean": r.mean, "SD": r.sd, "SD/Mean": r.sd_over_mean,
            "RMS": r.rms, "N": r.n, "paper Mean": pm, "paper SD": ps,
            "paper SD/Mean": ps / pm if number in PAPER_TABLES and pm != 0 else float("nan"),
            "Mean / paper Mean": r.mean / pm if number in PAPER_TABLES and pm != 0 else float("nan"),
        })
    return rows


def ee_summary_row(run, t_min: float | None = None, t_max: float | None = None) -> dict:
    """E.2 statistics of one run's end-effector error, cm."""
    s = run.ee.summary(t_min, t_max)
    row = {"run": run.name, "status": run.record.status, "samples": s["n"]}
    for a in "xyz":
        row[f"mean|e_{a}| [cm]"] = 100 * s[f"mean_abs_{a}_m"]
    for a in "xyz":
        row[f"max|e_{a}| [cm]"] = 100 * s[f"max_abs_{a}_m"]
    row["mean||e_ee|| [cm]"] = 100 * s["mean_norm_m"]
    row["max||e_ee|| [cm]"] = 100 * s["max_norm_m"]
    row["mean||P-P_d|| [cm]"] = 100 * float(run.position_error_norm().mean())
    return row


def ee_difference_rows(label: str, ideal, disturbed, t_min: float = 0.0) -> list[dict]:
    """E.1 statistic of the end-effector error, disturbed minus ideal (E.2, last sentence), cm."""
    tab = ee_difference_table(ideal.result, disturbed.result, ideal.platform, t_min)
    return [{"scenario": label, **r} for r in tab.as_rows()]
