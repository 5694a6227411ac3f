"""The sampled-data simulation loop: where plant, actuators, controller, reference and
disturbances meet (one place, as in RotorPy's ``simulate``).

Fixed plant step ``dt`` (RK4 on the manifold by default); the controller runs every
``1 / ctrl_rate`` s and its command is held in between (zero-order hold); disturbances are
evaluated at each plant step and held over it; a sample is logged every ``1 / log_rate`` s.
The run ends with a status (:mod:`aeroarm.simulation.result`) and a message.
"""

from __future__ import annotations

import functools
import gc
import math
from dataclasses import dataclass

import numpy as np

from ..controllers.actuators import Actuators
from ..controllers.base import Measurement
from ..disturbances.base import DisturbanceContext, DisturbanceWrench
from .._jit import jitable, kernel
from ..layout import Layout
from ..geometry import euler_zyx_of, quat_of
from ..plants.base import PlantInput, PlantState
from .result import (COMPLETED, CONTROLLER_ERROR, CONTROLLER_NUMERICAL_ERRORS, DIVERGED, GROUND_STRIKE, INTERRUPTED,
                     JOINT_LIMIT, STATE_BOUND, TILT_LIMIT, SimResult, controller_error_message)


@dataclass(frozen=True)
class SimConfig:
    """Timing: plant step [s], duration [s], controller and log rates [Hz]."""

    dt: float = 0.001
    duration: float = 10.0
    ctrl_rate: float = 1000.0
    log_rate: float = 1000.0

    def every(self, rate: float) -> int:
        return int(round(1.0 / (rate * self.dt)))


@dataclass(frozen=True)
class Limits:
    """Thresholds that end a run (each one named; ``None`` disables the ground)."""

    tilt_max_deg: float = 80.0  # angle between b3 and e3 [deg]
    ground_z: float | None = None  # ground height [m]: the UAV CoM below it is a strike
    position_bound: float = 1.0e3  # |p| [m]
    velocity_bound: float = 1.0e2  # |v| [m/s]
    rate_bound: float = 1.0e2  # |w| [rad/s]
    joint_rate_bound: float = 1.0e3  # |qd_i| [rad/s or m/s]
    # The arm's own limits, per joint (empty: not checked); the largest double where there is none.
    # A joint past them: "log" (flagged in the log), "end" (status joint_limit) or "stop" (flagged, and a hard
    # stop pushes it back: :func:`joint_stop_into`, with the stiffness and damping below, per joint).
    joint_limits: str = "log"
    q_lower: tuple[float, ...] = ()  # position limits [rad or m]
    q_upper: tuple[float, ...] = ()
    qd_max: tuple[float, ...] = ()  # |qd_i| limit [rad/s or m/s]
    joint_units: tuple[tuple[str, float], ...] = ()  # per joint: the unit of its messages, factor from SI
    stop_stiffness: tuple[float, ...] = ()  # [N m/rad or N/m] of the hard stops ("stop")
    stop_damping: tuple[float, ...] = ()  # [N m s/rad or N s/m]


#: How far past a position limit [rad or m] or qd_max [rad/s or m/s] a joint may be before it counts as
#: past it: rounding only (a joint resting on its limit is within it).
JOINT_LIMIT_TOL = 1e-9
JOINT_RATE_TOL = 1e-9


def _joint_limit_message(i: int, q: float, qd: float, limits: Limits) -> str:
    unit, k = limits.joint_units[i] if limits.joint_units else ("rad or m", 1.0)
    if q > limits.q_upper[i] + JOINT_LIMIT_TOL:
        return f"joint {i + 1} at {q * k:.6g} {unit}, past its upper limit {limits.q_upper[i] * k:.6g} {unit}"
    if q < limits.q_lower[i] - JOINT_LIMIT_TOL:
        return f"joint {i + 1} at {q * k:.6g} {unit}, past its lower limit {limits.q_lower[i] * k:.6g} {unit}"
    return (f"joint {i + 1} rate {qd * k:.6g} {unit}/s, past its qd_max {limits.qd_max[i] * k:.6g} {unit}/s")


