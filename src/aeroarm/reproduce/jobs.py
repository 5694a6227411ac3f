"""The runs of the paper's section 4 and their execution over processes.

Every run is a library scenario (spec Part 2 Table D) with a few ``--set`` overrides:

- ``disturbed``: the library file as it is (Table D ``dist`` + ``uncertain``);
- ``ideal``: the same file with ``disturbances: []`` and no uncertainty (identical references,
  initial state and seed, E.1);
- ``disturbed-scale2``: every ``sinusoid`` disturbance at ``scale: 2`` (E.3 item 14, soft part);
- ``ideal-rest``: the ideal run started at rest, ``helix.start: rest`` (E.3 item 9, soft);
- ``disturbed-tilt``: the disturbed run with the saturation-aware full pose, ``controller.uav_gains.lateral:
  tilt`` (beyond the paper, issue 13: the fully actuated helix);
- ``disturbed-10s``: the disturbed run's first 10 s, one turn of the helix (``sim.duration=10``; beyond the
  paper: the two end-effector-first arms beside NDOBC, the model-predictive one on the Python engine);

each on the plant ``sim.plant`` asked for, written by :func:`~aeroarm.scenarios.build.run_to_dir`
into ``runs/<scenario>__<case>__<plant>/``. A run depends only on its scenario, overrides and
seed, never on the process that runs it or on the order of completion.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import read_yaml
from ..errors import ConfigError
from ..scenarios.build import library_path, run_to_dir
from ..simulation.result import SimResult

PLANTS = ("decoupled", "coupled")

#: The helix scenarios of the paper's section 4.1: (actuation, controller) -> library name.
HELIX = {
    ("under", "ndobc"): "helix_under_ndobc",
    ("under", "asmc"): "helix_under_asmc",
    ("full", "ndobc"): "helix_full_ndobc",
    ("full", "asmc"): "helix_full_asmc",
}
#: The hover-sampling scenarios of section 4.2 (fully actuated): controller -> library name.
HOVER = {"ndobc": "hover_sampling_ndobc", "asmc": "hover_sampling_asmc"}
#: Beyond the paper (issue 13): the under-actuated helix with the end-effector-first arm (``ee_first``).
HELIX_EE_FIRST = "helix_under_ee_first"
#: ... and with the model-predictive end-effector arm (``ee_mpc``, the Python engine).
HELIX_EE_MPC = "helix_under_ee_mpc"

IDEAL, DISTURBED = "ideal", "disturbed"
DISTURBED_SCALE2 = "disturbed-scale2"
IDEAL_REST = "ideal-rest"
DISTURBED_TILT = "disturbed-tilt"
TILT_OVERRIDES = ("controller.uav_gains.lateral=tilt",)
DISTURBED_10S = "disturbed-10s"
SHORT_S = 10.0  # s, the duration of the disturbed-10s case (a shorter ``duration`` of paper_jobs shortens it too)
SHORT_OVERRIDES = (f"sim.duration={SHORT_S!r}",)
#: The runs of the section "Beyond the paper" that the paper's runs do not already give, and the plants they
#: are made on: the end-effector-first arm on the disturbed under-actuated helix (both plants), and the fully
#: actuated disturbed NDOBC helix with the saturation-aware full pose on the coupled plant, where the paper's
#: level run loses yaw at the lateral demand peaks (on the decoupled plant it holds yaw within 0.02 deg and
#: claims 14-16 hold); each beside the paper's disturbed run of the same scenario. Three runs, so that the
#: reproduction's wall time stays close to the paper's runs' alone (the ASMC's tilt run is docs/scenarios.md's).
#: The two end-effector-first arms side by side (issue 13: at least two approaches on the same runs): the
#: model-predictive arm runs on the Python engine only (1 to 2 s of wall time per simulated second on either plant,
#: on a loaded 2-core machine; a 30 s run on each plant would add about a minute to the reproduction), so that
#: comparison is made on the first 10 s (one turn) of the disturbed helix: NDOBC + NDOB arm, NDOBC + ee_first (both
#: compiled, about a second each) and NDOBC + ee_mpc, on each plant.
#: The model-predictive arm's runs cost about 40 s of CPU on the two plants (twice all the compiled runs of the
#: reproduction), so they are made only when asked (``reproduce(mpc=True)``, ``aeroarm reproduce --mpc``).
BEYOND_CASES = ((HELIX_EE_FIRST, DISTURBED, PLANTS), (HELIX["full", "ndobc"], DISTURBED_TILT, ("coupled",)),
                (HELIX["under", "ndobc"], DISTURBED_10S, PLANTS), (HELIX_EE_FIRST, DISTURBED_10S, PLANTS),
                (HELIX_EE_MPC, DISTURBED_10S, PLANTS))
MPC_SCENARIOS = (HELIX_EE_MPC,)
IDEAL_OVERRIDES = ("disturbances=[]", "uncertainty={}")
#: Table D ``dist.scale`` of the E.3 item 14 variant.
SCALE2 = 2.0

Progress = Callable[[int, int, str], None]


@dataclass(frozen=True)
class RunJob:
    """One run: a library scenario, a case (ideal, disturbed, ...), a plant and its overrides."""

    scenario: str
    case: str
    plant: str
    overrides: tuple[str, ...]

    @property
    def name(self) -> str:
        """The run folder's name: ``<scenario>__<case>__<plant>``."""
        return f"{self.scenario}__{self.case}__{self.plant}"


