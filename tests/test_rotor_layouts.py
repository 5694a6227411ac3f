"""Rotor layouts that cannot produce every wrench axis (issue 12, "Trust"): a 3-rotor ring and a
quadrotor whose rotors all spin the same way. What the rotors cannot produce is logged as
unallocated in every allocation branch; the layout's rank and controllable axes are stated; a
layout that cannot hover, or cannot control the axes its UAV controller needs, is refused."""

import math
import re

import numpy as np
import pytest
import yaml

from aeroarm.config import validate
from aeroarm.controllers.allocation import Allocator
from aeroarm.models.multirotor import Multirotor
from aeroarm.models.schema import UAVSpec

G = 9.81
ARM_L = 0.3  # m, rotor arm length of the test layouts
C_TAU = 0.02  # m, the schema's default drag/thrust ratio

# A 3-rotor ring (spins cw, ccw, cw: the ring alternates them) and a "+" quadrotor whose four
# rotors all spin clockwise, both coplanar with parallel axes; a 2 kg UAV and no arm.
TRI_YAML = f"""
name: tri
g: {G}
uav:
  mass: 2.0
  inertia: [0.05, 0.05, 0.09]
  rotors:
    ring: {{count: 3, radius: {ARM_L}, thrust_max: 20.0}}
"""
QUAD_SAME_SPIN_YAML = f"""
name: quad_same_spin
g: {G}
uav:
  mass: 2.0
  inertia: [0.05, 0.05, 0.09]
  rotors:
    - {{position: [{ARM_L}, 0.0, 0.0], spin: cw, thrust_max: 15.0}}
    - {{position: [0.0, {ARM_L}, 0.0], spin: cw, thrust_max: 15.0}}
    - {{position: [-{ARM_L}, 0.0, 0.0], spin: cw, thrust_max: 15.0}}
    - {{position: [0.0, -{ARM_L}, 0.0], spin: cw, thrust_max: 15.0}}
"""


def uav_of(text: str, **ring_edit) -> Multirotor:
    d = yaml.safe_load(text)["uav"]
    if ring_edit:
        d["rotors"]["ring"].update(ring_edit)
    return Multirotor(validate(UAVSpec, d))


@pytest.fixture
def tri() -> Multirotor:
    return uav_of(TRI_YAML)


@pytest.fixture
def quad_same() -> Multirotor:
    return uav_of(QUAD_SAME_SPIN_YAML)


def least_squares_residual(Br: np.ndarray, wr: np.ndarray) -> np.ndarray:
    """``w_r - B_r T`` at a least-squares ``T`` (NumPy's SVD solver; the residual is unique)."""
    T, *_ = np.linalg.lstsq(Br, wr, rcond=None)
    return wr - Br @ T


# -- the allocator: the wrench it cannot produce is logged in the interior branch too ------------
def test_same_spin_quad_hover_logs_the_yaw_moment_it_cannot_cancel(quad_same):
    # Closed form: the rows f_z = [1 1 1 1] and M_z = c [1 1 1 1] are parallel. For the demand
    # (f_z, M_x, M_y, M_z) = (W, 0, 0, 0) the least-squares total thrust is s = W / (1 + c^2),
    # leaving f_z short by W c^2 / (1 + c^2) and an unwanted yaw moment M_z = c s.
    W = 2.0 * G
    al = Allocator(quad_same)
    sol = al.solve(np.array([0.0, 0.0, W, 0.0, 0.0, 0.0]))
    s = W / (1 + C_TAU ** 2)
    assert np.allclose(sol.thrusts, s / 4, atol=1e-12)  # inside the box: the interior branch
    assert sol.unallocated[5] == pytest.approx(-C_TAU * s, abs=1e-12)
    assert sol.unallocated[2] == pytest.approx(W * C_TAU ** 2 / (1 + C_TAU ** 2), abs=1e-12)
    assert np.allclose(sol.unallocated[[0, 1, 3, 4]], 0.0, atol=1e-12)
    assert sol.saturated and sol.unallocatable
    assert sol.axis_saturated.tolist() == [False, False, True, False, False, True]


