"""Disturbance models (spec Part 1 F, Part 2 Table D): closed forms, branch physics, schema errors."""

from __future__ import annotations

import math
from typing import Optional

import numpy as np
import pytest
from pydantic import ValidationError

from aeroarm.config import Strict, validate
from aeroarm.disturbances.base import DisturbanceContext, DisturbanceWrench, total_wrench
from aeroarm.disturbances.models import (
    K_AX_MAX,
    TABLE_D_SINUSOIDS,
    Branch,
    Constant,
    CuttingLoad,
    Gust,
    Sinusoid,
    cantilever_params,
    table_d_sinusoids,
)
from aeroarm.disturbances.schema import (
    BranchSpec,
    DisturbanceSpec,
    GustSpec,
    SinusoidSpec,
    build_disturbance,
    build_disturbances,
    parse_disturbance,
)
from aeroarm.errors import ConfigError

N_JOINTS = 3


def ctx(t: float = 0.0, p_ee=(0.0, 0.0, 0.0), v_ee=(0.0, 0.0, 0.0), n: int = N_JOINTS) -> DisturbanceContext:
    z3 = np.zeros(3)
    return DisturbanceContext(
        t=t,
        p_W=z3.copy(),
        R_WB=np.eye(3),
        v_W=z3.copy(),
        w_B=z3.copy(),
        q=np.zeros(n),
        qd=np.zeros(n),
        p_ee_W=np.array(p_ee, dtype=float),
        v_ee_W=np.array(v_ee, dtype=float),
    )


def wrench(d, t: float, c: Optional[DisturbanceContext] = None, n: int = N_JOINTS) -> DisturbanceWrench:
    out = DisturbanceWrench(n)
    d.add_to(t, c if c is not None else ctx(t, n=n), out)
    return out


def F_ee(branch: Branch, t: float, p, v=(0.0, 0.0, 0.0)) -> np.ndarray:
    return wrench(branch, t, ctx(t, p, v)).F_ee_W


def u_dir(theta: float, phi: float) -> np.ndarray:
    """Branch direction u(theta_b, phi_b) of spec Part 1 F."""
    return np.array([math.cos(theta) * math.cos(phi), math.cos(theta) * math.sin(phi), math.sin(theta)])


# ----------------------------------------------------------------------------------------------
# Sinusoids, constants, gust, cutting load
# ----------------------------------------------------------------------------------------------


def test_table_d_sinusoid_values_are_the_spec_numbers():
    A, f, ph = TABLE_D_SINUSOIDS["uav_force"]
    assert A == (8.0, 10.0, 8.0) and f == (0.20, 0.25, 0.30)
    assert ph == pytest.approx((0.0, math.pi / 4, math.pi / 2))
    A, f, ph = TABLE_D_SINUSOIDS["uav_moment"]
    assert A == (0.5, 0.5, 0.15) and f == (0.5, 0.4, 0.3)
    assert ph == pytest.approx((0.0, math.pi / 3, 2 * math.pi / 3))
    A, f, ph = TABLE_D_SINUSOIDS["joint"]
    assert A == (0.20, 0.40, 0.15) and f == (0.5, 0.8, 1.0)
    assert ph == pytest.approx((0.0, math.pi / 3, 2 * math.pi / 3))


@pytest.mark.parametrize("t", [0.0, 1.0, 1.3, 2.5, 17.2])
def test_sinusoid_uav_force_closed_form(t):
    s = Sinusoid.table_d("uav_force")
    w = wrench(s, t)
    expected = [
        8.0 * math.sin(2 * math.pi * 0.20 * t),
        10.0 * math.sin(2 * math.pi * 0.25 * t + math.pi / 4),
        8.0 * math.sin(2 * math.pi * 0.30 * t + math.pi / 2),
    ]
    np.testing.assert_allclose(w.force_W, expected, rtol=0, atol=1e-12)
    assert not np.any(w.moment_B) and not np.any(w.joint) and not np.any(w.F_ee_W)


def test_sinusoid_chosen_points():
    # t = 1 s: x: 8 sin(0.4 pi); y: 10 sin(pi/2 + pi/4) = 10/sqrt2; z: 8 sin(0.6 pi + pi/2) = 8 cos(0.6 pi)
    w = wrench(Sinusoid.table_d("uav_force"), 1.0)
    np.testing.assert_allclose(
        w.force_W, [8 * math.sin(0.4 * math.pi), 10 / math.sqrt(2), 8 * math.cos(0.6 * math.pi)], atol=1e-12
    )
    # moment at t = 0: 0, 0.5 sin(pi/3), 0.15 sin(2pi/3) (body frame)
    w = wrench(Sinusoid.table_d("uav_moment"), 0.0)
    np.testing.assert_allclose(w.moment_B, [0.0, 0.5 * math.sqrt(3) / 2, 0.15 * math.sqrt(3) / 2], atol=1e-12)
    # joint at t = 0.5 s: 0.2 sin(pi/2) = 0.2; 0.4 sin(0.8 pi + pi/3); 0.15 sin(pi + 2pi/3)
    w = wrench(Sinusoid.table_d("joint"), 0.5)
    np.testing.assert_allclose(
        w.joint,
        [0.2, 0.4 * math.sin(0.8 * math.pi + math.pi / 3), 0.15 * math.sin(math.pi + 2 * math.pi / 3)],
        atol=1e-12,
    )


