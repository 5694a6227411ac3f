"""NDOBC and the geometric baseline for the UAV (spec Part 1 D; Part 2 Table D ``ndobc.*``).

Rungs: closed forms (the fully actuated loop follows its linear poles), recover a known truth
(observers converge to a constant disturbance; a wrong-signed observer must fail the same check),
Lyapunov functions decrease, analytic derivatives against finite differences, the coupled plant
(the paper's central claim), and reset() reproducibility. Runs are short, at 1 kHz.
"""

from __future__ import annotations

from functools import partial

import math

import numpy as np
import pytest
from pydantic import ValidationError

from aeroarm.controllers import laws_ndob as laws
from aeroarm.controllers.actuators import Actuators
from aeroarm.controllers.base import Measurement
from aeroarm.controllers.composite import DecoupledController
from aeroarm.controllers.ndobc import NDOBC, Geometric, GeometricGains, NDOBCGains, c_bound
from aeroarm.errors import ConfigError
from aeroarm.geometry import euler_zyx_to_R, quat_to_R, so3_log
from aeroarm.plants.base import PlantState
from aeroarm.plants.coupled import CoupledPlant
from aeroarm.plants.decoupled import DecoupledPlant
from aeroarm.references.library import Helix, Hold, JointHold, JointSine
from aeroarm.simulation.loop import SimConfig, simulate

from ._helpers import flip_argument as _flip_argument
from ._helpers import lti_response

flip_argument = partial(_flip_argument, laws)
DT = 1e-3
G = 9.81


# -- helpers --------------------------------------------------------------------------------------
class ConstantWrench:
    """A constant disturbance (the disturbances module is someone else's; this is all we need)."""

    name = "constant"

    def __init__(self, force_W=(0.0, 0.0, 0.0), moment_B=(0.0, 0.0, 0.0), joint=None):
        self.F = np.array(force_W, float)
        self.M = np.array(moment_B, float)
        self.tau = None if joint is None else np.array(joint, float)

    def reset(self, rng):
        pass

    def add_to(self, t, ctx, out):
        out.force_W = out.force_W + self.F
        out.moment_B = out.moment_B + self.M
        if self.tau is not None:
            out.joint = out.joint + self.tau


class HoldArm:
    """Arm stand-in for the UAV tests: the level gravity torque at home (the decoupled arm stays put)."""

    name = "hold"

    def __init__(self, platform):
        self.tau = platform.arm.G(platform.arm.q_home)

    def reset(self):
        pass

    def update(self, t, meas, ref):
        return self.tau

    def log_values(self):
        return {}


class Recorder:
    """Wraps a UAV controller and keeps each step's :class:`laws.UAVOut`."""

    def __init__(self, inner):
        self.inner = inner
        self.name = inner.name
        self.outs = []

    def reset(self):
        self.inner.reset()
        self.outs = []

    def update(self, t, meas, ref):
        out = self.inner.update(t, meas, ref)
        self.outs.append(self.inner.out)
        return out

    def log_values(self):
        return self.inner.log_values()


def start_at(platform, p=(0, 0, 0), v=(0, 0, 0), R=None, w=(0, 0, 0)):
    R = np.eye(3) if R is None else R
    return PlantState(np.array(p, float), R, np.array(v, float), np.array(w, float),
                      platform.arm.q_home.copy(), np.zeros(platform.n_joints))


def run(platform, uav, ref, duration, initial, *, dist=(), plant="decoupled", actuators="ideal_wrench",
        arm=None):
    plant_obj = DecoupledPlant(platform) if plant == "decoupled" else CoupledPlant(platform)
    ctrl = DecoupledController(uav, HoldArm(platform) if arm is None else arm)
    return simulate(plant_obj, ctrl, ref, actuators=Actuators(platform, actuators), initial=initial,
                    sim=SimConfig(dt=DT, duration=duration), disturbances=list(dist))


def col3(res, name):
    c = res.columns
    sfx = "xyz" if f"{name}_x" in c else "123"
    return np.column_stack([c[f"{name}_{s}"] for s in sfx])


def pos_error(res):
    return col3(res, "p") - col3(res, "ref_p")




def settling_time(y, frac=0.02):
    """Time after which ``|y|`` stays within ``frac |y(0)|``."""
    bad = np.nonzero(np.abs(y) > frac * abs(y[0]))[0]
    return (bad[-1] + 1) * DT if bad.size else 0.0


def pos_model(m, k1, k2, K, beta):
    """Per-axis fully actuated NDOBC closed loop (spec D.1), states ``(e_P, e, Delta_tilde)``."""
    return np.array([[-k1, 1.0, 0.0], [0.0, -k2 / m, 1.0 / m], [0.0, -beta, -K]])


def att_model(J, kR, kw, K, beta, c):
    """Per-axis linearised attitude loop with its NDOB (D.3-D.4), states ``(e_R, e_w, Delta_tilde)``."""
    return np.array([[0.0, 1.0, 0.0], [-kR / J, -kw / J, 1.0 / J], [-beta * c / J, -beta, -K]])




