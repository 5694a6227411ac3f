"""``aeroarm reproduce``: every scenario of the paper's section 4, Tables 1-4, the claims, one page.

:func:`reproduce` runs the scenarios (:mod:`.jobs`) over worker processes, reads the run folders
back (:mod:`.data`), computes Tables 1-4 and the end-effector statistics (:mod:`.tables`),
evaluates the claims of spec Part 2 E.3 (:mod:`.claims`), draws the figures (:mod:`.figures`)
and writes one self-contained page with :func:`aeroarm.reporting.render_report`::

    OUT/index.html                  tables, figures, claims, findings, resolved scenarios
    OUT/claims.csv, OUT/claims.md   the claims (id, part, plant, holds, soft check, measured, ...)
    OUT/reproduce.json              claims, hard counts per plant, wall times
    OUT/tables/*.csv, *.md          Tables 1-4 (paper columns beside ours), E.2, runs
    OUT/figures/*.png, *.svg
    OUT/runs/<scenario>__<case>__<plant>/   log.parquet, scenario.yaml, summary.json
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, ThreadPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

from .. import __version__
from ..config import atomic_write_text, check_output_dir
from ..errors import ConfigError
from ..metrics import UAV_STATES, joint_states, paper_table
from ..reporting import Claim, render_report, write_table
from .claims import HARD, SOFT, ClaimOutcome, PlantRuns, evaluate_claims
from .data import NOMINAL_DURATION, RunData, Windows
from . import predictions
from .figures import DPI, FigureTask, Prerendered, RenderedFigure, figure_groups, render_task
from .jobs import (
    DISTURBED,
    HELIX,
    IDEAL,
    IDEAL_REST,
    PLANTS,
    Progress,
    RunJob,
    RunRecord,
    check_plants,
    default_processes,
    default_progress,
    execute,
    paper_jobs,
    run_jobs,
)
from .tables import (
    ARM_TABLE_SOURCE,
    TABLE_SOURCES,
    TABLE_TITLES,
    compute_table,
    ee_difference_rows,
    ee_summary_row,
    with_paper,
)

TITLE = "aeroarm: reproduction of Samadikhoshkho & Lipsett (Drones 2023), section 4"


@dataclass(frozen=True)
class ReproduceResult:
    """What :func:`reproduce` made.

    index_html : the page; claims : every claim part per plant (``id``, ``plant``, ``holds``, ...);
    hard : plant -> (hard claim parts that hold, hard claim parts); wall_time_s : the whole
    reproduction [s]; runs : the run records (status, wall time per run).
    """

    index_html: Path
    out_dir: Path
    claims: tuple[ClaimOutcome, ...]
    hard: dict[str, tuple[int, int]]
    wall_time_s: float
    runs: tuple[RunRecord, ...]

    def claim(self, id: str, plant: str, part: str = HARD) -> ClaimOutcome:
        """The outcome of claim ``id`` (its ``hard`` or ``soft`` part) on ``plant``."""
        for c in self.claims:
            if c.id == str(id) and c.plant == plant and c.part == part:
                return c
        raise KeyError(f"no {part} part of claim {id} on the {plant} plant")

    @property
    def all_runs_completed(self) -> bool:
        return all(r.status == "completed" for r in self.runs)


# -- runs and figures over the worker processes -----------------------------------------------------
def expected_cost(job: RunJob) -> float:
    """A rough relative wall time of a run (scheduling only): a start from rest saturates the
    allocator on the decoupled plant (bounded least squares each step). With the compiled laws,
    NDOBC and ASMC runs cost about the same (3.5-4.5 s each, measured)."""
    return 1.6 if job.case == IDEAL_REST and job.plant == "decoupled" else 1.0


def run_order(jobs: Sequence[RunJob], groups: dict) -> list[RunJob]:
    """The order in which runs start: figure group by figure group (so that each group's figures
    can be drawn while later runs go on), the costliest group first; runs in no group (the extra
    runs of the soft checks) last, so that the figures of the last groups overlap them."""
    grouped = sorted(groups.values(), key=lambda m: sum(expected_cost(j) for j in m), reverse=True)
    order = [j for members in grouped for j in sorted(members, key=expected_cost, reverse=True)]
    seen = {j.name for j in order}
    return order + sorted((j for j in jobs if j.name not in seen), key=expected_cost, reverse=True)


class _Execution:
    """Runs ``jobs`` and renders the figures of each group of runs as soon as its runs are done,
    in one pool of worker processes (1: everything in this process).

    At most one task per worker is handed to the pool at a time, and a group's figures go before
    the next run, so that drawing overlaps the runs. :meth:`runs` returns when the last run is done
    (figures may still be drawing: the caller analyses the runs meanwhile); :meth:`rendered` waits
    for the figures and closes the pool.
    """

    def __init__(self, jobs: Sequence[RunJob], runs_dir: Path, *, processes: int | None, progress: Progress,
                 figures: bool):
        n = default_processes() if processes is None else int(processes)
        if n < 1:
            raise ConfigError("processes", processes, "a positive number of worker processes (or None)")
        self.jobs = list(jobs)
        self.runs_dir = runs_dir
        self.progress = progress
        self.groups = figure_groups(self.jobs) if figures else {}
        self.n = min(n, max(len(self.jobs), 1))
        self._rendered: dict[tuple[str, str], list[RenderedFigure]] = {}
        self._pool = None
        self._renders: dict = {}
        #: Finished runs read back while the others go on (name -> RunData), for the analysis: by a
        #: thread of this process, so that the loop hands out work as soon as a worker is free.
        self.data: dict[str, RunData] = {}
        self._reader: ThreadPoolExecutor | None = None

    def runs(self) -> list[RunRecord]:
        jobs, groups, total = self.jobs, self.groups, len(self.jobs)
        if self.n == 1:
            records = run_jobs(jobs, self.runs_dir, processes=1, progress=self.progress)
            by_name = {r.job.name: r for r in records}
            for key, members in groups.items():
                self._rendered[key] = render_task(FigureTask(key[0], key[1],
                                                             tuple(by_name[j.name] for j in members)))
            return records
        self._pool = pool = ProcessPoolExecutor(max_workers=self.n)
        todo = run_order(jobs, groups)
        pending = dict(groups)
        ready: list[FigureTask] = []  # groups whose runs are all done, figures not yet handed out
        done: dict[str, RunRecord] = {}
        sims: dict = {}
        renders = self._renders
        self._reader = ThreadPoolExecutor(max_workers=1, thread_name_prefix="aeroarm-read-back")
        while todo or sims:
            while len(sims) + sum(not f.done() for f in renders) < self.n and (ready or todo):
                if ready:
                    task = ready.pop(0)
                    renders[pool.submit(render_task, task)] = (task.plant, task.group)
                else:
                    job = todo.pop(0)
                    sims[pool.submit(execute, job, self.runs_dir)] = job
            finished, _ = wait(list(sims) + [f for f in renders if not f.done()], return_when=FIRST_COMPLETED)
            for fut in finished:
                if fut not in sims:
                    continue
                del sims[fut]
                rec = fut.result()
                done[rec.job.name] = rec
                self._reader.submit(self._read_back, rec)
                self.progress(len(done), total, f"{rec.job.name}: {rec.status} in {rec.wall_time_s:.1f} s")
                for key, members in list(pending.items()):
                    if all(j.name in done for j in members):
                        ready.append(FigureTask(key[0], key[1], tuple(done[j.name] for j in members)))
                        del pending[key]
        for task in ready:
            renders[pool.submit(render_task, task)] = (task.plant, task.group)
        return [done[j.name] for j in jobs]

    def _read_back(self, rec: RunRecord) -> None:
        """Load what the analysis reads of a finished run: its log, end-effector error, summary,
        scenario and, for the fully actuated helix (linear predictions), the rebuilt controllers.
        A run that cannot be read is left to the analysis, which reports it."""
        d = RunData(rec)
        try:
            _ = d.result, d.ee, d.summary, d.scenario_text
            if rec.job.scenario in (HELIX["full", "ndobc"], HELIX["full", "asmc"]):
                _ = d.built
        except Exception:  # noqa: BLE001 (the analysis reads it again and says what is wrong)
            return
        self.data[rec.job.name] = d

    def read_back(self) -> dict[str, RunData]:
        """The runs read back during the runs (waits for the reads still going)."""
        if self._reader is not None:
            self._reader.shutdown(wait=True)
            self._reader = None
        return self.data

    def rendered(self) -> dict[tuple[str, str], list[RenderedFigure]]:
        try:
            for fut, key in self._renders.items():
                self._rendered[key] = fut.result()
        finally:
            self.close()
        return {k: self._rendered[k] for k in self.groups}

    def close(self) -> None:
        self.read_back()
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


# -- analysis of one plant --------------------------------------------------------------------------
def _plant_tables(plant: str, runs: dict, w: Windows, notes: list[str]):
    tables, settle, full = {}, {}, {}
    for num, (act, ctrl, kind) in TABLE_SOURCES.items():
        scen = HELIX[act, ctrl]
        ideal, dist = runs.get((scen, IDEAL)), runs.get((scen, DISTURBED))
        if ideal is None or dist is None:
            continue
        if not (ideal.completed and dist.completed):
            notes.append(f"Table {num} ({plant}) not computed: {scen} ideal {ideal.record.status}, "
                         f"disturbed {dist.record.status}.")
            continue
        tables[num] = compute_table(ideal, dist, kind, 0.0)
        try:
            settle[num] = compute_table(ideal, dist, kind, w.settle)
        except ValueError as exc:
            notes.append(f"Table {num}, t >= {w.settle:g} s ({plant}) not computed: {exc}.")
    for ctrl in ("ndobc", "asmc"):
        scen = HELIX["full", ctrl]
        ideal, dist = runs.get((scen, IDEAL)), runs.get((scen, DISTURBED))
        if ideal is None or dist is None or not (ideal.completed and dist.completed):
            continue
        states = UAV_STATES + joint_states(ideal.platform.n_joints)
        full[ctrl] = paper_table(ideal.result, dist.result, states, 0.0)
    return tables, settle, full


def _rows_full(tab) -> list[dict]:
    return [{"state": r.state, "unit": r.unit, "Mean": r.mean, "SD": r.sd, "SD/Mean": r.sd_over_mean,
             "RMS": r.rms, "N": r.n} for r in tab]


def _rows_vs_linear(tab, run: RunData) -> list[dict]:
    """The fully actuated helix's Mean per UAV state beside the linear closed loop's prediction
    (:func:`~aeroarm.reproduce.predictions.helix_full`)."""
    pred = predictions.helix_full(run)
    expected = dict(zip(("x", "y", "z"), pred.position_mean_cm))
    expected.update(zip(("roll", "pitch", "yaw"), pred.attitude_mean_deg))
    return [{"state": s, "unit": tab[s].unit, "Mean": tab[s].mean, "linear prediction": float(expected[s]),
             "Mean / prediction": tab[s].mean / float(expected[s]) if expected[s] > 0 else float("nan")}
            for s in ("x", "y", "z", "roll", "pitch", "yaw")]


def _run_row(r: RunData) -> dict:
    s = r.summary if (r.path / "summary.json").is_file() else {}
    m = s.get("metrics", {})
    return {"run": r.name, "scenario": r.record.job.scenario, "case": r.record.job.case,
            "plant": r.record.job.plant, "status": r.record.status, "message": r.record.message,
            "t_end [s]": r.record.t_end, "wall time [s]": round(r.record.wall_time_s, 2),
            "real-time factor": s.get("real_time_factor"),
            "saturated fraction": m.get("saturated_fraction"), "max tilt [deg]": m.get("tilt_max_deg"),
            "max rotor thrust [N]": m.get("max_rotor_thrust_N")}


def _findings(plants: Sequence[str], outcomes: list[ClaimOutcome], records: Sequence[RunRecord],
              hard: dict) -> str:
    lines = []
    for plant in plants:
        held, total = hard[plant]
        lines.append(f"{plant} plant: {held} of {total} hard claim parts hold.")
    for rec in records:
        if rec.status != "completed":
            lines.append(f"Run {rec.job.name} ended early: {rec.status} ({rec.message}); the claims that read "
                         "it are reported as not holding.")
    for c in outcomes:
        if c.part == HARD and c.holds == "no":
            other = [o for o in outcomes if o.id == c.id and o.part == HARD and o.plant != c.plant]
            also = ""
            if other:
                also = " It holds on the " + ", ".join(o.plant for o in other if o.holds == "yes") + " plant." \
                    if any(o.holds == "yes" for o in other) else " It fails on every plant run."
            lines.append(f"Claim {c.id} fails on the {c.plant} plant: measured {c.measured}; check: {c.check}.{also}")
    soft_no = [c for c in outcomes if c.part == SOFT and c.soft_holds is False]
    for c in soft_no:
        lines.append(f"Soft check of claim {c.id} would not hold on the {c.plant} plant: {c.measured}.")
    soft_na = [c for c in outcomes if c.part == SOFT and c.soft_holds is None]
    for c in soft_na:
        lines.append(f"Soft check of claim {c.id} on the {c.plant} plant was not evaluated: {c.error}.")
    if not any(c.part == HARD and c.holds == "no" for c in outcomes):
        lines.append("Every hard claim holds on every plant run.")
    return "\n\n".join(lines)


def _arm_source_text(plants, per_plant) -> str:
    parts = ["; ".join(f"Table {n}: {t}" for n, t in TABLE_TITLES.items())
             + " (each ideal vs disturbed, E.1; paper values from spec E.3 items 1-4).", ARM_TABLE_SOURCE]
    for plant in plants:
        tabs, full = per_plant[plant]["tables"], per_plant[plant]["full"]
        for num, ctrl in (("3", "ndobc"), ("4", "asmc")):
            if num in tabs and ctrl in full:
                u = ", ".join(f"{r.mean:.3g}" for r in tabs[num])
                f = ", ".join(f"{full[ctrl][s].mean:.3g}" for s in joint_states(len(tabs[num])))
                parts.append(f"{plant} plant, Table {num}: Mean(q_1..3) = {u} deg from the under-actuated runs, "
                             f"{f} deg from the fully actuated runs.")
    return "\n\n".join(parts)


def _method_text(plants, w: Windows, duration, extras: bool, processes: int) -> str:
    dur = f"{duration:g} s (shortened; the claims' time windows are scaled by {w.factor:.3g})" \
        if duration is not None and duration < NOMINAL_DURATION else "the scenarios' own 30 s"
    extra = ("Extra runs for soft checks: the ASMC under-actuated ideal helix from rest (helix.start: rest, "
             "item 9) and the under-actuated disturbed helix at dist.scale 2 (item 14)."
             if extras else "The extra runs of the soft checks of items 9 and 14 were not made.")
    return (
        f"Plants: {', '.join(plants)} (sim.plant). Runs of {dur}, 1 kHz control and logging, the library "
        "scenarios of Table D: four helix scenarios (under-actuated octorotor and fully actuated hexarotor, "
        "NDOBC and ASMC), each run ideal (disturbances: [] and no uncertainty) and disturbed (the library file: "
        "Table D dist + uncertain) with identical references, initial state and seed; and the two hover-sampling "
        f"scenarios (fully actuated, gust, branch grasp and cut), disturbed. {extra}\n\n"
        "Tables 1-4 use the statistic of E.1: d = s_disturbed - s_ideal on every logged sample (angles wrapped), "
        "Mean = mean |d|, SD = population SD of d, in cm and deg; all samples, and the t >= "
        f"{w.settle:g} s variant. The paper's numbers stand beside ours; our parameters are Table D's, not the "
        "paper's (unknown) ones, so they are compared, never asserted.\n\n"
        "End-effector error (E.2): e_ee = p_ee - p_ee,d with p_ee,d = P_d + R_z(psi_d) fk(q_d), the level task "
        "target, nominal arm model. Delta^eq (E.3 item 10): the lumped disturbance in the controller's nominal "
        "model, from plant data with central differences of the logged rates and the applied wrench.\n\n"
        f"Runs are deterministic (seeded, independent of the process count; {processes} worker process(es) "
        "here); each folder under runs/ is what `aeroarm run` writes and `aeroarm report` reads."
    )


def reproduce(out_dir: str | Path, *, plants: Sequence[str] = PLANTS, processes: int | None = None,
              duration: float | None = None, progress: Progress | None = None, figures: bool = True,
              extras: bool = True) -> ReproduceResult:
    """Run the paper's section 4 on each plant and write the report into ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Output folder (created); see the module docstring for its contents.
    plants : sequence of ``"decoupled"``, ``"coupled"``
        The plants to run every scenario on (``sim.plant``).
    processes : int, optional
        Worker processes (default ``os.cpu_count()``; 1 runs everything in this process).
    duration : float, optional
        Shortens every run to ``duration`` s (a whole number of ``sim.dt``; for tests).
    progress : callable ``(done, total, label)``, optional
        Called once per finished run; default :func:`default_progress` (a line on stderr when it
        is a terminal, nothing otherwise).
    figures : bool
        Draw the figures (the slow part of the report; tables and claims do not need them).
    extras : bool
        Make the extra runs of the soft checks of E.3 items 9 and 14.

    Returns
    -------
    ReproduceResult
    """
    t_start = time.perf_counter()
    plants = check_plants(plants)
    out = check_output_dir(out_dir, "out_dir")  # before any run
    out.mkdir(parents=True, exist_ok=True)
    progress = default_progress if progress is None else progress
    jobs = paper_jobs(plants, duration=duration, extras=extras)
    work = _Execution(jobs, out / "runs", processes=processes, progress=progress, figures=figures)
    try:
        records = work.runs()
        result = _analyse(out, plants, records, work, duration=duration, extras=extras, t_start=t_start,
                          processes=processes)
    finally:
        work.close()
    return result


def _analyse(out: Path, plants, records, work: _Execution, *, duration, extras, t_start, processes):
    """Tables, claims and the page from the finished runs (the figures come from ``work``)."""
    w = Windows.for_duration(duration)

    notes: list[str] = []
    per_plant: dict[str, dict] = {}
    outcomes: list[ClaimOutcome] = []
    tables: list[tuple[str, object]] = []
    figs: list = []
    run_rows, ee_rows, ee_diff = [], [], []
    scenarios = []
    read = work.read_back()
    for plant in plants:
        runs = {(r.job.scenario, r.job.case): read.get(r.job.name) or RunData(r) for r in records
                if r.job.plant == plant}
        t_tabs, s_tabs, full = _plant_tables(plant, runs, w, notes)
        per_plant[plant] = {"tables": t_tabs, "settle": s_tabs, "full": full}
        P = PlantRuns(plant, runs, t_tabs, s_tabs, full, w)
        outcomes += evaluate_claims(P)
        for num in ("1", "2", "3", "4"):
            if num in t_tabs:
                tables.append((f"Table {num} ({plant})", with_paper(t_tabs[num], num)))
        for num in ("1", "2", "3", "4"):
            if num in s_tabs:
                tables.append((f"Table {num}, t >= {w.settle:g} s ({plant})", with_paper(s_tabs[num], num)))
        for ctrl, tab in full.items():
            tables.append((f"Fully actuated helix, {ctrl.upper()} ({plant})", _rows_full(tab)))
        for ctrl, tab in full.items():
            try:
                rows = _rows_vs_linear(tab, runs[HELIX["full", ctrl], DISTURBED])
            except (ValueError, KeyError) as exc:
                notes.append(f"Fully actuated helix, {ctrl.upper()} ({plant}): no linear prediction ({exc}).")
                continue
            tables.append((f"Fully actuated helix, {ctrl.upper()} ({plant}): Mean against the linear closed "
                           "loop (analysis.linear)", rows))
        for run in runs.values():
            run_rows.append(_run_row(run))
            if len(run.t):
                ee_rows.append(ee_summary_row(run))
            scenarios.append((run.name, run.scenario_text))
        for scen in HELIX.values():
            i, d = runs.get((scen, IDEAL)), runs.get((scen, DISTURBED))
            if i is not None and d is not None and i.completed and d.completed:
                ee_diff += [{"plant": plant, **row} for row in ee_difference_rows(scen, i, d)]

    rendered = work.rendered()  # the figures drawn meanwhile in the worker processes
    for plant in plants:
        for (p, _), group in rendered.items():
            if p == plant:
                figs += [(f.name, (Prerendered(f), f.caption)) for f in group]

    tables.append(("End-effector error, E.2 (all runs)", ee_rows))
    if ee_diff:
        tables.append(("End-effector error difference, disturbed - ideal (E.1 statistic)", ee_diff))
    tables.append(("Runs", run_rows))

    hard = {}
    for plant in plants:
        h = [c for c in outcomes if c.plant == plant and c.part == HARD]
        hard[plant] = (sum(c.holds == "yes" for c in h), len(h))

    wall_runs = sum(r.wall_time_s for r in records)
    summary = [(f"aeroarm {__version__}; {len(records)} runs on the {', '.join(plants)} plant(s), "
                f"{sum(r.status == 'completed' for r in records)} completed; simulation time summed over runs "
                f"{wall_runs:.1f} s.")]
    n_proc = default_processes() if processes is None else int(processes)
    summary.append(f"Wall time of the runs, figures and analysis up to this page: "
                   f"{time.perf_counter() - t_start:.1f} s with {n_proc} worker process(es).")
    for plant in plants:
        summary.append(f"{plant}: {hard[plant][0]} of {hard[plant][1]} hard claim parts hold.")
    sections = [
        ("Summary", "\n\n".join(summary)),
        ("Findings", _findings(plants, outcomes, records, hard)),
        ("Method", _method_text(plants, w, duration, extras, n_proc)),
        ("Tables 1-4: which runs", _arm_source_text(plants, per_plant)),
    ]
    if notes:
        sections.append(("Notes", "\n\n".join(notes)))

    claims = [Claim(c.id, ("(soft) " if c.part == SOFT else "") + c.claim, c.measured, c.check, c.holds, c.plant)
              for c in outcomes]
    write_table([c.as_row() for c in outcomes], out / "claims")
    index = render_report(out, title=TITLE, sections=sections, tables=tables, figures=figs, claims=claims,
                          scenarios=scenarios, version=__version__, dpi=DPI)
    wall = time.perf_counter() - t_start
    result = ReproduceResult(index, out, tuple(outcomes), hard, wall, tuple(records))
    _write_json(out / "reproduce.json", result)
    return result


def _write_json(path: Path, r: ReproduceResult) -> None:
    data = {
        "aeroarm_version": __version__,
        "wall_time_s": round(r.wall_time_s, 3),
        "hard_claims": {p: {"hold": h, "total": n} for p, (h, n) in r.hard.items()},
        "claims": [c.as_row() for c in r.claims],
        "runs": [{"run": x.job.name, "status": x.status, "message": x.message, "wall_time_s": round(x.wall_time_s, 3),
                  "t_end": x.t_end} for x in r.runs],
    }
    atomic_write_text(path, json.dumps(data, indent=2) + "\n")


# -- entry point ------------------------------------------------------------------------------------
PLANT_CHOICES = ("decoupled", "coupled", "both")


def plants_of(plant: str) -> tuple[str, ...]:
    """``"both"`` -> both plants; ``"decoupled"`` / ``"coupled"`` -> that one."""
    if plant not in PLANT_CHOICES:
        raise ConfigError("--plant", plant, f"one of {', '.join(PLANT_CHOICES)}")
    return PLANTS if plant == "both" else (plant,)


def main_reproduce(out: str | Path, plant: str = "both", *, processes: int | None = None,
                   duration: float | None = None) -> int:
    """Entry point of ``aeroarm reproduce --out DIR [--plant decoupled|coupled|both]``.

    Prints where the report is and how many hard claims hold per plant; returns 0 when every run
    completed (claims that do not hold are results, reported on the page), 1 when a run ended early.
    """
    res = reproduce(out, plants=plants_of(plant), processes=processes, duration=duration)
    print(f"report: {res.index_html}")
    for p, (held, total) in res.hard.items():
        failed = sorted({c.id for c in res.claims if c.plant == p and c.part == HARD and c.holds == "no"},
                        key=lambda s: int(s) if s.isdigit() else 0)
        tail = f" (not holding: {', '.join(failed)})" if failed else ""
        print(f"{p}: {held} of {total} hard claims hold{tail}")
    bad = [r for r in res.runs if r.status != "completed"]
    for r in bad:
        print(f"run {r.job.name} ended early: {r.status} ({r.message})")
    print(f"wall time {res.wall_time_s:.1f} s")
    return 0 if not bad else 1
