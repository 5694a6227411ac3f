"""URDF export: the file reproduces the platform's Pinocchio models in Pinocchio and in MuJoCo.

Rung 1 of the physics ladder (STYLE.md): identities between two computations. The references are
``Platform.coupled_model()`` (free-flyer root, spec Part 1 C.3) and ``platform.arm`` (fixed base,
C.2); the exported files are read back by Pinocchio's and MuJoCo's own URDF parsers.

MuJoCo is a declared test dependency: these tests fail (they do not skip) without it.
"""

from __future__ import annotations

import copy
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pinocchio as pin
import pytest
import yaml

from aeroarm.errors import ConfigError
from aeroarm.models.platform import PRESET_DIR, PRESETS, Platform
from aeroarm.models.urdf_export import arm_to_urdf, export_arm_urdf, export_urdf, platform_to_urdf

TOL = 1e-9
N_CONFIGS = 8


def _sym(M: np.ndarray) -> np.ndarray:
    return np.triu(M) + np.triu(M, 1).T


def _random_q(model: pin.Model, rng: np.random.Generator) -> np.ndarray:
    """A free-flyer configuration (position, unit quaternion xyzw) and arm angles inside their limits."""
    q = np.empty(model.nq)
    q[:3] = rng.uniform(-2.0, 2.0, 3)
    quat = rng.normal(size=4)
    q[3:7] = quat / np.linalg.norm(quat)
    lo = np.maximum(model.lowerPositionLimit[7:], -np.pi)
    hi = np.minimum(model.upperPositionLimit[7:], np.pi)
    q[7:] = rng.uniform(lo, hi)
    return q


def _random_arm_q(model: pin.Model, rng: np.random.Generator) -> np.ndarray:
    lo = np.maximum(model.lowerPositionLimit, -np.pi)
    hi = np.minimum(model.upperPositionLimit, np.pi)
    return rng.uniform(lo, hi)


def _preset_data(name: str) -> dict:
    return yaml.safe_load((PRESET_DIR / PRESETS[name]).read_text(encoding="utf-8"))


def _general_data() -> dict:
    """A less regular arm than the presets': a tilted mount at pitch 90 deg (the roll-pitch-yaw
    singularity), a prismatic joint, a full link inertia, a rotated tool offset, and no position
    or velocity limits (written as the largest double)."""
    data = _preset_data("hexa")
    data["name"] = "general"
    arm = data["arm"]
    arm["mount"] = {"position": [0.05, 0.02, -0.15], "rpy_deg": [10.0, 90.0, -30.0]}
    arm["dh"] = [
        [0.0, 90.0, 0.05, 20.0],
        [0.25, -30.0, 0.0, 0.0],
        [0.0, 0.0, 0.1, 90.0],
        [0.1, 45.0, 0.02, 0.0],
    ]
    arm["joint_types"] = ["revolute", "revolute", "prismatic", "revolute"]
    arm["links"].append(
        {
            "mass": 0.04,
            "com": [0.01, 0.02, -0.03],
            "inertia": [[2e-5, 1e-6, 0.0], [1e-6, 3e-5, 2e-6], [0.0, 2e-6, 4e-5]],
        }
    )
    arm["motors"].append({"link": 3, "mass": 0.05, "position": [0.0, 0.01, 0.0], "inertia": 1e-5})
    arm["tool"]["offset"] = {"position": [0.01, 0.0, 0.03], "rpy_deg": [0.0, -90.0, 45.0]}
    arm["q_home"] = [0.0, -45.0, 0.05, 10.0]
    arm["tau_max"] = [3.0, 7.5, 20.0, 1.0]
    del arm["joint_limits"], arm["qd_max"]
    return data


PLATFORMS = {**{name: (lambda name=name: _preset_data(name)) for name in PRESETS}, "general": _general_data}


@pytest.fixture(params=sorted(PLATFORMS))
def platform(request) -> Platform:
    return Platform.from_data(PLATFORMS[request.param]())


@pytest.fixture
def urdf_path(platform, tmp_path):
    path = tmp_path / "platform.urdf"
    export_urdf(platform, path)
    return path


def _load_pin(path) -> pin.Model:
    model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    model.gravity = pin.Motion(np.array([0.0, 0.0, -9.81]), np.zeros(3))
    return model


