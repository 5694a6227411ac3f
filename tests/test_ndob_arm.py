"""The arm NDOB controller and its baselines (spec Part 1 E; Part 2 Table D ``ndobc.arm``, ``asmc.arm``).

Rungs: Table D gain values, closed forms (steps follow the linear poles), recover a known truth
(the observer converges to a constant joint torque; a wrong-signed observer must fail), Lyapunov
functions decrease, reset() reproducibility, and the gravity model on a tilted base.
"""

from __future__ import annotations

from functools import partial

import math

import numpy as np
import pytest
from pydantic import ValidationError

from aeroarm import _jit
from aeroarm.controllers import laws_ndob as laws
from aeroarm.controllers.actuators import Actuators
from aeroarm.controllers.base import Measurement
from aeroarm.controllers.composite import DecoupledController
from aeroarm.controllers.ndob_arm import (
    ComputedTorque,
    ComputedTorqueGains,
    NDOBArm,
    NDOBArmGains,
    PDGravity,
    PDGravityGains,
)
from aeroarm.controllers.ndobc import NDOBC
from aeroarm.errors import ConfigError
from aeroarm.geometry import euler_zyx_to_R
from aeroarm.plants.base import PlantState
from aeroarm.plants.decoupled import DecoupledPlant
from aeroarm.references.library import Hold, JointHold, JointSine
from aeroarm.simulation.loop import SimConfig, simulate

from ._helpers import flip_argument as _flip_argument
from ._helpers import lti_response

flip_argument = partial(_flip_argument, laws)
DT = 1e-3
ARM = {"ndob": NDOBArm, "computed_torque": ComputedTorque, "pd_gravity": PDGravity}


class ConstantJointTorque:
    """A constant ``Delta_m`` (the disturbances module is someone else's)."""

    name = "constant"

    def __init__(self, tau):
        self.tau = np.array(tau, float)

    def reset(self, rng):
        pass

    def add_to(self, t, ctx, out):
        out.joint = out.joint + self.tau


class ConstantForce:
    name = "constant_force"

    def __init__(self, F):
        self.F = np.array(F, float)

    def reset(self, rng):
        pass

    def add_to(self, t, ctx, out):
        out.force_W = out.force_W + self.F


class HoverUAV:
    """UAV stand-in: the hover thrust; the decoupled UAV then stays put, level."""

    name = "hover"

    def __init__(self, platform):
        self.f = np.array([0.0, 0.0, platform.uav.mass * platform.g])
        self.M = np.zeros(3)

    def reset(self):
        pass

    def update(self, t, meas, ref):
        return self.f, self.M

    def log_values(self):
        return {}


def run_arm(platform, arm_ctrl, joints, duration, q0, qd0=None, *, dist=(), uav=None, arm_gravity="attitude"):
    init = PlantState(np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3), np.array(q0, float),
                      np.zeros(platform.n_joints) if qd0 is None else np.array(qd0, float))
    ctrl = DecoupledController(HoverUAV(platform) if uav is None else uav, arm_ctrl)
    return simulate(DecoupledPlant(platform, arm_gravity=arm_gravity), ctrl, Hold(np.zeros(3), joints),
                    actuators=Actuators(platform, "ideal_wrench"), initial=init,
                    sim=SimConfig(dt=DT, duration=duration), disturbances=list(dist))


def cols(res, name, n=3):
    return np.column_stack([res[f"{name}_{i + 1}"] for i in range(n)])


def joint_error(res):
    return cols(res, "q") - cols(res, "ref_q")






