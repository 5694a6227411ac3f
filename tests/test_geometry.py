import math

import numpy as np
import pytest

from aeroarm import geometry as g


def random_R(rng):
    return g.so3_exp(rng.normal(size=3))


def test_hat_vee_identities(rng):
    for _ in range(20):
        a, b = rng.normal(size=3), rng.normal(size=3)
        R = random_R(rng)
        assert np.allclose(g.hat(a) @ b, np.cross(a, b))
        assert np.allclose(g.cross(a, b), np.cross(a, b))
        assert np.allclose(g.vee(g.hat(a)), a)
        assert np.allclose(g.hat(a).T, -g.hat(a))
        assert np.allclose(g.hat(R @ a), R @ g.hat(a) @ R.T)


def test_exp_log_round_trip(rng):
    for _ in range(50):
        w = rng.normal(size=3)
        w *= rng.uniform(0.0, 3.1) / np.linalg.norm(w)
        R = g.so3_exp(w)
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert math.isclose(np.linalg.det(R), 1.0, rel_tol=1e-12)
        assert np.allclose(g.so3_log(R), w, atol=1e-9)
    assert np.allclose(g.so3_log(np.eye(3)), 0.0)
    # Near pi the axis is still recovered (up to sign, which gives the same rotation).
    w = np.array([0.0, 0.0, math.pi - 1e-9])
    assert np.allclose(g.so3_exp(g.so3_log(g.so3_exp(w))), g.so3_exp(w), atol=1e-7)


def test_euler_matrix_matches_spec_P1(rng):
    for _ in range(20):
        phi, th, psi = rng.uniform(-1.4, 1.4, size=3)
        R = g.euler_zyx_to_R(phi, th, psi)
        c, s = math.cos, math.sin
        P1 = np.array([
            [c(psi) * c(th), c(psi) * s(th) * s(phi) - s(psi) * c(phi), c(psi) * s(th) * c(phi) + s(psi) * s(phi)],
            [s(psi) * c(th), s(psi) * s(th) * s(phi) + c(psi) * c(phi), s(psi) * s(th) * c(phi) - c(psi) * s(phi)],
            [-s(th), c(th) * s(phi), c(th) * c(phi)],
        ])
        assert np.allclose(R, P1, atol=1e-14)
        assert np.allclose(R, g.Rz(psi) @ g.Ry(th) @ g.Rx(phi), atol=1e-15)  # the product it writes out
        assert np.allclose(g.R_to_euler_zyx(R), [phi, th, psi], atol=1e-12)
        # The float form (used per step by the ASMC law) gives the same bits from an array or its rows.
        assert g.euler_zyx_of(R) == g.euler_zyx_of(tuple(map(tuple, R.tolist()))) == tuple(g.R_to_euler_zyx(R))


def test_euler_rate_matrix_by_finite_differences(rng):
    # w_B = W(phi, theta) eta_dot, with R_dot = R hat(w_B).
    for _ in range(10):
        eta = rng.uniform(-1.0, 1.0, size=3)
        eta_d = rng.normal(size=3)
        h = 1e-6
        R0 = g.euler_zyx_to_R(*(eta - h * eta_d))
        R1 = g.euler_zyx_to_R(*(eta + h * eta_d))
        R = g.euler_zyx_to_R(*eta)
        w_fd = g.vee(R.T @ (R1 - R0) / (2 * h))
        assert np.allclose(g.euler_rate_matrix(eta[0], eta[1]) @ eta_d, w_fd, atol=1e-8)


def test_quaternion_round_trip_and_orders(rng):
    for _ in range(50):
        R = random_R(rng)
        q = g.R_to_quat(R)
        assert math.isclose(np.linalg.norm(q), 1.0, rel_tol=1e-14)
        assert q[3] >= 0.0
        assert np.allclose(g.quat_to_R(q), R, atol=1e-12)
        assert np.allclose(g.wxyz_to_xyzw(g.xyzw_to_wxyz(q)), q)
    # (x, y, z, w) order: a rotation of pi/2 about z.
    q = g.R_to_quat(g.Rz(math.pi / 2))
    assert np.allclose(q, [0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)])
    assert np.allclose(g.xyzw_to_wxyz(q), [math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)])


def test_quaternion_matches_pinocchio_order(rng):
    import pinocchio as pin
    R = random_R(rng)
    q = g.R_to_quat(R)
    assert np.allclose(pin.Quaternion(q[3], q[0], q[1], q[2]).toRotationMatrix(), R, atol=1e-12)


def test_wrap_angle():
    assert g.wrap_angle(math.pi) == pytest.approx(math.pi)
    assert g.wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert g.wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert np.allclose(g.wrap_angle(np.array([0.1, 2 * math.pi + 0.1])), [0.1, 0.1])


def test_orthonormalize(rng):
    R = random_R(rng)
    Rn = g.orthonormalize(R + 1e-6 * rng.normal(size=(3, 3)))
    assert np.allclose(Rn.T @ Rn, np.eye(3), atol=1e-12)
    assert np.allclose(Rn, R, atol=1e-5)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_quaternion_branches_near_half_turn(axis):
    # A rotation of nearly pi has a negative trace: Shepperd's method then divides by the largest
    # diagonal entry, one branch per axis. Each branch must give the quaternion of the rotation.
    for angle in (math.pi - 1e-3, -(math.pi - 0.2), math.pi):
        w = np.zeros(3)
        w[axis] = angle
        R = g.so3_exp(w)
        q = g.R_to_quat(R)
        expected = np.zeros(4)
        expected[axis] = math.sin(0.5 * angle)
        expected[3] = math.cos(0.5 * angle)
        expected = expected if expected[3] >= 0 else -expected
        assert np.allclose(q, expected, atol=1e-12)
        assert np.allclose(g.quat_to_R(q), R, atol=1e-12)
