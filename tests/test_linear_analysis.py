"""Closed-loop sensitivities (aeroarm.analysis.linear): algebraic identities with the pole rules of
Table D, and agreement with the nonlinear simulation (a sinusoid's steady amplitude, a torque
step's peak), with a plant heavier than the controllers' model."""

from __future__ import annotations

import numpy as np
import pytest

from aeroarm.analysis import linear as L
from aeroarm.scenarios.build import load_and_build, run_built

W = np.array([0.3, 1.0, 1.571, 3.0, 10.0])  # rad/s


def test_asmc_sensitivity_is_the_triple_pole_design():
    # Nominal plant: s Z(s) = m (s + p)^3 for the Table D rule, so e/D = s / (m (s + p)^3).
    m, p, lam = 7.5, 5.0, 3.0
    k_v, k_p, gamma = (x[0] for x in L_gains(m, p, lam))
    s = 1j * W
    assert np.allclose(L.asmc_sensitivity(W, m, m, lam, k_v, k_p, gamma), s / (m * (s + p) ** 3), rtol=1e-12)


def L_gains(m, p, lam):
    from aeroarm.controllers.laws_asmc import cubic_pole_gains
    return cubic_pole_gains(m, p, lam)


def test_ndob_sensitivity_has_the_d1_poles():
    # Nominal plant, beta = 0: e/D = s / ((s + k1)(m s + k2)(s + K)), poles -4, -8, -20 (Table D).
    m, k1, k2, K = 7.5, 4.0, 60.0, 20.0
    s = 1j * W
    G = L.ndob_sensitivity(W, m, m, k1, k2, K, 0.0)
    assert np.allclose(G, s / ((s + k1) * (m * s + k2) * (s + K)), rtol=1e-12)
    # beta adds beta (s + k1) to the characteristic polynomial
    G_b = L.ndob_sensitivity(W, m, m, k1, k2, K, 1.0)
    assert np.allclose(G_b, s / ((s + k1) * ((m * s + k2) * (s + K) + 1.0)), rtol=1e-12)


def test_mismatch_enters_as_the_extra_inertia():
    # I' = I + dI: the ASMC's s^3 coefficient becomes I' (dI s^2 on the plant side, nothing else).
    m, p, lam = 7.5, 5.0, 3.0
    k_v, k_p, gamma = (x[0] for x in L_gains(m, p, lam))
    s = 1j * W
    G = L.asmc_sensitivity(W, 1.2 * m, m, lam, k_v, k_p, gamma)
    assert np.allclose(G, s / (m * (s + p) ** 3 + 0.2 * m * s**3), rtol=1e-12)


def test_mean_abs_and_mean_norm_of_sinusoids():
    G = np.array([0.5 + 0.5j, 0.0, 0.0])
    amp = np.array([2.0, 1.0, 1.0])
    # one axis: mean |a sin| = 2 a / pi
    assert L.mean_norm_of_sinusoids(G, amp, [1.0, 1.0, 1.0], [0, 0, 0], duration=10.0, n=200001) == \
        pytest.approx(2 / np.pi * abs(G[0]) * 2.0, rel=1e-4)
    assert L.mean_abs_sinusoid(G, amp)[0] == pytest.approx(2 / np.pi * np.sqrt(0.5) * 2.0)


def _amplitude(t, x, f, t0):
    m = t >= t0
    w = 2 * np.pi * f
    A = np.column_stack([np.sin(w * t[m]), np.cos(w * t[m]), np.ones(m.sum())])
    c, *_ = np.linalg.lstsq(A, x[m], rcond=None)
    return float(np.hypot(c[0], c[1]))


def _hover(uav, arm, disturbance, duration, **extra):
    sc = {"platform": "hexa",
          "sim": {"plant": "decoupled", "actuator_model": "ideal_wrench", "duration": duration, "log_rate": 200},
          "reference": {"type": "hold"}, "controller": {"uav": uav, "arm": arm},
          "disturbances": [disturbance], "uncertainty": {"uav_mass": 1.2, "uav_inertia": 1.2, "arm_mass": 1.2}}
    sc.update(extra)
    b = load_and_build(sc)
    res = run_built(b)
    assert res.status == "completed", res.message
    return b, res


