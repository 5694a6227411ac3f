"""Benchmark: median cost of each controller's ``update`` [us], and the real-time factor of the
coupled plant with NDOBC (UAV) + NDOB (arm) at 1 kHz, beside the floor measured in the same run
(a bare Python loop of Pinocchio ``aba`` calls on the same model, four per RK4 step).

Each update cost is measured twice in the same run, with the controllers' compiled kernels and with
the Python laws (PID and the computed-torque and PD baselines have no kernel: ratio about 1).

Then the arm controllers of the end-effector task (issue 13) beside the paper's NDOB arm, on the octorotor's
helix states (the Python engine's controller objects; NDOBC on the UAV): the median cost of one arm update, and
its ratio to the NDOB arm's and to ``ee_first``'s measured in the same run (``ee_mpc``: the QP built and solved by
OSQP at every step; its mean OSQP iterations are printed too).

Run by hand: ``.venv/bin/python bench/bench_controllers.py [--seconds 10] [--repeat 5] [--arms-only]``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import pinocchio as pin

from aeroarm.controllers.base import Measurement
from aeroarm.scenarios.build import load_and_build, run_built

UAV = ["ndobc", "asmc", "geometric", "pid"]
ARM = ["ndob", "asmc", "computed_torque", "pd_gravity"]
#: The end-effector arms (issue 13) and the baseline they are compared with (first).
EE_ARMS = ["ndob", "ee_first", "ee_mpc"]


def update_cost(platform: str, uav: str, arm: str, n: int = 3000, compiled: bool | None = None,
                stats: dict | None = None) -> tuple[float, float]:
    """Median microseconds per update of the UAV part and of the arm part, on a helix run's states
    (``compiled``: the controllers' kernels on, off, or as ``AEROARM_JIT`` says; ``stats``: receives the arm's
    mean ``qp_iter`` when it logs one)."""
    sim = {"duration": n / 1000.0, "log_rate": 1000, "plant": "decoupled"}
    if arm == "ee_mpc":
        sim["engine"] = "python"  # (the compiled engine refuses it)
    b = load_and_build({"platform": platform, "sim": sim,
                        "initial": {"velocity": [0.4, 0.9424777960769379, 0.0]},
                        "reference": {"type": "helix", "arm_amplitude": [10, 10, 10], "arm_period": [12, 10, 8]},
                        "controller": {"uav": uav, "arm": arm}})
    res = run_built(b)  # realistic states to replay
    c = b.controller
    c.reset()
    ref = b.reference
    from aeroarm.geometry import quat_to_R

    meas = []
    for k in range(len(res.t)):
        q = np.array([res[f"quat_{a}"][k] for a in "xyzw"])
        meas.append(Measurement(res.t[k], np.array([res[f"p_{a}"][k] for a in "xyz"]), quat_to_R(q),
                                np.array([res[f"v_{a}"][k] for a in "xyz"]), np.array([res[f"w_{a}"][k] for a in "xyz"]),
                                np.array([res[f"q_{i}"][k] for i in (1, 2, 3)]), np.array([res[f"qd_{i}"][k] for i in (1, 2, 3)]),
                                np.array([res[f"app_f_{a}"][k] for a in "xyz"]), np.array([res[f"app_M_{a}"][k] for a in "xyz"]),
                                np.array([res[f"app_tau_{i}"][k] for i in (1, 2, 3)]), np.zeros(6, bool), np.zeros(3, bool)))
    refs = [ref(m.t) for m in meas]
    for part in (c.uav, c.arm):
        if hasattr(part, "compiled"):
            part.compiled = compiled
    c.reset()
    tu, ta, iters = [], [], []
    for m, r in zip(meas, refs):
        t0 = time.perf_counter()
        c.uav.update(m.t, m, r)
        t1 = time.perf_counter()
        c.arm.update(m.t, m, r)
        t2 = time.perf_counter()
        tu.append(t1 - t0)
        ta.append(t2 - t1)
        if stats is not None and arm == "ee_mpc":
            iters.append(float(c.arm.log_values()["qp_iter"][0]))
    if stats is not None and iters:
        stats["qp_iter"] = statistics.fmean(iters)
    return statistics.median(tu) * 1e6, statistics.median(ta) * 1e6


def ee_arm_costs(repeat: int) -> None:
    """The end-effector arms' update cost beside the NDOB arm's, best of ``repeat`` rounds each (the rounds
    interleaved, so that the machine's load falls on all alike), and the ratios."""
    best = {a: float("inf") for a in EE_ARMS}
    stats: dict = {}
    for _ in range(repeat):
        for arm in EE_ARMS:
            best[arm] = min(best[arm], update_cost("octo", "ndobc", arm, compiled=False, stats=stats)[1])
    print("arm update cost [us], octorotor helix states (3000 updates; Python engine objects; best of "
          f"{repeat}): cost, ratio to ndob, ratio to ee_first")
    for arm in EE_ARMS:
        extra = f"   mean OSQP iterations {stats['qp_iter']:.1f}" if arm == "ee_mpc" and "qp_iter" in stats else ""
        print(f"  arm {arm:9s} {best[arm]:7.1f} {best[arm] / best['ndob']:6.2f} {best[arm] / best['ee_first']:6.2f}{extra}")


def coupled_rtf(seconds: float) -> float:
    b = load_and_build("helix_full_ndobc", ["sim.plant=coupled", f"sim.duration={seconds}", "sim.log_rate=100"])
    t0 = time.perf_counter()
    r = run_built(b)
    assert r.status == "completed", r.message
    return seconds / (time.perf_counter() - t0)


def floor_rtf(seconds: float) -> float:
    b = load_and_build("helix_full_ndobc", ["sim.plant=coupled"])
    model, data = b.plant.model, b.plant.model.createData()
    q, v, tau = b.plant.q.copy(), np.zeros(model.nv), np.zeros(model.nv)
    n = int(round(seconds * 1000)) * 4
    t0 = time.perf_counter()
    for _ in range(n):
        pin.aba(model, data, q, v, tau)
    return seconds / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--arms-only", action="store_true", help="only the end-effector arms' cost")
    args = ap.parse_args()
    ee_arm_costs(args.repeat)
    if args.arms_only:
        return
    print("median update cost [us] (helix states, 3000 updates each): compiled kernels, Python laws, ratio")
    for platform in ("octo", "hexa"):
        for uav, arm in zip(UAV, ARM):
            (tu, ta), (pu, pa) = update_cost(platform, uav, arm, compiled=True), update_cost(platform, uav, arm,
                                                                                             compiled=False)
            print(f"  {platform:4s} uav {uav:10s} {tu:6.1f} {pu:6.1f} {tu / pu:5.2f}   "
                  f"arm {arm:16s} {ta:6.1f} {pa:6.1f} {ta / pa:5.2f}")
    rt = [coupled_rtf(args.seconds) for _ in range(args.repeat)]
    fl = [floor_rtf(args.seconds) for _ in range(args.repeat)]
    m_rt, m_fl = statistics.median(rt), statistics.median(fl)
    print(f"coupled plant + NDOBC + NDOB, hexa, 1 kHz, RK4, {args.seconds:g} s, median of {args.repeat}:")
    print(f"  real-time factor {m_rt:.1f}x   floor (4 aba/step) {m_fl:.1f}x   ratio floor/run {m_fl / m_rt:.1f}")


if __name__ == "__main__":
    main()
