"""Joint limits (issue 12): refused at load time when an initial or home configuration is outside them;
at run time a joint past its position limit or qd_max is flagged in the log (``sim.joint_limits: log``,
the default) or ends the run with status ``joint_limit`` (``end``)."""

import json
import math

import numpy as np
import pytest
import yaml

from aeroarm.cli import main
from aeroarm.models.platform import PRESET_DIR
from aeroarm.plants.base import PlantState
from aeroarm.scenarios.build import load_and_build, run_to_dir
from aeroarm.simulation.loop import JOINT_LIMIT_TOL, Limits, check_state
from aeroarm.simulation.result import JOINT_LIMIT, STATUSES, SimResult

from ._urdf import serial_urdf, urdf_platform

# Joint 3 may go to 92 deg only; a hold at 95 deg drives it past that.
TIGHT = "platform.arm.joint_limits=[[-180, 180], [-135, 90], [-150, 92]]"
PAST = {"name": "past", "platform": "hexa", "sim": {"plant": "coupled", "duration": 0.5},
        "controller": {"uav": "ndobc", "arm": "ndob"}, "reference": {"type": "hold", "q": [0.0, -45.0, 95.0]}}


def one_line_error(capsys):
    err = capsys.readouterr().err.strip()
    lines = err.splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


# -- load time ------------------------------------------------------------------------------------
def test_q_home_outside_dh_limits_names_field_value_unit_and_range(tmp_path, capsys):
    d = yaml.safe_load((PRESET_DIR / "hexa_tilted.yaml").read_text())
    d["arm"]["q_home"] = [0.0, 120.0, 90.0]
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump(d))
    assert main(["check", str(f)]) == 2
    line = one_line_error(capsys)
    assert line.startswith("aeroarm: error: p.yaml: arm.q_home[1]: got '120 deg'"), line
    assert "arm.joint_limits[1] = [-135, 90] deg" in line


def test_q_home_outside_urdf_own_limits_is_refused_in_radians(tmp_path, capsys):
    f = urdf_platform(tmp_path, serial_urdf(2, lower=-1.0, upper=1.0), angles_in="rad", q_home=[0.0, 1.2])
    assert main(["check", str(f)]) == 2
    line = one_line_error(capsys)
    assert "arm.q_home[1]: got '1.2 rad'" in line
    assert "the URDF's limits of joint 'j2' = [-1, 1] rad" in line


def test_q_home_in_degrees_outside_urdf_limits_shows_both_units(tmp_path, capsys):
    # 1.2 meant as radians but read as degrees is inside; 80 deg is outside [-1, 1] rad = [-57.3, 57.3] deg.
    f = urdf_platform(tmp_path, serial_urdf(2, lower=-1.0, upper=1.0), q_home=[0.0, 80.0])
    assert main(["check", str(f)]) == 2
    line = one_line_error(capsys)
    assert "arm.q_home[1]: got '80 deg'" in line and "[-57.2958, 57.2958] deg = [-1, 1] rad" in line
    assert "arm.angles_in" in line


def test_initial_q_outside_limits_is_refused_before_any_output(tmp_path, capsys):
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({**PAST, "initial": {"q": [0.0, -45.0, 93.0]}}))
    out = tmp_path / "out"
    assert main(["run", str(f), "--out", str(out), "--set", TIGHT]) == 2
    line = one_line_error(capsys)
    assert "initial.q[2]: got '93 deg'" in line and "arm.joint_limits[2] = [-150, 92] deg" in line
    assert not out.exists()


def test_initial_q_on_the_limit_is_accepted():
    b = load_and_build({**PAST, "initial": {"q": [0.0, -45.0, 92.0]}}, [TIGHT])
    assert b.initial.q[2] == math.radians(92.0)


# -- run time -------------------------------------------------------------------------------------
def test_default_log_flags_each_sample_past_the_limit_and_summary_counts_them(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(PAST))
    res, summary = run_to_dir(f, tmp_path / "o", [TIGHT])
    assert res.status == "completed"
    q3 = res["q_3"]
    flag = res["joint_limit_3"]
    past = q3 > math.radians(92.0) + JOINT_LIMIT_TOL
    assert past.sum() > 100  # the hold at 95 deg really drives joint 3 past 92 deg
    # The log rate is the plant rate here: the flag is exactly "past at this sample".
    np.testing.assert_array_equal(flag, past.astype(float))
    assert not res["joint_limit_1"].any() and not res["joint_limit_2"].any()
    assert summary["metrics"]["joint_limit_samples"] == [0, 0, int(past.sum())]
    assert f"joint 3 in {int(past.sum())} samples" in res.message
    on_disk = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert on_disk["metrics"]["joint_limit_samples"] == [0, 0, int(past.sum())] and on_disk["joint_limits"] == "log"


