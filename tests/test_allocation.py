"""Allocation matrix and wrench-to-thrust allocation (spec Part 2 C)."""

import math

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from aeroarm import _jit
from aeroarm.controllers.allocation import EPS_REG
from aeroarm.models.authority import wrench_authority


def test_octo_allocation_matrix_C1(octo):
    B = octo.uav.B
    L, c = 0.5225, 0.02
    for i in range(8):
        g = math.radians(22.5 + 45 * i)
        sigma = (-1) ** i  # (-1)^(i+1) with i from 1
        assert np.allclose(B[:, i], [0, 0, 1, L * math.sin(g), -L * math.cos(g), sigma * c], atol=1e-12)
    assert not octo.uav.fully_actuated


def test_hexa_allocation_matrix_C2(hexa):
    B = hexa.uav.B
    assert hexa.uav.fully_actuated
    # Spec C.2 unit-test rows for alpha = 30 deg.
    assert np.allclose(B[0], [0, -0.433, 0.433, 0, -0.433, 0.433], atol=5e-4)
    assert np.allclose(B[2], 0.866 * np.ones(6), atol=5e-4)
    assert np.allclose(B[5], [-0.279, 0.279, -0.279, 0.279, -0.279, 0.279], atol=5e-4)
    L, c, a = 0.5225, 0.02, math.radians(30)
    for i in range(6):
        g = math.radians(60 * i)
        al = a * (-1) ** i
        s = -np.sign(al)
        col = [math.sin(al) * math.sin(g), -math.sin(al) * math.cos(g), math.cos(al),
               (L * math.cos(al) + s * c * math.sin(al)) * math.sin(g),
               -(L * math.cos(al) + s * c * math.sin(al)) * math.cos(g), s * c * math.cos(al) - L * math.sin(al)]
        assert np.allclose(B[:, i], col, atol=1e-12)
    assert np.linalg.cond(B) == pytest.approx(3.1, abs=0.05)


def test_hover_thrusts_C1_C2(octo, hexa):
    g = 9.81
    for P, t_uav, t_all in ((octo, 9.20, 9.9), (hexa, 14.16, 15.2)):
        al = P.allocator()
        w = np.zeros(6)
        w[2] = P.uav.mass * g
        T = al.solve(w).thrusts
        assert np.allclose(T, t_uav, atol=0.005)  # all equal, UAV alone
        assert np.mean(P.hover_thrusts()) == pytest.approx(t_all, abs=0.05)  # with the arm


def test_authority_C1_C2(octo, hexa):
    w = np.array([0, 0, 7.5 * 9.81, 0, 0, 0])
    a = wrench_authority(octo.uav, w)
    assert a["M_x"][1] == pytest.approx(28.9, abs=0.1) and a["M_y"][1] == pytest.approx(28.9, abs=0.1)
    assert a["M_z"][1] == pytest.approx(1.47, abs=0.01)
    a = wrench_authority(hexa.uav, w)
    assert a["f_x"][1] == pytest.approx(24.5, abs=0.1)
    assert min(abs(a["f_y"][0]), abs(a["f_y"][1])) == pytest.approx(21.2, abs=0.1)


@pytest.mark.parametrize("name", ["octo", "hexa"])
def test_feasible_demands_are_met_exactly(name, request, rng):
    P = request.getfixturevalue(name)
    al = P.allocator()
    rows = P.uav.wrench_rows
    for _ in range(50):
        # Random thrusts inside the box give a feasible wrench.
        T0 = rng.uniform(0.2, 0.8, size=P.uav.n_rotors) * P.uav.T_max
        w = P.uav.B @ T0
        sol = al.solve(w)
        assert np.allclose((P.uav.B @ sol.thrusts)[rows], w[rows], atol=1e-9)
        # The interior branch logs its residual w - B T: rounding here, and not flagged.
        assert not sol.saturated and not sol.unallocatable and not sol.axis_saturated.any()
        assert np.max(np.abs(sol.unallocated) / al.w_ref) < 1e-13
        assert np.all(sol.thrusts >= P.uav.T_min - 1e-9) and np.all(sol.thrusts <= P.uav.T_max + 1e-9)
    if name == "hexa":
        w = P.uav.B @ (0.5 * P.uav.T_max)
        assert np.allclose(al.solve(w).thrusts, np.linalg.solve(P.uav.B, w), atol=1e-9)  # B6^-1 w