def test_sinusoid_scale_offset_window_and_ee_target():
    s1 = Sinusoid.table_d("uav_moment")
    s05 = Sinusoid.table_d("uav_moment", scale=0.5)
    np.testing.assert_allclose(wrench(s05, 3.7).moment_B, 0.5 * wrench(s1, 3.7).moment_B, atol=1e-15)
    s = Sinusoid(
        "ee_force",
        [1.0, 2.0, 3.0],
        [1.0, 1.0, 1.0],
        [0.0, 0.0, 0.0],
        offset=[0.5, 0.0, -1.0],
        scale=2.0,
        t_start=1.0,
        t_stop=2.0,
    )
    assert not np.any(wrench(s, 0.999).F_ee_W)
    assert not np.any(wrench(s, 2.0).F_ee_W)
    # t = 1.25: sin(2 pi 1.25) = 1 -> 2*[1,2,3] + offset (not scaled)
    np.testing.assert_allclose(wrench(s, 1.25).F_ee_W, [2.5, 4.0, 5.0], atol=1e-12)
    np.testing.assert_allclose(s.value(1.25), [2.5, 4.0, 5.0], atol=1e-12)


def test_table_d_sinusoids_helper():
    ds = table_d_sinusoids(scale=0.5)
    assert [d.name for d in ds] == ["dist.uav_force", "dist.uav_moment", "dist.arm"]
    w = total_wrench(ds, 2.0, ctx(2.0), N_JOINTS)
    np.testing.assert_allclose(w.force_W, 0.5 * wrench(Sinusoid.table_d("uav_force"), 2.0).force_W)
    np.testing.assert_allclose(w.joint, 0.5 * wrench(Sinusoid.table_d("joint"), 2.0).joint)


def test_sinusoid_adds_into_what_is_there():
    s = Sinusoid.table_d("uav_force")
    out = DisturbanceWrench(N_JOINTS, force_W=np.array([1.0, 1.0, 1.0]))
    s.add_to(1.0, ctx(1.0), out)
    np.testing.assert_allclose(out.force_W, 1.0 + wrench(s, 1.0).force_W)


def test_constant_window_and_targets():
    c = Constant(
        force_W=[1, 2, 3],
        moment_B=[0.1, 0, 0],
        joint=[0.5, 0, -0.5],
        F_ee_W=[0, 0, -2],
        t_start=1.0,
        t_stop=3.0,
        scale=2.0,
    )
    w = wrench(c, 0.5)
    assert not any(np.any(getattr(w, k)) for k in ("force_W", "moment_B", "joint", "F_ee_W"))
    w = wrench(c, 1.0)
    np.testing.assert_array_equal(w.force_W, [2, 4, 6])
    np.testing.assert_array_equal(w.moment_B, [0.2, 0, 0])
    np.testing.assert_array_equal(w.joint, [1.0, 0, -1.0])
    np.testing.assert_array_equal(w.F_ee_W, [0, 0, -4])
    assert not np.any(wrench(c, 3.0).force_W)
    with pytest.raises(ConfigError, match="t_stop"):
        Constant(force_W=[1, 0, 0], t_start=2.0, t_stop=1.0)


def test_gust_closed_form_peak_support_and_impulse():
    g = Gust()  # Table D: 10 N, n_g = [2,1,0]/sqrt5, t_g = 8 s, T_g = 3 s
    n_g = np.array([2.0, 1.0, 0.0]) / math.sqrt(5.0)
    np.testing.assert_allclose(wrench(g, 9.5).force_W, 10.0 * n_g, atol=1e-12)
    assert g.magnitude(9.5) == pytest.approx(10.0)
    for t in (0.0, 7.999, 11.001, 30.0):
        assert not np.any(wrench(g, t).force_W)
    for t in (8.0, 11.0):  # continuous at both ends
        assert np.linalg.norm(wrench(g, t).force_W) < 1e-12
    # t_g + T_g/4: (F/2)(1 - cos(pi/2)) = F/2
    np.testing.assert_allclose(wrench(g, 8.75).force_W, 5.0 * n_g, atol=1e-12)
    # Impulse over the gust = F T_g / 2 (the composite trapezoid is exact to O(h^2) here)
    ts = np.linspace(7.0, 12.0, 50001)
    mags = np.array([wrench(g, t).force_W @ n_g for t in ts])
    impulse = float(np.sum(0.5 * (mags[1:] + mags[:-1]) * np.diff(ts)))
    assert impulse == pytest.approx(10.0 * 3.0 / 2.0, rel=1e-6)
    # direction stays n_g
    w = wrench(g, 9.0).force_W
    assert np.linalg.norm(w - (w @ n_g) * n_g) < 1e-12


