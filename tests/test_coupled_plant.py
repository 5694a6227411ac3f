"""Conservation laws and closed forms of the floating-base plant (spec Part 1 C.3)."""

import numpy as np
import pinocchio as pin
import pytest

from aeroarm import _jit
from aeroarm.geometry import euler_zyx_to_R
from aeroarm.plants.base import PlantInput, PlantState
from aeroarm.plants.coupled import CoupledPlant
from aeroarm.plants.decoupled import DecoupledPlant


#: The physics ladder runs on both engines (the compiled one wherever Numba is installed).
ENGINES = [e for e in _jit.ENGINES if e != "compiled" or _jit.ENABLED]


@pytest.fixture(params=ENGINES)
def engine(request):
    return request.param


def zero_gravity(plant):
    plant.set_gravity(np.zeros(3))
    return plant


def start(hexa, rng=None, spin=True):
    R = euler_zyx_to_R(0.1, -0.2, 0.3)
    w = np.array([0.3, -0.2, 0.5]) if spin else np.zeros(3)
    return PlantState(np.zeros(3), R, np.array([0.2, -0.1, 0.05]), w, hexa.arm.q_home.copy(), np.array([0.4, -0.3, 0.6]))


def test_momentum_conserved_while_arm_is_driven(hexa, engine):
    # Zero gravity, no external force: joint torques are internal, so the total linear momentum
    # and the angular momentum about the system CoM stay constant (RK4, 1 ms, 10 s).
    plant = zero_gravity(CoupledPlant(hexa, engine=engine))
    plant.reset(start(hexa))
    L0, K0, c0 = plant.momentum()
    dt = 1e-3
    z3 = np.zeros(3)
    max_dL = max_dK = 0.0
    q_home = hexa.arm.q_home
    for k in range(10000):
        t = k * dt
        # Internal torques: a joint PD toward a moving target (keeps the motion realistic).
        q_d = q_home + np.array([0.8 * np.sin(0.7 * t), 0.5 * np.sin(1.1 * t), 0.6 * np.cos(0.9 * t)])
        s = plant.state()
        tau = 2.0 * (q_d - s.q) - 0.3 * s.qd
        plant.step(dt, PlantInput(z3, z3, tau))
        if k % 500 == 0:
            L, K, _ = plant.momentum()
            max_dL = max(max_dL, np.abs(L - L0).max())
            max_dK = max(max_dK, np.abs(K - K0).max())
    L, K, c = plant.momentum()
    # The arm really moved (this is not a trivial run).
    assert np.abs(plant.q[7:] - hexa.arm.q_home).max() > 0.05
    assert max(max_dL, np.abs(L - L0).max()) < 1e-9
    assert max(max_dK, np.abs(K - K0).max()) < 1e-9
    # The CoM moves uniformly: c(T) = c(0) + L/m_total T.
    m = hexa.total_mass
    assert np.allclose(c, c0 + L0 / m * 10.0, atol=1e-8)


def test_energy_conserved_without_input(hexa, engine):
    plant = zero_gravity(CoupledPlant(hexa, engine=engine))
    plant.reset(start(hexa))
    E0 = plant.energy()
    z3 = np.zeros(3)
    u = PlantInput(z3, z3, np.zeros(3))
    for _ in range(5000):
        plant.step(1e-3, u)
    assert abs(plant.energy() - E0) < 1e-9 * E0
    assert E0 > 0.1


def test_energy_with_gravity_conserved_too(hexa, engine):
    plant = CoupledPlant(hexa, engine=engine)
    plant.reset(start(hexa))
    E0 = plant.energy()
    z3 = np.zeros(3)
    u = PlantInput(z3, z3, np.zeros(3))
    for _ in range(3000):
        plant.step(1e-3, u)
    assert abs(plant.energy() - E0) < 1e-8 * abs(plant.data.com[0][2] * 80 + E0 + 1)


def free_motion_final_state(hexa, dt, T=1.0, engine=None):
    """State after T s of torque-free motion in zero gravity (arm and UAV spinning)."""
    plant = zero_gravity(CoupledPlant(hexa, engine=engine))
    plant.reset(start(hexa))
    u = PlantInput(np.zeros(3), np.zeros(3), np.zeros(3))
    for _ in range(int(round(T / dt))):
        plant.step(dt, u)
    return np.concatenate([plant.q, plant.v])


def order_ratio(hexa, engine=None):
    """Error ratio of dt = 10 ms and 5 ms against a 0.1 ms reference."""
    ref = free_motion_final_state(hexa, 1e-4, engine=engine)
    e1 = np.abs(free_motion_final_state(hexa, 1e-2, engine=engine) - ref).max()
    e2 = np.abs(free_motion_final_state(hexa, 5e-3, engine=engine) - ref).max()
    return e1 / e2


def test_rk4_is_fourth_order(hexa, engine):
    # Halving dt divides the error (against a fine reference) by about 16. A Lie-group RK4
    # without the dexp^-1 correction would be second order on SE(3) here (ratio about 4).
    assert 14.0 < order_ratio(hexa, engine) < 18.0