# -- gains and construction -----------------------------------------------------------------------
def test_default_gains_follow_table_d(octo, hexa):
    c = NDOBC(octo, dt=DT)
    P = c.P
    assert np.allclose(P.k1, 4.0) and np.allclose(P.k2, 60.0)  # k2 = 8 m
    assert np.allclose(P.K_dp, 20.0) and np.allclose(P.beta_p, 1.0)
    assert np.allclose(P.K_R, [144.0, 144.0, 39.68]) and np.allclose(P.K_w, [12.96, 12.96, 8.928])
    assert np.allclose(P.K_do, 40.0) and P.c == 1.0
    assert math.isclose(c_bound(P.K_R, P.K_w, P.J), 2.62, abs_tol=0.01)  # Table D: "the c bound ... is 2.6"
    lee = Geometric(octo, dt=DT)
    assert np.allclose(lee.P.kx, P.k1 * P.k2) and np.allclose(lee.P.kx, 240.0)  # k_x = k1 k2 (D.1)
    assert np.allclose(lee.P.kv, 7.5 * P.k1 + P.k2) and np.allclose(lee.P.kv, 90.0)  # k_v = m k1 + k2
    assert np.allclose(lee.P.K_R, P.K_R) and np.allclose(lee.P.K_w, P.K_w)
    assert c.fully_actuated is False and NDOBC(hexa, dt=DT).fully_actuated  # from platform.uav


def test_poles_give_the_attitude_gains(octo):
    g = NDOBCGains(omega_n=10.0, zeta=0.7)
    P = NDOBC(octo, g, dt=DT).P
    J = np.diag(octo.uav.J)
    assert np.allclose(P.K_R, J * 100.0) and np.allclose(P.K_w, 2 * 0.7 * 10.0 * J)
    P2 = NDOBC(octo, NDOBCGains(K_R=[50, 60, 70], K_omega=5.0, c=0.5), dt=DT).P
    assert np.allclose(P2.K_R, [50, 60, 70]) and np.allclose(P2.K_w, 5.0)


def test_bad_gains_are_refused(octo):
    with pytest.raises(ConfigError, match="K_dp"):
        NDOBC(octo, NDOBCGains(K_dp=300.0), dt=DT)  # dt K = 0.3 > 0.2
    with pytest.raises(ValueError, match="K_do"):
        NDOBC(octo, NDOBCGains(K_do=50.0), dt=0.005)  # 0.25 > 0.2
    with pytest.raises(ConfigError, match="gains.c"):
        NDOBC(octo, NDOBCGains(c=3.0), dt=DT)  # D.4 bound 2.6
    NDOBC(octo, NDOBCGains(c=3.0, beta_o=0.0), dt=DT)  # no cross term: no bound
    with pytest.raises(ConfigError, match="dt"):
        NDOBC(octo, dt=0.0)
    with pytest.raises(ValidationError, match="extra"):
        NDOBCGains(k3=1.0)
    with pytest.raises(ValidationError):
        NDOBCGains(K_R=100.0)  # K_R without K_omega
    with pytest.raises(ValidationError):
        GeometricGains(k_R=100.0)
    with pytest.raises(ValidationError):
        NDOBCGains(omega_d="euler")
    with pytest.raises(ValidationError):
        NDOBCGains(K_dp=-1.0)
    with pytest.raises(ValidationError):
        NDOBCGains(k1=[1.0, 2.0])  # 2 entries


# -- the observers are fed the applied wrench -------------------------------------------------------
@pytest.mark.parametrize("name", ["octo", "hexa"])
def test_observers_use_the_applied_wrench(name, request):
    pf = request.getfixturevalue(name)
    ref = Hold(np.zeros(3), JointHold(pf.arm.q_home))(0.0)
    R = euler_zyx_to_R(0.02, -0.03, 0.1)

    def meas(f, M):
        return Measurement(0.0, np.array([0.01, -0.02, 0.03]), R, np.array([0.1, 0.0, -0.1]),
                           np.array([0.1, -0.2, 0.05]), pf.arm.q_home, np.zeros(3), f, M, np.zeros(3))

    f0, M0 = np.array([0.5, -0.4, 70.0]), np.array([0.1, 0.2, -0.05])
    df, dM = np.array([0.3, 0.2, 2.0]), np.array([0.05, -0.1, 0.02])
    est = []
    for f, M in ((f0, M0), (f0 + df, M0 + dM)):
        c = NDOBC(pf, dt=DT)
        c.update(0.0, meas(np.zeros(3), np.zeros(3)), ref)
        c.update(DT, meas(f, M), ref)
        est.append((c.S.y_p, c.S.y_o))
    # Only the applied wrench differs: the observer states change by -dt K (R applied_f) and
    # -dt K applied_M, (23), (30). (Delta_hat_o also moves through omega_d, which reads Delta_hat_p.)
    assert np.allclose(est[1][0] - est[0][0], -DT * 20.0 * (R @ df), atol=1e-12)
    assert np.allclose(est[1][1] - est[0][1], -DT * 40.0 * dM, atol=1e-12)


# -- tracking -------------------------------------------------------------------------------------
_RUNS: dict = {}


def helix_run(platform, kind, omega_d="analytic", duration=3.0):
    key = (platform.spec.name, kind, omega_d, duration)
    if key not in _RUNS:
        ref = Helix(JointHold(platform.arm.q_home))
        r0 = ref(0.0)
        if kind == "ndobc":
            ctrl = Recorder(NDOBC(platform, NDOBCGains(omega_d=omega_d), dt=DT))
        else:
            ctrl = Recorder(Geometric(platform, GeometricGains(omega_d=omega_d), dt=DT))
        res = run(platform, ctrl, ref, duration, start_at(platform, r0.p, r0.v))  # helix.start: matched
        _RUNS[key] = (res, ctrl.outs)
    return _RUNS[key]


@pytest.mark.parametrize("kind", ["ndobc", "geometric"])
@pytest.mark.parametrize("name", ["octo", "hexa"])
def test_tracks_the_helix_from_a_matched_start(name, kind, request):
    pf = request.getfixturevalue(name)
    res, outs = helix_run(pf, kind)
    assert res.status == "completed"
    err = np.linalg.norm(pos_error(res), axis=1)
    # Exact model, no disturbance, matched start: only the sampling (1 kHz ZOH) remains.
    assert err.max() < 2e-4, err.max()
    e_R = np.array([o.e_R for o in outs])
    assert np.abs(e_R).max() < 1e-3
    if name == "octo":
        # The helix needs roll (centripetal demand, peak r w^2 = 0.59 m/s^2 -> about 3.5 deg).
        assert 2.0 < np.degrees(np.abs(res["roll"]).max()) < 5.0
    else:
        assert np.degrees(np.abs(col3(res, "quat")[:, :3]).max()) < 1e-6  # fully actuated: stays level


