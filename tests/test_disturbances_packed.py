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
from aeroarm.disturbances.models import Constant, CuttingLoad, Gust, Sinusoid, table_d_sinusoids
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
    c = Constant(force_W=[1.0, -2.0, 3.5], joint=[0.5, -0.25, 0.125], t_start=0.5, t_stop=1.5, scale=1.3)
    s = Sinusoid("uav_moment", [1.0, 2.0, 3.0], [0.5, 1.5, 0.0], [0.1, 0.2, 0.3], offset=[0.5, 0.0, -0.5],
                 scale=0.9, t_start=0.25)
    for ctx in contexts(crossing(0.25, 0.5, 1.5)):
        t = ctx.t
        w = DisturbanceWrench(N)
        w.force_W += 0.125  # added into what is there
        c.add_to(t, ctx, w)
        s.add_to(t, ctx, w)
        on = 0.5 <= t < 1.5
        assert w.force_W.tolist() == [0.125 + 1.3 * x if on else 0.125 for x in (1.0, -2.0, 3.5)]
        assert w.joint.tolist() == [1.3 * x if on else 0.0 for x in (0.5, -0.25, 0.125)]
        expect = [0.9 * a * math.sin(2.0 * math.pi * f * t + p) + o if t >= 0.25 else 0.0
                  for a, f, p, o in zip((1.0, 2.0, 3.0), (0.5, 1.5, 0.0), (0.1, 0.2, 0.3), (0.5, 0.0, -0.5))]
        assert w.moment_B.tolist() == expect
        assert not np.any(w.F_ee_W) and not np.any(w.tau_ee_W)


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
