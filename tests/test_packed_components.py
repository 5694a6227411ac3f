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

from aeroarm import _jit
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
