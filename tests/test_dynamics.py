"""The compiled rigid-body algorithms (aeroarm.dynamics) against Pinocchio's, state by state.

ABA, RNEA, CRBA, the Coriolis matrix and frame kinematics on the flat arrays read from a Pinocchio
model must give Pinocchio's numbers to 1e-12 (relative to the size of the quantity) on random
states: for both presets (coupled and decoupled models and the fixed-base arm), a URDF arm, and
random trees of 1 to 6 revolute and prismatic joints (aligned and unaligned axes), with and without
a free-flyer root. A deliberately wrong inertia or axis in the flat arrays must be caught.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from aeroarm import _jit
from aeroarm.dynamics import algorithms as A
from aeroarm.dynamics.flat import JOINT_FLOAT, flatten
from aeroarm.errors import ConfigError
from aeroarm.plants.decoupled import DecoupledPlant

pytestmark = pytest.mark.skipif(not _jit.ENABLED, reason="the compiled dynamics need Numba (a dependency)")

REL = 1e-12

_JOINTS = [pin.JointModelRX, pin.JointModelRY, pin.JointModelRZ, pin.JointModelPX, pin.JointModelPY,
           pin.JointModelPZ, "revolute", "prismatic"]


def unit(x):
    return x / np.linalg.norm(x)


def random_model(rng, n, *, free_flyer, branching=False):
    """A tree of ``n`` one-axis joints (every kind), random placements and inertias; the parent of
    each joint is the previous one (or, with ``branching``, any earlier one)."""
    m = pin.Model()
    parent = 0
    if free_flyer:
        parent = m.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root")
        m.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
    path = [parent]  # the joints from the root to the last one added
    for k in range(n):
        kind = _JOINTS[rng.integers(len(_JOINTS))]
        if kind == "revolute":
            jm = pin.JointModelRevoluteUnaligned(unit(rng.normal(size=3)))
        elif kind == "prismatic":
            jm = pin.JointModelPrismaticUnaligned(unit(rng.normal(size=3)))
        else:
            jm = kind()
        if branching:  # a parent on the current path: depth-first order, as a URDF gives
            # (Pinocchio's CRBA assumes that order; the flat algorithms do not need it)
            del path[rng.integers(len(path)) + 1:]
        j = m.addJoint(path[-1], jm, pin.SE3.Random(), f"j{k}")
        m.appendBodyToJoint(j, pin.Inertia.Random(), pin.SE3.Identity())
        m.addFrame(pin.Frame(f"f{k}", j, pin.SE3.Random(), pin.FrameType.OP_FRAME))
        path.append(j)
    m.addFrame(pin.Frame("on_world", 0, pin.SE3.Random(), pin.FrameType.OP_FRAME))  # (a frame of no joint)
    m.gravity = pin.Motion(np.array([0.3, -0.2, -9.81]), np.zeros(3))
    return m


def random_state(model, rng):
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    return q, rng.normal(size=model.nv), rng.normal(size=model.nv), rng.normal(size=model.nv)


def close(a, b):
    return np.abs(np.asarray(a) - np.asarray(b)).max() <= REL * max(1.0, np.abs(b).max())


def mismatches(model, flat, q, v, a, tau):
    """The names of the algorithms whose result differs from Pinocchio's at this state."""
    data = model.createData()
    g = flat.gravity_rows()
    ji, jf = flat.joint_int, flat.joint_float
    bad = []
    out = np.empty(model.nv)
    A.ABA(ji, jf, q, v, tau, g, out)
    if not close(out, pin.aba(model, data, q, v, tau)):
        bad.append("aba")
    A.RNEA(ji, jf, q, v, a, g, out)
    if not close(out, pin.rnea(model, data, q, v, a)):
        bad.append("rnea")
    M = np.empty((model.nv, model.nv))
    A.CRBA(ji, jf, q, M)
    Mp = pin.crba(model, data, q)
    Mp = Mp.reshape(M.shape)
    if not close(M, np.triu(Mp) + np.triu(Mp, 1).T):
        bad.append("crba")
    C = np.empty((model.nv, model.nv))
    A.CORIOLIS(ji, jf, q, v, C)
    if not close(C, pin.computeCoriolisMatrix(model, data, q, v).reshape(C.shape)):
        bad.append("coriolis")
    pin.forwardKinematics(model, data, q, v)
    pin.updateFramePlacements(model, data)
    p, vel, J = np.empty(3), np.empty(3), np.empty((6, model.nv))
    for f in range(1, model.nframes):
        A.FRAME(ji, jf, flat.frame_joint, flat.frame_float, q, v, f, p, vel, J)
        ok = (close(p, data.oMf[f].translation)
              and close(vel, pin.getFrameVelocity(model, data, f, pin.LOCAL_WORLD_ALIGNED).linear)
              and close(J, pin.computeFrameJacobian(model, data, q, f, pin.LOCAL_WORLD_ALIGNED).reshape(6, -1)))
        if not ok:
            bad.append(f"frame {model.frames[f].name}")
            break
    return bad


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6])
@pytest.mark.parametrize("free_flyer", [False, True])
def test_random_chains_match_pinocchio(n, free_flyer):
    rng = np.random.default_rng(100 * n + free_flyer)
    for trial in range(4):
        model = random_model(rng, n, free_flyer=free_flyer)
        flat = flatten(model)
        for _ in range(3):
            assert mismatches(model, flat, *random_state(model, rng)) == [], (n, free_flyer, trial)


