"""Many runs of one scenario: per-run parameter values, run in threads of one process.

:func:`run_batch` builds each variation of a scenario (the scenario file's keys, as ``--set`` writes
them: ``platform.uav.mass``, ``disturbances.0.scale``, ``initial.position.2``, ``seed``, a gain) and runs
them on the compiled engine in a pool of threads. The loop's kernel releases the GIL, so the runs go in
parallel on the cores; each run owns its arrays, so its result does not depend on the thread count or the
order in which the runs finish (tests check both, bit for bit). The Python engine runs a batch too, one
run at a time in effect (it holds the GIL).

What comes back: per run, the status, the message and the summary's metrics (:func:`summarize`: position
and end-effector error mean, max and 95th percentile, attitude error, saturated fraction, peak rotor
thrust and joint torque), as arrays over the runs; and, on request, each run's log written as
``run_00042.parquet`` into a folder as it finishes (decimated to every ``log_every``-th row), never all
held in memory.
"""

from __future__ import annotations

import math
import os
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from .errors import ConfigError
from .scenarios.build import load_and_build, run_built, summarize


@dataclass
class BatchResult:
    """The runs of a batch, in the order of their parameters.

    statuses, messages : one per run
    t_end : (N,) [s] where each run ended
    metrics : name -> (N,) float array (NaN where a run's metric is null; ``metrics_null_reasons`` of
        its summary says why)
    summaries : each run's summary (the ``summary.json`` of a single run)
    logs : the log files written (``log_dir``), or empty
    """

    statuses: list[str]
    messages: list[str]
    t_end: np.ndarray
    metrics: dict[str, np.ndarray]
    summaries: list[dict]
    logs: list[Path] = field(default_factory=list)
    wall_s: float = 0.0

    def __len__(self) -> int:
        return len(self.statuses)


def _format(value) -> str:
    """A parameter value as ``--set`` reads it (YAML): floats with all their digits."""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_format(v) for v in value) + "]"
    return str(value)


def variations(params: Mapping[str, Sequence], n_runs: int | None = None) -> list[list[str]]:
    """Per-run overrides (``key=value``) from per-run values: ``{"platform.uav.mass": [7.0, 7.5], "seed":
    [1, 2]}`` gives two runs. Every array must have the same length (or ``n_runs``) and finite values;
    an error names the parameter and the run index."""
    if not params:
        if n_runs is None:
            raise ConfigError("params", {}, "at least one parameter with per-run values, or n_runs")
        return [[] for _ in range(int(n_runs))]
    lengths = {}
    for key, vals in params.items():
        if isinstance(vals, (str, bytes)) or not hasattr(vals, "__len__"):
            raise ConfigError(f"params.{key}", vals, "a sequence of per-run values")
        lengths[key] = len(vals)
    n = int(n_runs) if n_runs is not None else next(iter(lengths.values()))
    for key, k in lengths.items():
        if k != n:
            raise ConfigError(f"params.{key}", f"{k} values", f"{n} values, one per run (as "
                              f"{'n_runs' if n_runs is not None else next(iter(lengths))})")
    out = [[] for _ in range(n)]
    for key, vals in params.items():
        for i, v in enumerate(vals):
            arr = np.asarray(v)
            if arr.dtype.kind in "fc" and not np.all(np.isfinite(arr)):
                raise ConfigError(f"params.{key}[{i}]", v, "a finite value (run index %d)" % i)
            out[i].append(f"{key}={_format(v)}")
    return out


def _metric_arrays(summaries: list[dict]) -> dict[str, np.ndarray]:
    keys: list[str] = []
    for s in summaries:
        for k, v in s["metrics"].items():
            if k not in keys and (v is None or isinstance(v, (int, float))):
                keys.append(k)
    return {k: np.array([np.nan if s["metrics"].get(k) is None else float(s["metrics"][k]) for s in summaries])
            for k in keys}


