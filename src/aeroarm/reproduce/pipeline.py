"""``aeroarm reproduce``: every scenario of the paper's section 4, Tables 1-4, the claims, one page.

:func:`reproduce` runs the scenarios (:mod:`.jobs`), keeps their logs (:mod:`.data`), computes
Tables 1-4 and the end-effector statistics (:mod:`.tables`), evaluates the claims of spec Part 2
E.3 (:mod:`.claims`), draws the figures (:mod:`.figures`) and writes one self-contained page with
:func:`aeroarm.reporting.render_report`. The runs go in threads of this process and the figures in
worker processes, so that both cores draw while the runs go; each plant's tables and claims are
computed as soon as its runs are done::

    OUT/index.html                  tables, figures, claims, findings, beyond the paper, resolved scenarios
    OUT/claims.csv, OUT/claims.md   the claims (id, part, plant, holds, soft check, measured, ...)
    OUT/reproduce.json              claims, hard counts per plant, wall times
    OUT/tables/*.csv, *.md          Tables 1-4 (paper columns beside ours), E.2, runs
    OUT/figures/*.png               (and *.svg with formats=("png", "svg"))
    OUT/runs/<scenario>__<case>__<plant>/   log.parquet, scenario.yaml, summary.json
"""

from __future__ import annotations