# -- gains ----------------------------------------------------------------------------------------
def test_default_gains_follow_table_d(hexa):
    arm = hexa.arm
    H0 = arm.H(arm.q_home)
    c = NDOBArm(arm, dt=DT)
    assert np.allclose(c.P.gamma, 10.0)
    assert np.allclose(c.P.gamma_v, [0.952, 1.101, 0.355], atol=1e-3)  # 26 H_ii
    assert np.allclose(c.P.gamma_p, [9.49, 10.98, 3.54], atol=1e-2)  # 259.2 H_ii
    assert np.allclose(c.P.K_o, 40.0 * H0)  # nominal_inertia, omega_o = 40
    paper = NDOBArm(arm, NDOBArmGains(observer="paper"), dt=DT)
    assert np.allclose(np.diag(paper.P.K_o), [1.465, 1.695, 0.546], atol=1e-3)  # the prototype's k_m
    assert np.allclose(paper.P.K_o, np.diag(np.diag(paper.P.K_o)))
    pd = PDGravity(arm)
    assert np.allclose(pd.K_p, 259.2 * np.diag(H0)) and np.allclose(pd.K_v, 36.0 * np.diag(H0))
    ct = ComputedTorque(arm)
    assert np.allclose(ct.K_p, 259.2) and np.allclose(ct.K_v, 36.0)
    # The NDOB loop per joint: H_ii (s^2 + 36 s + 259.2), the computed-torque loop's polynomial.
    assert np.allclose(c.P.gamma + c.P.gamma_v / np.diag(H0), 36.0)
    assert np.allclose(c.P.gamma_p / np.diag(H0), 259.2)


def test_bad_gains_are_refused(hexa):
    arm = hexa.arm
    with pytest.raises(ConfigError, match="omega_o"):
        NDOBArm(arm, NDOBArmGains(omega_o=250.0), dt=DT)  # dt lambda = 0.25
    with pytest.raises(ValueError, match="k_m"):
        NDOBArm(arm, NDOBArmGains(observer="paper", k_m=5.0), dt=DT)  # 5 / lambda_min(H) >> 200
    with pytest.raises(ConfigError, match="gamma_v"):
        NDOBArm(arm, NDOBArmGains(gamma_v=[1.0, 1.0]), dt=DT)  # 2 entries for 3 joints
    with pytest.raises(ConfigError, match="gamma_v"):
        NDOBArm(arm, NDOBArmGains(gamma=40.0), dt=DT)  # rule: 3 p_q - gamma < 0
    with pytest.raises(ConfigError, match="dt"):
        NDOBArm(arm, dt=-1.0)
    with pytest.raises(ValidationError, match="extra"):
        NDOBArmGains(k_o=1.0)
    with pytest.raises(ValidationError):
        ComputedTorqueGains(gravity="tilted")
    with pytest.raises(ValidationError):
        PDGravityGains(K_p=-1.0)


# -- unit checks without a plant ----------------------------------------------------------------------
def meas_at(arm, R, q, qd, tau_app):
    z = np.zeros(3)
    return Measurement(0.0, z, R, z, z, q, qd, z, z, tau_app)


@pytest.mark.parametrize("kind", list(ARM))
def test_gravity_follows_the_measured_attitude_or_a_level_base(hexa, kind):
    arm = hexa.arm
    q = arm.q_home + np.array([0.1, -0.2, 0.15])
    qd = np.array([0.2, -0.1, 0.3])
    R = euler_zyx_to_R(0.25, -0.2, 0.4)
    ref = Hold(np.zeros(3), JointSine(arm.q_home, 0.1, [12.0, 10.0, 8.0]))(0.7)
    gcls = {"ndob": NDOBArmGains, "computed_torque": ComputedTorqueGains, "pd_gravity": PDGravityGains}[kind]
    kw = {"dt": DT}
    tau = {}
    for gravity in ("attitude", "level"):
        for RR in (np.eye(3), R):
            c = ARM[kind](arm, gcls(gravity=gravity), **kw)
            tau[gravity, RR is R] = c.update(0.0, meas_at(arm, RR, q, qd, np.zeros(3)), ref)
    assert np.allclose(tau["attitude", True] - tau["attitude", False], arm.G(q, R) - arm.G(q), atol=1e-12)
    assert np.array_equal(tau["level", True], tau["level", False])
    assert np.abs(arm.G(q, R) - arm.G(q)).max() > 0.1  # the test is not trivial