@dataclass(frozen=True)
class RunRecord:
    """A finished run: its job, folder, exit status and message, wall time [s] and simulated time [s]."""

    job: RunJob
    path: Path
    status: str
    message: str
    wall_time_s: float
    t_end: float


def _scale2_overrides(scenario: str) -> tuple[str, ...]:
    data = read_yaml(library_path(scenario))
    out = [f"disturbances.{i}.scale={SCALE2:g}" for i, d in enumerate(data.get("disturbances") or [])
           if isinstance(d, dict) and d.get("type") == "sinusoid"]
    if not out:
        raise ConfigError(f"{scenario}.disturbances", "no sinusoid", "the Table D dist.* sinusoids")
    return tuple(out)


def case_overrides(scenario: str, case: str) -> tuple[str, ...]:
    """The ``--set`` overrides that turn the library scenario into ``case``."""
    if case == DISTURBED:
        return ()
    if case == IDEAL:
        return IDEAL_OVERRIDES
    if case == DISTURBED_SCALE2:
        return _scale2_overrides(scenario)
    if case == IDEAL_REST:
        return IDEAL_OVERRIDES + ("initial.velocity=[0.0, 0.0, 0.0]",)
    if case == DISTURBED_TILT:
        return TILT_OVERRIDES
    if case == DISTURBED_10S:
        return SHORT_OVERRIDES
    raise ConfigError("case", case, f"one of {IDEAL}, {DISTURBED}, {DISTURBED_SCALE2}, {IDEAL_REST}, "
                                    f"{DISTURBED_TILT}, {DISTURBED_10S}")


def check_plants(plants: Sequence[str]) -> tuple[str, ...]:
    plants = tuple(plants)
    bad = [p for p in plants if p not in PLANTS]
    if bad or not plants:
        raise ConfigError("plants", list(plants), f"one or more of {PLANTS}")
    return tuple(dict.fromkeys(plants))


