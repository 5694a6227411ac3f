"""Disturbances on packed float arrays: each kind's per-step evaluation, written once.

Each kind of :mod:`~aeroarm.disturbances.models` has one jitable function that adds its wrench at
time ``t`` into the five parts of a :class:`~aeroarm.disturbances.base.DisturbanceWrench`, reading
its parameters from a float array ``p`` and updating its state ``s`` in place (both laid out by a
:class:`~aeroarm.layout.Layout` below). The classes' ``add_to`` call these functions (through the
kernel :data:`ADD_ONE`), and a whole-loop kernel calls :func:`add_packed` on every disturbance of a
run packed by :func:`pack_disturbances`: the Python engine and the kernel run one source.

The packed form of a list of ``K`` disturbances (:class:`PackedDisturbances`): ``kinds[k]`` one of
:data:`KINDS`; parameters ``params[p_off[k]:p_off[k + 1]]``; state ``state[s_off[k]:s_off[k + 1]]``
(empty for a stateless kind). The wrench goes into one float array ``out`` of ``12 + n`` entries, the
fields of :class:`~aeroarm.disturbances.base.DisturbanceWrench` in order: ``force_W`` (3),
``moment_B`` (3), ``joint`` (n), ``F_ee_W`` (3), ``tau_ee_W`` (3).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import jitable, kernel, some
from ..errors import ConfigError
from ..layout import Layout

#: Kind codes (``kinds[k]``).
CONSTANT, SINUSOID, GUST, CUTTING_LOAD, BRANCH = 1, 2, 3, 4, 5
KINDS = {"Constant": CONSTANT, "Sinusoid": SINUSOID, "Gust": GUST, "CuttingLoad": CUTTING_LOAD, "Branch": BRANCH}

#: Target codes of a one-target kind: the parts of the wrench, as in ``TARGET_FIELDS`` of the models.
TARGET_CODES = {"force_W": 0, "moment_B": 1, "joint": 2, "F_ee_W": 3}

_TWO_PI = 2.0 * math.pi

#: The sections of ``out`` (:func:`add_packed`) for ``n`` joints: field -> slice.
def out_slices(n: int) -> dict[str, slice]:
    return {"force_W": slice(0, 3), "moment_B": slice(3, 6), "joint": slice(6, 6 + n),
            "F_ee_W": slice(6 + n, 9 + n), "tau_ee_W": slice(9 + n, 12 + n)}


@jitable
def _target(code, f, m, j, F):
    """The part of the wrench a one-target kind adds to (:data:`TARGET_CODES`)."""
    if code == 0:
        return f
    if code == 1:
        return m
    if code == 2:
        return j
    return F


# -- Constant --------------------------------------------------------------------------------------
class ConstantParams(NamedTuple):
    """:class:`~aeroarm.disturbances.models.Constant`: the window and the (scaled) values it adds."""

    t_start: float  # [s]
    t_stop: float  # [s] (inf: never switched off)
    k: int  # entries of ``joint`` (0 when absent)
    force_W: tuple  # (3,) [N] inertial, or None
    moment_B: tuple  # (3,) [N m] body, or None
    F_ee_W: tuple  # (3,) [N] inertial, or None
    joint: np.ndarray  # (k,) [N m], or None


CONSTANT_PARAMS = Layout(ConstantParams, name="constant_params", t_start=(), t_stop=(), k="int",
                         force_W="optional3", moment_B="optional3", F_ee_W="optional3", joint="optional_n")
_read_constant = CONSTANT_PARAMS.reader()
_K_CONSTANT = CONSTANT_PARAMS.offset("k")


@jitable
def _add3(target, x):
    target[0] = target[0] + x[0]
    target[1] = target[1] + x[1]
    target[2] = target[2] + x[2]


@jitable
def constant_add(p, t, f, m, j, F):
    """:meth:`Constant.add_to`: each given value added over ``t_start <= t < t_stop`` (a joint vector of
    one entry is added to every joint, as NumPy broadcasts it)."""
    P = _read_constant(p, int(p[_K_CONSTANT]))
    if not (P.t_start <= t < P.t_stop):
        return
    if P.force_W is not None:
        _add3(f, some(P.force_W))
    if P.moment_B is not None:
        _add3(m, some(P.moment_B))
    if P.joint is not None:
        x = some(P.joint)
        one = x.shape[0] == 1
        for i in range(j.shape[0]):
            j[i] = j[i] + (x[0] if one else x[i])
    if P.F_ee_W is not None:
        _add3(F, some(P.F_ee_W))


# -- Sinusoid --------------------------------------------------------------------------------------
class SinusoidParams(NamedTuple):
    """:class:`~aeroarm.disturbances.models.Sinusoid`: ``a_i = A_i sin(w_i t + phi_i) (+ c_i)``."""

    t_start: float  # [s]
    t_stop: float  # [s]
    target: int  # :data:`TARGET_CODES`
    has_offset: bool  # add c (False: c is zero and not added)
    k: int  # axes
    amplitude: np.ndarray  # (k,) A (scaled) [N or N m]
    omega: np.ndarray  # (k,) 2 pi f [rad/s]
    phase: np.ndarray  # (k,) phi [rad]
    c: np.ndarray  # (k,) offset c [N or N m]


SINUSOID_PARAMS = Layout(SinusoidParams, name="sinusoid_params", t_start=(), t_stop=(), target="int",
                         has_offset="bool", k="int", amplitude="n", omega="n", phase="n", c="n")
_read_sinusoid = SINUSOID_PARAMS.reader()
_K_SINUSOID = SINUSOID_PARAMS.offset("k")
_TARGET_SINUSOID = SINUSOID_PARAMS.offset("target")


@jitable
def sinusoid_add(p, t, target):
    """:meth:`Sinusoid.add_to` (spec Part 2 Table D ``dist.*``): ``target_i += A_i sin(w_i t + phi_i) (+ c_i)``
    over ``t_start <= t < t_stop``, ``t`` absolute time (one axis on several joints: added to each)."""
    P = _read_sinusoid(p, int(p[_K_SINUSOID]))
    if not (P.t_start <= t < P.t_stop):
        return
    k = P.k
    for i in range(target.shape[0]):
        a = i if k != 1 else 0
        x = P.amplitude[a] * math.sin(P.omega[a] * t + P.phase[a])
        if P.has_offset:
            x = x + P.c[a]
        target[i] = target[i] + x


# -- Gust ------------------------------------------------------------------------------------------
class GustParams(NamedTuple):
    """:class:`~aeroarm.disturbances.models.Gust`: the "1 - cos" gust of Table D ``hover.gust``."""

    target: int  # :data:`TARGET_CODES` (force_W or F_ee_W)
    t_g: float  # start [s]
    T_g: float  # duration [s], > 0
    half_force: tuple  # (3,) (F/2) n_g, inertial [N]


GUST_PARAMS = Layout(GustParams, name="gust_params", target="int", t_g=(), T_g=(), half_force=3)
_read_gust = GUST_PARAMS.reader()
_TARGET_GUST = GUST_PARAMS.offset("target")


@jitable
def gust_shape(t, t_g, T_g):
    """``1 - cos(2 pi (t - t_g) / T_g)`` for ``t_g <= t <= t_g + T_g``, else 0 (spec Part 2 Table D
    ``hover.gust``)."""
    s = t - t_g
    if s < 0.0 or s > T_g:
        return 0.0
    return 1.0 - math.cos(_TWO_PI * s / T_g)


@jitable
def gust_add(p, t, target):
    """:meth:`Gust.add_to`: ``target += (F/2)(1 - cos(2 pi (t - t_g)/T_g)) n_g`` inside the gust."""
    P = _read_gust(p, 0)
    if t - P.t_g < 0.0 or t - P.t_g > P.T_g:
        return
    c = gust_shape(t, P.t_g, P.T_g)
    h = P.half_force
    target[0] = target[0] + c * h[0]
    target[1] = target[1] + c * h[1]
    target[2] = target[2] + c * h[2]


# -- CuttingLoad ------------------------------------------------------------------------------------
class CuttingLoadParams(NamedTuple):
    """:class:`~aeroarm.disturbances.models.CuttingLoad`: a force with a linear onset, then released."""

    target: int  # :data:`TARGET_CODES` (F_ee_W or force_W)
    t_start: float  # [s]
    t_stop: float  # [s] (inf: never released)
    onset: float  # ramp duration [s], >= 0
    force: tuple  # (3,) s F0, inertial [N]


CUTTING_LOAD_PARAMS = Layout(CuttingLoadParams, name="cutting_load_params", target="int", t_start=(), t_stop=(),
                             onset=(), force=3)
_read_cutting_load = CUTTING_LOAD_PARAMS.reader()
_TARGET_CUTTING_LOAD = CUTTING_LOAD_PARAMS.offset("target")


@jitable
def cutting_factor(t, t_start, t_stop, onset):
    """The ramp factor in [0, 1]: ``min(1, (t - t_start)/onset)`` on ``[t_start, t_stop)`` (1 for a
    step, ``onset = 0``), else 0 (Table D ``hover.branch``)."""
    if not (t_start <= t < t_stop):
        return 0.0
    if onset == 0.0:
        return 1.0
    return min(1.0, (t - t_start) / onset)


@jitable
def cutting_load_add(p, t, target):
    """:meth:`CuttingLoad.add_to`: ``target += a(t) F`` (``a`` of :func:`cutting_factor`), nothing when 0."""
    P = _read_cutting_load(p, 0)
    a = cutting_factor(t, P.t_start, P.t_stop, P.onset)
    if a == 0.0:
        return
    F = P.force
    target[0] = target[0] + a * F[0]
    target[1] = target[1] + a * F[1]
    target[2] = target[2] + a * F[2]


# -- one disturbance, and all of them ----------------------------------------------------------------
@jitable
def add_one(kind, p, s, t, p_W, R_WB, v_W, w_B, q, qd, p_ee, v_ee, f, m, j, F, tau):
    """Add the wrench of one disturbance of kind ``kind`` (parameters ``p``, state ``s``, updated) at
    ``t`` into the parts ``f`` (force_W), ``m`` (moment_B), ``j`` (joint), ``F`` (F_ee_W), ``tau``
    (tau_ee_W). Returns 0, or a nonzero code when it could not be evaluated (an unknown kind: -1)."""
    if kind == CONSTANT:
        constant_add(p, t, f, m, j, F)
        return 0
    if kind == SINUSOID:
        sinusoid_add(p, t, _target(int(p[_TARGET_SINUSOID]), f, m, j, F))
        return 0
    if kind == GUST:
        gust_add(p, t, _target(int(p[_TARGET_GUST]), f, m, j, F))
        return 0
    if kind == CUTTING_LOAD:
        cutting_load_add(p, t, _target(int(p[_TARGET_CUTTING_LOAD]), f, m, j, F))
        return 0
    return -1


@kernel("nvbfvmvvvvvvbbbbbb")
def ADD_ONE(kind, p, s, t, p_W, R_WB, v_W, w_B, q, qd, p_ee, v_ee, f, m, j, F, tau, status):
    """:func:`add_one` as a kernel (what the classes' ``add_to`` call): its code in ``status[0]``."""
    status[0] = add_one(kind, p, s, t, p_W, R_WB, v_W, w_B, q, qd, p_ee, v_ee, f, m, j, F, tau)


@jitable
def add_packed(kinds, p_off, params, s_off, state, t, p_W, R_WB, v_W, w_B, q, qd, p_ee, v_ee, out):
    """Add every packed disturbance's wrench at ``t`` into ``out`` (``12 + n``: force_W, moment_B, joint,
    F_ee_W, tau_ee_W; the caller zeroes it), in list order, updating ``state`` in place.

    ``p_ee``, ``v_ee``: the end-effector point's position and velocity, inertial [m, m/s] (any
    3-vectors when no disturbance reads them: ``needs_ee`` False). Returns 0, or ``1 + k`` when
    disturbance ``k`` could not be evaluated (:func:`packed_error` gives its error; the disturbances
    after it are not added)."""
    n = out.shape[0] - 12
    f = out[0:3]
    m = out[3:6]
    j = out[6:6 + n]
    F = out[6 + n:9 + n]
    tau = out[9 + n:12 + n]
    for k in range(kinds.shape[0]):
        code = add_one(kinds[k], params[p_off[k]:p_off[k + 1]], state[s_off[k]:s_off[k + 1]], t,
                       p_W, R_WB, v_W, w_B, q, qd, p_ee, v_ee, f, m, j, F, tau)
        if code != 0:
            return k + 1
    return 0


@kernel("iivibfvmvvvvvvbb")
def ADD_PACKED(kinds, p_off, params, s_off, state, t, p_W, R_WB, v_W, w_B, q, qd, p_ee, v_ee, out, status):
    """:func:`add_packed` as a kernel: its return value in ``status[0]``."""
    status[0] = add_packed(kinds, p_off, params, s_off, state, t, p_W, R_WB, v_W, w_B, q, qd, p_ee, v_ee, out)


# -- packing -----------------------------------------------------------------------------------------
class PackedDisturbances(NamedTuple):
    """A run's disturbances on flat arrays (module docstring), what :func:`add_packed` reads."""

    kinds: np.ndarray  # (K,) int64, :data:`KINDS`
    p_off: np.ndarray  # (K + 1,) int64
    params: np.ndarray  # float64
    s_off: np.ndarray  # (K + 1,) int64
    state: np.ndarray  # float64, updated in place by add_packed
    needs_ee: bool  # some disturbance reads the end-effector point


def _refuse(what: str) -> ConfigError:
    return ConfigError("sim.engine", "compiled", f"{what} is not in the compiled engine; sim.engine: python runs it")


def pack_disturbances(disturbances, n_joints: int) -> PackedDisturbances:
    """The disturbances (after their ``reset(rng)``) packed for :func:`add_packed`, their state as it
    is now (copied: the objects are not changed by the packed runs). A disturbance that is not one of
    the classes of :mod:`~aeroarm.disturbances.models` (a subclass included: it may add otherwise) is
    refused with a :class:`~aeroarm.errors.ConfigError` naming it."""
    from . import models  # (models imports this module)

    classes = {getattr(models, name): code for name, code in KINDS.items()}
    kinds, p_parts, s_parts = [], [], []
    for d in disturbances:
        code = classes.get(type(d))
        if code is None:
            raise _refuse(f"disturbance {getattr(d, 'name', '?')!r} of type {type(d).__name__}")
        p, s = d.packed(int(n_joints))
        kinds.append(code)
        p_parts.append(np.asarray(p, dtype=float).reshape(-1))
        s_parts.append(np.asarray(s, dtype=float).reshape(-1))

    def offsets(parts):
        return np.concatenate([[0], np.cumsum([a.size for a in parts], dtype=np.int64)]).astype(np.int64)

    def joined(parts):
        return np.ascontiguousarray(np.concatenate(parts) if parts else np.zeros(0))

    return PackedDisturbances(np.array(kinds, dtype=np.int64), offsets(p_parts), joined(p_parts), offsets(s_parts),
                              joined(s_parts), any(getattr(d, "needs_ee", False) for d in disturbances))


def packed_error(disturbances, status: int, p_ee_W) -> ConfigError:
    """The error of a nonzero ``status`` of :func:`add_packed` on these disturbances (as packed), the
    end effector at ``p_ee_W``: the one the disturbance's ``add_to`` raises in the Python engine."""
    k = int(status) - 1
    if not 0 <= k < len(disturbances):
        return ConfigError("status", int(status), f"0 or 1 .. {len(disturbances)} (add_packed)")
    d = disturbances[k]
    fault = getattr(d, "fault_error", None)
    if fault is None:
        return ConfigError("disturbance", getattr(d, "name", "?"), "a disturbance that evaluates (add_packed)")
    return fault(np.asarray(p_ee_W, dtype=float))