def test_observer_uses_the_applied_torque(hexa):
    arm = hexa.arm
    q, qd = arm.q_home, np.array([0.2, -0.1, 0.3])
    ref = Hold(np.zeros(3), JointHold(arm.q_home))(0.0)
    dtau = np.array([0.3, -0.2, 0.1])
    y = []
    for tau_app in (np.array([0.1, 1.0, 0.4]), np.array([0.1, 1.0, 0.4]) + dtau):
        c = NDOBArm(arm, dt=DT)
        c.update(0.0, meas_at(arm, np.eye(3), q, qd, np.zeros(3)), ref)
        c.update(DT, meas_at(arm, np.eye(3), q, qd, tau_app), ref)
        y.append(c.out.Dm_hat)
    H = arm.H(q)
    assert np.allclose(y[1] - y[0], -DT * 40.0 * H @ np.linalg.solve(H, dtau), atol=1e-12)  # (35)


def test_closed_loop_identity_at_random_states(hexa, rng):
    # (33) in the model with a known Delta: H s_dot + C s + gamma_v e_dot + gamma_p e = Delta_tilde (E).
    arm = hexa.arm
    c = NDOBArm(arm, dt=DT)
    P = c.P
    for _ in range(5):
        q, qd = arm.q_home + rng.uniform(-0.5, 0.5, 3), rng.normal(size=3)
        q_d, qd_d, qdd_d = arm.q_home + rng.uniform(-0.5, 0.5, 3), rng.normal(size=3), rng.normal(size=3)
        H, C, G = arm.H(q), arm.C(q, qd), arm.G(q)
        S = laws.arm_initial_state(3)._replace(started=True, y=rng.normal(size=3))
        tau, _, o = laws.ndob_arm_step(P, S, H, C, G, q, qd, q_d, qd_d, qdd_d, rng.normal(size=3))
        D = rng.normal(size=3)
        qdd = np.linalg.solve(H, tau + D - C @ qd - G)
        s_dot = qdd - (qdd_d - P.gamma * o.ed_q)
        assert np.allclose(H @ s_dot + C @ o.s + P.gamma_v * o.ed_q + P.gamma_p * o.e_q, D - o.Dm_hat, atol=1e-10)


# -- tracking -------------------------------------------------------------------------------------
def helix_arm(arm):
    return JointSine(arm.q_home, math.radians(10.0), [12.0, 10.0, 8.0])  # Table D helix.arm


@pytest.mark.parametrize("kind, tol_deg", [("ndob", 0.005), ("computed_torque", 0.005), ("pd_gravity", 0.1)])
def test_tracks_the_helix_arm_reference_from_a_matched_start(hexa, kind, tol_deg):
    js = helix_arm(hexa.arm)
    q0, qd0, _ = js(0.0)
    res = run_arm(hexa, ARM[kind](hexa.arm, dt=DT), js, 4.0, q0, qd0)
    assert res.status == "completed"
    err = np.degrees(np.abs(joint_error(res))).max()
    # Exact model: NDOB and computed torque only see the sampling; PD + gravity has no inertia
    # feedforward, so it lags by about (H qdd_d + C qd_d) / K_p.
    assert err < tol_deg, err
    assert np.degrees(np.abs(cols(res, "ref_q") - hexa.arm.q_home).max()) > 5.0  # the arm did move


@pytest.mark.parametrize("kind", list(ARM))
def test_step_follows_the_linear_poles(hexa, kind):
    # A 2 deg step from rest at home: computed torque is exactly e_dd + K_v e_d + K_p e = 0;
    # NDOB and PD + gravity follow H0 e_dd + D e_d + K e = 0 (H0 = H(q_home), small motion, C ~ 0).
    arm = hexa.arm
    d = np.radians([2.0, -2.0, 2.0])
    res = run_arm(hexa, ARM[kind](arm, dt=DT), JointHold(arm.q_home + d), 1.0, arm.q_home)
    e = joint_error(res)
    H0 = arm.H(arm.q_home)
    n = arm.n
    if kind == "computed_torque":
        Dm, Km = 36.0 * np.eye(n), 259.2 * np.eye(n)
    elif kind == "ndob":
        c = NDOBArm(arm, dt=DT)
        Dm, Km = H0 @ np.diag(c.P.gamma) + np.diag(c.P.gamma_v), np.diag(c.P.gamma_p)
        Dm, Km = np.linalg.solve(H0, Dm), np.linalg.solve(H0, Km)
    else:
        c = PDGravity(arm)
        Dm, Km = np.linalg.solve(H0, np.diag(c.K_v)), np.linalg.solve(H0, np.diag(c.K_p))
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Km, -Dm]])
    y = lti_response(A, np.r_[-d, np.zeros(n)], len(res.t))[:, :n]
    dev = np.abs(e - y).max() / np.abs(d).max()
    assert dev < 0.01, dev
    assert np.abs(e[-1]).max() < 1e-3 * np.abs(d).max()  # and it settles (poles about -10, -26)


