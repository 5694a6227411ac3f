"""Benchmark: the two engines (``sim.engine``) on the issue's runs, beside floors and baselines
measured in the same run.

- the dynamics floor: four articulated-body evaluations per step (what one RK4 step needs), on the
  coupled hexarotor model (nv = 9): the compiled ABA in a compiled loop, and Pinocchio's ``aba``
  called from Python;
- ``plant.step`` alone, each engine;
- one closed-loop run: the coupled plant, hexarotor, NDOBC + NDOB, disturbed helix (``helix_full_ndobc``),
  1 kHz control, RK4, log at 100 Hz; the same on the decoupled plant; each engine;
- MuJoCo stepping the URDF that ``aeroarm model export`` writes (free joint on the UAV, RK4, 1 ms),
  with a hover controller in plain Python (position and attitude PD on the UAV, joint PD);
- batches (``aeroarm.batch.run_batch``) of the coupled run on 1 and 2 threads, in plant steps per second,
  beside ``mujoco.rollout`` open loop on the same URDF on 2 threads (it cannot close the loop: that engine's
  own ceiling).

Run by hand: ``.venv/bin/python bench/bench_engine.py [--seconds 10] [--repeat 3]``. Prints medians and
ratios (real-time factor; cost over the compiled floor; speed over the MuJoCo baseline); asserts nothing.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from aeroarm import _jit
from aeroarm.scenarios.build import load_and_build, run_built

DT = 1e-3


def floor_compiled(steps: int) -> float:
    """Seconds per step of four compiled ABA calls (inside one compiled loop: no call overhead), compiled as
    the plant's step is (``aeroarm._jit.unit(allocates=False)``: its error model, no reference counts)."""
    from aeroarm.dynamics import algorithms as A
    from aeroarm.dynamics.flat import flatten

    b = load_and_build("helix_full_ndobc", ["sim.plant=coupled"])
    flat = flatten(b.plant.model)
    q, v, tau = b.plant.q.copy(), np.full(flat.nv, 0.1), np.full(flat.nv, 0.2)

    @_jit.unit(allocates=False)
    def loop(ji, jf, q, v, tau, g, n, out, work):
        s = 0.0
        for _ in range(n):
            for _stage in range(4):
                A.aba(ji, jf, q, v, tau, g, out, work)
                s += out[0]
        return s

    args = (flat.joint_int, flat.joint_float, q, v, tau, flat.gravity_rows())
    scratch = (np.empty(flat.nv), A.aba_work(flat.joint_int.shape[0]))
    loop(*args, 1, *scratch)
    t0 = time.perf_counter()
    loop(*args, steps, *scratch)
    return (time.perf_counter() - t0) / steps


def floor_pinocchio(steps: int) -> float:
    b = load_and_build("helix_full_ndobc", ["sim.plant=coupled", "sim.engine=python"])
    model, data = b.plant.model, b.plant.model.createData()
    q, v, tau = b.plant.q.copy(), np.full(model.nv, 0.1), np.full(model.nv, 0.2)
    aba = pin.aba
    t0 = time.perf_counter()
    for _ in range(4 * steps):
        aba(model, data, q, v, tau)
    return (time.perf_counter() - t0) / steps


def plant_step(engine: str, steps: int) -> float:
    from aeroarm.plants.base import PlantInput

    b = load_and_build("hover_open_loop", [f"sim.engine={engine}"])
    plant = b.plant
    plant.reset(b.initial)
    w = b.platform.static_hover_wrench()
    u = PlantInput(w[:3], w[3:], b.platform.arm.G(b.platform.arm.q_home))
    t0 = time.perf_counter()
    for _ in range(steps):
        plant.step(DT, u)
    return (time.perf_counter() - t0) / steps


def closed_loop(engine: str, plant: str, seconds: float) -> float:
    b = load_and_build("helix_full_ndobc", [f"sim.plant={plant}", f"sim.engine={engine}", f"sim.duration={seconds}",
                                            "sim.log_rate=100"])
    t0 = time.perf_counter()
    res = run_built(b)
    wall = time.perf_counter() - t0
    assert res.status == "completed", res.message
    return wall / round(seconds / DT)


def mujoco_baseline(seconds: float) -> float:
    """Seconds per 1 ms step of MuJoCo (RK4) on the exported hexarotor URDF, hover PD in Python."""
    import mujoco

    m, P = _mujoco_model()
    d = mujoco.MjData(m)
    n = P.n_joints
    d.qpos[3:7] = [1.0, 0.0, 0.0, 0.0]
    d.qpos[7:] = P.arm.q_home
    uav = m.body("uav").id
    mass, g = P.total_mass, P.g
    q_home = P.arm.q_home.copy()
    kp, kd, kr, kw, kq, kqd = 8.0, 5.0, 6.0, 1.5, 4.0, 0.4
    steps = int(round(seconds / DT))
    t0 = time.perf_counter()
    for _ in range(steps):  # the controller a user would write in Python around mj_step
        p, v = d.qpos[:3], d.qvel[:3]
        w, x, y, z = d.qpos[3:7]
        R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        F = mass * (np.array([0.0, 0.0, g]) - kp * p - kd * v)
        e_R = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
        M = R @ (-kr * e_R - kw * d.qvel[3:6])
        d.xfrc_applied[uav, :3] = F
        d.xfrc_applied[uav, 3:] = M
        d.qfrc_applied[6:6 + n] = kq * (q_home - d.qpos[7:]) - kqd * d.qvel[6:]
        mujoco.mj_step(m, d)
    wall = time.perf_counter() - t0
    assert np.all(np.isfinite(d.qpos)) and np.abs(d.qpos[:3]).max() < 1.0, "the MuJoCo hover did not hold"
    return wall / steps