import json
import multiprocessing as mp
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from .. import __version__, _jit
from ..config import atomic_write_text, check_output_dir
from ..errors import ConfigError
from ..metrics import UAV_STATES, joint_states, paper_table
from ..reporting import Claim, render_report, write_table
from ..reporting.page import check_figure_formats
from ..simulation.result import SimResult
from .beyond import SECTION as BEYOND_SECTION
from .beyond import TABLE_TITLE as BEYOND_TABLE
from .beyond import beyond_rows, beyond_text
from .claims import HARD, SOFT, ClaimOutcome, PlantRuns, evaluate_claims
from .data import NOMINAL_DURATION, RunData, Windows
from . import predictions
from .figures import (
    BEYOND_GROUP,
    DPI,
    FigureRun,
    FigureTask,
    Prerendered,
    RenderedFigure,
    RenderedTask,
    figure_groups,
    render_task,
)
from .jobs import (
    BEYOND_CASES,
    DISTURBED,
    HELIX,
    HOVER,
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
    execute_kept,
    paper_jobs,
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


# -- runs and figures over the workers -------------------------------------------------------------
def expected_cost(job: RunJob) -> float:
    """A rough relative wall time of a run (scheduling only): a start from rest saturates the
    allocator on the decoupled plant (bounded least squares each step). With the compiled laws,
    NDOBC and ASMC runs cost about the same (measured)."""
    return 1.6 if job.case == IDEAL_REST and job.plant == "decoupled" else 1.0


def run_order(jobs: Sequence[RunJob], groups: dict) -> list[RunJob]:
    """The order in which runs start: plant by plant (so that one plant's analysis overlaps the
    next plant's runs), and within a plant figure group by figure group (so that each group's
    figures can be drawn while later runs go on), the costliest group first; a plant's runs in no
    group (the extra runs of the soft checks) last, so that the figures of its last groups overlap
    them."""
    plants = list(dict.fromkeys(j.plant for j in jobs))
    order: list[RunJob] = []
    for plant in plants:
        mine = {k: m for k, m in groups.items() if k[0] == plant}
        grouped = sorted(mine.values(), key=lambda m: sum(expected_cost(j) for j in m), reverse=True)
        part = list({j.name: j for members in grouped  # (a run in two groups starts once)
                     for j in sorted(members, key=expected_cost, reverse=True)}.values())
        seen = {j.name for j in part}
        order += part + sorted((j for j in jobs if j.plant == plant and j.name not in seen), key=expected_cost,
                               reverse=True)
    return order


def _prepared(d: RunData) -> RunData:
    """``d`` with what its plant's analysis reads already loaded (its summary and resolved scenario,
    platform, end-effector error and, for the linear predictions, its rebuilt controllers): done
    while the other runs go. A run that cannot be read is left to the analysis, which reports it."""
    try:
        _ = d.summary, d.scenario_text, d.platform, d.ee
        job = d.record.job
        if job.case == DISTURBED and job.scenario in (HELIX["full", "ndobc"], HELIX["full", "asmc"], *HOVER.values()):
            _ = d.built  # (the linear predictions: the table beside Table 1-4's, claims 16 and 17)
    except Exception:  # noqa: BLE001 (the analysis reads it again and says what is wrong)
        pass
    return d


#: The interpreter's switch interval while the run threads go [s] (Python's default: 5 ms).
RUN_SWITCH_INTERVAL_S = 0.001


def _fork_context():
    """Fork where the platform has it: the workers start with this process's modules (Matplotlib,
    NumPy) already imported, and are started before any thread of this process."""
    return mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None


class _Execution:
    """Runs ``jobs`` and renders the figures of each group of runs as soon as its runs are done.

    With more than one worker: the runs go in threads of this process (the compiled loop releases
    the GIL), their logs kept in memory for the analysis (:func:`~aeroarm.reproduce.jobs.execute_kept`:
    no log is read back); the figures go in a pool of worker processes, started before the first
    run, each task sent the columns it draws (:class:`~aeroarm.reproduce.figures.FigureRun`). With
    the kernels off (``AEROARM_JIT=0``: the runs would hold the GIL) the runs go in that pool too and
    their logs are read back. One worker: everything in this process, one after the other.

    :meth:`runs` calls ``on_plant(plant)`` as soon as every run of a plant is done (the analysis of
    one plant overlaps the runs of the next) and returns when the last run is done; :meth:`rendered`
    waits for the figures and closes the pool.
    """

    def __init__(self, jobs: Sequence[RunJob], runs_dir: Path, *, processes: int | None, progress: Progress,
                 figures: bool, formats: tuple[str, ...] = ("png",)):
        n = default_processes() if processes is None else int(processes)
        if n < 1:
            raise ConfigError("processes", processes, "a positive number of worker processes (or None)")
        self.jobs = list(jobs)
        self.runs_dir = runs_dir
        self.progress = progress
        self.formats = tuple(formats)
        self.groups = figure_groups(self.jobs) if figures else {}
        self.n = min(n, max(len(self.jobs), 1))
        #: Finished runs (name -> RunData), for the analysis.
        self.data: dict[str, RunData] = {}
        self._rendered: dict[tuple[str, str], list[RenderedFigure]] = {}
        self._renders: dict = {}  # future -> (plant, group), until collected
        self._pool: ProcessPoolExecutor | None = None
        self._threads: ThreadPoolExecutor | None = None

    def runs(self, on_plant=None) -> list[RunRecord]:
        jobs, total = self.jobs, len(self.jobs)
        pending = dict(self.groups)
        left: dict[str, set[str]] = {}
        for j in jobs:
            left.setdefault(j.plant, set()).add(j.name)
        records: dict[str, RunRecord] = {}

        def finished(rec: RunRecord, result: SimResult | None) -> None:
            records[rec.job.name] = rec
            self.data[rec.job.name] = _prepared(RunData(rec, result))
            self.progress(len(records), total, f"{rec.job.name}: {rec.status} in {rec.wall_time_s:.1f} s")
            for key, members in list(pending.items()):
                if all(j.name in records for j in members):
                    del pending[key]
                    task = FigureTask(key[0], key[1], tuple(FigureRun(self.data[j.name], columns=key[1] != BEYOND_GROUP)
                                                            for j in members))
                    if self._pool is None:
                        self._collect(key, render_task(task, formats=self.formats))
                    else:
                        self._renders[self._pool.submit(render_task, task, formats=self.formats)] = key
            left[rec.job.plant].discard(rec.job.name)
            if not left[rec.job.plant] and on_plant is not None:
                self._collect_done()  # (the lumped disturbances the workers computed, for the claims)
                on_plant(rec.job.plant)

        todo = run_order(jobs, self.groups)
        if self.n == 1:
            for job in todo:
                finished(*execute_kept(job, self.runs_dir))
            return [records[j.name] for j in jobs]
        self._pool = ProcessPoolExecutor(max_workers=self.n, mp_context=_fork_context())
        self._pool.submit(int).result()  # (the workers start now: before the threads below)
        if _jit.ENABLED:
            # Every kernel loaded (from the cache) in this thread first: Kernel.get sets up the cache
            # folder and numba.config.CACHE_DIR, which two threads getting their first kernel at once
            # can race on (and then compile everything into a fresh temporary folder).
            for kernel in _jit.kernels().values():
                kernel.get()
            self._threads = ThreadPoolExecutor(max_workers=self.n, thread_name_prefix="aeroarm-run")
            # A run thread takes the GIL back between chunks of its loop; while this thread analyses
            # and sends figures, it would wait up to the switch interval (5 ms) each time.
            interval = sys.getswitchinterval()
            sys.setswitchinterval(min(interval, RUN_SWITCH_INTERVAL_S))
            try:
                sims = {self._threads.submit(execute_kept, job, self.runs_dir): job for job in todo}
                for fut in as_completed(sims):
                    finished(*fut.result())
            finally:
                sys.setswitchinterval(interval)
        else:
            sims = {self._pool.submit(execute, job, self.runs_dir): job for job in todo}
            for fut in as_completed(sims):
                finished(fut.result(), None)
        return [records[j.name] for j in jobs]

    def _collect(self, key: tuple[str, str], done: RenderedTask) -> None:
        """A group's figures, and the lumped disturbances their worker computed, given to the runs'
        RunData that have none yet (the same function of the same columns: the claims read them)."""
        self._rendered[key] = done.figures
        for name, lumped in done.lumped.items():
            self.data[name].__dict__.setdefault("lumped", lumped)

    def _collect_done(self) -> None:
        for fut in [f for f in self._renders if f.done()]:
            self._collect(self._renders.pop(fut), fut.result())

    def rendered(self) -> dict[tuple[str, str], list[RenderedFigure]]:
        try:
            for fut in list(self._renders):
                self._collect(self._renders.pop(fut), fut.result())
        finally:
            self.close()
        return {k: self._rendered[k] for k in self.groups}

    def close(self) -> None:
        if self._threads is not None:
            self._threads.shutdown(wait=True, cancel_futures=True)
            self._threads = None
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
            "max rotor thrust [N]": m.get("max_thrust_N", m.get("max_rotor_thrust_N"))}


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
              extras: bool = True, formats: Sequence[str] | str = ("png",), beyond: bool = True,
              mpc: bool = False) -> ReproduceResult:
    """Run the paper's section 4 on each plant and write the report into ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Output folder (created); see the module docstring for its contents.
    plants : sequence of ``"decoupled"``, ``"coupled"``
        The plants to run every scenario on (``sim.plant``).
    processes : int, optional
        Workers (default ``os.cpu_count()``): threads for the runs, processes for the figures;
        1 runs everything in this process.
    duration : float, optional
        Shortens every run to ``duration`` s (a whole number of ``sim.dt``; for tests).
    progress : callable ``(done, total, label)``, optional
        Called once per finished run; default :func:`default_progress` (a line on stderr when it
        is a terminal, nothing otherwise).
    figures : bool
        Draw the figures (the slow part of the report; tables and claims do not need them).
    extras : bool
        Make the extra runs of the soft checks of E.3 items 9 and 14.
    formats : ``("png",)`` or ``("png", "svg")`` (or ``"png,svg"``)
        The figure files written into ``figures/``: PNG (the page embeds it) and, when asked, SVG
        (it costs about as much again to render).
    beyond : bool
        Make the runs of the section "Beyond the paper" (:mod:`.beyond`) and write that section.
    mpc : bool
        In that section, also the model-predictive arm ``ee_mpc`` beside ``ee_first`` (Python engine: about
        40 s of CPU more on the two plants).

    Returns
    -------
    ReproduceResult
    """
    t_start = time.perf_counter()
    plants = check_plants(plants)
    formats = check_figure_formats(formats)
    out = check_output_dir(out_dir, "out_dir")  # before any run
    out.mkdir(parents=True, exist_ok=True)
    progress = default_progress if progress is None else progress
    jobs = paper_jobs(plants, duration=duration, extras=extras, beyond=beyond, mpc=mpc)
    w = Windows.for_duration(duration)
    work = _Execution(jobs, out / "runs", processes=processes, progress=progress, figures=figures, formats=formats)
    parts: dict[str, _PlantPart] = {}
    try:
        records = work.runs(on_plant=lambda plant: parts.__setitem__(
            plant, _analyse_plant(plant, [r for r in jobs if r.plant == plant], work.data, w)))
        result = _write_report(out, plants, records, parts, work, w, duration=duration, extras=extras,
                               t_start=t_start, processes=processes, formats=formats)
    finally:
        work.close()
    return result


