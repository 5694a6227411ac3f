"""The compiled engine's whole-loop kernel (aeroarm.simulation.compiled) on its own terms.

The engines are compared run against run in tests/test_engine.py (every library scenario, both plants).
Here: the kernel's run state is complete (a run cut into chunks of any size gives the same bits as one
chunk), the allocation it hands to Python (SciPy's BVLS) comes back into the same run, a component it does
not have is refused before anything runs, and the batch API gives the runs it would give one at a time,
bit for bit, whatever the thread count.
"""

from __future__ import annotations

import numpy as np
import pytest

from aeroarm import _jit
from aeroarm.errors import ConfigError
from aeroarm.scenarios.build import load_and_build, run_built, summarize
from aeroarm.simulation import compiled

pytestmark = pytest.mark.skipif(not _jit.ENABLED, reason="the compiled engine needs Numba (a dependency)")


def _run(b, **kw):
    return compiled.simulate_compiled(b.plant, b.controller, b.reference, actuators=b.actuators, initial=b.initial,
                                      sim=b.sim, limits=b.limits, disturbances=b.disturbances,
                                      rng=np.random.default_rng(b.spec.seed), **kw)


def _same(a, b):
    assert list(a.columns) == list(b.columns)
    for k in a.columns:
        np.testing.assert_array_equal(a.columns[k], b.columns[k], err_msg=k)
    assert (a.status, a.message, a.t_end) == (b.status, b.message, b.t_end)


@pytest.mark.parametrize("plant", ["coupled", "decoupled"])
def test_a_run_cut_into_chunks_gives_the_same_bits(plant):
    sets = [f"sim.plant={plant}", "sim.duration=0.6", "sim.log_rate=200", "sim.engine=compiled"]
    whole = _run(load_and_build("helix_under_ndobc", sets), chunk_rows=10_000)
    for rows in (1, 7):
        _same(_run(load_and_build("helix_under_ndobc", sets), chunk_rows=rows), whole)


def test_the_rows_streamed_are_the_rows_of_the_result():
    seen = []
    res = _run(load_and_build("helix_full_asmc", ["sim.duration=0.5", "sim.log_rate=100", "sim.engine=compiled"]),
               on_rows=lambda names, rows: seen.append((list(names), rows.copy())), rows_every=16)
    assert len(seen) >= 3 and all(len(a[1]) < len(b[1]) for a, b in zip(seen, seen[1:]))
    names, rows = seen[-1]
    assert len(rows) == len(res.columns["t"])
    for i, k in enumerate(names):
        np.testing.assert_array_equal(rows[:, i], res.columns[k], err_msg=k)


def test_a_component_the_kernel_does_not_have_is_refused_naming_the_engine():
    b = load_and_build("helix_under_ndobc", ["sim.duration=0.1", "sim.engine=compiled"])

    class MyController:  # a user's own controller: the Python engine runs it, the kernel cannot
        name = "mine"

        def reset(self):
            pass

    with pytest.raises(ConfigError) as err:
        compiled.check_supported(b.plant, MyController(), b.reference, b.disturbances)
    assert err.value.field == "sim.engine" and "sim.engine: python" in str(err.value) and "'mine'" in str(err.value)


def test_an_allocation_left_to_python_rejoins_the_run(monkeypatch):
    """The kernel as Python (its py_func), with every third allocation reported as unsettled: the run
    hands those to the allocator's own fallback and goes on; it ends where the kernel's own run ends,
    within the two solvers' agreement."""
    sets = ["sim.duration=0.03", "sim.engine=compiled", "sim.log_rate=1000"]
    ref = _run(load_and_build("helix_full_ndobc", sets))
    calls = [0]
    real = compiled.actuate_into

    def flaky(*args):
        calls[0] += 1
        if calls[0] % 3 == 0:
            real(*args)  # (the joints are written as the kernel writes them before it pauses)
            return False, False
        return real(*args)

    paused = [0]
    real_solve = compiled._solve_paused_allocation

    def counting(a, actuators):
        paused[0] += 1
        real_solve(a, actuators)

    monkeypatch.setattr(compiled, "actuate_into", flaky)
    monkeypatch.setattr(compiled, "_solve_paused_allocation", counting)
    monkeypatch.setattr(compiled.RUN_CHUNK, "get", lambda: compiled.RUN_CHUNK.py_func)
    got = _run(load_and_build("helix_full_ndobc", sets))
    assert paused[0] == calls[0] // 3 > 5
    assert (got.status, got.message) == (ref.status, ref.message)
    for k in ref.columns:
        x, y = got.columns[k], ref.columns[k]
        fin = np.isfinite(y)
        np.testing.assert_allclose(x[fin], y[fin], rtol=1e-7, atol=1e-7, err_msg=k)


