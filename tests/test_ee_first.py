"""The end-effector-first arm controller ``ee_first`` (issue 13): its acceleration model on a moving
base, damped least squares, the null-space posture task, the moving-base torques, a short closed loop
against the paper's NDOB arm, and its refusals."""

import numpy as np
import pinocchio as pin
import pytest

from aeroarm import _jit

from aeroarm.controllers import laws_ee
from aeroarm.controllers.ee_first import EEFirstArm, EEFirstGains
from aeroarm.errors import ConfigError
from aeroarm.geometry import euler_zyx_to_R
from aeroarm.models.platform import Platform
from aeroarm.scenarios.build import load_and_build, run_built

from ._urdf import serial_urdf, urdf_platform


def _random_state(model, rng):
    """A configuration, velocity and acceleration of a free-flyer + arm model (unit quaternion)."""
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    q[3:7] /= np.linalg.norm(q[3:7])
    v = rng.uniform(-1.0, 1.0, model.nv)
    a = rng.uniform(-3.0, 3.0, model.nv)
    return q, v, a


def _ee_world_velocity(model, data, frame, q, v):
    pin.forwardKinematics(model, data, q, v)
    return pin.getFrameVelocity(model, data, frame, pin.LOCAL_WORLD_ALIGNED).linear.copy()


def test_ee_acceleration_on_a_moving_base_matches_finite_differences(octo, rng):
    """(EE 2-3) against Pinocchio's floating-base model of the platform (UAV free flyer + arm): the
    central difference of the EE's world velocity along the motion, and Pinocchio's classical
    acceleration of the EE frame."""
    model, info = octo.coupled_model()
    data = model.createData()
    ctrl = EEFirstArm(octo.arm, dt=0.001)
    h = 1e-6
    for _ in range(5):
        q, v, a = _random_state(model, rng)
        vp = _ee_world_velocity(model, data, info.ee_frame, pin.integrate(model, q, h * v), v + h * a)
        vm = _ee_world_velocity(model, data, info.ee_frame, pin.integrate(model, q, -h * v), v - h * a)
        fd = (vp - vm) / (2 * h)
        pin.forwardKinematics(model, data, q, v, a)
        exact = pin.getFrameClassicalAcceleration(model, data, info.ee_frame, pin.LOCAL_WORLD_ALIGNED).linear
        # the law's inputs: base pose, twist and classical acceleration of its origin; the arm's joints
        R = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
        v_lin_B, w_B = v[:3], v[3:6]
        a_W = R @ (a[:3] + np.cross(w_B, v_lin_B))  # classical = spatial + w x v (body twist)
        wd_B = a[3:6]
        qa, qda, qdda = q[7:], v[6:], a[6:]
        r_B, J_B, drift_B, rd_B = ctrl.ee_kinematics(qa, qda)
        np.testing.assert_allclose(rd_B, J_B @ qda, atol=1e-12)
        ours = laws_ee.point_acceleration(R, w_B, wd_B, a_W, r_B, J_B @ qda, drift_B, J_B @ qdda)
        np.testing.assert_allclose(ours, exact, atol=1e-9)
        np.testing.assert_allclose(ours, fd, atol=2e-5)
        # and the velocity (EE 1)
        v_W = R @ v_lin_B
        np.testing.assert_allclose(laws_ee.point_velocity(R, w_B, v_W, r_B, J_B @ qda),
                                   _ee_world_velocity(model, data, info.ee_frame, q, v), atol=1e-12)