# -- the observer recovers a constant joint torque --------------------------------------------------
def settling_time_obs(K_o, H0, D):
    """2 % settling of ``Delta_tilde_dot = -K_o H0^-1 Delta_tilde`` from ``Delta_tilde(0) = D`` (E)."""
    y = lti_response(-K_o @ np.linalg.inv(H0), D, 1000)
    nrm = np.linalg.norm(y, axis=1)
    bad = np.nonzero(nrm > 0.02 * nrm[0])[0]
    return (bad[-1] + 1) * DT


def estimate_within(res, D, t_s, frac=0.02):
    if res.status != "completed":
        return False
    est = cols(res, "arm_Delta_m_hat")
    late = res.t >= t_s
    return bool(np.all(np.linalg.norm(est[late] - D, axis=1) <= frac * np.linalg.norm(D)))


@pytest.mark.parametrize("observer", ["nominal_inertia", "paper"])
def test_observer_recovers_a_constant_joint_torque(hexa, observer, monkeypatch):
    arm = hexa.arm
    D = np.array([0.2, -0.3, 0.1])
    c = NDOBArm(arm, NDOBArmGains(observer=observer), dt=DT)
    t_s = settling_time_obs(c.P.K_o, c.H0, D)
    assert 0.05 < t_s < 0.2  # omega_o = 40 rad/s: ln(50) / 40 = 0.098 s
    js = JointHold(arm.q_home)
    res = run_arm(hexa, c, js, 0.4, arm.q_home, dist=[ConstantJointTorque(D)])
    assert estimate_within(res, D, t_s)
    assert not estimate_within(res, D, 0.5 * t_s)
    flip_argument(monkeypatch, "arm_observer_rate_into", 4)  # -Dm_hat inside (35)
    bad = run_arm(hexa, NDOBArm(arm, NDOBArmGains(observer=observer), dt=DT), js, 0.4, arm.q_home,
                  dist=[ConstantJointTorque(D)])
    assert not estimate_within(bad, D, t_s)


# -- Lyapunov functions ---------------------------------------------------------------------------
def test_tracking_lyapunov_function_decreases(hexa):
    # V_a = 1/2 s^T H s + 1/2 e^T (gamma gamma_v + gamma_p) e (E): V_a_dot = -ed^T gamma_v ed -
    # e^T gamma gamma_p e + s^T Delta_tilde. With the known bias as initial estimate Delta_tilde
    # stays 0 (its dynamics are autonomous), so V_a decreases along the run.
    arm = hexa.arm
    D = np.array([0.2, -0.3, 0.1])
    c = NDOBArm(arm, NDOBArmGains(Delta_m_hat0=D.tolist()), dt=DT)
    res = run_arm(hexa, c, JointHold(arm.q_home), 1.0, arm.q_home + np.radians([3.0, -2.0, 4.0]),
                  [0.1, -0.1, 0.2], dist=[ConstantJointTorque(D)])
    assert np.allclose(cols(res, "arm_Delta_m_hat")[0], D, rtol=0, atol=1e-15)  # starts at the given bias
    assert np.abs(cols(res, "arm_Delta_m_hat") - D).max() < 1e-3
    q, s, e = cols(res, "q"), cols(res, "arm_s"), cols(res, "arm_e_q")
    W = c.P.gamma * c.P.gamma_v + c.P.gamma_p
    V = np.array([0.5 * si @ arm.H(qi) @ si for qi, si in zip(q, s)]) + 0.5 * np.sum(W * e * e, axis=1)
    dV = np.diff(V)
    assert V[-1] < 1e-4 * V[0]
    assert dV.max() <= 1e-6 * V[0], dV.max() / V[0]