def test_tri_ring_interior_residual_equals_the_least_squares_residual(tri, rng):
    # Demands off the range of B_r (a random direction of its left null space added to a
    # producible wrench), with least-squares thrusts inside the box: the interior branch.
    al = Allocator(tri)
    Br = al.Br
    U, sv, _ = np.linalg.svd(Br)
    null = U[:, np.sum(sv > 1e-9 * sv[0]):]
    assert null.shape[1] == 1  # rank 3 of 4 commanded rows
    for _ in range(200):
        T0 = rng.uniform(0.3, 0.7, size=3) * tri.T_max
        wr = Br @ T0 + null @ rng.normal(size=1) * rng.choice([1e-4, 1e-2, 1.0])
        w = np.zeros(6)
        w[al.rows] = wr
        sol = al.solve(w)
        assert np.all(sol.thrusts > tri.T_min) and np.all(sol.thrusts < tri.T_max)
        ref = least_squares_residual(Br, wr)
        assert np.max(np.abs(ref)) > 1e-6  # off the range, well beyond rounding
        assert np.allclose(sol.unallocated[al.rows], ref, rtol=0, atol=1e-12)
        assert np.allclose(sol.applied + sol.unallocated, w, rtol=0, atol=1e-12)
        assert sol.saturated and sol.unallocatable


def test_a_small_residual_is_flagged_and_rounding_is_not(tri, octo):
    # The tolerance sits between rounding (~1e-15 of the scale) and a real residual: a residual
    # of 1e-7 of the demand is flagged, the exact solve of a producible demand is not.
    al = Allocator(tri)
    U, sv, _ = np.linalg.svd(al.Br)
    n = U[:, -1]
    wr = al.Br @ (0.5 * tri.T_max)
    w = np.zeros(6)
    w[al.rows] = wr + 1e-7 * np.max(np.abs(wr)) * n / np.max(np.abs(n))
    sol = al.solve(w)
    assert sol.unallocatable and sol.saturated and np.max(np.abs(sol.unallocated)) > 1e-8
    w[al.rows] = wr
    sol = al.solve(w)
    assert not sol.unallocatable and not sol.saturated
    assert np.max(np.abs(sol.unallocated)) < 1e-12 * np.max(np.abs(wr))


@pytest.mark.parametrize("name", ["octo", "hexa"])
def test_full_rank_interior_residual_is_rounding_and_not_flagged(name, request, rng):
    P = request.getfixturevalue(name)
    al = P.allocator()
    for _ in range(100):
        w = P.uav.B @ (rng.uniform(0.2, 0.8, size=P.uav.n_rotors) * P.uav.T_max)
        sol = al.solve(w)
        assert not sol.saturated and not sol.unallocatable and not sol.axis_saturated.any()
        assert np.max(np.abs(sol.unallocated) / al.w_ref) < 1e-13
        assert np.allclose(sol.unallocated[al.rows], least_squares_residual(al.Br, w[al.rows]), atol=1e-12)


def test_saturated_branch_reports_unallocatable_too(quad_same):
    # A demand both outside the range and beyond the limits: the bounded branch logs w - B T and
    # also says that part of it is outside the range of B_r.
    al = Allocator(quad_same)
    sol = al.solve(np.array([0.0, 0.0, 200.0, 0.0, 0.0, 0.0]))
    assert np.allclose(sol.thrusts, quad_same.T_max)
    assert sol.saturated and sol.unallocatable and sol.axis_saturated[2] and sol.axis_saturated[5]
    assert np.allclose(sol.unallocated, [0, 0, 200.0 - 60.0, 0, 0, -C_TAU * 60.0], atol=1e-9)


def test_actuators_log_a_dropped_lateral_force(octo):
    # An under-actuated UAV cannot make a lateral body force: a commanded one is dropped and logged
    # (rotors and ideal_wrench modes alike), never silently.
    from aeroarm.controllers.actuators import Actuators
    from aeroarm.controllers.base import Command

    w = octo.static_hover_wrench()
    cmd = Command(np.array([3.0, -2.0, w[2]]), w[3:].copy(), np.zeros(octo.n_joints))
    for mode in ("rotors", "ideal_wrench"):
        app = Actuators(octo, mode).apply(cmd)
        assert app.f_B[:2].tolist() == [0.0, 0.0]
        assert app.unallocated[:2].tolist() == [3.0, -2.0], mode
        assert app.saturated and app.axis_saturated[:2].all() and not app.axis_saturated[2:].any(), mode
    cmd0 = Command(np.array([0.0, 0.0, w[2]]), w[3:].copy(), np.zeros(octo.n_joints))
    for mode in ("rotors", "ideal_wrench"):
        app = Actuators(octo, mode).apply(cmd0)
        assert not app.saturated and np.max(np.abs(app.unallocated)) < 1e-12


