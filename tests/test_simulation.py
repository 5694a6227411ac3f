"""The simulation loop, its statuses, its files and determinism."""

import json
import math

import numpy as np
import pytest
import yaml

from aeroarm.cli import main
from aeroarm.controllers.actuators import Actuators
from aeroarm.controllers.base import Command
from aeroarm.plants.base import PlantState
from aeroarm.plants.coupled import CoupledPlant
from aeroarm.references.library import Hold, JointHold
from aeroarm.scenarios.build import load_and_build, run_built, run_to_dir
from aeroarm.simulation.loop import Limits, SimConfig, simulate
from aeroarm.simulation.result import SimResult

DISTURBED = {
    "name": "disturbed_hover",
    "seed": 7,
    "platform": "hexa",
    "sim": {"plant": "coupled", "duration": 1.0, "log_rate": 1000},
    "disturbances": [
        {"type": "sinusoid", "target": "uav_force"},
        {"type": "sinusoid", "target": "uav_moment", "scale": 0.2},
        {"type": "sinusoid", "target": "joint"},
        {"type": "gust", "t_start": 0.2, "duration": 0.5},
    ],
}


def write(tmp_path, data, name="s.yaml"):
    f = tmp_path / name
    f.write_text(yaml.safe_dump(data))
    return f


def logs_identical(a: SimResult, b: SimResult) -> bool:
    return list(a.columns) == list(b.columns) and all(
        np.array_equal(a.columns[k], b.columns[k], equal_nan=True) for k in a.columns)


def test_same_scenario_and_seed_give_bit_identical_logs(tmp_path):
    f = write(tmp_path, DISTURBED)
    r1, _ = run_to_dir(f, tmp_path / "a")
    r2, _ = run_to_dir(f, tmp_path / "b")
    assert r1.status == "completed"
    assert logs_identical(r1, r2)
    assert (tmp_path / "a" / "log.parquet").read_bytes() == (tmp_path / "b" / "log.parquet").read_bytes()
    # The disturbance really acted: the UAV moved.
    assert np.abs(r1["p_x"]).max() > 1e-3


def test_resolved_scenario_reproduces_the_log(tmp_path):
    f = write(tmp_path, DISTURBED)
    r1, _ = run_to_dir(f, tmp_path / "a")
    resolved = tmp_path / "a" / "scenario.yaml"
    data = yaml.safe_load(resolved.read_text())
    assert data["seed"] == 7 and data["aeroarm_version"] and isinstance(data["platform"], dict)
    r2, _ = run_to_dir(resolved, tmp_path / "b")
    assert logs_identical(r1, r2)
    loaded = SimResult.load_parquet(tmp_path / "a" / "log.parquet")
    assert logs_identical(loaded, r1) and loaded.status == "completed"


def test_log_columns_and_rates(tmp_path):
    f = write(tmp_path, {**DISTURBED, "sim": {"plant": "coupled", "duration": 0.5, "log_rate": 100}})
    r, summary = run_to_dir(f, tmp_path / "o")
    assert len(r.t) == 51 and np.allclose(np.diff(r.t), 0.01)
    for name in ["t", "p_x", "v_z", "quat_w", "roll", "w_x", "q_1", "qd_3", "ee_x", "ee_v_z", "ref_p_x",
                 "ref_q_2", "cmd_f_z", "cmd_tau_1", "app_M_x", "T_6", "unalloc_6", "saturated", "dist_p_x",
                 "dist_o_z", "dist_m_3", "dist_ee_F_x"]:
        assert name in r.columns, name
    # Quaternion and roll/pitch/yaw describe the same attitude.
    from aeroarm.geometry import R_to_euler_zyx, quat_to_R
    k = -1
    q = np.array([r["quat_x"][k], r["quat_y"][k], r["quat_z"][k], r["quat_w"][k]])
    assert np.allclose(R_to_euler_zyx(quat_to_R(q)), [r["roll"][k], r["pitch"][k], r["yaw"][k]], atol=1e-12)
    # The logged disturbance is the injected one: Delta_p_y = 10 sin(2 pi 0.25 t + pi/4) + the gust's share.
    t = r.t
    gust = np.where((t >= 0.2) & (t <= 0.7), 5.0 * (1 - np.cos(2 * np.pi * (t - 0.2) / 0.5)), 0.0)
    expect = 10.0 * np.sin(2 * np.pi * 0.25 * t + np.pi / 4) + gust / math.sqrt(5)
    assert np.allclose(r["dist_p_y"], expect, atol=1e-9)
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["status"] == "completed" and s["samples"] == 51 and "wall_time_s" in s and "metrics" in s