@pytest.mark.parametrize("uav", ["ndobc", "asmc"])
def test_position_sensitivity_predicts_the_simulated_amplitude(uav):
    F, f = 10.0, 0.25
    b, res = _hover(uav, "ndob", {"type": "sinusoid", "target": "uav_force", "amplitude": [F, 0.0, 0.0],
                                  "frequency_hz": [f, f, f]}, 10.0)
    G = L.uav_position_sensitivity(b.controller.uav, b.plant_platform.uav.mass, [2 * np.pi * f] * 3)[0]
    amp = _amplitude(res.t, res["p_x"] - res["ref_p_x"], f, 6.0)
    assert amp == pytest.approx(abs(G) * F, rel=0.03)


@pytest.mark.parametrize("uav", ["ndobc", "asmc"])
def test_attitude_sensitivity_predicts_the_simulated_amplitude(uav):
    M, f = 0.5, 0.5
    b, res = _hover(uav, "ndob", {"type": "sinusoid", "target": "uav_moment", "amplitude": [M, 0.0, 0.0],
                                  "frequency_hz": [f, f, f]}, 6.0)
    J = np.diag(b.plant_platform.uav.J)
    G = L.uav_attitude_sensitivity(b.controller.uav, np.diag(J), [2 * np.pi * f] * 3)[0]
    amp = _amplitude(res.t, res["roll"], f, 2.0)
    assert amp == pytest.approx(abs(G) * M, rel=0.05)


@pytest.mark.parametrize("arm", ["asmc", "ndob"])
def test_arm_step_response_predicts_the_simulated_peak(arm):
    d = np.array([0.0, 0.3, 1.0])  # N m, from t = 1 s
    b, res = _hover("ndobc", arm, {"type": "constant", "joint": d.tolist(), "t_start": 1.0}, 2.5,
                    sim={"plant": "decoupled", "actuator_model": "ideal_wrench", "duration": 2.5, "log_rate": 1000})
    ctrl = b.controller.arm
    q0 = b.plant_platform.arm.q_home
    Hp, Hn = b.plant_platform.arm.H(q0), ctrl.arm.H(q0)
    if arm == "asmc":
        sys = L.arm_asmc_linear(Hp, Hn, ctrl.lam, ctrl.k_v, ctrl.k_p, ctrl.gamma)
    else:
        P = ctrl.P
        sys = L.arm_ndob_linear(Hp, Hn, P.gamma, P.gamma_v, P.gamma_p, P.K_o)
    assert L.stable(sys)
    t = res.t
    m = t >= 1.0
    e3 = (res["q_3"] - res["ref_q_3"])[m]
    e3 = e3 - e3[0]
    pred = L.arm_step_response(sys, d, t[m] - 1.0)[:, 2]
    k = int(np.argmax(np.abs(pred)))
    assert np.max(np.abs(e3)) == pytest.approx(abs(pred[k]), rel=0.05)
    # the whole transient, not only its peak
    assert np.max(np.abs(e3 - pred)) < 0.1 * abs(pred[k])


def test_arm_step_response_stepping_equals_the_exponential_at_each_time():
    sys = L.arm_asmc_linear(np.diag([0.04, 0.05, 0.02]), np.diag([0.037, 0.042, 0.014]), [10.0] * 3,
                            [0.95, 1.1, 0.36], [9.5, 11.0, 3.5], [6.3, 7.3, 2.4])
    t = np.linspace(0.0, 1.0, 201)
    uniform = L.arm_step_response(sys, [0.0, 0.3, 1.0], t)
    t_odd = np.r_[t[:-1], 1.0 + 1e-3]  # not uniform: one exponential per time
    direct = L.arm_step_response(sys, [0.0, 0.3, 1.0], t_odd)
    assert np.allclose(uniform[:-1], direct[:-1], rtol=1e-9, atol=1e-12)
