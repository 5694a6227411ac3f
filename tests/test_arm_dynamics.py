import numpy as np
import pinocchio as pin

from aeroarm.geometry import so3_exp

from . import _armref as ref


def states(arm, rng, k=10):
    for _ in range(k):
        yield arm.q_home + rng.uniform(-1.2, 1.2, size=arm.n), rng.normal(size=arm.n)


def test_H_symmetric_positive_definite_and_equal_to_eq16(hexa, rng):
    arm = hexa.arm
    for q, _ in states(arm, rng):
        H = arm.H(q)
        assert np.allclose(H, H.T, atol=1e-15)
        assert np.linalg.eigvalsh(H)[0] > 0
        assert np.allclose(H, ref.H_formula(arm.spec, q), atol=1e-12)
        # And equal to Pinocchio's CRBA on an independent copy of the model.
        M = pin.crba(arm.model, arm.model.createData(), q)
        assert np.allclose(H, np.triu(M) + np.triu(M, 1).T, atol=1e-14)
        # H is the caller's own array: the next evaluation does not change it.
        kept = H.copy()
        arm.H(q + 0.3)
        assert np.array_equal(H, kept) and np.array_equal(H, H.T)


def test_table_D_values_at_home(hexa):
    arm = hexa.arm
    H = arm.H(arm.q_home)
    # Spec Part 2 Table D, derived row: H_ii(q_home) = [0.0366, 0.0424, 0.0137], G = [0, 1.045, 0.354].
    assert np.allclose(np.diag(H), [0.0366, 0.0424, 0.0137], atol=5e-5)
    assert np.allclose(arm.G(arm.q_home), [0.0, 1.045, 0.354], atol=5e-4)
    assert abs(arm.moving_mass - 0.567) < 1e-12


def test_G_is_gradient_of_potential(hexa, rng):
    arm = hexa.arm
    h = 1e-6
    for q, _ in states(arm, rng, 6):
        for R in (np.eye(3), so3_exp(rng.normal(size=3) * 0.5)):
            G = arm.G(q, R)
            fd = np.zeros(arm.n)
            for i in range(arm.n):
                dq = np.zeros(arm.n)
                dq[i] = h
                fd[i] = (ref.potential(arm.spec, q + dq, R) - ref.potential(arm.spec, q - dq, R)) / (2 * h)
            assert np.allclose(G, fd, atol=1e-7)
            # The library's own potential agrees with the independent one.
            assert abs(arm.potential(q, R) - ref.potential(arm.spec, q, R)) < 1e-12


def test_Hdot_minus_2C_is_skew(hexa, rng):
    arm = hexa.arm
    h = 1e-6
    for q, qd in states(arm, rng):
        C = arm.C(q, qd)
        Hdot = (arm.H(q + h * qd) - arm.H(q - h * qd)) / (2 * h)
        assert np.linalg.norm(Hdot - C - C.T) < 1e-6
        x = rng.normal(size=arm.n)
        assert abs(x @ (Hdot - 2 * C) @ x) < 1e-6


def test_C_qd_plus_G_equals_rnea(hexa, rng):
    arm = hexa.arm
    for q, qd in states(arm, rng):
        lhs = arm.C(q, qd) @ qd + arm.G(q)
        assert np.allclose(lhs, arm.inverse_dynamics(q, qd, np.zeros(arm.n)), atol=1e-12)
        qdd = rng.normal(size=arm.n)
        assert np.allclose(arm.H(q) @ qdd + lhs, arm.inverse_dynamics(q, qd, qdd), atol=1e-12)


def test_gravity_follows_uav_attitude(hexa):
    arm = hexa.arm
    q = arm.q_home
    # Upside down, gravity torques flip sign; rolled 90 deg about x the pitch joints feel none
    # of the (now lateral in the arm plane's normal) gravity.
    assert np.allclose(arm.G(q, np.diag([1.0, -1.0, -1.0])), -arm.G(q), atol=1e-12)
    Rx90 = so3_exp(np.array([np.pi / 2, 0.0, 0.0]))
    assert np.allclose(arm.G(q, Rx90)[1:], 0.0, atol=1e-12)
    # And the model's own gravity is restored afterwards.
    assert np.allclose(arm.model.gravity.linear, [0.0, 0.0, -9.81])