#: The codes of :func:`state_code`, in its order of checks, and the status each one ends a run with.
STATE_OK, STATE_NAN, STATE_TILT, STATE_GROUND, STATE_P, STATE_V, STATE_W, STATE_QD, STATE_JOINT = range(9)
STATE_STATUS = (None, DIVERGED, TILT_LIMIT, GROUND_STRIKE, STATE_BOUND, STATE_BOUND, STATE_BOUND, STATE_BOUND,
                JOINT_LIMIT)
#: The packed thresholds of :func:`state_code` (:meth:`Limits` as floats: :func:`limits_packed`).
LIMITS = Layout(name="limits", cos_tilt=(), has_ground="bool", ground_z=(), position_bound=(), velocity_bound=(),
                rate_bound=(), joint_rate_bound=(), end_at_joint_limit="bool")


def limits_packed(limits: Limits) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``limits`` as :func:`state_code` reads it: the :data:`LIMITS` record, then the per-joint lower,
    upper and rate limits (empty when the arm's limits are not checked)."""
    rec = LIMITS.pack((math.cos(math.radians(limits.tilt_max_deg)), limits.ground_z is not None,
                       0.0 if limits.ground_z is None else limits.ground_z, limits.position_bound,
                       limits.velocity_bound, limits.rate_bound, limits.joint_rate_bound, limits.joint_limits == "end"))
    return (rec, np.array(limits.q_lower, dtype=float), np.array(limits.q_upper, dtype=float),
            np.array(limits.qd_max, dtype=float))


def stops_packed(limits: Limits) -> np.ndarray:
    """The hard stops of :func:`joint_stop_into` as one array, stiffnesses then dampings (empty: no stops)."""
    if limits.joint_limits != "stop" or not limits.q_upper:
        return np.zeros(0)
    return np.array(limits.stop_stiffness + limits.stop_damping, dtype=float)


@jitable
def joint_stop_into(q, qd, q_lo, q_hi, stops, tau):
    """``tau`` += the torques of the arm's hard stops (docs/models.md, "Joint stops"): a joint past a limit
    meets a one-sided spring and damper, ``k_i (q_lo - q) - c_i qd`` below its lower limit and
    ``-k_i (q - q_hi) - c_i qd`` above its upper one, clipped so that the stop only pushes the joint back
    (it never pulls it further in, nor holds it on the way out); zero within the limits. ``stops``:
    :func:`stops_packed` (``k`` then ``c``, per joint); empty, nothing is added."""
    n = stops.shape[0] // 2
    for i in range(n):
        if q[i] > q_hi[i]:
            tau[i] += min(0.0, -stops[i] * (q[i] - q_hi[i]) - stops[n + i] * qd[i])
        elif q[i] < q_lo[i]:
            tau[i] += max(0.0, stops[i] * (q_lo[i] - q[i]) - stops[n + i] * qd[i])


@jitable
def state_code(p, v, w, q, qd, c33, lim, q_lo, q_hi, qd_max, joint_flags):
    """Which check of the run's state fails first (:data:`STATE_OK` if none): a non-finite state, the
    tilt (``c33 = R[2, 2]``), the ground, ``|p|``, ``|v|``, ``|w|``, the joint rates, the arm's limits
    (this one only ends the run when ``lim`` says so). ``p, v, w`` (3), ``q, qd`` (n): floats (arrays or
    lists); ``lim`` the :data:`LIMITS` record; a joint past its limit sets ``joint_flags[i] = 1.0``."""
    n = len(q)
    tot = p[0] + p[1] + p[2] + v[0] + v[1] + v[2] + w[0] + w[1] + w[2] + c33
    for i in range(n):
        tot += q[i] + qd[i]
    if not math.isfinite(tot):
        return STATE_NAN
    if c33 < lim[_L_COS]:
        return STATE_TILT
    if lim[_L_HAS_GROUND] != 0.0 and p[2] < lim[_L_GROUND]:
        return STATE_GROUND
    if p[0] * p[0] + p[1] * p[1] + p[2] * p[2] > lim[_L_P] * lim[_L_P]:
        return STATE_P
    if v[0] * v[0] + v[1] * v[1] + v[2] * v[2] > lim[_L_V] * lim[_L_V]:
        return STATE_V
    if w[0] * w[0] + w[1] * w[1] + w[2] * w[2] > lim[_L_W] * lim[_L_W]:
        return STATE_W
    for i in range(n):
        if abs(qd[i]) > lim[_L_QD]:
            return STATE_QD
    past = False
    for i in range(len(q_hi)):
        if q[i] > q_hi[i] + JOINT_LIMIT_TOL or q[i] < q_lo[i] - JOINT_LIMIT_TOL or abs(qd[i]) > qd_max[i] + JOINT_RATE_TOL:
            joint_flags[i] = 1.0
            past = True
    if past and lim[_L_END] != 0.0:
        return STATE_JOINT
    return STATE_OK


_L_COS, _L_HAS_GROUND, _L_GROUND, _L_P, _L_V, _L_W, _L_QD, _L_END = (
    LIMITS.offset(k) for k in ("cos_tilt", "has_ground", "ground_z", "position_bound", "velocity_bound", "rate_bound",
                               "joint_rate_bound", "end_at_joint_limit"))


@functools.lru_cache(maxsize=32)
def _limits_floats(limits: Limits) -> tuple[list, ...]:
    """:func:`limits_packed` as lists of floats (what :func:`check_state` reads every step), once per limits."""
    return tuple(a.tolist() for a in limits_packed(limits))


def state_message(code: int, p, v, w, q, qd, c33: float, limits: Limits) -> str:
    """The message of a failed check :func:`state_code` returned ``code`` for (its status is
    ``STATE_STATUS[code]``)."""
    if code == STATE_NAN:
        return "state is not finite (NaN or inf)"
    if code == STATE_TILT:
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, c33))))
        return f"tilt {tilt:.1f} deg exceeds tilt_max_deg {limits.tilt_max_deg:g}"
    if code == STATE_GROUND:
        return f"UAV height {p[2]:.3f} m below ground_z {limits.ground_z:g} m"
    if code in (STATE_P, STATE_V, STATE_W):
        name, x, bound = {STATE_P: ("|p|", p, limits.position_bound), STATE_V: ("|v|", v, limits.velocity_bound),
                          STATE_W: ("|w|", w, limits.rate_bound)}[code]
        return f"{name} = {math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]):.3g} exceeds its bound {bound:g}"
    if code == STATE_QD:
        return f"max |qd| = {max(map(abs, qd)):.3g} exceeds joint_rate_bound {limits.joint_rate_bound:g}"
    lo, hi, vmax = limits.q_lower, limits.q_upper, limits.qd_max
    first = next(i for i in range(len(q)) if q[i] > hi[i] + JOINT_LIMIT_TOL or q[i] < lo[i] - JOINT_LIMIT_TOL
                 or abs(qd[i]) > vmax[i] + JOINT_RATE_TOL)
    return _joint_limit_message(first, q[first], qd[first], limits)