def test_random_branching_trees_match_pinocchio():
    rng = np.random.default_rng(7)
    for trial in range(6):
        model = random_model(rng, 6, free_flyer=bool(trial % 2), branching=True)
        branches = sum(list(model.parents[1:]).count(j) > 1 for j in range(model.njoints))
        assert branches > 0 or trial > 3  # (most are real trees)
        flat = flatten(model)
        assert mismatches(model, flat, *random_state(model, rng)) == []


@pytest.mark.parametrize("name", ["hexa", "octo"])
def test_preset_models_match_pinocchio(name, request, rng):
    P = request.getfixturevalue(name)
    coupled, info = P.coupled_model()
    decoupled = DecoupledPlant(P, engine="python").model
    for model in (coupled, decoupled, P.arm.model):
        flat = flatten(model)
        for _ in range(5):
            assert mismatches(model, flat, *random_state(model, rng)) == []


def test_urdf_arm_matches_pinocchio(hexa, tmp_path, rng):
    # The URDF that `aeroarm model export` writes (UAV + arm), read back by Pinocchio with a free flyer.
    from aeroarm.models.urdf_export import export_urdf

    path = tmp_path / "hexa.urdf"
    export_urdf(hexa, path)
    model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    model.gravity = pin.Motion(np.array([0.0, 0.0, -9.81]), np.zeros(3))
    flat = flatten(model)
    assert flat.nj == 1 + hexa.n_joints
    for _ in range(5):
        assert mismatches(model, flat, *random_state(model, rng)) == []


def test_decoupled_arm_gravity_rows_equal_a_turned_root_placement(hexa, rng):
    # The decoupled plant gives its arm subtree the gravity R^T g instead of writing R into the
    # model's root placement every step: both must give the same accelerations.
    plant = DecoupledPlant(hexa, engine="python")
    model = plant.model.copy()
    flat = flatten(model)
    R = pin.SE3.Random().rotation
    q, v, _, tau = random_state(model, rng)
    g = flat.gravity_rows()
    for j, _X in plant._arm_roots:
        g[j - 1] = R.T @ g[j - 1]
    out = np.empty(model.nv)
    A.ABA(flat.joint_int, flat.joint_float, q, v, tau, g, out)
    for j, X0 in plant._arm_roots:
        model.jointPlacements[j] = pin.SE3(R, np.zeros(3)) * X0
    assert close(out, pin.aba(model, model.createData(), q, v, tau))


@pytest.mark.parametrize("what", ["inertia", "axis", "placement"])
def test_a_wrong_flat_array_is_caught(what):
    # The comparison above is not blind: one wrong number in the flat model fails it.
    rng = np.random.default_rng(3)
    model = random_model(rng, 4, free_flyer=True)
    flat = flatten(model)
    jf = flat.joint_float.copy()
    if what == "inertia":
        jf[2, JOINT_FLOAT.inertia + 6 * 4 + 4] *= 1.01  # one rotational inertia entry, 1 %
    elif what == "axis":
        jf[3, JOINT_FLOAT.axis:JOINT_FLOAT.axis + 3] = jf[3, JOINT_FLOAT.axis:JOINT_FLOAT.axis + 3][[1, 2, 0]]
    else:
        jf[1, JOINT_FLOAT.p] += 1e-3
    wrong = type(flat)(flat.joint_int, jf, flat.frame_joint, flat.frame_float, flat.frame_names,
                       flat.joint_names, flat.nq, flat.nv, flat.gravity)
    state = random_state(model, rng)
    assert mismatches(model, flat, *state) == []
    bad = mismatches(model, wrong, *state)
    assert {"aba", "rnea", "crba", "coriolis"} <= set(bad)
    if what != "inertia":  # (kinematics do not see an inertia)
        assert any(b.startswith("frame") for b in bad)