def observer_lyapunov(res, arm, K_o, D):
    """``V = Delta_tilde^T X^T H X Delta_tilde`` with ``X = K_o^-1`` (E)."""
    X = np.linalg.inv(K_o)
    Dt = D - cols(res, "arm_Delta_m_hat")
    return np.array([d @ X.T @ arm.H(qi) @ X @ d for qi, d in zip(cols(res, "q"), Dt)])


def test_observer_lyapunov_function_decreases_and_a_wrong_sign_breaks_it(hexa, monkeypatch):
    # The arm moves (helix.arm) so that H changes; 2 X - X^T H_dot X > 0 holds easily here.
    arm = hexa.arm
    D = np.array([0.2, -0.3, 0.1])
    js = helix_arm(arm)
    q0, qd0, _ = js(0.0)
    c = NDOBArm(arm, dt=DT)
    res = run_arm(hexa, c, js, 0.3, q0, qd0, dist=[ConstantJointTorque(D)])
    V = observer_lyapunov(res, arm, c.P.K_o, D)
    assert V[-1] < 1e-6 * V[0]  # e^(-2 omega_o t) down to the sampling floor (~3e-8 V0: tau is held)
    assert np.diff(V).max() <= 1e-6 * V[0]
    flip_argument(monkeypatch, "arm_observer_rate_into", 4)
    bad = NDOBArm(arm, dt=DT)
    res = run_arm(hexa, bad, js, 0.3, q0, qd0, dist=[ConstantJointTorque(D)])
    V = observer_lyapunov(res, arm, bad.P.K_o, D)
    assert np.diff(V).max() > 1e-3 * V[0]


# -- reset ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", list(ARM))
def test_reset_gives_identical_runs(hexa, kind):
    arm = hexa.arm
    js = helix_arm(arm)
    c = ARM[kind](arm, dt=DT)
    dist = [ConstantJointTorque([0.2, -0.3, 0.1])]
    a = run_arm(hexa, c, js, 0.3, arm.q_home, dist=dist)
    b = run_arm(hexa, c, js, 0.3, arm.q_home, dist=dist)
    for k in a.columns:
        assert np.array_equal(a[k], b[k], equal_nan=True), k
    assert np.abs(a["arm_e_q_2"]).max() > 1e-4


# -- gravity on the decoupled plant with a tilted UAV (spec Part 2 B) ---------------------------------
def test_attitude_gravity_on_the_decoupled_plant_is_a_model_mismatch_when_the_uav_tilts(octo):
    # Spec Part 2 B says that on the decoupled plant "both forms coincide". They do only when the
    # decoupled arm plant feels gravity in the body frame (plants/decoupled.py, arm_gravity =
    # "attitude", the default). With a level arm base (arm_gravity = "level") a controller that
    # reads the measured UAV attitude settles at e = H^-1 (G(q, R) - G(q, I)) / K_p. An octorotor
    # holding against a lateral force tilts (about 10 deg here).
    arm = octo.arm
    F = np.array([0.0, 13.0, 0.0])  # -> roll of about atan(13 / 73.6) = 10 deg
    out = {}
    for plant_gravity in ("attitude", "level"):
        for gravity in ("attitude", "level"):
            ctrl = ComputedTorque(arm, ComputedTorqueGains(gravity=gravity))
            res = run_arm(octo, ctrl, JointHold(arm.q_home), 1.5, arm.q_home, dist=[ConstantForce(F)],
                          uav=NDOBC(octo, dt=DT), arm_gravity=plant_gravity)
            assert res.status == "completed"
            out[plant_gravity, gravity] = res
    res = out["level", "attitude"]
    R = euler_zyx_to_R(res["roll"][-1], res["pitch"][-1], res["yaw"][-1])
    q = cols(res, "q")[-1]
    e_pred = np.linalg.solve(arm.H(q), arm.G(q, R) - arm.G(q)) / 259.2
    e = joint_error(res)[-1]
    assert np.degrees(abs(res["roll"][-1])) > 8.0
    assert np.allclose(e, e_pred, rtol=0.05, atol=1e-4), (e, e_pred)
    assert np.degrees(np.abs(e).max()) > 1.0  # a degree and more on joint 1 (yaw joint, roll tilt)
    # Matching forms give no error; the mismatch the other way round is as large.
    assert np.degrees(np.abs(joint_error(out["level", "level"])[-1]).max()) < 0.01
    assert np.degrees(np.abs(joint_error(out["attitude", "attitude"])[-1]).max()) < 0.01
    assert np.degrees(np.abs(joint_error(out["attitude", "level"])[-1]).max()) > 1.0