def test_target_motion_is_the_derivative_of_the_e2_target(octo):
    """(EE 4): the velocity and acceleration of ``P_d + R_z(psi_d) fk(q_d)`` along a smooth path, against
    central differences of the target itself."""
    ctrl = EEFirstArm(octo.arm, dt=0.001)
    q0 = octo.arm.q_home

    def path(t):
        P = np.array([0.4 * t, np.sin(t), 0.3 * t * t])
        Pd = np.array([0.4, np.cos(t), 0.6 * t])
        Pdd = np.array([0.0, -np.sin(t), 0.6])
        psi, psid, psidd = 0.5 * np.sin(2 * t), np.cos(2 * t), -2 * np.sin(2 * t)
        qd = q0 + 0.3 * np.sin(3 * t) * np.array([1.0, -1.0, 0.5])
        qdd = 0.9 * np.cos(3 * t) * np.array([1.0, -1.0, 0.5])
        qddd = -2.7 * np.sin(3 * t) * np.array([1.0, -1.0, 0.5])
        r, _, acc, vel = ctrl.ee_kinematics(qd, qdd, qddd)
        return laws_ee.ee_target_motion(P, Pd, Pdd, psi, psid, psidd, r, vel, acc)

    h = 1e-5
    for t in (0.1, 0.7, 1.3):
        p, v, a = path(t)
        pp, vp, _ = path(t + h)
        pm, vm, _ = path(t - h)
        np.testing.assert_allclose(v, (pp - pm) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(a, (vp - vm) / (2 * h), atol=1e-6)


def test_dls_is_the_exact_solve_when_well_conditioned_and_bounded_and_flagged_at_a_singularity(octo):
    arm = octo.arm
    ctrl = EEFirstArm(arm, dt=0.001)
    sigma_eps, lam_max = ctrl.P.sigma_eps, ctrl.P.lam_max
    b = np.array([0.3, -0.2, 0.5])
    # well conditioned (q_home): no damping, J# b is J^-1 b
    _, J, _, _ = ctrl.ee_kinematics(arm.q_home, np.zeros(3))
    Jp, lam2, smin = laws_ee.dls_inverse(J, sigma_eps, lam_max)
    assert smin > sigma_eps and lam2 == 0.0
    np.testing.assert_allclose(Jp @ b, np.linalg.solve(J, b), rtol=1e-12, atol=1e-12)
    # singular: the arm stretched (q3 = 0) -> J has rank 2
    q_sing = np.array([0.0, np.radians(-45.0), 0.0])
    _, Js, _, _ = ctrl.ee_kinematics(q_sing, np.zeros(3))
    assert np.linalg.svd(Js, compute_uv=False)[-1] < 1e-12
    Jp, lam2, smin = laws_ee.dls_inverse(Js, sigma_eps, lam_max)
    assert lam2 == pytest.approx(lam_max ** 2, rel=1e-9)
    # |J# b| <= |b| / (2 lambda) for any b: bounded however large the demanded motion along the lost axis
    for d in np.eye(3):
        assert np.linalg.norm(Jp @ (100.0 * d)) <= 100.0 / (2 * np.sqrt(lam2)) * (1 + 1e-9)
    # the damping grows continuously from 0 as sigma_min falls below sigma_eps
    q_near = np.array([0.0, np.radians(-45.0), 0.03])
    _, Jn, _, _ = ctrl.ee_kinematics(q_near, np.zeros(3))
    _, lam2n, sminn = laws_ee.dls_inverse(Jn, sigma_eps, lam_max)
    assert 0.0 < sminn < sigma_eps and 0.0 < lam2n < lam_max ** 2


def _measurement(q, qd, R=np.eye(3), w=np.zeros(3), v=np.zeros(3), p=np.zeros(3), tau=None):
    from aeroarm.controllers.base import Measurement
    n = q.shape[0]
    return Measurement(0.0, p, R, v, w, q, qd, np.zeros(3), np.zeros(3), np.zeros(n) if tau is None else tau)


def _reference(q_d, p=np.zeros(3)):
    from aeroarm.references.base import Reference
    n = q_d.shape[0]
    z3 = np.zeros(3)
    return Reference(p, z3, z3, z3, z3, 0.0, 0.0, 0.0, z3, z3, z3, q_d, np.zeros(n), np.zeros(n))


def test_torques_stay_bounded_and_the_log_says_so_at_a_singular_pose(octo):
    """The arm stretched and the target beyond its reach: the DLS damping acts, is logged, and the
    torques stay within what the arm can give (no blow-up)."""
    arm = octo.arm
    ctrl = EEFirstArm(arm, dt=0.001)
    q_sing = np.array([0.0, np.radians(-45.0), 0.0])
    far = _reference(q_sing, p=np.array([0.5, 0.0, 0.0]))  # 0.5 m further along the stretched arm
    tau = ctrl.update(0.0, _measurement(q_sing, np.zeros(3)), far)
    logged = ctrl.log_values()
    assert logged["singular"][0] == 1.0 and logged["damping"][0] > 0.0
    assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) < 10 * arm.tau_max)
    # the same demand at a regular pose is solved exactly (no damping logged)
    ctrl.reset()
    ctrl.update(0.0, _measurement(arm.q_home, np.zeros(3)), _reference(arm.q_home, p=np.array([0.01, 0, 0])))
    assert ctrl.log_values()["singular"][0] == 0.0 and ctrl.log_values()["damping"][0] == 0.0


def _four_joint_arm(tmp_path):
    # (the EE 0.15 m past the last joint, so that all four joints move it: a redundant arm)
    f = urdf_platform(tmp_path, serial_urdf(4), q_home=[10.0, 30.0, -50.0, 40.0],
                      tool={"offset": {"position": [0.15, 0.0, 0.0]}})
    return Platform.from_file(f)