def test_free_fall_com_accelerates_at_g(hexa, engine):
    plant = CoupledPlant(hexa, engine=engine)
    s = start(hexa)
    plant.reset(s)
    _, _, c0 = plant.momentum()
    L0, _, _ = plant.momentum()
    v0 = L0 / hexa.total_mass
    z3 = np.zeros(3)
    T, dt = 2.0, 1e-3
    for k in range(int(T / dt)):
        plant.step(dt, PlantInput(z3, z3, np.array([0.2 * np.sin(k * dt), -0.1, 0.05])))
    _, _, c = plant.momentum()
    g = np.array([0.0, 0.0, -9.81])
    assert np.allclose(c, c0 + v0 * T + 0.5 * g * T**2, atol=1e-9)


@pytest.mark.parametrize("name", ["hexa", "octo"])
def test_thrust_through_system_com_holds_still(name, request, engine):
    P = request.getfixturevalue(name)
    plant = CoupledPlant(P, engine=engine)
    q = P.arm.q_home
    plant.reset(PlantState(np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3), q.copy(), np.zeros(3)))
    # Rotor thrusts whose resultant is the total weight and passes through the system CoM.
    T = P.hover_thrusts()
    w = P.uav.B @ T
    assert abs(w[2] - P.total_mass * P.g) < 1e-9
    c = P.system_com_B(q)
    assert np.allclose(w[3:], np.cross(c, w[:3]), atol=1e-9)
    u = PlantInput(w[:3], w[3:], P.arm.G(q))
    for _ in range(2000):
        plant.step(1e-3, u)
    s = plant.state()
    assert np.abs(s.p_W).max() < 1e-9 and np.abs(s.v_W).max() < 1e-9
    assert np.abs(s.q - q).max() < 1e-9
    # Thrust equal to the UAV weight alone (the paper's decoupled hover) does not hold it: it sinks.
    plant.reset(PlantState(np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3), q.copy(), np.zeros(3)))
    w2 = np.array([0.0, 0.0, P.uav.mass * P.g])
    for _ in range(1000):
        plant.step(1e-3, PlantInput(w2, np.zeros(3), P.arm.G(q)))
    assert plant.state().p_W[2] < -0.02


def test_decoupled_plant_closed_forms(hexa, engine):
    plant = DecoupledPlant(hexa, engine=engine)
    q = hexa.arm.q_home
    plant.reset(PlantState(np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3), q.copy(), np.zeros(3)))
    # UAV weight alone holds the decoupled UAV; G(q) holds the fixed-base arm.
    u = PlantInput(np.array([0, 0, hexa.uav.mass * hexa.g]), np.zeros(3), hexa.arm.G(q))
    for _ in range(1000):
        plant.step(1e-3, u)
    s = plant.state()
    assert np.abs(s.p_W).max() < 1e-10 and np.abs(s.q - q).max() < 1e-10
    # A constant body moment about z spins the UAV up at M/J_zz (torque-free axis, no coupling).
    plant.reset(PlantState(np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3), q.copy(), np.zeros(3)))
    u = PlantInput(np.array([0, 0, hexa.uav.mass * hexa.g]), np.array([0, 0, 0.62]), hexa.arm.G(q))
    for _ in range(1000):
        plant.step(1e-3, u)
    assert np.allclose(plant.state().w_B, [0, 0, 1.0], atol=1e-10)
    # A constant inertial force accelerates the UAV at F/m.
    plant.reset(PlantState(np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3), q.copy(), np.zeros(3)))
    u = PlantInput(np.array([0, 0, hexa.uav.mass * hexa.g]), np.zeros(3), hexa.arm.G(q),
                   dist_p_W=np.array([7.5, 0, 0]))
    for _ in range(1000):
        plant.step(1e-3, u)
    assert np.allclose(plant.state().p_W, [0.5, 0, 0], atol=1e-10)


def test_torque_free_spin_of_the_rigid_uav_conserves_body_angular_momentum_norm(hexa, engine):
    plant = DecoupledPlant(hexa, engine=engine)
    plant.set_gravity(np.zeros(3))  # (the arm, a separate subtree, has none either)
    w0 = np.array([1.0, 0.2, 0.5])
    plant.reset(PlantState(np.zeros(3), np.eye(3), np.zeros(3), w0, hexa.arm.q_home.copy(), np.zeros(3)))
    J = hexa.uav.J
    u = PlantInput(np.zeros(3), np.zeros(3), hexa.arm.G(hexa.arm.q_home))
    for _ in range(3000):
        plant.step(1e-3, u)
    s = plant.state()
    # Inertial angular momentum R J w is constant; kinetic energy too.
    assert np.allclose(s.R_WB @ J @ s.w_B, J @ w0, atol=1e-10)
    assert abs(s.w_B @ J @ s.w_B - w0 @ J @ w0) < 1e-10


