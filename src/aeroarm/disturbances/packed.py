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

def out_slices(n: int) -> dict[str, slice]:
    """The parts of ``out`` (:func:`add_packed`) for ``n`` joints: field of
    :class:`~aeroarm.disturbances.base.DisturbanceWrench` -> slice."""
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


# -- Branch (spec Part 1 F, [P36-P37] corrected) ------------------------------------------------------
#: Branch model and mode codes.
PAPER, ISOTROPIC = 0, 1
GRASP, PUSH = 0, 1
#: Fault codes of :func:`branch_force`: the hinge at the end effector at contact (no rest direction
#: can be latched); a latched rest elevation beyond ``theta_max`` for the paper model.
FAULT_HINGE_AT_EE, FAULT_REST_ELEVATION = 1, 2
#: Below this lever arm [m] the branch direction is undefined and the branch exerts no force.
L_MIN = 1.0e-9
#: A hinge closer than this to the end effector at contact [m] gives no rest direction.
L_LATCH_MIN = 1.0e-6


class BranchParams(NamedTuple):
    """:class:`~aeroarm.disturbances.models.Branch`: its constants."""

    model: int  # PAPER | ISOTROPIC
    mode: int  # GRASP | PUSH
    t_contact: float  # t_c [s]
    cut_time: float  # [s] (inf: never cut)
    offset_W: tuple  # (3,) hinge relative to p_ee(t_c), inertial [m], or None (absolute hinge, in the state)
    K11: float  # K_b [N m/rad], row-major
    K12: float
    K21: float
    K22: float
    C11: float  # C_b [N m s/rad], row-major
    C12: float
    C21: float
    C22: float
    k_ax: float  # axial stiffness [N/m] (grasp only)
    n_c: tuple  # (3,) approach direction (push), or None
    cos_theta_max: float  # cos of the clamp of |theta_b| in sec(theta_b)
    theta_max: float  # [rad]


class BranchState(NamedTuple):
    """:class:`~aeroarm.disturbances.models.Branch`: what the contact latches."""

    latched: bool  # the contact geometry has been latched (first call with t_c <= t < cut_time)
    p_B: tuple  # (3,) hinge, inertial [m], or None (relative hinge, before the latch)
    u0: tuple  # (3,) rest direction hinge -> contact, or None (latched at contact)
    th0: float  # rest elevation and azimuth [rad] (of u0; 0 while u0 is None)
    ph0: float
    L_g: float  # lever arm at contact [m] (0 before the latch)


BRANCH_PARAMS = Layout(BranchParams, name="branch_params", model="int", mode="int", t_contact=(), cut_time=(),
                       offset_W="optional3", K11=(), K12=(), K21=(), K22=(), C11=(), C12=(), C21=(), C22=(),
                       k_ax=(), n_c="optional3", cos_theta_max=(), theta_max=())
BRANCH_STATE = Layout(BranchState, name="branch_state", latched="bool", p_B="optional3", u0="optional3", th0=(),
                      ph0=(), L_g=())
_read_branch, _read_branch_state = BRANCH_PARAMS.reader(), BRANCH_STATE.reader()
_write_branch_state = BRANCH_STATE.writer()
_T_CONTACT, _CUT_TIME = BRANCH_PARAMS.offset("t_contact"), BRANCH_PARAMS.offset("cut_time")


@jitable
def remainder(x, y):
    """IEEE 754 remainder of ``x`` by ``y`` (finite, nonzero ``y``): ``x - n y`` with ``n`` the integer
    nearest ``x / y``, ties to even; exact, so equal to ``math.remainder`` (which Numba lacks). From
    ``m = fmod(|x|, |y|)`` (exact): ``m`` if below ``|y|/2``, ``m - |y|`` (exact, Sterbenz) above it."""
    ax = abs(x)
    ay = abs(y)
    m = math.fmod(ax, ay)
    c = ay - m  # m < |y|/2 exactly when m < c (c exact whenever it matters)
    if m < c:
        r = m
    elif m > c:
        r = -c
    else:  # halfway: ax = k |y| + m; fmod(ax - m)/2 by |y| is m for an odd k, 0 for an even one
        r = m - 2.0 * math.fmod(0.5 * (ax - m), ay)
    return math.copysign(1.0, x) * r


@jitable
def branch_angles(ux, uy, uz):
    """Elevation theta and azimuth phi [rad] of a direction (spec Part 1 F)."""
    return math.atan2(uz, math.sqrt(ux * ux + uy * uy)), math.atan2(uy, ux)


@jitable
def _branch_latch(P, S, px, py, pz):
    """What the contact latches with the end effector at ``p``: (fault code, hinge (3), rest direction
    (3), its elevation and azimuth, lever arm); a fault gives its code and zeros."""
    if P.offset_W is not None:
        o = some(P.offset_W)
        bx, by, bz = px + o[0], py + o[1], pz + o[2]
    else:
        b = some(S.p_B)
        bx, by, bz = b[0], b[1], b[2]
    rx, ry, rz = px - bx, py - by, pz - bz
    L = math.sqrt(rx * rx + ry * ry + rz * rz)
    if S.u0 is not None:
        u = some(S.u0)
        return 0, bx, by, bz, u[0], u[1], u[2], S.th0, S.ph0, L
    if L < L_LATCH_MIN:
        return FAULT_HINGE_AT_EE, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    ux, uy, uz = rx / L, ry / L, rz / L
    th0, ph0 = branch_angles(ux, uy, uz)
    if P.model == PAPER and abs(th0) > P.theta_max:
        return FAULT_REST_ELEVATION, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    return 0, bx, by, bz, ux, uy, uz, th0, ph0, L


