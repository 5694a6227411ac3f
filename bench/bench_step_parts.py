"""Benchmark: what one step of the compiled loop costs, part by part (the profile of issue 11).

Each part of a coupled ``helix_full_ndobc`` step (hexarotor + 3-DOF arm, NDOBC + NDOB) runs alone in a
compiled loop of its own, on the run's packed arrays (``aeroarm.simulation.compiled.pack_run``): the four
ABA evaluations of RK4 (the floor), the RK4 step, the UAV law, the arm's ``M, C, g``, the arm law, the
actuators with the allocation, the disturbances, the reference, the state checks and the end-effector
point; then the whole loop, for the sum to be read against. Run by hand:
``.venv/bin/python bench/bench_step_parts.py [--steps 20000]``. Prints microseconds (best of 3); asserts nothing.
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np

from aeroarm._jit import unit
from aeroarm.controllers import laws_ndob as L
from aeroarm.controllers.actuators import actuate_into
from aeroarm.disturbances.packed import add_packed
from aeroarm.dynamics.algorithms import aba, aba_work, frame_work, joint_space_terms_into, joint_space_work
from aeroarm.plants.integrators import rk4_flat
from aeroarm.references.library import REF_OUT, reference_into
from aeroarm.scenarios.build import load_and_build, run_built
from aeroarm.simulation import compiled as C
from aeroarm.simulation.loop import state_code

SETS = ["sim.plant=coupled", "sim.engine=compiled", "sim.log_rate=100"]
_rp, _rs = C._read_ndob_params, C._read_ndob_state


@unit(allocates=False)  # (compiled as the plant's step is: its error model, no reference counts)
def _aba4_loop(ji, jf, q, v, g, n, work, out, tau):
    s = 0.0
    for _ in range(n):
        for _stage in range(4):
            aba(ji, jf, q, v, tau, g, out, work)
            s += out[0]
    return s


def _aba4(ji, jf, q, v, g, n):
    nv = v.shape[0]
    return _aba4_loop(ji, jf, q, v, g, n, aba_work(ji.shape[0]), np.empty(nv), np.zeros(nv))


@numba.njit
def _rk4(ji, jf, q, v, g, n):
    work = aba_work(ji.shape[0])
    rows = np.empty((10, v.shape[0]))
    qs, qn, vn, Q = np.empty(q.shape[0]), np.empty(q.shape[0]), np.empty(v.shape[0]), np.zeros(v.shape[0])
    s = 0.0
    for _ in range(n):
        rk4_flat(ji, jf, q, v, Q, g, 0.001, qn, vn, work, rows, qs)
        s += vn[0]
    return s


@numba.njit
def _uav(uP, uS, q, v, n):
    R = np.eye(3)
    z = np.zeros(3)
    s = 0.0
    for _ in range(n):
        _, _, _, o = L.uav_step_floats(_rp(uP, 0), _rs(uS, 0), (q[0:3], v[0:3], R, v[3:6]), (z, z),
                                (z, z, z, z, z, 0.0, 0.0, 0.0, z, z, z))
        s += o.f_B[2]
    return s


@numba.njit
def _arm_terms(cji, cjf, q, qd, n):
    k = q.shape[0]
    H, Cm, G = np.empty((k, k)), np.empty((k, k)), np.empty(k)
    g = np.array([0.0, 0.0, -9.81])
    work = joint_space_work(cji.shape[0], k)
    s = 0.0
    for _ in range(n):
        joint_space_terms_into(cji, cjf, q, qd, g, H, Cm, G, work)
        s += G[0]
    return s


@numba.njit
def _arm_law(cP, cS, cO, q, qd, n):
    k = q.shape[0]
    H, Cm, G = np.eye(k) * 0.05, np.zeros((k, k)), np.ones(k)
    work = np.empty((k + 3, k))
    s = 0.0
    for _ in range(n):  # (as the compiled loop calls it: into the packed state and outputs)
        L.ndob_arm_packed(cP, cS, cO, H, Cm, G, q, qd, q, qd, qd, qd, work)
        s += cO[0]
    return s


@numba.njit
def _actuate(tau_max, B, Br, rows, K, k0, A, sqrtW, b_reg, T_min, T_max, lo, hi, res_floor, w_ref, n):
    f, M, tau = np.array([0.5, 0.3, 80.0]), np.array([0.1, -0.1, 0.05]), np.array([0.1, 0.2, 0.1])
    af, aM, at, T, un = np.empty(3), np.empty(3), np.empty(3), np.empty(k0.shape[0]), np.empty(6)
    ax, js = np.zeros(6, dtype=np.bool_), np.zeros(3, dtype=np.bool_)
    s = 0.0
    for _ in range(n):
        actuate_into(True, True, 100.0, tau_max, B, Br, rows, K, k0, A, sqrtW, b_reg, T_min, T_max, lo, hi,
                     res_floor, w_ref, f, M, tau, af, aM, at, T, un, ax, js)
        s += T[0]
    return s


@numba.njit
def _dist(kinds, poff, params, soff, state, q, v, n):
    R = np.eye(3)
    out = np.zeros(12 + 3)
    s = 0.0
    for k in range(n):
        for i in range(out.shape[0]):
            out[i] = 0.0
        add_packed(kinds, poff, params, soff, state, k * 1e-3, q[0:3], R, v[0:3], v[3:6], q[7:], v[6:], q[0:3],
                   v[0:3], out)
        s += out[0]
    return s


@numba.njit
def _ref(kind, params, nj, size, n):
    out = np.empty(size)
    s = 0.0
    for k in range(n):
        reference_into(kind, params, nj, k * 1e-3, out)
        s += out[0]
    return s


@numba.njit
def _ee(cfg, ji, jf, fj, ff, pji, pjf, pfj, pff, q, v, n):
    R = np.eye(3)
    J, Jp = np.empty((6, v.shape[0])), np.empty((6, 3))
    pe, ve, p, w = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    fwork, pfwork = frame_work(ji.shape[0]), frame_work(pji.shape[0])
    s = 0.0
    for _ in range(n):
        C.ee_point_into(cfg, ji, jf, fj, ff, pji, pjf, pfj, pff, q, v, R, J, Jp, p, w, pe, ve, fwork, pfwork)
        s += p[0]
    return s


@numba.njit
def _state(q, v, lim, lo, hi, qm, n):
    fl = np.zeros(3)
    s = 0
    for _ in range(n):
        s += state_code(q[0:3], np.array((v[0], v[1], v[2])), v[3:6], q[7:], v[6:], 0.99, lim, lo, hi, qm, fl)
    return s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000)
    args = ap.parse_args()
    b = load_and_build("helix_full_ndobc", ["sim.duration=1", *SETS])
    b.plant.reset(b.initial)
    b.controller.reset()
    for d in b.disturbances:
        d.reset(np.random.default_rng(0))
    a = C.pack_run(b.plant, b.controller, b.reference, b.actuators, b.sim, b.limits, b.disturbances)
    q, v, d = a["q"], a["v"], a["dis"]
    qa, va = q[7:].copy(), v[6:].copy() + 0.1
    cfg = C._read_loop(a["cfg"], 0)
    parts = {
        "4 ABA (the floor)": lambda n: _aba4(a["ji"], a["jf"], q, v, a["gravity"], n),
        "RK4 step": lambda n: _rk4(a["ji"], a["jf"], q, v, a["gravity"], n),
        "UAV law (NDOBC)": lambda n: _uav(a["uP"], a["uS"], q, v, n),
        "arm M, C, g": lambda n: _arm_terms(a["cji"], a["cjf"], qa, va, n),
        "arm law (NDOB)": lambda n: _arm_law(a["cP"], a["cS"], a["cO"].copy(), qa, va, n),
        "actuators + allocation": lambda n: _actuate(a["tau_max"], *a["alloc"], n),
        "disturbances": lambda n: _dist(d.kinds, d.p_off, d.params, d.s_off, d.state, q, v, n),
        "reference": lambda n: _ref(int(a["rkind"]), a["rparams"], 3, REF_OUT.size(3), n),
        "state checks": lambda n: _state(q, v, a["lim"], a["q_lo"], a["q_hi"], a["qd_max"], n),
        "end-effector point (a logged row)": lambda n: _ee(cfg, a["ji"], a["jf"], a["fj"], a["ff"], a["pji"],
                                                           a["pjf"], a["pfj"], a["pff"], q, v, n),
    }
    for f in parts.values():
        f(2)
    best = {}
    for _ in range(3):
        for name, f in parts.items():
            t0 = time.perf_counter()
            f(args.steps)
            best[name] = min(best.get(name, np.inf), (time.perf_counter() - t0) / args.steps * 1e6)
    run_built(load_and_build("helix_full_ndobc", ["sim.duration=0.1", *SETS]))
    whole = np.inf
    for _ in range(3):
        bb = load_and_build("helix_full_ndobc", ["sim.duration=10", *SETS])
        t0 = time.perf_counter()
        run_built(bb)
        whole = min(whole, (time.perf_counter() - t0) / 10000 * 1e6)
    print("one coupled step of helix_full_ndobc, each part alone in a compiled loop (us, best of 3):")
    for name, us in best.items():
        print(f"  {name:36s} {us:7.2f}")
    per_step = sum(us for name, us in best.items() if name not in ("4 ABA (the floor)",
                                                                    "end-effector point (a logged row)"))
    per_step += best["end-effector point (a logged row)"] / 10  # (a row every 10 steps at 100 Hz)
    print(f"  {'sum per step':36s} {per_step:7.2f}")
    print(f"  {'the whole loop (run_built, 10 s)':36s} {whole:7.2f}   ({whole / best['4 ABA (the floor)']:.2f}x the floor)")


if __name__ == "__main__":
    main()