def test_gust_scale_and_refusals():
    g = Gust(peak_force=4.0, direction=[0, 0, 3], t_start=1.0, duration=2.0, scale=0.5)
    np.testing.assert_allclose(wrench(g, 2.0).force_W, [0, 0, 2.0], atol=1e-12)
    with pytest.raises(ConfigError, match="duration"):
        Gust(duration=0.0)
    with pytest.raises(ConfigError, match="direction"):
        Gust(direction=[0, 0, 0])


def test_cutting_load_onset_hold_release():
    c = CuttingLoad()  # Table D: +6 N along x at the EE on [16, 20) s, 0.5 s onset
    assert not np.any(wrench(c, 15.999).F_ee_W)
    np.testing.assert_allclose(wrench(c, 16.0).F_ee_W, [0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(wrench(c, 16.25).F_ee_W, [3.0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(wrench(c, 16.5).F_ee_W, [6.0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(wrench(c, 19.999).F_ee_W, [6.0, 0, 0], atol=1e-12)
    assert not np.any(wrench(c, 20.0).F_ee_W)
    assert not np.any(wrench(c, 20.0).force_W)


# ----------------------------------------------------------------------------------------------
# Cantilever helper (spec Part 1 F table: E = 8 GPa, rho = 900, zeta = 0.05)
# ----------------------------------------------------------------------------------------------

# (d [mm], L [m], K [N m/rad], k [N/m], C [N m s/rad]) as printed in spec Part 1 F.
SPEC_F_TABLE = [
    (5, 0.3, "2.5", "27", "0.002"),
    (5, 0.5, "1.5", "5.9", "0.003"),
    (5, 1.0, "0.74", "0.74", "0.007"),
    (10, 0.3, "39", "440", "0.016"),
    (10, 0.5, "24", "94", "0.026"),
    (10, 1.0, "12", "12", "0.053"),
    (15, 0.3, "200", "2200", "0.053"),
    (15, 0.5, "120", "480", "0.089"),
    (15, 1.0, "60", "60", "0.18"),
]


def _printed_tol(s: str) -> float:
    """Half a unit of the last printed digit: of the last decimal ("0.003" -> 5e-4), or of the
    second significant digit of an integer ("2200" -> 50, "39" -> 0.5)."""
    if "." in s:
        return 0.5 * 10.0 ** -len(s.split(".")[1])
    return 0.5 * 10.0 ** max(0, len(s) - 2)


@pytest.mark.parametrize("d_mm,L,K,k,C", SPEC_F_TABLE)
def test_cantilever_params_match_spec_table(d_mm, L, K, k, C):
    p = cantilever_params(d_mm * 1e-3, L)
    for got, printed in ((p.K, K), (p.k, k), (p.C, C)):
        assert abs(got - float(printed)) <= _printed_tol(printed), (got, printed)


def test_cantilever_params_formulas():
    p = cantilever_params(0.010, 0.5, youngs_modulus=8e9, density=900.0, damping_ratio=0.05)
    I_a = math.pi * 0.01**4 / 64
    assert p.I_a == pytest.approx(I_a)
    assert p.K == pytest.approx(3 * 8e9 * I_a / 0.5)
    assert p.k == pytest.approx(p.K / 0.25)
    assert p.m_b == pytest.approx(900 * math.pi * 0.01**2 / 4 * 0.5)
    assert p.I_b == pytest.approx(p.m_b * 0.25 / 3)
    assert p.C == pytest.approx(2 * 0.05 * math.sqrt(p.K * p.I_b))
    assert cantilever_params(0.010, 0.5, foliage_factor=4.0).C == pytest.approx(2.0 * p.C)
    assert (p.K, p.k, p.C) == pytest.approx((23.56, 94.25, 0.02634), rel=1e-3)
    with pytest.raises(ConfigError, match="diameter"):
        cantilever_params(0.0, 0.5)


# ----------------------------------------------------------------------------------------------
# Branch model (spec Part 1 F)
# ----------------------------------------------------------------------------------------------

P_B = np.array([1.0, -2.0, 3.0])


def _branch(u0=(1.0, 0.0, 0.0), K=20.0, C=0.0, **kw) -> Branch:
    return Branch(K_b=K, C_b=C, p_B_W=P_B, u0=u0, t_contact=0.0, **kw)


@pytest.mark.parametrize("model", ["paper", "isotropic"])
def test_branch_zero_force_at_rest(model):
    u0 = u_dir(0.3, -1.1)
    b = _branch(u0=u0, C=0.05, model=model)
    assert np.linalg.norm(F_ee(b, 1.0, P_B + 0.5 * u0)) < 1e-12
    # radial motion does not bend the rod (no axial stiffness): still zero
    assert np.linalg.norm(F_ee(b, 1.0, P_B + 0.7 * u0, 0.3 * u0)) < 1e-12
    # at rest at contact with a relative hinge (Table D hover.branch geometry)
    r = Branch(
        K_b=24.0, C_b=0.026, offset_W=[0, 0.5, 0], u0=[0, -1, 0], t_contact=12.0, cut_time=20.0, model=model
    )
    p = np.array([0.3, 0.1, 2.0])
    assert np.linalg.norm(F_ee(r, 12.0, p)) < 1e-12
    np.testing.assert_allclose(r.hinge_W, p + [0, 0.5, 0])
    assert np.linalg.norm(F_ee(r, 15.0, p)) < 1e-12


@pytest.mark.parametrize("eps", [0.02, 0.05, 0.1])
def test_paper_and_isotropic_agree_for_a_horizontal_branch(eps):
    """For u0 horizontal and deflections |theta|, |phi| <= eps:
    F_paper = -(K/L)(theta e_th + phi/cos(theta) e_ph),
    F_iso = -(K/L)(sin(theta)cos(phi) e_th + sin(phi) e_ph),
    so |F_paper - F_iso| <= (K/L) eps^3 (5/6 + 1/(2 cos eps)) (Taylor remainders of sin, cos, sec),
    while |F| ~ (K/L) eps: the models agree to O(eps^2) relative.
    """
    K, L = 24.0, 0.5
    bp = _branch(K=K, model="paper")
    bi = _branch(K=K, model="isotropic")
    bound = (K / L) * eps**3 * (5.0 / 6.0 + 1.0 / (2.0 * math.cos(eps)))
    worst = 0.0
    for th, ph in [
        (eps, 0.0),
        (0.0, eps),
        (eps, eps),
        (-eps, eps),
        (eps, -eps),
        (-eps, -eps),
        (0.3 * eps, -0.8 * eps),
    ]:
        p = P_B + L * u_dir(th, ph)
        fp, fi = F_ee(bp, 1.0, p), F_ee(bi, 1.0, p)
        err = float(np.linalg.norm(fp - fi))
        worst = max(worst, err / bound)
        assert err <= bound, (th, ph, err, bound)
        assert np.linalg.norm(fp) > 0.5 * K / L * abs(max(abs(th), abs(ph)))
    assert worst > 0.05  # the bound is not vacuous: the difference is genuinely O(eps^3)


def test_paper_and_isotropic_damping_agree_for_a_horizontal_branch():
    """Damping: paper -(C/L^2)(e_th e_th^T + sec^2(theta) e_ph e_ph^T) v; isotropic -(C/L^2)(I - u u^T) v.
    Identical at theta = 0; the gap is (C/L^2) tan^2(theta) |e_ph . v|."""
    C, L = 0.03, 0.6
    v = np.array([0.3, -0.7, 0.4])
    for th in (0.0, 0.02, 0.1):
        u = u_dir(th, 0.0)
        bp, bi = _branch(u0=u, K=0.0, C=C), _branch(u0=u, K=0.0, C=C, model="isotropic")
        p = P_B + L * u
        fp, fi = F_ee(bp, 1.0, p, v), F_ee(bi, 1.0, p, v)
        e_ph = np.array([0.0, 1.0, 0.0])
        gap = C / L**2 * math.tan(th) ** 2 * abs(e_ph @ v)
        assert np.linalg.norm(fp - fi) <= gap * (1 + 1e-9) + 1e-15
        assert np.linalg.norm(fp) > 0


def _potential_paper(p, K, u0):
    r = p - P_B
    th = math.atan2(r[2], math.hypot(r[0], r[1]))
    ph = math.atan2(r[1], r[0])
    th0 = math.atan2(u0[2], math.hypot(u0[0], u0[1]))
    ph0 = math.atan2(u0[1], u0[0])
    d = np.array([th - th0, (ph - ph0 + math.pi) % (2 * math.pi) - math.pi])
    return 0.5 * d @ K @ d


def _fd_grad(U, p, h=1e-6):
    g = np.zeros(3)
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        g[i] = (U(p + e) - U(p - e)) / (2 * h)
    return g


def test_paper_branch_force_is_minus_the_gradient_of_the_spring_potential():
    """Virtual work: F_ee = -d/dp_ee (1/2 delta^T K_b delta), K_b symmetric with coupling, no damping."""
    K = np.array([[20.0, 3.0], [3.0, 12.0]])
    rng = np.random.default_rng(3)
    for _ in range(20):
        u0 = u_dir(rng.uniform(-0.8, 0.8), rng.uniform(-math.pi, math.pi))
        b = _branch(u0=u0, K=K)
        th0 = math.asin(u0[2])
        ph0 = math.atan2(u0[1], u0[0])
        p = P_B + rng.uniform(0.3, 1.2) * u_dir(th0 + rng.uniform(-0.4, 0.4), ph0 + rng.uniform(-0.6, 0.6))
        F = F_ee(b, 1.0, p)
        g = _fd_grad(lambda x, u0=u0: _potential_paper(x, K, u0), p)
        np.testing.assert_allclose(F, -g, rtol=1e-6, atol=1e-7)
        assert not np.allclose(F, g, atol=1e-3)  # the check can tell the sign


def test_isotropic_and_axial_forces_are_minus_gradients():
    """Isotropic: F = K (I - u u^T) u0 / L = -grad K (1 - u . u0); axial: -grad (1/2) k_ax (L - L_g)^2."""
    K, k_ax = 15.0, 2000.0
    u0 = u_dir(0.9, 2.0)
    L_g = 0.8
    b = Branch(K_b=K, p_B_W=P_B, u0=u0, k_ax=k_ax, model="isotropic", t_contact=1.0)
    F_ee(b, 1.0, P_B + L_g * u0)  # latch L_g at contact

    def U(x):
        r = x - P_B
        L = np.linalg.norm(r)
        return K * (1.0 - (r / L) @ u0) + 0.5 * k_ax * (L - L_g) ** 2

    rng = np.random.default_rng(7)
    for _ in range(10):
        p = P_B + rng.uniform(0.7, 0.9) * u_dir(0.9 + rng.uniform(-0.3, 0.3), 2.0 + rng.uniform(-0.3, 0.3))
        np.testing.assert_allclose(F_ee(b, 2.0, p), -_fd_grad(U, p), rtol=1e-6, atol=1e-6)


def test_axial_stiffness_pulls_back_along_the_branch():
    b = Branch(K_b=24.0, offset_W=[0.0, 0.5, 0.0], k_ax=1000.0, t_contact=0.0)
    p0 = np.array([0.0, 0.0, 1.0])
    F_ee(b, 0.0, p0)
    u = np.array([0.0, -1.0, 0.0])
    np.testing.assert_allclose(F_ee(b, 0.1, p0 + 0.01 * u), -1000.0 * 0.01 * u, atol=1e-9)
    with pytest.raises(ConfigError, match="k_ax"):
        Branch(K_b=24.0, offset_W=[0, 0.5, 0], k_ax=2 * K_AX_MAX)
    with pytest.raises(ConfigError, match="k_ax"):
        Branch(K_b=24.0, offset_W=[0, 0.5, 0], k_ax=10.0, mode="push", n_c=[1, 0, 0])


@pytest.mark.parametrize("model", ["paper", "isotropic"])
def test_branch_damping_dissipates(model):
    """Power of the damping force F . v <= 0 (= -delta_dot^T C_b delta_dot for the paper model)."""
    Cm = np.array([[0.05, 0.02], [0.02, 0.03]]) if model == "paper" else 0.04
    rng = np.random.default_rng(11)
    for _ in range(50):
        u0 = u_dir(rng.uniform(-1.2, 1.2), rng.uniform(-math.pi, math.pi))
        b = _branch(u0=u0, K=0.0, C=Cm, model=model)
        p = P_B + rng.uniform(0.2, 1.0) * u_dir(rng.uniform(-1.5, 1.5), rng.uniform(-math.pi, math.pi))
        v = rng.normal(size=3)
        F = F_ee(b, 1.0, p, v)
        assert F @ v <= 1e-15
        r = p - P_B
        v_t = v - (v @ r) / (r @ r) * r
        if np.linalg.norm(v_t) > 1e-3:
            assert F @ v < 0.0


def test_push_mode_releases_when_pulled_away_and_grasp_holds():
    # horizontal branch along +x, EE approaching along +y
    kw = dict(u0=(1.0, 0.0, 0.0), K=24.0, C=0.0)
    push = _branch(mode="push", n_c=(0.0, 1.0, 0.0), **kw)
    grasp = _branch(mode="grasp", **kw)
    L = 0.5
    pushed = P_B + L * u_dir(0.0, 0.05)
    pulled = P_B + L * u_dir(0.0, -0.05)
    F = F_ee(push, 1.0, pushed)
    assert F[1] < -1.0  # the branch pushes back against the approach direction
    np.testing.assert_allclose(F, F_ee(grasp, 1.0, pushed))
    assert not np.any(F_ee(push, 1.0, pulled))  # released
    assert F_ee(grasp, 1.0, pulled)[1] > 1.0  # grasp is bilateral
    with pytest.raises(ConfigError, match="n_c"):
        _branch(mode="push", **kw)


def test_cut_and_contact_times():
    b = Branch(K_b=24.0, C_b=0.026, offset_W=[0.0, 0.5, 0.0], u0=[0, -1, 0], t_contact=12.0, cut_time=20.0)
    p0 = np.array([2.0, 0.0, 1.0])
    deflected = p0 + [0.01, 0.0, 0.0]
    assert not np.any(F_ee(b, 11.999, deflected))
    assert not b.latched
    F_ee(b, 12.0, p0)
    assert b.latched
    F = F_ee(b, 19.999, deflected)
    # paper model, horizontal: F = -(K delta_phi / L) e_phi, delta_phi = atan(0.01/0.5), L = |r|
    r = np.array([0.01, -0.5, 0.0])
    L = np.linalg.norm(r)
    e_phi = np.array([0.5, 0.01, 0.0]) / L
    np.testing.assert_allclose(F, -24.0 * math.atan(0.01 / 0.5) / L * e_phi, rtol=1e-12)
    assert F[0] == pytest.approx(-24.0 / 0.25 * 0.01, rel=1e-3)  # tip stiffness K/L^2 = 96 N/m
    for t in (20.0, 25.0):
        assert not np.any(F_ee(b, t, deflected))
        assert b.force(t, deflected, np.zeros(3)) == (0.0, 0.0, 0.0)
    with pytest.raises(ConfigError, match="cut_time"):
        Branch(K_b=24.0, offset_W=[0, 0.5, 0], t_contact=12.0, cut_time=11.0)


def test_azimuth_deflection_is_wrapped():
    b = _branch(u0=(-1.0, 0.0, 0.0), K=10.0)  # phi_0 = pi
    L = 0.5
    Fp = F_ee(b, 1.0, P_B + L * u_dir(0.0, math.pi - 0.03))
    Fm = F_ee(b, 1.0, P_B + L * u_dir(0.0, -math.pi + 0.03))
    # restoring, mirror images about the rest plane y = P_B[1], magnitude K delta / L
    assert np.linalg.norm(Fp) == pytest.approx(10.0 * 0.03 / L, rel=1e-9)
    np.testing.assert_allclose(Fp, Fm * [1.0, -1.0, 1.0], atol=1e-12)
    assert Fp[1] < 0 < Fm[1]


def test_near_vertical_deflection_is_clamped_finite():
    b = _branch(u0=u_dir(0.0, 0.0), K=10.0, C=0.01)
    F = F_ee(b, 1.0, P_B + 0.5 * u_dir(math.radians(89.999), 0.3), (0.1, 0.2, 0.0))
    assert np.all(np.isfinite(F)) and np.linalg.norm(F) < 1e3
    with pytest.raises(ConfigError, match="u0"):
        _branch(u0=(0.0, 0.0, 1.0))  # vertical rest direction needs model isotropic
    _branch(u0=(0.0, 0.0, 1.0), model="isotropic")


def test_branch_is_deterministic_and_reset_restores():
    b = Branch(K_b=24.0, C_b=0.026, offset_W=[0.0, 0.5, 0.0], t_contact=1.0)
    p1 = np.array([0.0, 0.0, 1.0])
    c0 = ctx(1.0, p1)
    w_first = wrench(b, 1.0, c0)
    p2 = np.array([0.02, 0.01, 1.0])
    c = ctx(2.0, p2, (0.1, 0.0, -0.05))
    a, bb = wrench(b, 2.0, c).F_ee_W, wrench(b, 2.0, c).F_ee_W
    np.testing.assert_array_equal(a, bb)
    assert np.linalg.norm(a) > 0 and not np.any(w_first.F_ee_W)
    b.reset(np.random.default_rng(0))
    assert not b.latched and b.hinge_W is None
    # a new contact at p2 latches there: at rest
    assert not np.any(F_ee(b, 1.0, p2))
    np.testing.assert_allclose(b.hinge_W, p2 + [0, 0.5, 0])
    # and a fresh object reproduces the first episode after another reset
    b.reset(np.random.default_rng(0))
    wrench(b, 1.0, c0)
    np.testing.assert_array_equal(wrench(b, 2.0, c).F_ee_W, a)


def test_stateless_models_are_deterministic():
    ds = [Sinusoid.table_d("uav_force"), Gust(), CuttingLoad(), Constant(joint=[1, 2, 3])]
    c = ctx(16.3)
    for d in ds:
        w1, w2 = wrench(d, 16.3, c), wrench(d, 16.3, c)
        d.reset(np.random.default_rng(1))
        w3 = wrench(d, 16.3, c)
        for k in ("force_W", "moment_B", "joint", "F_ee_W"):
            np.testing.assert_array_equal(getattr(w1, k), getattr(w2, k))
            np.testing.assert_array_equal(getattr(w1, k), getattr(w3, k))


def test_branch_refuses_inconsistent_geometry():
    with pytest.raises(ConfigError, match="u0"):
        Branch(K_b=24.0, offset_W=[0, 0.5, 0], u0=[0, 1, 0])  # rod pointing away: not at rest
    with pytest.raises(ConfigError, match="p_B_W"):
        Branch(K_b=24.0)
    with pytest.raises(ConfigError, match="K_b"):
        Branch(K_b=[[1.0, 2.0], [0.0, 1.0]], offset_W=[0, 0.5, 0])  # not symmetric
    with pytest.raises(ConfigError, match="K_b"):
        Branch(K_b=[1.0, 2.0], offset_W=[0, 0.5, 0], model="isotropic")


# ----------------------------------------------------------------------------------------------
# Schema and builder
# ----------------------------------------------------------------------------------------------


class _Scenario(Strict):
    disturbances: list[DisturbanceSpec] = []


def test_schema_builds_table_d_hover_scenario():
    data = [
        {"type": "sinusoid", "target": "uav_force", "scale": 0.5},
        {"type": "sinusoid", "target": "uav_moment", "scale": 0.5},
        {"type": "sinusoid", "target": "joint", "scale": 0.5},
        {"type": "gust"},
        {
            "type": "branch",
            "contact_time": 12.0,
            "cut_time": 20.0,
            "cantilever": {"diameter": 0.010},
            "base_offset": [0.0, 0.5, 0.0],
            "rest_direction": [0.0, -1.0, 0.0],
        },
        {"type": "cutting_load"},
    ]
    sc = validate(_Scenario, {"disturbances": data})
    assert isinstance(sc.disturbances[3], GustSpec) and isinstance(sc.disturbances[4], BranchSpec)
    ds = build_disturbances(sc.disturbances, N_JOINTS)
    branch = ds[4]
    assert isinstance(branch, Branch)
    np.testing.assert_allclose(branch.K_b, 23.56 * np.eye(2), rtol=1e-3)
    np.testing.assert_allclose(branch.C_b, 0.02634 * np.eye(2), rtol=1e-3)
    w = total_wrench(ds, 9.5, ctx(9.5), N_JOINTS)
    expected = 0.5 * wrench(Sinusoid.table_d("uav_force"), 9.5).force_W + 10.0 * np.array(
        [2, 1, 0]
    ) / math.sqrt(5)
    np.testing.assert_allclose(w.force_W, expected, atol=1e-12)
    np.testing.assert_allclose(w.joint, 0.5 * wrench(Sinusoid.table_d("joint"), 9.5).joint)
    w = total_wrench(ds, 18.0, ctx(18.0), N_JOINTS)
    np.testing.assert_allclose(w.F_ee_W, [6.0, 0, 0], atol=1e-12)  # branch latched at rest at 18 s


def test_schema_explicit_values_equal_the_classes():
    s = parse_disturbance(
        {
            "type": "sinusoid",
            "target": "joint",
            "amplitude": [0.1, 0.2],
            "frequency_hz": [1.0, 2.0],
            "phase": [0.0, 1.0],
        }
    )
    d = build_disturbance(s, 2)
    ref = Sinusoid("joint", [0.1, 0.2], [1.0, 2.0], [0.0, 1.0])
    np.testing.assert_array_equal(wrench(d, 0.3, n=2).joint, wrench(ref, 0.3, n=2).joint)
    b = build_disturbance(
        parse_disturbance(
            {
                "type": "branch",
                "model": "isotropic",
                "mode": "push",
                "base": [0, 0, 0],
                "rest_direction": [1, 0, 0],
                "stiffness": 5.0,
                "damping": 0.1,
                "approach": [0, 1, 0],
            }
        ),
        3,
    )
    assert isinstance(b, Branch) and b.model == "isotropic" and b.mode == "push"
    np.testing.assert_array_equal(b.n_c, [0, 1, 0])


@pytest.mark.parametrize(
    "item,field",
    [
        ({"type": "gust", "peak": 10.0}, "peak"),
        (
            {"type": "sinusoid", "target": "uav_force", "amplitude": [1, 2], "frequency_hz": [1, 1]},
            "amplitude",
        ),
        ({"type": "gust", "direction": [1.0, 0.0]}, "direction"),
        ({"type": "gust", "duration": 0.0}, "duration"),
        ({"type": "gust", "direction": [0.0, 0.0, 0.0]}, "direction"),
        ({"type": "gust", "peak_force": float("nan")}, "peak_force"),
        (
            {"type": "sinusoid", "target": "uav_force", "amplitude": [1, 2, 3], "frequency_hz": [1, -1, 1]},
            "frequency_hz",
        ),
        (
            {"type": "sinusoid", "target": "joint", "amplitude": [1, 2], "frequency_hz": [1, 1, 1]},
            "frequency_hz",
        ),
        ({"type": "sinusoid", "target": "sideways"}, "target"),
        ({"type": "constant", "uav_force": [1, 2, 3, 4]}, "uav_force"),
        (
            {"type": "branch", "base_offset": [0, 0.5, 0], "cantilever": {"diameter": 0.01, "modulus": 1}},
            "modulus",
        ),
        ({"type": "branch", "base_offset": [0, 0.5], "stiffness": 1.0}, "base_offset"),
    ],
)
def test_schema_errors_name_the_field(item, field):
    with pytest.raises(ConfigError) as exc:
        parse_disturbance(item, prefix="disturbances[0]")
    assert exc.value.field.startswith("disturbances[0]")
    assert field in exc.value.field
    assert field in str(exc.value)
    # through a scenario schema (the discriminated union) the key is named too
    with pytest.raises(ConfigError) as exc:
        validate(_Scenario, {"disturbances": [item]})
    assert field in str(exc.value)


def test_schema_unknown_key_lists_the_known_keys():
    with pytest.raises(ConfigError) as exc:
        parse_disturbance({"type": "cutting_load", "ramp": 0.5})
    assert exc.value.field == "disturbance.ramp"
    assert "onset" in exc.value.expected


@pytest.mark.parametrize("kind", ["gusty", None, 3])
def test_schema_bad_type_name(kind):
    item = {"type": kind} if kind is not None else {"peak_force": 1.0}
    with pytest.raises(ConfigError) as exc:
        parse_disturbance(item)
    assert exc.value.field == "disturbance.type"
    assert "cutting_load" in exc.value.expected
    with pytest.raises(ConfigError):
        validate(_Scenario, {"disturbances": [item]})


@pytest.mark.parametrize(
    "item,message",
    [
        ({"type": "branch", "stiffness": 1.0}, "base"),
        ({"type": "branch", "base": [0, 0, 0], "base_offset": [0, 1, 0], "stiffness": 1.0}, "base_offset"),
        ({"type": "branch", "base_offset": [0, 0.5, 0]}, "cantilever"),
        ({"type": "branch", "base_offset": [0, 0.5, 0], "stiffness": 1.0, "mode": "push"}, "approach"),
        (
            {"type": "branch", "base_offset": [0, 0.5, 0], "stiffness": 1.0, "rest_direction": [0, 1, 0]},
            "rest_direction",
        ),
        (
            {"type": "branch", "base_offset": [0, 0.5, 0], "stiffness": [1.0, 2.0], "model": "isotropic"},
            "stiffness",
        ),
        ({"type": "branch", "base_offset": [0, 0.5, 0], "stiffness": [[1.0, 2.0], [0.0, 1.0]]}, "symmetric"),
        (
            {"type": "branch", "base_offset": [0, 0.5, 0], "stiffness": 1.0, "axial_stiffness": 2e4},
            "axial_stiffness",
        ),
        (
            {
                "type": "branch",
                "base_offset": [0, 0.5, 0],
                "stiffness": 1.0,
                "contact_time": 5,
                "cut_time": 4,
            },
            "cut_time",
        ),
        ({"type": "branch", "base": [0, 0, 0], "cantilever": {"diameter": 0.01}}, "cantilever.length"),
        (
            {"type": "branch", "base_offset": [0, 0.5, 0], "cantilever": {"diameter": 0.01, "length": 1.0}},
            "cantilever.length",
        ),
        ({"type": "cutting_load", "t_start": 16, "t_stop": 16.2, "onset": 0.5}, "onset"),
        ({"type": "constant"}, "uav_force"),
        ({"type": "constant", "uav_force": [1, 0, 0], "t_start": 3.0, "t_stop": 2.0}, "t_stop"),
        ({"type": "sinusoid", "target": "ee_force"}, "amplitude"),
    ],
)
def test_schema_refuses_inconsistent_input(item, message):
    with pytest.raises(ConfigError) as exc:
        parse_disturbance(item)
    assert message in str(exc.value)


def test_builder_checks_joint_vector_length():
    with pytest.raises(ConfigError) as exc:
        build_disturbance(
            parse_disturbance({"type": "constant", "joint": [0.1, 0.2]}), 3, prefix="disturbances[2]"
        )
    assert exc.value.field == "disturbances[2].joint"
    assert "3 values" in exc.value.expected
    with pytest.raises(ConfigError) as exc:
        build_disturbances([parse_disturbance({"type": "sinusoid", "target": "joint"})], 6)
    assert exc.value.field == "disturbances[0].amplitude"
    with pytest.raises(ConfigError, match="amplitude"):
        build_disturbance(
            parse_disturbance(
                {"type": "sinusoid", "target": "joint", "amplitude": [1.0], "frequency_hz": [1.0]}
            ),
            2,
        )
    # the Table D default fits a 3-joint arm
    build_disturbance(SinusoidSpec(type="sinusoid", target="joint"), 3)


def test_schema_is_frozen_and_strict():
    s = parse_disturbance({"type": "gust"})
    with pytest.raises(ValidationError):
        s.peak_force = 3.0  # frozen