def test_flag_holds_a_crossing_between_two_logged_samples(tmp_path):
    # At 10 Hz logging each row's flag says "past at any plant step since the previous row".
    res, summary = run_to_dir({**PAST, "sim": {**PAST["sim"], "log_rate": 10}}, tmp_path / "o", [TIGHT])
    fast, _ = run_to_dir(PAST, tmp_path / "f", [TIGHT])
    steps = fast["joint_limit_3"]
    expected = [float(steps[max(0, k - 99):k + 1].any()) for k in range(0, len(steps), 100)]
    np.testing.assert_array_equal(res["joint_limit_3"], expected)
    assert summary["metrics"]["joint_limit_samples"][2] == sum(expected)


def test_end_stops_the_run_with_status_joint_limit_and_keeps_the_log(tmp_path, capsys):
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(PAST))
    out = tmp_path / "o"
    assert main(["run", str(f), "--out", str(out), "--set", TIGHT, "--set", "sim.joint_limits=end"]) == 1
    capsys.readouterr()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == JOINT_LIMIT and JOINT_LIMIT in STATUSES
    assert "joint 3 at 92.0" in summary["message"] and "past its upper limit 92 deg" in summary["message"]
    log = SimResult.load_parquet(out / "log.parquet")
    assert 0.0 < log.t_end < 0.5 and log.status == JOINT_LIMIT
    assert len(log.t) == int(round(log.t_end / 0.001)) + 1  # every sample up to the crossing
    assert log["q_3"][-1] > math.radians(92.0) >= log["q_3"][-2]
    assert log["joint_limit_3"][-1] == 1.0 and not log["joint_limit_3"][:-1].any()


def test_end_on_qd_max(tmp_path):
    res, _ = run_to_dir(PAST, tmp_path / "o", ["platform.arm.qd_max=[240, 240, 10]", "sim.joint_limits=end"])
    assert res.status == JOINT_LIMIT and "joint 3 rate" in res.message and "past its qd_max 10 deg/s" in res.message


def test_urdf_limits_are_enforced_at_run_time(tmp_path):
    f = urdf_platform(tmp_path, serial_urdf(2, lower=-1.0, upper=0.3), angles_in="rad")
    s = {"platform": str(f), "sim": {"plant": "coupled", "duration": 0.5}, "controller": {"arm": "pd_gravity"},
         "reference": {"type": "hold", "q": [0.0, 0.5]}}
    res, _ = run_to_dir(s, tmp_path / "o", ["sim.joint_limits=end"])
    assert res.status == JOINT_LIMIT and "joint 2 at 0.3" in res.message and "upper limit 0.3 rad" in res.message


def test_check_state_flags_position_and_rate_on_floats():
    lim = Limits(q_lower=(-1.0, -1.0), q_upper=(1.0, 1.0), qd_max=(2.0, 2.0), joint_units=(("rad", 1.0),) * 2)
    s = PlantState(np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3), np.array([1.0, 0.0]), np.array([0.0, -2.0]))
    flags = [0.0, 0.0]
    assert check_state(s, lim, flags) is None and flags == [0.0, 0.0]  # on the limits: within
    s2 = PlantState(np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3), np.array([1.0 + 1e-6, 0.0]),
                    np.array([0.0, -2.1]))
    assert check_state(s2, lim, flags) is None and flags == [1.0, 1.0]
    end = Limits(**{**lim.__dict__, "joint_limits": "end"})
    status, msg = check_state(s2, end)
    assert status == JOINT_LIMIT and msg.startswith("joint 1 at 1 rad, past its upper limit 1 rad")


def test_unknown_joint_limits_mode_is_refused(tmp_path, capsys):
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"sim": {"duration": 0.01, "joint_limits": "clamp"}}))
    assert main(["run", str(f), "--out", str(tmp_path / "o")]) == 2
    line = one_line_error(capsys)
    assert "sim.joint_limits: got 'clamp'" in line and "'log', 'end' or 'stop'" in line


# -- hard stops (sim.joint_limits: stop) ------------------------------------------------------------
def test_stop_torque_is_a_one_sided_spring_and_damper():
    from aeroarm.simulation.loop import joint_stop_into

    lo, hi = np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0])
    stops = np.array([100.0, 100.0, 100.0, 10.0, 10.0, 10.0])  # k, then c
    # within the limits: nothing; past the upper one, going in: -k d - c qd; below, going in: k d - c qd
    tau = np.array([0.5, -0.5, 2.0])
    joint_stop_into(np.array([0.3, 1.02, -1.05]), np.array([5.0, 0.4, -0.3]), lo, hi, stops, tau)
    assert tau == pytest.approx([0.5, -0.5 - (100.0 * 0.02 + 10.0 * 0.4), 2.0 + (100.0 * 0.05 + 10.0 * 0.3)], abs=1e-12)
    # leaving the stop faster than the spring unloads: let go (the stop never pulls the joint further in)
    tau = np.zeros(3)
    joint_stop_into(np.array([1.01, 0.0, -1.01]), np.array([-0.2, 0.0, 0.2]), lo, hi, stops, tau)
    assert tau.tolist() == [0.0, 0.0, 0.0]
    # leaving slowly: the spring still pushes, less the damper
    joint_stop_into(np.array([1.01, 0.0, -1.01]), np.array([-0.05, 0.0, 0.05]), lo, hi, stops, tau)
    assert tau == pytest.approx([-(1.0 - 0.5), 0.0, 1.0 - 0.5], abs=1e-12)
    # no stops (another mode): nothing added
    tau = np.zeros(3)
    joint_stop_into(np.array([2.0, 2.0, 2.0]), np.zeros(3), lo, hi, np.zeros(0), tau)
    assert tau.tolist() == [0.0, 0.0, 0.0]