@pytest.mark.parametrize("name", ["octo", "hexa"])
def test_infeasible_demand_saturates_and_reports(name, request):
    P = request.getfixturevalue(name)
    al = P.allocator()
    w = P.static_hover_wrench().copy()
    w[3] += 60.0  # a roll moment well beyond the authority
    sol = al.solve(w)
    assert sol.saturated and sol.axis_saturated[3]
    assert np.all(sol.thrusts >= P.uav.T_min - 1e-12) and np.all(sol.thrusts <= P.uav.T_max + 1e-12)
    rows = P.uav.wrench_rows
    assert np.allclose(sol.unallocated[rows], (w - P.uav.B @ sol.thrusts)[rows], atol=1e-12)
    assert sol.unallocated[3] > 20.0
    # It is the optimum of the weighted, regularised problem (independent solver).
    A = np.vstack([al.sqrtW[:, None] * al.Br, math.sqrt(EPS_REG) * np.eye(P.uav.n_rotors)])
    b = np.concatenate([al.sqrtW * w[rows], math.sqrt(EPS_REG) * al.T_hov])
    ref = lsq_linear(A, b, bounds=(P.uav.T_min, P.uav.T_max), method="trf", tol=1e-14, lsmr_tol="auto",
                     max_iter=10000)
    cost = lambda T: np.sum((A @ T - b) ** 2)  # noqa: E731
    assert cost(sol.thrusts) <= cost(ref.x) + 1e-9


def test_priorities_keep_attitude_before_lateral_force(hexa):
    al = hexa.allocator()
    w = hexa.static_hover_wrench().copy()
    w[0] += 60.0  # lateral force beyond the ~25 N authority
    w[4] += 2.0  # and a modest pitch moment that alone is feasible
    sol = al.solve(w)
    assert sol.saturated
    rel = np.abs(sol.unallocated) / al.w_ref
    assert rel[0] > 10 * rel[4]  # the lateral force is given up first


def test_explicit_rotor_list_with_cant_equals_the_ring(hexa):
    # The same hexarotor written rotor by rotor with cant_deg gives the same allocation matrix.
    from aeroarm.models.multirotor import Multirotor
    from aeroarm.models.schema import UAVSpec

    rotors = []
    for i in range(6):
        g = math.radians(60 * i)
        rotors.append({"position": [0.5225 * math.cos(g), 0.5225 * math.sin(g), 0.0],
                       "cant_deg": 30.0 * (-1) ** i, "spin": "ccw" if i % 2 == 0 else "cw",
                       "c_tau": 0.02, "thrust_max": 30.0})
    uav = Multirotor(UAVSpec(mass=7.5, inertia=[0.36, 0.36, 0.62], rotors=rotors))
    assert np.allclose(uav.B, hexa.uav.B, atol=1e-12) and uav.fully_actuated
    with pytest.raises(ValueError, match="either 'axis' or 'cant_deg'"):
        UAVSpec(mass=7.5, inertia=0.5, rotors=[{**rotors[0], "axis": [0, 0, 1]}])


def _kkt_violation(A, b, lo, hi, x):
    """Largest violation of the box-constrained least-squares optimality conditions at ``x``."""
    g = A.T @ (A @ x - b)
    at_lo, at_hi = x <= lo + 1e-12, x >= hi - 1e-12
    free = ~(at_lo | at_hi)
    return max(np.max(np.abs(g[free]), initial=0.0), np.max(-g[at_lo], initial=0.0), np.max(g[at_hi], initial=0.0))


def test_bounded_lsq_separable_closed_form(rng):
    # A diagonal A separates the problem: the minimiser is the clipped unconstrained solution.
    from aeroarm.controllers.allocation import bounded_lsq

    for _ in range(50):
        d = rng.uniform(0.5, 2.0, size=6)
        A, b = np.diag(d), rng.normal(size=6) * 3.0
        lo, hi = -np.ones(6), np.ones(6)
        x = bounded_lsq(A, b, lo, hi, rng.uniform(-1, 1, size=6))
        assert np.allclose(x, np.clip(b / d, lo, hi), atol=1e-14)


@pytest.mark.parametrize("name", ["octo", "hexa"])
def test_bounded_lsq_matches_bvls_and_kkt(name, request, rng):
    from aeroarm._jit import matvec
    from aeroarm.controllers.allocation import bounded_lsq

    P = request.getfixturevalue(name)
    al, uav = P.allocator(), P.uav
    n_checked = 0
    for _ in range(300):
        w = P.static_hover_wrench() + rng.normal(size=6) * np.array([20, 20, 40, 15, 15, 3])
        wr = w[al.rows]
        T0 = matvec(al._K, wr) + al._k0  # (the allocator's own start, to the bit)
        if np.all((T0 >= uav.T_min) & (T0 <= uav.T_max)):
            continue
        n_checked += 1
        b = np.concatenate([al.sqrtW * wr, al._b_reg])
        x = bounded_lsq(al._A, b, uav.T_min, uav.T_max, T0)
        ref = lsq_linear(al._A, b, bounds=(uav.T_min, uav.T_max), method="bvls", tol=1e-12).x
        assert x is not None
        assert np.all(x >= uav.T_min) and np.all(x <= uav.T_max)
        assert np.max(np.abs(x - ref)) < 1e-9  # N; the minimiser is unique (strictly convex)
        assert _kkt_violation(al._A, b, uav.T_min, uav.T_max, x) < 1e-12
        # Any start in (or out of) the box reaches the same minimiser.
        x2 = bounded_lsq(al._A, b, uav.T_min, uav.T_max, rng.uniform(-10, 40, size=uav.n_rotors))
        assert np.max(np.abs(x2 - x)) < 1e-9
        assert al.solve(w).thrusts.tolist() == np.clip(x, uav.T_min, uav.T_max).tolist()
    assert n_checked > 100


