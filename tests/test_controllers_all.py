"""Every UAV controller with every arm controller, on both plants, through the scenario file."""

import numpy as np
import pytest

from aeroarm.errors import ConfigError
from aeroarm.scenarios.build import load_and_build, run_built

UAV = ["ndobc", "asmc", "geometric", "pid"]
ARM = ["ndob", "asmc", "computed_torque", "pd_gravity"]


@pytest.mark.parametrize("plant", ["decoupled", "coupled"])
@pytest.mark.parametrize("platform", ["octo", "hexa"])
def test_every_controller_pair_runs_and_tracks(platform, plant):
    # A short matched-start helix with the arm moving: each pair completes and tracks to a few cm.
    for uav, arm in zip(UAV, ARM):
        b = load_and_build({"platform": platform, "sim": {"plant": plant, "duration": 2.0, "log_rate": 100},
                            "initial": {"velocity": [0.4, 0.9424777960769379, 0.0]},
                            "reference": {"type": "helix", "arm_amplitude": [10, 10, 10], "arm_period": [12, 10, 8]},
                            "controller": {"uav": uav, "arm": arm}})
        r = run_built(b)
        assert r.status == "completed", (uav, arm, r.message)
        e = np.sqrt(sum((r[f"p_{c}"] - r[f"ref_p_{c}"]) ** 2 for c in "xyz"))
        eq = np.abs(np.column_stack([r[f"q_{i}"] - r[f"ref_q_{i}"] for i in (1, 2, 3)]))
        assert e.max() < 0.05, (uav, arm, e.max())
        assert np.degrees(eq.max()) < 2.0, (uav, arm, np.degrees(eq.max()))


def test_gains_are_validated_with_their_field_names():
    with pytest.raises(ConfigError, match=r"controller\.uav_gains\.k9: got 'an unknown key'"):
        load_and_build({"controller": {"uav": "ndobc", "uav_gains": {"k9": 1.0}}})
    with pytest.raises(ConfigError, match=r"controller\.arm_gains\.omega_o: got -3"):
        load_and_build({"controller": {"uav": "ndobc", "arm": "ndob", "arm_gains": {"omega_o": -3}}})
    b = load_and_build({"controller": {"uav": "asmc", "uav_gains": {"pos_pole": 4.0}, "arm": "pd_gravity"}})
    assert b.controller.uav is not None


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
