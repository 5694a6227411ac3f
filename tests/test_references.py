import numpy as np
import pytest

from aeroarm.references.library import Helix, Hold, JointHold, JointSine, Quintic


def fd(f, t, h=1e-5):
    return (f(t + h) - f(t - h)) / (2 * h)


def check_chain(ref_at, times):
    # Each derivative is the finite difference of the one before: p -> v -> a -> j -> s.
    names = ["p", "v", "a", "j", "s"]
    for t in times:
        for lo, hi in zip(names[:-1], names[1:]):
            d = fd(lambda tt: getattr(ref_at(tt), lo), t)
            assert np.allclose(d, getattr(ref_at(t), hi), atol=1e-5 * max(1.0, np.abs(d).max())), (t, lo, hi)
        r = ref_at(t)
        assert np.allclose(fd(lambda tt: ref_at(tt).q, t), r.qd, atol=1e-6)
        assert np.allclose(fd(lambda tt: ref_at(tt).qd, t), r.qdd, atol=1e-6)


def test_helix_table_D_and_derivatives():
    q0 = np.array([0.0, -0.785, 1.571])
    h = Helix(JointSine(q0, np.radians(10.0), [12.0, 10.0, 8.0]), speed=0.4, radius=1.5, period=10.0)
    check_chain(h, [0.3, 2.7, 7.1, 13.0])
    r0 = h(0.0)
    assert np.allclose(r0.p, 0.0) and np.allclose(r0.v, [0.4, 1.5 * 2 * np.pi / 10, 0.0])
    # Table D: peak r w^2 = 0.59 m/s^2, speed 1.02 m/s, advance 4 m per turn.
    ts = np.linspace(0, 10, 2001)
    assert max(np.linalg.norm(h(t).a) for t in ts) == pytest.approx(0.592, abs=1e-3)
    assert max(np.linalg.norm(h(t).v) for t in ts) == pytest.approx(1.02, abs=5e-3)
    assert h(10.0).p[0] == pytest.approx(4.0) and np.allclose(h(10.0).p[1:], 0.0, atol=1e-12)
    assert np.allclose(h(3.0).q, q0 + np.radians(10.0) * np.sin(2 * np.pi * 3.0 / np.array([12, 10, 8])))


def test_quintic_rest_to_rest():
    qz = Quintic(JointHold(np.zeros(3)), start=[0, 0, 0], end=[2, 0, 0], duration=6.0)
    check_chain(qz, [0.5, 2.0, 3.0, 5.5])
    assert np.allclose(qz(0.0).p, 0) and np.allclose(qz(6.0).p, [2, 0, 0]) and np.allclose(qz(20.0).p, [2, 0, 0])
    for t in (0.0, 6.0, 9.0):
        r = qz(t)
        assert np.allclose(r.v, 0) and np.allclose(r.a, 0)
    assert qz(3.0).p[0] == pytest.approx(1.0)  # symmetric
    assert qz(3.0).v[0] == pytest.approx(2.0 * 30 / 16 / 6.0)  # peak speed 15/8 d/T


def test_hold():
    h = Hold([1.0, 2.0, 3.0], JointHold([0.1, 0.2]), psi=0.5)
    r = h(4.0)
    assert np.allclose(r.p, [1, 2, 3]) and np.allclose(r.v, 0) and r.psi == 0.5 and r.rpy[2] == 0.5
    assert np.allclose(r.q, [0.1, 0.2]) and np.allclose(r.qd, 0)
