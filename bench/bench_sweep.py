"""Benchmark: the library sweep ``paper_robustness`` (6 cases x 1000 draws of 30 s runs on the coupled
plant), beside the batch engine's own ceiling on the same runs.

- the sweep: ``aeroarm.sweep.run_sweep`` on a copy of the SPEC with ``--samples`` draws per case (the
  whole SPEC with ``--samples 1000``), all cores (``--workers``), written to a temporary folder: runs per
  second and plant steps per second, and the time the whole 6000-run sweep would take at that rate;
- the ceiling: the same runs through ``aeroarm.batch.run_rows`` alone (no SPEC checks, chunk files,
  progress or report), in the same threads.

Run by hand: ``.venv/bin/python bench/bench_sweep.py [--samples 20] [--workers 2]``. Asserts nothing.
"""

from __future__ import annotations

import argparse
import os
import re
import tempfile
import time
from pathlib import Path

from aeroarm.batch import run_rows
from aeroarm.sweep.run import run_sweep
from aeroarm.sweep.spec import LIBRARY_DIR, load_sweep


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=20, help="draws per case (the library SPEC has 1000)")
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    args = ap.parse_args()
    text = (LIBRARY_DIR / "paper_robustness.yaml").read_text()
    full = load_sweep("paper_robustness")
    text = re.sub(r"^samples: \d+", f"samples: {args.samples}", text, flags=re.M)
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "spec.yaml"
        spec.write_text(text)
        sweep = load_sweep(spec)
        steps = sum(round(30.0 / 0.001) for _ in range(sweep.n_runs))  # every library case: 30 s at dt 1 ms
        run_rows([(r.index, r.scenario, r.overrides) for r in map(sweep.run, range(6))], threads=args.workers)  # warm
        t0 = time.perf_counter()
        run_sweep(spec, Path(tmp) / "out", workers=args.workers)
        wall = time.perf_counter() - t0
        t0 = time.perf_counter()
        run_rows([(r.index, r.scenario, r.overrides) for r in map(sweep.run, range(sweep.n_runs))],
                 threads=args.workers, invalid_as_status=True)
        ceiling = time.perf_counter() - t0
    n = sweep.n_runs
    print(f"paper_robustness, {args.samples} draws per case: {n} runs of 30 s on {args.workers} worker(s)")
    print(f"  sweep   {wall:8.1f} s  {n / wall:6.2f} runs/s  {steps / wall:10.3g} steps/s  "
          f"-> {full.n_runs} runs in {full.n_runs / (n / wall) / 60:.1f} min")
    print(f"  ceiling {ceiling:8.1f} s  {n / ceiling:6.2f} runs/s  {steps / ceiling:10.3g} steps/s  "
          f"(batch.run_rows alone; sweep / ceiling {wall / ceiling:.2f})")


if __name__ == "__main__":
    main()