def test_zero_order_hold_at_controller_rate(tmp_path):
    rows = [[0.0, 0, 0, 0, 0, 0, 0, 0, 0, 0], [0.0125, 0, 0, 1.0, 0, 0, 0, 0, 0, 0]]
    f = write(tmp_path, {"sim": {"duration": 0.05, "ctrl_rate": 100, "log_rate": 1000},
                         "controller": {"open_loop": {"script": rows}}})
    r, _ = run_to_dir(f, tmp_path / "o")
    base = r["cmd_f_z"][0]
    step = r["cmd_f_z"] - base
    # The script changes at 12.5 ms; the 100 Hz controller sees it at 20 ms and holds it.
    assert np.all(step[r.t < 0.02 - 1e-12] == 0.0)
    assert np.allclose(step[r.t >= 0.02 - 1e-12], 1.0)


def test_csv_script(tmp_path):
    (tmp_path / "script.csv").write_text(
        "t,f_x,f_y,f_z,M_x,M_y,M_z,tau_1,tau_2,tau_3\n0,0,0,0,0,0,0,0,0,0\n0.02,0,0,0,0.5,0,0,0,0,0\n")
    f = write(tmp_path, {"sim": {"duration": 0.04}, "controller": {"open_loop": {"csv": "script.csv"}}})
    r, _ = run_to_dir(f, tmp_path / "o")
    m = r["cmd_M_x"] - r["cmd_M_x"][0]  # on top of the hover wrench
    assert np.all(m[r.t < 0.02 - 1e-12] == 0.0)
    assert np.allclose(m[r.t >= 0.02 - 1e-12], 0.5)
    assert np.abs(r["w_x"][-1]) > 0  # the moment acted


@pytest.mark.parametrize("case,data,status", [
    ("ground", {"controller": {"open_loop": {"wrench": "zero"}}, "limits": {"ground_z": -0.05}}, "ground_strike"),
    ("tilt", {"controller": {"open_loop": {"script": [[0.0, 0, 0, 0, 3.0, 0, 0, 0, 0, 0]]}},
              "limits": {"tilt_max_deg": 10}}, "tilt_limit"),
    ("bound", {"controller": {"open_loop": {"wrench": [0, 0, 200.0, 0, 0, 0]}},
               "limits": {"velocity_bound": 1.0}}, "state_bound"),
])
def test_exit_statuses_keep_the_log(case, data, status, tmp_path, capsys):
    f = write(tmp_path, {"sim": {"duration": 5.0, "log_rate": 100}, **data})
    out = tmp_path / "o"
    code = main(["run", str(f), "--out", str(out)])
    capsys.readouterr()
    assert code == 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == status and summary["message"]
    r = SimResult.load_parquet(out / "log.parquet")
    assert r.status == status
    assert 0.0 < r.t[-1] < 5.0 and len(r.t) > 3  # the log runs up to the failure
    assert r.t_end == pytest.approx(r.t[-1])


class NaNController:
    name = "nan"

    def reset(self):
        pass

    def update(self, t, meas, ref):
        f = np.array([0.0, 0.0, 80.0 if t < 0.05 else np.nan])
        return Command(f, np.zeros(3), np.zeros(3))

    def log_values(self):
        return {}


