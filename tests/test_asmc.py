"""UAV ASMC (spec Part 2 A, paper eqs. 38-58 as corrected) and the cascaded PID baseline.

Short closed-loop runs at 1 kHz, mostly on the decoupled plant. Gains are Table D (the rules
evaluated with m = 7.5 kg, J = diag(0.36, 0.36, 0.62)).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError
from scipy import signal

from aeroarm import _jit
from aeroarm.controllers import laws_asmc
from aeroarm.controllers.actuators import Actuators
from aeroarm.controllers.asmc import ASMC, ASMCGains, ASMCPoles
from aeroarm.controllers.asmc_arm import ArmASMC
from aeroarm.controllers.base import Measurement
from aeroarm.controllers.composite import DecoupledController
from aeroarm.controllers.pid import PID, PIDGains
from aeroarm.geometry import E3, euler_zyx_to_R
from aeroarm.plants.base import PlantState
from aeroarm.plants.coupled import CoupledPlant
from aeroarm.plants.decoupled import DecoupledPlant
from aeroarm.references.library import Helix, Hold, JointHold, JointSine
from aeroarm.simulation.loop import SimConfig, simulate

DT = 0.001
M_UAV = 7.5
J_UAV = np.diag([0.36, 0.36, 0.62])


# -- helpers -----------------------------------------------------------------------------------------
class Const:
    """A constant disturbance: force (inertial), body moment and/or joint torque."""

    name = "const"

    def __init__(self, force=None, moment=None, joint=None):
        self.force, self.moment, self.joint = force, moment, joint

    def reset(self, rng):
        pass

    def add_to(self, t, ctx, out):
        if self.force is not None:
            out.force_W += self.force
        if self.moment is not None:
            out.moment_B += self.moment
        if self.joint is not None:
            out.joint += self.joint


def make_uav(platform, kind="asmc", **gain_options):
    if kind == "asmc":
        return ASMC(platform.uav, dt=DT, gains=ASMCPoles(**gain_options) if gain_options else None)
    return PID(platform.uav, dt=DT, gains=PIDGains(**gain_options) if gain_options else None)


def run(platform, uav, *, ref=None, p0=(0.0, 0.0, 0.0), v0=None, dist=(), duration=2.0, mode="ideal_wrench",
        plant=None, arm=None, log_rate=1000.0):
    ref = ref or Hold([0.0, 0.0, 0.0], JointHold(platform.arm.q_home))
    r0 = ref(0.0)
    v0 = r0.v.copy() if v0 is None else np.asarray(v0, dtype=float)
    init = PlantState(np.asarray(p0, dtype=float), np.eye(3), v0, np.zeros(3), r0.q.copy(), r0.qd.copy())
    ctrl = DecoupledController(uav, arm if arm is not None else ArmASMC(platform.arm, dt=DT))
    plant = plant or DecoupledPlant(platform)
    return simulate(plant, ctrl, ref, actuators=Actuators(platform, mode), initial=init,
                    sim=SimConfig(dt=DT, duration=duration, log_rate=log_rate), disturbances=list(dist))


def vec(r, prefix):
    return r.stack(*[f"{prefix}_{i}" for i in (1, 2, 3)])


def pos_err(r):
    return r.stack("p_x", "p_y", "p_z") - r.stack("ref_p_x", "ref_p_y", "ref_p_z")


def settling_time(sys: signal.StateSpace, t_end: float, tol: float = 0.02) -> float:
    """Last time the unit-step response leaves the band |1 - y| <= tol."""
    t = np.linspace(0.0, t_end, 40001)
    _, y = signal.step(sys, T=t)
    out = np.nonzero(np.abs(1.0 - y) > tol)[0]
    return float(t[out[-1] + 1])


def meas_at(platform, *, p=(0, 0, 0), v=(0, 0, 0), R=None, w=(0, 0, 0), axis_sat=None):
    n = platform.arm.n
    return Measurement(0.0, np.array(p, float), np.eye(3) if R is None else R, np.array(v, float),
                       np.array(w, float), platform.arm.q_home.copy(), np.zeros(n), np.zeros(3), np.zeros(3),
                       np.zeros(n), np.zeros(6, bool) if axis_sat is None else np.array(axis_sat, bool),
                       np.zeros(n, bool))


# -- A.4 desired roll and pitch ------------------------------------------------------------------------
@pytest.mark.parametrize(
    "A, psi_deg, phi_deg, theta_deg",
    [([15.0, 0.0, 73.575], 0.0, 0.0, 11.523), ([15.0, 0.0, 73.575], 90.0, 11.523, 0.0),
     ([15.0, 5.0, 73.575], 30.0, 2.414, 11.889)],
)
def test_desired_roll_pitch_worked_examples(A, psi_deg, phi_deg, theta_deg):
    A = np.array(A)
    assert A[2] == pytest.approx(M_UAV * 9.81)
    psi = math.radians(psi_deg)
    phi, theta = laws_asmc.desired_roll_pitch(A, psi)
    assert math.degrees(phi) == pytest.approx(phi_deg, abs=5e-4)
    assert math.degrees(theta) == pytest.approx(theta_deg, abs=5e-4)
    a = A / np.linalg.norm(A)
    assert np.linalg.norm(euler_zyx_to_R(phi, theta, psi) @ E3 - a) < 1e-12


def test_desired_roll_pitch_signs_and_random_consistency(rng):
    # +y demand at psi = 0: right-hand roll about +x tilts b3 toward -y, so phi_d < 0.
    phi, theta = laws_asmc.desired_roll_pitch(np.array([0.0, 5.0, 73.575]), 0.0)
    assert phi < 0.0 and theta == pytest.approx(0.0, abs=1e-15)
    phi, theta = laws_asmc.desired_roll_pitch(np.array([5.0, 0.0, 73.575]), 0.0)
    assert theta > 0.0 and phi == pytest.approx(0.0, abs=1e-15)
    for _ in range(200):
        A = rng.normal(size=3) * [30, 30, 10] + [0, 0, 40]
        A[2] = abs(A[2]) + 1.0
        psi = rng.uniform(-math.pi, math.pi)
        phi, theta = laws_asmc.desired_roll_pitch(A, psi)
        assert np.linalg.norm(euler_zyx_to_R(phi, theta, psi) @ E3 - A / np.linalg.norm(A)) < 1e-12


# -- gains --------------------------------------------------------------------------------------------
def test_pole_rule_gives_table_d_gains(hexa, octo):
    g = ASMCPoles().gains(M_UAV, J_UAV)
    assert g.lambda_p == (3.0, 3.0, 3.0)
    assert np.allclose(g.k_v, 90.0) and np.allclose(g.k_p, 250.0) and np.allclose(g.gamma_p, 312.5)
    assert g.k_phi == (15.0, 15.0, 5.0) and g.lambda_o == (15.0, 15.0, 15.0)
    assert np.allclose(g.k_po, [21.6, 21.6, 37.2])
    assert np.allclose(g.k_i, [300.0, 300.0, 516.6667], atol=1e-3)
    assert np.allclose(g.gamma_o, [375.0, 375.0, 645.8333], atol=1e-3)
    assert g.bound_p == (30.0,) * 3 and g.bound_o == (5.0,) * 3
    # The cubic m (s + p)^3 of Table D: m s^3 + (m L + K_v) s^2 + (K_p + G) s + G L.
    p, lam = 5.0, 3.0
    assert np.allclose([M_UAV, M_UAV * lam + g.k_v[0], g.k_p[0] + g.gamma_p[0], g.gamma_p[0] * lam],
                       M_UAV * np.poly([-p] * 3))
    # The controller evaluates the rule with its own nominal model by default; a Platform or its
    # Multirotor may be given (g from the platform, else 9.81).
    c = ASMC(hexa.uav, dt=DT)
    assert c.gains == g and c.params.g == 9.81
    assert ASMC(hexa, dt=DT).gains == g and ASMC(hexa, dt=DT).params.g == hexa.g
    assert ASMC(hexa, dt=DT).fully_actuated and not ASMC(octo, dt=DT).fully_actuated
    # Explicit gains are taken as given.
    c2 = ASMC(hexa.uav, dt=DT, gains=g.model_copy(update={"k_v": (80.0, 80.0, 80.0)}))
    assert np.allclose(c2.params.k_v, 80.0)


def test_gains_spec_chooses_poles_or_explicit():
    from pydantic import TypeAdapter

    from aeroarm.controllers.asmc import ASMCGainsSpec

    ta = TypeAdapter(ASMCGainsSpec)
    assert ta.validate_python({}) == ASMCPoles()
    assert ta.validate_python({"pos_pole": 4.0, "pos_lambda": 2.0}) == ASMCPoles(pos_pole=4.0, pos_lambda=2.0)
    g = ASMCPoles().gains(M_UAV, J_UAV)
    assert ta.validate_python(g.model_dump()) == g
    with pytest.raises(ValidationError, match="pos_pol\\b"):
        ta.validate_python({"pos_pol": 4.0})  # a typo is an unknown key, not a missing explicit gain
    with pytest.raises(ValidationError, match="lambda_p"):
        ta.validate_python({"k_v": [1.0, 1.0, 1.0]})  # explicit gains must all be given


def test_gain_schemas_refuse_bad_input(hexa):
    with pytest.raises(ValidationError, match="pos_lambda"):
        ASMCPoles(pos_pole=5.0, pos_lambda=20.0)  # K_v = m (3p - lambda) < 0
    with pytest.raises(ValidationError, match="extra"):
        ASMCPoles(kv=3.0)
    with pytest.raises(ValidationError, match="k_po"):
        ASMCGains(**{k: (1.0, 1.0, 1.0) for k in ("lambda_p", "k_v", "k_p", "gamma_p", "k_phi", "lambda_o",
                                                   "k_i", "gamma_o")})
    with pytest.raises(ValidationError):
        ASMCPoles(k_phi=(15.0, -1.0, 5.0))
    with pytest.raises(ValidationError):
        ASMCPoles(attitude_outer="fast")
    with pytest.raises(ValueError, match="dt: got .*, expected a positive control period"):
        ASMC(hexa.uav, dt=0.0)
    with pytest.raises(TypeError, match="gains: expected ASMCGains, ASMCPoles or None, got dict"):
        ASMC(hexa.uav, dt=DT, gains={"pos_pole": 5.0})
    with pytest.raises(ValueError, match="dt: got -1.0, expected"):
        PID(hexa.uav, dt=-1.0)
    with pytest.raises(ValidationError):
        PIDGains(pos_kp=(1.0, 2.0))


# -- pure laws: clamps, thrust, boundary layer, projection, freeze -----------------------------------
def _pos_args(**kw):
    a = dict(m=M_UAV, g=9.81, lam=np.full(3, 3.0), k_v=np.full(3, 90.0), k_p=np.full(3, 250.0),
             gamma=np.full(3, 312.5), k_s=None, eps=0.1, bound=np.full(3, 30.0), dt=DT, p=np.zeros(3),
             v=np.zeros(3), p_d=np.zeros(3), v_d=np.zeros(3), a_d=np.zeros(3), dhat=np.zeros(3), freeze=None)
    a.update(kw)
    return a


def test_position_law_hover_and_boundary_layer():
    A, S, e, dhat = laws_asmc.position_asmc(**_pos_args())
    assert np.allclose(A, [0, 0, M_UAV * 9.81]) and not S.any() and not dhat.any()
    kw = dict(v=np.array([0.01, -1.0, 0.0]), dhat=np.array([1.0, 2.0, -3.0]))
    A0, S0, _, d0 = laws_asmc.position_asmc(**_pos_args(**kw))
    # (40): A = m g e3 + m x_r'' - K_v e' - K_p e - Delta_hat, x_r'' = a_d - Lambda e'.
    assert np.allclose(A0, [0, 0, M_UAV * 9.81] + M_UAV * (-3.0 * kw["v"]) - 90.0 * kw["v"] - kw["dhat"])
    assert np.allclose(d0, kw["dhat"] + DT * 312.5 * S0)  # +Gamma S (forward Euler)
    A1, *_ = laws_asmc.position_asmc(**_pos_args(k_s=np.full(3, 4.0), eps=0.1, **kw))
    assert np.allclose(A1 - A0, -4.0 * np.clip(S0 / 0.1, -1, 1))  # -K_s sat(S/eps)
    assert np.allclose(A1 - A0, [-0.1 * 4.0, 4.0, 0.0])


def test_outer_law_maps_euler_rates_to_body_rates(rng):
    # K_Phi = 0 and Phi_d' = Phi': w_d = W(Phi) Phi' must be the body rate vee(R^T R') of R(Phi(t)).
    from aeroarm.geometry import vee

    for _ in range(20):
        rpy = rng.uniform([-0.6, -0.6, -3.0], [0.6, 0.6, 3.0])
        rate = rng.normal(size=3)
        w = laws_asmc.attitude_outer_consistent(np.zeros(3), rpy, rpy.copy(), rate)
        h = 1e-6
        Rp, Rm = euler_zyx_to_R(*(rpy + h * rate)), euler_zyx_to_R(*(rpy - h * rate))
        w_fd = vee(euler_zyx_to_R(*rpy).T @ (Rp - Rm) / (2 * h))
        assert np.allclose(w, w_fd, atol=1e-8)
    # The yaw error is wrapped: a desired heading of +179 deg seen from -179 deg is a -2 deg error.
    w = laws_asmc.attitude_outer_consistent(np.ones(3), np.radians([0, 0, -179.0]), np.radians([0, 0, 179.0]),
                                            np.zeros(3))
    assert np.allclose(w, [0.0, 0.0, math.radians(-2.0)])
    w = laws_asmc.attitude_outer_paper(np.radians([0, 0, -179.0]), np.radians([0, 0, 179.0]))
    assert np.allclose(w, [0.0, 0.0, math.radians(-2.0)])


def test_attitude_law_terms(rng):
    # (52)-(53): M = J w_r' + w x J w - K_po e_w - K_i chi - Delta_hat with w_r' = w_d' - Lambda e_w.
    J = np.array([[0.36, 0.01, 0.0], [0.01, 0.40, 0.02], [0.0, 0.02, 0.62]])
    lam, k_po, k_i, gam = (rng.uniform(1, 20, 3) for _ in range(4))
    w, w_d, w_d_dot, chi, dhat = (rng.normal(size=3) for _ in range(5))
    M, S, e_w, chi1, d1 = laws_asmc.attitude_asmc(J, lam, k_po, k_i, gam, None, 0.1, np.full(3, 5.0), DT, w,
                                                  w_d, w_d_dot, chi, dhat, None)
    e = w - w_d
    expect = J @ (w_d_dot - lam * e) + np.cross(w, J @ w) - k_po * e - k_i * chi - dhat
    assert np.allclose(M, expect, atol=1e-13)
    assert np.allclose(S, e + lam * chi) and np.allclose(chi1, chi + DT * e)
    assert np.allclose(d1, np.clip(dhat + DT * gam * S, -5, 5))


def test_projection_bound_holds():
    d = np.zeros(3)
    for _ in range(200):
        _, _, _, d = laws_asmc.position_asmc(**_pos_args(v=np.array([5.0, -5.0, 0.01]), dhat=d))
    assert np.allclose(d, [30.0, -30.0, d[2]]) and abs(d[2]) < 30.0
    # No projection: the estimate keeps growing.
    d2 = np.zeros(3)
    for _ in range(200):
        _, _, _, d2 = laws_asmc.position_asmc(**_pos_args(v=np.array([5.0, -5.0, 0.0]), dhat=d2,
                                                          bound=np.full(3, np.inf)))
    assert d2[0] > 30.0


def test_projection_bound_holds_in_closed_loop(hexa):
    # 50 N and 8 N m constant disturbances exceed the bounds (30 N, 5 N m): the estimates stop at them.
    c = make_uav(hexa)
    r = run(hexa, c, dist=[Const(force=np.array([50.0, 0.0, 0.0]), moment=np.array([0.0, 8.0, 0.0]))],
            duration=3.0, log_rate=100.0)
    dp, do = vec(r, "uav_Delta_p_hat"), vec(r, "uav_Delta_o_hat")
    assert np.abs(dp).max() <= 30.0 + 1e-12 and dp[-1, 0] == pytest.approx(30.0)
    assert np.abs(do).max() <= 5.0 + 1e-12 and do[-1, 1] == pytest.approx(5.0)


def test_clamps_and_thrust_modes(octo):
    c = make_uav(octo)
    m, g = M_UAV, 9.81
    # 5 m above the target: the demand A_z = m g - K_p e_z < 0 is clamped to 0.3 m g.
    c.update(0.0, meas_at(octo, p=(0, 0, 5.0)), Hold([0, 0, 0], JointHold(octo.arm.q_home))(0.0))
    A = c.log_values()["A"]
    assert A[2] == pytest.approx(0.3 * m * g)
    # A large lateral error: the tilt of A is clamped to 35 deg.
    c.reset()
    f_B, _ = c.update(0.0, meas_at(octo, p=(-2.0, 0, 0)), Hold([0, 0, 0], JointHold(octo.arm.q_home))(0.0))
    A = c.log_values()["A"]
    assert math.degrees(math.atan2(math.hypot(A[0], A[1]), A[2])) == pytest.approx(35.0)
    assert A[2] == pytest.approx(m * g)
    # Thrust: projection on the body axis (A^T R e3) or |A|.
    R = euler_zyx_to_R(0.0, 0.2, 0.0)
    ref = Hold([0, 0, 0], JointHold(octo.arm.q_home))(0.0)
    for mode, expect in (("projection", lambda A: A @ R[:, 2]), ("norm", np.linalg.norm)):
        c = make_uav(octo, thrust_mode=mode)
        f_B, _ = c.update(0.0, meas_at(octo, p=(-0.05, 0, 0), R=R), ref)
        A = c.log_values()["A"]
        assert f_B[:2].tolist() == [0.0, 0.0] and f_B[2] == pytest.approx(expect(A))


def test_freeze_on_saturated_axis(octo, hexa):
    ref = Hold([0, 0, 0], JointHold(octo.arm.q_home))(0.0)
    kw = dict(p=(0.02, -0.02, 0.02), w=(0.2, -0.3, 0.1))  # small: no controller-side clamp acts

    def step_twice(platform, sat):
        c = make_uav(platform)
        c.update(0.0, meas_at(platform, **kw), ref)  # first step: estimates leave zero
        before = c.state
        c.update(DT, meas_at(platform, axis_sat=sat, **kw), ref)
        after = c.state
        return before, after

    # Under-actuated: f_z saturated freezes every position axis; M_x freezes Delta_hat_o[0] and chi[0].
    b, a = step_twice(octo, [0, 0, 1, 1, 0, 0])
    assert np.array_equal(a.dhat_p, b.dhat_p)
    assert a.dhat_o[0] == b.dhat_o[0] and a.chi[0] == b.chi[0]
    assert np.all(a.dhat_o[1:] != b.dhat_o[1:]) and np.all(a.chi[1:] != b.chi[1:])
    b, a = step_twice(octo, [0, 0, 0, 0, 0, 0])
    assert np.all(a.dhat_p != b.dhat_p) and np.all(a.dhat_o != b.dhat_o)
    # Fully actuated, level: f_x saturated freezes the inertial x axis of A only.
    b, a = step_twice(hexa, [1, 0, 0, 0, 0, 0])
    assert a.dhat_p[0] == b.dhat_p[0] and np.all(a.dhat_p[1:] != b.dhat_p[1:])
    # Option off: nothing is frozen.
    c = make_uav(octo, freeze_on_saturation=False)
    c.update(0.0, meas_at(octo, **kw), ref)
    b = c.state
    c.update(DT, meas_at(octo, axis_sat=[1] * 6, **kw), ref)
    assert np.all(c.state.dhat_p != b.dhat_p) and np.all(c.state.dhat_o != b.dhat_o)


# -- closed loop: step responses against the designed cubic -----------------------------------------
def test_fully_actuated_step_follows_designed_cubic(hexa):
    # Fully actuated, exact model: m S' + K_v e' + K_p e = D~, D^' = Gamma S gives m (s + p)^3 per axis
    # (Table D). From e(0) = e0, e'(0) = 0, Delta_hat(0) = 0: e = (1 + p t + c2 t^2) e^{-pt} e0 with
    # c2 = (p^2 - K_p/m)/2.
    e0 = np.array([0.1, -0.08, 0.06])
    r = run(hexa, make_uav(hexa), p0=e0, duration=2.0)
    t, e = r.t, pos_err(r)
    p, c2 = 5.0, (25.0 - 250.0 / M_UAV) / 2.0
    model = ((1.0 + p * t + c2 * t**2) * np.exp(-p * t))[:, None] * e0
    assert np.abs(e - model).max() < 2e-3 * np.abs(e0).max()  # measured 1.1e-3 (ZOH + Euler at 1 kHz)
    assert np.abs(e[-1]).max() < 5e-4 * np.abs(e0).max()  # the cubic gives 2.6e-4 at t = 2 s
    assert np.degrees(np.abs(r.stack("roll", "pitch", "yaw")).max()) < 1e-6  # attitude stays level


def test_pid_fully_actuated_step_follows_designed_cubic(hexa):
    # PID: e''' + k_d e'' + k_p e' + k_i e = 0 = (s + 5)^3; e(0) = e0, e'(0) = 0, e''(0) = -k_p e0.
    # A step small enough that the force stays inside the 35 deg tilt clamp (k_p |e0| against g - k_p e0_z).
    e0 = np.array([0.1, -0.08, 0.06]) * 0.3
    r = run(hexa, make_uav(hexa, "pid"), p0=e0, duration=3.0, log_rate=100.0)
    t, e = r.t, pos_err(r)
    p = 5.0
    c2 = (p * p - 75.0) / 2.0
    model = ((1.0 + p * t + c2 * t**2) * np.exp(-p * t))[:, None] * e0
    assert np.abs(e - model).max() < 5e-3 * np.abs(e0).max()


@pytest.mark.parametrize("kind", ["asmc", "pid"])
def test_underactuated_step_settles(octo, kind):
    e0 = np.array([0.1, -0.08, 0.06])
    r = run(octo, make_uav(octo, kind), p0=e0, duration=3.0, log_rate=100.0)
    t, e = r.t, np.linalg.norm(pos_err(r), axis=1)
    assert r.status == "completed"
    # ASMC: triple pole 5 s^-1 (e ~ 1e-4 e0 by 3 s in the cubic); PID: 5 s^-1 too (its attitude loop is slower).
    bound = 1e-3 if kind == "asmc" else 2e-2
    assert e[t >= 2.9].max() < bound * np.linalg.norm(e0)
    assert np.degrees(np.abs(r["roll"]).max()) < 30.0
    if kind == "asmc":
        # The cubic of the fully actuated loop is the perfect-attitude limit (f R e3 = A); the attitude
        # lag adds a few per cent of e0 (measured 6.7 % lateral, 1.5 % vertical).
        p, c2 = 5.0, (25.0 - 250.0 / M_UAV) / 2.0
        model = ((1.0 + p * t + c2 * t**2) * np.exp(-p * t))[:, None] * e0
        dev = np.abs(pos_err(r) - model).max(0) / np.abs(e0)
        assert dev.max() < 0.1 and dev[2] < 0.03


# -- closed loop: helix (matched start) ---------------------------------------------------------------
@pytest.mark.parametrize("platform_name, kind, bound_cm", [
    ("octo", "asmc", 0.05), ("hexa", "asmc", 0.005), ("octo", "pid", 0.3), ("hexa", "pid", 0.005)])
def test_helix_tracking_matched_start(request, platform_name, kind, bound_cm):
    pf = request.getfixturevalue(platform_name)
    ref = Helix(JointSine(pf.arm.q_home, math.radians(10.0), [12.0, 10.0, 8.0]))
    r = run(pf, make_uav(pf, kind), ref=ref, duration=6.0, mode="rotors", log_rate=100.0)
    assert r.status == "completed"
    assert not r["saturated"].any()
    e = np.abs(pos_err(r))
    assert e.max() < bound_cm / 100.0
    if pf.uav.fully_actuated:
        assert np.degrees(np.abs(r.stack("roll", "pitch", "yaw")).max()) < 1e-3
    else:
        # The centripetal demand r w^2 = 0.59 m/s^2 needs atan(0.59/9.81) = 3.46 deg of roll.
        assert np.degrees(np.abs(r["roll"]).max()) == pytest.approx(3.46, abs=0.05)


# -- adaptation recovers constant disturbances; the printed sign does not -----------------------------
def _position_settling(p=5.0, lam=3.0):
    # Delta_hat_p / Delta = (Gamma/m)(s + Lambda)/(s + p)^3 with Gamma/m = p^3/Lambda.
    return settling_time(signal.StateSpace(*signal.tf2ss([p**3 / lam, p**3], np.poly([-p] * 3))), 4.0)


def _attitude_settling(J, k_phi, lam=15.0, p=25.0, wn=40.0, zeta=1.0):
    """Linear model of one attitude axis: outer law (A.5) + w_d command filter + attitude ASMC (A.6)."""
    k_po, k_i, gam = [float(x[0]) for x in laws_asmc.cubic_pole_gains(J, p, lam)]
    # x = [phi, w, chi, dhat, x_f, v_f]; e_w = w + k_phi phi; w_d = -k_phi phi; w_d' estimate = v_f.
    ew = np.array([k_phi, 1.0, 0, 0, 0, 0])
    unit = np.eye(6)
    Mrow = J * (unit[5] - lam * ew) - k_po * ew - k_i * unit[2] - unit[3]
    A = np.zeros((6, 6))
    A[0, 1] = 1.0
    A[1] = Mrow / J
    A[2] = ew
    A[3] = gam * (ew + lam * unit[2])  # Delta_hat' = Gamma S_o
    A[4, 5] = 1.0
    A[5] = wn * wn * (-k_phi * unit[0] - unit[4]) - 2 * zeta * wn * unit[5]  # filter on w_d
    B = (unit[1] / J)[:, None]
    C = unit[3][None, :]
    return settling_time(signal.StateSpace(A, B, C, np.zeros((1, 1))), 3.0)


@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["corrected", "printed_sign"])
@pytest.mark.parametrize("platform_name", ["hexa", "octo"])
def test_position_adaptation_recovers_constant_force(request, platform_name, sign):
    pf = request.getfixturevalue(platform_name)
    D = np.array([4.0, -3.0, 6.0])
    c = make_uav(pf)
    c.params = c.params._replace(adapt_sign_p=sign)  # sign=-1: the printed (53)/(62) pairing
    ts = _position_settling()  # 0.674 s for p = 5, Lambda = 3
    r = run(pf, c, dist=[Const(force=D)], duration=2.0 * ts)
    k = np.searchsorted(r.t, 1.1 * ts)
    rel = np.abs(vec(r, "uav_Delta_p_hat")[k:] - D) / np.abs(D)
    ok = r.status == "completed" and rel.max() <= 0.02
    assert ok == (sign > 0), f"max relative error after 1.1 ts = {rel.max():.3g}"


@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["corrected", "printed_sign"])
def test_attitude_adaptation_recovers_constant_moment(hexa, sign):
    Mo = np.array([0.3, -0.2, 0.1])
    c = make_uav(hexa)
    c.params = c.params._replace(adapt_sign_o=sign)
    # Inner cubic alone: 0.135 s; with the outer loop and the w_d filter (linear model): ~0.3 s.
    ts = max(_attitude_settling(0.36, 15.0), _attitude_settling(0.62, 5.0))
    assert 0.2 < ts < 0.4
    r = run(hexa, c, dist=[Const(moment=Mo)], duration=2.0 * ts)
    k = np.searchsorted(r.t, 1.1 * ts)
    rel = np.abs(vec(r, "uav_Delta_o_hat")[k:] - Mo) / np.abs(Mo)
    ok = r.status == "completed" and rel.max() <= 0.02
    assert ok == (sign > 0), f"max relative error after 1.1 ts = {rel.max():.3g}"


# -- Lyapunov functions ------------------------------------------------------------------------------
def test_lyapunov_position_decreases(hexa):
    # Fully actuated, exact model, constant force and moment, offset start: L_p (42) decreases and its
    # increments equal dt * (45) to discretisation accuracy.
    D = np.array([4.0, -3.0, 6.0])
    c = make_uav(hexa)
    r = run(hexa, c, p0=(0.05, -0.05, 0.02), dist=[Const(force=D, moment=np.array([0.3, -0.2, 0.1]))],
            duration=1.5)
    pr = c.params
    e, S, dh = pos_err(r), vec(r, "uav_S_p"), vec(r, "uav_Delta_p_hat")
    ed = r.stack("v_x", "v_y", "v_z") - r.stack("ref_v_x", "ref_v_y", "ref_v_z")
    L = np.array([laws_asmc.lyapunov_position(pr.m, pr.lam_p, pr.k_v, pr.k_p, pr.gamma_p, e[k], S[k],
                                              D - dh[k]) for k in range(len(r.t))])
    Ldot = -(ed * pr.k_v * ed).sum(1) - (e * pr.lam_p * pr.k_p * e).sum(1)  # (45)
    dL = np.diff(L)
    assert dL.max() < 0.0
    trap = 0.5 * DT * (Ldot[:-1] + Ldot[1:])  # trapezoidal integral of (45) over each period
    assert np.abs(dL - trap).max() < 1e-2 * np.abs(dL).max()  # measured 0.36 %
    assert L[-1] < 1e-3 * L[0]


class RateASMC:
    """Test rig: the attitude law A.6 alone with w_d = 0 (exact w_d' = 0), hover force R^T m g e3."""

    name = "rate_asmc"

    def __init__(self, J, lam, k_po, k_i, gamma, bound):
        self.args = (J, lam, k_po, k_i, gamma, None, 0.1, bound, DT)
        self.reset()

    def reset(self):
        self.chi, self.dhat = np.zeros(3), np.zeros(3)
        self.log = {}

    def update(self, t, meas, ref):
        z = np.zeros(3)
        M, S, _, chi, dhat = laws_asmc.attitude_asmc(*self.args, meas.w_B, z, z, self.chi, self.dhat, None)
        self.log = {"S_o": S, "chi": self.chi, "Delta_o_hat": self.dhat}
        self.chi, self.dhat = chi, dhat
        return meas.R_WB.T @ (M_UAV * 9.81 * E3), M

    def log_values(self):
        return self.log


def test_lyapunov_attitude_decreases(hexa):
    pr = make_uav(hexa).params
    Mo = np.array([0.3, -0.2, 0.1])
    rig = RateASMC(pr.J, pr.lam_o, pr.k_po, pr.k_i, pr.gamma_o, pr.bound_o)
    ref = Hold([0, 0, 0], JointHold(hexa.arm.q_home))
    init = PlantState(np.zeros(3), np.eye(3), np.zeros(3), np.array([0.5, -0.3, 0.2]), hexa.arm.q_home.copy(),
                      np.zeros(3))
    r = simulate(DecoupledPlant(hexa), DecoupledController(rig, ArmASMC(hexa.arm, dt=DT)), ref,
                 actuators=Actuators(hexa, "ideal_wrench"), initial=init, sim=SimConfig(dt=DT, duration=1.0),
                 disturbances=[Const(moment=Mo)])
    chi, S, dh = vec(r, "uav_chi"), vec(r, "uav_S_o"), vec(r, "uav_Delta_o_hat")
    ew = r.stack("w_x", "w_y", "w_z")
    L = np.array([laws_asmc.lyapunov_attitude(pr.J, pr.lam_o, pr.k_po, pr.k_i, pr.gamma_o, chi[k], S[k],
                                              Mo - dh[k]) for k in range(len(r.t))])
    Ldot = -(ew * pr.k_po * ew).sum(1) - (chi * pr.lam_o * pr.k_i * chi).sum(1)  # (57)
    dL = np.diff(L)
    assert dL.max() < 0.0
    # Zero-order hold over a period: O(dt lambda) relative, lambda ~ K_po/J = 60 s^-1 (measured 2.0 %).
    trap = 0.5 * DT * (Ldot[:-1] + Ldot[1:])
    assert np.abs(dL - trap).max() < 5e-2 * np.abs(dL).max()
    assert L[-1] < 1e-6 * L[0]


def test_lyapunov_attitude_with_outer_loop_converges(hexa):
    # With the outer law, w_d' comes from the command filter, not from the exact derivative, so (55)
    # carries J (w_d'_true - w_d'_filter) and L_o (54) is not strictly monotone; it still converges.
    Mo = np.array([0.3, -0.2, 0.1])
    c = make_uav(hexa)
    pr = c.params
    r = run(hexa, c, dist=[Const(moment=Mo)], duration=1.5)
    chi, S, dh = vec(r, "uav_chi"), vec(r, "uav_S_o"), vec(r, "uav_Delta_o_hat")
    L = np.array([laws_asmc.lyapunov_attitude(pr.J, pr.lam_o, pr.k_po, pr.k_i, pr.gamma_o, chi[k], S[k],
                                              Mo - dh[k]) for k in range(len(r.t))])
    dL = np.diff(L)
    assert dL[dL > 0].sum() < 0.01 * L[0]  # measured: 27 small increases, 0.26 % of L_o(0) in total
    assert L[-1] < 1e-6 * L[0]


# -- attitude_outer: paper ---------------------------------------------------------------------------
def test_paper_outer_loop_with_table_d_gains_is_much_worse(octo):
    # Eq. (48) literally: unit-gain attitude loop (1 rad/s) under a 5 s^-1 position loop. Observed: the
    # helix error grows from 1 cm to ~0.34 m in 4 s (and to ~4 m by 10 s, held only by the tilt clamp),
    # while the consistent law stays below 0.3 mm.
    ref = Helix(JointHold(octo.arm.q_home))
    errs = {}
    for outer in ("consistent", "paper"):
        r = run(octo, make_uav(octo, attitude_outer=outer), ref=ref, duration=4.0, log_rate=100.0)
        t, e = r.t, np.linalg.norm(pos_err(r), axis=1)
        errs[outer] = (e[t < 1].max(), e[t >= 3].max(), r.status)
    assert errs["consistent"][1] < 1e-3
    first, last, status = errs["paper"]
    assert status != "completed" or (last > 100 * errs["consistent"][1] and last > 5 * first)


# -- coupled plant: the paper's central claim --------------------------------------------------------
def test_coupled_plant_fully_actuated_holds_position(hexa):
    # Hexarotor on the floating-base plant, rotors, arm swinging 10 deg (periods 12, 10, 8 s); start at
    # rest at hover. The arm's weight (5.6 N) is a step disturbance absorbed by Delta_hat_p: its peak
    # error d/m 2 e^-2 / p^2 = 8 mm at t = 2/p; then the UAV holds position within 2 cm.
    ref = Hold([0, 0, 0], JointSine(hexa.arm.q_home, math.radians(10.0), [12.0, 10.0, 8.0]))
    r = run(hexa, ASMC(hexa.uav, dt=DT), ref=ref, v0=np.zeros(3), duration=10.0, mode="rotors",
            plant=CoupledPlant(hexa), log_rate=100.0)
    assert r.status == "completed"
    t, e = r.t, np.linalg.norm(pos_err(r), axis=1)
    assert e[t >= 2.0].max() < 0.02
    assert e.max() < 0.012  # measured 8.1 mm
    assert not r["saturated"].any()
    assert np.degrees(np.abs(r.stack("roll", "pitch", "yaw")).max()) < 1.0
    # The estimate carries the arm's weight.
    w_arm = hexa.arm.moving_mass * hexa.g
    assert vec(r, "uav_Delta_p_hat")[-1, 2] == pytest.approx(-w_arm, rel=0.05)


# -- reset --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["asmc", "pid"])
def test_reset_gives_identical_runs(octo, kind):
    uav = make_uav(octo, kind)
    arm = ArmASMC(octo.arm, dt=DT)
    plant = DecoupledPlant(octo)
    dist = [Const(force=np.array([2.0, -1.0, 3.0]), moment=np.array([0.1, 0.0, -0.05]),
                  joint=np.array([0.1, -0.1, 0.05]))]
    ref = Helix(JointSine(octo.arm.q_home, math.radians(10.0), [12.0, 10.0, 8.0]))
    r1 = run(octo, uav, ref=ref, arm=arm, plant=plant, dist=dist, duration=0.5, p0=(0.02, 0, 0))
    r2 = run(octo, uav, ref=ref, arm=arm, plant=plant, dist=dist, duration=0.5, p0=(0.02, 0, 0))
    assert r1.columns.keys() == r2.columns.keys()
    for k in r1.columns:
        assert np.array_equal(r1[k], r2[k], equal_nan=True), k
    # The estimates had moved (the run was not trivial) and reset() restores them.
    if kind == "asmc":
        assert np.abs(uav.dhat_p).max() > 0.1
        uav.reset()
        assert not uav.dhat_p.any() and not uav.dhat_o.any() and not uav.state.chi.any()
        assert not uav.state.started
    else:
        assert np.abs(uav.state.i_p).max() > 0
        uav.reset()
        assert not uav.state.i_p.any() and not uav.state.i_r.any()


# -- spec finding: the 35 deg tilt clamp and a rest start -------------------------------------------
@pytest.mark.parametrize("tilt_deg, converges", [(35.0, False), (25.0, True)])
def test_rest_start_helix_with_rotors_depends_on_tilt_clamp(octo, tilt_deg, converges):
    # Table D `helix.start: rest` on the octorotor with rotors: v(0) = 0 against v_d(0) = [0.4, 0.94, 0].
    # With the 35 deg clamp of A.2 the demanded tilt flips between the +-35 deg limits faster than the
    # roll/pitch authority (~29 N m) can rotate the airframe (the moment command is 10-25x the
    # authority): a sustained saturated limit cycle (0.5 m errors at t > 5 s, saturation ~93 %). A
    # 25 deg clamp converges (error < 0.1 mm after 5 s). Recorded as a spec finding (report).
    ref = Helix(JointHold(octo.arm.q_home))
    r = run(octo, make_uav(octo, tilt_max_deg=tilt_deg), ref=ref, v0=np.zeros(3), duration=8.0, mode="rotors",
            log_rate=100.0)
    t, e = r.t, np.abs(pos_err(r))
    late = e[t >= 5.0].max()
    if converges:
        assert r.status == "completed" and late < 1e-3
    else:
        assert r.status != "completed" or late > 0.05


# -- spec finding: chi winds up under moment saturation ---------------------------------------------
@pytest.mark.parametrize("hold_chi", [True, False], ids=["chi_held", "spec_freeze_only"])
def test_chi_must_be_held_while_moment_saturates(octo, monkeypatch, hold_chi):
    # A 12 cm step on the octorotor with rotors: the Table D attitude gains ask up to ~150 N m against
    # ~29 N m of roll/pitch authority. Freezing only Delta_hat (spec A.3, C.3) lets the integral state
    # chi wind up and the UAV flips (tilt limit at ~0.4 s); holding chi on the saturated moment axes
    # too (implemented) settles it.
    if not hold_chi:
        orig = laws_asmc._attitude_asmc_t  # the form the step calls (3-tuples)

        def freeze_only_dhat(*args):
            M, S, e_w, _, dhat = orig(*args)
            chi = args[12]
            return M, S, e_w, tuple(chi[i] + DT * e_w[i] for i in range(3)), dhat  # chi integrates regardless

        monkeypatch.setattr(laws_asmc, "_attitude_asmc_t", freeze_only_dhat)
        monkeypatch.setattr(_jit, "ENABLED", False)  # the Python law (a compiled kernel would not see the patch)
    r = run(octo, make_uav(octo), p0=(0.1, -0.05, 0.05), duration=2.0, mode="rotors", log_rate=100.0)
    assert r["saturated"].any()
    if hold_chi:
        assert r.status == "completed" and np.linalg.norm(pos_err(r)[-1]) < 1e-3
    else:
        assert r.status == "tilt_limit"