@dataclass
class _PlantPart:
    """The analysis of one plant's runs: its tables, claims, notes and rows of the shared tables."""

    tables: list
    per_plant: dict
    outcomes: list
    notes: list
    run_rows: list
    ee_rows: list
    ee_diff: list
    scenarios: list
    beyond: list


def _analyse_plant(plant: str, jobs: Sequence[RunJob], data: dict[str, RunData], w: Windows) -> _PlantPart:
    """Tables, claims and rows of one plant from its finished runs (``data``: name -> RunData)."""
    notes: list[str] = []
    tables: list[tuple[str, object]] = []
    run_rows, ee_rows, ee_diff, scenarios = [], [], [], []
    runs = {(j.scenario, j.case): data[j.name] for j in jobs}
    t_tabs, s_tabs, full = _plant_tables(plant, runs, w, notes)
    per_plant = {"tables": t_tabs, "settle": s_tabs, "full": full}
    P = PlantRuns(plant, runs, t_tabs, s_tabs, full, w)
    outcomes = evaluate_claims(P)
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
    made = set(runs) & {(scen, case) for scen, case, _ in BEYOND_CASES}
    beyond = beyond_rows(plant, runs) if made else []  # (reproduce(beyond=False): none)
    return _PlantPart(tables, per_plant, outcomes, notes, run_rows, ee_rows, ee_diff, scenarios, beyond)


