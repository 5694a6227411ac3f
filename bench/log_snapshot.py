"""Before/after check for speed work: the logs of every library scenario, saved and compared.

``save DIR`` runs each library scenario on both plants (helix and open-loop hover shortened to
3 s, hover sampling to 16 s so that it passes the cut) and writes each log as ``DIR/<name>__<plant>.npz``.
``compare DIR`` runs them again and prints, per run, whether the log is identical bit for bit and
its largest absolute difference (column named); a change that only reorders floating-point work
shows differences at rounding level, a change of behaviour shows more.

Run by hand: ``.venv/bin/python bench/log_snapshot.py save /tmp/before``, change the code, then
``.venv/bin/python bench/log_snapshot.py compare /tmp/before``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from aeroarm.scenarios.build import library_path, load_and_build, run_built

SCENARIOS = ("helix_full_asmc", "helix_full_ndobc", "helix_under_asmc", "helix_under_ndobc", "hover_open_loop",
             "hover_sampling_asmc", "hover_sampling_ndobc")
PLANTS = ("decoupled", "coupled")


def run(name: str, plant: str) -> dict[str, np.ndarray]:
    duration = 16.0 if name.startswith("hover_sampling") else 3.0
    res = run_built(load_and_build(name, [f"sim.plant={plant}", f"sim.duration={duration}"]))
    return res.columns


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("action", choices=("save", "compare"))
    ap.add_argument("dir", type=Path)
    args = ap.parse_args()
    for name in SCENARIOS:
        library_path(name)  # a missing scenario fails here, before any run
    if args.action == "save":
        args.dir.mkdir(parents=True, exist_ok=True)
    worst = 0.0
    for name in SCENARIOS:
        for plant in PLANTS:
            cols = run(name, plant)
            path = args.dir / f"{name}__{plant}.npz"
            if args.action == "save":
                np.savez(path, **cols)
                print(f"{name:22s} {plant:9s} saved {len(cols['t'])} samples")
                continue
            ref = np.load(path)
            if set(ref.files) != set(cols):
                print(f"{name:22s} {plant:9s} columns differ: {sorted(set(ref.files) ^ set(cols))}")
                worst = math.inf
                continue
            diffs = {k: float(np.nanmax(np.abs(ref[k] - cols[k]))) if len(cols[k]) else 0.0 for k in cols}
            same = all(np.array_equal(ref[k], cols[k], equal_nan=True) for k in cols)
            key = max(diffs, key=lambda k: diffs[k] if math.isfinite(diffs[k]) else -1.0)
            worst = max(worst, diffs[key])
            print(f"{name:22s} {plant:9s} identical={same} largest difference {key} = {diffs[key]:.3g}")
    if args.action == "compare":
        print(f"largest difference over all runs: {worst:.3g}")


if __name__ == "__main__":
    main()
