"""Rotor layouts that cannot produce every wrench axis (issue 12, "Trust"): a 3-rotor ring and a
quadrotor whose rotors all spin the same way. What the rotors cannot produce is logged as
unallocated in every allocation branch; the layout's rank and controllable axes are stated; a
layout that cannot hover, or cannot control the axes its UAV controller needs, is refused."""

import math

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
