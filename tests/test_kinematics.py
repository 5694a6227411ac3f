import math

import numpy as np
import pinocchio as pin

from aeroarm.geometry import euler_zyx_to_R, hat, so3_exp
from aeroarm.models.dh import dh_geometric_jacobian
from aeroarm.plants.base import PlantState
from aeroarm.plants.coupled import CoupledPlant
from aeroarm.plants.decoupled import DecoupledPlant

from . import _armref as ref


def random_q(arm, rng):
    return arm.q_home + rng.uniform(-1.0, 1.0, size=arm.n)


def independent_pinocchio_model(spec):
    """A Pinocchio model built in the test from the DH table by another route: each joint is
    placed at the absolute DH frame i-1 of the zero configuration (NumPy chain), axis z."""
    n = len(spec.dh)
    F0, _ = ref.frames(spec, np.zeros(n))
    model = pin.Model()
    parent, X_parent = 0, np.eye(4)
    for i in range(n):
        X_rel = np.linalg.inv(X_parent) @ F0[i]
        parent = model.addJoint(parent, pin.JointModelRZ(), pin.SE3(X_rel[:3, :3], X_rel[:3, 3]), f"j{i}")
        X_parent = F0[i]
    X_ee = np.linalg.inv(F0[n - 1]) @ F0[n] @ ref.T_tool(spec)
    fid = model.addFrame(pin.Frame("tip", parent, pin.SE3(X_ee[:3, :3], X_ee[:3, 3]), pin.FrameType.OP_FRAME))
    return model, fid


def test_fk_against_numpy_dh_and_independent_pinocchio(hexa, rng):
    arm = hexa.arm
    model, fid = independent_pinocchio_model(arm.spec)
    data = model.createData()
    for _ in range(25):
        q = random_q(arm, rng)
        p, R = arm.fk(q)
        p_np, R_np = ref.ee(arm.spec, q)
        pin.framesForwardKinematics(model, data, q)
        assert np.allclose(p, p_np, atol=1e-12) and np.allclose(R, R_np, atol=1e-12)
        assert np.allclose(p, data.oMf[fid].translation, atol=1e-12)
        assert np.allclose(R, data.oMf[fid].rotation, atol=1e-12)


def test_home_tip_position_table_D(hexa):
    p, _ = hexa.arm.fk(hexa.arm.q_home)
    # Table D: tip at [0.524, 0, -0.20] m in B (0.424 m ahead of the shoulder).
    assert np.allclose(p, [0.10 + 0.3 * math.sqrt(2), 0.0, -0.20], atol=1e-12)


def test_jacobian_P11_and_finite_differences(hexa, rng):
    arm = hexa.arm
    for _ in range(10):
        q = random_q(arm, rng)
        Jp, Jo = arm.jacobian(q)
        F, types = ref.frames(arm.spec, q)
        p, R = arm.fk(q)
        Jp11, Jo11 = dh_geometric_jacobian(F, types, p)
        assert np.allclose(Jp, Jp11, atol=1e-12) and np.allclose(Jo, Jo11, atol=1e-12)
        h = 1e-6
        for i in range(arm.n):
            dq = np.zeros(arm.n)
            dq[i] = h
            p1, R1 = arm.fk(q + dq)
            p0, R0 = arm.fk(q - dq)
            assert np.allclose((p1 - p0) / (2 * h), Jp[:, i], atol=1e-8)
            w_fd = 0.5 * np.array([(R1 @ R0.T)[2, 1] - (R1 @ R0.T)[1, 2], (R1 @ R0.T)[0, 2] - (R1 @ R0.T)[2, 0],
                                   (R1 @ R0.T)[1, 0] - (R1 @ R0.T)[0, 1]]) / (2 * h)
            assert np.allclose(w_fd, Jo[:, i], atol=1e-8)


def test_wrong_jacobian_is_caught(hexa, rng):
    # The finite-difference check above must reject a Jacobian with one sign flipped.
    arm = hexa.arm
    q = random_q(arm, rng)
    Jp, _ = arm.jacobian(q)
    Jbad = Jp.copy()
    Jbad[:, 1] *= -1
    h = 1e-6
    dq = np.zeros(arm.n)
    dq[1] = h
    fd = (arm.fk(q + dq)[0] - arm.fk(q - dq)[0]) / (2 * h)
    assert not np.allclose(fd, Jbad[:, 1], atol=1e-8)


