"""What the linear closed loops predict for the runs of E.3 items 16 and 17 (closed forms).

The fully actuated helix (item 16): position and attitude respond to the Table D sinusoids through
the per-axis sensitivities of :mod:`aeroarm.analysis.linear`; the end-effector error of the
fully actuated platform is its position error to first order (the attitude stays within 0.01 deg),
so the NDOBC/ASMC ratios of mean||e_ee|| and of Mean(phi) + Mean(theta) + Mean(psi) follow from the
gains. The hover sampling (item 17): when the branch is cut, the end-effector force present just
before the cut vanishes in one step; the arm's linear closed loop at ``q_home`` gives the joint and
end-effector transient (:func:`~aeroarm.analysis.linear.arm_step_response`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..analysis import linear as L
from ..disturbances.schema import BranchSpec, SinusoidSpec
from .data import RunData


def sinusoid(run: RunData, target: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(amplitude x scale, frequency [Hz], phase [rad])`` of the run's single ``target`` sinusoid."""
    found = [d for d in run.spec.disturbances if isinstance(d, SinusoidSpec) and d.target == target]
    if len(found) != 1:
        raise ValueError(f"{run.name}: expected one {target} sinusoid, found {len(found)}")
    A, f, ph = found[0].resolved()
    return np.asarray(A, float) * found[0].scale, np.asarray(f, float), np.asarray(ph, float)


def plant_inertia(run: RunData) -> tuple[float, np.ndarray]:
    """Mass [kg] and principal inertia (3,) [kg m^2] the UAV loops move: the UAV alone on the
    decoupled plant; the whole system (locked at ``q_home``, about its centre of mass) on the coupled one."""
    pp = run.plant_platform
    if run.spec.sim.plant == "decoupled" or pp.arm is None:
        return float(pp.uav.mass), np.diag(np.asarray(pp.uav.J, float)).copy()
    model, _ = pp.coupled_model()
    data = model.createData()
    q = pin.neutral(model)
    q[7:7 + pp.n_joints] = pp.arm.q_home
    pin.ccrba(model, data, q, np.zeros(model.nv))
    return float(pp.total_mass), np.diag(data.Ig.inertia).copy()


@dataclass(frozen=True)
class HelixPrediction:
    position_mean_cm: np.ndarray  # (3,) Mean |e| per axis (E.1 statistic of the steady sinusoids)
    position_mean_norm_m: float  # mean ||e_P|| over the run's duration
    attitude_mean_deg: np.ndarray  # (3,) Mean |angle| per axis


def helix_full(run: RunData) -> HelixPrediction:
    """The linear prediction for a disturbed fully actuated helix run."""
    ctrl = run.built.controller.uav
    m, J = plant_inertia(run)
    F, f, ph = sinusoid(run, "uav_force")
    Mo, fo, _ = sinusoid(run, "uav_moment")
    Gp = L.uav_position_sensitivity(ctrl, m, 2 * np.pi * f)
    Go = L.uav_attitude_sensitivity(ctrl, np.diag(J), 2 * np.pi * fo)
    return HelixPrediction(100 * L.mean_abs_sinusoid(Gp, F),
                           L.mean_norm_of_sinusoids(Gp, F, f, ph, duration=float(run.t[-1]), n=len(run.t)),
                           np.degrees(L.mean_abs_sinusoid(Go, Mo)))


@dataclass(frozen=True)
class ReleasePrediction:
    t_cut: float  # [s]
    force_W: np.ndarray  # (3,) EE force just before the cut [N] (it vanishes at t_cut)
    ee_peak_m: float  # peak ||J_p e_q(t)|| of the arm's linear response
    t_peak: float  # [s] after the cut
    q_peak_deg: np.ndarray  # (n,) peak |e_q_i|


def release(run: RunData, horizon: float = 1.5) -> ReleasePrediction:
    """The arm's linear response to the release of the end-effector force at the branch cut."""
    cuts = [d.cut_time for d in run.spec.disturbances if isinstance(d, BranchSpec) and d.cut_time is not None]
    if not cuts:
        raise ValueError(f"{run.name}: no branch with a cut_time")
    t_cut = float(cuts[0])
    t = run.t
    i = int(np.searchsorted(t, t_cut)) - 1
    if i < 0 or i + 1 >= len(t):
        raise ValueError(f"{run.name}: the log does not span the cut at {t_cut:g} s")
    F = run.cols(["dist_ee_F_x", "dist_ee_F_y", "dist_ee_F_z"])[i]
    arm = run.built.controller.arm
    pa = run.plant_platform.arm
    q0 = pa.q_home
    R = np.asarray(run.result.stack("quat_x", "quat_y", "quat_z", "quat_w")[i])
    R_WB = pin.Quaternion(R[3], R[0], R[1], R[2]).toRotationMatrix()
    Jp, _ = pa.jacobian(q0)
    d = Jp.T @ (R_WB.T @ (-F))  # the released joint torques: tau = J_p^T f_B
    Hp, Hn = pa.H(q0), arm.arm.H(q0)
    name = getattr(arm, "name", "")
    if name == "asmc":
        sys = L.arm_asmc_linear(Hp, Hn, arm.lam, arm.k_v, arm.k_p, arm.gamma)
    elif name == "ndob":
        P = arm.P
        sys = L.arm_ndob_linear(Hp, Hn, P.gamma, P.gamma_v, P.gamma_p, P.K_o)
    else:
        raise ValueError(f"arm controller {name!r}: expected asmc or ndob")
    tt = np.linspace(0.0, horizon, 601)
    E = L.arm_step_response(sys, d, tt)
    dee = np.linalg.norm(E @ Jp.T, axis=1)
    k = int(np.argmax(dee))
    return ReleasePrediction(t_cut, F, float(dee[k]), float(tt[k]), np.degrees(np.max(np.abs(E), axis=0)))