def test_ring_geometry_of_the_test_layouts(tri, quad_same):
    # The layouts are what the tests above assume.
    assert tri.spin.tolist() == [1.0, -1.0, 1.0] and quad_same.spin.tolist() == [1.0] * 4
    assert np.allclose(tri.positions[:, :2], [[ARM_L * math.cos(a), ARM_L * math.sin(a)]
                                              for a in np.radians([0, 120, 240])], atol=1e-15)
    assert np.allclose(tri.axes, [0, 0, 1]) and np.allclose(quad_same.axes, [0, 0, 1])


# -- the layout: rank and controllable axes of the 6 x n allocation matrix ------------------------
AXES = ("f_x", "f_y", "f_z", "M_x", "M_y", "M_z")


def controlled(uav):
    return [a for a, c in zip(AXES, uav.controllable) if c]


def test_closed_forms_of_rank_and_controllable_axes(tri, quad_same, octo, hexa):
    # Same-spin coplanar quad: the M_z row is c_tau times the f_z row, so rank B = 3 (a 6 x 4
    # matrix has rank 4 at most): f_z, M_x, M_y; yaw is not controllable.
    assert np.allclose(quad_same.B[5], C_TAU * quad_same.B[2])
    assert quad_same.rank == 3 and controlled(quad_same) == ["f_z", "M_x", "M_y"]
    assert quad_same.missing_axes() == ["M_z"] and not quad_same.fully_actuated
    # 3-rotor coplanar ring: three columns, rank 3; f_z, M_x, M_y (M_z then follows from them).
    assert tri.rank == 3 and controlled(tri) == ["f_z", "M_x", "M_y"] and tri.missing_axes() == ["M_z"]
    # The same quadrotor with alternating spins: rank 4, f_z and the three moments.
    quad = uav_of(QUAD_SAME_SPIN_YAML.replace("spin: cw", "spin: SPIN").replace("SPIN", "cw", 1)
                  .replace("SPIN", "ccw", 1).replace("SPIN", "cw", 1).replace("SPIN", "ccw", 1))
    assert quad.spin.tolist() == [1, -1, 1, -1]
    assert quad.rank == 4 and controlled(quad) == ["f_z", "M_x", "M_y", "M_z"] and quad.missing_axes() == []
    assert octo.uav.rank == 4 and controlled(octo.uav) == ["f_z", "M_x", "M_y", "M_z"]
    assert not octo.uav.fully_actuated
    assert hexa.uav.rank == 6 and controlled(hexa.uav) == list(AXES) and hexa.uav.fully_actuated
    assert octo.uav.describe_axes() == "rank 4: controls f_z, M_x, M_y, M_z; not f_x, f_y"


def test_tilted_quadrotor_is_under_actuated_not_fully():
    # Four rotors with alternating 30 deg cant: the 3 x 4 force rows have rank 3 (the old test of
    # full actuation), but B is 6 x 4 and can command four axes only: it is under-actuated.
    uav = uav_of(TRI_YAML, count=4, cant_deg=30.0)
    assert np.linalg.matrix_rank(uav.B[:3]) == 3
    assert uav.rank == 4 and not uav.fully_actuated
    assert list(uav.wrench_rows) == [2, 3, 4, 5] and controlled(uav) == ["f_z", "M_x", "M_y", "M_z"]
    assert uav_of(TRI_YAML, count=6, cant_deg=30.0).fully_actuated  # six tilted rotors: rank 6


def test_controllable_axes_on_random_layouts(rng):
    # Any layout: the controllable rows are independent and as many as rank B; each other row is a
    # combination of the controllable rows before it in the claim order.
    from aeroarm.models.multirotor import CONTROL_ORDER, allocation_matrix, controllable_axes

    for _ in range(300):
        n = int(rng.integers(1, 9))
        pos = rng.normal(size=(n, 3)) * 0.4
        if rng.random() < 0.5:
            pos[:, 2] = 0.0
        ax = np.tile([0.0, 0.0, 1.0], (n, 1)) if rng.random() < 0.5 else rng.normal(size=(n, 3))
        ax /= np.linalg.norm(ax, axis=1)[:, None]
        spin = rng.choice([-1.0, 1.0], size=n) if rng.random() < 0.7 else np.ones(n)
        B = allocation_matrix(pos, ax, spin, np.full(n, rng.choice([0.0, 0.02])))
        c = controllable_axes(B)
        assert int(c.sum()) == np.linalg.matrix_rank(B)
        for j, k in enumerate(CONTROL_ORDER):
            before = [i for i in CONTROL_ORDER[:j] if c[i]]
            if c[k]:
                continue
            if not before:
                assert np.allclose(B[k], 0.0, atol=1e-12)
                continue
            coef, *_ = np.linalg.lstsq(B[before].T, B[k], rcond=None)
            assert np.allclose(B[before].T @ coef, B[k], atol=1e-9)