def _stop_limits(res_b):
    lim = res_b.limits
    return np.array(lim.stop_stiffness), np.array(lim.stop_damping)


@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_stop_holds_the_joint_at_its_limit_where_log_lets_it_through(tmp_path, engine):
    # The hold at 95 deg drives joint 3 into its 92 deg limit: with "log" it goes on to about 95 deg; with
    # "stop" it stays at the limit, within tau_max / k of it at the end (the NDOB arm's estimate winds up
    # against the stop until the torque saturates: the stop then balances tau_max), flagged and counted.
    sets = [TIGHT, f"sim.engine={engine}"]
    free, _ = run_to_dir(PAST, tmp_path / "log", sets)
    b = load_and_build(PAST, sets + ["sim.joint_limits=stop"])
    k, c = _stop_limits(b)
    H = np.diag(b.plant_platform.arm.H(b.plant_platform.arm.q_home))
    assert k == pytest.approx(H * (0.2 / 0.001) ** 2, rel=1e-12) and c == pytest.approx(2.0 * H * 200.0, rel=1e-12)
    res, summary = run_to_dir(PAST, tmp_path / "stop", sets + ["sim.joint_limits=stop"])
    lim3 = math.radians(92.0)
    assert free.status == res.status == "completed"
    assert free["q_3"].max() > lim3 + math.radians(2.5)  # through the limit without a stop
    past = res["q_3"] - lim3
    bound = b.plant_platform.arm.tau_max[2] / k[2]
    assert 0.0 < past.max() < 3.0 * bound + 1e-4  # the overshoot of the contact: a few times the static bound
    assert past[-1] <= bound * (1.0 + 1e-6) + 1e-9  # at rest against the stop: k d = the torque it resists
    assert abs(res["qd_3"][-1]) < 1e-3
    flagged = int(res["joint_limit_3"].sum())
    assert flagged > 100 and summary["metrics"]["joint_limit_samples"][2] == flagged
    assert f"joint 3 in {flagged} samples" in res.message


def test_stop_runs_the_same_on_both_engines(tmp_path):
    cols = {}
    for engine in ("compiled", "python"):
        res, _ = run_to_dir(PAST, tmp_path / engine, [TIGHT, f"sim.engine={engine}", "sim.joint_limits=stop"])
        cols[engine] = res
    a, b = cols["compiled"], cols["python"]
    assert a.status == b.status and a.message == b.message
    for name in ("q_1", "q_2", "q_3", "qd_3", "p_x", "p_z", "app_tau_3", "joint_limit_3"):
        np.testing.assert_allclose(a[name], b[name], rtol=0, atol=1e-9, err_msg=name)


def test_a_stop_without_damping_bounces_and_the_damped_one_does_not(tmp_path):
    # Joint 3 thrown at its limit with no torque (open loop): the undamped stop returns it at about the
    # speed it came in (the spring stores and gives back the energy), the default one absorbs it.
    s = {"name": "throw", "platform": "hexa", "sim": {"plant": "coupled", "duration": 0.4, "joint_limits": "stop"},
         "controller": {"uav": "open_loop", "arm": "open_loop"}, "reference": {"type": "hold"},
         "initial": {"q": [0.0, -45.0, 88.0], "qd": [0.0, 0.0, 60.0]}}
    out = {}
    for label, extra in (("elastic", ["sim.joint_stop_damping=0"]), ("damped", [])):
        res, _ = run_to_dir(s, tmp_path / label, [TIGHT] + extra)
        assert res.status == "completed", res.message
        out[label] = res
    lim3 = math.radians(92.0)
    for label, res in out.items():
        hit = np.flatnonzero(res["q_3"] > lim3)
        assert hit.size, label
    v_in = out["elastic"]["qd_3"][np.flatnonzero(out["elastic"]["q_3"] > lim3)[0] - 1]
    after = lambda r: r["qd_3"][np.flatnonzero(r["q_3"] > lim3)[-1] + 1:]  # once out of the stop
    assert after(out["elastic"]).size and after(out["elastic"])[0] < -0.8 * v_in  # bounced back
    assert after(out["damped"]).size == 0 or after(out["damped"]).min() > -0.3 * v_in