# -- the file itself --
def test_export_writes_the_same_text_as_platform_to_urdf(platform, urdf_path):
    assert urdf_path.read_text(encoding="utf-8") == platform_to_urdf(platform)
    assert not list(urdf_path.parent.glob(".*.tmp"))  # atomic write left no temporary file


def test_urdf_tree_names_links_and_joints(platform):
    root = ET.fromstring(platform_to_urdf(platform))
    links = [e.get("name") for e in root.findall("link")]
    joints = {e.get("name"): e for e in root.findall("joint")}
    assert links[0] == "uav"
    assert {"arm_base", "ee"} <= set(links)
    assert [f"rotor_{i}" for i in range(platform.uav.n_rotors)] == [
        x for x in links if x.startswith("rotor_")
    ]
    moving = [n for n, e in joints.items() if e.get("type") != "fixed"]
    assert moving == [f"arm_joint{i + 1}" for i in range(platform.n_joints)]
    arm = platform.arm.model
    for i, name in enumerate(moving):
        lim = joints[name].find("limit")  # printed with repr: read back bit for bit
        assert float(lim.get("lower")) == arm.lowerPositionLimit[i]
        assert float(lim.get("upper")) == arm.upperPositionLimit[i]
        assert float(lim.get("effort")) == platform.arm.tau_max[i]
        assert float(lim.get("velocity")) == arm.velocityLimit[i]
    assert {joints[n].get("type") for n in moving} == set(platform.arm.joint_types)


def test_preset_limits_are_the_files_in_si_units():
    joints = {
        e.get("name"): e for e in ET.fromstring(platform_to_urdf(Platform.from_file("octo"))).findall("joint")
    }
    lim = joints["arm_joint2"].find("limit")
    assert float(lim.get("lower")) == pytest.approx(np.radians(-135.0), abs=1e-15)
    assert float(lim.get("upper")) == pytest.approx(np.radians(90.0), abs=1e-15)
    assert float(lim.get("effort")) == 7.5
    assert float(lim.get("velocity")) == pytest.approx(np.radians(240.0), abs=1e-15)


def test_rotor_links_sit_at_the_rotors_with_z_along_the_thrust_axis(platform, urdf_path):
    model = _load_pin(urdf_path)
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    for i in range(platform.uav.n_rotors):
        M = data.oMf[model.getFrameId(f"rotor_{i}")]
        np.testing.assert_allclose(M.translation, platform.uav.positions[i], atol=1e-15)
        np.testing.assert_allclose(M.rotation[:, 2], platform.uav.axes[i], atol=1e-15)
        np.testing.assert_allclose(M.rotation.T @ M.rotation, np.eye(3), atol=1e-15)