# -- the hover check and the refusals -------------------------------------------------------------
def platform_file(tmp_path, text, name, **ring_edit):
    d = yaml.safe_load(text)
    if ring_edit:
        d["uav"]["rotors"]["ring"].update(ring_edit)
    f = tmp_path / f"{name}.yaml"
    f.write_text(yaml.safe_dump(d))
    return f


@pytest.mark.parametrize("text,name,missed", [(TRI_YAML, "tri", "M_z -0.13 N m"),
                                              (QUAD_SAME_SPIN_YAML, "quad_same_spin", "M_z -0.392 N m")])
def test_check_refuses_a_layout_that_cannot_hover(text, name, missed, tmp_path, capsys):
    # Before: both passed `aeroarm check` (exit 0, authority +nan): the pseudo-inverse hover thrusts
    # were inside the limits though they leave a yaw moment (c_tau W / 3 for the ring, c_tau W here).
    from aeroarm.cli import main

    f = platform_file(tmp_path, text, name)
    assert main(["check", str(f)]) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert cap.out == "" and len(lines) == 1 and "Traceback" not in cap.err
    line = lines[0]
    assert line.startswith(f"aeroarm: error: {name}.yaml: uav.rotors: got '")
    for needle in ("rank 3: controls f_z, M_x, M_y; not M_z, f_x, f_y", "hover the platform's weight 19.62 N",
                   missed, "unallocated"):
        assert needle in line, (needle, line)


def test_check_refuses_a_layout_that_hovers_but_cannot_hold_yaw(tmp_path, capsys):
    # A 3-rotor ring without drag torque (c_tau = 0) hovers (its hover wrench has no yaw moment),
    # but no UAV feedback controller can hold its yaw: refused, the missing axis named.
    from aeroarm.cli import main
    from aeroarm.models.platform import Platform

    f = platform_file(tmp_path, TRI_YAML, "tri_c0", c_tau=0.0)
    P = Platform.from_file(f)  # hovers
    assert P.uav.missing_axes() == ["M_z"]
    assert main(["check", str(f)]) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert cap.out == "" and len(lines) == 1
    for needle in ("tri_c0.yaml: uav.rotors", "rank 3", "controls f_z, M_x, M_y, M_z",
                   "every UAV feedback controller", "M_z not controllable", "open_loop"):
        assert needle in lines[0], (needle, lines[0])


@pytest.mark.parametrize("name", ["octo", "hexa"])
def test_check_prints_per_axis_controllability(name, capsys):
    from aeroarm.cli import main

    assert main(["check", name]) == 0
    out = capsys.readouterr().out
    if name == "octo":
        assert "controllable axes: f_x no, f_y no, f_z yes, M_x yes, M_y yes, M_z yes" in out
        assert "under-actuated (rank 4" in out
    else:
        assert "controllable axes: f_x yes, f_y yes, f_z yes, M_x yes, M_y yes, M_z yes" in out
        assert "fully actuated (rank 6" in out
    assert not re.search(r"\bnan\b", out, re.IGNORECASE)


def test_check_prints_no_nan_and_thrusts_within_limits_near_the_thrust_limit(tmp_path, capsys):
    # The octorotor with 10.3 N rotors hovers only with thrusts redistributed off the least-norm
    # solution. Before: `check` printed that solution (above T_max: margin -0.30 N) and held the
    # authority axes at a wrench it cannot reach exactly (M_x and M_z: +nan .. +nan).
    from aeroarm.cli import main
    from aeroarm.models.platform import PRESET_DIR

    d = yaml.safe_load((PRESET_DIR / "octo_s1000.yaml").read_text())
    d["uav"]["rotors"]["ring"]["thrust_max"] = 10.3
    f = tmp_path / "octo_weak.yaml"
    f.write_text(yaml.safe_dump(d))
    assert main(["check", str(f)]) == 0
    out = capsys.readouterr().out
    assert not re.search(r"\bnan\b", out, re.IGNORECASE)
    margin = float(out.split("min (T_max - T_hover) = ")[1].split(" N")[0])
    assert margin >= 0.0
    assert out.count(" .. ") == 4  # f_z, M_x, M_y, M_z, each a finite range