def test_diverged_status_on_nan(hexa):
    plant = CoupledPlant(hexa)
    init = PlantState(np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3), hexa.arm.q_home.copy(), np.zeros(3))
    res = simulate(plant, NaNController(), Hold(np.zeros(3), JointHold(hexa.arm.q_home)),
                   actuators=Actuators(hexa, "ideal_wrench"), initial=init, sim=SimConfig(duration=1.0, log_rate=100))
    assert res.status == "diverged" and "not finite" in res.message
    assert 0.04 < res.t_end < 0.1 and len(res.t) >= 5


def test_limits_are_checked_with_their_named_thresholds():
    from aeroarm.simulation.loop import check_state
    from aeroarm.geometry import Rx

    z = np.zeros(3)
    s = PlantState(z, Rx(math.radians(30)), z, z, z, z)
    assert check_state(s, Limits(tilt_max_deg=31)) is None
    assert check_state(s, Limits(tilt_max_deg=29))[0] == "tilt_limit"
    s = PlantState(np.array([0, 0, -1.0]), np.eye(3), z, z, z, z)
    assert check_state(s, Limits(ground_z=-0.5))[0] == "ground_strike"
    assert check_state(s, Limits(ground_z=None)) is None
    s = PlantState(z, np.eye(3), z, z, z, np.array([0, 0, 50.0]))
    assert check_state(s, Limits(joint_rate_bound=10))[0] == "state_bound"


def test_decoupled_and_coupled_both_run_the_same_scenario(tmp_path):
    for plant in ("decoupled", "coupled"):
        b = load_and_build(write(tmp_path, DISTURBED), [f"sim.plant={plant}", "sim.duration=0.2"])
        r = run_built(b)
        assert r.status == "completed" and r.meta["plant"] == plant


def test_set_overrides(tmp_path):
    b = load_and_build("hover_open_loop", ["sim.duration=0.25", "sim.plant=decoupled", "initial.position=[1, 2, 3]",
                                           "platform.uav.mass=8.0"])
    assert b.spec.sim.duration == 0.25 and b.spec.sim.plant == "decoupled"
    assert b.initial.p_W.tolist() == [1.0, 2.0, 3.0] and b.platform.uav.mass == 8.0


def test_demo_scenario_holds_its_hover(tmp_path, capsys):
    assert main(["run", "hover_open_loop", "--out", str(tmp_path / "d"), "--set", "sim.duration=1"]) == 0
    out = capsys.readouterr().out
    assert "completed" in out
    r = SimResult.load_parquet(tmp_path / "d" / "log.parquet")
    assert np.abs(np.column_stack([r["p_x"], r["p_y"], r["p_z"]])).max() < 1e-8


def test_uncertainty_scales_the_plant_not_the_controller(tmp_path):
    b = load_and_build({"platform": "hexa", "sim": {"duration": 0.5},
                        "uncertainty": {"uav_mass": 1.2, "uav_inertia": 1.2, "arm_mass": 1.2, "tool_mass": 1.5}})
    nominal, truth = b.platform, b.plant_platform
    assert truth.uav.mass == pytest.approx(9.0) and np.allclose(truth.uav.J, 1.2 * nominal.uav.J)
    assert truth.arm.moving_mass == pytest.approx(1.2 * (0.567 - 0.15) + 1.5 * 0.15)
    b12 = load_and_build({"platform": "hexa", "uncertainty": {"arm_mass": 1.2, "tool_mass": 1.2}})
    q = nominal.arm.q_home
    assert np.allclose(b12.plant_platform.arm.H(q), 1.2 * nominal.arm.H(q), rtol=1e-12, atol=1e-15)
    assert np.allclose(b12.plant_platform.arm.G(q), 1.2 * nominal.arm.G(q), rtol=1e-12, atol=1e-15)
    # The open-loop hover wrench is the nominal one, so the heavier plant sinks.
    r = run_built(b)
    assert r["p_z"][-1] < -0.05
    b0 = load_and_build({"platform": "hexa", "sim": {"duration": 0.5}})
    assert abs(run_built(b0)["p_z"][-1]) < 1e-9