# -- Pinocchio, free-flyer root --
def test_pinocchio_reads_the_same_coupled_model(platform, urdf_path):
    ref, info = platform.coupled_model()
    model = _load_pin(urdf_path)
    assert (model.nq, model.nv) == (ref.nq, ref.nv)
    assert [model.names[j] for j in range(2, model.njoints)] == [ref.names[j] for j in info.joint_ids]
    d_ref, d = ref.createData(), model.createData()
    total = sum(model.inertias[j].mass for j in range(model.njoints))
    assert total == pytest.approx(platform.total_mass, abs=1e-12)
    assert pin.computeTotalMass(model) == pytest.approx(pin.computeTotalMass(ref), abs=1e-12)
    np.testing.assert_allclose(model.lowerPositionLimit[7:], ref.lowerPositionLimit[7:], rtol=0, atol=1e-15)
    np.testing.assert_allclose(model.upperPositionLimit[7:], ref.upperPositionLimit[7:], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(model.effortLimit[6:], ref.effortLimit[6:])
    np.testing.assert_allclose(model.velocityLimit[6:], ref.velocityLimit[6:], rtol=1e-15)
    ee = model.getFrameId("ee")
    rng = np.random.default_rng(20230110)
    for _ in range(N_CONFIGS):
        q = _random_q(ref, rng)
        M_ref = _sym(pin.crba(ref, d_ref, q))
        M = _sym(pin.crba(model, d, q))
        np.testing.assert_allclose(M, M_ref, rtol=0, atol=TOL)
        g_ref = pin.computeGeneralizedGravity(ref, d_ref, q)
        g = pin.computeGeneralizedGravity(model, d, q)
        np.testing.assert_allclose(g, g_ref, rtol=0, atol=TOL)
        pin.framesForwardKinematics(ref, d_ref, q)
        pin.framesForwardKinematics(model, d, q)
        np.testing.assert_allclose(
            d.oMf[ee].homogeneous, d_ref.oMf[info.ee_frame].homogeneous, rtol=0, atol=TOL
        )
        np.testing.assert_allclose(
            pin.centerOfMass(model, d, q), pin.centerOfMass(ref, d_ref, q), rtol=0, atol=TOL
        )


# -- MuJoCo --
def _mujoco_free(path) -> mujoco.MjModel:
    """The exported URDF in MuJoCo with a free joint on the root link ``uav``."""
    spec = mujoco.MjSpec.from_file(str(path))
    spec.body("uav").add_freejoint()
    return spec.compile()


def _full_inertia(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    """Dense joint-space inertia after ``mj_forward`` (MuJoCo 4's ``mj_fullM`` takes ``d``, older
    releases take ``d.qM``)."""
    M = np.zeros((m.nv, m.nv))
    if hasattr(d, "qM"):
        mujoco.mj_fullM(m, M, d.qM)
    else:
        mujoco.mj_fullM(m, d, M)
    return M


def _to_mujoco_qpos(q_pin: np.ndarray) -> np.ndarray:
    x, y, z, w = q_pin[3:7]
    return np.concatenate([q_pin[:3], [w, x, y, z], q_pin[7:]])


def _velocity_map(q_pin: np.ndarray, n: int) -> np.ndarray:
    """``T`` with ``nu_pin = T nu_mj``: MuJoCo's free-joint linear velocity is in the world frame,
    Pinocchio's in the body frame (spec Part 1 B, full EE Jacobian): ``v_b = R^T v``."""
    R = pin.Quaternion(q_pin[3:7]).matrix()  # Pinocchio's quaternion (x, y, z, w)
    T = np.eye(6 + n)
    T[:3, :3] = R.T
    return T


def test_mujoco_loads_the_file_fixed_base_and_matches_the_arm(platform, urdf_path):
    m = mujoco.MjModel.from_xml_path(str(urdf_path))
    d = mujoco.MjData(m)
    assert m.nv == platform.n_joints  # URDF import welds the root link to the world
    assert mujoco.mj_getTotalmass(m) == pytest.approx(platform.total_mass, abs=1e-12)
    assert float(m.body_mass[m.body("uav").id]) == platform.uav.mass
    np.testing.assert_array_equal(m.dof_armature, 0.0)
    np.testing.assert_array_equal(m.dof_damping, 0.0)
    arm = platform.arm
    np.testing.assert_allclose(m.jnt_range[:, 0], arm.model.lowerPositionLimit, rtol=0, atol=1e-15)
    np.testing.assert_allclose(m.jnt_range[:, 1], arm.model.upperPositionLimit, rtol=0, atol=1e-15)
    ee = m.body("ee").id
    rng = np.random.default_rng(7)
    for _ in range(N_CONFIGS):
        q = _random_arm_q(arm.model, rng)
        d.qpos[:] = q
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        H = _full_inertia(m, d)
        np.testing.assert_allclose(H, arm.H(q), rtol=0, atol=TOL)
        np.testing.assert_allclose(d.qfrc_bias, arm.G(q), rtol=0, atol=TOL)  # zero velocity: gravity only
        p_ee, R_ee = arm.fk(q)
        np.testing.assert_allclose(d.xpos[ee], p_ee, rtol=0, atol=TOL)
        np.testing.assert_allclose(d.xmat[ee].reshape(3, 3), R_ee, rtol=0, atol=TOL)


def test_mujoco_free_base_matches_the_coupled_model(platform, urdf_path):
    ref, info = platform.coupled_model()
    d_ref = ref.createData()
    m = _mujoco_free(urdf_path)
    d = mujoco.MjData(m)
    n = platform.n_joints
    assert (m.nq, m.nv) == (7 + n, 6 + n)
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert mujoco.mj_getTotalmass(m) == pytest.approx(platform.total_mass, abs=1e-12)
    ee = m.body("ee").id
    rng = np.random.default_rng(314)
    for _ in range(N_CONFIGS):
        q = _random_q(ref, rng)
        d.qpos[:] = _to_mujoco_qpos(q)
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        M_mj = _full_inertia(m, d)
        T = _velocity_map(q, n)
        M_pin = _sym(pin.crba(ref, d_ref, q))
        # The kinetic energy is the same: nu_mj^T M_mj nu_mj = (T nu_mj)^T M_pin (T nu_mj).
        np.testing.assert_allclose(M_mj, T.T @ M_pin @ T, rtol=0, atol=TOL)
        np.testing.assert_allclose(M_mj[6:, 6:], M_pin[6:, 6:], rtol=0, atol=TOL)
        # Generalized forces map with T^T (the same power).
        g_pin = pin.computeGeneralizedGravity(ref, d_ref, q)
        np.testing.assert_allclose(d.qfrc_bias, T.T @ g_pin, rtol=0, atol=TOL)
        pin.framesForwardKinematics(ref, d_ref, q)
        X = d_ref.oMf[info.ee_frame]
        np.testing.assert_allclose(d.xpos[ee], X.translation, rtol=0, atol=TOL)
        np.testing.assert_allclose(d.xmat[ee].reshape(3, 3), X.rotation, rtol=0, atol=TOL)


def test_velocity_map_is_not_the_identity_so_the_frame_convention_is_tested(platform, urdf_path):
    """Guard on the test above: comparing M_mj to M_pin without T must fail at a tilted attitude."""
    ref, _ = platform.coupled_model()
    m = _mujoco_free(urdf_path)
    d = mujoco.MjData(m)
    q = _random_q(ref, np.random.default_rng(1))
    d.qpos[:] = _to_mujoco_qpos(q)
    mujoco.mj_forward(m, d)
    M_mj = _full_inertia(m, d)
    M_pin = _sym(pin.crba(ref, ref.createData(), q))
    assert np.abs(M_mj - M_pin).max() > 1e-3


# -- the arm alone, as a URDF arm of a platform file --
ARM_KEYS_KEPT = ("mount", "angles_in", "q_home", "joint_limits", "tau_max", "qd_max")


def _urdf_arm_platform(name: str, tmp_path, urdf_name: str = "arm.urdf") -> Platform:
    """The platform ``name`` with its DH arm replaced by ``urdf_name`` (same mount, no tool)."""
    data = PLATFORMS[name]()
    arm = data["arm"]
    data["arm"] = {
        "urdf": urdf_name,
        "urdf_ee_frame": "ee",
        **{k: copy.deepcopy(arm[k]) for k in ARM_KEYS_KEPT if k in arm},
    }
    return Platform.from_data(data, base_dir=tmp_path)


@pytest.mark.parametrize("name", sorted(PLATFORMS))
def test_arm_urdf_round_trip_reproduces_the_dh_arm(name, tmp_path):
    dh = Platform.from_data(PLATFORMS[name]())
    export_arm_urdf(dh, tmp_path / "arm.urdf")
    assert (tmp_path / "arm.urdf").read_text(encoding="utf-8") == arm_to_urdf(dh)
    ur = _urdf_arm_platform(name, tmp_path)
    a, b = dh.arm, ur.arm
    assert b.n == a.n
    assert b.joint_types == a.joint_types
    np.testing.assert_allclose(b.q_home, a.q_home, rtol=0, atol=1e-15)
    assert b.moving_mass == pytest.approx(a.moving_mass, abs=1e-12)
    assert ur.total_mass == pytest.approx(dh.total_mass, abs=1e-12)
    np.testing.assert_allclose(b.model.lowerPositionLimit, a.model.lowerPositionLimit, rtol=0, atol=1e-15)
    np.testing.assert_allclose(b.model.upperPositionLimit, a.model.upperPositionLimit, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(b.model.effortLimit, a.model.effortLimit)
    np.testing.assert_allclose(b.model.velocityLimit, a.model.velocityLimit, rtol=1e-15)
    rng = np.random.default_rng(42)
    for _ in range(N_CONFIGS):
        q = _random_arm_q(a.model, rng)
        qd = rng.normal(size=a.n)
        quat = rng.normal(size=4)
        R_WB = pin.Quaternion(quat / np.linalg.norm(quat)).matrix()
        np.testing.assert_allclose(b.H(q), a.H(q), rtol=0, atol=TOL)
        np.testing.assert_allclose(b.G(q), a.G(q), rtol=0, atol=TOL)
        np.testing.assert_allclose(b.G(q, R_WB), a.G(q, R_WB), rtol=0, atol=TOL)
        np.testing.assert_allclose(b.C(q, qd), a.C(q, qd), rtol=0, atol=TOL)
        for x, y in zip(b.fk(q), a.fk(q)):
            np.testing.assert_allclose(x, y, rtol=0, atol=TOL)
        for x, y in zip(b.jacobian(q), a.jacobian(q)):
            np.testing.assert_allclose(x, y, rtol=0, atol=TOL)
        np.testing.assert_allclose(ur.system_com_B(q), dh.system_com_B(q), rtol=0, atol=TOL)


@pytest.mark.parametrize("name", sorted(PLATFORMS))
def test_urdf_arm_platform_exports_the_same_coupled_model(name, tmp_path):
    """A URDF-built arm exports too, and its coupled model equals the DH-built one."""
    dh = Platform.from_data(PLATFORMS[name]())
    export_arm_urdf(dh, tmp_path / "arm.urdf")
    ur = _urdf_arm_platform(name, tmp_path)
    ref, info_ref = dh.coupled_model()
    got, info = ur.coupled_model()
    export_urdf(ur, tmp_path / "again.urdf")
    again = _load_pin(tmp_path / "again.urdf")
    assert again.nv == ref.nv
    assert pin.computeTotalMass(again) == pytest.approx(dh.total_mass, abs=1e-12)
    models = [(ref, info_ref.ee_frame), (got, info.ee_frame), (again, again.getFrameId("ee"))]
    datas = [mdl.createData() for mdl, _ in models]
    rng = np.random.default_rng(5)
    for _ in range(N_CONFIGS):
        q = _random_q(ref, rng)
        out = []
        for (mdl, ee), dat in zip(models, datas):
            pin.framesForwardKinematics(mdl, dat, q)
            out.append(
                (
                    _sym(pin.crba(mdl, dat, q)),
                    pin.computeGeneralizedGravity(mdl, dat, q),
                    dat.oMf[ee].homogeneous,
                )
            )
        for other in out[1:]:
            for x, y in zip(other, out[0]):
                np.testing.assert_allclose(x, y, rtol=0, atol=TOL)


def test_urdf_arm_platform_has_one_frame_named_ee(tmp_path):
    export_arm_urdf(Platform.from_file("octo"), tmp_path / "arm.urdf")
    p = _urdf_arm_platform("octo", tmp_path)
    model, info = p.coupled_model()
    assert model.getFrameId("ee") == info.ee_frame
    assert p.arm.model.getFrameId("ee") == p.arm.ee_frame


# -- refusals --


def test_armature_is_refused_unless_dropped():
    data = _preset_data("octo")
    data["arm"]["motors"][1]["rotor_inertia"] = 1.0e-6
    data["arm"]["motors"][1]["gear_ratio"] = 100.0
    p = Platform.from_data(data)
    with pytest.raises(ConfigError, match=r"arm\.motors\.rotor_inertia: .*expected zero armature"):
        platform_to_urdf(p)
    with pytest.raises(ConfigError, match="drop_armature=True"):
        arm_to_urdf(p)
    ET.fromstring(platform_to_urdf(p, drop_armature=True))


def test_arm_export_of_a_platform_without_arm_is_refused():
    data = _preset_data("octo")
    del data["arm"]
    p = Platform.from_data(data)
    with pytest.raises(ConfigError, match="arm: got None, expected a platform with an arm"):
        arm_to_urdf(p)
    root = ET.fromstring(platform_to_urdf(p))
    assert [e.get("name") for e in root.findall("link")] == ["uav"] + [f"rotor_{i}" for i in range(8)]
    model = pin.buildModelFromXML(platform_to_urdf(p), pin.JointModelFreeFlyer())
    assert model.nv == 6
    assert pin.computeTotalMass(model) == p.uav.mass