def hover_scenario(platform, uav_controller: str, **extra) -> dict:
    d = {"name": "layout_hover", "platform": platform,
         "sim": {"plant": "coupled", "actuator_model": "rotors", "dt": 0.001, "duration": 0.05,
                 "ctrl_rate": 1000, "log_rate": 1000},
         "reference": {"type": "hold"}, "controller": {"uav": uav_controller, "arm": "open_loop"}}
    d.update(extra)
    return d


@pytest.mark.parametrize("text", [TRI_YAML, QUAD_SAME_SPIN_YAML], ids=["tri", "quad_same_spin"])
def test_run_refuses_an_inline_platform_that_cannot_hover(text, tmp_path, capsys):
    # Before: `aeroarm run` completed (5 s of hover with asmc: spinning in yaw, then drifting)
    # with saturated = 0 and unalloc_* = 0 for the first ~2 s. Now: exit 2 before any step.
    from aeroarm.cli import main

    f = tmp_path / "scenario.yaml"
    f.write_text(yaml.safe_dump(hover_scenario(yaml.safe_load(text), "asmc")))
    out = tmp_path / "out"
    assert main(["run", str(f), "--out", str(out)]) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in cap.err and not out.exists()
    assert lines[0].startswith("aeroarm: error: scenario.yaml: platform.uav.rotors: got '")
    assert "M_z" in lines[0] and "hover" in lines[0]


@pytest.mark.parametrize("uav", ["asmc", "ndobc", "geometric", "pid"])
def test_run_refuses_a_feedback_controller_on_a_layout_without_yaw(uav, tmp_path, capsys):
    from aeroarm.cli import main

    f = platform_file(tmp_path, TRI_YAML, "tri_c0", c_tau=0.0)
    s = tmp_path / "scenario.yaml"
    s.write_text(yaml.safe_dump(hover_scenario(f.name, uav)))
    out = tmp_path / "out"
    assert main(["run", str(s), "--out", str(out)]) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and not out.exists()
    line = lines[0]
    assert line.startswith("aeroarm: error: scenario.yaml: platform (tri_c0.yaml): uav.rotors: "
                           "got '3 rotors, rank 3")
    for needle in (f"the UAV controller '{uav}' needs", "controls f_z, M_x, M_y, M_z",
                   "M_z not controllable"):
        assert needle in line, (needle, line)


def test_open_loop_on_a_layout_without_yaw_runs_and_logs_what_it_cannot_produce(tmp_path):
    # The open-loop controller needs no axis: the run goes ahead, and a scripted yaw moment that the
    # rotors cannot make is logged as unallocated and saturated from the first sample.
    from aeroarm.scenarios.build import load_and_build, run_built

    f = platform_file(tmp_path, TRI_YAML, "tri_c0", c_tau=0.0)
    d = hover_scenario(f.name, "open_loop")
    d["controller"]["open_loop"] = {"wrench": "hover", "tau": "zero", "script": [[0.0, 0, 0, 0, 0, 0, 0.05]]}
    s = tmp_path / "scenario.yaml"
    s.write_text(yaml.safe_dump(d))
    res = run_built(load_and_build(s))
    c = res.columns
    assert res.status == "completed" and len(c["t"]) == 51
    assert np.all(c["saturated"] == 1.0)
    assert np.allclose(c["unalloc_6"], 0.05, atol=1e-12) and np.allclose(c["app_M_z"], 0.0, atol=1e-12)
    assert np.max(np.abs(np.column_stack([c[f"unalloc_{i}"] for i in range(1, 6)]))) < 1e-12


@pytest.mark.parametrize("name", ["helix_under_asmc", "helix_full_ndobc"])
def test_paper_presets_still_load(name):
    from aeroarm.scenarios.build import load_and_build

    b = load_and_build(name)
    assert b.platform.uav.missing_axes() == []


def test_check_prints_words_not_nan_when_the_authority_program_fails(octo, monkeypatch):
    # Should the linear program of an axis find no thrusts, the summary says so instead of "+nan".
    import aeroarm.models.report as report

    monkeypatch.setattr(report, "wrench_authority", lambda uav, w0: {"f_z": (float("nan"), float("nan")),
                                                                     "M_x": (-1.0, 2.0)})
    out = report.platform_summary(octo)
    assert not re.search(r"\bnan\b", out, re.IGNORECASE)
    assert "f_z  not computed (the linear program found no thrusts)" in out
    assert re.search(r"M_x\s+-1\.00 \.\.\s+\+2\.00 N m", out)