def run_batch(scenario, params: Mapping[str, Sequence] | None = None, *, overrides: Sequence[str] = (),
              n_runs: int | None = None, threads: int | None = None, log_dir: str | Path | None = None,
              log_every: int = 1) -> BatchResult:
    """Run ``scenario`` (a library name, a file or a mapping) once per set of parameter values.

    Parameters
    ----------
    params : per-run values by scenario key (:func:`variations`); ``overrides`` apply to every run.
    threads : the thread count (default: the cores, at most the runs).
    log_dir : if given, each run's log is written there as it finishes (``run_<index>.parquet``), every
        ``log_every``-th row.
    """
    if not isinstance(log_every, int) or log_every < 1:
        raise ConfigError("log_every", log_every, "a positive integer (keep every log_every-th row)")
    per_run = variations(params or {}, n_runs)
    n = len(per_run)
    if n == 0:
        raise ConfigError("params", "0 runs", "at least one run")

    def build(i: int):  # a bad variation: its error names the run index
        try:
            return load_and_build(scenario, [*overrides, *per_run[i]])
        except ConfigError as exc:
            raise ConfigError(f"run {i}: {exc.field}", exc.value, exc.expected) from None

    first = [build(0)]  # (a scenario that does not build fails before any run)
    out_dir = None
    if log_dir is not None:
        out_dir = Path(log_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
    threads = max(1, min(int(threads or os.cpu_count() or 1), n))
    width = max(5, len(str(n - 1)))

    def one(i: int):
        b = first.pop() if i == 0 else build(i)
        t0 = time.perf_counter()
        res = run_built(b)
        wall = time.perf_counter() - t0
        summary = summarize(res, wall, b)
        path = None
        if out_dir is not None:
            if log_every > 1:
                res.columns = {k: v[::log_every].copy() for k, v in res.columns.items()}
            path = out_dir / f"run_{i:0{width}d}.parquet"
            tmp = path.with_suffix(".parquet.partial")
            res.save_parquet(tmp)
            os.replace(tmp, path)
        return res.status, res.message, res.t_end, summary, path

    t0 = time.perf_counter()
    if threads == 1:
        results = [one(i) for i in range(n)]
    else:
        with ThreadPoolExecutor(max_workers=threads) as pool:
            results = list(pool.map(one, range(n)))
    wall = time.perf_counter() - t0
    summaries = [r[3] for r in results]
    return BatchResult([r[0] for r in results], [r[1] for r in results], np.array([r[2] for r in results]),
                       _metric_arrays(summaries), summaries, [r[4] for r in results if r[4] is not None], wall)


def _scalar_metrics(summary: dict) -> dict[str, float]:
    """The summary's scalar metrics as floats (NaN for a null one); lists (``joint_limit_samples``) left out."""
    return {k: (math.nan if v is None else float(v)) for k, v in summary["metrics"].items()
            if v is None or (isinstance(v, (int, float)) and not isinstance(v, bool))}


def run_rows(runs: Sequence[tuple[int, object, Sequence]], *, threads: int | None = None, on_row=None,
             invalid_as_status: bool = False) -> list[dict]:
    """Run an explicit list of ``(index, scenario, overrides)`` in a pool of threads; one row per run.

    A row is ``{"run": index, "status", "message", "t_end", "wall_s", "metrics": {name: float}}``
    (the summary's scalar metrics, NaN where null). ``on_row(row)`` is called in the calling thread as
    each run finishes (in the order they finish); the rows come back in the order of ``runs``. A run
    whose overrides do not build raises its :class:`ConfigError` (field prefixed ``run <index>:``), or
    with ``invalid_as_status`` gives a row with status ``invalid``, the error as its message and no
    metrics. As in :func:`run_batch`, a run's result does not depend on the thread count."""
    items = list(runs)

    def one(item):
        index, scenario, extra = item
        try:
            b = load_and_build(scenario, list(extra))
        except ConfigError as exc:
            if not invalid_as_status:
                raise ConfigError(f"run {index}: {exc.field}", exc.value, exc.expected) from None
            return {"run": int(index), "status": INVALID, "message": str(exc).splitlines()[0],
                    "t_end": math.nan, "wall_s": 0.0, "metrics": {}}
        t0 = time.perf_counter()
        res = run_built(b)
        wall = time.perf_counter() - t0
        return {"run": int(index), "status": res.status, "message": res.message, "t_end": float(res.t_end),
                "wall_s": wall, "metrics": _scalar_metrics(summarize(res, wall, b))}

    if not items:
        return []
    threads = max(1, min(int(threads or os.cpu_count() or 1), len(items)))
    out: dict[int, dict] = {}
    if threads == 1:
        for pos, item in enumerate(items):
            out[pos] = one(item)
            if on_row is not None:
                on_row(out[pos])
    else:
        pool = ThreadPoolExecutor(max_workers=threads)
        try:
            futures = {pool.submit(one, item): pos for pos, item in enumerate(items)}
            for fut in as_completed(futures):
                out[futures[fut]] = fut.result()
                if on_row is not None:
                    on_row(out[futures[fut]])
        finally:  # on an error or Ctrl-C: the runs not started are dropped, those going finish
            pool.shutdown(wait=False, cancel_futures=True)
    return [out[pos] for pos in range(len(items))]


#: The status of a run whose parameters the scenario refuses (:func:`run_rows` with ``invalid_as_status``).
INVALID = "invalid"

__all__ = ["BatchResult", "INVALID", "run_batch", "run_rows", "variations"]
