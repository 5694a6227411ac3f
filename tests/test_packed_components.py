"""The packed components a whole-loop kernel calls (references, the PID, the open loop), written once.

Each component is a jitable function on packed float arrays; its Python class runs the same function.
Here the packed function, compiled (its kernel) and as Python, is held to the class it packs, and both
to an independent statement of what the class computed before it was packed (the closed forms below);
a deliberately wrong packed parameter is shown to be caught.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from aeroarm import _jit, geometry
from aeroarm.controllers.base import Measurement, saturation_mask
from aeroarm.controllers.open_loop import OPEN_LOOP, OPEN_LOOP_OUT, OPEN_LOOP_PARAMS, OpenLoop, open_loop_into
from aeroarm.controllers.pid import (PID, PID_KERNEL, PID_OUT, PID_PARAMS, PID_STATE, PIDGains, PIDState,
                                     pid_packed_step)
from aeroarm.errors import ConfigError
from aeroarm.models.platform import Platform
from aeroarm.references import library as lib
from aeroarm.references.base import Reference
from aeroarm.references.library import (REF_OUT, REFERENCE, Helix, Hold, JointHold, JointSine, Quintic,
                                        reference_into)

REL = 1e-12


def close(a, b, rel=REL) -> bool:
    """``|a - b| <= rel max(1, |b|)`` entrywise (NaNs alike)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and bool(np.all((np.abs(a - b) <= rel * np.maximum(1.0, np.abs(b)))
                                              | (np.isnan(a) & np.isnan(b))))


def flat(r: Reference) -> np.ndarray:
    return np.concatenate([np.ravel(np.asarray(getattr(r, k), float)) for k in Reference.__dataclass_fields__])


# -- references ----------------------------------------------------------------------------------------
T0, TQ = 1.5, 6.0  # the quintic's window [T0, T0 + TQ]
TIMES = np.r_[np.linspace(-1.0, 12.0, 131), 0.0, T0, T0 + TQ, T0 + 1e-9, T0 - 1e-9, T0 + TQ - 1e-9, T0 + TQ + 1e-9,
              T0 + 0.5 * TQ, 100.0, 1234.5678]


def joints_of(kind: str, n: int):
    q0 = np.linspace(-0.8, 1.2, n)
    if kind == "hold":
        return JointHold(q0)
    return JointSine(q0, np.radians(np.linspace(5.0, 12.0, n)), np.linspace(12.0, 6.0, n))


def trajectory(kind: str, joints):
    if kind == "hold":
        return Hold([1.0, -2.0, 3.5], joints, psi=0.3, rpy=(0.05, -0.02))
    if kind == "helix":
        return Helix(joints, speed=0.4, radius=1.5, period=10.0, origin=(0.3, 0.2, 1.0), psi=-0.4)
    return Quintic(joints, start=[0.1, 0.2, 1.0], end=[2.0, -1.0, 3.0], duration=TQ, t0=T0, psi=0.2, rpy=(0.01, 0.03))