@pytest.mark.parametrize("mode", ["numeric", "ff"])
def test_other_omega_d_modes_track_the_helix(octo, mode):
    res, outs = helix_run(octo, "ndobc", omega_d=mode)
    _, ref_outs = helix_run(octo, "ndobc")
    assert res.status == "completed"
    assert np.linalg.norm(pos_error(res), axis=1).max() < 2e-3
    w = np.array([o.w_d for o in outs])
    w_ref = np.array([o.w_d for o in ref_outs])
    scale = np.abs(w_ref).max()
    late = slice(500, None)  # t >= 0.5 s, after the start transient (w(0) = 0 != w_d(0))
    # numeric lags by ~tau_f = 3 ms; ff drops the feedback part of A_dot (small once tracking).
    assert np.abs(w[late] - w_ref[late]).max() < 0.01 * scale


def fully_actuated_step(hexa, kind, d):
    ref = Hold(np.array(d), JointHold(hexa.arm.q_home))
    ctrl = NDOBC(hexa, dt=DT) if kind == "ndobc" else Geometric(hexa, dt=DT)
    return run(hexa, ctrl, ref, 1.5, start_at(hexa))


@pytest.mark.parametrize("kind", ["ndobc", "geometric"])
def test_fully_actuated_step_follows_the_linear_poles(hexa, kind):
    # Fully actuated, exact model: per axis the loop is linear (D.1), poles -k1 and the roots of
    # s^2 + (k2/m + K_dp) s + (k2 K_dp + beta_p)/m for NDOBC (with the observer's reaction to e),
    # m s^2 + k_v s + k_x for Lee.
    d = np.array([0.05, -0.03, 0.04])
    res = fully_actuated_step(hexa, kind, d)
    assert res.status == "completed"
    e_P = pos_error(res)
    n = len(res.t)
    m = hexa.uav.mass
    for i in range(3):
        if kind == "ndobc":
            y = lti_response(pos_model(m, 4.0, 60.0, 20.0, 1.0), [-d[i], -4.0 * d[i], 0.0], n)[:, 0]
        else:
            y = lti_response(np.array([[0.0, 1.0], [-240.0 / m, -90.0 / m]]), [-d[i], 0.0], n)[:, 0]
        dev = np.abs(e_P[:, i] - y).max()
        assert dev < 0.005 * abs(d[i]), (i, dev / abs(d[i]))


def test_under_actuated_vertical_step_is_linear_and_lateral_step_settles(octo):
    # A vertical step keeps the octorotor level, so its loop is the same linear one.
    d = np.array([0.0, 0.0, 0.05])
    res = run(octo, NDOBC(octo, dt=DT), Hold(d, JointHold(octo.arm.q_home)), 1.0, start_at(octo))
    model = pos_model(octo.uav.mass, 4.0, 60.0, 20.0, 1.0)
    y = lti_response(model, [-d[2], -4.0 * d[2], 0.0], len(res.t))[:, 0]
    assert np.abs(pos_error(res)[:, 2] - y).max() < 0.005 * d[2]
    # A lateral step needs tilt first (cascade, D.1): it settles like the linear loop, a little later.
    d = np.array([0.05, -0.05, 0.0])
    res = run(octo, NDOBC(octo, dt=DT), Hold(d, JointHold(octo.arm.q_home)), 2.0, start_at(octo))
    e = np.linalg.norm(pos_error(res), axis=1)
    y = lti_response(pos_model(octo.uav.mass, 4.0, 60.0, 20.0, 1.0), [-1.0, -4.0, 0.0], len(res.t))[:, 0]
    t_lin = settling_time(y)
    assert np.all(e[res.t >= t_lin + 0.1] < 0.02 * np.linalg.norm(d))
    assert np.degrees(np.abs(res["roll"]).max()) < 35.0


def test_tilt_clip_bounds_the_demand_on_a_large_step(octo):
    # A 3 m step asks for more than 35 deg of tilt: the demand A is clipped (D.2 guard) and the
    # attitude follows it (with the loop's lag) and the step still completes.
    rec = Recorder(NDOBC(octo, dt=DT))
    res = run(octo, rec, Hold(np.array([3.0, 0.0, 0.0]), JointHold(octo.arm.q_home)), 2.0, start_at(octo))
    assert res.status == "completed"
    A = np.array([o.A for o in rec.outs])
    tilt_A = np.degrees(np.arctan2(np.hypot(A[:, 0], A[:, 1]), A[:, 2]))
    assert 35.0 - 1e-6 < tilt_A.max() <= 35.0 + 1e-9
    R33 = np.array([quat_to_R(q)[2, 2] for q in res.stack("quat_x", "quat_y", "quat_z", "quat_w")])
    assert np.degrees(np.arccos(R33.min())) < 42.0  # measured 38.8 deg (attitude lag at the clip's corners)
    assert abs(pos_error(res)[-1, 0]) < 0.02


def test_heading_guard_keeps_the_previous_b1d():
    # b3d parallel to b1c (A along the heading): the previous b1d replaces b1c (D.2 guard).
    b1_prev = (0.0, 1.0, 0.0)
    R_d, w, wd, b1 = laws.desired_attitude(np.array([1.0, 0.0, 0.0]), np.zeros(3), np.zeros(3), 0.0, 0.0, 0.0,
                                           b1_prev)
    assert np.abs(R_d.T @ R_d - np.eye(3)).max() < 1e-15
    assert np.allclose(R_d[:, 2], [1.0, 0.0, 0.0]) and np.allclose(b1, b1_prev) and np.allclose(R_d[:, 0], b1_prev)
    assert np.allclose(w, 0.0) and np.allclose(wd, 0.0)