def test_ee_force_enters_as_J_transpose(hexa, engine):
    # A force at the EE changes the accelerations exactly as the same generalised force J^T F.
    plant = CoupledPlant(hexa, engine=engine)
    plant.reset(start(hexa))
    F = np.array([1.0, -2.0, 0.5])
    z3 = np.zeros(3)
    a_ext = plant.acceleration(PlantInput(z3, z3, np.zeros(3), F_ee_W=F))
    J = pin.computeFrameJacobian(plant.model, plant.data, plant.q, plant.ee_frame, pin.LOCAL_WORLD_ALIGNED)
    Q = J[:3].T @ F
    a_gen = plant.acceleration(PlantInput(Q[:3], Q[3:6], Q[6:]))
    assert np.allclose(a_ext, a_gen, atol=1e-12)


def test_order_test_catches_uncorrected_lie_group_rk4(hexa, monkeypatch):
    # Without the dexp^-1 correction the same measurement gives second order: the test above
    # can fail.
    import aeroarm.plants.integrators as integ

    monkeypatch.setattr(integ, "_dexpinv_ff", lambda theta, v: v)
    monkeypatch.setattr(_jit, "ENABLED", False)  # the Python step (a compiled kernel would not see the patch)
    assert order_ratio(hexa) < 6.0


def test_scalar_dexpinv_matches_pinocchio_motion_algebra(rng):
    from aeroarm.plants.integrators import _dexpinv_ff, dexpinv_reference

    for _ in range(20):
        th, v = rng.normal(size=9), rng.normal(size=9)
        assert np.allclose(_dexpinv_ff(th, v), dexpinv_reference(th, v), atol=1e-14)


def test_semi_implicit_euler_option_is_first_order(hexa, engine):
    # sim.integrator: euler is the cheap option; its free-fall error shrinks linearly with dt.
    def com_error(dt, T=0.5):
        plant = CoupledPlant(hexa, integrator="euler", engine=engine)
        plant.reset(start(hexa, spin=False))
        L0, _, c0 = plant.momentum()
        z3 = np.zeros(3)
        for _ in range(int(round(T / dt))):
            plant.step(dt, PlantInput(z3, z3, np.zeros(3)))
        c = plant.momentum()[2]
        exact = c0 + L0 / hexa.total_mass * T + 0.5 * np.array([0, 0, -9.81]) * T**2
        return np.abs(c - exact).max()

    r = com_error(2e-3) / com_error(1e-3)
    assert r == pytest.approx(2.0, abs=0.3)  # first order: halving dt halves the error


@pytest.mark.parametrize("arm_gravity", ["attitude", "level"])
def test_decoupled_plant_equals_the_uav_and_the_arm_integrated_apart(hexa, rng, arm_gravity, engine):
    # The decoupled plant integrates C.1 and C.2 in one Pinocchio model with two disjoint subtrees.
    # It must equal the UAV alone (a free flyer under world gravity) and the fixed-base arm alone
    # (gravity R^T (-g e3) in its base, held over the step; or level) stepped apart with the same RK4.
    from aeroarm.plants.integrators import rk4_step

    plant = DecoupledPlant(hexa, arm_gravity=arm_gravity, engine=engine)
    uav = pin.Model()
    j = uav.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "uav")
    uav.appendBodyToJoint(j, pin.Inertia(hexa.uav.mass, np.zeros(3), hexa.uav.J), pin.SE3.Identity())
    uav.gravity = pin.Motion(np.array([0.0, 0.0, -hexa.g]), np.zeros(3))
    arm = hexa.arm.model.copy()
    du, da = uav.createData(), arm.createData()
    R = euler_zyx_to_R(0.3, -0.2, 0.7)
    q0 = hexa.arm.q_home + rng.uniform(-0.3, 0.3, 3)
    s0 = PlantState(np.array([0.1, -0.2, 0.3]), R, rng.normal(size=3), rng.normal(size=3), q0, rng.normal(size=3))
    u = PlantInput(rng.normal(size=3) + [0, 0, 75.0], rng.normal(size=3), rng.normal(size=3),
                   dist_p_W=rng.normal(size=3), dist_o_B=rng.normal(size=3), dist_m=rng.normal(size=3))
    plant.reset(s0)
    from aeroarm.geometry import R_to_quat

    qu = np.concatenate([s0.p_W, R_to_quat(R)])
    vu = np.concatenate([R.T @ s0.v_W, s0.w_B])
    qa, va = q0.copy(), s0.qd.copy()
    for _ in range(50):
        Rk = plant.state().R_WB
        g_B = -hexa.g * Rk[2] if arm_gravity == "attitude" else np.array([0.0, 0.0, -hexa.g])
        arm.gravity = pin.Motion(g_B, np.zeros(3))
        Qu = np.concatenate([u.f_B + Rk.T @ u.dist_p_W, u.M_B + u.dist_o_B])
        qu, vu = rk4_step(uav, du, qu, vu, Qu, 1e-3, True)
        qa, va = rk4_step(arm, da, qa, va, u.tau + u.dist_m, 1e-3, False)
        plant.step(1e-3, u)
    s = plant.state()
    assert np.allclose(s.p_W, qu[:3], atol=1e-12) and np.allclose(plant.q[3:7], qu[3:7], atol=1e-12)
    assert np.allclose(s.w_B, vu[3:], atol=1e-11) and np.allclose(s.q, qa, atol=1e-12)
    assert np.allclose(s.qd, va, atol=1e-10)