def expected(kind: str, jkind: str, n: int, t: float) -> np.ndarray:
    """The reference as the classes computed it before they were packed (NumPy, closed forms)."""
    q0 = np.linspace(-0.8, 1.2, n)
    z = np.zeros(3)
    if kind == "hold":
        p, v, a, j, s, psi, rp = np.array([1.0, -2.0, 3.5]), z, z, z, z, 0.3, (0.05, -0.02)
    elif kind == "helix":
        r, w, psi, rp = 1.5, 2.0 * math.pi / 10.0, -0.4, (0.0, 0.0)
        sn, c = math.sin(w * t), math.cos(w * t)
        p = np.array([0.3, 0.2, 1.0]) + np.array([0.4 * t, r * sn, r * (1.0 - c)])
        v = np.array([0.4, r * w * c, r * w * sn])
        a = np.array([0.0, -r * w**2 * sn, r * w**2 * c])
        j = np.array([0.0, -r * w**3 * c, -r * w**3 * sn])
        s = np.array([0.0, r * w**4 * sn, -r * w**4 * c])
    else:
        psi, rp, T = 0.2, (0.01, 0.03), TQ
        p0, d = np.array([0.1, 0.2, 1.0]), np.array([2.0, -1.0, 3.0]) - np.array([0.1, 0.2, 1.0])
        tau = min(max((t - T0) / T, 0.0), 1.0)
        inside = 0.0 < (t - T0) < T
        sg = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T if inside else 0.0
        dds = (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2 if inside else 0.0
        ddds = (60 - 360 * tau + 360 * tau**2) / T**3 if inside else 0.0
        dddds = (-360 + 720 * tau) / T**4 if inside else 0.0
        p, v, a, j, s = p0 + sg * d, ds * d, dds * d, ddds * d, dddds * d
    if jkind == "hold":
        q, qd, qdd = q0, np.zeros(n), np.zeros(n)
    else:
        A, wq = np.radians(np.linspace(5.0, 12.0, n)), 2.0 * math.pi / np.linspace(12.0, 6.0, n)
        q, qd, qdd = q0 + A * np.sin(wq * t), A * wq * np.cos(wq * t), -A * wq**2 * np.sin(wq * t)
    return np.concatenate([p, v, a, j, s, [psi, 0.0, 0.0], [rp[0], rp[1], psi], z, z, q, qd, qdd])


CASES = [(k, jk, n) for k in ("hold", "helix", "quintic") for jk, n in (("hold", 0), ("hold", 3), ("sine", 3),
                                                                        ("sine", 5))]


def run_packed(kind, params, n, times, fn):
    out = np.empty((len(times), REF_OUT.size(n)))
    for i, t in enumerate(times):
        fn(kind, params, n, float(t), out[i])
    return out


def test_ref_out_is_the_reference_record():
    assert [k for k, _ in REF_OUT.fields] == list(Reference.__dataclass_fields__)
    assert REF_OUT.size(4) == 5 * 3 + 3 + 3 * 3 + 3 * 4


@pytest.mark.parametrize("kind,jkind,n", CASES)
def test_packed_reference_compiled_python_and_class_agree(kind, jkind, n):
    tr = trajectory(kind, joints_of(jkind, n))
    code, params = tr.packed()
    assert code == {"hold": lib.REF_HOLD, "helix": lib.REF_HELIX, "quintic": lib.REF_QUINTIC}[kind]
    assert params.dtype == np.float64
    jcode = lib.JOINT_HOLD if jkind == "hold" else lib.JOINT_SINE
    assert params.size == lib.TRAJECTORY_PARAMS[code].size() + lib.JOINT_PARAMS[jcode].size(n)
    compiled = run_packed(code, params, n, TIMES, REFERENCE.get())
    if _jit.ENABLED:
        assert REFERENCE.get() is not REFERENCE.py_func  # (the compiled kernel, not the Python function)
    python = run_packed(code, params, n, TIMES, reference_into)
    cls = np.array([flat(tr(float(t))) for t in TIMES])
    assert np.array_equal(compiled, python)  # the same source, the same bits
    assert np.array_equal(cls, python)
    for t, row in zip(TIMES, python):
        assert close(row, expected(kind, jkind, n, float(t))), t


@pytest.mark.parametrize("kind,jkind,n", [c for c in CASES if c[2] > 0])
def test_a_wrong_packed_reference_parameter_is_caught(kind, jkind, n):
    # Every packed entry matters: changed by 1e-6 (a kind code by one), the comparison above fails.
    code, params = trajectory(kind, joints_of(jkind, n)).packed()
    times = TIMES[::7]
    want = np.array([expected(kind, jkind, n, float(t)) for t in times])
    assert all(close(r, w) for r, w in zip(run_packed(code, params, n, times, REFERENCE.get()), want))
    j = lib.TRAJECTORY_PARAMS[code].size()
    for i in range(params.size):
        bad = params.copy()
        bad[i] += 1.0 if i == j else 1e-6
        try:
            got = run_packed(code, bad, n, times, REFERENCE.get())
        except ValueError as exc:  # a joint kind that does not exist, or whose size does not fit
            assert i == j and "joint" in str(exc)
            continue
        assert not all(close(r, w) for r, w in zip(got, want)), f"entry {i} of {kind}/{jkind}: not caught"


def test_an_unknown_reference_kind_is_refused_on_both_paths():
    code, params = trajectory("helix", joints_of("sine", 3)).packed()
    out = np.empty(REF_OUT.size(3))
    for fn in (reference_into, REFERENCE.get()):
        with pytest.raises(ValueError, match="unknown reference kind"):
            fn(7, params, 3, 0.5, out)
        bad = params.copy()
        bad[lib.HELIX_PARAMS.size()] = 5.0  # the joints' kind code
        with pytest.raises(ValueError, match="unknown joint reference kind"):
            fn(code, bad, 3, 0.5, out)
        with pytest.raises(ValueError, match="do not fit a joint sine of n joints"):
            fn(code, params, 2, 0.5, np.empty(REF_OUT.size(2)))  # n wrong: refused, not read past the end
        with pytest.raises(ValueError, match="do not fit a joint sine of n joints"):
            fn(code, params[:-1], 3, 0.5, out)
        with pytest.raises(ValueError, match="out is not the size of a reference record"):
            fn(code, params, 3, 0.5, out[:-1])


def test_joint_references_alone_match_their_closed_forms():
    for jkind in ("hold", "sine"):
        js = joints_of(jkind, 3)
        for t in TIMES[::5]:
            want = expected("hold", jkind, 3, float(t))[-9:]
            assert close(np.concatenate(js(float(t))), want)


def test_a_trajectory_takes_only_the_packed_joint_references():
    with pytest.raises(TypeError, match="joints: expected JointHold or JointSine, got function"):
        Hold([0.0, 0.0, 0.0], lambda t: (np.zeros(3),) * 3)


# -- the PID -------------------------------------------------------------------------------------------
def _pid_step_before(prm, st, p, v, R, w, axis_sat, p_d, v_d, a_d, rpy_ref):
    """The PID law as it was written before it was packed (NumPy arrays and products), for comparison."""
    from aeroarm.controllers.laws_asmc import clamp_force, desired_roll_pitch, position_freeze, wrap
    from aeroarm.geometry import R_to_euler_zyx, cross, euler_rate_matrix

    def bound(x, b):
        return np.minimum(np.maximum(x, -b), b)

    e, ed = p - p_d, v - v_d
    F = prm.m * (a_d - prm.kd * ed - prm.kp * e - prm.ki * st.i_p)
    F[2] += prm.m * prm.g
    F, clamped = clamp_force(F, prm.az_min, prm.tan_tilt_max)
    if prm.fully_actuated:
        f_B, rpy_d = R.T @ F, np.array(rpy_ref, dtype=float)
    else:
        f = float(F @ R[:, 2])
        if f > prm.f_max or f < 0.0:
            f, clamped = min(max(f, 0.0), prm.f_max), True
        f_B = np.array([0.0, 0.0, f])
        rpy_d = np.array([*desired_roll_pitch(F, float(rpy_ref[2])), float(rpy_ref[2])])
    freeze_p = position_freeze(axis_sat[:3], R, prm.fully_actuated) if prm.freeze and axis_sat is not None else None
    if clamped and prm.freeze:
        i_p = st.i_p
    else:
        i_p = st.i_p + prm.dt * e
        if freeze_p is not None:
            i_p = np.where(freeze_p, st.i_p, i_p)
    i_p = bound(i_p, prm.ip_max)
    rpy = R_to_euler_zyx(R)
    e_att = rpy_d - rpy
    e_att[2] = wrap(float(e_att[2]))
    w_c = euler_rate_matrix(rpy[0], rpy[1]) @ (prm.k_att * e_att)
    e_w = w_c - w
    w_prev = st.w_prev if st.started else w
    d = st.d + prm.alpha_d * ((w - w_prev) / prm.dt - st.d)
    M_B = prm.J @ (prm.kp_r * e_w + prm.ki_r * st.i_r - prm.kd_r * d)
    if prm.gyro:
        M_B = M_B + cross(w, prm.J @ w)
    i_r = st.i_r + prm.dt * e_w
    if prm.freeze and axis_sat is not None and axis_sat[3:6].any():
        i_r = np.where(axis_sat[3:6], st.i_r, i_r)
    i_r = bound(i_r, prm.ir_max)
    return f_B, M_B, PIDState(i_p, i_r, w, d, True), np.concatenate([F, rpy_d, w_c, st.i_p, st.i_r])


PID_GAINS = {"default": None, "no_freeze_no_gyro": {"freeze_on_saturation": False, "gyro_compensation": False},
             "tight": {"rate_kd": (0.02, 0.02, 0.01), "tilt_max_deg": 25.0, "az_min_ratio": 0.6,
                       "pos_i_max": (0.05, 0.05, 0.05), "rate_i_max": (0.5, 0.5, 0.5)}}


def closed_loop_like(rng, ref, n_steps, sat_p, dt=1e-3):
    """Measurements near the reference (position and velocity errors that wander, attitudes near the
    heading, body rates), and now and then a kick: the clamps and the integrators' bounds act."""
    e_p, e_v = np.zeros(3), np.zeros(3)
    out = []
    for k in range(n_steps):
        t = k * dt
        r = ref(t)
        e_p = 0.97 * e_p + rng.normal(scale=0.01, size=3)
        e_v = 0.9 * e_v + rng.normal(scale=0.03, size=3)
        if k % 97 == 50:
            e_p = e_p + rng.normal(scale=1.0, size=3)  # a kick: the tilt and thrust clamps act
        R = geometry.euler_zyx_to_R(*(rng.normal(scale=0.15, size=2)), r.psi + rng.normal(scale=0.2))
        out.append((t, Measurement(t, r.p + e_p, R, r.v + e_v, rng.normal(scale=0.8, size=3), r.q, r.qd,
                                   rng.normal(size=3), rng.normal(size=3), np.zeros(r.q.size),
                                   rng.random(6) < sat_p), r))
    return out


def pid_case(platform, gains, sat_p, seed=5, n_steps=600):
    pf = Platform.from_file(platform)
    pid = PID(pf.uav, PIDGains(**gains) if gains else None, dt=1e-3)
    ref = Helix(JointSine(pf.arm.q_home, 0.1, [12.0, 10.0, 8.0]), psi=0.4) if platform == "octo" else \
        Hold([0.2, -0.1, 1.0], JointHold(pf.arm.q_home), psi=-0.3, rpy=(0.05, -0.04))
    return pid, ref, closed_loop_like(np.random.default_rng(seed), ref, n_steps, sat_p)


def run_pid_packed(Pa, Sa, ref, seq, fn):
    """The packed step over ``seq``: per period the command and logged values, and the state after."""
    kind, rp = ref.packed()
    n = ref.n
    rec, out = np.empty(REF_OUT.size(n)), np.empty(PID_OUT.size())
    rows = []
    for t, m, _ in seq:
        reference_into(kind, rp, n, t, rec)
        fn(Pa, Sa, t, m.p_W, m.v_W, m.R_WB, m.w_B, m.applied_f_B, m.applied_M_B, m.axis_saturated, rec, out)
        rows.append(np.concatenate([out, Sa]))
    return np.array(rows)


def run_pid_class(pid, seq):
    rows = []
    for t, m, r in seq:
        f_B, M_B = pid.update(t, m, r)
        rows.append(np.concatenate([f_B, M_B, *pid.log_values().values(), PID_STATE.pack(pid.state)]))
        assert np.array_equal(pid.log_vector(), rows[-1][6:6 + 15])
    return np.array(rows)


PID_CASES = [(pf, g, s) for pf in ("hexa", "octo") for g in PID_GAINS for s in (0.0, 0.3)]


@pytest.mark.parametrize("platform,gains,sat_p", PID_CASES)
def test_packed_pid_compiled_equals_the_pid_class(platform, gains, sat_p):
    pid, ref, seq = pid_case(platform, PID_GAINS[gains], sat_p)
    pid.compiled = False
    pid.reset()
    Pa, Sa, log_index = pid.packed()
    assert np.array_equal(log_index, PID_OUT.indices("F", "rpy_d", "omega_c", "i_p", "i_r"))
    want = run_pid_class(pid, seq)
    got = run_pid_packed(Pa, Sa, ref, seq, PID_KERNEL.get())
    assert close(got, want)  # command, logged values (out[log_index] in the order of log_values) and state
    assert np.array_equal(got[:, log_index], want[:, 6:21])
    assert np.array_equal(run_pid_packed(*pid.__class__(pid.uav, pid.gains, dt=1e-3).packed()[:2], ref, seq,
                                         pid_packed_step), got)  # as Python: the same bits
    # The class on its compiled path: the same bits as on its Python path.
    pid.compiled = True
    pid.reset()
    assert np.array_equal(run_pid_class(pid, seq), want)
    # and the law is the one written before it was packed (NumPy products: rounding apart).
    st, prm = PIDState.initial(), pid.params
    for (t, m, r), row in zip(seq, want):
        rpy_ref = r.rpy if prm.fully_actuated else np.array([0.0, 0.0, r.psi])
        f_B, M_B, st, logged = _pid_step_before(prm, st, m.p_W, m.v_W, m.R_WB, m.w_B, saturation_mask(m), r.p, r.v,
                                                r.a, rpy_ref)
        assert close(np.concatenate([f_B, M_B, logged, PID_STATE.pack(st)]), row, 1e-11), t
    if sat_p:
        assert want[:, 6:9].std() > 1.0  # (the run moved: the kicks and the flags did something)


def test_the_pid_sequences_reach_the_clamps_and_bounds():
    # What the comparisons above exercise: the controller-side clamps, both integrator bounds, the thrust bound.
    for platform in ("hexa", "octo"):
        pid, ref, seq = pid_case(platform, PID_GAINS["tight"], 0.3)
        pid.compiled = False
        pid.reset()
        rows = run_pid_class(pid, seq)
        prm = pid.params
        F, i_p, i_r = rows[:, 6:9], rows[:, 21:24], rows[:, 24:27]
        assert np.mean(F[:, 2] <= prm.az_min * (1 + 1e-12)) > 0.1
        assert np.mean(np.hypot(F[:, 0], F[:, 1]) >= prm.tan_tilt_max * F[:, 2] * (1 - 1e-12)) > 0.1
        assert np.mean(np.isclose(np.abs(i_p), prm.ip_max, rtol=1e-12)) > 0.1
        assert np.mean(np.isclose(np.abs(i_r), prm.ir_max, rtol=1e-12)) > 0.1
        if not prm.fully_actuated:
            assert np.any(rows[:, 2] == prm.f_max)


@pytest.mark.parametrize("platform", ["hexa", "octo"])
def test_a_wrong_packed_pid_parameter_is_caught(platform):
    # Each packed parameter (every entry of the field at once), changed (a flag flipped, a number by 1e-6
    # of its scale), changes the run: a packing that misplaced or dropped it would be caught.
    pid, ref, seq = pid_case(platform, PID_GAINS["tight"], 0.3)
    pid.compiled = False
    pid.reset()
    Pa, Sa, _ = pid.packed()  # (the state at the start: packed() copies the state now)
    want = run_pid_class(pid, seq)
    assert close(run_pid_packed(Pa.copy(), Sa.copy(), ref, seq, PID_KERNEL.get()), want)
    unused = {"f_max"} if pid.params.fully_actuated else set()  # (the thrust bound of parallel rotors)
    for key, shape in PID_PARAMS.fields:
        if key in unused:
            continue
        bad = Pa.copy()
        s = PID_PARAMS.slice(key)
        bad[s] = 1.0 - bad[s] if shape == "bool" else bad[s] + 1e-6 * np.maximum(1.0, np.abs(bad[s]))
        got = run_pid_packed(bad, Sa.copy(), ref, seq, PID_KERNEL.get())
        assert not close(got, want), f"{key}: not caught"


# -- the open loop -------------------------------------------------------------------------------------
def open_loop_before(ol: OpenLoop, t: float) -> np.ndarray:
    """The command as OpenLoop.update computed it before it was packed (NumPy's searchsorted)."""
    w, tau = ol.base_wrench.copy(), ol.base_tau.copy()
    if ol.script is not None:
        row = ol.script[max(int(np.searchsorted(ol.script[:, 0], t, side="right")) - 1, 0)]
        w += row[1:7]
        tau += row[7:]
    f = np.array([0.0, 0.0, w[2]]) if ol.parallel else w[:3]
    return np.concatenate([f, w[3:6], tau])


def open_loop_of(n: int, scripted: bool, parallel: bool) -> OpenLoop:
    rng = np.random.default_rng(11 + n)
    script = None
    if scripted:
        script = np.column_stack([[0.5, 1.0, 1.25, 3.0, 7.5], rng.normal(size=(5, 6 + n))])
    return OpenLoop(base_wrench=rng.normal(size=6) + [0, 0, 60, 0, 0, 0], base_tau=rng.normal(size=n), script=script,
                    parallel_rotors=parallel)


OL_TIMES = [-1.0, 0.0, 0.5, 0.75, 1.0, 1.0 - 1e-12, 1.25, 2.0, 3.0, 3.0 + 1e-12, 7.5, 7.4999, 20.0, math.inf, math.nan]
OL_CASES = [(n, sc, par) for n in (0, 3) for sc in (False, True) for par in (False, True)]


def run_open_loop(Pa, n, fn, times=OL_TIMES):
    out = np.empty((len(times), OPEN_LOOP_OUT.size(n)))
    for i, t in enumerate(times):
        fn(Pa, n, t, out[i])
    return out


@pytest.mark.parametrize("n,scripted,parallel", OL_CASES)
def test_packed_open_loop_compiled_python_and_class_agree(n, scripted, parallel):
    ol = open_loop_of(n, scripted, parallel)
    Pa = ol.packed()
    assert Pa.dtype == np.float64 and Pa.size == OPEN_LOOP_PARAMS.size(n) + (5 * (7 + n) if scripted else 0)
    compiled = run_open_loop(Pa, n, OPEN_LOOP.get())
    python = run_open_loop(Pa, n, open_loop_into)
    meas = None  # (the open loop reads neither the measurement nor the reference)
    cls = np.array([np.concatenate([c.f_B, c.M_B, c.tau]) for c in (ol.update(t, meas, None) for t in OL_TIMES)])
    want = np.array([open_loop_before(ol, t) for t in OL_TIMES])
    assert np.array_equal(compiled, python) and np.array_equal(cls, python)
    assert np.array_equal(python, want)  # the same additions: the same bits
    if scripted:
        assert len({tuple(r) for r in want}) == 5  # each of the five rows was in force at some t


@pytest.mark.parametrize("n,parallel", [(0, False), (3, False), (3, True)])
def test_a_wrong_packed_open_loop_parameter_is_caught(n, parallel):
    # Each packed entry, changed by 1e-6 (a flag flipped, the count of rows by one), changes the command at
    # some t or is refused; the first row's time is the exception: before it, the first row applies anyway.
    ol = open_loop_of(n, True, parallel)
    Pa = ol.packed()
    want = np.array([open_loop_before(ol, t) for t in OL_TIMES])
    first_time = OPEN_LOOP_PARAMS.size(n)
    ignored = {first_time} | ({OPEN_LOOP_PARAMS.offset("base_f"), OPEN_LOOP_PARAMS.offset("base_f") + 1}
                              | {first_time + k * (7 + n) + c for k in range(5) for c in (1, 2)} if parallel else set())
    for i in range(Pa.size):
        if i in ignored:  # (and with parallel rotors, f_x and f_y, which are dropped)
            continue
        bad = Pa.copy()
        if i == OPEN_LOOP_PARAMS.offset("parallel"):
            bad[i] = 1.0 - bad[i]
        else:
            bad[i] += 1.0 if i == OPEN_LOOP_PARAMS.offset("rows") else 1e-6
        try:
            got = run_open_loop(bad, n, OPEN_LOOP.get())
        except ValueError as exc:
            assert i == OPEN_LOOP_PARAMS.offset("rows") and "do not fit" in str(exc)
            continue
        assert not np.array_equal(got, want, equal_nan=True), f"entry {i}: not caught"


def test_open_loop_sizes_are_checked():
    ol = open_loop_of(3, True, False)
    Pa = ol.packed()
    for fn in (open_loop_into, OPEN_LOOP.get()):
        with pytest.raises(ValueError, match="do not fit n joints"):
            fn(Pa, 2, 0.5, np.empty(OPEN_LOOP_OUT.size(2)))
        with pytest.raises(ValueError, match="out is not the size"):
            fn(Pa, 3, 0.5, np.empty(OPEN_LOOP_OUT.size(2)))
    with pytest.raises(ConfigError, match="at least one row of 10 numbers"):
        OpenLoop(base_wrench=np.zeros(6), base_tau=np.zeros(3), script=np.zeros((0, 10)))
    with pytest.raises(ConfigError, match="controller.open_loop.wrench"):
        OpenLoop(base_wrench=np.zeros(5), base_tau=np.zeros(3))
