"""Benchmark: the coupled plant under the open-loop controller (1 kHz, RK4, 20 s simulated),
against a floor measured in the same run: a bare Python loop of Pinocchio ``aba`` calls on the
same model (four per step, the evaluations one RK4 step needs; one per step is printed too).

The scenario is the library's ``hover_open_loop`` (arm hanging, total weight through the system
CoM, G(q) at the joints), which holds still for the whole run.

Run by hand: ``make bench`` or ``.venv/bin/python bench/bench_plant.py [--seconds 20] [--repeat 3]``.
Prints medians over the repeats and the ratios; asserts nothing.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import pinocchio as pin

from aeroarm.scenarios.build import load_and_build, run_built


def bench_sim(seconds: float, log_rate: float) -> float:
    b = load_and_build("hover_open_loop", [f"sim.duration={seconds}", f"sim.log_rate={log_rate}"])
    t0 = time.perf_counter()
    res = run_built(b)
    wall = time.perf_counter() - t0
    assert res.status == "completed", res.message
    return wall / round(seconds / b.spec.sim.dt)


def bench_plant_only(seconds: float) -> float:
    from aeroarm.plants.base import PlantInput

    b = load_and_build("hover_open_loop", [])
    plant = b.plant
    plant.reset(b.initial)
    w = b.platform.static_hover_wrench()
    u = PlantInput(w[:3], w[3:], b.platform.arm.G(b.platform.arm.q_home))
    n = int(round(seconds / 1e-3))
    t0 = time.perf_counter()
    for _ in range(n):
        plant.step(1e-3, u)
    return (time.perf_counter() - t0) / n


def bench_floor(seconds: float, calls_per_step: int) -> float:
    b = load_and_build("hover_open_loop", [])
    model, data = b.plant.model, b.plant.model.createData()
    q = b.plant.q.copy()
    v = np.zeros(model.nv)
    tau = np.zeros(model.nv)
    n = int(round(seconds / 1e-3)) * calls_per_step
    aba = pin.aba
    t0 = time.perf_counter()
    for _ in range(n):
        aba(model, data, q, v, tau)
    return (time.perf_counter() - t0) / n * calls_per_step


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per measurement (default 20)")
    ap.add_argument("--repeat", type=int, default=3, help="repeats; medians are printed (default 3)")
    args = ap.parse_args()
    rows = {"floor: 4 aba / step": [], "floor: 1 aba / step": [], "plant.step only (RK4)": [],
            "simulate, log 100 Hz": [], "simulate, log 1 kHz": []}
    for _ in range(args.repeat):
        rows["floor: 4 aba / step"].append(bench_floor(args.seconds, 4))
        rows["floor: 1 aba / step"].append(bench_floor(args.seconds, 1))
        rows["plant.step only (RK4)"].append(bench_plant_only(args.seconds))
        rows["simulate, log 100 Hz"].append(bench_sim(args.seconds, 100))
        rows["simulate, log 1 kHz"].append(bench_sim(args.seconds, 1000))
    floor = statistics.median(rows["floor: 4 aba / step"])
    print(f"coupled plant (hexa + 3-DOF arm, nv = 9), open loop, dt = 1 ms, RK4, {args.seconds:g} s simulated, "
          f"median of {args.repeat}")
    print(f"{'':28s} {'us/step':>9s} {'real-time x':>12s} {'/ floor(4 aba)':>15s}")
    for name, vals in rows.items():
        m = statistics.median(vals)
        print(f"{name:28s} {m * 1e6:9.2f} {1e-3 / m:12.1f} {m / floor:15.2f}")


if __name__ == "__main__":
    main()
