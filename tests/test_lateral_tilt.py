"""The saturation-aware full pose of the fully actuated UAV (``lateral: tilt``, issue 13) and the
allocator's priority order (``sim.allocation_priority``).

The law: where the lateral part of the force demand exceeds what the tilted rotors give, ``b3d`` tilts
toward the demand just enough that the rest fits (laws_ndob.lateral_tilt), yaw kept; level when it fits.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from aeroarm import _jit

from aeroarm.controllers import laws_ndob as laws
from aeroarm.controllers.allocation import PRIORITIES_FULL, Allocator, lateral_authority
from aeroarm.controllers.asmc import ASMC, ASMCPoles
from aeroarm.controllers.ndobc import NDOBC, NDOBCGains, lateral_limit
from aeroarm.errors import ConfigError
from aeroarm.geometry import euler_zyx_of
from aeroarm.scenarios.build import Unset, load_and_build, run_built

DT = 1e-3


def tilted_frame(F, psi, f_lat, soft):
    roll, pitch, theta, L = laws.lateral_tilt(F, psi, f_lat, soft)
    R_d = laws.attitude_from_euler((roll, pitch, psi), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))[0]
    return R_d, theta, L


@pytest.mark.parametrize("psi", [0.0, 0.7, -2.5])
def test_level_while_the_lateral_demand_fits(psi):
    for F in ([10.0, 0.0, 90.0], [-7.0, 9.0, 80.0], [0.0, 0.0, 95.0]):
        roll, pitch, theta, L = laws.lateral_tilt(F, psi, 15.0, 0.2)  # |F_xy| <= (1 - 0.2) 15 N
        assert (roll, pitch, theta) == (0.0, 0.0, 0.0)
        assert L == pytest.approx(math.hypot(F[0], F[1]))


@pytest.mark.parametrize("psi", [0.0, 0.4, 2.9, -1.2])
@pytest.mark.parametrize("F", [[30.0, 0.0, 90.0], [-12.0, 25.0, 85.0], [3.0, -40.0, 100.0]])
def test_tilted_the_remaining_lateral_part_is_the_limit_and_yaw_is_kept(F, psi):
    F = np.array(F)
    f_lat = 15.0
    R_d, theta, L = tilted_frame(F, psi, f_lat, 0.0)  # soft = 0: the smallest tilt
    f_B = R_d.T @ F
    assert math.hypot(f_B[0], f_B[1]) == pytest.approx(f_lat, rel=1e-12)  # |F| sin(phi - theta) = f_lat_max
    assert euler_zyx_of(R_d)[2] == pytest.approx(psi, abs=1e-12)  # R_d's yaw is psi_d
    b3 = R_d[:, 2]
    assert np.dot(b3, np.cross([0.0, 0.0, 1.0], F)) == pytest.approx(0.0, abs=1e-12)  # tilted toward F
    phi = math.atan2(math.hypot(F[0], F[1]), F[2])
    assert math.acos(b3[2]) == pytest.approx(theta, abs=1e-12) and 0.0 < theta < phi
    # the smallest tilt: a little less leaves more than f_lat_max
    assert np.linalg.norm(F) * math.sin(phi - 0.99 * theta) > f_lat


def test_the_tilt_engages_smoothly():
    # theta(h) along a lateral demand through the engage point (1 - soft) f_lat_max: continuous with a
    # continuous slope (soft_limit), where the hard limit (soft = 0) has a kink.
    h = np.linspace(5.0, 25.0, 4001)

    def thetas(soft):
        return np.array([laws.lateral_tilt((x, 0.3 * x, 90.0), 0.2, 15.0, soft)[2] for x in h])

    for soft, smooth in ((0.2, True), (0.0, False)):
        th = thetas(soft)
        assert np.abs(np.diff(th)).max() < 1e-3  # continuous
        slope = np.diff(th) / np.diff(h)
        jump = np.abs(np.diff(slope)).max()
        assert bool(jump < 1e-4) is smooth, (soft, jump)


def test_lateral_authority_is_what_the_allocator_can_meet(hexa):
    w = hexa.static_hover_wrench()
    a = lateral_authority(hexa.uav, w, 36)
    k = int(np.argmin(a))
    beta = 2.0 * math.pi * k / 36
    d = np.array([math.cos(beta), math.sin(beta), 0.0, 0.0, 0.0, 0.0])
    al = Allocator(hexa.uav, hover_thrusts=hexa.hover_thrusts())
    inside = al.solve(w + 0.999 * a[k] * d)
    outside = al.solve(w + 1.05 * a[k] * d)
    assert not inside.saturated and np.allclose(inside.applied, w + 0.999 * a[k] * d, atol=1e-8)
    assert outside.saturated


def test_the_limit_scales_with_the_margin_and_falls_with_the_thrust(hexa):
    lo = lateral_limit(hexa, hexa.uav, hexa.g, NDOBCGains(lateral="tilt", lateral_margin=0.5))
    hi = lateral_limit(hexa, hexa.uav, hexa.g, NDOBCGains(lateral="tilt", lateral_margin=1.0))
    assert lo.tilt and hi.tilt and lo.f_lat_max == pytest.approx(0.5 * hi.f_lat_max)
    assert hi.slope < 0.0  # more thrust, less room for lateral force on tilted rotors
    # the linear model against the authority at 1.1 x hover (between the two points it is fitted to)
    w = 1.1 * hexa.static_hover_wrench()
    at = laws.lateral_limit_at(w[:3], hi.f_lat_max, hi.slope, hi.f_hover)
    assert at == pytest.approx(float(np.min(lateral_authority(hexa.uav, w))), rel=0.02)
    assert lateral_limit(hexa, hexa.uav, hexa.g, NDOBCGains()).tilt is False


def test_tilt_is_refused_on_an_under_actuated_uav(octo):
    with pytest.raises(ConfigError, match="gains.lateral"):
        NDOBC(octo, NDOBCGains(lateral="tilt"), dt=DT)
    with pytest.raises(ConfigError, match="gains.lateral"):
        ASMC(octo, ASMCPoles(lateral="tilt"), dt=DT)


def test_tilt_mode_is_the_level_law_while_the_demand_fits(hexa):
    level, tilt = NDOBC(hexa, dt=DT), NDOBC(hexa, NDOBCGains(lateral="tilt"), dt=DT)
    S = laws.uav_initial_state()
    x = (np.array([0.01, -0.02, 0.0]), np.zeros(3), np.eye(3), np.zeros(3))
    u = (np.array([0.0, 0.0, 80.0]), np.zeros(3))
    r = (np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), 0.3, 0.0, 0.0, np.array([0.0, 0.0, 0.3]),
         np.zeros(3), np.zeros(3))
    S1, S2 = S, S
    for _ in range(5):
        f1, M1, S1, o1 = laws.uav_step(level.P, S1, x, u, r)
        f2, M2, S2, o2 = laws.uav_step(tilt.P, S2, x, u, r)
        assert np.array_equal(f1, f2) and np.array_equal(M1, M2) and np.array_equal(o1.R_d, o2.R_d)
    # a lateral demand beyond the limit: R_d tilted, yaw kept, and the demand's lateral part in R_d within it
    x = (np.array([1.0, 0.0, 0.0]), np.zeros(3), np.eye(3), np.zeros(3))
    f1, _, _, o1 = laws.uav_step(level.P, S1, x, u, r)
    f2, _, _, o2 = laws.uav_step(tilt.P, S2, x, u, r)
    assert abs(o2.A[0]) > tilt.P.f_lat_max and np.array_equal(f1, f2)  # the force law itself is (31)
    lim = laws.lateral_limit_at(o2.A, tilt.P.f_lat_max, tilt.P.f_lat_slope, tilt.P.f_hover)
    in_Rd = o2.R_d.T @ o2.A
    assert math.hypot(in_Rd[0], in_Rd[1]) <= lim + 1e-9
    assert euler_zyx_of(o2.R_d)[2] == pytest.approx(0.3, abs=1e-12) and abs(euler_zyx_of(o2.R_d)[1]) > 1e-3


def test_the_priority_order_decides_what_the_allocator_gives_up(hexa):
    w = hexa.static_hover_wrench() + np.array([0.0, 35.0, 0.0, 0.0, 0.0, 0.0])  # beyond the lateral authority
    res = {p: Allocator(hexa.uav, hover_thrusts=hexa.hover_thrusts(), priority=p).solve(w) for p in PRIORITIES_FULL}
    yaw = {p: abs(r.unallocated[5]) for p, r in res.items()}
    lat = {p: abs(r.unallocated[1]) for p, r in res.items()}
    assert yaw["attitude_first"] < 0.1 * yaw["yaw_last"]  # yaw held, the lateral force given up
    assert lat["attitude_first"] > lat["yaw_last"]
    with pytest.raises(ValueError, match="allocation priority"):
        Allocator(hexa.uav, priority="yaw_first")


def lateral_peak_run(name, lateral):
    """The fully actuated scenario on the coupled plant for 2.5 s with a lateral force of 30 N peak (at 1.25 s)
    beyond what the tilted rotors give at hover (about 20 N); the allocator's default priority (``auto``: spec
    C.3's, yaw given up first, when level; attitude_first under tilt)."""
    b = load_and_build(name, ["sim.plant=coupled", "sim.engine=python", "sim.duration=2.5",
                              f"controller.uav_gains.lateral={lateral}",
                              "disturbances.0.amplitude=[0.0, 30.0, 0.0]", "disturbances.0.frequency_hz=[0.2, 0.2, 0.2]",
                              Unset("disturbances.2"), Unset("disturbances.1")])
    r = run_built(b)
    assert r.status == "completed"
    yaw = np.degrees(np.abs(np.angle(np.exp(1j * (r["yaw"] - r["ref_psi"])))))
    ee = np.sqrt(sum((r[f"ee_{a}"] - r[f"ref_ee_{a}"]) ** 2 for a in "xyz"))
    T = np.stack([r[f"T_{i}"] for i in range(1, 7)])
    return yaw.max(), ee.max(), T


