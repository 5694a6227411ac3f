"""Arm ASMC, Slotine-Li form (spec Part 2 B, paper eqs. 59-66 as corrected).

Closed-loop runs on the decoupled plant (fixed, level arm base) at 1 kHz; the UAV is held by the
UAV ASMC and does not matter here. The controller's nominal model is the plant's arm unless a test
says otherwise.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import scipy.linalg
from pydantic import ValidationError

from aeroarm.config import read_yaml
from aeroarm.controllers import laws_asmc
from aeroarm.controllers.actuators import Actuators
from aeroarm.controllers.asmc import ASMC
from aeroarm.controllers.asmc_arm import ArmASMC, ArmASMCGains, ArmASMCPoles
from aeroarm.controllers.base import Measurement
from aeroarm.controllers.composite import DecoupledController
from aeroarm.geometry import euler_zyx_to_R
from aeroarm.models.platform import PRESET_DIR, PRESETS, Platform
from aeroarm.plants.base import PlantState
from aeroarm.plants.decoupled import DecoupledPlant
from aeroarm.references.library import Hold, JointHold, JointSine
from aeroarm.simulation.loop import SimConfig, simulate

DT = 0.001


class Const:
    """A constant joint-torque disturbance."""

    name = "const"

    def __init__(self, joint):
        self.joint = np.asarray(joint, dtype=float)

    def reset(self, rng):
        pass

    def add_to(self, t, ctx, out):
        out.joint += self.joint


def run(platform, arm_ctrl, joints, *, q0=None, qd0=None, dist=(), duration=1.0, log_rate=1000.0, plant=None):
    ref = Hold([0.0, 0.0, 0.0], joints)
    q_d, qd_d, _ = joints(0.0)
    q0 = q_d.copy() if q0 is None else np.asarray(q0, dtype=float)
    qd0 = qd_d.copy() if qd0 is None else np.asarray(qd0, dtype=float)
    init = PlantState(np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3), q0, qd0)
    ctrl = DecoupledController(ASMC(platform.uav, dt=DT), arm_ctrl)
    return simulate(plant or DecoupledPlant(platform), ctrl, ref,
                    actuators=Actuators(platform, "ideal_wrench"), initial=init,
                    sim=SimConfig(dt=DT, duration=duration, log_rate=log_rate), disturbances=list(dist))


def cols(r, prefix, n=3):
    return r.stack(*[f"{prefix}_{i + 1}" for i in range(n)])


def joint_err(r):
    return cols(r, "q") - cols(r, "ref_q")


def linear_model(ctrl: ArmASMC, H0: np.ndarray):
    """Closed loop (65) linearised at rest: x = [e, e', Delta_hat], input Delta (constant).

    ``H0 (e'' + L e') = -K_v e' - K_p e + Delta - Delta_hat``, ``Delta_hat' = Gamma (e' + L e)``.
    """
    n = ctrl.n
    Hi = np.linalg.inv(H0)
    L, Kv, Kp, G = (np.diag(x) for x in (ctrl.lam, ctrl.k_v, ctrl.k_p, ctrl.gamma))
    Z, I = np.zeros((n, n)), np.eye(n)
    A = np.block([[Z, I, Z], [-Hi @ Kp, -L - Hi @ Kv, -Hi], [G @ L, G, Z]])
    B = np.vstack([Z, Hi, Z])
    return A, B


def simulate_linear(A, B, x0, u, t):
    """Exact discretisation on the grid ``t`` (uniform)."""
    h = t[1] - t[0]
    nx, nu = A.shape[0], B.shape[1]
    M = scipy.linalg.expm(np.block([[A, B], [np.zeros((nu, nx + nu))]]) * h)
    Ad, Bd = M[:nx, :nx], M[:nx, nx:]
    x = np.empty((len(t), nx))
    x[0] = x0
    for k in range(1, len(t)):
        x[k] = Ad @ x[k - 1] + Bd @ u
    return x


# -- gains --------------------------------------------------------------------------------------------
def test_pole_rule_gives_table_d_gains(hexa):
    c = ArmASMC(hexa.arm, dt=DT)
    Hii = np.diag(hexa.arm.H(hexa.arm.q_home))
    assert np.allclose(Hii, [0.0366, 0.0424, 0.0137], atol=1e-4)
    assert np.allclose(c.lam, 10.0)
    assert np.allclose(c.k_v, 26.0 * Hii) and np.allclose(c.k_v, [0.952, 1.101, 0.355], atol=1e-3)
    assert np.allclose(c.k_p, 259.2 * Hii) and np.allclose(c.k_p, [9.49, 10.98, 3.54], atol=1e-2)
    assert np.allclose(c.gamma, 172.8 * Hii) and np.allclose(c.gamma, [6.33, 7.32, 2.36], atol=1e-2)
    assert np.allclose(c.bound, 2.0)
    # Explicit gains: one value for all joints or one per joint.
    g = ArmASMCGains(lambda_q=8.0, k_v=(1.0, 1.0, 0.4), k_p=10.0, gamma=(5.0, 5.0, 2.0))
    c2 = ArmASMC(hexa.arm, dt=DT, gains=g)
    assert np.allclose(c2.lam, 8.0) and np.allclose(c2.k_v, [1.0, 1.0, 0.4]) and np.allclose(c2.k_p, 10.0)


def test_gains_spec_chooses_poles_or_explicit():
    from pydantic import TypeAdapter

    from aeroarm.controllers.asmc_arm import ArmASMCGainsSpec

    ta = TypeAdapter(ArmASMCGainsSpec)
    assert ta.validate_python({}) == ArmASMCPoles()
    assert ta.validate_python({"lambda_q": 8.0}) == ArmASMCPoles(lambda_q=8.0)
    g = ta.validate_python({"lambda_q": 8.0, "k_v": 1.0, "k_p": [1.0, 2.0, 3.0], "gamma": 2.0})
    assert isinstance(g, ArmASMCGains) and g.k_p == (1.0, 2.0, 3.0)
    with pytest.raises(ValidationError, match="gamma"):
        ta.validate_python({"lambda_q": 8.0, "k_v": 1.0, "k_p": 1.0})


def test_gains_refuse_bad_input(hexa):
    with pytest.raises(ValueError, match=r"gains\.k_v: got \[1\.0, 1\.0\], expected one value or 3 values"):
        ArmASMC(hexa.arm, dt=DT, gains=ArmASMCGains(lambda_q=8.0, k_v=(1.0, 1.0), k_p=10.0, gamma=5.0))
    with pytest.raises(ValidationError, match="lambda_q"):
        ArmASMCPoles(pole=12.0, lambda_q=40.0)
    with pytest.raises(ValidationError):
        ArmASMCPoles(gravity="tilted")
    with pytest.raises(ValidationError):
        ArmASMCGains(lambda_q=8.0, k_v=-1.0, k_p=10.0, gamma=5.0)
    with pytest.raises(ValueError, match="dt: got .*, expected a positive control period"):
        ArmASMC(hexa.arm, dt=float("nan"))
    with pytest.raises(TypeError, match="gains: expected"):
        ArmASMC(hexa.arm, dt=DT, gains=3.0)


def test_controller_uses_its_own_nominal_model(hexa):
    # A heavier arm (links and motors x 1.2) as the controller's model: its gains and torques follow it.
    data = copy.deepcopy(read_yaml(PRESET_DIR / PRESETS["hexa"]))
    for key in ("links", "motors"):
        for body in data["arm"][key]:
            body["mass"] *= 1.2
    heavy = Platform.from_data(data).arm
    c0, c1 = ArmASMC(hexa.arm, dt=DT), ArmASMC(heavy, dt=DT)
    assert np.all(c1.H_home_diag > c0.H_home_diag) and np.all(c1.k_v > c0.k_v)
    z = np.zeros(3)
    m = Measurement(0.0, z, np.eye(3), z, z, hexa.arm.q_home.copy(), z, z, z, z)
    ref = Hold([0, 0, 0], JointHold(hexa.arm.q_home))(0.0)
    assert np.allclose(c0.update(0.0, m, ref), hexa.arm.G(hexa.arm.q_home))
    assert np.allclose(c1.update(0.0, m, ref), heavy.G(heavy.q_home))


# -- the law ------------------------------------------------------------------------------------------
def test_law_terms_and_gravity_option(hexa, rng):
    arm = hexa.arm
    q = arm.q_home + rng.normal(scale=0.1, size=3)
    qd = rng.normal(scale=0.3, size=3)
    q_d, qd_d, qdd_d = arm.q_home, rng.normal(scale=0.2, size=3), rng.normal(scale=0.5, size=3)
    R = euler_zyx_to_R(0.2, -0.15, 0.7)
    z = np.zeros(3)
    m = Measurement(0.0, z, R, z, z, q, qd, z, z, z)
    ref = Hold([0, 0, 0], JointHold(q_d))(0.0)
    ref.qd, ref.qdd = qd_d, qdd_d
    taus = {}
    for gravity in ("attitude", "level"):
        c = ArmASMC(arm, dt=DT, gains=ArmASMCPoles(gravity=gravity))
        taus[gravity] = c.update(0.0, m, ref)
        lam, e, ed = c.lam, q - q_d, qd - qd_d
        qr_d, qr_dd = qd_d - lam * e, qdd_d - lam * ed
        G = arm.G(q, R) if gravity == "attitude" else arm.G(q)
        expect = arm.H(q) @ qr_dd + arm.C(q, qd) @ qr_d + G - c.k_v * ed - c.k_p * e  # (62), Delta_hat = 0
        assert np.allclose(taus[gravity], expect, atol=1e-12)
        assert np.allclose(c.dhat, DT * c.gamma * (ed + lam * e))  # (63) after one period
    assert np.allclose(taus["attitude"] - taus["level"], arm.G(q, R) - arm.G(q), atol=1e-12)
    assert np.abs(arm.G(q, R) - arm.G(q)).max() > 0.05  # the option matters at this attitude


def test_projection_and_freeze(hexa):
    arm = hexa.arm
    n = arm.n
    zn = np.zeros(n)
    base = dict(H=arm.H(arm.q_home), C=np.zeros((n, n)), G=zn, lam=np.full(n, 10.0), k_v=np.ones(n),
                k_p=np.ones(n), gamma=np.full(n, 5.0), k_s=None, eps=0.1, bound=np.full(n, 2.0), dt=DT,
                q=arm.q_home + 0.5, qd=zn, q_d=arm.q_home, qd_d=zn, qdd_d=zn)
    d = np.zeros(n)
    for _ in range(1000):
        _, _, _, d = laws_asmc.arm_asmc(**base, dhat=d, freeze=None)
    assert np.allclose(d, 2.0)  # 5 * 5 rad/s * 1 s = 25 N m without the bound
    # Freeze the joints the actuators clipped in the last period.
    c = ArmASMC(arm, dt=DT)
    ref = Hold([0, 0, 0], JointHold(arm.q_home))(0.0)

    def meas(sat):
        return Measurement(0.0, np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3), arm.q_home + 0.02,
                           np.full(n, 0.1), np.zeros(3), np.zeros(3), np.zeros(n),
                           joint_saturated=np.array(sat))

    c.update(0.0, meas([False] * n), ref)
    d0 = c.dhat
    c.update(DT, meas([False, True, False]), ref)
    d1 = c.dhat
    assert d1[1] == d0[1] and d1[0] != d0[0] and d1[2] != d0[2]
    # A measurement without joint flags (size 0) means nothing saturated.
    c.update(2 * DT, Measurement(0.0, np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3), arm.q_home + 0.02,
                                 np.full(n, 0.1), np.zeros(3), np.zeros(3), np.zeros(n)), ref)
    assert np.all(c.dhat != d1)


def test_saturated_joint_does_not_wind_up(hexa):
    # A constant 2.5 N m on joint 1 (tau_max 3 N m) with a large initial error: the torque clips at
    # first; the estimate stops at its 2 N m bound, so the rest (0.5 N m) is carried by K_pq e:
    # steady error 0.5 / K_pq,1.
    c = ArmASMC(hexa.arm, dt=DT)
    q0 = hexa.arm.q_home + np.array([1.0, 0.0, 0.0])
    r = run(hexa, c, JointHold(hexa.arm.q_home), q0=q0, dist=[Const([2.5, 0.0, 0.0])], duration=3.0,
            log_rate=100.0)
    assert r.status == "completed"
    assert np.abs(r["cmd_tau_1"]).max() > 3.0  # it did saturate
    d = cols(r, "arm_Delta_m_hat")
    assert np.abs(d).max() <= 2.0 + 1e-12
    assert d[-1, 0] == pytest.approx(2.0)
    assert joint_err(r)[-1, 0] == pytest.approx(0.5 / c.k_p[0], rel=1e-3)


# -- closed loop ---------------------------------------------------------------------------------------
def test_tracks_joint_sine_matched_start(hexa):
    joints = JointSine(hexa.arm.q_home, math.radians(10.0), [12.0, 10.0, 8.0])
    r = run(hexa, ArmASMC(hexa.arm, dt=DT), joints, duration=4.0, log_rate=100.0)
    e = np.degrees(np.abs(joint_err(r)))
    assert e.max() < 0.01  # exact model, no disturbance: only discretisation (measured < 4e-4 deg)
    assert np.abs(cols(r, "arm_Delta_m_hat")).max() < 1e-3


def test_step_follows_linearised_closed_loop(hexa):
    # Exact model, small step (1 deg each joint) from rest: the closed loop (65) linearised at q_home
    # (H0 not diagonal, so the joints couple) predicts the error; the nonlinear run follows it.
    c = ArmASMC(hexa.arm, dt=DT)
    e0 = np.radians([1.0, -1.0, 1.0])
    r = run(hexa, c, JointHold(hexa.arm.q_home), q0=hexa.arm.q_home + e0, duration=1.0)
    A, B = linear_model(c, hexa.arm.H(hexa.arm.q_home))
    x = simulate_linear(A, B, np.concatenate([e0, np.zeros(6)]), np.zeros(3), r.t)
    e = joint_err(r)
    assert np.abs(e - x[:, :3]).max() < 0.02 * np.abs(e0).max()
    assert np.abs(e[-1]).max() < 1e-3 * np.abs(e0).max()


@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["corrected", "printed_sign"])
def test_adaptation_recovers_constant_torque(hexa, sign):
    D = np.array([0.2, -0.3, 0.1])
    c = ArmASMC(hexa.arm, dt=DT)
    c.adapt_sign = sign  # -1: the printed pairing "+Delta_hat" with "+Gamma S" (spec B correction)
    # The settling time the gains give: 2 % band of Delta_hat in the linearised closed loop.
    A, B = linear_model(c, hexa.arm.H(hexa.arm.q_home))
    t = np.arange(0.0, 2.0, DT)
    x = simulate_linear(A, B, np.zeros(9), D, t)
    outside = np.nonzero(np.any(np.abs(x[:, 6:] - D) > 0.02 * np.abs(D), axis=1))[0]
    ts = t[outside[-1] + 1]
    assert 0.3 < ts < 0.8  # the decoupled cubic (s + 12)^3 alone gives 0.43 s
    r = run(hexa, c, JointHold(hexa.arm.q_home), dist=[Const(D)], duration=2.0 * ts)
    k = np.searchsorted(r.t, 1.1 * ts)
    rel = np.abs(cols(r, "arm_Delta_m_hat")[k:] - D) / np.abs(D)
    ok = r.status == "completed" and rel.max() <= 0.02
    assert ok == (sign > 0), f"max relative error after 1.1 ts = {rel.max():.3g}"


def test_lyapunov_arm_decreases(hexa):
    # Constant torque disturbance, moving reference, offset start, exact model: L_q (64) decreases and
    # follows (66); the Christoffel C makes S^T (H' - 2C) S vanish.
    D = np.array([0.2, -0.3, 0.1])
    c = ArmASMC(hexa.arm, dt=DT)
    joints = JointSine(hexa.arm.q_home, math.radians(10.0), [12.0, 10.0, 8.0])
    q0 = joints(0.0)[0] + np.radians([2.0, -2.0, 3.0])
    r = run(hexa, c, joints, q0=q0, dist=[Const(D)], duration=1.0)
    e, S, dh = joint_err(r), cols(r, "arm_S_q"), cols(r, "arm_Delta_m_hat")
    ed = cols(r, "qd") - cols(r, "ref_qd")
    q = cols(r, "q")
    L = np.array([laws_asmc.lyapunov_arm(hexa.arm.H(q[k]), c.lam, c.k_v, c.k_p, c.gamma, e[k], S[k],
                                         D - dh[k]) for k in range(len(r.t))])
    Ldot = -(ed * c.k_v * ed).sum(1) - (e * c.lam * c.k_p * e).sum(1)  # (66)
    dL = np.diff(L)
    assert dL.max() < 0.0
    trap = 0.5 * DT * (Ldot[:-1] + Ldot[1:])
    assert np.abs(dL - trap).max() < 2e-2 * np.abs(dL).max()
    assert L[-1] < 1e-3 * L[0]


def test_reset_restores_estimates(hexa):
    c = ArmASMC(hexa.arm, dt=DT)
    joints = JointHold(hexa.arm.q_home)
    r1 = run(hexa, c, joints, dist=[Const([0.2, -0.3, 0.1])], duration=0.3, q0=hexa.arm.q_home + 0.01)
    assert np.abs(c.dhat).max() > 0.05
    r2 = run(hexa, c, joints, dist=[Const([0.2, -0.3, 0.1])], duration=0.3, q0=hexa.arm.q_home + 0.01)
    for k in r1.columns:
        assert np.array_equal(r1[k], r2[k], equal_nan=True), k
    c.reset()
    assert not c.dhat.any()
    assert not c.log_values()["Delta_m_hat"].any()
