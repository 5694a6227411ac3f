"""Default gains follow from pole specifications and the platform's own nominal model (issue 12, "first hour").

A 1.5 kg quadrotor and a 25 kg octorotor, with URDF arms of 2, 4 and 6 joints (heavy elbow, light wrist), fly
the disturbed helix on the coupled plant with each controller pair's defaults; the disturbances are Table D's,
scaled to the platform as Table D scales them (tests/_scaled.py). Bounds: mean |joint error| within 1 deg
(NDOB arm) or 2 deg (ASMC arm) on every joint, mean UAV position error within 2 cm. The same check fails with
Table D's gains given as numbers (the rules not scaled). The paper's platforms keep Table D's values.
"""

import numpy as np
import pytest

from aeroarm.controllers.asmc import ASMC, ASMCPoles
from aeroarm.controllers.asmc_arm import ArmASMC
from aeroarm.controllers.ndobc import NDOBC, c_bound
from aeroarm.errors import ConfigError
from aeroarm.models.platform import PRESET_DIR, Platform
from aeroarm.models.report import platform_summary
from aeroarm.scenarios.build import load_and_build, run_built
from tests._scaled import disturbed_helix, platform_file, table_d_verbatim, tracking_errors

JOINT_BOUND_DEG = {"ndob": 1.0, "asmc": 2.0}
POSITION_BOUND_M = 0.02
PAIRS = [("ndobc", "ndob"), ("asmc", "asmc"), ("ndobc", "asmc"), ("asmc", "ndob")]
#: Every UAV controller whose defaults are held to the bounds (Lee's geometric controller cannot be: it has
#: no disturbance rejection, test_geometric_error_floor_is_the_weight_error_over_k_x).
DEFAULT_PAIRS = PAIRS + [("pid", "ndob"), ("pid", "asmc")]


