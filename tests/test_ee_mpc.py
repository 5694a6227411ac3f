"""The model-predictive end-effector arm controller ``ee_mpc`` (issue 13, second approach): its condensed QP
against the LQR it is built on, its first move against ee_first's in the unconstrained limit, tracking on a
hovering UAV, the torque bounds, its refusals and its run-time failure."""

import numpy as np
import pytest
import yaml

from aeroarm import _jit
from aeroarm.cli import main
from aeroarm.controllers.base import Measurement
from aeroarm.controllers.ee_first import EEFirstArm, EEFirstGains
from aeroarm.controllers.ee_mpc import EEMPCArm, EEMPCGains, condensed_axis, lqr_axis
from aeroarm.errors import ConfigError
from aeroarm.geometry import euler_zyx_to_R
from aeroarm.models.platform import PRESET_DIR, Platform
from aeroarm.references.base import Reference
from aeroarm.scenarios.build import load_and_build, run_built

DT = 1e-3


def _reference(q_d, qd_d=None, qdd_d=None, p=np.zeros(3), v=np.zeros(3), a=np.zeros(3), psi=0.0, psi_d=0.0):
    n = q_d.shape[0]
    z3 = np.zeros(3)
    qd_d = np.zeros(n) if qd_d is None else qd_d
    qdd_d = np.zeros(n) if qdd_d is None else qdd_d
    return Reference(p, v, a, z3, z3, psi, psi_d, 0.0, z3, z3, z3, q_d, qd_d, qdd_d)


def _meas(t, q, qd, tau, R=np.eye(3), w=np.zeros(3), p=np.zeros(3), v=np.zeros(3)):
    z3 = np.zeros(3)
    return Measurement(t, p.copy(), R.copy(), v.copy(), w.copy(), q.copy(), qd.copy(), z3, z3, tau.copy())


@pytest.mark.parametrize("N", [1, 3, 10])
def test_the_condensed_cost_gives_the_lqr_first_move(N):
    """(MPC 4) With the DARE's cost at the end, the unconstrained minimiser of the condensed per-axis cost
    starts with the LQR's move ``a_0 = -K x_0`` for any horizon; with ``terminal: stage`` and N = 1 it is the
    one-step closed form ``-(1 + B^T Q B)^-1 B^T Q A x_0``."""
    A, B, Q, P_f, K = lqr_axis(0.005, 8.1e5, 1800.0, 1.0)
    Hs, Fs, Phi, Gam = condensed_axis(N, A, B, Q, P_f)
    first = -np.linalg.solve(Hs, Fs)[0]  # a = -Hs^-1 Fs x_0
    np.testing.assert_allclose(first, -K, rtol=1e-9)
    # the prediction is the recursion x_{k+1} = A x_k + B a_k
    rng = np.random.default_rng(1)
    x0, a = rng.normal(size=2), rng.normal(size=N)
    x = x0.copy()
    for k in range(N):
        x = A @ x + B[:, 0] * a[k]
        np.testing.assert_allclose((Phi @ x0 + Gam @ a)[2 * k:2 * k + 2], x, rtol=1e-12, atol=1e-15)
    # (MPC 2) the one-step map is the kinematics of a constant acceleration over the step
    d, e0, ed0, acc = 0.005, 0.01, -0.3, 2.0
    np.testing.assert_allclose(A @ [e0, ed0] + B[:, 0] * acc, [e0 + d * ed0 + 0.5 * d * d * acc, ed0 + d * acc],
                               rtol=1e-14)
    # (MPC 4) as the step shrinks, the LQR's gain tends to the continuous-time one of the double integrator,
    # K_p = sqrt(q_pos), K_d = sqrt(q_vel + 2 sqrt(q_pos)) (900 and 60 with the defaults)
    K_c = lqr_axis(1e-5, 8.1e5, 1800.0, 1.0)[4]
    np.testing.assert_allclose(K_c, [900.0, 60.0], rtol=2e-3)
    Hs1, Fs1, _, _ = condensed_axis(1, A, B, Q, Q)
    closed = -(B.T @ Q @ A)[0] / (1.0 + (B.T @ Q @ B)[0, 0])
    np.testing.assert_allclose(-np.linalg.solve(Hs1, Fs1)[0], closed, rtol=1e-12)