def paper_jobs(plants: Sequence[str] = PLANTS, *, duration: float | None = None,
               extras: bool = True, beyond: bool = True, mpc: bool = False) -> list[RunJob]:
    """The runs of the paper's section 4 for each plant, in a fixed order.

    Per plant: ideal and disturbed of the four helix scenarios, the two disturbed hover-sampling
    runs and, with ``extras``, the runs of the soft parts of E.3 items 9 (ASMC under-actuated
    ideal from rest) and 14 (under-actuated disturbed at ``dist.scale: 2``) and, with ``beyond``, the runs
    of the section "Beyond the paper" (:data:`BEYOND_CASES`; with ``mpc`` also those of
    :data:`MPC_SCENARIOS`, on the Python engine). ``duration`` [s] shortens every run (``sim.duration``).
    """
    plants = check_plants(plants)
    if duration is not None and not (duration > 0):
        raise ConfigError("duration", duration, "a positive number of seconds (or None: the scenarios' own)")
    cases: list[tuple[str, str]] = []
    for name in HELIX.values():
        cases += [(name, IDEAL), (name, DISTURBED)]
    for name in HOVER.values():
        cases.append((name, DISTURBED))
    if extras:
        cases.append((HELIX["under", "asmc"], IDEAL_REST))
        cases += [(HELIX["under", c], DISTURBED_SCALE2) for c in ("ndobc", "asmc")]
    jobs = []
    for plant in plants:
        mine = cases + ([(scen, case) for scen, case, on in BEYOND_CASES
                         if plant in on and (mpc or scen not in MPC_SCENARIOS)] if beyond else [])
        for scenario, case in mine:
            ov = case_overrides(scenario, case) + (f"sim.plant={plant}",)
            if duration is not None:
                d = min(duration, SHORT_S) if case == DISTURBED_10S else duration
                ov = tuple(o for o in ov if not o.startswith("sim.duration=")) + (f"sim.duration={d!r}",)
            jobs.append(RunJob(scenario, case, plant, ov))
    return jobs


def execute_kept(job: RunJob, runs_dir: str | Path) -> tuple[RunRecord, SimResult]:
    """Run one job into ``runs_dir/<job.name>/``; returns its record and its log as ``log.parquet``
    holds it (each column one contiguous array), so that the caller need not read the file back.
    Threads of one process run jobs side by side: the compiled loop releases the GIL."""
    out = Path(runs_dir) / job.name
    t0 = time.perf_counter()
    res, _ = run_to_dir(job.scenario, out, list(job.overrides))
    rec = RunRecord(job, out, res.status, res.message, time.perf_counter() - t0, float(res.t_end))
    kept = SimResult({k: np.ascontiguousarray(v) for k, v in res.columns.items()}, res.status, res.message,
                     float(res.t_end), dict(res.meta))
    return rec, kept


def execute(job: RunJob, runs_dir: str | Path) -> RunRecord:
    """Run one job into ``runs_dir/<job.name>/`` (this is what a worker process does)."""
    return execute_kept(job, runs_dir)[0]


def default_progress(done: int, total: int, label: str) -> None:
    """One line per finished run on stderr when stderr is a terminal; nothing otherwise."""
    stream = sys.stderr
    if stream is not None and hasattr(stream, "isatty") and stream.isatty():
        print(f"[{done}/{total}] {label}", file=stream, flush=True)


def default_processes() -> int:
    return max(1, os.cpu_count() or 1)


def run_jobs(jobs: Sequence[RunJob], runs_dir: str | Path, *, processes: int | None = None,
             progress: Progress | None = None) -> list[RunRecord]:
    """Run ``jobs`` over ``processes`` worker processes (default ``os.cpu_count()``; 1: in this
    process); returns the records in the order of ``jobs``. ``progress(done, total, label)`` is
    called once per finished run."""
    n = default_processes() if processes is None else int(processes)
    if n < 1:
        raise ConfigError("processes", processes, "a positive number of worker processes (or None)")
    total = len(jobs)
    records: dict[int, RunRecord] = {}

    def report(i: int, rec: RunRecord) -> None:
        records[i] = rec
        if progress is not None:
            progress(len(records), total, f"{rec.job.name}: {rec.status} in {rec.wall_time_s:.1f} s")

    if n == 1 or total <= 1:
        for i, job in enumerate(jobs):
            report(i, execute(job, runs_dir))
    else:
        with ProcessPoolExecutor(max_workers=min(n, total)) as pool:
            futures = {pool.submit(execute, job, runs_dir): i for i, job in enumerate(jobs)}
            for fut in as_completed(futures):
                report(futures[fut], fut.result())
    return [records[i] for i in range(total)]