# -- observers recover a constant disturbance -------------------------------------------------------
def force_settling(m=7.5):
    y = lti_response(pos_model(m, 4.0, 60.0, 20.0, 1.0), [0.0, 0.0, 1.0], 1000)[:, 2]
    return settling_time(y)


def within(res, name, D, t_s, frac=0.02, duration=None):
    """Whether the logged estimate stays within ``frac |D|`` of ``D`` from ``t_s`` on (and the run ended)."""
    if res.status != "completed":
        return False
    est = col3(res, name)
    late = res.t >= t_s
    return bool(np.all(np.linalg.norm(est[late] - D, axis=1) <= frac * np.linalg.norm(D)))


@pytest.mark.parametrize("name", ["hexa", "octo"])
def test_position_observer_recovers_a_constant_force(name, request, monkeypatch):
    pf = request.getfixturevalue(name)
    D = np.array([4.0, -3.0, 5.0])
    t_s = force_settling(pf.uav.mass)  # 2 % settling of Delta_tilde in the linear loop (D.1)
    assert 0.15 < t_s < 0.3
    if not pf.uav.fully_actuated:
        t_s *= 1.05  # the tilt lag (cascade term X of D.1) enlarges e, hence beta_p e, slightly
    ref = Hold(np.zeros(3), JointHold(pf.arm.q_home))
    res = run(pf, NDOBC(pf, dt=DT), ref, 0.6, start_at(pf), dist=[ConstantWrench(force_W=D)])
    assert within(res, "uav_Delta_p_hat", D, t_s)
    assert not within(res, "uav_Delta_p_hat", D, 0.5 * t_s)  # the settling time is the gains', not earlier
    flip_argument(monkeypatch, "position_observer_rate", 8)  # -Dp_hat inside (23)
    bad = run(pf, NDOBC(pf, dt=DT), ref, 0.6, start_at(pf), dist=[ConstantWrench(force_W=D)])
    assert not within(bad, "uav_Delta_p_hat", D, t_s)


def test_pure_chen_observers_with_beta_zero(hexa):
    # beta = 0 (D.1, D.4): the estimate error decays on its own, e^(-K t): 2 % at ln(50) / K.
    DF, DM = np.array([4.0, -3.0, 5.0]), np.array([0.3, -0.2, 0.1])
    ctrl = NDOBC(hexa, NDOBCGains(beta_p=0.0, beta_o=0.0), dt=DT)
    res = run(hexa, ctrl, Hold(np.zeros(3), JointHold(hexa.arm.q_home)), 0.4, start_at(hexa),
              dist=[ConstantWrench(force_W=DF, moment_B=DM)])
    t_p, t_o = math.log(50.0) / 20.0, math.log(50.0) / 40.0
    assert within(res, "uav_Delta_p_hat", DF, t_p + 2 * DT) and not within(res, "uav_Delta_p_hat", DF, t_p - 0.02)
    assert within(res, "uav_Delta_o_hat", DM, t_o + 2 * DT) and not within(res, "uav_Delta_o_hat", DM, t_o - 0.01)
    # The decay rate is K_dp: Delta_tilde(0.1 s) = e^(-2) Delta_tilde(0) (measured within 2.1 %).
    assert np.allclose(DF - col3(res, "uav_Delta_p_hat")[100], math.exp(-2.0) * DF, rtol=0.05)


def test_attitude_observer_recovers_a_constant_moment(hexa, monkeypatch):
    D = np.array([0.3, -0.2, 0.1])
    J = np.diag(hexa.uav.J)
    P = NDOBC(hexa, dt=DT).P
    t_s = [settling_time(lti_response(att_model(J[i], P.K_R[i], P.K_w[i], 40.0, 1.0, 1.0), [0, 0, 1.0],
                                      1000)[:, 2]) for i in range(3)]
    assert 0.08 < max(t_s) < 0.3
    ref = Hold(np.zeros(3), JointHold(hexa.arm.q_home))
    res = run(hexa, NDOBC(hexa, dt=DT), ref, 0.5, start_at(hexa), dist=[ConstantWrench(moment_B=D)])
    est = col3(res, "uav_Delta_o_hat")
    for i in range(3):
        late = res.t >= t_s[i]
        assert np.all(np.abs(est[late, i] - D[i]) <= 0.02 * abs(D[i])), i
    assert within(res, "uav_Delta_o_hat", D, max(t_s))
    flip_argument(monkeypatch, "attitude_observer_rate", 6)  # -Do_hat inside (30)
    bad = run(hexa, NDOBC(hexa, dt=DT), ref, 0.5, start_at(hexa), dist=[ConstantWrench(moment_B=D)])
    assert not within(bad, "uav_Delta_o_hat", D, max(t_s))


def test_geometric_has_no_observer_so_a_force_leaves_an_offset(hexa):
    D = np.array([4.0, -3.0, 5.0])
    res = run(hexa, Geometric(hexa, dt=DT), Hold(np.zeros(3), JointHold(hexa.arm.q_home)), 2.0,
              start_at(hexa), dist=[ConstantWrench(force_W=D)])
    assert np.allclose(pos_error(res)[-1], D / 240.0, rtol=0.01)  # steady error D / k_x
    assert np.all(col3(res, "uav_Delta_p_hat") == 0.0)