def _moving_state(arm):
    """A tilted, turning, moving base, the joints off a moving reference: every term of the law is used."""
    q = arm.q_home + np.array([0.01, -0.008, 0.012])
    qd = np.array([0.15, 0.02, -0.05])
    R = euler_zyx_to_R(*np.radians([4.0, -3.0, 20.0]))
    w = np.array([0.2, -0.1, 0.15])
    ref = _reference(arm.q_home.copy(), np.array([0.1, 0.0, -0.1]), np.array([0.0, 0.2, 0.0]), p=np.array([0.01, 0, 0]),
                     v=np.array([0.4, 0.9, 0.0]), a=np.array([0.0, -0.5, 0.2]), psi=np.radians(20.0), psi_d=0.05)
    return q, qd, R, w, ref


@pytest.mark.parametrize("N, terminal", [(1, "lqr"), (8, "lqr"), (1, "stage")])
def test_first_move_is_ee_firsts_in_the_unconstrained_limit(octo, N, terminal):
    """No constraint active, ``r_joint`` -> 0, a 3-joint arm away from singularities: the QP's first move makes
    ``e''_0 = -K x_0`` (the LQR's gain, or the one-step closed form), which is ee_first's task law (EE 7) with
    ``K_p = K[0]``, ``K_d = K[1]``: the torques agree, at the first step and at later ones (observer and
    base-acceleration estimate running)."""
    arm = octo.arm
    step = 0.005
    mpc = EEMPCArm(arm, EEMPCGains(horizon=N, step=step, terminal=terminal, r_joint=1e-12, eps=1e-9), dt=DT)
    if terminal == "lqr":
        K = mpc.K_lqr
    else:  # (MPC 4) N = 1, terminal = stage: the closed form of the one-step problem
        A, B, Q, _, _ = lqr_axis(step, 8.1e5, 1800.0, 1.0)
        K = (B.T @ Q @ A)[0] / (1.0 + (B.T @ Q @ B)[0, 0])
    ee = EEFirstArm(arm, EEFirstGains(K_p=[K[0]] * 3, K_d=[K[1]] * 3), dt=DT)
    q, qd, R, w, ref = _moving_state(arm)
    tau = np.zeros(3)
    for k in range(3):
        m = _meas(k * DT, q + 0.001 * k, qd, tau, R=R, w=w + 0.01 * k, v=np.array([0.4, 0.9 + 0.002 * k, 0.0]))
        t_ee = ee.update(m.t, m, ref)
        t_mpc = mpc.update(m.t, m, ref)
        assert np.all(np.abs(t_mpc) < arm.tau_max)  # (the torque bounds are not active)
        np.testing.assert_allclose(t_mpc, t_ee, rtol=1e-6, atol=1e-9)
        assert mpc.log_values()["limit_slack"][0] < 1e-9
        tau = t_ee
    with pytest.raises(AssertionError):  # (the comparison can tell: another gain gives other torques)
        other = EEFirstArm(arm, EEFirstGains(K_p=[1.2 * K[0]] * 3, K_d=[K[1]] * 3), dt=DT)
        m = _meas(0.0, q, qd, np.zeros(3), R=R, w=w)
        mpc.reset()
        np.testing.assert_allclose(mpc.update(0.0, m, ref), other.update(0.0, m, ref), rtol=1e-6, atol=1e-9)


def _hover(arm, ctrl, q0, T=0.6, sub=10, rates=False):
    """The UAV hovering still at the origin (level), the arm started at ``q0`` with its exact fixed-base
    dynamics (semi-implicit Euler at DT / sub, the torques clipped at ``tau_max`` as the actuators do) under
    ``ctrl`` (zero-order hold at DT); the target ``fk(q_home)``. Returns the times, the EE error vectors (W) and
    the commanded torques (and with ``rates``, the joint rates too)."""
    n = arm.n
    q, qd, tau_app = q0.copy(), np.zeros(n), np.zeros(n)
    ref = _reference(arm.q_home.copy())
    target = arm.fk(arm.q_home)[0]
    ts, es, taus, qds = [], [], [], []
    for k in range(int(round(T / DT))):
        t = k * DT
        tau = np.asarray(ctrl.update(t, _meas(t, q, qd, tau_app), ref), dtype=float)
        ts.append(t)
        es.append(arm.fk(q)[0] - target)
        taus.append(tau)
        qds.append(qd.copy())
        tau_app = np.clip(tau, -arm.tau_max, arm.tau_max)
        for _ in range(sub):
            qdd = np.linalg.solve(arm.H(q), tau_app - arm.C(q, qd) @ qd - arm.G(q))
            qd = qd + (DT / sub) * qdd
            q = q + (DT / sub) * qd
    out = np.array(ts), np.array(es), np.array(taus)
    return out + (np.array(qds),) if rates else out