def check_state(s: PlantState, limits: Limits, joint_flags: list | None = None) -> tuple[str, str] | None:
    """The status and message if ``s`` ends the run, else ``None`` (:func:`state_code` on the state's
    floats, then :func:`state_message`).

    A joint past its position limit or ``qd_max`` sets ``joint_flags[i] = 1.0`` (when given) and, with
    ``limits.joint_limits == "end"``, ends the run with status ``joint_limit``.
    """
    packed = _limits_floats(limits)
    p, v, w, q, qd = s.p_W.tolist(), s.v_W.tolist(), s.w_B.tolist(), s.q.tolist(), s.qd.tolist()
    c = float(s.R_WB[2, 2])
    flags = joint_flags if joint_flags is not None else [0.0] * len(q)
    code = state_code(p, v, w, q, qd, c, *packed, flags)
    if code == STATE_OK:
        return None
    return STATE_STATUS[code], state_message(code, p, v, w, q, qd, c, limits)


#: First log column of the attitude as a quaternion (x, y, z, w), then roll, pitch, yaw (after t, ref_psi,
#: saturated, p, v); filled after the loop from the logged rotation matrices.
_QUAT_COL = 9
_HOLD7 = np.zeros(7)  # the attitude columns' place in a row until then


@kernel("mwf")
def _ATTITUDE_ROWS(R_rows, data, col):
    """``data[k, col:col+4]`` = quaternion, ``data[k, col+4:col+7]`` = roll, pitch, yaw of the rotation
    ``R_rows[k]`` (row-major), for every row: :func:`~aeroarm.geometry.quat_of` and
    :func:`~aeroarm.geometry.euler_zyx_of`, as the rows were logged."""
    c = int(col)
    for k in range(R_rows.shape[0]):
        r = R_rows[k]
        R = ((r[0], r[1], r[2]), (r[3], r[4], r[5]), (r[6], r[7], r[8]))
        qx, qy, qz, qw = quat_of(R)
        phi, theta, psi = euler_zyx_of(R)
        data[k, c] = qx
        data[k, c + 1] = qy
        data[k, c + 2] = qz
        data[k, c + 3] = qw
        data[k, c + 4] = phi
        data[k, c + 5] = theta
        data[k, c + 6] = psi


