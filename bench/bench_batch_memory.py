"""Benchmark: the resident memory of a batch that returns metrics only (``aeroarm.batch.run_batch``).

A batch of N coupled ``helix_full_ndobc`` runs (the UAV mass varied), metrics only: the process's peak
resident set before the batch (the package, its kernels and one built run) and after it, and the growth
per run. Run by hand: ``.venv/bin/python bench/bench_batch_memory.py [--runs 1000] [--seconds 1]``.
Prints figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np

from aeroarm.batch import run_batch
from aeroarm.scenarios.build import load_and_build, run_built


def peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # (Linux: KiB)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--seconds", type=float, default=1.0, help="simulated seconds per run")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    sets = ["sim.plant=coupled", f"sim.duration={args.seconds}", "sim.log_rate=100"]
    run_built(load_and_build("helix_full_ndobc", sets))  # (kernels loaded, one run done)
    before = peak_rss_mib()
    t0 = time.perf_counter()
    res = run_batch("helix_full_ndobc", {"uncertainty.uav_mass": np.linspace(0.8, 1.2, args.runs).tolist()},
                    overrides=sets, threads=args.threads)
    wall = time.perf_counter() - t0
    after = peak_rss_mib()
    done = sum(s == "completed" for s in res.statuses)
    print(f"batch of {args.runs} coupled runs of {args.seconds:g} s, metrics only, {args.threads} threads: "
          f"{done} completed in {wall:.1f} s")
    print(f"peak resident memory: {before:.0f} MiB before the batch, {after:.0f} MiB after "
          f"({(after - before) / args.runs * 1024:.1f} KiB per run)")


if __name__ == "__main__":
    main()