# -- Lyapunov functions ---------------------------------------------------------------------------
def lyapunov_p_o(res, hexa, DF, DM, *, beta_p=1.0, beta_o=1.0, k1=4.0, k_R=144.0, c=1.0):
    """``V_p`` (D.1) and ``V_o`` (D.4, scalar k_R) along a logged fully actuated run."""
    m = hexa.uav.mass
    e = col3(res, "v") - col3(res, "ref_v") + k1 * pos_error(res)
    Dt = DF - col3(res, "uav_Delta_p_hat")
    V_p = 0.5 * m * np.sum(e * e, axis=1) + 0.5 * np.sum(Dt * Dt, axis=1) / beta_p
    J = hexa.uav.J
    e_R, e_w = col3(res, "uav_e_R"), col3(res, "uav_e_omega")
    q = res.stack("quat_x", "quat_y", "quat_z", "quat_w")
    qd = res.stack(*[f"uav_quat_d_{i}" for i in (1, 2, 3, 4)])
    Psi = np.array([0.5 * np.trace(np.eye(3) - quat_to_R(b).T @ quat_to_R(a)) for a, b in zip(q, qd)])
    Do = DM - col3(res, "uav_Delta_o_hat")
    V_o = (0.5 * np.einsum("ki,ij,kj->k", e_w, J, e_w) + k_R * Psi + c * np.sum(e_R * e_w, axis=1)
           + 0.5 * np.sum(Do * Do, axis=1) / beta_o)
    return V_p, V_o

def test_lyapunov_functions_decrease_with_constant_disturbances(hexa):
    # V_p (D.1) and V_o (D.4) along one fully actuated run with a constant force and moment and
    # initial errors. V_o's proof needs scalar attitude gains: K_R = 144, K_omega = 12.96.
    DF, DM = np.array([4.0, -3.0, 5.0]), np.array([0.3, -0.2, 0.1])
    gains = NDOBCGains(K_R=144.0, K_omega=12.96)
    ctrl = NDOBC(hexa, gains, dt=DT)
    R0 = euler_zyx_to_R(0.2, -0.15, 0.25)
    res = run(hexa, ctrl, Hold(np.zeros(3), JointHold(hexa.arm.q_home)), 1.5,
              start_at(hexa, p=(0.05, -0.04, 0.03), v=(0.1, 0.0, -0.1), R=R0, w=(0.2, -0.1, 0.3)),
              dist=[ConstantWrench(force_W=DF, moment_B=DM)])
    assert res.status == "completed"
    # y(0) is set so that both estimates start at 0 despite the initial errors (D.1, D.4).
    assert np.all(col3(res, "uav_Delta_p_hat")[0] == 0.0) and np.all(col3(res, "uav_Delta_o_hat")[0] == 0.0)
    V_p, V_o = lyapunov_p_o(res, hexa, DF, DM)
    for V in (V_p, V_o):
        dV = np.diff(V)
        assert V[-1] < 1e-3 * V[0]
        assert dV.max() <= 1e-6 * V[0], dV.max() / V[0]  # monotone up to the sampling


def test_cross_term_signs_of_23_and_30_large_beta(hexa, monkeypatch):
    # Spec corrections 6 and 9: +beta_p e in (23) and +beta_o (e_w + c J^-1 e_R) in (30). At Table D's
    # beta = 1 the extraction's minus sign is still stable (as the spec says: it needs k2 K_dp > beta_p;
    # per attitude axis k_w K_do > beta_o). With beta_p = 5000 > k2 K_dp = 1200 and beta_o = 1000 >
    # k_w K_do = 518 the corrected laws converge with V_p, V_o decreasing; the minus sign diverges.
    bp, bo = 5000.0, 1000.0
    J = np.diag(hexa.uav.J)
    assert np.linalg.eigvals(pos_model(7.5, 4.0, 60.0, 20.0, -bp)).real.max() > 0  # minus reading unstable
    assert all(np.linalg.eigvals(att_model(J[i], 144.0, 12.96, 40.0, -bo, 1.0)).real.max() > 0 for i in range(3))
    t_s = max([settling_time(lti_response(pos_model(7.5, 4.0, 60.0, 20.0, bp), [0, 0, 1.0], 1000)[:, 2])]
              + [settling_time(lti_response(att_model(J[i], 144.0, 12.96, 40.0, bo, 1.0), [0, 0, 1.0], 1000)[:, 2])
                 for i in range(3)])
    assert t_s < 0.3
    DF, DM = np.array([4.0, -3.0, 5.0]), np.array([0.3, -0.2, 0.1])
    gains = NDOBCGains(K_R=144.0, K_omega=12.96, beta_p=bp, beta_o=bo)
    ref = Hold(np.zeros(3), JointHold(hexa.arm.q_home))

    def go():  # from rest at hover: V_p, V_o start at |Delta_tilde|^2 / (2 beta)
        return run(hexa, NDOBC(hexa, gains, dt=DT), ref, 0.6, start_at(hexa),
                   dist=[ConstantWrench(force_W=DF, moment_B=DM)])

    res = go()
    V_p, V_o = lyapunov_p_o(res, hexa, DF, DM, beta_p=bp, beta_o=bo)
    for V in (V_p, V_o):
        assert V[-1] < 1e-2 * V[0] and np.diff(V).max() <= 1e-6 * V[0]  # slowest pole about -6.4 1/s
    assert within(res, "uav_Delta_p_hat", DF, 1.1 * t_s) and within(res, "uav_Delta_o_hat", DM, 1.1 * t_s)
    for name, est, D in (("position_observer_rate", "uav_Delta_p_hat", DF),
                         ("attitude_observer_rate", "uav_Delta_o_hat", DM)):
        with monkeypatch.context() as mp:
            flip_argument(mp, name, 1)  # -beta: the extraction's reading
            bad = go()
        assert not within(bad, est, D, 1.1 * t_s), name