@pytest.mark.parametrize("compiled", [False, True] if _jit.ENABLED else [False])
def test_the_small_solve_equals_numpy_and_refuses_a_singular_matrix(rng, compiled):
    # The observer's H^-1 solve (solve_small_into) is an LU with partial pivoting of its own, the same function
    # on both engines (no LAPACK call, no array made in a kernel): numpy.linalg.solve to rounding on SPD
    # matrices and on general ones that need pivoting, for 1 to 6 unknowns; LinAlgError on a singular matrix.
    def solve(H, b):
        x, lu = np.empty(b.shape[0]), np.empty(H.shape)
        (_solve_compiled if compiled else laws.solve_small_into)(H, b, x, lu)
        return x

    for n in range(1, 7):
        for _ in range(30):
            A = rng.normal(size=(n, n))
            b = rng.normal(size=n)
            for H in (A @ A.T + 0.1 * np.eye(n), A):
                x = solve(H, b)
                assert np.allclose(x, np.linalg.solve(H, b), rtol=1e-10, atol=1e-12 * np.abs(x).max())
    P = np.array([[0.0, 1.0], [1.0, 0.0]])  # needs a row swap: without pivoting it divides by zero
    assert np.array_equal(solve(P, np.array([2.0, 3.0])), [3.0, 2.0])
    for H in (np.zeros((3, 3)), np.array([[1.0, 2.0], [2.0, 4.0]]), np.full((2, 2), np.nan)):
        with pytest.raises(np.linalg.LinAlgError):
            solve(H, np.ones(H.shape[0]))


if _jit.ENABLED:
    import numba

    @numba.njit
    def _solve_compiled(H, b, x, lu):
        laws.solve_small_into(H, b, x, lu)


def test_the_law_into_the_packed_state_equals_the_law_on_arrays(rng):
    # The compiled loop runs ndob_arm_packed: ndob_arm_into on views of the packed state and outputs (the state's
    # y and C qd + G written over the previous ones, which the law reads first); ndob_arm_step runs it into new
    # arrays. Both, step after step, give the same outputs and the same state.
    n = 3
    P = laws.ArmParams(rng.uniform(1, 5, n), rng.uniform(1, 5, n), rng.uniform(1, 5, n),
                       np.diag(rng.uniform(1, 5, n)), rng.normal(size=n), 0.001)
    S = laws.arm_initial_state(n)
    Sa, Pa, out = laws.pack_arm_state(S), laws.pack_arm_params(P), np.empty(laws.ARM_OUT.size(n))
    for _ in range(4):
        A = rng.normal(size=(n, n))
        H, C, G = A @ A.T + np.eye(n), rng.normal(size=(n, n)), rng.normal(size=n)
        args = tuple(rng.normal(size=n) for _ in range(6))
        tau, S, o = laws.ndob_arm_step(P, S, H, C, G, *args)
        laws.ndob_arm_packed(Pa, Sa, out, H, C, G, *args, np.empty((n + 3, n)))
        got = laws.unpack_arm_out(out, n)
        for a, b in zip(got, o):
            assert np.allclose(a, b, rtol=1e-13, atol=1e-13)
        got = laws.unpack_arm_state(Sa, n)
        assert got.started
        for a, b in zip(got, S):
            assert np.allclose(a, b, rtol=1e-13, atol=1e-13)
