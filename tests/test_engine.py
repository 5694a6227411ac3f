"""The compiled engine against the Python reference engine, on whole runs (``sim.engine``).

The compiled engine steps the plant in one kernel on the flat model (aeroarm.dynamics); the Python
engine runs RK4 around Pinocchio's ABA. They are not twins in their floating-point order, so the
runs are compared within a tolerance: every log column of every library scenario, on both plants,
the same status and message. The long, whole-length runs are ``slow``.
"""

from __future__ import annotations

import numpy as np
import pytest

from aeroarm import _jit
from aeroarm.errors import ConfigError
from aeroarm.scenarios.build import load_and_build, resolved_dict, run_built

pytestmark = pytest.mark.skipif(not _jit.ENABLED, reason="the compiled engine needs Numba (a dependency)")

LIBRARY = ("helix_full_asmc", "helix_full_ndobc", "helix_under_asmc", "helix_under_ndobc", "hover_open_loop",
           "hover_sampling_asmc", "hover_sampling_ndobc")
#: Largest difference allowed between the engines, relative to each column's own scale (max(1, max|x|)):
#: on the shortened runs of make test (measured worst about 3e-13) and over whole 30 s runs (about 1e-10).
TOL = 1e-11
TOL_WHOLE = 1e-9


def both(name, overrides):
    out = {}
    for engine in _jit.ENGINES:
        b = load_and_build(name, [*overrides, f"sim.engine={engine}"])
        assert b.plant.engine == engine
        out[engine] = run_built(b)
    return out["compiled"], out["python"]


def worst_column(a, b):
    """(the largest scaled difference between two logs, its column)."""
    assert list(a.columns) == list(b.columns)
    worst, where = 0.0, None
    for k in a.columns:
        x, y = a.columns[k], b.columns[k]
        assert x.shape == y.shape, k
        fin = np.isfinite(y)
        assert np.array_equal(np.isfinite(x), fin), k  # NaN columns (thrusts with ideal_wrench) alike
        if fin.any():
            d = np.abs(x[fin] - y[fin]).max() / max(1.0, np.abs(y[fin]).max())
            if d > worst:
                worst, where = d, k
    return worst, where


@pytest.mark.parametrize("plant", ["decoupled", "coupled"])
@pytest.mark.parametrize("name", LIBRARY)
def test_library_runs_agree_between_engines(name, plant):
    duration = 10.5 if name.startswith("hover_sampling") else 1.5  # hover sampling: through the gust and grasp
    c, p = both(name, [f"sim.plant={plant}", f"sim.duration={duration}", "sim.log_rate=100"])
    assert (c.status, c.message) == (p.status, p.message)
    worst, col = worst_column(c, p)
    assert worst < TOL, (col, worst)
    assert len(c.columns["t"]) > 100


@pytest.mark.slow
@pytest.mark.parametrize("plant", ["decoupled", "coupled"])
@pytest.mark.parametrize("name", LIBRARY)
def test_whole_library_runs_agree_between_engines(name, plant):
    c, p = both(name, [f"sim.plant={plant}", "sim.log_rate=100"])
    assert (c.status, c.message) == (p.status, p.message)
    worst, col = worst_column(c, p)
    assert worst < TOL_WHOLE, (col, worst)


def test_a_diverging_run_ends_with_the_same_status_on_both_engines():
    # Open loop with no thrust: the UAV falls to the ground, at the same step on both engines.
    c, p = both("hover_open_loop", ["sim.duration=3", "controller.open_loop.wrench=zero", "limits.ground_z=-1.0"])
    assert c.status == p.status == "ground_strike"
    assert c.message == p.message and c.t_end == p.t_end


def test_the_resolved_scenario_names_the_engine_it_ran():
    b = load_and_build("hover_open_loop", ["sim.duration=0.1"])
    assert resolved_dict(b.spec, b.platform)["sim"]["engine"] == "compiled"
    b = load_and_build("hover_open_loop", ["sim.duration=0.1", "sim.engine=python"])
    assert resolved_dict(b.spec, b.platform)["sim"]["engine"] == "python"


def test_compiled_engine_refused_when_the_kernels_are_off(monkeypatch):
    monkeypatch.setattr(_jit, "ENABLED", False)
    with pytest.raises(ConfigError, match=r"sim\.engine: got 'compiled'.*'python' runs without them"):
        load_and_build("hover_open_loop", ["sim.engine=compiled"])
    assert load_and_build("hover_open_loop", []).plant.engine == "python"  # the default follows


def test_unknown_engine_is_refused():
    with pytest.raises(ConfigError, match=r"sim\.engine"):
        load_and_build("hover_open_loop", ["sim.engine=fast"])


@pytest.mark.parametrize("engine", _jit.ENGINES)
def test_logs_carry_the_end_effector_target_and_the_summary_its_error(engine, tmp_path):
    # ref_ee_* = P_d + R_z(psi_d) fk(q_d) (E.2), written by the run on both engines; summary.json
    # gets ee_error_mean_m and ee_error_max_m of |ee - ref_ee|.
    import json

    from aeroarm.scenarios.build import run_to_dir

    res, summary = run_to_dir("helix_full_ndobc", tmp_path / "run", ["sim.duration=0.5", f"sim.engine={engine}",
                                                                      "sim.plant=coupled"])
    c = res.columns
    b = load_and_build("helix_full_ndobc", ["sim.duration=0.5"])
    q_d = np.column_stack([c[f"ref_q_{i + 1}"] for i in range(b.platform.n_joints)])
    psi = c["ref_psi"]
    for k in range(0, len(c["t"]), 97):  # the closed form, row by row, with the arm's own fk
        p_B = b.platform.arm.fk(q_d[k])[0]
        Rz = np.array([[np.cos(psi[k]), -np.sin(psi[k]), 0], [np.sin(psi[k]), np.cos(psi[k]), 0], [0, 0, 1]])
        want = np.array([c["ref_p_x"][k], c["ref_p_y"][k], c["ref_p_z"][k]]) + Rz @ p_B
        got = np.array([c["ref_ee_x"][k], c["ref_ee_y"][k], c["ref_ee_z"][k]])
        assert np.abs(got - want).max() < 1e-12
    e = np.sqrt(sum((c[f"ee_{a}"] - c[f"ref_ee_{a}"]) ** 2 for a in "xyz"))
    written = json.loads((tmp_path / "run" / "summary.json").read_text())["metrics"]
    assert written["ee_error_mean_m"] == pytest.approx(float(np.mean(e)), rel=1e-12)
    assert written["ee_error_max_m"] == pytest.approx(float(np.max(e)), rel=1e-12)
    assert 1e-5 < written["ee_error_mean_m"] < 0.05  # (a real error: the disturbed helix, a few mm)
    from aeroarm.simulation.result import SimResult

    back = SimResult.load_parquet(tmp_path / "run" / "log.parquet")
    assert np.array_equal(back.columns["ref_ee_x"], c["ref_ee_x"])