def test_posture_task_of_a_redundant_arm_leaves_the_ee_task_unchanged(tmp_path):
    """4 joints, a 3-D task: the posture (another joint target, other gains) changes ``qdd`` only in
    the null space of ``J_p``: ``J_p qdd`` is the same, and ``J_p N = 0``."""
    platform = _four_joint_arm(tmp_path)
    arm = platform.arm
    assert arm.n == 4
    q = arm.q_home + np.array([0.05, -0.03, 0.02, 0.04])
    qd = np.array([0.1, -0.2, 0.15, 0.05])
    R = euler_zyx_to_R(0.1, -0.05, 0.3)
    w = np.array([0.2, -0.1, 0.05])
    # the law with two posture targets (and rates), all else equal
    ctrl = EEFirstArm(arm, dt=0.001)
    r_B, J_B, drift_B, _ = ctrl.ee_kinematics(q, qd)
    H = arm.H(q)
    h = ctrl.bias_torques(q, qd, R, w, np.zeros(3), np.zeros(3))
    args = (np.zeros(3), np.zeros(3), np.zeros(3), R, np.zeros(3), w, q, qd, r_B, J_B, drift_B, H, h,
            np.array([0.5, 0.0, -0.3]), np.zeros(3), np.zeros(3))
    S0 = laws_ee.ee_initial_state(4)
    qdds = []
    for post, qd_post in ((arm.q_home, np.zeros(4)), (arm.q_home + np.array([0.3, -0.4, 0.5, -0.2]), np.ones(4))):
        _, _, out = laws_ee.ee_first_step(ctrl.P, S0, *args, post, qd_post, np.zeros(4), np.zeros(4))
        qdds.append(out.qdd)
    assert np.linalg.norm(qdds[0] - qdds[1]) > 0.1  # the posture does act on the joints ...
    np.testing.assert_allclose(J_B @ qdds[0], J_B @ qdds[1], atol=1e-10)  # ... and not on the EE
    Jp, lam2, _ = laws_ee.dls_inverse(J_B, ctrl.P.sigma_eps, ctrl.P.lam_max)
    assert lam2 == 0.0
    np.testing.assert_allclose(J_B @ (np.eye(4) - Jp @ J_B), 0.0, atol=1e-12)


def test_joint_limit_push_acts_only_inside_the_band():
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    margin = np.array([0.2, 0.2])
    out = laws_ee.limit_accel(np.array([0.9, 0.0]), np.array([0.5, 0.5]), lo, hi, margin, 100.0)
    assert out[0] < -10.0 + 1e-12 and out[1] == 0.0  # -100 * 0.1 - 20 * 0.5
    out = laws_ee.limit_accel(np.array([-0.95, 0.79]), np.array([-0.1, 0.0]), lo, hi, margin, 100.0)
    assert out[0] > 15.0 and out[1] == 0.0


def test_moving_base_torques_reduce_to_the_fixed_base_model_and_add_the_base_motion(octo, rng):
    """``h`` (EE 9): with the base at rest it is ``C qd + G(q, R)``; with the base accelerating it
    matches the floating-base platform model's RNEA of the arm joints."""
    arm = octo.arm
    ctrl = EEFirstArm(arm, dt=0.001)
    q = arm.q_home + rng.uniform(-0.3, 0.3, 3)
    qd = rng.uniform(-1.0, 1.0, 3)
    R = euler_zyx_to_R(0.2, -0.1, 0.7)
    np.testing.assert_allclose(ctrl.bias_torques(q, qd, R, np.zeros(3), np.zeros(3), np.zeros(3)),
                               arm.C(q, qd) @ qd + arm.G(q, R), atol=1e-12)
    w, wd, a_W = np.array([0.3, -0.2, 0.4]), np.array([1.0, 2.0, -0.5]), np.array([1.5, -0.7, 2.0])
    model, _ = octo.coupled_model()
    data = model.createData()
    qf = np.concatenate([np.zeros(3), pin.Quaternion(R).coeffs(), q])
    vf = np.concatenate([np.zeros(3), w, qd])
    af = np.concatenate([R.T @ a_W, wd, np.zeros(3)])
    ref = pin.rnea(model, data, qf, vf, af)[6:]
    h = ctrl.bias_torques(q, qd, R, w, a_W, wd)
    np.testing.assert_allclose(h, ref, atol=1e-12)
    assert np.linalg.norm(h - (arm.C(q, qd) @ qd + arm.G(q, R))) > 0.05  # the base motion matters


