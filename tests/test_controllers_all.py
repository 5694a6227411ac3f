"""Every UAV controller with every arm controller (all 16 pairs), through the scenario file, each
held to stated tracking bounds."""

import itertools

import numpy as np
import pytest

from aeroarm.controllers import registry
from aeroarm.controllers.asmc import ASMCPoles
from aeroarm.errors import ConfigError
from aeroarm.scenarios.build import load_and_build, run_built

UAV = ["ndobc", "asmc", "geometric", "pid"]
ARM = ["ndob", "asmc", "computed_torque", "pd_gravity"]
PAIRS = list(itertools.product(UAV, ARM))

# What each pair must achieve on the short matched-start helix below (2 s: the UAV on its helix at
# 0.4 m/s forward and 0.94 m/s lateral, the three joints on 10 deg sines that sweep 8.7-10 deg in the
# run). Today's worst pairs reach 2.5 cm (geometric and PID on the coupled plant: no model of the
# arm's reaction) and 0.55 deg; a pair with one gain of the wrong sign misses by metres or tens of
# degrees (test_a_broken_pair_misses_the_bounds). The bounds:
UAV_POSITION_ERROR_MAX = 0.04  # m, |p - p_ref| at every logged sample, inertial frame
JOINT_ERROR_MAX_DEG = 1.0  # deg, |q_i - q_ref,i| on every joint at every logged sample
JOINT_SWEEP_MIN_DEG = 8.0  # deg, the reference moves each joint at least this far (the bound means something)


def _helix(platform: str, plant: str, uav: str, arm: str, duration: float = 2.0) -> dict:
    return {"platform": platform, "sim": {"plant": plant, "duration": duration, "log_rate": 100},
            "initial": {"velocity": [0.4, 0.9424777960769379, 0.0]},
            "reference": {"type": "helix", "arm_amplitude": [10, 10, 10], "arm_period": [12, 10, 8]},
            "controller": {"uav": uav, "arm": arm}}


def shortfalls(platform: str, plant: str, uav: str, arm: str, duration: float = 2.0) -> list[str]:
    """Run the pair on the helix; return what it failed to achieve (empty: it met every bound)."""
    b = load_and_build(_helix(platform, plant, uav, arm, duration))
    assert b.controller.name == f"{uav}+{arm}", b.controller.name  # the pair named is the pair run
    r = run_built(b)
    out = []
    if r.status != "completed" or r.t[-1] < duration - 1e-9:
        out.append(f"ended {r.status} at t = {r.t[-1]:.3f} s: {r.message}")
    e_p = np.sqrt(sum((r[f"p_{c}"] - r[f"ref_p_{c}"]) ** 2 for c in "xyz"))
    if not e_p.max() < UAV_POSITION_ERROR_MAX:
        out.append(f"UAV position error {100 * e_p.max():.2f} cm >= {100 * UAV_POSITION_ERROR_MAX:g} cm")
    n = b.platform.arm.n
    q_ref = np.column_stack([r[f"ref_q_{i}"] for i in range(1, n + 1)])
    e_q = np.degrees(np.abs(np.column_stack([r[f"q_{i}"] for i in range(1, n + 1)]) - q_ref)).max(axis=0)
    for i in np.flatnonzero(~(e_q < JOINT_ERROR_MAX_DEG)):
        out.append(f"joint {i + 1} error {e_q[i]:.3f} deg >= {JOINT_ERROR_MAX_DEG:g} deg")
    sweep = np.degrees(q_ref.max(axis=0) - q_ref.min(axis=0))
    assert np.all(sweep >= JOINT_SWEEP_MIN_DEG), sweep  # a property of the reference, not of the pair
    hits = [int(np.count_nonzero(r[f"joint_limit_{i}"])) for i in range(1, n + 1) if f"joint_limit_{i}" in r.columns]
    if any(hits):
        out.append(f"joints past their limits in {hits} samples")
    return out


@pytest.mark.parametrize("uav,arm", PAIRS)
@pytest.mark.parametrize("platform", ["octo", "hexa"])  # under- and fully actuated UAV laws
def test_every_controller_pair_tracks_the_helix_on_the_coupled_plant(platform, uav, arm):
    assert shortfalls(platform, "coupled", uav, arm) == []


@pytest.mark.slow
@pytest.mark.parametrize("uav,arm", PAIRS)
@pytest.mark.parametrize("platform", ["octo", "hexa"])
def test_every_controller_pair_tracks_the_helix_on_the_decoupled_plant(platform, uav, arm):
    assert shortfalls(platform, "decoupled", uav, arm) == []


def _flip_gain(monkeypatch, field: str, name: str) -> None:
    """Make the gains validated for ``field`` (``controller.uav_gains`` or ``controller.arm_gains``)
    carry ``-name``: a sign error the schema would refuse if a user wrote it."""
    orig = registry.validate_gains

    def flipped(schema, data, where):
        g = orig(schema, data, where)
        if where == field:
            v = getattr(g, name)
            g = g.model_copy(update={name: tuple(-x for x in v) if isinstance(v, tuple) else -v})
        return g

    monkeypatch.setattr(registry, "validate_gains", flipped)


@pytest.mark.parametrize("field,name,uav,arm,missed", [
    ("controller.uav_gains", "pos_kp", "pid", "ndob", "UAV position error"),
    ("controller.uav_gains", "pos_kd", "pid", "computed_torque", "UAV position error"),
    ("controller.arm_gains", "kp_over_H", "ndobc", "pd_gravity", "joint 1 error"),
    ("controller.arm_gains", "kv_over_H", "asmc", "pd_gravity", "joint 3 error"),
])
def test_a_broken_pair_misses_the_bounds(monkeypatch, field, name, uav, arm, missed):
    # The same check on a pair with one gain of the wrong sign: it must report the miss.
    assert shortfalls("hexa", "coupled", uav, arm) == []
    _flip_gain(monkeypatch, field, name)
    found = shortfalls("hexa", "coupled", uav, arm)
    assert any(missed in f for f in found), found