@pytest.mark.parametrize("name", ["helix_full_ndobc", "helix_full_asmc"])
def test_tilt_keeps_yaw_over_a_lateral_demand_peak(name, hexa):
    yaw_tilt, ee_tilt, T = lateral_peak_run(name, "tilt")
    yaw_level, ee_level, _ = lateral_peak_run(name, "level")
    assert yaw_tilt < 1.0 and T.min() >= hexa.uav.T_min.min() - 1e-9 and T.max() <= hexa.uav.T_max.max() + 1e-9
    assert yaw_level > 10.0  # without the mode the allocator gives yaw up
    assert ee_tilt < 0.1 * ee_level  # and position tracking beats the yaw-first allocator


def test_auto_priority_holds_the_attitude_when_the_controller_tilts():
    # sim.allocation_priority: auto (the default) is attitude_first under lateral: tilt, else spec C.3's yaw_last
    for lateral, want in (("tilt", "attitude_first"), ("level", "yaw_last")):
        for name in ("helix_full_ndobc", "helix_full_asmc"):
            b = load_and_build(name, ["sim.engine=python", f"controller.uav_gains.lateral={lateral}"])
            assert b.actuators.allocator.priority == want, (name, lateral)
    b = load_and_build("helix_full_ndobc", ["sim.engine=python", "controller.uav_gains.lateral=tilt",
                                            "sim.allocation_priority=position_first"])
    assert b.actuators.allocator.priority == "position_first"
    with pytest.raises(ConfigError, match="allocation_priority"):
        load_and_build("helix_full_ndobc", ["sim.allocation_priority=yaw_first"])


