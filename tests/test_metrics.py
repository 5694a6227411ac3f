"""Metrics (spec Part 2 E): the statistic of Tables 1-4, end-effector error, claim helpers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aeroarm.geometry import Rz
from aeroarm.metrics import (
    cancel_tilt,
    difference_stats,
    dominant_frequency,
    ee_difference_table,
    ee_error,
    ee_target,
    joint_states,
    lumped_force_eq,
    lumped_joint_torque_eq,
    lumped_moment_eq,
    max_abs,
    mean_cancel_tilt,
    paper_table,
    relative_rms_error,
    rms,
    rms_window,
    rotations_from_quat,
    state_column,
)
from aeroarm.scenarios.build import load_and_build, run_built
from aeroarm.simulation.result import SimResult

STATES = ("x", "y", "z", "roll", "pitch", "yaw", "q1", "q2", "q3")
COLS = ("p_x", "p_y", "p_z", "roll", "pitch", "yaw", "q_1", "q_2", "q_3")


def _result(t, **cols) -> SimResult:
    c = {"t": np.asarray(t, float)}
    for name in COLS:
        c[name] = np.asarray(cols.get(name, np.zeros_like(c["t"])), float)
    return SimResult(c, "completed", "synthetic", float(c["t"][-1]))


def _grid(duration=20.0, rate=1000.0):
    return np.arange(int(round(duration * rate))) / rate  # whole periods, endpoint excluded


def _hover(extra: dict | None = None, *, platform="hexa", duration=0.5):
    """Open-loop hover on the decoupled (paper) plant, logged at 1 kHz."""
    d = {"platform": platform, "sim": {"duration": duration, "plant": "decoupled", "log_rate": 1000},
         "initial": {"position": [0.0, 0.0, 0.0]}, "reference": {"type": "hold"},
         "controller": {"open_loop": {"wrench": "hover", "tau": "gravity"}}, "disturbances": []}
    for k, v in (extra or {}).items():
        if k == "sim_extra":
            d["sim"].update(v)
        else:
            d[k] = v
    b = load_and_build(d)
    return b, run_built(b)


# -- E.1 statistic ------------------------------------------------------------------------------------
def test_state_names_map_to_log_columns():
    assert [state_column(s) for s in STATES] == list(COLS)
    assert state_column("phi") == "roll" and state_column("q_2") == "q_2" and state_column("p_y") == "p_y"
    assert joint_states(3) == ("q1", "q2", "q3")
    with pytest.raises(ValueError, match="unknown state 'speed'"):
        state_column("speed")


def test_sinusoidal_difference_gives_closed_form_sd_over_mean():
    t = _grid()
    A_m, A_rad = 0.02, math.radians(3.0)
    ideal = _result(t, p_x=0.1 * t, roll=0.05 + 0 * t)
    dist = _result(t, p_x=0.1 * t + A_m * np.sin(2 * np.pi * 0.25 * t),
                   roll=0.05 + A_rad * np.sin(2 * np.pi * 0.5 * t + 0.3))
    tab = paper_table(ideal, dist, ("x", "roll"))
    x, r = tab["x"], tab["roll"]
    # closed forms: mean|A sin| = 2A/pi, SD = A/sqrt(2), SD/Mean = pi/(2 sqrt 2) = 1.1107
    assert x.unit == "cm" and r.unit == "deg"
    assert x.mean == pytest.approx(2 * 100 * A_m / math.pi, rel=1e-4)
    assert x.sd == pytest.approx(100 * A_m / math.sqrt(2), rel=1e-4)
    assert x.rms == pytest.approx(x.sd, rel=1e-4)
    assert r.mean == pytest.approx(2 * 3.0 / math.pi, rel=1e-4)
    for row in (x, r):
        assert row.sd_over_mean == pytest.approx(math.pi / (2 * math.sqrt(2)), rel=1e-4)
        assert row.n == t.size
    # the SD of |d| would give ~0.48, not 1.11: the reading of E.1 is the signed SD
    abs_d = np.abs(A_m * np.sin(2 * np.pi * 0.25 * t))
    assert np.std(abs_d) / np.mean(abs_d) == pytest.approx(0.483, abs=1e-2)


def test_constant_difference_units_and_zero_sd():
    t = _grid(2.0, 100.0)
    ideal = _result(t)
    dist = _result(t, p_x=-0.01 + 0 * t, p_z=0.025 + 0 * t, pitch=0.1 + 0 * t, q_3=-0.02 + 0 * t)
    tab = paper_table(ideal, dist, STATES)
    assert tab["x"].mean == pytest.approx(1.0) and tab["x"].sd == pytest.approx(0.0, abs=1e-12)
    assert tab["x"].mean_signed == pytest.approx(-1.0)
    assert tab["z"].mean == pytest.approx(2.5)
    assert tab["pitch"].mean == pytest.approx(math.degrees(0.1)) and tab["pitch"].unit == "deg"
    assert tab["q3"].mean == pytest.approx(math.degrees(0.02))
    assert tab["q3"].sd == pytest.approx(0.0, abs=1e-12)
    assert tab["y"].mean == 0.0 and math.isnan(tab["y"].sd_over_mean)
    assert [r["state"] for r in tab.as_rows()] == list(STATES)
    # a prismatic joint can be reported in cm
    tab2 = paper_table(ideal, dist, ("q3",), kinds={"q3": "length"})
    assert tab2["q3"].unit == "cm" and tab2["q3"].mean == pytest.approx(2.0)


def test_angle_difference_is_wrapped():
    t = _grid(1.0, 100.0)
    ideal = _result(t, yaw=math.radians(-179.5) + 0 * t)
    dist = _result(t, yaw=math.radians(-179.5 + 359.0) + 0 * t)  # 359 deg apart = -1 deg
    row = paper_table(ideal, dist, ("yaw",))["yaw"]
    assert row.mean_signed == pytest.approx(-1.0)
    assert row.mean == pytest.approx(1.0)
    # positions are not wrapped
    d2 = _result(t, p_x=2 * math.pi + 0 * t)
    assert paper_table(_result(t), d2, ("x",))["x"].mean == pytest.approx(200 * math.pi)


def test_time_window_and_mismatched_grids():
    t = _grid(10.0, 100.0)
    ideal = _result(t)
    dist = _result(t, p_y=np.where(t < 5.0, 1.0, 0.01))
    assert paper_table(ideal, dist, ("y",), t_min=5.0)["y"].mean == pytest.approx(1.0)
    assert paper_table(ideal, dist, ("y",), t_min=5.0)["y"].n == 500
    with pytest.raises(ValueError, match="time grids differ: ideal has 1000 samples"):
        paper_table(ideal, _result(t[:-3]), ("x",))
    with pytest.raises(ValueError, match="time grids differ at sample 0"):
        paper_table(ideal, _result(t + 0.001), ("x",))
    with pytest.raises(ValueError, match="no samples"):
        paper_table(ideal, dist, ("x",), t_min=20.0)
    with pytest.raises(ValueError, match="non-finite"):
        difference_stats(np.array([0.0, np.nan]))


# -- E.2 end-effector error -------------------------------------------------------------------------
def test_ee_error_zero_when_the_uav_holds_the_reference():
    b, r = _hover(duration=0.3)
    e = ee_error(r, b.platform)
    assert e.e_W.shape == (r.t.size, 3)
    assert e.max_norm < 1e-9
    s = e.summary()
    assert s["mean_norm_m"] < 1e-9 and s["n"] == r.t.size
    # the target at q_home with a level body: P_d + fk(q_home), fk includes the mount (Table D)
    p_home = np.array([0.10 + 0.3 * math.sqrt(2), 0.0, -0.20])  # 0.424 m ahead of the shoulder
    assert np.allclose(ee_target(r, b.platform)[0], p_home, atol=1e-9)


def test_ee_error_of_a_position_offset():
    off = np.array([0.3, -0.2, 0.15])
    b, r = _hover({"reference": {"type": "hold", "position": off.tolist()}}, duration=0.2)
    e = ee_error(r, b.platform)
    # the UAV stays at the origin (open loop), the target moves by off: e_ee = -off on every sample
    assert np.allclose(e.e_W, -off, atol=1e-9)
    assert e.mean_norm == pytest.approx(np.linalg.norm(off), rel=1e-9)


def test_ee_error_of_a_yaw_offset_is_the_rotated_lever_arm():
    psi = math.radians(30.0)
    b, r = _hover({"reference": {"type": "hold", "psi_deg": 30.0}}, duration=0.2)
    e = ee_error(r, b.platform)
    L = 0.10 + 0.3 * math.sqrt(2)  # forward lever arm of the tip at q_home [m]
    by_hand = np.array([L * (1 - math.cos(psi)), -L * math.sin(psi), 0.0])
    assert np.allclose(e.e_W, by_hand, atol=1e-9)
    p_B = np.array([L, 0.0, -0.20])
    assert np.allclose(e.e_W[0], p_B - Rz(psi) @ p_B, atol=1e-12)


def test_ee_difference_table_of_a_disturbed_run():
    b0, ideal = _hover(duration=0.3)
    F = [2.0, -1.0, 0.5]
    b1, dist = _hover({"disturbances": [{"type": "constant", "uav_force": F}]}, duration=0.3)
    tab = ee_difference_table(ideal, dist, b0.platform)
    # no rotation: the EE moves with the UAV, d = F t^2 / (2 m) per axis
    t = ideal.t
    m = b0.platform.uav.mass
    for i, a in enumerate("xyz"):
        expected = 100 * np.mean(np.abs(F[i]) * t**2 / (2 * m))
        assert tab[f"ee_{a}"].mean == pytest.approx(expected, rel=1e-3)
        assert tab[f"ee_{a}"].unit == "cm"
    assert tab["ee_norm"].mean > 0
    with pytest.raises(ValueError, match="time grids differ"):
        ee_difference_table(ideal, _hover(duration=0.2)[1], b0.platform)


# -- claim helpers -----------------------------------------------------------------------------------
def test_dominant_frequency_recovers_a_sinusoid():
    rng = np.random.default_rng(3)
    t = np.arange(0, 30.0, 0.001)
    x = (2.0 * np.sin(2 * np.pi * 0.27 * t + 0.4) + 0.3 * np.sin(2 * np.pi * 1.3 * t)
         + 0.05 * rng.normal(size=t.size))
    df = dominant_frequency(t, x, t_min=5.0)
    assert df.resolution_hz == pytest.approx(1 / 25.0, rel=1e-3)
    assert abs(df.bin_hz - 0.27) <= df.resolution_hz / 2 + 1e-12
    assert df.frequency_hz == pytest.approx(0.27, abs=0.005)
    assert df.amplitude == pytest.approx(2.0, rel=0.2)
    assert dominant_frequency(t, x, f_min=1.0).frequency_hz == pytest.approx(1.3, abs=0.01)
    with pytest.raises(ValueError, match="non-uniform"):
        dominant_frequency(np.r_[t[:100], t[101:200]], x[:199])


def test_rms_windows_and_tilt_bound():
    t = np.arange(0, 10.0, 0.01)
    x = np.where(t < 3.0, 5.0, np.sin(2 * np.pi * t))
    assert max_abs(t, x, t_min=3.0) == pytest.approx(1.0, abs=1e-3)
    assert max_abs(t, x, t_max=2.0) == 5.0
    assert rms_window(t, x, t_min=3.0) == pytest.approx(1 / math.sqrt(2), rel=1e-2)
    assert rms([3.0, -3.0]) == 3.0
    assert relative_rms_error(t, 1.1 * x, x, t_min=3.0) == pytest.approx(0.1, rel=1e-9)
    # E.3 item 6: (2/pi) arctan(F / (m g)); F = m g gives exactly (2/pi)(pi/4) = 0.5 rad
    m, g = 8.07, 9.81
    assert cancel_tilt(m * g, m, g) == pytest.approx(math.pi / 4)
    assert mean_cancel_tilt(m * g, m, g) == pytest.approx(0.5)
    assert mean_cancel_tilt(10.0, 1.2 * m, degrees=True) == pytest.approx(
        math.degrees(2 / math.pi * math.atan(10.0 / (1.2 * m * 9.81))))
    with pytest.raises(ValueError, match="mass and g must be positive"):
        cancel_tilt(1.0, 0.0)


def test_lumped_force_recovers_an_injected_constant_force_on_a_tilted_hover():
    F = np.array([3.0, -2.0, 1.5])
    b, r = _hover({"disturbances": [{"type": "constant", "uav_force": F.tolist()}],
                   "initial": {"position": [0.0, 0.0, 0.0], "rpy_deg": [10.0, -5.0, 30.0]}})
    assert r.status == "completed"
    R = rotations_from_quat(r)
    assert np.allclose(R[0], b.initial.R_WB, atol=1e-12)
    D = lumped_force_eq(r, b.platform.uav.mass)
    assert np.allclose(D[1:], F, atol=1e-6)
    # a wrong model mass is visible in the lumped force: (m_hat - m) (v_dot + g e3)
    D2 = lumped_force_eq(r, 1.1 * b.platform.uav.mass)
    assert not np.allclose(D2[1:], F, atol=0.5)


def test_lumped_force_tracks_a_sinusoid_on_the_underactuated_octo():
    b, r = _hover({"disturbances": [{"type": "sinusoid", "target": "uav_force"}]}, platform="octo",
                  duration=1.0)
    assert np.allclose(r["app_f_x"], 0.0) and np.allclose(r["app_f_y"], 0.0)  # f R e3 only
    D = lumped_force_eq(r, b.platform.uav.mass)
    true = r.stack("dist_p_x", "dist_p_y", "dist_p_z")
    assert relative_rms_error(r.t[1:-1], D[1:-1], true[1:-1]) < 0.02


def test_lumped_joint_torque_and_moment_recover_injected_constants():
    tau = [0.05, -0.1, 0.04]
    Mo = [0.2, -0.1, 0.05]
    b, r = _hover({"disturbances": [{"type": "constant", "joint": tau, "uav_moment": Mo}]}, duration=0.4)
    assert np.abs(r["qd_2"]).max() > 1e-2  # the arm moved (open loop)
    # the decoupled plant's arm feels gravity in the body frame (sim.arm_gravity: attitude, the
    # default): the controller's model G(q, R) (measured attitude) recovers tau
    Dm_R = lumped_joint_torque_eq(r, b.platform)
    assert np.allclose(Dm_R[2:-2], tau, atol=2e-3)
    # a level-gravity model sees G(q, I) - G(q, R) on top (the UAV rolled)
    Dm = lumped_joint_torque_eq(r, b.platform, attitude_gravity=False)
    k = r.t.size - 3
    R = rotations_from_quat(r)[k]
    assert math.degrees(abs(r["roll"][k])) > 0.5
    q = r.stack("q_1", "q_2", "q_3")[k]
    arm = b.platform.arm
    assert np.allclose(Dm_R[k] - Dm[k], arm.G(q, R) - arm.G(q), atol=1e-9)
    # The one-pass RNEA form equals H q_dd + C q_d + G(q, R) - tau term by term.
    from aeroarm.metrics.signals import time_derivative

    qd_all = r.stack("qd_1", "qd_2", "qd_3")
    qdd = time_derivative(r.t, qd_all)[k]
    qd_k = qd_all[k]
    tau_k = r.stack("app_tau_1", "app_tau_2", "app_tau_3")[k]
    terms = arm.H(q) @ qdd + arm.C(q, qd_k) @ qd_k + arm.G(q, R) - tau_k
    assert np.allclose(Dm_R[k], terms, atol=1e-12)
    assert not np.allclose(Dm[k], tau, atol=2e-3)
    # with a level arm base (sim.arm_gravity: level) it is the level model that recovers tau
    b2, r2 = _hover({"disturbances": [{"type": "constant", "joint": tau, "uav_moment": Mo}],
                     "sim_extra": {"arm_gravity": "level"}}, duration=0.4)
    assert np.allclose(lumped_joint_torque_eq(r2, b2.platform, attitude_gravity=False)[2:-2], tau, atol=2e-3)
    Do = lumped_moment_eq(r, b.platform.uav.J)
    assert np.allclose(Do[2:-2], Mo, atol=2e-3)
    with pytest.raises(ValueError, match="columns"):
        lumped_force_eq(SimResult({"t": np.zeros(3)}, "completed", "", 0.0), 1.0)


def test_ee_body_targets_cache_returns_fresh_copies_of_the_forward_kinematics(hexa, rng):
    from aeroarm.metrics.ee import ee_body_targets

    arm = hexa.arm
    q_d = arm.q_home + rng.uniform(-0.5, 0.5, size=(40, 3))
    q_d[10:20] = q_d[9]  # held rows
    first = ee_body_targets(arm, q_d)
    assert np.allclose(first, [arm.fk(row.copy())[0] for row in q_d], atol=1e-15)
    first[:] = 0.0  # a caller writing into its result does not reach the cache
    again = ee_body_targets(arm, q_d)
    assert np.allclose(again, [arm.fk(row.copy())[0] for row in q_d], atol=1e-15)
    other = ee_body_targets(arm, q_d + 0.1)  # another reference is another entry
    assert not np.allclose(other, again)