def test_gains_are_validated_with_their_field_names():
    with pytest.raises(ConfigError, match=r"controller\.uav_gains\.k9: got 'an unknown key'"):
        load_and_build({"controller": {"uav": "ndobc", "uav_gains": {"k9": 1.0}}})
    with pytest.raises(ConfigError, match=r"controller\.arm_gains\.omega_o: got -3"):
        load_and_build({"controller": {"uav": "ndobc", "arm": "ndob", "arm_gains": {"omega_o": -3}}})
    # the gains given reach the law: ASMC's position gains follow the 4 /s pole, not the default 5 /s
    b = load_and_build({"controller": {"uav": "asmc", "uav_gains": {"pos_pole": 4.0}, "arm": "pd_gravity"}})
    uav = b.platform.uav
    want, default = (ASMCPoles(pos_pole=p).gains(uav.mass, uav.J) for p in (4.0, 5.0))
    assert b.controller.uav.gains == want and want.k_p != default.k_p
    assert b.controller.uav.params.k_p.tolist() == list(want.k_p)


def test_gains_change_the_behaviour():
    # Softer position poles give a larger error on the same helix: the gains reach the law.
    errs = []
    for pole in (5.0, 2.0):
        b = load_and_build({"platform": "hexa", "sim": {"plant": "decoupled", "duration": 3.0, "log_rate": 100},
                            "initial": {"velocity": [0.4, 0.9424777960769379, 0.0]},
                            "reference": {"type": "helix"}, "disturbances": [{"type": "sinusoid", "target": "uav_force"}],
                            "controller": {"uav": "asmc", "arm": "asmc", "uav_gains": {"pos_pole": pole,
                                                                                       "pos_lambda": pole * 0.6}}})
        r = run_built(b)
        errs.append(np.abs(r["p_y"] - r["ref_p_y"]).max())
    assert errs[1] > 3 * errs[0]


def test_numeric_omega_d_needs_a_filter_longer_than_a_few_steps_on_the_coupled_plant():
    # Spec D.2 suggests tau_f = 2-5 dt for the numeric omega_d. On the coupled plant the octorotor
    # with NDOBC saturates within a few hundredths of a second with 3 ms; 10 ms is stable.
    sat = {}
    for tau in (0.003, 0.01):
        b = load_and_build({"platform": "octo", "sim": {"plant": "coupled", "duration": 0.6, "log_rate": 1000},
                            "initial": {"velocity": [0.4, 0.9424777960769379, 0.0]}, "reference": {"type": "helix"},
                            "controller": {"uav": "ndobc", "arm": "ndob",
                                           "uav_gains": {"omega_d": "numeric", "numeric_tau": tau}}})
        r = run_built(b)
        sat[tau] = float(np.mean(r["saturated"][r.t > 0.1]))
    assert sat[0.003] > 0.5 and sat[0.01] == 0.0


@pytest.mark.parametrize("uav", ["ndobc", "asmc", "geometric"])
@pytest.mark.parametrize("platform", ["octo", "hexa"])
def test_uav_laws_give_the_same_bits_with_float_params(platform, uav):
    # The controllers hand the laws their parameters as lists of floats (converted once); the laws
    # computed on the arrays themselves give the same command, bit for bit, over a disturbed run.
    from aeroarm.controllers import laws_asmc, laws_ndob
    from aeroarm.controllers.base import float_params
    from aeroarm.geometry import quat_to_R

    b = load_and_build({"platform": platform, "sim": {"duration": 0.3, "log_rate": 1000},
                        "initial": {"velocity": [0.4, 0.9424777960769379, 0.0]},
                        "controller": {"uav": uav, "arm": "ndob"}})
    r = run_built(b)
    c = b.controller.uav
    P = c.params if uav == "asmc" else c.P
    Pf = float_params(P)
    assert all(type(x) is not np.ndarray for x in Pf)
    assert any(type(x) is np.ndarray for x in P)
    S1 = S2 = laws_asmc.UAVState.initial() if uav == "asmc" else laws_ndob.uav_initial_state()
    for k in range(len(r.t)):
        p, v, w = (np.array([r[f"{a}_{x}"][k] for x in "xyz"]) for a in ("p", "v", "w"))
        R = quat_to_R(np.array([r[f"quat_{x}"][k] for x in "xyzw"]))
        ref = b.reference(r.t[k])
        if uav == "asmc":
            args = (p, v, R, w, None, ref.p, ref.v, ref.a, ref.rpy)
            f1, M1, S1, _ = laws_asmc.uav_asmc_step(P, S1, *args)
            f2, M2, S2, _ = laws_asmc.uav_asmc_step(Pf, S2, *args)
        else:
            rr = (ref.p, ref.v, ref.a, ref.j, ref.s, ref.psi, ref.psi_d, ref.psi_dd, ref.rpy, ref.rpy_d, ref.rpy_dd)
            u = (np.array([r[f"app_f_{x}"][k] for x in "xyz"]), np.array([r[f"app_M_{x}"][k] for x in "xyz"]))
            f1, M1, S1, _ = laws_ndob.uav_step(P, S1, (p, v, R, w), u, rr)
            f2, M2, S2, _ = laws_ndob.uav_step(Pf, S2, (p, v, R, w), u, rr)
        assert f1.tolist() == f2.tolist() and M1.tolist() == M2.tolist()
