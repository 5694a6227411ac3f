"""Benchmark: the compiled laws (Numba) against their Python source, in the same run.

For each paper controller, the median cost of ``update`` [us] compiled (this process) and
interpreted (a child process with ``AEROARM_JIT=0``), on the same replayed helix states, and the
ratio; then the median wall time of one 5 s helix run both ways.

Run by hand: ``.venv/bin/python bench/bench_jit.py [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from bench_controllers import update_cost  # noqa: E402

from aeroarm.scenarios.build import load_and_build, run_built  # noqa: E402

PAIRS = [("octo", "ndobc", "ndob"), ("octo", "asmc", "asmc"), ("hexa", "ndobc", "ndob"), ("hexa", "asmc", "asmc")]
RUNS = ["helix_full_ndobc", "helix_full_asmc"]


def measure(repeat: int) -> dict:
    out = {}
    for pf, u, a in PAIRS:
        costs = [update_cost(pf, u, a, n=2000) for _ in range(repeat)]
        out[f"{pf} {u}+{a}"] = (statistics.median(c[0] for c in costs), statistics.median(c[1] for c in costs))
    for name in RUNS:
        run_built(load_and_build(name, ["sim.duration=0.2"]))  # compiled laws loaded
        ts = []
        for _ in range(repeat):
            b = load_and_build(name, ["sim.duration=5"])
            t0 = time.perf_counter()
            run_built(b)
            ts.append(time.perf_counter() - t0)
        out[f"run {name} 5 s"] = (statistics.median(ts), 0.0)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(measure(args.repeat)))
        return
    compiled = measure(args.repeat)
    env = dict(os.environ, AEROARM_JIT="0")
    child = subprocess.run([sys.executable, __file__, "--child", "--repeat", str(args.repeat)], env=env,
                           check=True, capture_output=True, text=True)
    interpreted = json.loads(child.stdout.strip().splitlines()[-1])
    print(f"{'':28s} {'compiled':>18s} {'interpreted':>18s} {'ratio':>12s}")
    for k, (cu, ca) in compiled.items():
        iu, ia = interpreted[k]
        if k.startswith("run"):
            print(f"{k:28s} {cu:15.2f} s  {iu:15.2f} s  {iu / cu:10.2f}x")
        else:
            print(f"{k:28s} {cu:7.1f} + {ca:5.1f} us {iu:7.1f} + {ia:5.1f} us  "
                  f"{iu / cu:5.2f}x {ia / ca:5.2f}x")


if __name__ == "__main__":
    main()