# -- desired attitude: orthonormal, analytic rates equal finite differences --------------------------
def test_desired_attitude_rates_match_finite_differences_of_the_pure_function():
    # A(t), psi(t) smooth and known in closed form; one case exceeds the 35 deg tilt clip.
    def A_of(t, big):
        s = 40.0 if big else 8.0
        return (np.array([s * math.sin(1.3 * t), -s * math.cos(0.7 * t), 70.0 + 5.0 * math.sin(t)]),
                np.array([1.3 * s * math.cos(1.3 * t), 0.7 * s * math.sin(0.7 * t), 5.0 * math.cos(t)]),
                np.array([-1.69 * s * math.sin(1.3 * t), 0.49 * s * math.cos(0.7 * t), -5.0 * math.sin(t)]))

    def psi_of(t):
        return 0.4 * math.sin(0.9 * t), 0.36 * math.cos(0.9 * t), -0.324 * math.sin(0.9 * t)

    tan35 = math.tan(math.radians(35.0))
    h = 1e-4
    for big in (False, True):
        def at(t):
            A, Ad, Add = A_of(t, big)
            Ac, Acd, Acdd, active = laws.tilt_clip(A, Ad, Add, tan35, 7.0)
            R_d, w, wd, _ = laws.desired_attitude(Ac, Acd, Acdd, *psi_of(t), (1.0, 0.0, 0.0))
            return R_d, w, wd, active

        actives = []
        for t in np.linspace(0.0, 6.0, 25):
            R_d, w, wd, active = at(t)
            actives.append(active)
            assert np.abs(R_d.T @ R_d - np.eye(3)).max() < 1e-12 and abs(np.linalg.det(R_d) - 1) < 1e-12
            Rm, wm, _, _ = at(t - h)
            Rp, wp, _, _ = at(t + h)
            w_fd = so3_log(Rm.T @ Rp) / (2 * h)
            wd_fd = (wp - wm) / (2 * h)
            assert np.abs(w - w_fd).max() < 1e-6 * (1 + np.abs(w).max())
            assert np.abs(wd - wd_fd).max() < 1e-5 * (1 + np.abs(wd).max())
            b1c = np.array([math.cos(psi_of(t)[0]), math.sin(psi_of(t)[0]), 0.0])
            assert abs(R_d[:, 1] @ b1c) < 1e-12 and R_d[:, 0] @ b1c > 0  # heading in projection (24)
        assert any(actives) == big  # the clip's chain rule is exercised in the big case


def test_analytic_omega_d_matches_finite_differences_along_the_helix(octo):
    # Along the closed-loop run (octorotor, matched start), R_d from the states at each sample.
    _, outs = helix_run(octo, "ndobc")
    R_d = np.array([o.R_d for o in outs])
    w = np.array([o.w_d for o in outs])
    wd = np.array([o.w_d_dot for o in outs])
    assert np.abs(np.einsum("kji,kjl->kil", R_d, R_d) - np.eye(3)).max() < 1e-12
    w_fd = np.array([so3_log(R_d[k - 1].T @ R_d[k + 1]) / (2 * DT) for k in range(1, len(R_d) - 1)])
    wd_fd = (w[2:] - w[:-2]) / (2 * DT)
    assert np.abs(w).max() > 0.03 and np.abs(wd).max() > 0.3  # the test is not trivial
    err_w = np.abs(w[1:-1] - w_fd).max(axis=1) / np.abs(w).max()
    err_wd = np.abs(wd[1:-1] - wd_fd).max(axis=1) / np.abs(wd).max()
    # The start has w(0) = 0 against w_d(0) = 0.036 rad/s; in that transient the sampled loop
    # (f held over each period) differs from the continuous derivative by O(dt): about 1 %.
    assert err_w.max() < 0.02 and err_wd.max() < 0.02
    late = slice(500, None)  # t >= 0.5 s
    assert err_w[late].max() < 2e-4 and err_wd[late].max() < 2e-4


def test_omega_d_sampling_gap_is_first_order_in_dt(octo):
    # The transient gap above shrinks with the control period (so it is sampling, not the formula).
    gaps = []
    for dt in (1e-3, 1e-4):
        ref = Helix(JointHold(octo.arm.q_home))
        r0 = ref(0.0)
        ctrl = Recorder(NDOBC(octo, dt=dt))
        simulate(DecoupledPlant(octo), DecoupledController(ctrl, HoldArm(octo)), ref,
                 actuators=Actuators(octo, "ideal_wrench"), initial=start_at(octo, r0.p, r0.v),
                 sim=SimConfig(dt=dt, duration=0.006, ctrl_rate=1 / dt, log_rate=1 / dt))
        k = int(round(0.005 / dt))
        w = np.array([o.w_d for o in ctrl.outs[k - 1:k + 2]])
        gaps.append(abs(ctrl.outs[k].w_d_dot[0] - (w[2, 0] - w[0, 0]) / (2 * dt)))
    assert 5.0 < gaps[0] / gaps[1] < 20.0, gaps


class SineForce:
    name = "sine_force"

    def __init__(self, F, freq):
        self.F = np.array(F, float)
        self.w = 2 * math.pi * freq

    def reset(self, rng):
        pass

    def add_to(self, t, ctx, out):
        out.force_W = out.force_W + self.F * math.sin(self.w * t)