@jitable
def branch_force(p, s, t, p_ee, v_ee):
    """:meth:`Branch.force`: (fault code, F_ee [N] inertial) at ``t`` for the end effector at ``p_ee`` [m]
    moving at ``v_ee`` [m/s]; latches the state ``s`` at the first call in contact (a fault: nothing
    latched, no force). The formulas are the class docstring's (spec Part 1 F, [P36-P37] corrected)."""
    P = _read_branch(p, 0)
    if t < P.t_contact or t >= P.cut_time:
        return 0, 0.0, 0.0, 0.0
    px, py, pz = p_ee[0], p_ee[1], p_ee[2]
    S = _read_branch_state(s, 0)
    if S.latched:
        b = some(S.p_B)
        u = some(S.u0)  # (set by the latch)
        bx, by, bz, u0x, u0y, u0z, th0, ph0, L_g = b[0], b[1], b[2], u[0], u[1], u[2], S.th0, S.ph0, S.L_g
    else:
        code, bx, by, bz, u0x, u0y, u0z, th0, ph0, L_g = _branch_latch(P, S, px, py, pz)
        if code != 0:
            return code, 0.0, 0.0, 0.0
        _write_branch_state(s, (True, (bx, by, bz), (u0x, u0y, u0z), th0, ph0, L_g), 0)
    rx, ry, rz = px - bx, py - by, pz - bz
    h = math.sqrt(rx * rx + ry * ry)
    L = math.sqrt(rx * rx + ry * ry + rz * rz)
    if L < L_MIN:
        return 0, 0.0, 0.0, 0.0
    vx, vy, vz = v_ee[0], v_ee[1], v_ee[2]
    ux, uy, uz = rx / L, ry / L, rz / L
    if P.model == PAPER:
        c_th, s_th = h / L, rz / L
        if h > 0.0:
            c_ph, s_ph = rx / h, ry / h
        else:  # vertical: azimuth undefined, take the rest azimuth
            c_ph, s_ph = math.cos(ph0), math.sin(ph0)
        th = math.atan2(rz, h)
        ph = math.atan2(s_ph, c_ph)
        # e_theta = du/dtheta, e_phi = du/dphi / cos(theta) (spec Part 1 F)
        etx, ety, etz = -s_th * c_ph, -s_th * s_ph, c_th
        epx, epy = -s_ph, c_ph
        cos_c = c_th if c_th >= P.cos_theta_max else P.cos_theta_max  # |theta_b| <= theta_max
        d_th = th - th0
        d_ph = remainder(ph - ph0, _TWO_PI)  # wrapped to [-pi, pi]
        th_dot = (etx * vx + ety * vy + etz * vz) / L
        ph_dot = (epx * vx + epy * vy) / (L * cos_c)
        tau_th = P.K11 * d_th + P.K12 * d_ph + P.C11 * th_dot + P.C12 * ph_dot  # [P36] corrected
        tau_ph = P.K21 * d_th + P.K22 * d_ph + P.C21 * th_dot + P.C22 * ph_dot
        F_th = tau_th / L  # [P37]: force on the branch, tangent basis
        F_ph = tau_ph / (L * cos_c)
        fx = -(F_th * etx + F_ph * epx)  # reaction on the EE
        fy = -(F_th * ety + F_ph * epy)
        fz = -F_th * etz
    else:
        K, C = P.K11, P.C11
        # w = K (p - p_rest) + C v with p - p_rest = r - L u0
        wx = K * (rx - L * u0x) + C * vx
        wy = K * (ry - L * u0y) + C * vy
        wz = K * (rz - L * u0z) + C * vz
        uw = ux * wx + uy * wy + uz * wz
        q = -1.0 / (L * L)
        fx, fy, fz = q * (wx - uw * ux), q * (wy - uw * uy), q * (wz - uw * uz)
    if P.k_ax > 0.0:
        a = -P.k_ax * (L - L_g)
        fx, fy, fz = fx + a * ux, fy + a * uy, fz + a * uz
    if P.mode == PUSH:
        n = some(P.n_c)
        if n[0] * fx + n[1] * fy + n[2] * fz > 0.0:  # the branch would pull: released
            return 0, 0.0, 0.0, 0.0
    return 0, fx, fy, fz


@jitable
def branch_add(p, s, t, p_ee, v_ee, F):
    """:meth:`Branch.add_to`: ``F += F_ee`` (:func:`branch_force`) on ``[t_contact, cut_time)``.
    Returns the fault code (0: none)."""
    if t < p[_T_CONTACT] or t >= p[_CUT_TIME]:
        return 0
    code, fx, fy, fz = branch_force(p, s, t, p_ee, v_ee)
    if code != 0:
        return code
    F[0] = F[0] + fx
    F[1] = F[1] + fy
    F[2] = F[2] + fz
    return 0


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
    if kind == BRANCH:
        return branch_add(p, s, t, p_ee, v_ee, F)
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