def test_hovering_ee_tracks_a_fixed_target_within_the_lqr_bound(octo):
    """Started 5 cm off, the EE error follows the LQR's closed loop per axis, ``x_{k+1} = (A - B K) x_k``
    at the control period (its move held one period; exact model, no disturbance): within 2 % of the initial
    error throughout, and below 1e-4 of it after 0.5 s."""
    arm = octo.arm
    q0 = arm.q_home + np.array([0.1, -0.08, 0.1])
    ctrl = EEMPCArm(arm, dt=DT)
    t, e, tau = _hover(arm, ctrl, q0)
    assert np.all(np.abs(tau) < arm.tau_max)  # (a case without active torque bounds)
    A, B, _, _, _ = lqr_axis(DT, 1.0, 1.0, 1.0)
    Acl = A - B @ ctrl.K_lqr[None, :]
    x = np.stack([e[0], np.zeros(3)])  # (e, e') per axis, the arm at rest
    pred = []
    for _ in t:
        pred.append(x[0].copy())
        x = Acl @ x
    pred = np.array(pred)
    e0 = np.linalg.norm(e[0])
    assert e0 > 0.04
    dev = np.linalg.norm(e - pred, axis=1).max()
    assert dev < 0.02 * e0, dev / e0
    assert np.linalg.norm(e[t >= 0.5], axis=1).max() < 1e-4 * e0


def _tight_platform(tmp_path, tau_max, qd_max_deg=None):
    data = yaml.safe_load((PRESET_DIR / "octo_s1000.yaml").read_text())
    data["arm"]["tau_max"] = [float(x) for x in tau_max]
    if qd_max_deg is not None:
        data["arm"]["qd_max"] = [float(qd_max_deg)] * 3
    f = tmp_path / f"octo_tight_{len(list(tmp_path.iterdir()))}.yaml"
    f.write_text(yaml.safe_dump(data))
    return Platform.from_file(f)


def test_the_torques_respect_a_tight_bound_that_the_unconstrained_law_exceeds(octo, tmp_path):
    """A torque limit just above gravity's: the commanded torques never leave it (MPC 6), while with a loose
    limit the same start asks several times more; the end effector still reaches its target."""
    tight = np.array([0.3, 1.3, 0.45])  # N m; gravity at q_home: [0, 1.04, 0.35]
    q0 = octo.arm.q_home + np.array([0.3, -0.2, 0.3])
    arm_t, arm_l = _tight_platform(tmp_path, tight).arm, _tight_platform(tmp_path, [100.0] * 3).arm
    _, _, tau_l = _hover(arm_l, EEMPCArm(arm_l, dt=DT), q0, T=0.3)
    assert np.any(np.abs(tau_l).max(axis=0) > 3.0 * tight)  # the unconstrained move asks far more
    t, e, tau_t = _hover(arm_t, EEMPCArm(arm_t, dt=DT), q0, T=1.5)
    assert np.all(np.abs(tau_t) <= tight * (1.0 + 1e-6)), np.abs(tau_t).max(axis=0)
    assert np.any(np.abs(tau_t).max(axis=0) > 0.99 * tight)  # the bound is used
    assert np.linalg.norm(e[t >= 1.2], axis=1).max() < 1e-3  # and the target reached


