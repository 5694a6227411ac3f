"""Benchmark: wall time of ``aeroarm reproduce --plant both`` (issue target: 60 s on 2 cores), beside
the Pinocchio floor measured in the same run (four ``aba`` calls per 1 ms step, the plant's least
possible work), so that figures taken on a host of another speed compare as ratios.

Prints the wall time, the runs' summed wall time (how the CPU time splits between the runs and the
figures and analysis), the floor before and after (the host's drift during the run), and the wall
time divided by the floor.

Run by hand: ``.venv/bin/python bench/bench_reproduce.py [--processes 2] [--keep DIR]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from bench_plant import bench_floor  # noqa: E402

from aeroarm.reproduce import reproduce  # noqa: E402

TARGET_S = 60.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--processes", type=int, default=None, help="worker processes (default: all cores)")
    ap.add_argument("--keep", type=Path, default=None, help="write the reproduction here (default: a temp dir)")
    args = ap.parse_args()
    floor_before = statistics.median(bench_floor(5.0, 4) for _ in range(3))
    with tempfile.TemporaryDirectory() as tmp:
        out = args.keep or Path(tmp) / "rep"
        t0 = time.perf_counter()
        res = reproduce(out, plants=("decoupled", "coupled"), processes=args.processes, progress=lambda *a: None)
        wall = time.perf_counter() - t0
    floor_after = statistics.median(bench_floor(5.0, 4) for _ in range(3))
    floor = 0.5 * (floor_before + floor_after)
    runs = sum(r.wall_time_s for r in res.runs)
    print(f"aeroarm reproduce --plant both: {wall:.1f} s wall ({len(res.runs)} runs, summed run wall {runs:.1f} s); "
          f"target {TARGET_S:g} s: x{wall / TARGET_S:.2f}")
    print(f"floor (4 aba / step): {1e6 * floor_before:.2f} us before, {1e6 * floor_after:.2f} us after")
    print(f"wall / floor: {wall / floor / 1e6:.2f} M floor-steps (the target is {TARGET_S / floor / 1e6:.2f} M "
          f"on this host)")
    for plant, (held, total) in res.hard.items():
        print(f"{plant}: {held} of {total} hard claims hold")


if __name__ == "__main__":
    main()