def test_branch_acts_through_the_loop_on_both_plants(tmp_path):
    # The UAV is pushed forward (open-loop +x force) while the EE holds a branch grasped at
    # t = 0.1 s whose hinge is 0.5 m in +y (branch along y): bending pulls the EE back (-x), the log
    # shows it, and the UAV feels it (coupled plant; decoupled plant only with ``reaction``).
    base = {"platform": "hexa", "sim": {"duration": 0.6, "log_rate": 1000},
            "controller": {"open_loop": {"script": [[0.0, 4.0, 0, 0, 0, 0, 0, 0, 0, 0]]}}}
    branch = {"type": "branch", "contact_time": 0.1, "stiffness": 24.0, "damping": 0.026,
              "base_offset": [0.0, 0.5, 0.0], "rest_direction": [0.0, -1.0, 0.0]}
    for plant in ("coupled", "decoupled"):
        free = run_built(load_and_build({**base, "sim": {**base["sim"], "plant": plant, "reaction": plant == "decoupled"}}))
        held = run_built(load_and_build({**base, "sim": {**base["sim"], "plant": plant, "reaction": plant == "decoupled"},
                                         "disturbances": [branch]}))
        F = held["dist_ee_F_x"]
        assert np.all(F[held.t < 0.1 - 1e-9] == 0.0)
        assert F[-1] < -0.003  # restoring, toward the rest position (the open-loop arm yields)
        assert np.abs(held["p_x"] - free["p_x"]).max() > 1e-5
        # Force consistent with the model: about K/L^2 times the lateral EE displacement since contact.
        k = int(np.searchsorted(held.t, 0.1))
        dy = held["ee_x"][-1] - held["ee_x"][k]
        assert abs(dy) > 2e-5
        assert F[-1] == pytest.approx(-24.0 / 0.25 * dy, rel=0.05, abs=0.03)

    # Without ``reaction`` the decoupled UAV never feels the branch.
    sim = {**base["sim"], "plant": "decoupled", "reaction": False}
    free = run_built(load_and_build({**base, "sim": sim}))
    held = run_built(load_and_build({**base, "sim": sim, "disturbances": [branch]}))
    assert np.array_equal(free["p_x"], held["p_x"]) and not np.array_equal(free["q_1"], held["q_1"])


def test_parquet_log_float_columns_byte_stream_split_round_trip(tmp_path):
    import pyarrow.parquet as pq

    cols = {"t": np.arange(5) * 0.1, "x": np.array([1.0, np.nan, np.inf, -np.inf, -0.0])}
    r = SimResult(cols, "completed", "ok", 0.4, {"seed": 3})
    r.save_parquet(tmp_path / "log.parquet")
    back = SimResult.load_parquet(tmp_path / "log.parquet")
    assert logs_identical(back, r) and np.signbit(back["x"][4])  # NaN, infinities and -0.0 kept
    assert back.status == "completed" and back.meta == {"seed": 3}
    meta = pq.ParquetFile(tmp_path / "log.parquet").metadata.row_group(0)
    for i in range(meta.num_columns):
        assert "BYTE_STREAM_SPLIT" in meta.column(i).encodings
    # A log without samples (a run that ended at once) writes and reads back too.
    empty = SimResult({"t": np.zeros(0)}, "diverged", "at once", 0.0, {})
    empty.save_parquet(tmp_path / "empty.parquet")
    assert len(SimResult.load_parquet(tmp_path / "empty.parquet").t) == 0


def test_the_log_carries_its_column_groups_and_the_report_reads_them(tmp_path):
    # One declaration of the columns (simulation.loop.log_columns): the run carries the groups, in
    # its Parquet file too, and the report takes the controller's columns from them, not from names.
    from aeroarm.reporting.runs import controller_columns
    from aeroarm.scenarios.build import run_to_dir
    from aeroarm.simulation.loop import LOG_GROUPS
    from aeroarm.simulation.result import SimResult

    res, _ = run_to_dir("helix_full_asmc", tmp_path / "r", ["sim.duration=0.05"])
    groups = res.meta["log_groups"]
    assert tuple(groups) == LOG_GROUPS
    assert sorted(c for g in groups.values() for c in g) == sorted(res.columns)  # each column in one group
    assert "ref_ee_x" in groups["reference"] and "uav_Delta_p_hat_1" in groups["controller"]
    back = SimResult.load_parquet(tmp_path / "r" / "log.parquet")
    assert back.meta["log_groups"] == groups
    assert controller_columns(back) == groups["controller"]
    # A controller column named like a loop column is still the controller's (no name matching).
    back.meta["log_groups"]["controller"] = groups["controller"] + ["q_1"]
    assert "q_1" in controller_columns(back)