def _vec(prefix: str, n: int, labels: str | None = None) -> list[str]:
    if labels:
        return [f"{prefix}_{c}" for c in labels]
    return [f"{prefix}_{i + 1}" for i in range(n)]


#: The groups of log columns (README, "Log columns"): what each column is, for the readers.
LOG_GROUPS = ("time", "state", "reference", "command", "applied", "disturbance", "limits", "controller")


def log_columns(n: int, m: int, controller: list[tuple[str, int]]) -> tuple[list[str], dict[str, list[str]]]:
    """The log's column names in their order, and the columns of each group of :data:`LOG_GROUPS`,
    for ``n`` joints, ``m`` rotors and the controller's logged values ``(key, size)``. The loop
    writes the columns in this order; the run carries the groups (``SimResult.meta["log_groups"]``),
    so that a reader asks which columns are the controller's instead of matching names."""
    parts = [("time", ["t"]), ("reference", ["ref_psi"]), ("applied", ["saturated"]),
             ("state", _vec("p", 3, "xyz") + _vec("v", 3, "xyz") + _vec("quat", 4, "xyzw") + ["roll", "pitch", "yaw"]
              + _vec("w", 3, "xyz") + _vec("q", n) + _vec("qd", n) + _vec("ee", 3, "xyz") + _vec("ee_v", 3, "xyz")),
             ("reference", _vec("ref_p", 3, "xyz") + _vec("ref_v", 3, "xyz") + _vec("ref_a", 3, "xyz")
              + ["ref_roll", "ref_pitch", "ref_yaw"] + _vec("ref_q", n) + _vec("ref_qd", n)),
             ("command", _vec("cmd_f", 3, "xyz") + _vec("cmd_M", 3, "xyz") + _vec("cmd_tau", n)),
             ("applied", _vec("app_f", 3, "xyz") + _vec("app_M", 3, "xyz") + _vec("app_tau", n) + _vec("T", m)
              + _vec("unalloc", 6)),
             ("disturbance", _vec("dist_p", 3, "xyz") + _vec("dist_o", 3, "xyz") + _vec("dist_m", n)
              + _vec("dist_ee_F", 3, "xyz") + _vec("dist_ee_tau", 3, "xyz")),
             ("limits", _vec("joint_limit", n)),
             ("controller", [c for key, size in controller
                             for c in ([key] if size == 1 else [f"{key}_{i + 1}" for i in range(size)])])]
    names: list[str] = []
    groups: dict[str, list[str]] = {g: [] for g in LOG_GROUPS}
    for group, cols in parts:
        names += cols
        groups[group] += cols
    return names, groups