def test_analytic_omega_d_under_a_time_varying_force_spec_d2_gap(octo):
    # Spec D.2 drops Dp_hat_dot, Dp_hat_ddot and uses Dp_hat in place of Delta_p in a_hat, and says
    # the error "is absorbed by the attitude NDOB". Under a Table D-sized force (10 N at 0.25 Hz,
    # dist.uav_force y) that error exceeds w_d itself: k_v/m (12 1/s) times the observer's lag
    # Delta_tilde ~ Delta_dot / K_dp, over |A|. The attitude NDOB then reports a moment that is not
    # there and the attitude lags R_d by about a degree. `omega_d: numeric` has neither problem.
    stats = {}
    for mode in ("analytic", "numeric"):
        rec = Recorder(NDOBC(octo, NDOBCGains(omega_d=mode), dt=DT))
        res = run(octo, rec, Hold(np.zeros(3), JointHold(octo.arm.q_home)), 2.5, start_at(octo),
                  dist=[SineForce([0.0, 10.0, 0.0], 0.25)])
        assert res.status == "completed"
        R_d = np.array([o.R_d for o in rec.outs])
        w = np.array([o.w_d for o in rec.outs])
        w_fd = np.array([so3_log(R_d[k - 1].T @ R_d[k + 1]) / (2 * DT) for k in range(1, len(R_d) - 1)])
        late = res.t >= 1.0

        def rms(x):
            return float(np.sqrt(np.mean(np.sum(x * x, axis=1))))

        stats[mode] = (rms(w_fd[late[1:-1]]), rms((w[1:-1] - w_fd)[late[1:-1]]),
                       rms(col3(res, "uav_Delta_o_hat")[late]), math.degrees(rms(col3(res, "uav_e_R")[late])))
    rate, gap, Do, eR = stats["analytic"]
    assert gap > 0.8 * rate and Do > 0.3 and eR > 0.5  # measured: 0.24 vs 0.16 rad/s, 0.73 N m, 1.2 deg
    rate, gap, Do, eR = stats["numeric"]
    assert gap < 0.02 * rate and Do < 0.01 and eR < 0.05  # measured: 0.0008 rad/s, 0.0005 N m, 0.004 deg


def test_euler_attitude_target_rates_match_finite_differences():
    # Fully actuated target (D.2): R_d = R(eta_d), w_d = W eta_d_dot, w_d_dot = W eta_dd + W_dot eta_d.
    def eta(t):
        a = np.array([0.3, -0.2, 0.5])
        f = np.array([1.1, 0.8, 0.6])
        return a * np.sin(f * t), a * f * np.cos(f * t), -a * f * f * np.sin(f * t)

    h = 1e-5
    for t in np.linspace(0.0, 5.0, 11):
        R_d, w, wd = laws.attitude_from_euler(*eta(t))
        Rm, wm, _ = laws.attitude_from_euler(*eta(t - h))
        Rp, wp, _ = laws.attitude_from_euler(*eta(t + h))
        assert np.abs(w - so3_log(Rm.T @ Rp) / (2 * h)).max() < 1e-8
        assert np.abs(wd - (wp - wm) / (2 * h)).max() < 1e-7


@pytest.mark.parametrize("kind", ["geometric", "ndobc"])
def test_analytic_omega_d_at_fine_sampling_from_a_tilted_spinning_start(octo, kind):
    # Away from R = R_d the terms that vanish on the reference (e.g. A . R hat(w) e3 of step 3) matter.
    # Lee's law has no estimate, so steps 1-4 are exact: at 100 kHz the gap to differences of R_d is
    # the sampling one (~1e-5; 1e-6 at 1 MHz). NDOBC keeps a gap that does not shrink with dt (0.3 %
    # of w_d_dot here): the Delta_hat_p rates that D.2 neglects move in this transient.
    dt = 1e-5
    ref = Helix(JointHold(octo.arm.q_home))
    r0 = ref(0.0)
    ctrl = Recorder(Geometric(octo, dt=dt) if kind == "geometric" else NDOBC(octo, dt=dt))
    init = start_at(octo, r0.p + np.array([0.05, -0.03, 0.02]), r0.v, R=euler_zyx_to_R(0.3, -0.2, 0.1),
                    w=(0.5, -0.4, 0.3))
    simulate(DecoupledPlant(octo), DecoupledController(ctrl, HoldArm(octo)), ref,
             actuators=Actuators(octo, "ideal_wrench"), initial=init,
             sim=SimConfig(dt=dt, duration=0.003, ctrl_rate=1 / dt, log_rate=1 / dt))
    tol = 1e-4 if kind == "geometric" else 1e-2
    o = ctrl.outs
    for k in (100, 200):
        w_fd = so3_log(o[k - 1].R_d.T @ o[k + 1].R_d) / (2 * dt)
        wd_fd = (o[k + 1].w_d - o[k - 1].w_d) / (2 * dt)
        assert np.abs(o[k].w_d - w_fd).max() < tol * np.abs(o[k].w_d).max()
        assert np.abs(o[k].w_d_dot - wd_fd).max() < tol * np.abs(o[k].w_d_dot).max()
        assert np.abs(o[k].w_d).max() > 0.1 and np.abs(o[k].w_d_dot).max() > 1.0


def test_fully_actuated_holds_a_commanded_tilted_attitude(hexa):
    # P31: body force R^T A, attitude held to the reference's rpy; the position loop and its
    # observer are unaffected by the tilt (F_u = R f = A exactly).
    rpy = (0.08, -0.05)
    DF = np.array([4.0, -3.0, 5.0])
    res = run(hexa, NDOBC(hexa, dt=DT), Hold(np.zeros(3), JointHold(hexa.arm.q_home), rpy=rpy), 0.6,
              start_at(hexa), dist=[ConstantWrench(force_W=DF)])
    assert res.status == "completed"
    assert np.allclose([res["roll"][-1], res["pitch"][-1], res["yaw"][-1]], [*rpy, 0.0], atol=1e-4)
    assert within(res, "uav_Delta_p_hat", DF, force_settling())
    assert np.linalg.norm(pos_error(res)[-1]) < 2e-3