def _motion(rng, arm):
    p0, v0, a0 = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    R0 = so3_exp(rng.normal(size=3))
    w = rng.normal(size=3)
    q0, qd0 = random_q(arm, rng), rng.normal(size=arm.n)

    def at(t):
        return p0 + v0 * t + 0.5 * a0 * t * t, R0 @ so3_exp(w * t), q0 + qd0 * t

    return at, (p0, R0, v0, w, q0, qd0)


def test_inertial_ee_velocity_P12_P13_against_finite_differences(hexa, rng):
    arm = hexa.arm
    for _ in range(10):
        at, (p0, R0, v0, w, q0, qd0) = _motion(rng, arm)
        h = 1e-6

        def ee_pos(t):
            p, R, q = at(t)
            return p + R @ arm.fk(q)[0]

        def ee_rot(t):
            p, R, q = at(t)
            return R @ arm.fk(q)[1]

        p_ee, R_ee, v_ee, w_ee = arm.ee_world(p0, R0, v0, w, q0, qd0)
        assert np.allclose(p_ee, ee_pos(0.0), atol=1e-12)
        assert np.allclose(v_ee, (ee_pos(h) - ee_pos(-h)) / (2 * h), atol=1e-7)
        dR = (ee_rot(h) - ee_rot(-h)) / (2 * h)
        W = dR @ R_ee.T  # = hat(w_ee_W)
        assert np.allclose(w_ee, [W[2, 1], W[0, 2], W[1, 0]], atol=1e-7)
        # Spec B: the skew form v - hat(R p) R w + R Jp qd is the same expression.
        p_B, _ = arm.fk(q0)
        Jp, _ = arm.jacobian(q0)
        assert np.allclose(v_ee, v0 - hat(R0 @ p_B) @ R0 @ w + R0 @ Jp @ qd0, atol=1e-12)


def test_full_ee_jacobian_matches_pinocchio_floating_base(hexa, rng):
    plant = CoupledPlant(hexa)
    arm = hexa.arm
    for _ in range(5):
        R = so3_exp(rng.normal(size=3))
        q = random_q(arm, rng)
        plant.reset(PlantState(rng.normal(size=3), R, np.zeros(3), np.zeros(3), q, np.zeros(3)))
        J = pin.computeFrameJacobian(plant.model, plant.data, plant.q, plant.ee_frame, pin.LOCAL_WORLD_ALIGNED)
        p_B, _ = arm.fk(q)
        Jp, Jo = arm.jacobian(q)
        J_spec = np.block([[R, -R @ hat(p_B), R @ Jp], [np.zeros((3, 3)), R, R @ Jo]])
        assert np.allclose(J, J_spec, atol=1e-12)


def test_plants_report_same_ee_state(hexa, rng):
    at, (p0, R0, v0, w, q0, qd0) = _motion(rng, hexa.arm)
    s = PlantState(p0, R0, v0, w, q0, qd0)
    outs = []
    for plant in (CoupledPlant(hexa), DecoupledPlant(hexa)):
        plant.reset(s)
        outs.append(plant.ee())
        p_pt, v_pt = plant.ee_point()  # the loop's cheaper form: the same point and velocity
        assert np.allclose(p_pt, outs[-1][0], atol=1e-13) and np.allclose(v_pt, outs[-1][2], atol=1e-13)
        st = plant.state()
        assert np.allclose(st.R_WB, R0, atol=1e-12) and np.allclose(st.v_W, v0, atol=1e-12)
    p_ee, R_ee, v_ee, _ = hexa.arm.ee_world(p0, R0, v0, w, q0, qd0)
    for p, Rm, v in outs:
        assert np.allclose(p, p_ee, atol=1e-12) and np.allclose(Rm, R_ee, atol=1e-12)
        assert np.allclose(v, v_ee, atol=1e-12)


def test_mount_rotation_is_honoured(hexa):
    # A mount rotated 90 deg about z turns the home tip from +x to +y of the body.
    from aeroarm.models.platform import Platform
    import yaml
    from aeroarm.models.platform import PRESET_DIR

    data = yaml.safe_load((PRESET_DIR / "hexa_tilted.yaml").read_text())
    data["arm"]["mount"] = {"position": [0.0, 0.0, -0.2], "rpy_deg": [0.0, 0.0, 90.0]}
    p = Platform.from_data(data).arm.fk(hexa.arm.q_home)[0]
    assert np.allclose(p, [0.0, 0.3 * math.sqrt(2), -0.2], atol=1e-12)
    assert np.allclose(euler_zyx_to_R(0, 0, math.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-15)