def test_observed_base_acceleration_is_the_filtered_difference():
    v0, v1 = np.array([0.0, 1.0, 2.0]), np.array([0.01, 1.0, 1.98])
    w0, w1 = np.zeros(3), np.array([0.0, 0.002, 0.0])
    a, wd = laws_ee.base_accel_estimate(laws_ee.BASE_OBSERVED, 0.5, 0.001, True, v0, w0, np.zeros(3),
                                        np.zeros(3), v1, w1, np.ones(3))
    np.testing.assert_allclose(a, 0.5 * (v1 - v0) / 0.001)
    np.testing.assert_allclose(wd, 0.5 * (w1 - w0) / 0.001)
    a, wd = laws_ee.base_accel_estimate(laws_ee.BASE_COMMANDED, 0.5, 0.001, True, v0, w0, np.zeros(3),
                                        np.zeros(3), v1, w1, np.ones(3))
    np.testing.assert_array_equal(a, np.ones(3))
    np.testing.assert_array_equal(wd, np.zeros(3))


def _ee_errors(name, duration, plant, **sets):
    overrides = [f"sim.duration={duration}", f"sim.plant={plant}", "sim.engine=python", "sim.log_rate=100"]
    overrides += [f"{k}={v}" for k, v in sets.items()]
    b = load_and_build(name, overrides)
    r = run_built(b)
    assert r.status == "completed", r.message
    e = np.sqrt(sum((r[f"ee_{c}"] - r[f"ref_ee_{c}"]) ** 2 for c in "xyz"))
    return e, r


@pytest.mark.parametrize("plant", ["decoupled", "coupled"])
def test_short_closed_loop_ee_error_is_a_tenth_of_ndobc(plant):
    """1.5 s of the disturbed helix (the paper's disturbances and uncertainty): the end effector of
    ``ee_first`` is within a tenth of the NDOB arm's mean error on the same run (today about 1/40)."""
    e_ee, r = _ee_errors("helix_under_ee_first", 1.5, plant)
    e_ndob, _ = _ee_errors("helix_under_ee_first", 1.5, plant, **{"controller.arm": "ndob"})
    assert e_ndob.mean() > 0.02  # the NDOB arm leaves the tilt's swing: centimetres
    assert e_ee.mean() < 0.1 * e_ndob.mean(), (e_ee.mean(), e_ndob.mean())
    assert e_ee[r.t >= 0.5].max() < 0.005  # after the start: millimetres
    assert np.all(r["arm_singular"] == 0.0)  # the helix stays away from the arm's singularities


@pytest.mark.skipif(not _jit.ENABLED, reason="the compiled engine needs Numba (a dependency)")
@pytest.mark.parametrize("plant", ["decoupled", "coupled"])
@pytest.mark.parametrize("name, duration", [("helix_under_ee_first", 1.5), ("hover_sampling_under_ee_first", 12.5)])
def test_ee_first_runs_agree_between_engines(name, duration, plant):
    """``ee_first`` in the compiled loop: every log column of the library runs (the disturbed helix; hover
    sampling through the gust and the grasp) within the engines' tolerance of the Python engine's, the
    same status and message (this run was refused by the compiled engine before). The helix's 1.5 s is held to
    the shortened runs' tolerance; hover sampling's 12.5 s, through the gust, the grasp and the branch's contact
    (which amplify a rounding difference: measured 1.9e-11 once the compiled arm's C took its products in
    another order), to the whole runs' tolerance."""
    from .test_engine import TOL, TOL_WHOLE, both, worst_column
    c, p = both(name, [f"sim.plant={plant}", f"sim.duration={duration}", "sim.log_rate=100"])
    assert (c.status, c.message) == (p.status, p.message)
    assert any(k.startswith("arm_e_ee") for k in c.columns) and "arm_a_base_3" in c.columns
    worst, col = worst_column(c, p)
    assert worst < (TOL if duration < 5.0 else TOL_WHOLE), (col, worst)


@pytest.mark.slow
@pytest.mark.skipif(not _jit.ENABLED, reason="the compiled engine needs Numba (a dependency)")
@pytest.mark.parametrize("plant", ["decoupled", "coupled"])
@pytest.mark.parametrize("name", ["helix_under_ee_first", "hover_sampling_under_ee_first"])
def test_whole_ee_first_runs_agree_between_engines(name, plant):
    from .test_engine import TOL_WHOLE, both, worst_column
    c, p = both(name, [f"sim.plant={plant}", "sim.log_rate=100"])
    assert (c.status, c.message) == (p.status, p.message)
    worst, col = worst_column(c, p)
    assert worst < TOL_WHOLE, (col, worst)


