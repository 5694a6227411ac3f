"""Benchmark: the library sweep ``paper_robustness`` (6 cases x 1000 draws of 30 s runs on the coupled
plant), against the time its runs' kernels alone need: where a sweep's time goes.

Measured on a copy of the SPEC with ``--samples`` draws per case, ``--workers`` threads:

- the sweep: ``aeroarm.sweep.run_sweep`` into a temporary folder: wall time, runs and plant steps per
  second, the process's CPU time per run; the SPEC's checks (``load_sweep``: every case, grid point
  and extreme draw built once) timed on their own, because they are paid once per sweep, not per run;
- the kernel: every call of the compiled loop's kernel (``RUN_CHUNK``) timed in its thread (CPU time,
  ``time.thread_time``) during the sweep; their sum is the kernel time of the sweep's runs, and the
  sum over ``--workers`` cores is the **kernel-time bound**: no sweep on that many cores can be faster.
  The kernel calls' wall time summed over the threads, over the span from the first call to the end of
  the last, is the mean number of kernels running at once (``--workers`` at best: the threads never wait for each
  other); unlike a wall-time throughput it holds on a busy host too;
- the projection of the whole SPEC (6000 runs): the checks once, plus the per-run wall time times the
  runs; the same from CPU time (what the machine would give with nothing else running on it, its cores
  busy with this sweep alone); each as a ratio to the kernel-time bound;
- the batch alone (``aeroarm.batch.run_rows``, no SPEC checks, chunk files or progress) on the same runs,
  on 1 thread and on ``--workers`` threads: the ratio of their throughputs is the parallelism the
  threads achieve (2.0 on 2 cores is all of it);
- the report that ``aeroarm sweep`` writes at the end (``sweep_report``), on a table of the whole SPEC's
  size (the measured rows repeated to 6000, so that its bootstraps and figures have the real counts).

The host's load average is printed before and after: the wall figures are only the machine's when
nothing else runs (``uptime``); the CPU figures hold also on a busy host.

Run by hand: ``.venv/bin/python bench/bench_sweep.py [--samples 10] [--workers 2]``. Asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import tempfile
import threading
import time
from pathlib import Path

from aeroarm.batch import run_rows
from aeroarm.simulation import compiled
from aeroarm.sweep.report import sweep_report
from aeroarm.sweep.run import MANIFEST, RESULTS, SPEC_COPY, run_sweep
from aeroarm.sweep.spec import LIBRARY_DIR, load_sweep


class KernelClock:
    """Times every call of the compiled loop's kernel in the calling thread: its CPU seconds (``cpu_s``) and
    its wall seconds (``wall_s``, summed over the threads: over the span from the first call's start to the
    last one's end, the mean number of kernels running at once, ``workers`` when nothing else runs)."""

    def __init__(self):
        self.cpu_s = 0.0
        self.wall_s = 0.0
        self.calls = 0
        self.first = self.last = None  # perf_counter of the first call's start and the last one's end
        self._lock = threading.Lock()
        self._get = compiled.RUN_CHUNK.get

    def __enter__(self):
        def timed_get():
            fn = self._get()

            def call(*args):
                t0, w0 = time.thread_time(), time.perf_counter()
                try:
                    return fn(*args)
                finally:
                    dt, dw = time.thread_time() - t0, time.perf_counter() - w0
                    with self._lock:
                        self.cpu_s += dt
                        self.wall_s += dw
                        self.calls += 1
                        self.first = w0 if self.first is None else min(self.first, w0)
                        self.last = w0 + dw if self.last is None else max(self.last, w0 + dw)
            return call

        compiled.RUN_CHUNK.get = timed_get
        return self

    def __exit__(self, *exc):
        del compiled.RUN_CHUNK.get  # the class's method again


def time_report(out: Path, folder: Path, full) -> float:
    """Seconds of ``sweep_report`` on ``out``'s rows repeated to ``full``'s run count (runs renumbered)."""
    import numpy as np
    import pyarrow as pa
    import pyarrow.parquet as pq

    t = pq.read_table(out / RESULTS)
    t = t.take(pa.array(np.resize(np.arange(t.num_rows), full.n_runs)))
    t = t.set_column(0, "run", pa.array(np.arange(full.n_runs)))
    folder.mkdir()
    pq.write_table(t, folder / RESULTS)
    (folder / SPEC_COPY).write_text(full.text)
    (folder / MANIFEST).write_text(json.dumps({"name": full.spec.name, "runs": full.n_runs}))
    t0 = time.perf_counter()
    sweep_report(folder)
    return time.perf_counter() - t0


def load() -> str:
    return "load average " + ", ".join(f"{x:.1f}" for x in os.getloadavg()) + f" on {os.cpu_count()} cores"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=10, help="draws per case (the library SPEC has 1000)")
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    args = ap.parse_args()
    full = load_sweep("paper_robustness")
    duration = 30.0  # s, every library case (dt 1 ms)
    text = re.sub(r"^samples: \d+", f"samples: {args.samples}", (LIBRARY_DIR / "paper_robustness.yaml").read_text(),
                  flags=re.M)
    print(f"before: {load()}")
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "spec.yaml"
        spec.write_text(text)
        t0, c0 = time.perf_counter(), time.process_time()
        sweep = load_sweep(spec)
        checks, checks_cpu = time.perf_counter() - t0, time.process_time() - c0
        n = sweep.n_runs
        items = [(r.index, r.scenario, r.overrides) for r in map(sweep.run, range(n))]
        run_rows(items[:: args.samples], threads=args.workers)  # warm: kernels loaded, one run of each case
        with KernelClock() as kc:
            t0, c0 = time.perf_counter(), time.process_time()
            run_sweep(spec, Path(tmp) / "out", workers=args.workers)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        report = time_report(Path(tmp) / "out", Path(tmp) / "full", full)
        batch = {}
        for threads in sorted({1, args.workers}):
            t0 = time.perf_counter()
            rows = run_rows(items, threads=threads, invalid_as_status=True)
            batch[threads] = time.perf_counter() - t0
    print(f"after:  {load()}")
    steps = n * round(duration / 0.001)
    per_run = (wall - checks) / n  # s of wall time per run, the checks aside
    proj = checks + full.n_runs * per_run
    proj_cpu = checks_cpu + full.n_runs * (cpu - checks_cpu) / n / args.workers
    bound = full.n_runs * kc.cpu_s / n / args.workers
    completed = sum(r["status"] == "completed" for r in rows)
    print(f"paper_robustness, {args.samples} draws per case: {n} runs of {duration:g} s ({completed} completed) on "
          f"{args.workers} worker(s)")
    print(f"  sweep   {wall:8.1f} s  {n / wall:6.2f} runs/s  {steps / wall:10.3g} steps/s  (SPEC checks {checks:.1f} s "
          f"of it); CPU {(cpu - checks_cpu) / n * 1e3:.0f} ms/run after the checks")
    print(f"  kernel  {kc.cpu_s / n * 1e3:8.0f} ms CPU/run ({kc.calls / n:.1f} calls/run): {duration * n / kc.cpu_s:.1f}x "
          f"real time; {100 * kc.cpu_s / (cpu - checks_cpu):.1f} % of the sweep's CPU time after its checks; "
          f"{kc.wall_s / (kc.last - kc.first):.2f} kernels running at once (of {args.workers})")
    print(f"  -> {full.n_runs} runs: {proj / 60:.1f} min (wall rate), {proj_cpu / 60:.1f} min (CPU rate, the cores "
          f"to itself); kernel-time bound {bound / 60:.1f} min (x {proj / bound:.2f} wall, x {proj_cpu / bound:.2f} CPU)")
    print(f"  report  {report:8.1f} s for a table of {full.n_runs} rows (aeroarm sweep writes it at the end)")
    w = args.workers
    line = f"  batch   run_rows alone: {n / batch[1]:.2f} runs/s on 1 thread"
    if w != 1:
        line += (f", {n / batch[w]:.2f} runs/s on {w} threads: {w}-thread / 1-thread throughput "
                 f"{batch[1] / batch[w]:.2f}; sweep / batch on {w} threads {wall / batch[w]:.2f}")
    print(line)


if __name__ == "__main__":
    main()
