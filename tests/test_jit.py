"""The compiled kernels (aeroarm._jit) against the Python laws they are compiled from: the same bits.

The fast path equals the reference path: each test runs a scenario twice, once with the controllers'
kernels and once with the Python laws, and compares every column of the log bit for bit. Without
Numba (or with AEROARM_JIT=0) the kernels run as Python functions, which still checks the packing.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from aeroarm import _jit, geometry
from aeroarm.controllers import laws_asmc, laws_ndob
from aeroarm.controllers.base import Measurement
from aeroarm.scenarios.build import load_and_build, run_built

HELIX = {"initial": {"velocity": [0.4, 0.9424777960769379, 0.0]},
         "reference": {"type": "helix", "arm_amplitude": [10, 10, 10], "arm_period": [12, 10, 8]}}
DIST = [{"type": "sinusoid", "target": "uav_force"}, {"type": "sinusoid", "target": "uav_moment"},
        {"type": "sinusoid", "target": "joint"}]


def _run(scenario: dict, compiled: bool):
    b = load_and_build(scenario)
    for part in (b.controller.uav, getattr(b.controller, "arm", None)):
        if part is not None and hasattr(part, "compiled"):
            part.compiled = compiled
    return run_built(b)


def assert_same_bits(a, b):
    assert a.status == b.status and a.message == b.message
    assert list(a.columns) == list(b.columns)
    bad = [k for k in a.columns if not np.array_equal(a[k], b[k], equal_nan=True)]
    assert not bad, f"columns differ: {bad[:6]}"


def scenario(platform, plant, uav, arm, uav_gains=None, duration=0.6):
    s = {"platform": platform, "sim": {"plant": plant, "duration": duration, "log_rate": 1000},
         "disturbances": DIST, "uncertainty": {"uav_mass": 1.2, "uav_inertia": 1.2}, **HELIX,
         "controller": {"uav": uav, "arm": arm}}
    if uav_gains:
        s["controller"]["uav_gains"] = uav_gains
    return s


@pytest.mark.parametrize("platform,plant,uav,gains", [
    ("octo", "decoupled", "ndobc", None),
    ("octo", "coupled", "ndobc", {"omega_d": "numeric"}),
    ("octo", "decoupled", "ndobc", {"omega_d": "ff"}),
    ("hexa", "coupled", "ndobc", None),
    ("octo", "decoupled", "geometric", None),
    ("hexa", "decoupled", "geometric", {"omega_d": "numeric"}),
])
def test_uav_kernel_gives_the_python_laws_bits(platform, plant, uav, gains):
    s = scenario(platform, plant, uav, "ndob", gains)
    assert_same_bits(_run(s, True), _run(s, False))


@pytest.mark.parametrize("platform,plant,gains,rest", [
    ("octo", "decoupled", None, False),
    ("hexa", "coupled", None, False),
    ("octo", "decoupled", None, True),  # from rest: saturates, the adaptation freezes (A.7)
    ("hexa", "decoupled", None, True),
    ("octo", "coupled", {"k_s_p": [2.0, 2.0, 3.0], "k_s_o": [0.1, 0.1, 0.05], "thrust_mode": "norm"}, False),
    ("octo", "decoupled", {"attitude_outer": "paper", "projection": False}, False),
    ("hexa", "decoupled", {"freeze_on_saturation": False, "k_s_o": [0.2, 0.2, 0.1]}, True),
])
def test_asmc_kernel_gives_the_python_laws_bits(platform, plant, gains, rest):
    s = scenario(platform, plant, "asmc", "asmc", gains)
    if rest:
        s["initial"] = {"velocity": [0.0, 0.0, 0.0]}
    a, b = _run(s, True), _run(s, False)
    assert_same_bits(a, b)
    if rest and platform == "octo":
        assert a["saturated"].any()  # the freeze path ran


@pytest.mark.parametrize("arm,gains", [("ndob", None), ("asmc", None), ("ndob", {"observer": "paper", "gravity": "level"}),
                                       ("asmc", {"k_s": [0.2, 0.3, 0.1], "projection": False})])
def test_arm_kernels_give_the_python_laws_bits(arm, gains):
    s = scenario("hexa", "coupled", "asmc", arm)
    if gains:
        s["controller"]["arm_gains"] = gains
    assert_same_bits(_run(s, True), _run(s, False))


def _random_inputs(rng, n_steps, n):
    """Measurements (random attitude, rates, saturation flags) and references for a controller alone."""
    out = []
    for k in range(n_steps):
        R = geometry.so3_exp(rng.normal(scale=0.3, size=3))
        meas = Measurement(k * 1e-3, rng.normal(scale=0.1, size=3), R, rng.normal(size=3), rng.normal(size=3),
                           rng.normal(scale=0.5, size=n), rng.normal(size=n), rng.normal(scale=5, size=3) + [0, 0, 70],
                           rng.normal(size=3), rng.normal(size=n), rng.random(6) < 0.3, rng.random(n) < 0.3)
        out.append(meas)
    return out


@pytest.mark.parametrize("uav,arm,uav_gains", [("ndobc", "ndob", None), ("asmc", "asmc", None),
                                               ("asmc", "asmc", {"k_s_p": [1.0, 1.0, 2.0]}),
                                               ("geometric", "ndob", {"omega_d": "numeric"})])
@pytest.mark.parametrize("platform", ["octo", "hexa"])
def test_controllers_alone_give_the_same_bits_on_random_inputs(platform, uav, arm, uav_gains):
    # Random attitudes, rates and saturation flags (every freeze branch), the controllers outside a run.
    pair = []
    for compiled in (True, False):
        b = load_and_build(scenario(platform, "decoupled", uav, arm, uav_gains))
        if arm == "asmc":
            b = load_and_build({**scenario(platform, "decoupled", uav, arm, uav_gains),
                                "controller": {"uav": uav, "arm": arm, "uav_gains": uav_gains or {},
                                               "arm_gains": {"k_s": [0.1, 0.1, 0.1]}}})
        c = b.controller
        c.uav.compiled = c.arm.compiled = compiled
        c.reset()
        pair.append((b, c))
    rng = np.random.default_rng(7)
    for meas in _random_inputs(rng, 60, 3):
        ref = pair[0][0].reference(meas.t)
        outs = []
        for b, c in pair:
            cmd = c.update(meas.t, meas, ref)
            outs.append(np.concatenate([cmd.f_B, cmd.M_B, cmd.tau] + [np.ravel(v) for v in c.log_values().values()]))
            # What the log stores after its first row: the same values, in the same order.
            assert np.array_equal(np.concatenate(c.log_parts()), outs[-1][6 + cmd.tau.size:], equal_nan=True)
        assert np.array_equal(outs[0], outs[1], equal_nan=True)


def test_uav_kernel_state_and_outputs_read_back_as_the_python_law_has_them():
    b = load_and_build(scenario("octo", "decoupled", "ndobc", "ndob", duration=0.05))
    run_built(b)
    c = b.controller.uav
    assert c._compiled == _jit.ENABLED
    S, o = c.S, c.out
    assert isinstance(S, laws_ndob.UAVState) and S.started and isinstance(o, laws_ndob.UAVOut)
    # Round trips of the packing: state, and the outputs at their documented places.
    assert np.array_equal(laws_ndob.pack_uav_state(S), laws_ndob.pack_uav_state(laws_ndob.unpack_uav_state(
        laws_ndob.pack_uav_state(S))))
    assert o.R_d.shape == (3, 3) and np.allclose(o.R_d.T @ o.R_d, np.eye(3), atol=1e-12)
    logs = c.log_values()
    assert np.array_equal(logs["rpy_d"], geometry.R_to_euler_zyx(o.R_d))
    assert np.array_equal(logs["quat_d"], geometry.R_to_quat(o.R_d))


def test_asmc_state_and_diagnostics_read_back():
    b = load_and_build(scenario("hexa", "decoupled", "asmc", "asmc", duration=0.05))
    run_built(b)
    c = b.controller.uav
    st, d = c.state, c.diag
    assert isinstance(st, laws_asmc.UAVState) and st.started and isinstance(d, laws_asmc.UAVDiag)
    assert np.array_equal(laws_asmc.pack_uav_state(laws_asmc.unpack_uav_state(laws_asmc.pack_uav_state(st))),
                          laws_asmc.pack_uav_state(st))
    assert np.array_equal(c.log_values()["A"], d.A) and np.array_equal(c.dhat_p, st.dhat_p)
    prm = c.params
    a = laws_asmc.pack_uav_params(prm)
    flag = laws_asmc.UAV_PARAMS.k_s_p
    assert a.size == laws_asmc.UAV_PARAMS.size() == 70 and a[flag] == 0.0  # no switching term: its flag is off
    a = laws_asmc.pack_uav_params(prm._replace(k_s_p=np.array([1.0, 2.0, 3.0])))
    assert a[flag] == 1.0 and a[flag + 1:flag + 4].tolist() == [1.0, 2.0, 3.0]
    assert laws_asmc.UAV_PARAMS.unpack(a).k_s_p.tolist() == [1.0, 2.0, 3.0] and laws_asmc.UAV_PARAMS.unpack(
        laws_asmc.pack_uav_params(prm)).k_s_p is None


def test_packing_checks_sizes():
    P = load_and_build(scenario("octo", "decoupled", "ndobc", "ndob")).controller.uav.P
    assert laws_ndob.pack_uav_params(P).size == laws_ndob.UAV_PARAMS.size() == 69
    with pytest.raises(ValueError, match="UAVParams packs to 71 floats in 29 fields, expected 69 in 29"):
        laws_ndob.pack_uav_params(P._replace(c=np.zeros(3)))
    with pytest.raises(ValueError, match="ArmState packs to 16 floats in 5 fields, expected 19 in 5"):
        S = laws_ndob.arm_initial_state(3)
        laws_ndob.pack_arm_state(S._replace(y=np.zeros(0)))
    with pytest.raises(ValueError, match="UAVState packs to 21 floats in 8 fields, expected 22 in 8"):
        laws_asmc.pack_uav_state(laws_asmc.UAVState.initial()._replace(chi=np.zeros(2)))
    with pytest.raises(ValueError, match="kinds 'bq'"):
        _jit.Kernel(lambda a, b: None, "bq")


def test_kernel_converts_lists_and_integers():
    # A measurement and reference of lists and ints (a user's own loop) reach the kernel as float arrays.
    b = load_and_build(scenario("octo", "decoupled", "ndobc", "ndob"))
    ref = b.reference(0.3)
    outs = []
    for as_lists in (False, True):
        c = b.controller.uav
        c.reset()
        p = [0, 0, 0] if as_lists else np.zeros(3)
        R = np.eye(3).astype(int).tolist() if as_lists else np.eye(3)
        meas = Measurement(0.0, p, R, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3),
                           np.zeros(3), np.zeros(3), np.zeros(6, bool), np.zeros(3, bool))
        r = dataclasses.replace(ref, p=ref.p.tolist(), psi=0) if as_lists else dataclasses.replace(ref, psi=0.0)
        outs.append(np.concatenate(c.update(0.0, meas, r)))
    assert np.array_equal(outs[0], outs[1])


@pytest.mark.parametrize("w", [np.zeros(3), [1e-9, -2e-9, 3e-10], [0.3, -1.1, 2.0], [math.pi - 1e-8, 0.0, 0.0],
                               [0.0, (math.pi - 3e-7) / math.sqrt(2), (math.pi - 3e-7) / math.sqrt(2)]])
def test_log_rows_is_so3_log_on_floats(w):
    R = geometry.so3_exp(np.array(w, dtype=float))
    got = np.array(laws_ndob._log_rows(R.tolist()))
    want = geometry.so3_log(R)
    assert np.allclose(got, want, rtol=0, atol=1e-12)
    # The angle and the axis: a closed form (sign of the axis free at pi).
    th = np.linalg.norm(want)
    if th > 1e-6:
        assert abs(np.linalg.norm(got) - th) < 1e-12


def test_cache_folder_follows_the_environment_and_the_sources(tmp_path, monkeypatch):
    monkeypatch.setenv(_jit.ENV_CACHE, str(tmp_path / "c"))
    d = _jit.cache_dir()
    assert d.parent == tmp_path / "c" and d.is_dir()
    assert d.name.endswith(_jit._source_hash()) and _jit._source_hash() == _jit._source_hash()
    # A cache folder that cannot be made (a file in its way): a temporary folder instead.
    (tmp_path / "file").write_text("")
    monkeypatch.setenv(_jit.ENV_CACHE, str(tmp_path / "file"))
    d = _jit.cache_dir()
    assert d.is_dir() and not d.is_relative_to(tmp_path) and d.name.endswith(_jit._source_hash())


def test_two_copies_of_the_sources_have_their_own_cache_folders(tmp_path):
    # The same sources in another folder (a clone beside the working copy) get another cache folder: Numba's
    # index keeps each source file's time stamp, so a shared folder made both recompile at every switch (seen
    # as a 67 s reproduction instead of 18 s after CI ran on a clone).
    import shutil
    import subprocess
    import sys
    from pathlib import Path
    src = Path(_jit.__file__).resolve().parent
    shutil.copytree(src, tmp_path / "aeroarm", ignore=shutil.ignore_patterns("__pycache__"))
    code = "import aeroarm._jit as j; print(j.cache_dir())"
    env = {**__import__("os").environ, "PYTHONPATH": str(tmp_path), _jit.ENV_CACHE: str(tmp_path / "c")}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    theirs = Path(out.stdout.strip().splitlines()[-1])
    env["PYTHONPATH"] = str(src.parent)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    ours = Path(out.stdout.strip().splitlines()[-1])
    assert theirs.parent == ours.parent == tmp_path / "c"
    assert theirs.name.endswith(_jit._source_hash()) and ours.name.endswith(_jit._source_hash())  # same sources
    assert theirs != ours


def test_switch_off_in_the_environment_gives_the_same_log(tmp_path):
    # AEROARM_JIT=0 in a fresh process: the kernels are off, and the run's log is the same bits.
    code = ("import sys, numpy as np; from aeroarm import _jit; from aeroarm.scenarios.build import "
            "load_and_build, run_built; import json; s = json.loads(sys.argv[1]); r = run_built(load_and_build(s)); "
            "np.savez(sys.argv[2], **r.columns); print(_jit.ENABLED)")
    sc = scenario("octo", "coupled", "ndobc", "ndob", duration=0.3)
    sc["sim"]["engine"] = "python"  # (the compiled engine is compared with it within a tolerance: test_engine.py)
    s = json.dumps(sc)
    out = {}
    for flag in ("0", "1"):
        env = dict(os.environ, AEROARM_JIT=flag)
        done = subprocess.run([sys.executable, "-c", code, s, str(tmp_path / f"{flag}.npz")], env=env,
                              capture_output=True, text=True, check=True)
        out[flag] = done.stdout.split()[-1]
    assert out["0"] == "False"
    assert out["1"] == str(importlib.util.find_spec("numba") is not None)  # on wherever Numba is installed
    a, b = np.load(tmp_path / "0.npz"), np.load(tmp_path / "1.npz")
    assert a.files == b.files and all(np.array_equal(a[k], b[k], equal_nan=True) for k in a.files)


@pytest.mark.parametrize("uav,arm", [("ndobc", "ndob"), ("asmc", "asmc")])
def test_log_from_log_parts_equals_the_log_from_log_values(uav, arm, monkeypatch):
    # After its first row the loop stores controller.log_parts(); without it, log_values(): one log.
    s = scenario("hexa", "coupled", uav, arm, duration=0.3)
    fast = run_built(load_and_build(s))
    from aeroarm.controllers.composite import DecoupledController

    monkeypatch.setattr(DecoupledController, "log_parts", lambda self: None)
    assert_same_bits(fast, run_built(load_and_build(s)))


def test_every_kernel_is_registered_and_compile_all_fills_the_cache():
    names = set(_jit.kernels())
    assert {"aeroarm.controllers.laws_ndob.UAV_KERNEL", "aeroarm.controllers.laws_ndob.ARM_KERNEL",
            "aeroarm.controllers.laws_asmc.UAV_KERNEL", "aeroarm.controllers.laws_asmc.ARM_KERNEL",
            "aeroarm.plants.integrators.RK4_FLAT", "aeroarm.dynamics.algorithms.ABA", "aeroarm.simulation.loop._ATTITUDE_ROWS"} <= names
    done = subprocess.run([sys.executable, "-m", "aeroarm._jit"], capture_output=True, text=True, check=True)
    if _jit.ENABLED:
        assert f"{len(names)} kernels in " in done.stdout
        # Filled: a kernel's cache files are there (index and data, per signature).
        assert any(_jit.cache_dir().rglob("*.nbi")) and any(_jit.cache_dir().rglob("*.nbc"))
    else:
        assert "nothing to compile" in done.stdout


def test_the_cache_key_covers_what_the_kernels_import_and_not_the_reports():
    # Importing every kernel module in a fresh process loads these package modules: each must be hashed.
    code = ("import sys; from aeroarm import _jit; _jit.kernels(); "
            "print('\\n'.join(sorted(m.__file__ for n, m in sys.modules.items() "
            "if n.split('.')[0] == 'aeroarm' and getattr(m, '__file__', None))))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = {Path(f).resolve() for f in done.stdout.split()}
    hashed = {p.resolve() for p in _jit.kernel_sources()}
    assert loaded and loaded <= hashed, sorted(str(p) for p in loaded - hashed)
    # The reports, the reproduction and the CLI are not in the key: editing them keeps the cached kernels.
    names = {p.relative_to(Path(_jit.__file__).resolve().parent).as_posix() for p in hashed}
    assert not {"cli.py", "reproduce/pipeline.py", "reporting/plots.py", "sweep/run.py"} & names
    assert {"dynamics/flat.py", "layout.py", "simulation/compiled.py", "_jit.py"} <= names


@pytest.mark.skipif(not _jit.ENABLED, reason="the compiled kernels need Numba")
def test_kernels_load_once_and_into_the_cache_folder_from_many_threads(tmp_path, monkeypatch):
    # The batch and the reproduction load kernels from worker threads: every thread must get the one compiled
    # function, and the cache folder must be the configured one (two threads probing it under one file name
    # made one of them fall back to a temporary folder).
    import threading
    from concurrent.futures import ThreadPoolExecutor

    monkeypatch.setenv(_jit.ENV_CACHE, str(tmp_path / "c"))
    barrier = threading.Barrier(8)

    def probe(_):
        barrier.wait()
        return _jit.cache_dir()

    for _ in range(20):
        with ThreadPoolExecutor(8) as pool:
            got = set(pool.map(probe, range(8)))
        assert len(got) == 1 and next(iter(got)).parent == tmp_path / "c"

    def twice(x, out):
        out[0] = 2.0 * x

    k = _jit.Kernel(twice, "fb")
    monkeypatch.setattr(_jit, "_CACHE_DIR", tmp_path / "k")
    (tmp_path / "k").mkdir()
    gate = threading.Barrier(4)

    def load(_):
        gate.wait()
        return k.get()

    with ThreadPoolExecutor(4) as pool:
        fns = list(pool.map(load, range(4)))
    assert all(f is fns[0] for f in fns)
    out = np.zeros(1)
    fns[0](1.5, out)
    assert out[0] == 3.0


@pytest.mark.skipif(not _jit.ENABLED, reason="Numba is not installed")
def test_a_borrowed_array_is_the_same_memory():
    """``borrow`` (the compiled loop's arrays, used without reference counts) gives the same memory, shapes
    and strides, through nested tuples; writes through it and through its views reach the caller's
    arrays. (That it takes no reference count shows in a profile of the loop: NRT_incref and NRT_decref
    went from 13 % of the samples of a coupled run to 1.4 %.)"""
    import numba

    @numba.njit
    def fill(a, t):
        b, (c, (d,)) = _jit.borrow((a, t))
        v = b[1:3]  # a view of a borrowed array is borrowed too
        v[0] = 7.0
        c[1, 2] = 8.0
        d[0] = 9.0
        return b.shape[0], c.shape, c.strides, d.shape[0]

    a, c, d = np.zeros(4), np.zeros((2, 3)), np.zeros(1)
    assert fill(a, (c, (d,))) == (4, (2, 3), (24, 8), 1)
    assert a.tolist() == [0.0, 7.0, 0.0, 0.0] and c[1, 2] == 8.0 and d[0] == 9.0

    assert _jit.borrow(a) is a  # (Python: the identity)