def _write_report(out: Path, plants, records, parts: dict[str, _PlantPart], work: _Execution, w: Windows, *,
                  duration, extras, t_start, processes, formats) -> ReproduceResult:
    """The page, claims and JSON from the plants' analyses (the figures come from ``work``)."""
    notes = [n for p in plants for n in parts[p].notes]
    per_plant = {p: parts[p].per_plant for p in plants}
    outcomes: list[ClaimOutcome] = [c for p in plants for c in parts[p].outcomes]
    tables: list[tuple[str, object]] = [t for p in plants for t in parts[p].tables]
    run_rows = [r for p in plants for r in parts[p].run_rows]
    ee_rows = [r for p in plants for r in parts[p].ee_rows]
    ee_diff = [r for p in plants for r in parts[p].ee_diff]
    scenarios = [x for p in plants for x in parts[p].scenarios]
    beyond = [r for p in plants for r in parts[p].beyond]
    figs: list = []

    rendered = work.rendered()  # the figures drawn meanwhile in the worker processes
    for plant in plants:
        for (p, _), group in rendered.items():
            if p == plant:
                figs += [(f.name, (Prerendered(f), f.caption)) for f in group]

    if beyond:
        tables.append((BEYOND_TABLE, beyond))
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
    if beyond:
        sections.append((BEYOND_SECTION, beyond_text(beyond)))
    if notes:
        sections.append(("Notes", "\n\n".join(notes)))

    claims = [Claim(c.id, ("(soft) " if c.part == SOFT else "") + c.claim, c.measured, c.check, c.holds, c.plant)
              for c in outcomes]
    write_table([c.as_row() for c in outcomes], out / "claims")
    index = render_report(out, title=TITLE, sections=sections, tables=tables, figures=figs, claims=claims,
                          scenarios=scenarios, version=__version__, dpi=DPI, formats=formats)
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
                   duration: float | None = None, formats: Sequence[str] | str = ("png",), mpc: bool = False) -> int:
    """Entry point of ``aeroarm reproduce --out DIR [--plant decoupled|coupled|both]``.

    Prints where the report is and how many hard claims hold per plant; returns 0 when every run
    completed (claims that do not hold are results, reported on the page), 1 when a run ended early.
    ``formats``: the figure files, as :func:`reproduce` takes them.
    """
    res = reproduce(out, plants=plants_of(plant), processes=processes, duration=duration, formats=formats, mpc=mpc)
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