def _mujoco_model():
    import mujoco

    from aeroarm.models.platform import Platform
    from aeroarm.models.urdf_export import export_urdf

    P = Platform.from_file("hexa")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "hexa.urdf"
        export_urdf(P, path)
        spec = mujoco.MjSpec.from_file(str(path))
        spec.body("uav").add_freejoint()
        m = spec.compile()
    m.opt.timestep = DT
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    return m, P


def batch_steps_per_s(threads: int, runs: int, seconds: float) -> float:
    """Plant steps per second of a batch of the coupled ``helix_full_ndobc`` run (the UAV's mass varied)."""
    from aeroarm.batch import run_batch

    factors = np.linspace(0.9, 1.1, runs).tolist()  # (plant mass / nominal)
    res = run_batch("helix_full_ndobc", {"uncertainty.uav_mass": factors},
                    overrides=["sim.plant=coupled", f"sim.duration={seconds}", "sim.log_rate=100"], threads=threads)
    assert all(s == "completed" for s in res.statuses), res.messages
    return runs * round(seconds / DT) / res.wall_s


def rollout_steps_per_s(threads: int, runs: int, seconds: float) -> float:
    """Steps per second of ``mujoco.rollout`` (open loop, RK4, 1 ms) on the exported URDF, ``threads`` threads."""
    import mujoco
    from mujoco import rollout

    m, P = _mujoco_model()
    datas = [mujoco.MjData(m) for _ in range(threads)]
    d = datas[0]
    d.qpos[3:7] = [1.0, 0.0, 0.0, 0.0]
    d.qpos[7:] = P.arm.q_home
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state0, spec)
    nstep = int(round(seconds / DT))
    init = np.tile(state0, (runs, 1))
    rollout.rollout([m] * runs, datas, init, nstep=nstep)  # (the pool started before timing)
    t0 = time.perf_counter()
    rollout.rollout([m] * runs, datas, init, nstep=nstep)
    return runs * nstep / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per run (default 10)")
    ap.add_argument("--repeat", type=int, default=3, help="repeats; medians are printed (default 3)")
    ap.add_argument("--batch", type=int, default=8, help="runs per batch (default 8)")
    args = ap.parse_args()
    if not _jit.ENABLED:
        raise SystemExit("bench_engine: the compiled kernels are off (AEROARM_JIT=0 or Numba missing)")
    steps = int(round(args.seconds / DT))
    rows: dict[str, list[float]] = {}

    def add(name, value):
        rows.setdefault(name, []).append(value)

    closed_loop("compiled", "coupled", 0.1)  # (kernels loaded from the cache before timing)
    for _ in range(args.repeat):  # interleaved, so that a slow spell of the host hits every row
        add("floor: 4 compiled aba / step", floor_compiled(steps))
        add("floor: 4 Pinocchio aba / step (Python)", floor_pinocchio(steps))
        add("plant.step, compiled", plant_step("compiled", steps))
        add("plant.step, python", plant_step("python", steps))
        add("run coupled, compiled", closed_loop("compiled", "coupled", args.seconds))
        add("run coupled, python", closed_loop("python", "coupled", args.seconds))
        add("run decoupled, compiled", closed_loop("compiled", "decoupled", args.seconds))
        add("run decoupled, python", closed_loop("python", "decoupled", args.seconds))
        add("MuJoCo RK4 + Python hover PD", mujoco_baseline(args.seconds))
        add("batch 1 thread", batch_steps_per_s(1, args.batch, args.seconds))
        add("batch 2 threads", batch_steps_per_s(2, args.batch, args.seconds))
        add("mujoco.rollout open loop, 2 threads", rollout_steps_per_s(2, args.batch, args.seconds))
    batch = {k: statistics.median(rows.pop(k)) for k in ("batch 1 thread", "batch 2 threads",
                                                          "mujoco.rollout open loop, 2 threads")}
    med = {k: statistics.median(v) for k, v in rows.items()}
    floor = med["floor: 4 compiled aba / step"]
    mj = med["MuJoCo RK4 + Python hover PD"]
    print(f"hexarotor + 3-DOF arm (nv = 9), dt = 1 ms, {args.seconds:g} s simulated, median of {args.repeat}; "
          "runs: helix_full_ndobc (NDOBC + NDOB, disturbed helix, 1 kHz control, log 100 Hz)")
    print(f"{'':40s} {'us/step':>9s} {'real-time x':>12s} {'/ floor':>9s} {'x MuJoCo':>9s}")
    for name, m in med.items():
        print(f"{name:40s} {m * 1e6:9.2f} {DT / m:12.1f} {m / floor:9.2f} {mj / m:9.2f}")
    one, two, ro = batch["batch 1 thread"], batch["batch 2 threads"], batch["mujoco.rollout open loop, 2 threads"]
    print(f"batches of {args.batch} coupled runs of {args.seconds:g} s (plant steps per second):")
    print(f"  1 thread {one:,.0f}   2 threads {two:,.0f} ({two / one:.2f}x one thread)   "
          f"mujoco.rollout open loop, 2 threads {ro:,.0f} (the batch: {two / ro:.2f}x it)")


if __name__ == "__main__":
    main()