@pytest.fixture(scope="module")
def platforms(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("scaled")
    return {(u, n): platform_file(tmp, u, n) for u in ("quad", "octo25") for n in (2, 4, 6)}


def fly(platform, uav, arm, duration, gains=None):
    """Fly the scaled disturbed helix; the list of bounds it breaks (empty: it flies and tracks)."""
    d = disturbed_helix(platform, uav, arm, duration)
    if gains is not None:
        d["controller"]["uav_gains"], d["controller"]["arm_gains"] = gains
    try:
        r = run_built(load_and_build(d))
    except ConfigError as exc:
        return [f"refused: {exc}"]
    n = len(d["reference"]["arm_amplitude"])
    if r.status != "completed":
        return [f"{r.status}: {r.message}"]
    e_p, e_q = tracking_errors(r, n)
    bad = []
    if not e_p < POSITION_BOUND_M:
        bad.append(f"mean position error {100 * e_p:.2f} cm")
    for i, e in enumerate(e_q, start=1):
        if not e < JOINT_BOUND_DEG[arm]:
            bad.append(f"joint {i} mean error {e:.2f} deg")
    return bad


# -- the rules -----------------------------------------------------------------------------------
def test_ndobc_defaults_build_on_a_small_quadrotor_with_c_from_its_inertia(platforms):
    # Before the rule, c = 1 kg m^2/s was fixed and the 1.5 kg quadrotor failed with "c < 0.1055".
    p = Platform.from_file(platforms[("quad", 2)])
    c = NDOBC(p, dt=0.001)
    lam = float(np.linalg.eigvalsh(p.uav.J)[0])
    assert c.P.c == pytest.approx(lam / 0.36)
    assert c.P.c < 0.5 * c_bound(c.P.K_R, c.P.K_w, c.P.J)
    assert c.P.k2 == pytest.approx(np.full(3, 8.0 * p.uav.mass))


@pytest.mark.parametrize("preset", ["octo_s1000", "hexa_tilted"])
def test_the_paper_platforms_keep_table_d_values(preset):
    p = Platform.from_file(PRESET_DIR / f"{preset}.yaml")
    c = NDOBC(p, dt=0.001)
    assert c.P.c == 1.0 and c.P.k2.tolist() == [60.0] * 3
    a = ASMC(p, dt=0.001)
    assert a.params.bound_p.tolist() == [30.0] * 3 and a.params.bound_o.tolist() == [5.0] * 3
    assert a.params.k_v.tolist() == [90.0] * 3
    arm = ArmASMC(p.arm, dt=0.001)
    assert arm.bound.tolist() == [2.0] * 3


def test_asmc_projection_bounds_grow_with_a_heavier_platform(platforms):
    # A 25 kg UAV meets 20 % mass error (49 N) alone: Table D's fixed 30 N bound would cut the estimate.
    p = Platform.from_file(platforms[("octo25", 6)])
    a = ASMC(p, dt=0.001)
    assert a.params.bound_p.tolist() == [4.0 * 25.0] * 3
    assert a.params.bound_o.tolist() == [8.0 * 4.6] * 3
    arm = ArmASMC(p.arm, dt=0.001)
    Hd = np.diag(p.arm.H(p.arm.q_home))
    assert arm.bound.tolist() == np.maximum(2.0, 40.0 * Hd).tolist() and arm.bound.max() > 2.0
    # explicit bounds are kept
    assert ASMC(p, ASMCPoles(bound_p=(7.0, 7.0, 7.0)), dt=0.001).params.bound_p.tolist() == [7.0] * 3


def test_gain_errors_name_the_field_as_the_user_wrote_it(platforms):
    f = str(platforms[("quad", 2)])
    with pytest.raises(ConfigError, match=r"^scenario: controller\.uav_gains\.c: got 1\.0, expected c < "):
        load_and_build({"platform": f, "controller": {"uav": "ndobc", "arm": "ndob", "uav_gains": {"c": 1.0}}})
    with pytest.raises(ConfigError, match=r"^scenario: controller\.uav_gains\.c_time: got 0\.01, expected c_time > "):
        load_and_build({"platform": f, "controller": {"uav": "ndobc", "arm": "ndob", "uav_gains": {"c_time": 0.01}}})
    with pytest.raises(ConfigError, match=r"^scenario: controller\.arm_gains\.omega_o: got 500"):
        load_and_build({"platform": f, "controller": {"uav": "ndobc", "arm": "ndob", "arm_gains": {"omega_o": 500}}})
    with pytest.raises(ConfigError, match=r"^scenario: controller\.uav_gains\.K_dp: got 300"):
        load_and_build({"platform": f, "controller": {"uav": "ndobc", "arm": "ndob", "uav_gains": {"K_dp": 300}}})


def test_check_prints_the_derived_gains_and_bandwidths(platforms):
    s = platform_summary(Platform.from_file(platforms[("quad", 4)]))
    assert "default gains on this nominal model" in s
    for name in ("ndobc", "geometric", "asmc", "pid", "ndob", "computed_torque", "pd_gravity"):
        assert any(line.strip().startswith(name + " ") for line in s.splitlines()), name
    assert "refused" not in s
    # the quadrotor's own numbers: k2 = 8 m = 12 N s/m, c = lambda_min(J)/0.36, ASMC's triple pole at 5 1/s
    assert "k2 = 12 N s/m" in s and "c = 0.05556 kg m^2/s" in s
    assert "K_v = 18 N s/m" in s and "poles -5, -5, -5 1/s (bandwidth 5 rad/s)" in s
    assert "poles -12, -12, -12 1/s (bandwidth 12 rad/s)" in s  # the arm ASMC on every joint
    paper = platform_summary(Platform.from_file(PRESET_DIR / "octo_s1000.yaml"))
    assert "k2 = 60 N s/m" in paper and "c = 1 kg m^2/s (D.4 bound 2.624)" in paper


# -- flying with the defaults --------------------------------------------------------------------
@pytest.mark.parametrize("uav_platform, n, uav, arm", [
    ("quad", 4, "ndobc", "ndob"), ("octo25", 4, "asmc", "asmc"), ("quad", 2, "asmc", "ndob"),
    ("octo25", 6, "ndobc", "asmc"), ("quad", 4, "pid", "ndob"), ("octo25", 4, "pid", "asmc")])
def test_scaled_platforms_fly_and_track_with_the_defaults_short(platforms, uav_platform, n, uav, arm):
    assert fly(platforms[(uav_platform, n)], uav, arm, 3.0) == []


@pytest.mark.parametrize("uav_platform, n, uav, arm", [("quad", 2, "ndobc", "ndob"), ("octo25", 2, "asmc", "asmc")])
def test_table_d_gains_as_numbers_fail_the_same_check_short(platforms, uav_platform, n, uav, arm):
    assert fly(platforms[(uav_platform, n)], uav, arm, 3.0, gains=table_d_verbatim(uav, arm, n)) != []


@pytest.mark.slow
@pytest.mark.parametrize("uav, arm", DEFAULT_PAIRS)
@pytest.mark.parametrize("n", [2, 4, 6])
@pytest.mark.parametrize("uav_platform", ["quad", "octo25"])
def test_scaled_platforms_fly_and_track_with_the_defaults(platforms, uav_platform, n, uav, arm):
    # The whole disturbed helix (30 s, three turns).
    assert fly(platforms[(uav_platform, n)], uav, arm, 30.0) == []


@pytest.mark.slow
@pytest.mark.parametrize("uav, arm", PAIRS)
@pytest.mark.parametrize("n", [2, 6])
@pytest.mark.parametrize("uav_platform", ["quad", "octo25"])
def test_table_d_gains_as_numbers_fail_the_same_check(platforms, uav_platform, n, uav, arm):
    assert fly(platforms[(uav_platform, n)], uav, arm, 10.0, gains=table_d_verbatim(uav, arm, n)) != []


def test_explicit_arm_gains_of_the_wrong_length_name_their_field(platforms):
    # Was a bare ValueError (an internal error at the command line) before.
    f = str(platforms[("quad", 4)])
    with pytest.raises(ConfigError, match=r"^scenario: controller\.arm_gains\.k_v: got \[1\.0, 2\.0\], expected one "
                                          r"value or 4 values"):
        load_and_build({"platform": f, "controller": {"uav": "asmc", "arm": "asmc", "arm_gains": {
            "lambda_q": 8.0, "k_v": [1.0, 2.0], "k_p": 1.0, "gamma": 1.0}}})


def _weight_only(platform, uav: str, duration: float) -> tuple[dict, object]:
    """The scaled helix with its model errors (20 % mass, the arm the UAV model leaves out) and no
    sinusoids: the UAV meets a constant weight error."""
    d = disturbed_helix(platform, uav, "ndob", duration)
    d["disturbances"] = []
    b = load_and_build(d)
    return b, run_built(b)


def _steady_mean_error(r, period: float = 10.0) -> np.ndarray:
    """Mean of p - p_ref [m] per axis over the last helix turn (``period`` [s]), inertial frame."""
    e = np.column_stack([r[f"p_{c}"] - r[f"ref_p_{c}"] for c in "xyz"])
    return e[r.t > r.t[-1] - period].mean(axis=0)


@pytest.mark.parametrize("uav_platform", ["quad", "octo25"])
def test_pid_integrator_bound_covers_the_weight_error(platforms, uav_platform):
    # The weight error here is (M_true - m) g / m = 0.3 g (2.9 m/s^2): the former bound |k_i int e| <= 2 m/s^2
    # held the integrator short of it and left (2.9 - 2) / k_p of steady sag (-2.7 cm, docs/findings.md).
    b, r = _weight_only(platforms[(uav_platform, 2)], "pid", 20.0)
    truth, nominal = b.plant_platform, b.platform
    bias = (truth.uav.mass + truth.arm.moving_mass - nominal.uav.mass) * nominal.g / nominal.uav.mass
    assert 0.25 * nominal.g < bias < b.controller.uav.gains.pos_i_max[2]  # the bound covers it
    assert r.status == "completed" and abs(_steady_mean_error(r)[2]) < 1e-3


@pytest.mark.parametrize("uav_platform", ["quad", "octo25"])
def test_geometric_error_floor_is_the_weight_error_over_k_x(platforms, uav_platform):
    # Lee's geometric controller has no integral and no disturbance estimate (by design), so a weight its
    # nominal model misses leaves e_z = -dW / k_x in steady state (Lee 2010, "uniformly ultimately bounded"),
    # whatever the platform: -8.6 cm with 20 % mass error and the arm (the UAV model leaves it out) under the
    # default k_x = 32 m. Meeting 2 cm needs k_x / m >= dW / (m 2 cm) = 145 1/s^2, poles near (s + 12)^2, too
    # close to the 20 rad/s attitude loop for a cascade: the 2 cm bound is not asked of it (docs/findings.md).
    b, r = _weight_only(platforms[(uav_platform, 2)], "geometric", 20.0)
    truth, nominal = b.plant_platform, b.platform
    dW = (truth.uav.mass + truth.arm.moving_mass - nominal.uav.mass) * nominal.g
    k_x = b.controller.uav.P.kx[2]
    assert k_x == pytest.approx(32.0 * nominal.uav.mass)
    e = _steady_mean_error(r)
    assert r.status == "completed" and e[2] == pytest.approx(-dW / k_x, rel=0.01)
    assert dW / k_x > POSITION_BOUND_M


@pytest.mark.slow
def test_geometric_gives_the_same_closed_loop_on_both_platforms(platforms):
    # Its defaults scale all the same: the same disturbance-to-weight ratio gives the same error on 1.5 kg and
    # on 25 kg (about 10.5 cm on the disturbed helix: the floor above and the sinusoids' response).
    e = {}
    for u in ("quad", "octo25"):
        d = disturbed_helix(platforms[(u, 2)], "geometric", "ndob", 10.0)
        r = run_built(load_and_build(d))
        assert r.status == "completed"
        e[u], _ = tracking_errors(r, 2)
    assert e["quad"] == pytest.approx(e["octo25"], rel=0.05), e
    assert e["quad"] > POSITION_BOUND_M