@pytest.mark.skipif(not _jit.ENABLED, reason="the compiled engine needs Numba (a dependency)")
@pytest.mark.parametrize("gains", [
    {"controller.arm_gains.base_dynamics": "false", "controller.arm_gains.base_accel": "commanded"},
    {"controller.arm_gains.observer": "false", "controller.arm_gains.base_accel": "none"},
    {"controller.arm_gains.sigma_eps": "0.5"},  # damped throughout: the DLS branch and its log
])
def test_ee_first_options_agree_between_engines(gains):
    from .test_engine import TOL, both, worst_column
    c, p = both("helix_under_ee_first", ["sim.plant=coupled", "sim.duration=0.5", "sim.log_rate=100",
                                         *(f"{k}={v}" for k, v in gains.items())])
    assert (c.status, c.message) == (p.status, p.message)
    if "controller.arm_gains.sigma_eps" in gains:
        assert np.all(c["arm_singular"] == 1.0)
    worst, col = worst_column(c, p)
    assert worst < TOL, (col, worst)


def test_the_packed_step_gives_the_python_controller_numbers(octo, rng):
    """:func:`laws_ee.ee_first_packed` (the compiled loop's step, here called from Python) on the flat model
    gives what :meth:`EEFirstArm.update` gives with Pinocchio, step after step, with each option of the
    model terms: the torques and every logged value."""
    from types import SimpleNamespace
    from aeroarm.controllers.base import Measurement
    from aeroarm.dynamics.algorithms import joint_space_terms
    from aeroarm.dynamics.flat import flatten
    arm = octo.arm
    n = arm.n
    fm = flatten(arm.model)
    for gains in (EEFirstGains(), EEFirstGains(base_dynamics=False, base_accel="commanded"),
                  EEFirstGains(observer=False, base_accel="none")):
        ctrl = EEFirstArm(arm, gains, dt=0.001)
        bm = flatten(ctrl._fmodel) if gains.base_dynamics else None
        bji = bm.joint_int if bm else np.zeros((0, fm.joint_int.shape[1]), dtype=np.int64)
        bjf = bm.joint_float if bm else np.zeros((0, fm.joint_float.shape[1]))
        P, S = ctrl.packed()
        out, log = np.zeros(laws_ee.EE_OUT.size(n)), np.zeros(laws_ee.EE_LOG.size(n))
        work = laws_ee.ee_work(n, fm.joint_int.shape[0], bji.shape[0])
        for _ in range(4):
            q, qd = arm.q_home + rng.uniform(-0.3, 0.3, n), rng.uniform(-1.0, 1.0, n)
            R = euler_zyx_to_R(*rng.uniform(-0.3, 0.3, 3))
            p, v, w, tau_app = (rng.uniform(-1.0, 1.0, k) for k in (3, 3, 3, n))
            ref = SimpleNamespace(p=rng.uniform(-1, 1, 3), v=rng.uniform(-1, 1, 3), a=rng.uniform(-1, 1, 3), psi=0.3,
                                  psi_d=0.1, psi_dd=-0.2, q=arm.q_home + 0.1, qd=rng.uniform(-1, 1, n),
                                  qdd=rng.uniform(-1, 1, n))
            tau = ctrl.update(0.0, Measurement(0.0, p, R, v, w, q, qd, np.zeros(3), np.zeros(3), tau_app), ref)
            g_B = -arm.g * R[2]
            H, C, G = np.empty((n, n)), np.empty((n, n)), np.empty(n)
            joint_space_terms(fm.joint_int, fm.joint_float, q, qd, g_B, H, C, G)
            laws_ee.ee_first_packed(P, S, out, log, fm.joint_int, fm.joint_float, fm.frame_joint, fm.frame_float, bji,
                                    bjf, work, H, C, G, g_B, p, R, v, w, q, qd, ref.p, ref.v, ref.a, ref.psi, ref.psi_d,
                                    ref.psi_dd, ref.q, ref.qd, ref.qdd, tau_app)
            np.testing.assert_allclose(out[:n], tau, rtol=1e-12, atol=1e-11)
            logged = np.concatenate([np.atleast_1d(x) for x in ctrl.log_values().values()])
            np.testing.assert_allclose(log, logged, rtol=1e-12, atol=1e-11)
            np.testing.assert_allclose(laws_ee.EE_STATE.unpack(S, n).y, ctrl._S.y, rtol=1e-12, atol=1e-11)


def test_flat_frame_acceleration_is_pinocchios_classical_acceleration(octo, rng):
    from aeroarm.dynamics.flat import flatten
    arm = octo.arm
    fm = flatten(arm.model)
    ctrl = EEFirstArm(arm, dt=0.001)
    nj = fm.joint_int.shape[0]
    work = laws_ee.ee_work(arm.n, nj, 0)[-1]
    out = np.empty(3)
    for _ in range(5):
        q, qd, qdd = (rng.uniform(-1.5, 1.5, arm.n) for _ in range(3))
        laws_ee.frame_acceleration_into(fm.joint_int, fm.joint_float, fm.frame_joint, fm.frame_float, q, qd, qdd,
                                        arm.ee_frame, work, out)
        np.testing.assert_allclose(out, ctrl.ee_kinematics(q, qd, qdd)[2], rtol=1e-12, atol=1e-12)


