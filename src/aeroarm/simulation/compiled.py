"""The compiled engine's closed loop: every step between two logged samples in one kernel.

:func:`simulate_compiled` runs what :func:`~aeroarm.simulation.loop.simulate` runs (the same plant,
actuators, controller, reference and disturbances, the same schedule and checks, the same log
columns) with no Python between two chunks of logged rows. The loop's components are the ones the
Python engine runs, written once as jitable functions on packed arrays:

- the plant: :func:`~aeroarm.plants.integrators.rk4_flat` / ``euler_flat`` on the flat model
  (:mod:`aeroarm.dynamics`), the generalized force of the coupled or decoupled plant
  (:func:`generalized_force_into`);
- the actuators: :func:`~aeroarm.controllers.actuators.actuate_into`;
- the controllers: the laws of :mod:`~aeroarm.controllers.laws_ndob` (NDOBC, geometric, NDOB arm,
  computed torque, PD + gravity), :mod:`~aeroarm.controllers.laws_asmc` (ASMC, arm ASMC) and
  :mod:`~aeroarm.controllers.laws_ee` (the end-effector-first arm), the arm's ``H, C, G`` from CRBA, the
  Coriolis matrix and RNEA on the flat nominal arm;
- the reference: :func:`~aeroarm.references.library.reference_into`;
- the disturbances: :func:`~aeroarm.disturbances.packed.add_packed`;
- the state checks: :func:`~aeroarm.simulation.loop.state_code`.

The run's state is explicit (:class:`RunState`: the plant's ``q, v``, each controller's packed
state, the held command and applied wrench, the disturbances' state, the step counter), so the
kernel runs in chunks of logged rows and returns: Python streams the rows (``on_rows``), notices a
Ctrl-C between chunks, and solves the rare allocation whose active set does not settle (SciPy's
BVLS) before the kernel goes on. A component the kernel does not have is refused by
:func:`pack_run` with a :class:`~aeroarm.errors.ConfigError` naming it and ``sim.engine: python``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._jit import borrow, get3, jitable, kernel
from ..controllers import laws_asmc, laws_ee, laws_ndob, open_loop, pid
from ..controllers.actuators import actuate_into, lateral_unallocated
from ..dynamics.algorithms import aba_work, frame_kinematics_into, frame_work, joint_space_terms_into, joint_space_work
from ..dynamics.flat import FRAME_FLOAT, JOINT_FLOAT, JOINT_INT, flatten
from ..disturbances.packed import add_packed as _add_disturbances
from ..disturbances.packed import packed_error
from ..errors import ConfigError
from ..geometry import euler_zyx_of, quat_of, rot_of_quat
from ..layout import Layout
from ..plants.integrators import euler_flat, rk4_flat
from .loop import (STATE_OK, STATE_STATUS, Limits, SimConfig, joint_stop_into, limits_packed, log_columns,
                   state_code, state_message, stops_packed)
from .result import (COMPLETED, CONTROLLER_ERROR, CONTROLLER_NUMERICAL_ERRORS, INTERRUPTED, JOINT_LIMIT, SimResult,
                     controller_error_message)

# -- what the kernel is told: the component kinds and the run's numbers --------------------------------------
PLANT_COUPLED, PLANT_DECOUPLED = 0, 1
UAV_NDOB_LAW, UAV_ASMC, UAV_PID, UAV_OPEN_LOOP = 0, 1, 2, 3
ARM_NONE, ARM_NDOB, ARM_ASMC, ARM_COMPUTED_TORQUE, ARM_PD_GRAVITY, ARM_OPEN_LOOP, ARM_EE_FIRST = 0, 1, 2, 3, 4, 5, 6


class LoopConfig(NamedTuple):
    n_steps: int
    ctrl_every: int
    log_every: int
    n: int  # joints
    plant: int  # PLANT_*
    rk4: bool  # else semi-implicit Euler
    ee_frame: int  # the end effector's frame: of the coupled model, or of the plant's arm (decoupled); -1: none
    reaction: bool  # decoupled: end-effector forces reach the UAV too
    arm_gravity_attitude: bool  # decoupled: the arm feels R^T g
    uav: int  # UAV_*
    arm: int  # ARM_*
    rotors: bool  # actuator model: rotors, else ideal wrench
    fully_actuated: bool
    f_max: float  # [N] ideal wrench: bound of the thrust
    dt: float  # [s] plant step
    g_x: float  # [m/s^2] the world's gravity (decoupled: turned into the arm base)
    g_y: float
    g_z: float
    arm_g: float  # [m/s^2] the controller's arm model's gravity magnitude (G)
    arm_attitude_gravity: bool  # the controller's G with the measured attitude, else a level base
    arm_freeze: bool  # arm ASMC: adaptation held on saturated joints
    ref_kind: int
    needs_ee: bool


LOOP = Layout(LoopConfig, name="loop_config", n_steps="int", ctrl_every="int", log_every="int", n="int", plant="int",
              rk4="bool", ee_frame="int", reaction="bool", arm_gravity_attitude="bool", uav="int", arm="int",
              rotors="bool", fully_actuated="bool", f_max=(), dt=(), g_x=(), g_y=(), g_z=(), arm_g=(),
              arm_attitude_gravity="bool", arm_freeze="bool", ref_kind="int", needs_ee="bool")
_read_loop = LOOP.reader()

#: What is held between control steps (and logged): the command, what the actuators applied, the flags.
HELD = Layout(name="held", cmd_f=3, cmd_M=3, cmd_tau="n", app_f=3, app_M=3, app_tau="n", unalloc=6, saturated=(),
              axis_sat=6, joint_sat="n", has_cmd=())
#: The run's counters (floats in the run state): the next step, rows written, the status code, and why a chunk
#: returned (0: rows or the end, 1: an allocation for Python).
COUNTERS = Layout(name="counters", k=(), rows=(), code=(), pause=(), done=(), dist_status=(), ee=3, in_control=())
_K, _ROWS, _CODE, _PAUSE, _DONE, _DIST, _EE, _IN_CONTROL = (
    COUNTERS.offset(k) for k in ("k", "rows", "code", "pause", "done", "dist_status", "ee", "in_control"))
PAUSE_NONE, PAUSE_ALLOCATION = 0, 1
#: The status code of a completed run (beside :data:`~aeroarm.simulation.loop.STATE_STATUS`'s).
CODE_RUNNING, CODE_COMPLETED = -1, -2
_PARENT = JOINT_INT.offset("parent")


#: Where each field of :data:`HELD` starts is ``hof[_H_<FIELD>]`` in the kernel (the fields' order, by name).
(_H_CMD_F, _H_CMD_M, _H_CMD_TAU, _H_APP_F, _H_APP_M, _H_APP_TAU, _H_UNALLOC, _H_SATURATED, _H_AXIS_SAT, _H_JOINT_SAT,
 _H_HAS_CMD) = (tuple(k for k, _ in HELD.fields).index(k) for k in (
    "cmd_f", "cmd_M", "cmd_tau", "app_f", "app_M", "app_tau", "unalloc", "saturated", "axis_sat", "joint_sat",
    "has_cmd"))


def held_offsets(n: int) -> np.ndarray:
    """Where each field of :data:`HELD` starts, for ``n`` joints (the kernel's ``hof``)."""
    return np.array([HELD.offset(k, n) for k, _ in HELD.fields], dtype=np.int64)


# -- the plant's generalized force (written once: the compiled engine's loop) --------------------------------
@jitable
def generalized_force_into(cfg, ji, jf, fj, ff, pji, pjf, pfj, pff, q, v, R, app_f, app_M, app_tau, dw, Q, J, Jp,
                           pv, pe, ve, fwork, pfwork, kin_fresh):
    """``Q`` = the generalized force of the coupled plant (spec Part 1 C.3: ``[f_B + R^T Delta_p;
    M + Delta_o; tau + Delta_m] + J_ee^T [F_ee; tau_ee]``) or of the decoupled one (C.3, F: the arm feels
    ``J_p^T R^T F_ee + J_w^T R^T tau_ee``, the UAV too with ``reaction``), for the applied wrench and the
    disturbance record ``dw`` (force_W, moment_B, joint, F_ee_W, tau_ee_W). ``J`` (6, nv), ``Jp`` (6, n),
    ``pv``, ``pe``, ``ve`` scratch; ``fwork``, ``pfwork``: :func:`frame_work` of the plant's and the arm's
    models. ``kin_fresh``: :func:`ee_point_into` has just filled ``J`` (coupled) or ``pe`` and ``Jp``
    (decoupled) at this ``(q, v)``, so they are not computed again."""
    n = cfg.n
    ee = 6 + n
    F0, F1, F2 = dw[0], dw[1], dw[2]
    has_ee = False
    for k in range(6):
        if dw[ee + k] != 0.0 or dw[ee + k] != dw[ee + k]:  # (nonzero or NaN)
            has_ee = True
    M0, M1, M2 = app_M[0] + dw[3], app_M[1] + dw[4], app_M[2] + dw[5]
    for i in range(n):
        Q[6 + i] = app_tau[i] + dw[6 + i]
    if cfg.plant == PLANT_COUPLED:
        if has_ee:
            if not kin_fresh:
                frame_kinematics_into(ji, jf, fj, ff, q, v, cfg.ee_frame, pe, ve, J, fwork)
            for c in range(Q.shape[0]):
                s = 0.0
                for r in range(6):
                    s += J[r, c] * dw[ee + r]
                pv[c] = s
        for k in range(3):
            Q[k] = app_f[k] + (R[0, k] * F0 + R[1, k] * F1 + R[2, k] * F2)
        Q[3], Q[4], Q[5] = M0, M1, M2
        if has_ee:
            for c in range(Q.shape[0]):
                Q[c] += pv[c]
        return
    if has_ee and n > 0:  # the arm's own model (base = body frame) gives the end-effector Jacobian
        qa = q[7:]
        if not kin_fresh:
            frame_kinematics_into(pji, pjf, pfj, pff, qa, v[6:], cfg.ee_frame, pe, ve, Jp, pfwork)
        FB = (R[0, 0] * dw[ee] + R[1, 0] * dw[ee + 1] + R[2, 0] * dw[ee + 2],  # R^T [F_ee; tau_ee]
              R[0, 1] * dw[ee] + R[1, 1] * dw[ee + 1] + R[2, 1] * dw[ee + 2],
              R[0, 2] * dw[ee] + R[1, 2] * dw[ee + 1] + R[2, 2] * dw[ee + 2],
              R[0, 0] * dw[ee + 3] + R[1, 0] * dw[ee + 4] + R[2, 0] * dw[ee + 5],
              R[0, 1] * dw[ee + 3] + R[1, 1] * dw[ee + 4] + R[2, 1] * dw[ee + 5],
              R[0, 2] * dw[ee + 3] + R[1, 2] * dw[ee + 4] + R[2, 2] * dw[ee + 5])
        for i in range(n):
            s = 0.0
            for r in range(6):
                s += Jp[r, i] * FB[r]
            Q[6 + i] += s
        if cfg.reaction:
            F0, F1, F2 = F0 + dw[ee], F1 + dw[ee + 1], F2 + dw[ee + 2]
            M0 += pe[1] * FB[2] - pe[2] * FB[1] + FB[3]
            M1 += pe[2] * FB[0] - pe[0] * FB[2] + FB[4]
            M2 += pe[0] * FB[1] - pe[1] * FB[0] + FB[5]
    for k in range(3):
        Q[k] = app_f[k] + (R[0, k] * F0 + R[1, k] * F1 + R[2, k] * F2)
    Q[3], Q[4], Q[5] = M0, M1, M2


@jitable
def ee_point_into(cfg, ji, jf, fj, ff, pji, pjf, pfj, pff, q, v, R, J, Jp, p_ee, v_ee, pe, ve, fwork, pfwork):
    """The end effector's point and linear velocity, inertial (the UAV's CoM without an arm); ``fwork``,
    ``pfwork`` as in :func:`generalized_force_into`. True when it computed the end effector's kinematics
    (``J``, or ``pe`` and ``Jp``), which the generalized force then reuses."""
    n = cfg.n
    if n == 0 or cfg.ee_frame < 0:
        for k in range(3):
            p_ee[k] = q[k]
            v_ee[k] = R[k, 0] * v[0] + R[k, 1] * v[1] + R[k, 2] * v[2]
        return False
    if cfg.plant == PLANT_COUPLED:
        frame_kinematics_into(ji, jf, fj, ff, q, v, cfg.ee_frame, p_ee, v_ee, J, fwork)
        return True
    frame_kinematics_into(pji, pjf, pfj, pff, q[7:], v[6:], cfg.ee_frame, pe, ve, Jp, pfwork)  # in the body frame
    w0, w1, w2 = v[3], v[4], v[5]
    c0 = v[0] + (w1 * pe[2] - w2 * pe[1]) + ve[0]  # v_B + w x p_ee^B + J_p qd
    c1 = v[1] + (w2 * pe[0] - w0 * pe[2]) + ve[1]
    c2 = v[2] + (w0 * pe[1] - w1 * pe[0]) + ve[2]
    for k in range(3):
        p_ee[k] = q[k] + R[k, 0] * pe[0] + R[k, 1] * pe[1] + R[k, 2] * pe[2]
        v_ee[k] = R[k, 0] * c0 + R[k, 1] * c1 + R[k, 2] * c2
    return True


# -- the controllers, by kind ----------------------------------------------------------------------------
_read_ndob_params, _read_ndob_state = laws_ndob.UAV_PARAMS.reader(), laws_ndob.UAV_STATE.reader()
_write_ndob_state = laws_ndob.UAV_STATE.writer()
_write_ndob_out = laws_ndob.UAV_OUT.writer(laws_ndob.UAVOut._fields + ("rpy_d", "quat_d"))
_read_ndob_arm_out = laws_ndob.ARM_OUT.reader()
_read_asmc_params, _read_asmc_state = laws_asmc.UAV_PARAMS.reader(), laws_asmc.UAV_STATE.reader()
_write_asmc_state = laws_asmc.UAV_STATE.writer()
_write_asmc_cmd = laws_asmc.UAV_OUT.writer(("f_B", "M_B"))
_write_asmc_diag = laws_asmc.UAV_OUT.writer(laws_asmc.UAVDiag._fields)
_read_asmc_arm_params = laws_asmc.ARM_PARAMS.reader()

# The reference record's places (the 3-vectors and scalars come first: constant offsets).
from ..references.library import REF_OUT, reference_into  # noqa: E402

_RP, _RV, _RA, _RJ, _RS, _RPSI, _RPSID, _RPSIDD, _RRPY, _RRPYD, _RRPYDD, _RQ = (
    REF_OUT.offset(k) for k in ("p", "v", "a", "j", "s", "psi", "psi_d", "psi_dd", "rpy", "rpy_d", "rpy_dd", "q"))


@jitable
def uav_control(cfg, uP, uS, uO, p, v_W, R, w, af, aM, ref, t, axis_sat):
    """The UAV law of kind ``cfg.uav`` on its packed parameters ``uP`` and state ``uS`` (updated): its
    outputs into ``uO``, whose first six entries are ``f_B, M_B``; ``af``, ``aM``: the applied wrench."""
    rp, rv, ra = get3(ref, _RP), get3(ref, _RV), get3(ref, _RA)  # (3-tuples, as the laws compute on)
    if cfg.uav == UAV_NDOB_LAW:
        _, _, N, o = laws_ndob.uav_step_floats(_read_ndob_params(uP, 0), _read_ndob_state(uS, 0), (p, v_W, R, w),
                                               (af, aM), (rp, rv, ra, get3(ref, _RJ), get3(ref, _RS), ref[_RPSI],
                                                          ref[_RPSID], ref[_RPSIDD], get3(ref, _RRPY),
                                                          get3(ref, _RRPYD), get3(ref, _RRPYDD)))
        _write_ndob_state(uS, N, 0)
        _write_ndob_out(uO, (o.f_B, o.M_B, o.Dp_hat, o.Do_hat, o.A, o.R_d, o.w_d, o.w_d_dot, o.e_P, o.e_v, o.e_R,
                             o.e_w, euler_zyx_of(o.R_d), quat_of(o.R_d)), 0)
    elif cfg.uav == UAV_ASMC:
        any_sat = False
        for k in range(6):
            any_sat = any_sat or axis_sat[k]
        sat = axis_sat if any_sat else None
        if cfg.fully_actuated:  # the full attitude, or the heading alone
            rpy_ref = (ref[_RRPY], ref[_RRPY + 1], ref[_RRPY + 2])
        else:
            rpy_ref = (0.0, 0.0, ref[_RPSI])
        f_B, M_B, nxt, d = laws_asmc.uav_asmc_step_floats(_read_asmc_params(uP, 0), _read_asmc_state(uS, 0), p, v_W,
                                                          R, w, sat, rp, rv, ra, rpy_ref)
        _write_asmc_state(uS, nxt, 0)
        _write_asmc_cmd(uO, (f_B, M_B), 0)
        _write_asmc_diag(uO, d, 0)
    elif cfg.uav == UAV_PID:
        pid.pid_packed_step(uP, uS, t, p, v_W, R, w, af, aM, axis_sat, ref, uO)
    else:  # UAV_OPEN_LOOP: the script's wrench
        open_loop.open_loop_into(uP, cfg.n, t, uO)


@jitable
def arm_control(cfg, cP, cS, cO, clog, cji, cjf, grav, H, C, G, jwork, awork, olwork, q, qd, R, tau_app, ref,
                joint_sat, t, p_W, v_W, w_B, cfj, cff, bji, bjf, ewk):
    """The arm law of kind ``cfg.arm``: ``tau`` into ``cO[:n]``, the logged values into ``clog`` (``tau_app``:
    the applied torques). ``H, C, G``
    are the controller's nominal arm at ``(q, qd)`` (:func:`~aeroarm.dynamics.algorithms.joint_space_terms_into`,
    with the gravity of the measured attitude or of a level base); ``awork`` (n + 3, n): the law's scratch;
    ``olwork`` (6 + n): the open loop's command.
    ``ee_first`` also reads the measured UAV state ``p_W, v_W, w_B``, the frames ``cfj, cff`` of the
    controller's arm, its moving-base model ``bji, bjf`` and works in ``ewk``
    (:func:`~aeroarm.controllers.laws_ee.ee_work`)."""
    n = cfg.n
    if cfg.arm == ARM_OPEN_LOOP:  # the script's torques
        open_loop.open_loop_into(cP, n, t, olwork)
        for i in range(n):
            cO[i] = olwork[6 + i]
        return
    qr, qdr, qddr = ref[_RQ:_RQ + n], ref[_RQ + n:_RQ + 2 * n], ref[_RQ + 2 * n:_RQ + 3 * n]
    g = cfg.arm_g
    if cfg.arm_attitude_gravity:  # R^T (0, 0, -g): the world's gravity in the arm base
        grav[0], grav[1], grav[2] = -g * R[2, 0], -g * R[2, 1], -g * R[2, 2]
    else:
        grav[0], grav[1], grav[2] = 0.0, 0.0, -g
    joint_space_terms_into(cji, cjf, q, qd, grav, H, C, G, jwork)
    if cfg.arm == ARM_NDOB:
        laws_ndob.ndob_arm_packed(cP, cS, cO, H, C, G, q, qd, qr, qdr, qddr, tau_app, awork)
        o = _read_ndob_arm_out(cO, n)
        for i in range(n):  # Delta_m_hat, e_q, s
            clog[i] = o.Dm_hat[i]
            clog[n + i] = o.e_q[i]
            clog[2 * n + i] = o.s[i]
    elif cfg.arm == ARM_ASMC:
        P = _read_asmc_arm_params(cP, n)
        any_sat = False
        for i in range(n):
            any_sat = any_sat or joint_sat[i]
        fr = joint_sat if (cfg.arm_freeze and any_sat) else None
        dhat = clog[0:n]  # the Delta_m_hat used (logged), then S_q; the state becomes the next Delta_m_hat
        for i in range(n):
            dhat[i] = cS[i]
        laws_asmc.arm_asmc_into(H, C, G, P.lam, P.k_v, P.k_p, P.gamma, P.k_s, P.eps, P.bound, P.dt, q, qd, qr, qdr,
                                qddr, dhat, fr, P.adapt_sign, cO[0:n], clog[n:2 * n], awork[0], cS[0:n])
    elif cfg.arm == ARM_EE_FIRST:
        laws_ee.ee_first_packed(cP, cS, cO, clog, cji, cjf, cfj, cff, bji, bjf, ewk, H, C, G, grav, p_W, R, v_W, w_B,
                                q, qd, ref[_RP:_RP + 3], ref[_RV:_RV + 3], ref[_RA:_RA + 3], ref[_RPSI], ref[_RPSID],
                                ref[_RPSIDD], qr, qdr, qddr, tau_app)
    else:
        K_p, K_v = cP[0:n], cP[n:2 * n]
        if cfg.arm == ARM_COMPUTED_TORQUE:
            tau, e, _ = laws_ndob.computed_torque_law(K_p, K_v, H, C, G, q, qd, qr, qdr, qddr)
        else:
            tau, e, _ = laws_ndob.pd_gravity_law(K_p, K_v, G, q, qd, qr, qdr)
        for i in range(n):
            cO[i] = tau[i]
            clog[i] = e[i]


# -- the loop ----------------------------------------------------------------------------------------------
@jitable
def _log_row(cfg, row, t, q, v, R, p_ee, v_ee, ref, held, hof, thr, dw, jflags, ulog, clog):
    """One row of the log, in the order of :func:`~aeroarm.simulation.loop.log_columns`."""
    n = cfg.n
    c = 0
    row[0], row[1], row[2] = t, ref[_RPSI], held[hof[_H_SATURATED]]
    c = 3
    for k in range(3):
        row[c + k] = q[k]
        row[c + 3 + k] = R[k, 0] * v[0] + R[k, 1] * v[1] + R[k, 2] * v[2]
    c += 6
    Rt = ((R[0, 0], R[0, 1], R[0, 2]), (R[1, 0], R[1, 1], R[1, 2]), (R[2, 0], R[2, 1], R[2, 2]))
    qx, qy, qz, qw = quat_of(Rt)
    phi, theta, psi = euler_zyx_of(Rt)
    row[c], row[c + 1], row[c + 2], row[c + 3], row[c + 4], row[c + 5], row[c + 6] = qx, qy, qz, qw, phi, theta, psi
    c += 7
    for k in range(3):
        row[c + k] = v[3 + k]
    c += 3
    for i in range(n):
        row[c + i] = q[7 + i]
        row[c + n + i] = v[6 + i]
    c += 2 * n
    for k in range(3):
        row[c + k] = p_ee[k]
        row[c + 3 + k] = v_ee[k]
    c += 6
    for k in range(9):  # ref p, v, a
        row[c + k] = ref[_RP + k]
    c += 9
    for k in range(3):
        row[c + k] = ref[_RRPY + k]
    c += 3
    for i in range(2 * n):  # ref q, qd
        row[c + i] = ref[_RQ + i]
    c += 2 * n
    for k in range(6):  # cmd f, M
        row[c + k] = held[hof[_H_CMD_F] + k]
    c += 6
    for i in range(n):
        row[c + i] = held[hof[_H_CMD_TAU] + i]
    c += n
    for k in range(6):  # app f, M
        row[c + k] = held[hof[_H_APP_F] + k] if k < 3 else held[hof[_H_APP_M] + k - 3]
    c += 6
    for i in range(n):
        row[c + i] = held[hof[_H_APP_TAU] + i]
    c += n
    for i in range(thr.shape[0]):
        row[c + i] = thr[i]
    c += thr.shape[0]
    for k in range(6):
        row[c + k] = held[hof[_H_UNALLOC] + k]
    c += 6
    for i in range(dw.shape[0]):
        row[c + i] = dw[i]
    c += dw.shape[0]
    for i in range(n):
        row[c + i] = jflags[i]
    c += n
    for i in range(ulog.shape[0]):
        row[c + i] = ulog[i]
    c += ulog.shape[0]
    for i in range(clog.shape[0]):
        row[c + i] = clog[i]


@jitable
def _count_flags(jflags, ever):
    """After a logged row: the joints flagged since the last row counted (for the message), the flags cleared."""
    for i in range(jflags.shape[0]):
        if jflags[i] != 0.0:
            ever[i] += 1.0
            jflags[i] = 0.0


@jitable
def chunk_scratch(cfg, nj, nq, nv, pnj, cnj, bnj):
    """The arrays a chunk of :func:`run_chunk` works in (made once per chunk, by its caller), for a plant of
    ``nj`` flat joints, ``nq``, ``nv`` coordinates, the arm's own model of ``pnj``, the controller's arm of
    ``cnj`` and ``ee_first``'s moving-base model of ``bnj``."""
    n = cfg.n
    return (aba_work(nj), np.empty((10, nv)), np.empty(nq), np.empty(nq), np.empty(nv),  # ABA; RK4 rows, qs, q', v'
            np.empty(nv), np.empty((6, nv)), np.empty((6, max(n, 1))),  # Q, J, Jp
            (np.empty(nv), np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty((3, 3)), np.empty(3),
             np.empty(n), np.empty(3)),  # pv, pe, ve, p_ee, v_ee, R, v_W, tau_s, the arm law's gravity
            (np.empty((n, n)), np.empty((n, n)), np.empty(n)),  # the arm's H, C, G
            joint_space_work(cnj, n), np.empty((n + 3, n)), np.empty(6 + n),  # (in place), the arm law's, open loop
            frame_work(nj), frame_work(pnj),  # the end effector's kinematics
            laws_ee.ee_work(n if cfg.arm == ARM_EE_FIRST else 0, cnj, bnj),
            np.zeros(6, dtype=np.bool_), np.zeros(n, dtype=np.bool_))  # the axes' and joints' saturation


@jitable
def run_chunk(cfg, ji, jf, fj, ff, pji, pjf, pfj, pff, cji, cjf, gravity, q, v, uP, uS, uO, ulog_idx, cP, cS, cO,
              tau_max, B, Br, rows, K, k0, A, sqrtW, b_reg, T_min, T_max, lo, hi, res_floor, w_ref, rkind, rparams,
              dkinds, dpoff, dparams, dsoff, dstate, lim, q_lo, q_hi, qd_max, stops, hof, held, thr, ref, dw, jl, run, log,
              max_rows, ulog, clog, cfj, cff, bji, bjf, scratch):
    """Run the loop from step ``run[k]`` until ``max_rows`` more rows are logged, the run ends, or an
    allocation needs Python (``run[pause]``); every array is the run's state, updated in place. ``cfj, cff``:
    the frames of the controller's arm; ``bji, bjf``: ``ee_first``'s model of that arm on its moving base;
    ``scratch``: :func:`chunk_scratch`. The caller holds every array: the loop uses them borrowed
    (:func:`~aeroarm._jit.borrow`), so that no view of them costs a reference count."""
    (ji, jf, fj, ff, pji, pjf, pfj, pff, cji, cjf, gravity, q, v, uP, uS, uO, ulog_idx, cP, cS, cO) = borrow(
        (ji, jf, fj, ff, pji, pjf, pfj, pff, cji, cjf, gravity, q, v, uP, uS, uO, ulog_idx, cP, cS, cO))
    (tau_max, B, Br, rows, K, k0, A, sqrtW, b_reg, T_min, T_max, lo, hi, res_floor, w_ref, rparams) = borrow(
        (tau_max, B, Br, rows, K, k0, A, sqrtW, b_reg, T_min, T_max, lo, hi, res_floor, w_ref, rparams))
    (dkinds, dpoff, dparams, dsoff, dstate, lim, q_lo, q_hi, qd_max, stops, hof, held, thr, ref, dw, jl, run, log,
     ulog, clog, cfj, cff, bji, bjf) = borrow((dkinds, dpoff, dparams, dsoff, dstate, lim, q_lo, q_hi, qd_max, stops,
                                              hof, held, thr, ref, dw, jl, run, log, ulog, clog, cfj, cff, bji, bjf))
    (work, rows_s, qs, q_new, v_new, Q, J, Jp, small, HCG, jwork, awork, olwork, fwork, pfwork, ewk, axis_sat,
     joint_sat) = borrow(scratch)
    pv, pe, ve, p_ee, v_ee, R, v_W, tau_s, cgrav = small
    H, C, G = HCG
    n = cfg.n
    nv = v.shape[0]
    jflags = jl[0:n]
    ever = jl[n:2 * n]
    for kk in range(6):
        axis_sat[kk] = held[hof[_H_AXIS_SAT] + kk] != 0.0
    for i in range(n):
        joint_sat[i] = held[hof[_H_JOINT_SAT] + i] != 0.0
    # views made once (q, v and held are updated in place): no array is made per step
    p_W, w_B, q_arm, v_arm = q[0:3], v[3:6], q[7:], v[6:]
    cmd_f, cmd_M = held[hof[_H_CMD_F]:hof[_H_CMD_F] + 3], held[hof[_H_CMD_M]:hof[_H_CMD_M] + 3]
    cmd_tau = held[hof[_H_CMD_TAU]:hof[_H_CMD_TAU] + n]
    app_f, app_M = held[hof[_H_APP_F]:hof[_H_APP_F] + 3], held[hof[_H_APP_M]:hof[_H_APP_M] + 3]
    app_tau = held[hof[_H_APP_TAU]:hof[_H_APP_TAU] + n]
    unalloc = held[hof[_H_UNALLOC]:hof[_H_UNALLOC] + 6]
    k = int(run[_K])
    rows0 = int(run[_ROWS])
    dt = cfg.dt
    gwx, gwy, gwz = cfg.g_x, cfg.g_y, cfg.g_z
    resume_alloc = run[_PAUSE] == PAUSE_ALLOCATION
    run[_PAUSE] = PAUSE_NONE
    while True:
        t = k * dt
        Rt = rot_of_quat(q[3], q[4], q[5], q[6])
        for r in range(3):
            for c in range(3):
                R[r, c] = Rt[r][c]
        for r in range(3):
            v_W[r] = R[r, 0] * v[0] + R[r, 1] * v[1] + R[r, 2] * v[2]
        code = STATE_OK
        if not resume_alloc:
            code = state_code(p_W, v_W, w_B, q_arm, v_arm, R[2, 2], lim, q_lo, q_hi, qd_max, jflags)
        if (k % cfg.ctrl_every == 0 and not resume_alloc) and code == STATE_OK:
            run[_K] = k
            run[_IN_CONTROL] = 1.0  # (a numerical error raised in a law: Python ends the run with controller_error)
            reference_into(rkind, rparams, n, t, ref)
            uav_control(cfg, uP, uS, uO, p_W, v_W, R, w_B, app_f, app_M, ref, t, axis_sat)
            for kk in range(3):
                cmd_f[kk] = uO[kk]
                cmd_M[kk] = uO[3 + kk]
            for i in range(ulog_idx.shape[0]):
                ulog[i] = uO[ulog_idx[i]]
            if cfg.arm != ARM_NONE:
                arm_control(cfg, cP, cS, cO, clog, cji, cjf, cgrav, H, C, G, jwork, awork, olwork, q_arm, v_arm, R,
                            app_tau, ref, joint_sat, t, p_W, v_W, w_B, cfj, cff, bji, bjf, ewk)
                for i in range(n):
                    cmd_tau[i] = cO[i]
            run[_IN_CONTROL] = 0.0
            held[hof[_H_HAS_CMD]] = 1.0
            sat, settled = actuate_into(cfg.rotors, cfg.fully_actuated, cfg.f_max, tau_max, B, Br, rows, K, k0, A,
                                        sqrtW, b_reg, T_min, T_max, lo, hi, res_floor, w_ref, cmd_f, cmd_M, cmd_tau,
                                        app_f, app_M, app_tau, thr, unalloc, axis_sat, joint_sat)
            if not settled:  # Python solves this allocation (SciPy's BVLS), then the step goes on
                for i in range(n):
                    held[hof[_H_JOINT_SAT] + i] = 1.0 if joint_sat[i] else 0.0
                run[_K] = k
                run[_PAUSE] = PAUSE_ALLOCATION
                return
            held[hof[_H_SATURATED]] = 1.0 if sat else 0.0
            for kk in range(6):
                held[hof[_H_AXIS_SAT] + kk] = 1.0 if axis_sat[kk] else 0.0
            for i in range(n):
                held[hof[_H_JOINT_SAT] + i] = 1.0 if joint_sat[i] else 0.0
        if resume_alloc:
            for kk in range(6):
                axis_sat[kk] = held[hof[_H_AXIS_SAT] + kk] != 0.0
            resume_alloc = False
        if code != STATE_OK:
            if held[hof[_H_HAS_CMD]] != 0.0:
                ee_point_into(cfg, ji, jf, fj, ff, pji, pjf, pfj, pff, q, v, R, J, Jp, p_ee, v_ee, pe, ve, fwork,
                              pfwork)
                _log_row(cfg, log[int(run[_ROWS])], t, q, v, R, p_ee, v_ee, ref, held, hof, thr, dw, jflags, ulog,
                         clog)
                run[_ROWS] += 1
                _count_flags(jflags, ever)
            run[_CODE] = code
            run[_K] = k
            run[_DONE] = 1.0
            return
        have_ee = False  # (the end effector's point at this step's (q, v); kin_fresh: its kinematics too)
        kin_fresh = False
        if dkinds.shape[0] > 0:
            for i in range(dw.shape[0]):
                dw[i] = 0.0
            if cfg.needs_ee:
                kin_fresh = ee_point_into(cfg, ji, jf, fj, ff, pji, pjf, pfj, pff, q, v, R, J, Jp, p_ee, v_ee, pe, ve,
                                          fwork, pfwork)
                have_ee = True
                from_ee_p, from_ee_v = p_ee, v_ee
            else:
                from_ee_p, from_ee_v = p_W, v_W
            bad_d = _add_disturbances(dkinds, dpoff, dparams, dsoff, dstate, t, p_W, R, v_W, w_B, q_arm, v_arm,
                                      from_ee_p, from_ee_v, dw)
            if bad_d != 0:  # a disturbance that cannot be evaluated here: Python raises its error
                run[_DIST] = bad_d
                for kk in range(3):
                    run[_EE + kk] = from_ee_p[kk]
                run[_K] = k
                run[_DONE] = 1.0
                return
        if k % cfg.log_every == 0 or k == cfg.n_steps:
            if not have_ee:
                kin_fresh = ee_point_into(cfg, ji, jf, fj, ff, pji, pjf, pfj, pff, q, v, R, J, Jp, p_ee, v_ee, pe, ve,
                                          fwork, pfwork)
            _log_row(cfg, log[int(run[_ROWS])], t, q, v, R, p_ee, v_ee, ref, held, hof, thr, dw, jflags, ulog, clog)
            run[_ROWS] += 1
            _count_flags(jflags, ever)
        if k == cfg.n_steps:
            run[_CODE] = CODE_COMPLETED
            run[_K] = k
            run[_DONE] = 1.0
            return
        if cfg.plant == PLANT_DECOUPLED and cfg.arm_gravity_attitude and n > 0:
            # the arm's subtrees feel R^T g (R held over the step); the UAV's root row stays the world's
            gbx = R[0, 0] * gwx + R[1, 0] * gwy + R[2, 0] * gwz
            gby = R[0, 1] * gwx + R[1, 1] * gwy + R[2, 1] * gwz
            gbz = R[0, 2] * gwx + R[1, 2] * gwy + R[2, 2] * gwz
            for j in range(1, ji.shape[0]):
                if ji[j, _PARENT] < 0:
                    gravity[j, 0], gravity[j, 1], gravity[j, 2] = gbx, gby, gbz
        tau_in = app_tau
        if stops.shape[0] > 0:  # the hard stops' torques at this step's state, held over the step
            for i in range(n):
                tau_s[i] = app_tau[i]
            joint_stop_into(q_arm, v_arm, q_lo, q_hi, stops, tau_s)
            tau_in = tau_s
        generalized_force_into(cfg, ji, jf, fj, ff, pji, pjf, pfj, pff, q, v, R, app_f, app_M, tau_in, dw, Q, J, Jp,
                               pv, pe, ve, fwork, pfwork, kin_fresh)
        try:
            if cfg.rk4:
                rk4_flat(ji, jf, q, v, Q, gravity, dt, q_new, v_new, work, rows_s, qs)
            else:
                euler_flat(ji, jf, q, v, Q, gravity, dt, q_new, v_new, work, rows_s, qs)
        except Exception:  # a degenerate state (a division by zero): NaN, and the next check ends the run
            for i in range(q.shape[0]):
                q_new[i] = np.nan
            for i in range(nv):
                v_new[i] = np.nan
        for i in range(q.shape[0]):
            q[i] = q_new[i]
        for i in range(nv):
            v[i] = v_new[i]
        k += 1
        if int(run[_ROWS]) - rows0 >= max_rows and k % cfg.log_every == 0:
            run[_K] = k
            return


#: The argument kinds of :data:`RUN_CHUNK` (``aeroarm._jit`` letters), by group.
_RUN_KINDS = ("v" + "Imim" * 2 + "Im" + "w" + "bb"  # cfg; plant, plant arm, controller arm models; gravity; q, v
              + "vbbi" + "bbb" + "v"  # UAV law: params, state, outputs, log indices; arm law; tau_max
              + "mmimvmvvvvvvvv"  # the allocator's arrays
              + "fv" + "iivib" + "vvvvv"  # reference; disturbances; limits, hard stops
              + "ibbbbbbwfbb"  # hof, held, thrusts, ref, dw, joint flags, counters, log, max_rows, ulog, clog
              + "imIm")  # the controller arm's frames, ee_first's moving-base model


@kernel(_RUN_KINDS, nogil=True)
def RUN_CHUNK(cfg_a, ji, jf, fj, ff, pji, pjf, pfj, pff, cji, cjf, gravity, q, v, uP, uS, uO, ulog_idx, cP, cS, cO,
              tau_max, B, Br, rows, K, k0, A, sqrtW, b_reg, T_min, T_max, lo, hi, res_floor, w_ref, rkind, rparams,
              dkinds, dpoff, dparams, dsoff, dstate, lim, q_lo, q_hi, qd_max, stops, hof, held, thr, ref, dw, jl, run, log,
              max_rows, ulog, clog, cfj, cff, bji, bjf):
    """:func:`run_chunk` with the loop's configuration packed (:data:`LOOP`)."""
    cfg = _read_loop(cfg_a, 0)
    scratch = chunk_scratch(cfg, ji.shape[0], q.shape[0], v.shape[0], pji.shape[0], cji.shape[0], bji.shape[0])
    run_chunk(cfg, ji, jf, fj, ff, pji, pjf, pfj, pff, cji, cjf, gravity, q, v, uP, uS, uO, ulog_idx,
              cP, cS, cO, tau_max, B, Br, rows, K, k0, A, sqrtW, b_reg, T_min, T_max, lo, hi, res_floor, w_ref,
              int(rkind), rparams, dkinds, dpoff, dparams, dsoff, dstate, lim, q_lo, q_hi, qd_max, stops, hof, held, thr, ref,
              dw, jl, run, log, int(max_rows), ulog, clog, cfj, cff, bji, bjf, scratch)


# -- the Python side: pack the built components, run the chunks, make the result ---------------------------------
def _unsupported(what: str) -> ConfigError:
    return ConfigError("sim.engine", "compiled", f"{what} is not in the compiled engine's loop; sim.engine: python "
                                                 "runs it")


def _flat_arrays(model, what: str):
    fm = flatten(model, what=what)
    return fm, (fm.joint_int, fm.joint_float, fm.frame_joint, fm.frame_float)


def _empty_model():
    """The flat arrays of no model (a placeholder where the kernel reads none)."""
    return (np.zeros((0, JOINT_INT.size()), dtype=np.int64), np.zeros((0, JOINT_FLOAT.size())),
            np.zeros(0, dtype=np.int64), np.zeros((0, FRAME_FLOAT.size())))


class _OpenLoopHalf:
    """A half (UAV or arm) of a whole open-loop controller, as the kernel runs it."""

    name = "open_loop"

    def __init__(self, ol):
        self.ol = ol


def _uav_part(uav):
    """(kind, params, state, out size, log indices) of a UAV controller."""
    from ..controllers import asmc, ndobc
    if getattr(uav, "name", None) == "open_loop" and isinstance(getattr(uav, "ol", None), open_loop.OpenLoop):
        return UAV_OPEN_LOOP, uav.ol.packed(), np.zeros(0), open_loop.OPEN_LOOP_OUT.size(uav.ol.n), np.zeros(0, int)
    if isinstance(uav, (ndobc.NDOBC, ndobc.Geometric)):
        return (UAV_NDOB_LAW, laws_ndob.pack_uav_params(uav.P), laws_ndob.pack_uav_state(laws_ndob.uav_initial_state()),
                laws_ndob.UAV_OUT.size(), ndobc._LOG_INDEX)
    if isinstance(uav, pid.PID):
        P, S, idx = uav.packed()
        return UAV_PID, P, S, pid.PID_OUT.size(), idx
    if isinstance(uav, asmc.ASMC):
        return (UAV_ASMC, laws_asmc.pack_uav_params(uav.params), laws_asmc.pack_uav_state(laws_asmc.UAVState.initial()),
                laws_asmc.UAV_OUT.size(), asmc._LOG_INDEX)
    raise _unsupported(f"controller.uav {getattr(uav, 'name', type(uav).__name__)!r}")


def _arm_part(arm, n: int):
    """(kind, params, state, out size, log size, nominal arm model, attitude gravity, freeze) of an arm
    controller."""
    from ..controllers import asmc_arm, ee_first, ndob_arm
    if getattr(arm, "name", None) == "open_loop" and isinstance(getattr(arm, "ol", None), open_loop.OpenLoop):
        return ARM_OPEN_LOOP, arm.ol.packed(), np.zeros(0), n, 0, None, False, False
    if isinstance(arm, ndob_arm.NDOBArm):
        return (ARM_NDOB, laws_ndob.pack_arm_params(arm.P), laws_ndob.pack_arm_state(laws_ndob.arm_initial_state(n)),
                laws_ndob.ARM_OUT.size(n), 3 * n, arm.arm, not arm.level, False)
    if isinstance(arm, asmc_arm.ArmASMC):
        P = laws_asmc.pack_arm_params(arm.lam, arm.k_v, arm.k_p, arm.gamma, arm.k_s, arm.eps, arm.bound, arm.dt,
                                      arm.adapt_sign)
        return (ARM_ASMC, P, np.zeros(n), laws_asmc.ARM_OUT.size(n), 2 * n, arm.arm, arm.attitude_gravity, arm.freeze)
    if isinstance(arm, (ndob_arm.ComputedTorque, ndob_arm.PDGravity)):
        kind = ARM_COMPUTED_TORQUE if isinstance(arm, ndob_arm.ComputedTorque) else ARM_PD_GRAVITY
        return (kind, np.concatenate([arm.K_p, arm.K_v]).astype(float), np.zeros(0), n, n, arm.arm, not arm.level,
                False)
    if isinstance(arm, ee_first.EEFirstArm):  # (G with the measured attitude: EEFirstArm.bias_torques)
        P, S = arm.packed()
        return ARM_EE_FIRST, P, S, laws_ee.EE_OUT.size(n), laws_ee.EE_LOG.size(n), arm.arm, True, False
    raise _unsupported(f"controller.arm {getattr(arm, 'name', type(arm).__name__)!r}")


def check_supported(plant, controller, reference, disturbances) -> None:
    """Refuse (a ConfigError naming ``sim.engine``) a run whose components the compiled loop does not
    have, before anything runs or is written."""
    from ..controllers.composite import DecoupledController
    from ..controllers.open_loop import OpenLoop
    from ..disturbances.packed import pack_disturbances
    from ..plants.coupled import CoupledPlant
    from ..plants.decoupled import DecoupledPlant
    if not isinstance(plant, (CoupledPlant, DecoupledPlant)) or plant._flat is None:
        raise _unsupported(f"the plant {type(plant).__name__}")
    if isinstance(controller, OpenLoop):
        if not isinstance(controller.packed(), np.ndarray):
            raise _unsupported("an open-loop controller without packed parameters")
    elif isinstance(controller, DecoupledController):
        _uav_part(controller.uav)
        if controller.arm is not None:
            _arm_part(controller.arm, int(plant.n_joints))
        elif plant.n_joints:
            raise _unsupported("an arm without an arm controller")
    else:
        raise _unsupported(f"the controller {getattr(controller, 'name', type(controller).__name__)!r}")
    if not hasattr(reference, "packed"):
        raise _unsupported(f"the reference {type(reference).__name__}")
    pack_disturbances(list(disturbances), int(plant.n_joints))  # (refuses what it cannot pack)


def pack_run(plant, controller, reference, actuators, sim: SimConfig, limits: Limits, disturbances) -> dict:
    """The kernel's arguments for one run of these (already reset) components, or a ConfigError naming
    what the compiled loop does not have."""
    from ..controllers.composite import DecoupledController
    from ..disturbances.packed import pack_disturbances
    from ..plants.coupled import CoupledPlant
    from ..plants.decoupled import DecoupledPlant
    n = int(plant.n_joints)
    if not isinstance(plant, (CoupledPlant, DecoupledPlant)) or plant._flat is None:
        raise _unsupported(f"the plant {type(plant).__name__}")
    coupled = isinstance(plant, CoupledPlant)
    flat = plant._flat.flat
    ji, jf, fj, ff = flat.joint_int, flat.joint_float, flat.frame_joint, flat.frame_float
    ee_frame = -1
    if coupled and plant.ee_frame is not None:
        ee_frame = int(plant.ee_frame)
    pji, pjf, pfj, pff = _empty_model()
    if not coupled and n:
        _, (pji, pjf, pfj, pff) = _flat_arrays(plant.arm.model, "platform.arm")
        ee_frame = int(plant.arm.ee_frame)
    if isinstance(controller, open_loop.OpenLoop):  # the whole command scripted: both halves read the script
        halves = (_OpenLoopHalf(controller), _OpenLoopHalf(controller) if n else None)
    elif isinstance(controller, DecoupledController):
        halves = (controller.uav, controller.arm)
    else:
        raise _unsupported(f"the controller {getattr(controller, 'name', type(controller).__name__)!r}")
    ukind, uP, uS, uO_size, ulog_idx = _uav_part(halves[0])
    akind, cP, cS, cO_size, clog_size = ARM_NONE, np.zeros(0), np.zeros(0), 0, 0
    (cji, cjf, cfj, cff), (bji, bjf, _, _) = _empty_model(), _empty_model()
    arm_g, arm_att, arm_freeze = 0.0, False, False
    if halves[1] is not None:
        akind, cP, cS, cO_size, clog_size, arm_model, arm_att, arm_freeze = _arm_part(halves[1], n)
        if arm_model is not None:
            _, (cji, cjf, cfj, cff) = _flat_arrays(arm_model.model, "controller arm")
            arm_g = float(arm_model.g)
        if akind == ARM_EE_FIRST and halves[1]._fmodel is not None:  # the arm on its moving base
            _, (bji, bjf, _, _) = _flat_arrays(halves[1]._fmodel, "controller arm on its moving base")
    elif n:
        raise _unsupported("an arm without an arm controller")
    rkind, rparams = reference.packed()
    dis = pack_disturbances(list(disturbances), n)
    m = int(actuators.uav.n_rotors)
    lim, q_lo, q_hi, qd_max = limits_packed(limits)
    g_W = plant._g_W if not coupled else np.asarray(plant.model.gravity.linear, dtype=float)
    ctrl_every, log_every = sim.every(sim.ctrl_rate), sim.every(sim.log_rate)
    n_steps = int(round(sim.duration / sim.dt))
    cfg = LOOP.pack(LoopConfig(
        n_steps=n_steps, ctrl_every=ctrl_every, log_every=log_every, n=n,
        plant=PLANT_COUPLED if coupled else PLANT_DECOUPLED, rk4=plant._flat.integrator == "rk4", ee_frame=ee_frame,
        reaction=bool(getattr(plant, "reaction", False)),
        arm_gravity_attitude=(not coupled) and plant.arm_gravity == "attitude", uav=ukind, arm=akind,
        rotors=actuators.mode == "rotors", fully_actuated=bool(actuators.uav.fully_actuated), f_max=actuators.f_max,
        dt=float(sim.dt), g_x=float(g_W[0]), g_y=float(g_W[1]), g_z=float(g_W[2]), arm_g=arm_g,
        arm_attitude_gravity=bool(arm_att), arm_freeze=bool(arm_freeze), ref_kind=int(rkind),
        needs_ee=bool(dis.needs_ee)))
    gravity = plant._gravity.copy()
    return dict(cfg=cfg, ji=ji, jf=jf, fj=fj, ff=ff, pji=pji, pjf=pjf, pfj=pfj, pff=pff, cji=cji, cjf=cjf, cfj=cfj,
                cff=cff, bji=bji, bjf=bjf, gravity=gravity, q=plant.q.astype(float).copy(), v=plant.v.astype(float).copy(), uP=uP, uS=uS,
                uO=np.zeros(uO_size), ulog_idx=np.asarray(ulog_idx, dtype=np.int64), cP=np.ascontiguousarray(cP, dtype=float), cS=cS,
                cO=np.zeros(max(cO_size, n)), tau_max=actuators.tau_max, alloc=actuators.alloc_args,
                rkind=float(rkind), rparams=np.asarray(rparams, dtype=float), dis=dis, lim=lim, q_lo=q_lo, q_hi=q_hi,
                qd_max=qd_max, stops=stops_packed(limits), hof=held_offsets(n), held=np.zeros(HELD.size(n)), thr=np.zeros(m),
                ref=np.zeros(REF_OUT.size(n)), dw=np.zeros(12 + n), jl=np.zeros(2 * n),
                run=np.zeros(COUNTERS.size()), ulog=np.zeros(len(ulog_idx)), clog=np.zeros(clog_size),
                n=n, m=m, n_steps=n_steps, log_every=log_every)


def _args(a: dict, log: np.ndarray, max_rows: int) -> tuple:
    d = a["dis"]
    return (a["cfg"], a["ji"], a["jf"], a["fj"], a["ff"], a["pji"], a["pjf"], a["pfj"], a["pff"], a["cji"], a["cjf"],
            a["gravity"], a["q"], a["v"], a["uP"], a["uS"], a["uO"], a["ulog_idx"], a["cP"], a["cS"], a["cO"],
            a["tau_max"], *a["alloc"], a["rkind"], a["rparams"], d.kinds, d.p_off, d.params, d.s_off, d.state,
            a["lim"], a["q_lo"], a["q_hi"], a["qd_max"], a["stops"], a["hof"], a["held"], a["thr"], a["ref"], a["dw"], a["jl"],
            a["run"], log, float(max_rows), a["ulog"], a["clog"], a["cfj"], a["cff"], a["bji"],
            a["bjf"])


def _solve_paused_allocation(a: dict, actuators) -> None:
    """The allocation the kernel left to Python (its active set did not settle): the allocator's own
    fallback, written into the held record; the kernel goes on from there."""
    hof, held = a["hof"], a["held"]
    f = held[hof[_H_CMD_F]:hof[_H_CMD_F] + 3].copy()
    M = held[hof[_H_CMD_M]:hof[_H_CMD_M] + 3].copy()
    sol = actuators.allocator.solve(np.concatenate([f, M]))
    unalloc, axis_sat = sol.unallocated.copy(), sol.axis_saturated.copy()
    sat = lateral_unallocated(bool(actuators.uav.fully_actuated), f, sol.applied, unalloc, axis_sat, sol.saturated)
    held[hof[_H_APP_F]:hof[_H_APP_F] + 3] = sol.applied[:3]
    held[hof[_H_APP_M]:hof[_H_APP_M] + 3] = sol.applied[3:]
    held[hof[_H_UNALLOC]:hof[_H_UNALLOC] + 6] = unalloc
    held[hof[_H_SATURATED]] = float(bool(sat))
    held[hof[_H_AXIS_SAT]:hof[_H_AXIS_SAT] + 6] = axis_sat
    a["thr"][:] = sol.thrusts


def _write_back(plant, controller, a: dict) -> None:
    """The run's final state back into the objects, as the Python loop leaves them: the plant's ``q, v``,
    each law's state and last outputs (what ``controller.uav.S``, ``.out``, ``.state`` read)."""
    from ..controllers import asmc, asmc_arm, ee_first, ndob_arm, ndobc
    from ..geometry import quat_to_R
    plant.q, plant.v = a["q"].copy(), a["v"].copy()
    plant._R = quat_to_R(plant.q[3:7])
    if a["held"][a["hof"][_H_HAS_CMD]] == 0.0:  # no control step ran
        return
    uav, arm = getattr(controller, "uav", None), getattr(controller, "arm", None)
    if isinstance(uav, (ndobc.NDOBC, ndobc.Geometric, asmc.ASMC, pid.PID)) and getattr(uav, "_compiled", False):
        uav._Sa, uav._o = a["uS"].copy(), a["uO"].copy()
    if isinstance(arm, ndob_arm.NDOBArm) and getattr(arm, "_compiled", False):
        arm._Sa, arm._o = a["cS"].copy(), a["cO"].copy()
    elif isinstance(arm, asmc_arm.ArmASMC):
        n = a["n"]
        arm._dhat, arm._dhat_used, arm._S = a["cS"].copy(), a["clog"][:n].copy(), a["clog"][n:2 * n].copy()
    elif isinstance(arm, ee_first.EEFirstArm):
        arm._S, arm._out = laws_ee.EE_STATE.unpack(a["cS"], a["n"]), laws_ee.EE_OUT.unpack(a["cO"], a["n"])


def simulate_compiled(plant, controller, reference, *, actuators, initial, sim: SimConfig = SimConfig(),
                      limits: Limits = Limits(), disturbances=(), rng=None, meta: dict | None = None, on_rows=None,
                      rows_every: int = 256, chunk_rows: int = 512) -> SimResult:
    """:func:`~aeroarm.simulation.loop.simulate` on the compiled engine: the same arguments and result,
    the loop in :data:`RUN_CHUNK` (the module docstring). Refuses (ConfigError naming ``sim.engine``)
    a component the kernel does not have."""
    rng = np.random.default_rng(0) if rng is None else rng
    plant.reset(initial)
    controller.reset()
    for d in disturbances:
        d.reset(rng)
    a = pack_run(plant, controller, reference, actuators, sim, limits, disturbances)
    n, m = a["n"], a["m"]
    names, groups = log_columns(n, m, [(key, np.atleast_1d(v).size) for key, v in controller.log_values().items()])
    n_rows = a["n_steps"] // a["log_every"] + 2
    log = np.empty((n_rows, len(names)))
    run = a["run"]
    fn = RUN_CHUNK.get()
    step = min(rows_every, chunk_rows) if on_rows is not None else chunk_rows
    status = message = None
    streamed = 0
    try:
        while True:
            fn(*_args(a, log, step))
            if run[_PAUSE] == PAUSE_ALLOCATION:
                _solve_paused_allocation(a, actuators)
                continue
            rows = int(run[_ROWS])
            if on_rows is not None and (rows - streamed >= rows_every or run[_DONE]):
                if rows:
                    on_rows(names, log[:rows])
                streamed = rows
            if run[_DONE]:
                break
    except KeyboardInterrupt as exc:
        t_int = run[_K] * sim.dt
        status, message = INTERRUPTED, f"t = {t_int:.3f} s: {str(exc) or 'interrupted (SIGINT)'}"
    except CONTROLLER_NUMERICAL_ERRORS as exc:
        if not run[_IN_CONTROL]:
            raise
        status = CONTROLLER_ERROR
        message = f"t = {run[_K] * sim.dt:.3f} s: {controller_error_message(controller, exc)}"
    _write_back(plant, controller, a)
    if run[_DIST] != 0:  # what the disturbance's add_to raises on the Python engine
        raise packed_error(list(disturbances), int(run[_DIST]), run[_EE:_EE + 3].copy())
    k = int(run[_K])
    t = k * sim.dt
    code = int(run[_CODE])
    if status is None:
        if code == CODE_COMPLETED:
            status, message = COMPLETED, f"completed {sim.duration:g} s"
        else:
            q, v = a["q"], a["v"]
            R = np.array(rot_of_quat(*q[3:7].tolist()))
            v_W = (R @ v[:3]).tolist()
            status = STATE_STATUS[code]
            message = f"t = {t:.3f} s: " + state_message(code, q[:3].tolist(), v_W, v[3:6].tolist(), q[7:].tolist(),
                                                         v[6:].tolist(), float(R[2, 2]), limits)
    ever = a["jl"][n:2 * n]
    if ever.any() and status != JOINT_LIMIT:
        message += "; joints past their limits (logged as joint_limit_i): " + ", ".join(
            f"joint {i + 1} in {int(c)} samples" for i, c in enumerate(ever) if c)
    rows = int(run[_ROWS])
    meta = dict(meta or {})
    if rows:
        data = log[:rows]
        cols = {name: data[:, i].copy() for i, name in enumerate(names)}
        meta["log_groups"] = groups
    else:
        cols = {"t": np.zeros(0)}
    return SimResult(cols, status, message, t, meta)