@pytest.mark.parametrize("name", ["octo", "hexa"])
def test_closed_loop_identities_at_random_states(name, request, rng):
    # Plug the command of one step into the model (C.1) with a known Delta and check the closed
    # loops the proofs use: fully actuated m e_dot = -k2 e + Delta_tilde_p (D.1), and for both
    # J e_w_dot = -K_R e_R - K_w e_w + Delta_tilde_o (D.3), with e_w_dot = w_dot + hat(w) R^T R_d w_d
    # - R^T R_d w_d_dot.
    pf = request.getfixturevalue(name)
    c = NDOBC(pf, dt=DT)
    P = c.P
    for _ in range(5):
        x = (rng.normal(size=3), rng.normal(size=3), euler_zyx_to_R(*rng.uniform(-0.3, 0.3, 3)), rng.normal(size=3))
        r = Helix(JointHold(pf.arm.q_home))(float(rng.uniform(0, 10)))
        rr = (r.p, r.v, r.a, r.j, r.s, r.psi, r.psi_d, r.psi_dd, r.rpy, r.rpy_d, r.rpy_dd)
        S = laws.uav_initial_state()._replace(started=True, y_p=rng.normal(size=3), y_o=rng.normal(size=3))
        f_B, M_B, _, o = laws.uav_step(P, S, x, (rng.normal(size=3), rng.normal(size=3)), rr)
        Dp, Do = rng.normal(size=3), rng.normal(size=3)
        p, v, R, w = x
        if pf.uav.fully_actuated:
            v_dot = (R @ f_B + Dp) / P.m - P.g * np.array([0.0, 0.0, 1.0])
            e = o.e_v + P.k1 * o.e_P
            assert np.allclose(P.m * (v_dot - r.a) + P.m * P.k1 * o.e_v, -P.k2 * e + (Dp - o.Dp_hat), atol=1e-9)
        w_dot = np.linalg.solve(P.J, M_B - np.cross(w, P.J @ w) + Do)
        RtRd = R.T @ o.R_d
        e_w_dot = w_dot + np.cross(w, RtRd @ o.w_d) - RtRd @ o.w_d_dot
        assert np.allclose(P.J @ e_w_dot, -P.K_R * o.e_R - P.K_w * o.e_w + (Do - o.Do_hat), atol=1e-9)


# -- the coupled plant: the paper's central claim -----------------------------------------------------
def coupled_hold(hexa, uav):
    js = JointSine(hexa.arm.q_home, math.radians(10.0), [12.0, 10.0, 8.0])  # Table D helix.arm
    from aeroarm.controllers.ndob_arm import NDOBArm

    return run(hexa, uav, Hold(np.zeros(3), js), 8.0, start_at(hexa), plant="coupled", actuators="rotors",
               arm=NDOBArm(hexa.arm, dt=DT))


def test_fully_actuated_ndobc_holds_position_on_the_coupled_plant(hexa):
    res = coupled_hold(hexa, NDOBC(hexa, dt=DT))
    assert res.status == "completed"
    err = np.linalg.norm(pos_error(res), axis=1)
    assert err[res.t >= 2.0].max() < 0.02
    assert res["saturated"].max() == 0.0
    # The observer took the arm's weight: about -m_arm g e3 (0.57 kg moving arm), inertial.
    assert math.isclose(res["uav_Delta_p_hat_3"][-1], -hexa.arm.moving_mass * G, rel_tol=0.05)


def test_geometric_sags_under_the_arm_weight_on_the_coupled_plant(hexa):
    # Without the observer the arm's weight (5.6 N) is met only by k_x = 240 N/m: about 2.3 cm low.
    res = coupled_hold(hexa, Geometric(hexa, dt=DT))
    err = np.linalg.norm(pos_error(res), axis=1)
    assert err[res.t >= 2.0].max() > 0.02


# -- reset ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("mode", ["analytic", "numeric"])
def test_reset_gives_identical_runs(octo, mode):
    ctrl = NDOBC(octo, NDOBCGains(omega_d=mode), dt=DT)
    ref = Helix(JointHold(octo.arm.q_home))
    dist = [ConstantWrench(force_W=(2.0, -1.0, 3.0), moment_B=(0.1, 0.05, -0.02))]
    a = run(octo, ctrl, ref, 0.3, start_at(octo), dist=dist)
    b = run(octo, ctrl, ref, 0.3, start_at(octo), dist=dist)
    assert a.columns.keys() == b.columns.keys()
    for k in a.columns:
        assert np.array_equal(a[k], b[k], equal_nan=True), k
    assert np.abs(a["uav_Delta_p_hat_1"]).max() > 0.1  # the state did evolve


def test_desired_frame_is_desired_attitude_without_the_rates(rng):
    # Option numeric builds R_d alone (its rates come from the log-difference): it must be the R_d
    # and b1d of the full construction exactly, the heading guard included.
    for k in range(200):
        A = rng.normal(size=3) + [0.0, 0.0, 60.0]
        psi = float(rng.uniform(-math.pi, math.pi))
        if k % 20 == 0:  # A along the heading: the guard takes the previous b1d
            A = np.array([math.cos(psi), math.sin(psi), 0.0]) * 50.0
        b1_prev = tuple(laws._cross((0.0, 0.0, 1.0), (math.cos(psi + 1.0), math.sin(psi + 1.0), 0.0)))
        R_full, _, _, b1_full = laws._desired_attitude(A, rng.normal(size=3), rng.normal(size=3), psi, 0.3, 0.1,
                                                      b1_prev)
        R_d, b1 = laws._desired_frame(A, psi, b1_prev)
        assert R_d == R_full and b1 == b1_full