def test_an_arm_with_too_few_joints_is_refused(tmp_path):
    f = urdf_platform(tmp_path, serial_urdf(2))
    with pytest.raises(ConfigError) as exc:
        load_and_build({"platform": str(f), "sim": {"duration": 0.01, "engine": "python"},
                        "controller": {"uav": "ndobc", "arm": "ee_first"}})
    assert exc.value.field.endswith(": controller.arm") and "3 joints" in str(exc.value)


def test_bad_gains_name_their_field():
    with pytest.raises(ConfigError) as exc:
        load_and_build("helix_under_ee_first", ["controller.arm_gains.omega_task=-1"])
    assert exc.value.field.endswith(": controller.arm_gains.omega_task")
    with pytest.raises(ConfigError) as exc:
        load_and_build("helix_under_ee_first", ["controller.arm_gains.omega_o=400"])
    assert exc.value.field.endswith(": controller.arm_gains.omega_o")


@pytest.mark.skipif(not _jit.ENABLED, reason="the compiled kernels need Numba (a dependency)")
def test_the_law_compiles_with_numba_and_gives_the_python_numbers(octo):
    """The law is written for the compiled engine: Numba compiles :func:`ee_first_step` and
    :func:`base_accel_estimate` as they are (nopython) and they give the Python path's numbers."""
    import numba
    arm = octo.arm
    ctrl = EEFirstArm(arm, dt=0.001)
    q = arm.q_home + 0.1
    qd = np.array([0.3, -0.5, 0.8])
    R = euler_zyx_to_R(0.1, -0.2, 0.4)
    w = np.array([0.1, 0.2, -0.1])
    r_B, J_B, drift_B, _ = ctrl.ee_kinematics(q, qd)
    H = arm.H(q)
    h = ctrl.bias_torques(q, qd, R, w, np.zeros(3), np.zeros(3))
    S = laws_ee.ee_initial_state(3)._replace(started=True, y=np.array([0.01, -0.02, 0.03]))
    args = (np.array([0.1, 0.0, 0.3]), np.array([0.0, 0.1, 0.0]), np.zeros(3), R, np.zeros(3), w, q, qd, r_B, J_B,
            drift_B, H, h, np.array([0.6, 0.0, -0.3]), np.zeros(3), np.zeros(3), arm.q_home, np.zeros(3), np.zeros(3),
            np.array([0.1, 0.2, 0.3]))
    tau_c, S_c, o_c = numba.njit(laws_ee.ee_first_step)(ctrl.P, S, *args)
    tau_p, S_p, o_p = laws_ee.ee_first_step(ctrl.P, S, *args)
    np.testing.assert_allclose(tau_c, tau_p, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(o_c.qdd, o_p.qdd, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(S_c.y, S_p.y, rtol=1e-12, atol=1e-12)
    est = (laws_ee.BASE_OBSERVED, 0.2, 0.001, True, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3),
           np.array([1e-3, 0.0, 2e-3]), np.array([0.0, 1e-3, 0.0]), np.ones(3))
    for x, y in zip(numba.njit(laws_ee.base_accel_estimate)(*est), laws_ee.base_accel_estimate(*est)):
        np.testing.assert_allclose(x, y, rtol=1e-12)


def _octo_with_four_joint_arm(tmp_path, q_home):
    """The octorotor with a 4-joint URDF arm (z, y, y, y axes; limits +-1.5 rad) whose EE is 0.15 m past
    the last joint."""
    import yaml
    from aeroarm.models.platform import PRESET_DIR
    (tmp_path / "arm.urdf").write_text(serial_urdf(4))
    d = yaml.safe_load((PRESET_DIR / "octo_s1000.yaml").read_text())
    d["arm"] = {"urdf": "arm.urdf", "mount": {"position": [0.1, 0.0, -0.2]}, "q_home": list(q_home),
                "tau_max": [5.0] * 4, "tool": {"offset": {"position": [0.15, 0.0, 0.0]}}}
    f = tmp_path / "octo4.yaml"
    f.write_text(yaml.safe_dump(d))
    return f


def _four_joint_helix(f, arm, **sets):
    overrides = [f"platform={f}", "sim.duration=1.5", "sim.log_rate=100", "reference.arm_amplitude=[5,5,5,5]",
                 "reference.arm_period=[12,10,8,9]", "disturbances.2.amplitude=[0.2,0.4,0.15,0.1]",
                 "disturbances.2.frequency_hz=[0.5,0.8,1.0,0.7]", f"controller.arm={arm}"]
    r = run_built(load_and_build("helix_under_ee_first", overrides + [f"{k}={v}" for k, v in sets.items()]))
    assert r.status == "completed", r.message
    e = np.sqrt(sum((r[f"ee_{c}"] - r[f"ref_ee_{c}"]) ** 2 for c in "xyz"))
    return e, np.column_stack([r[f"q_{i}"] for i in range(1, 5)]), r


def test_a_redundant_arm_tracks_the_ee_and_its_posture_keeps_the_joints_off_their_limits(tmp_path):
    """The disturbed helix with a 4-joint arm: the EE error is a tenth of the NDOB arm's or less; and
    with the last joint's home (= posture target) inside the band near its limit, the limit push keeps it
    off its limit while the EE stays on target (without the band the task drives it to its limit)."""
    f = _octo_with_four_joint_arm(tmp_path, [0.0, 30.0, -60.0, 40.0])
    e_ee, q, r = _four_joint_helix(f, "ee_first")
    e_ndob, _, _ = _four_joint_helix(f, "ndob")
    assert e_ee.mean() < 0.1 * e_ndob.mean(), (e_ee.mean(), e_ndob.mean())
    assert np.all(np.abs(q) < 1.5)
    # the last joint at 80 deg: inside the 10 % band (0.3 rad) below its 1.5 rad limit
    f = _octo_with_four_joint_arm(tmp_path, [0.0, 30.0, -60.0, 80.0])
    assert np.radians(80.0) > 1.5 - 0.1 * 3.0
    e_lim, q_lim, r = _four_joint_helix(f, "ee_first")
    assert q_lim[:, 3].max() < 1.5 - 0.1  # held at least 0.1 rad off the limit (today 1.40 rad at most)
    assert e_lim[r.t >= 0.5].max() < 0.005
    _, q_free, _ = _four_joint_helix(f, "ee_first", **{"controller.arm_gains.limit_margin": 1e-6})
    assert q_free[:, 3].max() > q_lim[:, 3].max() + 0.1  # without the band: to its limit (today 1.57 rad)


def test_check_reports_the_ee_task_poles_and_refuses_a_short_arm(octo, tmp_path):
    from aeroarm.controllers.gain_report import default_gains_lines
    text = "\n".join(default_gains_lines(octo))
    assert "ee_first task: K_p = 900 1/s^2, K_d = 60 1/s; poles -30, -30 1/s" in text
    assert "sigma_min(J_p(q_home)) = 0.1854 m/rad" in text
    short = Platform.from_file(urdf_platform(tmp_path, serial_urdf(2)))
    assert "ee_first: refused with its defaults" in "\n".join(default_gains_lines(short))


# -- a prescribed base motion: the UAV hovering at the origin, forced to roll A sin(Omega t) -------------
ROLL_A, ROLL_OMEGA = np.radians(10.0), 2 * np.pi  # rad, rad/s (1 Hz)


def _forced_roll(arm, ctrl, T=1.5, dt=1e-3, sub=10):
    """The arm on a base that rolls ``A sin(Omega t)`` about its x axis at a fixed point, integrated with
    its exact moving-base dynamics (the floating-base RNEA, semi-implicit Euler at dt / sub) under
    ``ctrl`` at ``dt`` (zero-order hold); no disturbance, the controller's model is the arm's. Returns
    the times and ``|p_ee - p_ee,d|`` [m] against the fixed target ``fk(q_home)``."""
    from aeroarm.controllers.base import Measurement
    from aeroarm.controllers.ee_first import _floating_arm
    from aeroarm.geometry import R_to_quat, Rx
    fm, fd = _floating_arm(arm)
    n = arm.n
    q, qd, tau, z3 = arm.q_home.copy(), np.zeros(n), np.zeros(n), np.zeros(3)
    ref = _reference(arm.q_home.copy())
    target = arm.fk(arm.q_home)[0]
    h = dt / sub
    ts, es = [], []

    def base(t):
        return (Rx(ROLL_A * np.sin(ROLL_OMEGA * t)), np.array([ROLL_A * ROLL_OMEGA * np.cos(ROLL_OMEGA * t), 0, 0]),
                np.array([-ROLL_A * ROLL_OMEGA ** 2 * np.sin(ROLL_OMEGA * t), 0, 0]))

    for k in range(int(round(T / dt))):
        t = k * dt
        R, w, _ = base(t)
        tau = np.asarray(ctrl.update(t, Measurement(t, z3.copy(), R, z3.copy(), w, q.copy(), qd.copy(), z3, z3,
                                                    tau.copy()), ref), dtype=float)
        ts.append(t)
        es.append(np.linalg.norm(R @ arm.fk(q)[0] - target))
        for s in range(sub):
            R, w, wd = base(t + s * h)
            hb = pin.rnea(fm, fd, np.concatenate([z3, R_to_quat(R), q]), np.concatenate([z3, w, qd]),
                          np.concatenate([z3, wd, np.zeros(n)]))[6:]
            qd = qd + h * np.linalg.solve(arm.H(q), tau - hb)
            q = q + h * qd
    return np.array(ts), np.array(es)


def _predicted_error_without_feedforward(arm, ctrl):
    """The EE error amplitude that the closed loop (EE 7) predicts when the base's angular acceleration
    is left out (``base_accel: none``, no observer): the EE acceleration then misses, per unit of
    ``wd = e_x``, ``d = e_x x r - J H^-1 tau_wd`` (the point's Euler term, less the joint acceleration
    that the torques ``tau_wd`` of the base's angular acceleration, not fed forward, give), so
    ``e'' + K_d e' + K_p e = A Omega^2 d sin(Omega t)`` and ``|e| = A Omega^2 |d| / |K_p - Omega^2 + i K_d Omega|``
    (at q_home; the joints move less than a degree)."""
    from aeroarm.controllers.ee_first import _floating_arm
    fm, fd = _floating_arm(arm)
    n, q = arm.n, arm.q_home
    qf, vf = np.concatenate([np.zeros(3), [0.0, 0.0, 0.0, 1.0], q]), np.zeros(6 + n)
    tau_wd = (pin.rnea(fm, fd, qf, vf, np.concatenate([np.zeros(3), [1.0, 0.0, 0.0], np.zeros(n)]))
              - pin.rnea(fm, fd, qf, vf, np.zeros(6 + n)))[6:]
    r, J, _, _ = ctrl.ee_kinematics(q, np.zeros(n))
    d = np.cross([1.0, 0.0, 0.0], r) - J @ np.linalg.solve(arm.H(q), tau_wd)
    K_p, K_d = ctrl.P.K_p[1], ctrl.P.K_d[1]  # (d lies along y)
    return ROLL_A * ROLL_OMEGA ** 2 * np.linalg.norm(d) / abs(K_p - ROLL_OMEGA ** 2 + 1j * K_d * ROLL_OMEGA)


def test_forced_roll_ee_first_stays_within_its_closed_loop_bound_and_the_ndob_arm_does_not(octo):
    """The observed base acceleration lags the true one by about ``tau_a + dt`` (filter, difference and
    hold), so its residual is ``Omega (tau_a + dt)`` of the whole term: the bound is that fraction of the
    error without feed-forward, with a factor 2 for what the estimate leaves out (the observer's share)."""
    from aeroarm.controllers.ndob_arm import NDOBArm
    arm = octo.arm
    ctrl = EEFirstArm(arm, dt=1e-3)
    e_none = _predicted_error_without_feedforward(arm, EEFirstArm(arm, EEFirstGains(observer=False), dt=1e-3))
    bound = 2.0 * e_none * ROLL_OMEGA * (ctrl.gains.accel_tau + 1e-3)  # ~0.07 mm
    t, e = _forced_roll(arm, ctrl)
    settled = t >= 0.75  # (poles at -30 1/s: the start has died out; then 3/4 of a period)
    assert e[settled].max() < bound, (e[settled].max(), bound)
    t, e_ndob = _forced_roll(arm, NDOBArm(arm, dt=1e-3))
    r = arm.fk(arm.q_home)[0]
    lever = ROLL_A * np.hypot(r[1], r[2])  # joints held: the EE swings with the base, ~3.5 cm
    assert e_ndob[settled].max() > 100 * bound
    assert e_ndob[settled].max() == pytest.approx(lever, rel=0.1)


def test_base_motion_feedforward_off_grows_the_error_by_the_predicted_factor(octo):
    """No observer (it would take up part of the missing term): without the base-acceleration feed-forward
    the error is the closed loop's prediction; with the observed feed-forward it is smaller by about
    ``1 / (Omega (tau_a + dt))`` (26 here)."""
    arm = octo.arm
    off = EEFirstArm(arm, EEFirstGains(observer=False, base_accel="none"), dt=1e-3)
    on = EEFirstArm(arm, EEFirstGains(observer=False), dt=1e-3)
    predicted = _predicted_error_without_feedforward(arm, off)  # ~1 mm
    t, e_off = _forced_roll(arm, off)
    _, e_on = _forced_roll(arm, on)
    settled = t >= 0.75
    assert e_off[settled].max() == pytest.approx(predicted, rel=0.1)
    factor = 1.0 / (ROLL_OMEGA * (on.gains.accel_tau + 1e-3))
    ratio = e_off[settled].max() / e_on[settled].max()
    assert 0.5 * factor < ratio < 2.0 * factor, (ratio, factor)