def test_the_joint_rates_respect_qd_max_hard_and_the_soft_slack_is_logged(tmp_path):
    """(MPC 7) The same start under a rate limit of 60 deg/s (torques loose): with ``limits: hard`` no joint
    rate leaves it (to the prediction's discretisation, 0.1 %), while with a loose limit the start takes the joints
    past 100 deg/s; with ``limits: soft`` and a cheap slack the limit is given up and the log says so."""
    loose = _tight_platform(tmp_path, [100.0] * 3, qd_max_deg=1e4).arm
    limited = _tight_platform(tmp_path, [100.0] * 3, qd_max_deg=60.0).arm
    q0 = loose.q_home + np.array([0.3, -0.21, 0.3])
    _, _, _, qd_l = _hover(loose, EEMPCArm(loose, dt=DT), q0, T=0.3, rates=True)
    assert np.degrees(np.abs(qd_l).max()) > 100.0
    t, e, _, qd_h = _hover(limited, EEMPCArm(limited, dt=DT), q0, T=0.6, rates=True)
    assert np.degrees(np.abs(qd_h).max()) <= 60.0 * 1.001, np.degrees(np.abs(qd_h).max(axis=0))
    assert np.linalg.norm(e[-1]) < 1e-4  # (and the target reached)
    soft = EEMPCArm(limited, EEMPCGains(limits="soft", limit_weight=1e4), dt=DT)
    slack = []
    step = soft.update

    def logged(t, m, r):
        tau = step(t, m, r)
        slack.append(soft.log_values()["limit_slack"][0])
        return tau

    soft.update = logged
    _, _, _, qd_s = _hover(limited, soft, q0, T=0.3, rates=True)
    assert np.degrees(np.abs(qd_s).max()) > 70.0 and max(slack) > 0.1


@pytest.mark.parametrize("key, value", [("horizon", 0), ("horizon", -3), ("step", 0), ("q_pos", -1), ("q_vel", 0),
                                        ("r_acc", 0), ("r_joint", -1e-4), ("limit_weight", 0)])
def test_bad_gains_name_their_field(tmp_path, capsys, key, value):
    with pytest.raises(ConfigError) as exc:
        load_and_build("helix_under_ee_mpc", [f"controller.arm_gains.{key}={value}"])
    assert exc.value.field.endswith(f": controller.arm_gains.{key}"), exc.value.field
    assert main(["run", "helix_under_ee_mpc", "--out", str(tmp_path / "r"), "--set",
                 f"controller.arm_gains.{key}={value}"]) == 2
    err = capsys.readouterr().err
    assert f"controller.arm_gains.{key}" in err and "Traceback" not in err
    assert not (tmp_path / "r").exists()


@pytest.mark.skipif(not _jit.ENABLED, reason="the compiled engine needs Numba (a dependency)")
def test_the_compiled_engine_refuses_it_naming_the_feature():
    with pytest.raises(ConfigError) as exc:
        load_and_build("helix_under_ee_mpc", ["sim.engine=compiled"])
    assert exc.value.field.endswith("sim.engine")
    assert "controller.arm 'ee_mpc'" in str(exc.value) and "sim.engine: python runs it" in str(exc.value)


def test_a_failed_solve_ends_the_run_with_a_status_and_message():
    """One OSQP iteration and no polishing: the first QP is not solved; the run ends there with status
    controller_error and the solver's status, not with a move from an unfinished solve."""
    b = load_and_build("helix_under_ee_mpc", ["sim.duration=0.05", "controller.arm_gains.max_iter=1",
                                              "controller.arm_gains.polish=false"])
    r = run_built(b)
    assert r.status == "controller_error"
    assert "OSQP ended 'maximum iterations reached'" in r.message and "ee_mpc" in r.message
    assert r.message.startswith("t = 0.000 s:")


def test_a_short_disturbed_helix_is_within_a_tenth_of_ndobc_and_repeats_bit_for_bit():
    """0.8 s of the library run: the end effector within a tenth of the NDOB arm's error on the same run, the
    QP solved each step without slack, and the same config giving the same log, bit for bit."""
    runs = [run_built(load_and_build("helix_under_ee_mpc", ["sim.duration=0.8", "sim.log_rate=100"])) for _ in range(2)]
    ndob = run_built(load_and_build("helix_under_ee_mpc", ["sim.duration=0.8", "sim.log_rate=100",
                                                           "controller.arm=ndob"]))
    r = runs[0]
    assert r.status == "completed", r.message

    def err(x):
        return np.sqrt(sum((x[f"ee_{c}"] - x[f"ref_ee_{c}"]) ** 2 for c in "xyz"))

    assert err(ndob).mean() > 0.01
    assert err(r).mean() < 0.1 * err(ndob).mean(), (err(r).mean(), err(ndob).mean())
    assert np.all(r["arm_limit_slack"] < 1e-6)
    assert list(r.columns) == list(runs[1].columns)
    assert all(r[k].tobytes() == runs[1][k].tobytes() for k in r.columns)
