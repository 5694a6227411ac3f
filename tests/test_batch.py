"""The batch API (aeroarm.batch): N variations of a scenario in threads, the same runs as one at a time."""

from __future__ import annotations

import numpy as np
import pytest

from aeroarm import _jit
from aeroarm.batch import run_batch, variations
from aeroarm.errors import ConfigError
from aeroarm.scenarios.build import load_and_build, run_built, summarize
from aeroarm.simulation.result import SimResult

pytestmark = pytest.mark.skipif(not _jit.ENABLED, reason="the batch runs the compiled engine (Numba)")

BASE = ["sim.duration=0.4", "sim.log_rate=100"]
PARAMS = {"platform.uav.mass": [7.0, 7.5, 8.0, 8.25], "disturbances.0.scale": [0.5, 1.0, 1.5, 2.0],
          "seed": [1, 2, 3, 4]}


def test_a_batch_gives_the_runs_one_at_a_time_whatever_the_thread_count(tmp_path):
    one = run_batch("helix_under_ndobc", PARAMS, overrides=BASE, threads=1, log_dir=tmp_path / "a")
    two = run_batch("helix_under_ndobc", PARAMS, overrides=BASE, threads=2, log_dir=tmp_path / "b")
    assert one.statuses == two.statuses == ["completed"] * 4
    for k in one.metrics:
        np.testing.assert_array_equal(one.metrics[k], two.metrics[k], err_msg=k)
    for i, (pa, pb) in enumerate(zip(one.logs, two.logs)):
        a, b = SimResult.load_parquet(pa), SimResult.load_parquet(pb)
        single = run_built(load_and_build("helix_under_ndobc", [*BASE, *variations(PARAMS)[i]]))
        for k in single.columns:
            np.testing.assert_array_equal(a.columns[k], b.columns[k], err_msg=k)
            np.testing.assert_array_equal(a.columns[k], single.columns[k], err_msg=k)
    # the variations are runs of their own: a heavier UAV and a larger disturbance change the errors
    assert len(set(one.metrics["position_error_max_m"].tolist())) == 4


def test_the_metrics_are_the_summary_of_each_run():
    res = run_batch("helix_full_asmc", {"platform.uav.mass": [7.5, 9.0]}, overrides=BASE, threads=2)
    b = load_and_build("helix_full_asmc", [*BASE, "platform.uav.mass=9.0"])
    s = summarize(run_built(b), 1.0, b)["metrics"]
    for k, v in s.items():
        if isinstance(v, float):
            assert res.metrics[k][1] == v, k
    assert {"position_error_p95_m", "ee_error_p95_m", "attitude_error_max_deg", "saturated_fraction",
            "max_thrust_N", "max_joint_torque_Nm"} <= set(res.metrics)


def test_logs_are_decimated_as_asked(tmp_path):
    res = run_batch("helix_under_asmc", {"seed": [5, 6]}, overrides=BASE, log_dir=tmp_path, log_every=4)
    full = run_built(load_and_build("helix_under_asmc", [*BASE, "seed=6"]))
    got = SimResult.load_parquet(res.logs[1])
    np.testing.assert_array_equal(got.columns["p_x"], full.columns["p_x"][::4])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run_00000.parquet", "run_00001.parquet"]


def test_bad_parameter_arrays_name_the_parameter_and_the_run():
    with pytest.raises(ConfigError, match=r"params\.seed: got '2 values', expected 3 values"):
        variations({"platform.uav.mass": [7.0, 7.5, 8.0], "seed": [1, 2]})
    with pytest.raises(ConfigError, match=r"params\.platform\.uav\.mass\[1\]: got nan"):
        variations({"platform.uav.mass": [7.0, float("nan")]})
    with pytest.raises(ConfigError, match=r"run 1: .*mass"):
        run_batch("helix_under_ndobc", {"platform.uav.mass": [7.0, -1.0]}, overrides=BASE)
    with pytest.raises(ConfigError, match="log_every"):
        run_batch("helix_under_ndobc", {"seed": [1]}, log_every=0)