def test_coriolis_identities(rng):
    # Independently of Pinocchio: C v = b(q, v) (RNEA without gravity or acceleration) and
    # dM/dt = C + C^T (finite differences of CRBA along the motion).
    model = random_model(rng, 5, free_flyer=True)
    flat = flatten(model)
    ji, jf = flat.joint_int, flat.joint_float
    q, v, _, _ = random_state(model, rng)
    C = np.empty((model.nv, model.nv))
    A.CORIOLIS(ji, jf, q, v, C)
    b = np.empty(model.nv)
    A.RNEA(ji, jf, q, v, np.zeros(model.nv), np.zeros((flat.nj, 3)), b)
    assert close(C @ v, b)
    h = 1e-6
    M1, M2 = np.empty_like(C), np.empty_like(C)
    A.CRBA(ji, jf, pin.integrate(model, q, h * v), M1)
    A.CRBA(ji, jf, pin.integrate(model, q, -h * v), M2)
    assert np.abs((M1 - M2) / (2 * h) - (C + C.T)).max() < 1e-6 * max(1.0, np.abs(C).max())


@pytest.mark.parametrize("free_flyer", [False, True])
@pytest.mark.parametrize("n", [1, 3, 6])
def test_joint_space_terms_in_one_pass_equal_pinocchio(n, free_flyer, rng):
    # M, C and g of joint_space_terms (what the arm controllers read each step) against Pinocchio's CRBA,
    # Coriolis matrix and gravity torques (RNEA at rest), in a gravity of any direction.
    model = random_model(rng, n, free_flyer=free_flyer, branching=n == 6)
    flat = flatten(model)
    data = model.createData()
    for _ in range(3):
        q, v, _, _ = random_state(model, rng)
        g_W = rng.normal(size=3) * 5.0
        model.gravity = pin.Motion(g_W, np.zeros(3))
        M, C, g = np.empty((model.nv, model.nv)), np.empty((model.nv, model.nv)), np.empty((1, model.nv))
        A.JOINT_SPACE_TERMS(flat.joint_int, flat.joint_float, q, v, g_W, M, C, g)
        Mp = pin.crba(model, data, q)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        assert close(M, Mp)
        assert close(C, pin.computeCoriolisMatrix(model, data, q, v))
        assert close(g[0], pin.computeGeneralizedGravity(model, data, q))


def test_unsupported_joint_is_refused_by_name():
    m = pin.Model()
    m.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "wrist")
    with pytest.raises(ConfigError, match=r"model\.joints\.wrist.*JointModelSpherical.*sim\.engine: python"):
        flatten(m)
    m = pin.Model()
    m.addJoint(0, pin.JointModelRevoluteUnaligned(np.array([0.0, 0.0, 2.0])), pin.SE3.Identity(), "elbow")
    with pytest.raises(ConfigError, match=r"model\.joints\.elbow.*non-unit axis"):
        flatten(m)


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
@pytest.mark.parametrize("free_flyer", [True, False])
def test_flat_step_equals_the_pinocchio_step(integrator, free_flyer):
    # One step of the compiled engine (the whole RK4 or Euler step in a kernel) against the Python
    # engine's step around Pinocchio's ABA and integrate, on random states and forces.
    from aeroarm.plants.integrators import INTEGRATORS, FlatStepper

    rng = np.random.default_rng(11)
    for _ in range(5):
        model = random_model(rng, 4, free_flyer=free_flyer)
        data = model.createData()
        stepper = FlatStepper(model, integrator)
        g = stepper.flat.gravity_rows()
        q, v, _, tau = random_state(model, rng)
        slow = v.copy()
        slow[:6 if free_flyer else 0] *= 1e-3  # h |w| below the exponential's series switch (1e-4)
        still = v.copy()
        still[3:6 if free_flyer else 0] = 0.0  # no rotation at all
        for vel in (v, slow, still):
            for h in (1e-3, 2e-2):
                q1, v1 = stepper.step(q, vel, tau, h, g)
                q2, v2 = INTEGRATORS[integrator](model, data, q, vel, tau, h, free_flyer)
                assert close(q1, q2) and close(v1, v2)


def test_a_bodys_world_inertia_equals_the_general_transform(rng):
    """``body_inertia_world`` (the rigid body's ``m, h, I_o`` moved to the world, which the world-frame ABA
    and the joint-space terms use) equals the general ``X^T Y X`` of ``inertia_to_parent`` and Pinocchio's
    ``oMi.act(Y)``, for random bodies and placements, to 1e-12."""
    for _ in range(20):
        Y = pin.Inertia.Random()
        M = pin.SE3.Random()
        M.translation = 3.0 * rng.normal(size=3)
        jf = np.zeros((1, JOINT_FLOAT.size()))
        jf[0, JOINT_FLOAT.slice("inertia")] = Y.matrix().ravel()
        oR, op = M.rotation.reshape(1, 3, 3).copy(), M.translation.reshape(1, 3).copy()
        fast, general = np.zeros((1, 6, 6)), np.zeros((1, 6, 6))
        A.body_inertia_world(jf, 0, oR, op, fast, 0)
        A.inertia_to_parent(oR, op, 0, Y.matrix(), general, 0, np.empty((6, 6)))
        assert close(fast[0], general[0])
        assert close(fast[0], M.act(Y).matrix())
