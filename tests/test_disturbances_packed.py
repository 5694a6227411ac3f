"""Disturbances on packed arrays (aeroarm.disturbances.packed): the compiled ADD_PACKED and add_packed as
Python against the objects' add_to, along trajectories that cross every event; add_to against the
formulas it replaced; the packing's refusals."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from aeroarm import _jit
from aeroarm.disturbances import packed as pk
from aeroarm.disturbances.base import DisturbanceContext, DisturbanceWrench
from aeroarm.disturbances.models import Branch, Constant, CuttingLoad, Gust, Sinusoid, table_d_sinusoids
from aeroarm.errors import ConfigError

N = 3
FIELDS = ("force_W", "moment_B", "joint", "F_ee_W", "tau_ee_W")


def flat(w: DisturbanceWrench) -> np.ndarray:
    return np.concatenate([getattr(w, k) for k in FIELDS])


def contexts(times, n=N, seed=0, ee=None):
    """Random contexts at ``times`` (``ee(t, rng)`` gives the end-effector point and velocity)."""
    rng = np.random.default_rng(seed)
    for t in times:
        a = rng.normal(size=3)
        c, s = math.cos(a[0]), math.sin(a[0])
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        p_ee, v_ee = ee(t, rng) if ee is not None else (rng.normal(size=3), rng.normal(size=3))
        yield DisturbanceContext(float(t), rng.normal(size=3), R, rng.normal(size=3), rng.normal(size=3),
                                 rng.normal(size=n), rng.normal(size=n), np.asarray(p_ee, float), np.asarray(v_ee, float))


def crossing(*events, t_end=None, per=7, seed=1):
    """Times before, at, just around and after each event, and random ones in between (sorted)."""
    rng = np.random.default_rng(seed)
    ev = sorted(e for e in events if math.isfinite(e))
    t_end = (ev[-1] + 1.0) if t_end is None else t_end
    ts = [-0.5, 0.0, t_end]
    for e in ev:
        ts += [e, math.nextafter(e, -math.inf), math.nextafter(e, math.inf), e - 1e-3, e + 1e-3]
    ts += list(rng.uniform(-0.5, t_end, size=per * (len(ev) + 1)))
    return sorted(ts)


def packed_state_of(d, n=N) -> np.ndarray:
    return d.packed(n)[1]


def run_three(disturbances, ctxs, n=N):
    """The wrenches and states along ``ctxs`` by add_to, by ADD_PACKED and by add_packed (Python): each
    on its own copy of the disturbances, reset and packed as the loop does."""
    objs = copy.deepcopy(disturbances)
    for d in objs:
        d.reset(np.random.default_rng(0))
    P = pk.pack_disturbances(objs, n)
    P_py = P._replace(state=P.state.copy())
    fn = pk.ADD_PACKED.get()
    status = np.zeros(1)
    rows = []
    for c in ctxs:
        w = DisturbanceWrench(n)
        for d in objs:
            d.add_to(c.t, c, w)
        ref = flat(w)
        out_c = np.zeros(12 + n)
        fn(P.kinds, P.p_off, P.params, P.s_off, P.state, c.t, c.p_W, c.R_WB, c.v_W, c.w_B, c.q, c.qd,
           c.p_ee_W, c.v_ee_W, out_c, status)
        assert status[0] == 0
        out_p = np.zeros(12 + n)
        code = pk.add_packed(P_py.kinds, P_py.p_off, P_py.params, P_py.s_off, P_py.state, c.t, c.p_W, c.R_WB,
                             c.v_W, c.w_B, c.q, c.qd, c.p_ee_W, c.v_ee_W, out_p)
        assert code == 0
        s_obj = np.concatenate([packed_state_of(d, n) for d in objs]) if objs else np.zeros(0)
        rows.append((ref, out_c, out_p, s_obj, P.state.copy(), P_py.state.copy()))
    return rows


def assert_same(rows, rtol=1e-12):
    """Every row: the three wrenches and the three states equal (to ``rtol``, relative to the largest)."""
    for ref, out_c, out_p, s_obj, s_c, s_p in rows:
        scale = max(1.0, float(np.abs(ref).max(initial=0.0)))
        np.testing.assert_allclose(out_c, ref, rtol=0, atol=rtol * scale)
        np.testing.assert_allclose(out_p, ref, rtol=0, atol=rtol * scale)
        sscale = max(1.0, float(np.abs(s_obj).max(initial=0.0)))
        np.testing.assert_allclose(s_c, s_obj, rtol=0, atol=rtol * sscale)
        np.testing.assert_allclose(s_p, s_obj, rtol=0, atol=rtol * sscale)


def active_rows(rows) -> int:
    return sum(bool(np.any(r[0] != 0.0)) for r in rows)


# -- Constant and Sinusoid ---------------------------------------------------------------------------
def constants():
    return [Constant(force_W=[1.0, -2.0, 3.5], t_start=0.5, t_stop=1.5, scale=1.3),
            Constant(moment_B=[0.1, 0.2, -0.3], joint=[0.5, -0.25, 0.125], t_start=1.0),
            Constant(F_ee_W=[0.0, 4.0, -1.0], joint=[0.75], t_start=0.25, t_stop=2.0)]


def sinusoids():
    return table_d_sinusoids(scale=0.7) + [
        Sinusoid("ee_force", [1.0, 2.0, 3.0], [0.5, 1.5, 0.0], [0.1, 0.2, 0.3], offset=[0.5, 0.0, -0.5],
                 t_start=0.5, t_stop=1.75),
        Sinusoid("joint", [0.3], [2.0], [1.0], offset=[0.1], t_start=0.2)]


def gusts():
    return [Gust(10.0, (2.0, 1.0, 0.0), t_start=0.5, duration=1.0, scale=0.8),
            Gust(3.0, (0.0, 0.0, -1.0), t_start=1.0, duration=0.25, target="ee_force")]


def cutting_loads():
    return [CuttingLoad((6.0, 0.0, 0.0), t_start=0.5, t_stop=1.5, onset=0.5),
            CuttingLoad((0.0, -2.0, 1.0), t_start=0.25, t_stop=None, onset=0.0, scale=2.0, target="uav_force")]


def mixed():
    return [constants()[0], gusts()[0], sinusoids()[0], cutting_loads()[0], constants()[1], gusts()[1],
            cutting_loads()[1], sinusoids()[-1]]


MIXED_EVENTS = (0.2, 0.25, 0.5, 1.0, 1.25, 1.5, 2.0)


def test_zero_disturbances_pack_to_empty_valid_arrays():
    P = pk.pack_disturbances([], N)
    assert P.kinds.shape == (0,) and P.p_off.tolist() == [0] and P.s_off.tolist() == [0]
    assert P.params.shape == (0,) and P.state.shape == (0,) and P.needs_ee is False
    assert P.kinds.dtype == np.int64 and P.p_off.dtype == np.int64 and P.params.dtype == np.float64
    out = np.full(12 + N, 2.0)
    assert_same(run_three([], contexts([0.0, 1.0])))
    status = np.zeros(1)
    pk.ADD_PACKED(P.kinds, P.p_off, P.params, P.s_off, P.state, 0.0, np.zeros(3), np.eye(3), np.zeros(3),
                  np.zeros(3), np.zeros(N), np.zeros(N), np.zeros(3), np.zeros(3), out, status)
    assert np.all(out == 2.0) and status[0] == 0


@pytest.mark.parametrize("make,events", [(constants, (0.25, 0.5, 1.0, 1.5, 2.0)),
                                         (sinusoids, (0.2, 0.5, 1.75)),
                                         (gusts, (0.5, 1.0, 1.25, 1.5)),
                                         (cutting_loads, (0.25, 0.5, 1.0, 1.5)),
                                         (mixed, MIXED_EVENTS)])
def test_packed_equals_add_to_along_a_trajectory(make, events):
    ds = make()
    rows = run_three(ds, contexts(crossing(*events)))
    assert_same(rows, rtol=0.0)  # the same operations: the same bits
    w = DisturbanceWrench(N)
    for d in ds:
        d.add_to(1.0, next(contexts([1.0])), w)
    for key, part in pk.out_slices(N).items():  # out is laid out as the fields of DisturbanceWrench
        assert rows[0][0][part].shape == getattr(w, key).shape
        assert np.array_equal(flat(w)[part], getattr(w, key))
    assert 0 < active_rows(rows) < len(rows)  # the trajectory crosses the windows


@pytest.mark.parametrize("n", [0, 1, 5])
def test_joint_counts(n):
    # One joint value on n joints is added to each (as NumPy broadcasts it); none on a UAV alone.
    ds = [Constant(joint=[0.75], t_start=0.0), Sinusoid("joint", [0.3], [2.0], [1.0]),
          Constant(force_W=[1.0, 2.0, 3.0])]
    ts = crossing(0.0)
    rows = run_three(ds, contexts(ts, n=n), n=n)
    assert_same(rows, rtol=0.0)
    for t, row in zip(ts, rows):
        expect = 0.75 + 0.3 * math.sin(2.0 * math.pi * 2.0 * t + 1.0) if t >= 0.0 else 0.0
        assert row[0].shape == (12 + n,) and row[0][6:6 + n].tolist() == [expect] * n


def test_add_to_is_the_formula_it_replaced():
    # Constant: target += s * value over [t_start, t_stop); Sinusoid: A sin(w t + phi) (+ c) on floats.
    vals = dict(force_W=[1.0, -2.0, 3.5], moment_B=[0.25, 0.5, -0.75], joint=[0.5, -0.25, 0.125],
                F_ee_W=[-1.5, 2.5, 0.0625])
    c = Constant(**vals, t_start=0.5, t_stop=1.5, scale=1.25)
    s = Sinusoid("uav_moment", [1.0, 2.0, 3.0], [0.5, 1.5, 0.0], [0.1, 0.2, 0.3], offset=[0.5, 0.0, -0.5],
                 scale=0.9, t_start=0.25)
    for ctx in contexts(crossing(0.25, 0.5, 1.5)):
        t = ctx.t
        w = DisturbanceWrench(N)
        w.force_W += 0.125  # added into what is there
        c.add_to(t, ctx, w)
        s.add_to(t, ctx, w)
        on = 0.5 <= t < 1.5
        const = {k: [1.25 * x if on else 0.0 for x in v] for k, v in vals.items()}
        assert w.force_W.tolist() == [0.125 + x for x in const["force_W"]]
        assert w.joint.tolist() == const["joint"] and w.F_ee_W.tolist() == const["F_ee_W"]
        sine = [0.9 * a * math.sin(2.0 * math.pi * f * t + p) + o if t >= 0.25 else 0.0
                for a, f, p, o in zip((1.0, 2.0, 3.0), (0.5, 1.5, 0.0), (0.1, 0.2, 0.3), (0.5, 0.0, -0.5))]
        assert w.moment_B.tolist() == [x + y if t >= 0.25 else x for x, y in zip(const["moment_B"], sine)]
        assert not np.any(w.tau_ee_W)


def test_gust_and_cutting_load_add_to_is_the_formula_it_replaced():
    g = Gust(10.0, (2.0, 1.0, 0.0), t_start=0.5, duration=1.0, scale=0.8)
    cl = CuttingLoad((6.0, 0.0, -3.0), t_start=0.5, t_stop=1.5, onset=0.5, scale=1.5)
    step = CuttingLoad((1.0, 2.0, 3.0), t_start=0.25, t_stop=None, onset=0.0, target="uav_force")
    n_g = np.array([2.0, 1.0, 0.0]) / math.sqrt(5.0)
    for ctx in contexts(crossing(0.25, 0.5, 1.0, 1.5)):
        t = ctx.t
        w = DisturbanceWrench(N)
        for d in (g, cl, step):
            d.add_to(t, ctx, w)
        s = t - 0.5
        c = 1.0 - math.cos(2.0 * math.pi * s / 1.0) if 0.0 <= s <= 1.0 else 0.0
        F_step = [1.0, 2.0, 3.0] if t >= 0.25 else [0.0] * 3
        assert w.force_W.tolist() == [x + c * h for x, h in zip(F_step, 0.5 * 8.0 * n_g)]
        a = min(1.0, (t - 0.5) / 0.5) if 0.5 <= t < 1.5 else 0.0
        assert w.F_ee_W.tolist() == [a * x for x in (9.0, 0.0, -4.5)]
        assert g.magnitude(t) == 0.5 * 8.0 * c and cl.factor(t) == a


def test_a_wrong_packed_parameter_is_caught():
    # The comparison can fail: a phase off by one part in 1e9 in the packed copy is seen.
    ds = sinusoids()
    objs = copy.deepcopy(ds)
    P = pk.pack_disturbances(objs, N)
    k = 3  # the ee_force sinusoid
    lay = pk.SINUSOID_PARAMS
    i = P.p_off[k] + lay.offset("phase", 3) + 1
    P.params[i] *= 1.0 + 1e-9
    bad = 0
    for c in contexts(crossing(0.5, 1.75)):
        w = DisturbanceWrench(N)
        for d in objs:
            d.add_to(c.t, c, w)
        out = np.zeros(12 + N)
        pk.ADD_PACKED(P.kinds, P.p_off, P.params, P.s_off, P.state, c.t, c.p_W, c.R_WB, c.v_W, c.w_B, c.q, c.qd,
                      c.p_ee_W, c.v_ee_W, out, np.zeros(1))
        bad += not np.array_equal(out, flat(w))
    assert bad > 0


def test_mismatched_joint_vectors_are_refused():
    c = Constant(joint=[1.0, 2.0])
    with pytest.raises(ConfigError, match="constant.joint"):
        pk.pack_disturbances([c], 3)
    w = DisturbanceWrench(3)
    with pytest.raises(ConfigError, match="3 values"):
        c.add_to(0.0, next(contexts([0.0])), w)
    s = Sinusoid("joint", [1.0, 2.0], [1.0, 1.0])
    with pytest.raises(ConfigError, match="amplitude"):
        pk.pack_disturbances([s], 3)
    assert pk.pack_disturbances([c, s], 2).kinds.tolist() == [pk.CONSTANT, pk.SINUSOID]


def test_an_unknown_disturbance_is_refused_by_name():
    class Mine:
        name = "wind_field"

        def reset(self, rng):
            pass

        def add_to(self, t, ctx, out):
            pass

    class MyConstant(Constant):  # a subclass may add otherwise: refused too
        pass

    for d, what in ((Mine(), "'wind_field' of type Mine"), (MyConstant(force_W=[1, 2, 3]), "MyConstant")):
        with pytest.raises(ConfigError) as e:
            pk.pack_disturbances([Constant(force_W=[1, 2, 3]), d], N)
        assert e.value.field == "sim.engine" and what in str(e.value)
        assert "is not in the compiled engine; sim.engine: python runs it" in str(e.value)


def test_add_packed_kernel_is_compiled_with_the_others():
    names = _jit.kernels()
    assert "aeroarm.disturbances.packed.ADD_PACKED" in names and "aeroarm.disturbances.packed.ADD_ONE" in names


# -- Branch ------------------------------------------------------------------------------------------
P_B = np.array([0.3, -0.4, 1.2])


def u_dir(theta: float, phi: float) -> np.ndarray:
    return np.array([math.cos(theta) * math.cos(phi), math.cos(theta) * math.sin(phi), math.sin(theta)])


#: (name, Branch keywords, rest direction of the trajectory): every model, mode and geometry.
BRANCHES = {
    "paper_grasp_abs_u0": dict(K_b=[[24.0, 3.0], [3.0, 12.0]], C_b=[0.05, 0.02], p_B_W=P_B, u0=u_dir(0.3, -1.1)),
    "paper_grasp_abs_latched": dict(K_b=24.0, C_b=0.026, p_B_W=P_B),
    "paper_grasp_offset_kax": dict(K_b=[20.0, 30.0], C_b=0.03, offset_W=[0.0, 0.5, 0.1], k_ax=800.0),
    "paper_push": dict(K_b=24.0, C_b=0.026, p_B_W=P_B, u0=u_dir(0.0, 0.2), mode="push", n_c=[0.0, 1.0, 0.0]),
    "paper_clamped": dict(K_b=10.0, C_b=0.01, p_B_W=P_B, u0=u_dir(1.2, 0.4), theta_max=math.radians(75.0)),
    "iso_grasp_abs_u0": dict(K_b=24.0, C_b=0.05, p_B_W=P_B, u0=u_dir(1.4, 2.0), model="isotropic"),
    "iso_grasp_latched_kax": dict(K_b=18.0, C_b=0.02, p_B_W=P_B, model="isotropic", k_ax=1000.0),
    "iso_grasp_offset": dict(K_b=18.0, offset_W=[0.2, 0.0, -0.4], model="isotropic"),
    "iso_push": dict(K_b=18.0, C_b=0.05, offset_W=[0.0, -0.5, 0.0], model="isotropic", mode="push",
                     n_c=[1.0, 0.0, 0.0]),
}
T_CONTACT, T_CUT = 0.4, 1.3


def branch_of(name, cut=True):
    return Branch(t_contact=T_CONTACT, cut_time=T_CUT if cut else None, name=name, **BRANCHES[name])


def branch_path(rest_of, seed=0):
    """An end-effector path around the rest position (both sides of it: push releases and holds), its
    first point in contact at rest when the geometry is latched."""
    def ee(t, rng):
        base, u = rest_of()
        if t <= T_CONTACT:
            return base, 0.1 * rng.normal(size=3)
        return base + 0.04 * rng.normal(size=3), rng.normal(size=3)
    return ee


def test_remainder_is_math_remainder():
    rng = np.random.default_rng(5)
    xs = list(rng.normal(size=4000) * 10.0 ** rng.integers(-8, 4, size=4000)) + [0.0, -0.0, math.pi, -math.pi,
                                                                                    3 * math.pi, -5 * math.pi]
    for y in (2.0 * math.pi, 1.0, 3.0, 0.1):
        for x in xs + [2.5 * y, -2.5 * y, 3.5 * y, 0.5 * y, -0.5 * y]:
            assert pk.remainder(x, y) == math.remainder(x, y) and (
                math.copysign(1.0, pk.remainder(x, y)) == math.copysign(1.0, math.remainder(x, y)))
    fn = _jit.numba.njit(pk.remainder) if _jit.ENABLED else pk.remainder
    assert all(fn(x, 2.0 * math.pi) == math.remainder(x, 2.0 * math.pi) for x in xs)


@pytest.mark.parametrize("name", sorted(BRANCHES))
@pytest.mark.parametrize("cut", [True, False])
def test_branch_packed_equals_add_to_along_a_trajectory(name, cut):
    b = branch_of(name, cut)
    kw = BRANCHES[name]
    u = kw.get("u0")
    off = kw.get("offset_W")
    anchor = np.array([0.9, 0.1, 1.0])

    def rest():
        if off is not None:
            return anchor, None
        return P_B + 0.5 * (u if u is not None else u_dir(0.2, 0.7)), None

    ee = branch_path(rest)
    # a Sinusoid and a Constant on F_ee_W around it: the order of accumulation is the loop's
    ds = [Constant(F_ee_W=[0.1, 0.2, 0.3]), b, Sinusoid("ee_force", [1.0, 2.0, 3.0], [0.5, 1.5, 0.25])]
    ts = crossing(T_CONTACT, T_CUT, t_end=2.0, per=25)
    rows = run_three(ds, contexts(ts, ee=ee))
    assert_same(rows)
    P = pk.pack_disturbances(ds, N)
    assert P.needs_ee and P.kinds.tolist() == [pk.CONSTANT, pk.BRANCH, pk.SINUSOID]
    # the latch happened, in the packed state as in the object's
    assert rows[-1][3][pk.BRANCH_STATE.offset("latched")] == 1.0 and rows[0][4][0] == 0.0
    # the branch pushed and (push mode) let go somewhere along the path
    F = np.array([r[0][6 + N:9 + N] for r in rows])
    base = np.array([(np.array([0.1, 0.2, 0.3]) + np.array([1.0, 2.0, 3.0]) * np.sin(
        2 * math.pi * np.array([0.5, 1.5, 0.25]) * t)) * (t >= 0.0) for t in ts])  # (both from t = 0)
    touched = np.abs(F - base).max(axis=1) > 1e-9
    in_contact = (np.array(ts) >= T_CONTACT) & ((np.array(ts) < T_CUT) if cut else True)
    assert touched.any() and not touched[~in_contact].any()
    if kw.get("mode") == "push":
        assert not touched[in_contact].all()


def test_branch_vertical_lever_takes_the_rest_azimuth():
    # The EE straight above the hinge (h = 0): the azimuth of the rest direction is used.
    b = Branch(K_b=10.0, C_b=0.01, p_B_W=P_B, u0=u_dir(0.2, 0.9), t_contact=0.0)
    ee = lambda t, rng: (P_B + [0.0, 0.0, 0.5], rng.normal(size=3))  # noqa: E731
    rows = run_three([b], contexts(crossing(0.0, per=3), ee=ee))
    assert_same(rows, rtol=0.0)
    assert np.all(np.isfinite(rows[-1][0])) and np.any(rows[-1][0] != 0.0)


def legacy_branch_force(b, latch, p, v):
    """The force of the Branch as it was computed before the packed form (math.hypot, math.remainder),
    from its constants and its latched hinge, rest direction and grasp length."""
    pB, u0, L_g = latch
    th0, ph0 = math.atan2(u0[2], math.hypot(u0[0], u0[1])), math.atan2(u0[1], u0[0])
    rx, ry, rz = p - pB
    h = math.hypot(rx, ry)
    L = math.hypot(h, rz)
    vx, vy, vz = v
    ux, uy, uz = rx / L, ry / L, rz / L
    if b.model == "paper":
        c_th, s_th = h / L, rz / L
        c_ph, s_ph = (rx / h, ry / h) if h > 0.0 else (math.cos(ph0), math.sin(ph0))
        th, ph = math.atan2(rz, h), math.atan2(s_ph, c_ph)
        et = np.array([-s_th * c_ph, -s_th * s_ph, c_th])
        ep = np.array([-s_ph, c_ph, 0.0])
        cos_c = max(c_th, math.cos(b.theta_max))
        d = np.array([th - th0, math.remainder(ph - ph0, 2.0 * math.pi)])
        rate = np.array([et @ v / L, ep @ v / (L * cos_c)])
        tau = b.K_b @ d + b.C_b @ rate
        f = -(tau[0] / L * et + tau[1] / (L * cos_c) * ep)
    else:
        K, C = b.K_b[0, 0], b.C_b[0, 0]
        w = K * (p - pB - L * np.asarray(u0)) + C * np.asarray(v)
        u = np.array([ux, uy, uz])
        f = -(w - (u @ w) * u) / (L * L)
    if b.k_ax > 0.0:
        f = f - b.k_ax * (L - L_g) * np.array([ux, uy, uz])
    if b.mode == "push" and b.n_c @ f > 0.0:
        return np.zeros(3)
    return f


@pytest.mark.parametrize("name", sorted(BRANCHES))
def test_branch_add_to_is_the_force_it_replaced(name):
    # add_to against the formulas of the class docstring as computed before (hypot, not sqrt: rounding).
    b = branch_of(name, cut=False)
    kw = BRANCHES[name]
    rng = np.random.default_rng(2)
    p0 = np.array([0.9, 0.1, 1.0]) if "offset_W" in kw else P_B + 0.5 * (
        kw["u0"] if "u0" in kw else u_dir(0.2, 0.7))
    b.add_to(T_CONTACT, next(contexts([T_CONTACT], ee=lambda t, r: (p0, np.zeros(3)))), DisturbanceWrench(N))
    S = b.state
    assert S.latched and S.L_g == pytest.approx(np.linalg.norm(p0 - S.p_B), rel=1e-15)
    latch = (S.p_B, S.u0, S.L_g)
    checked = 0
    for _ in range(200):
        p, v = p0 + 0.05 * rng.normal(size=3), rng.normal(size=3)
        got = np.array(b.force(1.0, p, v))
        want = legacy_branch_force(b, latch, p, v)
        scale = (abs(b.K_b).max() + abs(b.C_b).max() + b.k_ax) / 0.1
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * scale)
        checked += bool(np.any(want))
    assert checked > 50


def test_branch_contact_faults_are_the_python_errors():
    # A hinge at the EE at contact, and (paper model) a latched rest direction beyond theta_max: add_to
    # raises; add_packed returns 1 + its index, latches nothing, and packed_error gives the same error.
    cases = [(Branch(K_b=10.0, p_B_W=P_B, t_contact=0.5), P_B + [1e-8, 0.0, 0.0], "p_B_W"),
             (Branch(K_b=10.0, p_B_W=P_B, t_contact=0.5), P_B + 0.5 * u_dir(1.45, 0.3), "u0")]
    for b, p_ee, field in cases:
        ds = [Constant(force_W=[1.0, 2.0, 3.0]), b]
        P = pk.pack_disturbances(ds, N)
        s0 = P.state.copy()
        c = next(contexts([0.6], ee=lambda t, r: (p_ee, np.zeros(3))))
        with pytest.raises(ConfigError) as e:
            b.add_to(c.t, c, DisturbanceWrench(N))
        assert e.value.field == field and not b.latched
        for fn in (pk.add_packed, None):
            out, st = np.zeros(12 + N), P.state.copy()
            args = (P.kinds, P.p_off, P.params, P.s_off, st, c.t, c.p_W, c.R_WB, c.v_W, c.w_B, c.q, c.qd,
                    c.p_ee_W, c.v_ee_W, out)
            if fn is None:
                status = np.zeros(1)
                pk.ADD_PACKED(*args, status)
                code = int(status[0])
            else:
                code = fn(*args)
            assert code == 2 and np.array_equal(st, s0) and out[:3].tolist() == [1.0, 2.0, 3.0]
            err = pk.packed_error(ds, code, c.p_ee_W)
            assert type(err) is ConfigError and str(err) == str(e.value)
        # before contact: nothing to latch, no fault
        assert pk.add_packed(*args[:5], 0.1, *args[6:]) == 0


def test_a_wrong_packed_branch_parameter_or_state_is_caught():
    b = branch_of("paper_grasp_abs_u0", cut=False)
    ee = branch_path(lambda: (P_B + 0.5 * BRANCHES["paper_grasp_abs_u0"]["u0"], None))
    ts = crossing(T_CONTACT, t_end=1.0, per=10)
    for where, key in (("params", pk.BRANCH_PARAMS.offset("K21")), ("state", pk.BRANCH_STATE.offset("ph0"))):
        objs = [copy.deepcopy(b)]
        P = pk.pack_disturbances(objs, N)
        getattr(P, where)[key] += 1e-6
        bad = 0
        for c in contexts(ts, ee=ee):
            w = DisturbanceWrench(N)
            objs[0].add_to(c.t, c, w)
            out = np.zeros(12 + N)
            pk.ADD_PACKED(P.kinds, P.p_off, P.params, P.s_off, P.state, c.t, c.p_W, c.R_WB, c.v_W, c.w_B, c.q,
                          c.qd, c.p_ee_W, c.v_ee_W, out, np.zeros(1))
            bad += not np.allclose(out, flat(w), rtol=0, atol=1e-12)
        assert bad > 0, where