@pytest.mark.skipif(not _jit.ENABLED, reason="the compiled engine needs Numba (a dependency)")
@pytest.mark.parametrize("name", ["helix_full_ndobc", "helix_full_asmc"])
def test_tilt_runs_agree_between_engines(name):
    # the new parameter fields (f_lat_max, f_lat_slope, f_hover, ...) and state (tilt, tilt_d, tilt_dd) reach
    # the compiled whole-loop kernel through the layouts: both engines alike while the tilt is engaged
    # (TOL_WHOLE: the tilt's filtered second difference, alpha^2 / dt^2 ~ 6e4 here, amplifies the engines'
    # rounding differences in the plant, about 1e-13, into the moment: measured 1.6e-10)
    from .test_engine import TOL_WHOLE, worst_column

    runs = {}
    for engine in _jit.ENGINES:
        b = load_and_build(name, ["sim.plant=coupled", f"sim.engine={engine}", "sim.duration=1.5",
                                  "controller.uav_gains.lateral=tilt", "disturbances.0.amplitude=[0.0, 30.0, 0.0]",
                                  "disturbances.0.frequency_hz=[0.2, 0.2, 0.2]"])
        runs[engine] = run_built(b)
    a, p = runs["compiled"], runs["python"]
    assert a.status == p.status == "completed"
    assert np.degrees(np.hypot(p["uav_rpy_d_1"], p["uav_rpy_d_2"])).max() > 1.0  # the tilt engaged
    worst, where = worst_column(a, p)
    assert worst < TOL_WHOLE, (worst, where)