def test_bounded_lsq_gives_up_and_allocator_falls_back(octo, monkeypatch):
    import aeroarm.controllers.allocation as alloc

    al, uav = octo.allocator(), octo.uav
    w = octo.static_hover_wrench().copy()
    w[3] += 60.0
    wr = w[al.rows]
    b = np.concatenate([al.sqrtW * wr, al._b_reg])
    T0 = al._K @ wr + al._k0
    assert alloc.bounded_lsq(al._A, b, uav.T_min, uav.T_max, T0, max_iter=0) is None
    fast = al.solve(w).thrusts
    monkeypatch.setattr(alloc, "bounded_lsq", lambda *a, **k: None)
    slow = al.solve(w).thrusts  # SciPy's BVLS
    ref = lsq_linear(al._A, b, bounds=(uav.T_min, uav.T_max), method="bvls", tol=1e-12).x
    assert np.allclose(slow, np.clip(ref, uav.T_min, uav.T_max), atol=0, rtol=0)
    assert np.max(np.abs(fast - slow)) < 1e-9


@pytest.mark.skipif(not _jit.ENABLED, reason="the compiled allocator needs Numba (a dependency)")
@pytest.mark.parametrize("name", ["octo", "hexa"])
def test_compiled_allocator_equals_the_python_one(name, request):
    # One source (allocate_into, bounded_lsq_into), run as a kernel or as Python: the same thrusts
    # within rounding (the kernel's least squares is a Householder QR of its own, Python's LAPACK's dgels),
    # the same flags, on random demands inside and far outside the thrust box.
    from aeroarm.controllers.allocation import Allocator

    P = request.getfixturevalue(name)
    py = Allocator(P.uav, hover_thrusts=P.hover_thrusts())
    nb = Allocator(P.uav, hover_thrusts=P.hover_thrusts(), compiled=True)
    assert nb.compiled and not py.compiled
    rng = np.random.default_rng(5)
    hover = P.static_hover_wrench()
    saturated = 0
    for k in range(400):
        w = hover + rng.normal(scale=[5, 5, 30, 3, 3, 1]) * (3.0 if k % 2 else 0.3)
        a, b = py.solve(w), nb.solve(w)
        assert np.abs(a.thrusts - b.thrusts).max() < 1e-9 * max(1.0, np.abs(a.thrusts).max())
        assert np.abs(a.unallocated - b.unallocated).max() < 1e-9 * max(1.0, np.abs(w).max())
        assert a.saturated == b.saturated and a.unallocatable == b.unallocatable
        assert np.array_equal(a.axis_saturated, b.axis_saturated)
        saturated += a.saturated
    assert 50 < saturated < 350  # both branches exercised


@pytest.mark.skipif(not _jit.ENABLED, reason="the compiled least squares needs Numba (a dependency)")
def test_the_kernels_least_squares_on_chosen_columns_equals_numpy(rng):
    # lstsq_cols_into in a kernel is a Householder QR of its own (no LAPACK call, no array made): on random
    # tall matrices and random subsets of their columns it gives NumPy's lstsq to rounding, as the Python
    # form (LAPACK's dgels) does; rank-deficient columns raise LinAlgError in both.
    import numba

    from aeroarm.controllers.allocation import lstsq_cols_into

    @numba.njit
    def solve(A, cols, k, b, x, QR):
        lstsq_cols_into(A, cols, k, b, x, QR)

    for _ in range(200):
        m, n = rng.integers(4, 14), rng.integers(1, 8)
        n = min(n, m)
        A, b = rng.normal(size=(m, n)), rng.normal(size=m)
        k = int(rng.integers(1, n + 1))
        cols = rng.permutation(n).astype(np.int64)
        ref = np.linalg.lstsq(A[:, cols[:k]], b, rcond=None)[0]
        for f in (solve, lstsq_cols_into):
            x = np.full(n, 7.0)
            f(A, cols, k, b, x, np.full((m + 2, max(m, n)), np.nan))
            assert np.allclose(x[:k], ref, rtol=1e-10, atol=1e-12)
            assert np.all(x[k:] == 7.0)  # (only the first k entries are written)
    A = rng.normal(size=(6, 3))
    A[:, 2] = 0.0
    for f in (solve, lstsq_cols_into):
        with pytest.raises(np.linalg.LinAlgError):
            f(A, np.arange(3, dtype=np.int64), 3, np.ones(6), np.empty(3), np.empty((8, 6)))