class FailingLaw:
    """Hovers on a nominal thrust, then at ``t_fail`` does arithmetic that fails: a float division by
    zero, a solve with a singular matrix (an arm inertia gone singular), or a division under numpy's
    floating-point traps."""

    name = "failing+law"

    def __init__(self, kind, t_fail=0.05):
        self.kind, self.t_fail = kind, t_fail

    def reset(self):
        pass

    def update(self, t, meas, ref):
        if t >= self.t_fail - 1e-12:
            if self.kind == "zero_division":
                1.0 / (t - t)
            elif self.kind == "singular":
                np.linalg.solve(np.zeros((3, 3)), np.ones(3))
            else:
                with np.errstate(all="raise"):
                    np.float64(1.0) / np.float64(0.0)
        return Command(np.array([0.0, 0.0, 80.0]), np.zeros(3), np.zeros(3))

    def log_values(self):
        return {}


@pytest.mark.parametrize("kind,error", [("zero_division", "float division by zero (ZeroDivisionError)"),
                                        ("singular", "Singular matrix (LinAlgError)"),
                                        ("fp_trap", "divide by zero encountered in scalar divide (FloatingPointError)")])
def test_a_numerical_failure_in_a_control_law_ends_the_run_with_a_status(kind, error, hexa):
    from aeroarm.simulation.result import CONTROLLER_ERROR, STATUSES

    plant = CoupledPlant(hexa)
    init = PlantState(np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3), hexa.arm.q_home.copy(), np.zeros(3))
    res = simulate(plant, FailingLaw(kind), Hold(np.zeros(3), JointHold(hexa.arm.q_home)),
                   actuators=Actuators(hexa, "ideal_wrench"), initial=init, sim=SimConfig(duration=1.0, log_rate=100))
    assert res.status == CONTROLLER_ERROR and CONTROLLER_ERROR in STATUSES
    assert res.message == f"t = 0.050 s: controller failing+law: {error}"
    assert res.t_end == pytest.approx(0.05)
    assert res.t.tolist() == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04])  # the rows logged until then kept
    assert np.all(np.isfinite(res["p_z"]))


def test_a_controller_error_in_a_cli_run_writes_the_run_folder_and_exits_1(tmp_path, capsys, monkeypatch):
    # A law of the real controllers that divides by zero at t = 0.1 s (as an extreme gain or state would):
    # the run used to end with exit 3 and a traceback, its log lost.
    from aeroarm.controllers.composite import DecoupledController

    update = DecoupledController.update

    def failing(self, t, meas, ref):
        cmd = update(self, t, meas, ref)
        if t >= 0.1 - 1e-12:
            return float(cmd.f_B[2]) / 0.0
        return cmd

    monkeypatch.setattr(DecoupledController, "update", failing)
    out = tmp_path / "o"
    code = main(["run", "helix_full_ndobc", "--out", str(out), "--set", "sim.duration=0.3",
                 "--set", "sim.log_rate=100", "--set", "sim.engine=python"])  # (the patched update is Python's)
    std = capsys.readouterr()
    message = "t = 0.100 s: controller ndobc+ndob: float division by zero (ZeroDivisionError)"
    assert code == 1 and "Traceback" not in std.err and "internal error" not in std.err, std.err
    assert std.out.startswith(f"helix_full_ndobc: controller_error ({message})")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "controller_error" and summary["message"] == message
    r = SimResult.load_parquet(out / "log.parquet")
    assert r.status == "controller_error" and r.message == message
    assert r.t.tolist() == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.09])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]  # the folder in place, no .partial left