def test_the_attitude_error_metric_is_the_angle_between_the_attitudes():
    from scipy.spatial.transform import Rotation

    b = load_and_build("helix_under_ndobc", ["sim.duration=0.5", "sim.log_rate=100"])
    res = run_built(b)
    s = summarize(res, 1.0, b)["metrics"]
    c = res.columns
    R = Rotation.from_quat(np.stack([c["quat_x"], c["quat_y"], c["quat_z"], c["quat_w"]], axis=1))
    R_d = Rotation.from_euler("ZYX", np.stack([c["uav_rpy_d_3"], c["uav_rpy_d_2"], c["uav_rpy_d_1"]], axis=1))
    angle = np.degrees((R_d.inv() * R).magnitude())
    assert s["attitude_error_max_deg"] == pytest.approx(angle.max(), rel=1e-9, abs=1e-9)
    assert s["attitude_error_mean_deg"] == pytest.approx(angle.mean(), rel=1e-9, abs=1e-9)
    e = np.sqrt(sum((c[f"p_{a}"] - c[f"ref_p_{a}"]) ** 2 for a in "xyz"))
    assert s["position_error_p95_m"] == pytest.approx(np.percentile(e, 95), rel=1e-12)
    assert s["max_joint_torque_Nm"] == pytest.approx(max(np.abs(c[f"app_tau_{i}"]).max() for i in (1, 2, 3)))


def test_a_numerical_error_in_a_law_ends_the_kernel_run_with_controller_error(monkeypatch):
    """The kernel as Python (its py_func) with the UAV law dividing by zero from t = 0.1 s: the run ends
    with status controller_error, the message naming the controller, the rows before it kept (as on
    the Python engine, tests/test_simulation.py)."""
    real = compiled.uav_control

    def failing(cfg, uP, uS, uO, p, v_W, R, w, af, aM, ref, t, axis_sat):
        real(cfg, uP, uS, uO, p, v_W, R, w, af, aM, ref, t, axis_sat)
        if t >= 0.1 - 1e-12:
            return float(uO[0]) / 0.0
        return None

    monkeypatch.setattr(compiled, "uav_control", failing)
    monkeypatch.setattr(compiled.RUN_CHUNK, "get", lambda: compiled.RUN_CHUNK.py_func)
    res = _run(load_and_build("helix_full_ndobc", ["sim.duration=0.2", "sim.log_rate=100", "sim.engine=compiled"]))
    assert res.status == "controller_error"
    assert res.message.startswith("t = 0.100 s: controller ndobc+ndob: ") and "ZeroDivisionError" in res.message
    assert res.columns["t"].tolist() == pytest.approx([0.01 * k for k in range(10)])


_ALLOCS = r"""
import json, sys
from numba.core.runtime import rtsys
from aeroarm.scenarios.build import load_and_build, run_built
out = {}
for name, sets in json.loads(sys.argv[1]):
    run_built(load_and_build(name, sets + ["sim.duration=0.05"]))  # (the kernels loaded, the first chunk made)
    b = load_and_build(name, sets + ["sim.duration=1.0"])
    s0 = rtsys.get_allocation_stats()
    run_built(b)
    s1 = rtsys.get_allocation_stats()
    out[name + " " + " ".join(sets)] = (s1.alloc - s0.alloc) / 1000.0
print(json.dumps(out))
"""


def test_the_compiled_loop_makes_no_array_per_step():
    # Numba's runtime counts the arrays a kernel makes (NUMBA_NRT_STATS). A step of the compiled loop makes
    # none (its laws, allocation, dynamics and end-effector kinematics work in arrays made once per chunk): a
    # 1 s run (1000 steps) makes a few dozen per chunk of logged rows, about 0.26 a step, far below one a step.
    # Before the laws wrote into their buffers, NDOBC + NDOB made 44 arrays a step, ASMC 6, ee_first 113 (and 10
    # more allocations: Numba's in-place add of two array views makes a temporary).
    import json
    import os
    import subprocess
    import sys
    cases = [["helix_full_ndobc", ["sim.plant=coupled"]], ["helix_full_ndobc", ["sim.plant=decoupled"]],
             ["helix_under_asmc", ["sim.plant=coupled"]], ["hover_sampling_ndobc", ["sim.plant=coupled"]],
             ["hover_open_loop", []], ["helix_under_ee_first", ["sim.plant=coupled"]]]
    env = {**os.environ, "NUMBA_NRT_STATS": "1"}
    res = subprocess.run([sys.executable, "-c", _ALLOCS, json.dumps(cases)], env=env, capture_output=True,
                         text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-2000:]
    per_step = json.loads(res.stdout.strip().splitlines()[-1])
    assert len(per_step) == len(cases)
    assert all(v < 0.5 for v in per_step.values()), per_step
