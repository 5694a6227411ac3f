"""How far ``sim.integrator: euler`` (semi-implicit, on the manifold) departs from RK4 on the library
scenarios, and what it saves: per scenario and plant, the largest difference of the UAV position, of
the end-effector point and of the attitude between the two runs, and the wall-time ratio.

Run by hand: ``.venv/bin/python bench/integrator_error.py [--seconds 5] [--engine compiled]``. Hover
sampling runs for 16 s (through the gust, the grasp and the cut) whatever ``--seconds`` says. Prints a
table; asserts nothing.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from aeroarm.scenarios.build import load_and_build, run_built

SCENARIOS = ("helix_full_asmc", "helix_full_ndobc", "helix_under_asmc", "helix_under_ndobc", "hover_open_loop",
             "hover_sampling_asmc", "hover_sampling_ndobc")


def run(name: str, plant: str, integrator: str, seconds: float, engine: str):
    duration = 16.0 if name.startswith("hover_sampling") else seconds
    b = load_and_build(name, [f"sim.plant={plant}", f"sim.duration={duration}", f"sim.integrator={integrator}",
                              f"sim.engine={engine}", "sim.log_rate=100"])
    t0 = time.perf_counter()
    res = run_built(b)
    return res, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="simulated seconds of the helix and hover runs")
    ap.add_argument("--engine", default="compiled", choices=("compiled", "python"))
    args = ap.parse_args()
    print(f"euler against rk4, dt = 1 ms, engine {args.engine}; largest differences over the run")
    print(f"{'scenario':22s} {'plant':10s} {'status':>22s} {'|dp| mm':>9s} {'|dee| mm':>9s} {'att deg':>8s} "
          f"{'wall e/r':>9s}")
    for name in SCENARIOS:
        for plant in ("decoupled", "coupled"):
            r4, w4 = run(name, plant, "rk4", args.seconds, args.engine)
            eu, we = run(name, plant, "euler", args.seconds, args.engine)
            m = min(len(r4.columns["t"]), len(eu.columns["t"]))

            def diff(*keys):
                a = np.column_stack([r4.columns[k][:m] for k in keys])
                b = np.column_stack([eu.columns[k][:m] for k in keys])
                return float(np.max(np.linalg.norm(a - b, axis=1)))

            att = np.degrees(diff("roll", "pitch", "yaw"))
            status = r4.status if r4.status == eu.status else f"{r4.status}/{eu.status}"
            print(f"{name:22s} {plant:10s} {status:>22s} {1e3 * diff('p_x', 'p_y', 'p_z'):9.4f} "
                  f"{1e3 * diff('ee_x', 'ee_y', 'ee_z'):9.4f} {att:8.4f} {we / w4:9.2f}")


if __name__ == "__main__":
    main()