def simulate(plant, controller, reference, *, actuators: Actuators, initial: PlantState,
             sim: SimConfig = SimConfig(), limits: Limits = Limits(), disturbances=(),
             rng: np.random.Generator | None = None, meta: dict | None = None,
             on_rows=None, rows_every: int = 256) -> SimResult:
    """Run one scenario and return its :class:`SimResult`.

    ``reference(t)`` gives a :class:`~aeroarm.references.base.Reference`; ``controller.update``
    gives a :class:`~aeroarm.controllers.base.Command`; each disturbance adds to a
    :class:`~aeroarm.disturbances.base.DisturbanceWrench`.

    ``on_rows(names, rows)``, if given, is called after every ``rows_every`` logged rows with the
    column names and the rows logged so far (attitude columns filled; a view into the log: read it,
    do not keep it). It is how a caller streams the log to disk while the run goes.

    A :class:`KeyboardInterrupt` (Ctrl-C, or a signal handler that raises one) ends the run with
    status ``interrupted`` and its message; the rows logged until then are kept.
    """
    rng = np.random.default_rng(0) if rng is None else rng
    n = plant.n_joints
    dt = sim.dt
    n_steps = int(round(sim.duration / dt))
    ctrl_every = sim.every(sim.ctrl_rate)
    log_every = sim.every(sim.log_rate)
    plant.reset(initial)
    controller.reset()
    for d in disturbances:
        d.reset(rng)
    needs_ee = any(getattr(d, "needs_ee", False) for d in disturbances)
    has_arm = n > 0

    app = None
    applied_f = np.zeros(3)
    applied_M = np.zeros(3)
    applied_tau = np.zeros(n)
    axis_sat = np.zeros(6, dtype=bool)
    joint_sat = np.zeros(n, dtype=bool)
    cmd = None
    ref = None
    names: list[str] | None = None
    log_groups: dict[str, list[str]] = {}
    status, message = COMPLETED, f"completed {sim.duration:g} s"
    t = 0.0

    ee_of = [None, None]  # [state, (p_ee, v_ee)]: the end effector of the current step's state, once
    ee_point = getattr(plant, "ee_point", None) or (lambda: plant.ee()[::2])

    def ee_at(s):
        if not has_arm:
            return s.p_W, s.v_W
        if ee_of[0] is not s:
            ee_of[0], ee_of[1] = s, ee_point()
        return ee_of[1]

    def ctx_at(t, s):
        p_ee, v_ee = ee_at(s) if needs_ee else (s.p_W, s.v_W)
        return DisturbanceContext(t, s.p_W, s.R_WB, s.v_W, s.w_B, s.q, s.qd, p_ee, v_ee)

    log_parts = getattr(controller, "log_parts", None)  # optional: the log values without their keys
    buf: list = [None, 0, None]  # [the log (rows x columns, allocated at the first row), rows written, R_WB rows]
    n_rows = n_steps // log_every + 2

    def log_row(t, s, dw):
        nonlocal names, log_groups
        p_ee, v_ee = ee_at(s)
        parts = [(t, ref.psi, float(app.saturated)), s.p_W, s.v_W, _HOLD7, s.w_B,
                 s.q, s.qd, p_ee, v_ee, ref.p, ref.v, ref.a, ref.rpy, ref.q, ref.qd,
                 cmd.f_B, cmd.M_B, cmd.tau, app.f_B, app.M_B, app.tau, app.thrusts, app.unallocated,
                 dw.force_W, dw.moment_B, dw.joint, dw.F_ee_W, dw.tau_ee_W, joint_flags]
        vec = log_parts() if (log_parts is not None and names is not None) else None
        if vec is not None:  # the same values, one array per loop (no dictionaries)
            parts += vec
        else:
            est = controller.log_values()
            parts += [v if (type(v) is np.ndarray and v.ndim == 1) else np.atleast_1d(np.asarray(v, dtype=float))
                      for v in est.values()]
        if names is None:
            names, log_groups = log_columns(n, app.thrusts.size,
                                            [(key, np.atleast_1d(v).size) for key, v in est.items()])
            buf[0] = np.empty((n_rows, len(names)))
            buf[2] = np.empty((n_rows, 9))
        # One copy into the preallocated row (a part of another size than at the first row is an error).
        np.concatenate(parts, out=buf[0][buf[1]])
        buf[2][buf[1]] = s.R_WB.reshape(9)
        buf[1] += 1
        for i in range(n):
            if joint_flags[i]:
                ever_flagged[i] += 1
                joint_flags[i] = 0.0
        if on_rows is not None and buf[1] % rows_every == 0:
            rows_so_far()

    filled = [0]  # rows whose attitude columns are filled

    def rows_so_far():
        k0, k1 = filled[0], buf[1]
        _ATTITUDE_ROWS.get()(buf[2][k0:k1], buf[0][k0:k1], float(_QUAT_COL))
        filled[0] = k1
        on_rows(names, buf[0][:k1])

    dw = DisturbanceWrench(n)
    stops = stops_packed(limits)
    stop_lo, stop_hi = np.array(limits.q_lower, dtype=float), np.array(limits.q_upper, dtype=float)
    joint_flags = [0.0] * n  # joint_limit_i: 1 if joint i was past a limit at a step since the last row
    ever_flagged = [0] * n  # rows with each flag set (for the message)
    k = 0
    # The objects alive before the loop (modules, models, configs: hundreds of thousands once NumPy,
    # SciPy, Pinocchio and pydantic are imported) are moved out of the collector's sight for the loop;
    # otherwise each full collection walks all of them again (3-14 % of a 30 s run, measured). The loop's
    # own garbage is collected as usual.
    gc.freeze()
    try:
        while True:
            t = k * dt
            s = plant.state()
            bad = check_state(s, limits, joint_flags)
            if k % ctrl_every == 0 or bad is not None:
                meas = Measurement(t, s.p_W, s.R_WB, s.v_W, s.w_B, s.q, s.qd, applied_f, applied_M, applied_tau,
                                   axis_sat, joint_sat)
                if bad is None:
                    ref = reference(t)
                    try:
                        cmd = controller.update(t, meas, ref)
                    except CONTROLLER_NUMERICAL_ERRORS as exc:  # ends the run with a status; the log so far kept
                        status = CONTROLLER_ERROR
                        message = f"t = {t:.3f} s: {controller_error_message(controller, exc)}"
                        break
                    app = actuators.apply(cmd)
                    applied_f, applied_M, applied_tau = app.f_B, app.M_B, app.tau
                    axis_sat, joint_sat = app.axis_saturated, app.joint_saturated
            if bad is not None:
                status, message = bad
                message = f"t = {t:.3f} s: {message}"
                if cmd is not None:
                    log_row(t, s, dw)
                break
            if disturbances:
                dw = DisturbanceWrench(n)
                ctx = ctx_at(t, s)
                for d in disturbances:
                    d.add_to(t, ctx, dw)
            if k % log_every == 0 or k == n_steps:
                log_row(t, s, dw)
            if k == n_steps:
                break
            tau_in = app.tau
            if stops.size:  # the hard stops' torques at this step's state, held over the step
                tau_in = app.tau.copy()
                joint_stop_into(s.q, s.qd, stop_lo, stop_hi, stops, tau_in)
            if disturbances:
                u = PlantInput(app.f_B, app.M_B, tau_in, dw.force_W, dw.moment_B, dw.joint if n else None,
                               dw.F_ee_W, dw.tau_ee_W)
            elif k % ctrl_every == 0 or stops.size:
                u = PlantInput(app.f_B, app.M_B, tau_in)
            plant.step(dt, u)
            k += 1
    except KeyboardInterrupt as exc:
        status, message = INTERRUPTED, f"t = {t:.3f} s: {str(exc) or 'interrupted (SIGINT)'}"
    finally:
        gc.unfreeze()
    if buf[0] is not None:
        data = buf[0][:buf[1]]
        _ATTITUDE_ROWS.get()(buf[2][:buf[1]], data, float(_QUAT_COL))
    else:
        data = np.zeros((0, 1))
    if any(ever_flagged) and status != JOINT_LIMIT:
        message += "; joints past their limits (logged as joint_limit_i): " + ", ".join(
            f"joint {i + 1} in {c} samples" for i, c in enumerate(ever_flagged) if c)
    cols = {name: data[:, i].copy() for i, name in enumerate(names or ["t"])}
    meta = dict(meta or {})
    if names is not None:
        meta["log_groups"] = log_groups
    return SimResult(cols, status, message, t, meta)
