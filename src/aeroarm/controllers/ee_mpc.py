"""Model-predictive end-effector arm control, ``controller.arm: ee_mpc`` (issue 13, second approach).

The arm makes the end-effector point track the task target of spec E.2 (the same target, base-motion
model and torque model as ``ee_first``), but the joint accelerations come from a quadratic program solved
at every control step (docs/controllers.md, "Model-predictive end-effector control"; tags ``(MPC n)``):

* the EE error ``x = (e, e')`` (W) is predicted over ``horizon`` steps of ``step`` seconds as a double
  integrator driven by the EE acceleration error ``e'' = b_ee - a_ee,d + R J qdd`` (MPC 1-2), with the
  base's pose, twist and acceleration estimate, ``J``, the drift and the target's acceleration held at
  their values of this sample;
* the cost is that of a discrete LQR of the error per world axis (``q_pos``, ``q_vel``, ``r_acc``) with
  the LQR's own infinite-horizon cost as the terminal cost (MPC 3-4), plus ``r_joint`` on the distance of
  each ``qdd_k`` from the posture acceleration (MPC 5): while no constraint binds the first move is the
  LQR's, whatever the horizon;
* the constraints are the joint torques of the arm's model on the moving base, ``tau_k = H qdd_k + h -
  Delta_hat`` within ``+-tau_max``, and the predicted joint positions and rates within the joint limits and
  ``qd_max`` (``limits: hard``, or ``soft``: a slack per joint weighted by ``limit_weight``, logged) (MPC 6-7);
* the first move ``qdd_0`` gives the torque ``tau = H qdd_0 + h - Delta_hat`` (EE 9) with ``ee_first``'s
  disturbance observer (EE 10).

The QP (``n * horizon + 2 n`` variables) is solved by OSQP. Its structure is fixed at the first step: later
steps update the values (the Hessian with ``J^T J``, the torque rows with ``H``), the linear cost and the
bounds, and start from the previous solution shifted by one step. A solve that does not end ``solved``
raises :class:`MPCSolveError` (a ``numpy.linalg.LinAlgError``): the run ends with status
``controller_error`` and the solver's status in its message.

Only the Python engine runs it (the compiled engine refuses it, naming ``controller.arm``).
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from pydantic import Field, PositiveFloat

from ..config import Strict
from . import laws_ee
from .base import Measurement, check_dt
from .ee_first import EEFirstArm, EEFirstGains, check_point_task_arm
from .laws_ndob import arm_observer_rate
from .ndob_arm import _ArmController

#: The longest prediction the QP takes (its size is ``n * horizon`` variables, its Hessian dense).
HORIZON_MAX = 200


class MPCSolveError(np.linalg.LinAlgError):
    """The QP of a control step was not solved (OSQP's status is in the message)."""


class EEMPCGains(Strict):
    """``ee_mpc`` gains. The prediction: ``horizon`` steps of ``step`` seconds. The cost per world axis is
    the discrete LQR's ``sum_k (q_pos e_k^2 + q_vel e'_k^2 + r_acc e''_k^2)`` with the infinite-horizon
    LQR cost at the end (``terminal: lqr``) or one more stage (``terminal: stage``); with ``r_acc = 1``
    the continuous-time LQR of these weights has ``K_p = sqrt(q_pos)``, ``K_d = sqrt(q_vel + 2 sqrt(q_pos))``
    (the defaults: 900 1/s^2 and 60 1/s, ``ee_first``'s). ``r_joint`` weighs each ``qdd_k`` against the
    posture acceleration (the null space of a redundant arm; damping near singularities)."""

    horizon: Annotated[int, Field(gt=0, le=HORIZON_MAX)] = 10  # steps N of the prediction
    step: PositiveFloat = 0.005  # s, the prediction's step (the first move is applied for one control period)
    q_pos: PositiveFloat = 8.1e5  # weight of ||e||^2 [1/m^2] per r_acc [s^4/m^2]
    q_vel: PositiveFloat = 1800.0  # weight of ||e'||^2 [s^2/m^2] per r_acc
    r_acc: PositiveFloat = 1.0  # weight of ||e''||^2 [s^4/m^2]
    r_joint: PositiveFloat = 1e-4  # weight of ||qdd - qdd_posture||^2 [s^4/rad^2], per r_acc
    terminal: Literal["lqr", "stage"] = "lqr"  # the cost of the last predicted error: the LQR's (DARE), or a stage
    # the joint-position and rate limits in the prediction: hard constraints (a state from which the torques
    # cannot keep them makes the QP infeasible: the run ends with its status), or soft, each joint's slack costing
    # limit_weight (linear and square; the log's limit_slack says how far they were given up)
    limits: Literal["hard", "soft"] = "hard"
    limit_weight: PositiveFloat = 1e4  # weight of the slack of the limits (limits: soft)
    omega_posture: PositiveFloat = 4.0  # rad/s, the posture acceleration's loop (as ee_first's)
    base_accel: Literal["observed", "commanded", "none"] = "observed"  # as ee_first's (EE 5)
    accel_tau: PositiveFloat = 0.005  # s, as ee_first's
    base_dynamics: bool = True  # as ee_first's (EE 9)
    observer: bool = True  # as ee_first's (EE 10)
    omega_o: PositiveFloat = 40.0  # rad/s, as ee_first's
    eps: PositiveFloat = 1e-6  # OSQP's absolute and relative tolerance
    max_iter: Annotated[int, Field(gt=0)] = 4000  # OSQP iterations per step
    polish: bool = True  # OSQP's polishing (the active set's exact solve)


def lqr_axis(step: float, q_pos: float, q_vel: float, r_acc: float):
    """The per-axis double integrator of the error and its LQR (MPC 2-4): ``(A, B, Q, P_f, K)`` with
    ``x_{k+1} = A x_k + B a_k`` (``x = (e, e')``, ``a = e''`` held over ``step``), the stage weight
    ``Q = diag(q_pos, q_vel) / r_acc`` (the cost divided by ``r_acc``, so the acceleration's weight is 1),
    the DARE solution ``P_f`` and the gain ``K = (1 + B^T P_f B)^-1 B^T P_f A`` (``a = -K x``)."""
    d = step
    A = np.array([[1.0, d], [0.0, 1.0]])
    B = np.array([[0.5 * d * d], [d]])
    Q = np.diag([q_pos / r_acc, q_vel / r_acc])
    R1 = np.ones((1, 1))
    P = scipy.linalg.solve_discrete_are(A, B, Q, R1)
    K = np.linalg.solve(R1 + B.T @ P @ B, B.T @ P @ A)
    return A, B, Q, P, K.ravel()


def condensed_axis(N: int, A, B, Q, P_f):
    """``(Hs, Fs, Phi, Gamma)``: the per-axis cost over the horizon in the accelerations ``a = (a_0 ..
    a_{N-1})`` (MPC 4): ``sum_{k=1}^{N-1} x_k^T Q x_k + x_N^T P_f x_N + |a|^2 = a^T Hs a + 2 a^T Fs x_0 +
    const``, with the predicted errors ``X = (x_1 .. x_N) = Phi x_0 + Gamma a``."""
    Phi = np.zeros((2 * N, 2))
    Gam = np.zeros((2 * N, N))
    Ak = np.eye(2)
    for k in range(N):  # x_{k+1} = A^{k+1} x_0 + sum_{j<=k} A^{k-j} B a_j
        Ak = A @ Ak
        Phi[2 * k:2 * k + 2] = Ak
        for j in range(k + 1):
            Gam[2 * k:2 * k + 2, j] = (np.linalg.matrix_power(A, k - j) @ B).ravel()
    Qbar = np.zeros((2 * N, 2 * N))
    for k in range(N - 1):
        Qbar[2 * k:2 * k + 2, 2 * k:2 * k + 2] = Q
    Qbar[2 * N - 2:, 2 * N - 2:] = P_f
    Hs = Gam.T @ Qbar @ Gam + np.eye(N)
    Fs = Gam.T @ Qbar @ Phi
    return 0.5 * (Hs + Hs.T), Fs, Phi, Gam


class _Pattern:
    """The fixed nonzero pattern (the mask) of a sparse matrix in CSC order: the row and column of each stored
    entry, whose values are what OSQP's ``update(Px=..., Ax=...)`` takes."""

    def __init__(self, mask: np.ndarray, upper: bool = False):
        mask = np.triu(mask) if upper else mask
        m = sp.csc_matrix(mask.astype(float))
        m.sort_indices()
        self.rows = m.indices.copy()
        self.cols = np.repeat(np.arange(mask.shape[1]), np.diff(m.indptr))
        self.indptr, self.shape = m.indptr.copy(), mask.shape

    def values(self, dense: np.ndarray) -> np.ndarray:
        return dense[self.rows, self.cols]


class EEMPCArm(_ArmController):
    """Model-predictive end-effector arm controller (module docstring).

    Parameters
    ----------
    arm : ArmModel
        The controller's nominal arm model (kinematics, ``H``, ``C``, ``G``, ``tau_max``, limits).
    gains : EEMPCGains, optional
    dt : float
        Controller period [s] (the observer and the base-acceleration filter run at it).

    Raises
    ------
    ConfigError
        An arm with fewer than three joints (``controller.arm``), an observer gain too fast for forward Euler
        at ``dt`` (``gains.omega_o``).
    """

    name = "ee_mpc"

    @staticmethod
    def check_arm(arm) -> None:
        """Refuse an arm that cannot move its end-effector point in three directions."""
        check_point_task_arm(arm, "ee_mpc")

    def __init__(self, arm, gains: EEMPCGains | None = None, *, dt: float):
        gains = EEMPCGains() if gains is None else gains
        dt = check_dt(dt)
        self.check_arm(arm)
        # ee_first's model terms (EE 1-5, 9-10): kinematics, bias torques, base-acceleration estimate, observer
        # gain; its task gains are not used here
        self._ee = EEFirstArm(arm, EEFirstGains(
            omega_posture=gains.omega_posture, base_accel=gains.base_accel, accel_tau=gains.accel_tau,
            base_dynamics=gains.base_dynamics, observer=gains.observer, omega_o=gains.omega_o), dt=dt)
        self._setup_model(arm, "attitude")
        self.gains, self.dt = gains, dt
        self.P = self._ee.P  # (EEParams: posture gains, observer, base-acceleration filter)
        n, N = self.n, int(gains.horizon)
        self.N = N
        A, B, Q, P_f, K = lqr_axis(gains.step, gains.q_pos, gains.q_vel, gains.r_acc)
        self.K_lqr = K  # (MPC 4) the unconstrained first move: e''_0 = -K_lqr (e, e')
        if gains.terminal == "stage":
            P_f = Q
        self.Hs, self.Fs, _, _ = condensed_axis(N, A, B, Q, P_f)
        self._Hs1 = self.Hs @ np.ones(N)
        self.rho = gains.r_joint / gains.r_acc
        self.tau_max = np.asarray(arm.tau_max, dtype=float)
        lo, hi = arm.position_limits()
        big = 1e20  # (an unlimited joint: +-inf, or the largest float, as position_limits gives it)
        self.q_lo, self.q_hi = np.where(lo > -big, lo, -np.inf), np.where(hi < big, hi, np.inf)
        qd_max = np.asarray(arm.rate_limits(), dtype=float)
        self.qd_max = np.where(qd_max < big, qd_max, np.inf)
        # the constraint rows (MPC 6-7), in z = (u_0 .. u_{N-1}, s_q, s_v): torques, rates (upper, lower),
        # positions (upper, lower), slacks >= 0
        d, nN = gains.step, n * N
        L = np.tril(np.ones((N, N)))  # qd_k - qd_0 = d sum_{j<k} u_j  (k = 1..N)
        kk, jj = np.meshgrid(np.arange(1, N + 1), np.arange(N), indexing="ij")
        Lq = np.where(jj < kk, kk - jj - 0.5, 0.0)  # q_k - q_0 - k d qd_0 = d^2 sum_{j<k} (k - j - 1/2) u_j
        I_n = np.eye(n)
        Sq = np.tile(I_n, (N, 1))
        self._kd = np.repeat(np.arange(1, N + 1) * d, n)  # k d per row of the position block
        Z = np.zeros((nN, n))
        Ad = np.block([
            [np.kron(np.eye(N), np.ones((n, n))), Z, Z],  # H u_k (the values change every step)
            [d * np.kron(L, I_n), Z, -Sq],
            [d * np.kron(L, I_n), Z, Sq],
            [d * d * np.kron(Lq, I_n), -Sq, Z],
            [d * d * np.kron(Lq, I_n), Sq, Z],
            [np.zeros((2 * n, nN)), np.eye(2 * n)],
        ])
        self._A = _Pattern(Ad != 0.0)
        self._nz, self._m = nN + 2 * n, Ad.shape[0]
        P_mask = np.zeros((self._nz, self._nz), dtype=bool)
        P_mask[:nN, :nN] = True  # (kron(Hs, J^T J): dense)
        P_mask[nN:, nN:] = np.eye(2 * n, dtype=bool)
        self._P = _Pattern(P_mask, upper=True)
        # Each step's values are gathered into these stored entries (CSC order) without forming the matrices:
        # P's u-block entry (r, c) is 2 (Hs[r // n, c // n] (J^T J)[r % n, c % n] + rho [r = c]) (MPC 5), its
        # slack entries 2 limit_weight; A's torque entries H[r % n, c % n], the others constant.
        r, c = self._P.rows, self._P.cols
        u = (r < nN) & (c < nN)
        self._P_u = np.flatnonzero(u)
        self._P_hs = 2.0 * self.Hs[r[u] // n, c[u] // n]
        self._P_j = (r[u] % n) * n + c[u] % n
        self._P_rho = 2.0 * self.rho * (r[u] == c[u])
        self._Px = np.where(u, 0.0, 2.0 * gains.limit_weight)
        r, c = self._A.rows, self._A.cols
        t_rows = (r < nN) & (c < nN)
        self._A_t = np.flatnonzero(t_rows)
        self._A_h = (r[t_rows] % n) * n + c[t_rows] % n
        self._Ax = self._A.values(Ad)
        self._c = np.concatenate([np.zeros(nN), np.full(2 * n, float(gains.limit_weight))])
        inf = np.full(nN, np.inf)
        qdm, qlo, qhi = np.tile(self.qd_max, N), np.tile(self.q_lo, N), np.tile(self.q_hi, N)
        self._lo = np.concatenate([np.zeros(nN), -inf, -qdm, -inf, qlo, np.zeros(2 * n)])  # (the parts of q, qd
        self._up = np.concatenate([np.zeros(nN), qdm, inf, qhi, inf, np.full(2 * n, np.inf)])  # added per step)
        if gains.limits == "hard":  # (MPC 7) the slacks held at 0
            self._up[-2 * n:] = 0.0
        self.reset()

    def reset(self) -> None:
        self._S = laws_ee.ee_initial_state(self.n)
        self._solver = None
        self._z = np.zeros(self._nz)
        self._out = None
        self._iter = 0
        self._slack = 0.0

    # -- the QP of one step -----------------------------------------------------------------------------
    def qp(self, R_WB, J_B, e, ed, w, H, h, Dm_hat, q, qd, qdd_post):
        """The step's QP in OSQP's form ``min 1/2 z^T P z + c^T z`` s.t. ``l <= A z <= u``: ``(Px, c, Ax, l, u)``,
        ``Px`` and ``Ax`` the values of the fixed structure (:meth:`matrices` makes the matrices). Inputs: the
        error ``e, ed`` (W), the error's drift acceleration ``w = b_ee - a_ee,d`` (W), the model ``J_B``, ``H``,
        ``h``, the disturbance estimate, the joints and the posture acceleration."""
        n, N, nN = self.n, self.N, self.n * self.N
        G = R_WB @ J_B  # (MPC 1) e''_k = w + G u_k
        Px = self._Px.copy()
        Px[self._P_u] = self._P_hs * (J_B.T @ J_B).ravel()[self._P_j] + self._P_rho  # (MPC 5): G^T G = J^T J
        # (MPC 5) the linear cost: block k is 2 (G^T ((Hs 1)_k w + Fs[k, 0] e + Fs[k, 1] e') - rho qdd_post)
        M = np.outer(self._Hs1, w) + np.outer(self.Fs[:, 0], e) + np.outer(self.Fs[:, 1], ed)
        c = self._c.copy()
        c[:nN] = (2.0 * (M @ G - self.rho * qdd_post)).ravel()
        Ax = self._Ax.copy()
        Ax[self._A_t] = H.ravel()[self._A_h]
        lo, up = self._lo.copy(), self._up.copy()
        lo[:nN] = np.tile(-self.tau_max - h + Dm_hat, N)  # (MPC 6) -tau_max <= H u_k + h - Delta_hat <= tau_max
        up[:nN] = np.tile(self.tau_max - h + Dm_hat, N)
        qd0 = np.tile(qd, N)
        q_free = np.tile(q, N) + self._kd * qd0  # (MPC 7) the positions without the moves
        lo[2 * nN:3 * nN] -= qd0
        up[nN:2 * nN] -= qd0
        lo[4 * nN:5 * nN] -= q_free
        up[3 * nN:4 * nN] -= q_free
        return Px, c, Ax, lo, up

    def matrices(self, Px, Ax):
        """``(P, A)`` as sparse matrices (``P`` its upper triangle, as OSQP takes it) from :meth:`qp`'s values."""
        return (sp.csc_matrix((Px, self._P.rows, self._P.indptr), shape=self._P.shape),
                sp.csc_matrix((Ax, self._A.rows, self._A.indptr), shape=self._A.shape))

    def _solve(self, Px, c, Ax, lo, up) -> np.ndarray:
        import osqp
        if self._solver is None:  # the structure, once per run; OSQP's settings from the gains
            g = self.gains
            self._solver = osqp.OSQP()
            P, A = self.matrices(Px, Ax)
            self._solver.setup(P, c, A, lo, up, verbose=False, eps_abs=g.eps,
                               eps_rel=g.eps, max_iter=int(g.max_iter), polishing=bool(g.polish), polish_refine_iter=20,
                               warm_starting=True)  # (refinement: the slack weight makes the KKT matrix badly scaled)
        else:  # new values on the same structure; start from the last solution shifted by one step
            self._solver.update(q=c, l=lo, u=up, Px=Px, Ax=Ax)
            n, nN = self.n, self.n * self.N
            z0 = self._z.copy()
            z0[:nN - n] = self._z[n:nN]
            self._solver.warm_start(x=z0)
        res = self._solver.solve(raise_error=False)  # (its status is checked here)
        if res.info.status_val != osqp.SolverStatus.OSQP_SOLVED or not np.all(np.isfinite(res.x)):
            raise MPCSolveError(f"the QP was not solved: OSQP ended {res.info.status!r} after {res.info.iter} "
                                f"iterations (controller.arm_gains.max_iter = {self.gains.max_iter}, eps = {self.gains.eps:g})")
        self._iter = int(res.info.iter)
        return np.asarray(res.x, dtype=float)

    def update(self, t: float, meas: Measurement, ref) -> np.ndarray:
        P, S, ee = self.P, self._S, self._ee
        q, qd, R, w_B, v_W, p_W = meas.q, meas.qd, meas.R_WB, meas.w_B, meas.v_W, meas.p_W
        a_W, wd_B = laws_ee.base_accel_estimate(P.accel_mode, P.accel_alpha, P.dt, S.started, S.prev_v_W, S.prev_w_B,
                                                S.a_W, S.wd_B, v_W, w_B, np.asarray(ref.a, dtype=float))  # (EE 5)
        r_B, J_B, drift_B, _ = ee.ee_kinematics(q, qd)
        r_d, _, rdd_d, rd_d = ee.ee_kinematics(ref.q, ref.qd, ref.qdd)
        p_d, v_d, a_d = laws_ee.ee_target_motion(np.asarray(ref.p, float), np.asarray(ref.v, float),
                                                 np.asarray(ref.a, float), float(ref.psi), float(ref.psi_d),
                                                 float(ref.psi_dd), r_d, rd_d, rdd_d)  # (EE 4)
        H = self.arm.H(q)
        h = ee.bias_torques(q, qd, R, w_B, a_W, wd_B)  # (EE 9)
        rd_B = J_B @ qd
        e = p_W + R @ r_B - p_d  # (E.2)
        ed = laws_ee.point_velocity(R, w_B, v_W, r_B, rd_B) - v_d  # (EE 1)
        w = laws_ee.point_bias_acceleration(R, w_B, wd_B, a_W, r_B, rd_B, drift_B) - a_d  # (EE 2), (MPC 1)
        # (EE 10) the disturbance observer, as ee_first's
        y = S.y
        if S.started and P.observer:
            y = y + P.dt * arm_observer_rate(P.K_o, S.prev_H, S.prev_h, meas.applied_tau, S.prev_Dm)
        p_x = P.K_o @ qd
        if not S.started:
            y = -p_x
        Dm_hat = y + p_x if P.observer else np.zeros(self.n)
        qdd_post = np.asarray(ref.qdd, float) - P.K_dn * (qd - ref.qd) - P.K_pn * (q - ref.q)  # (MPC 5) posture
        z = self._solve(*self.qp(R, J_B, e, ed, w, H, h, Dm_hat, q, qd, qdd_post))
        self._z = z
        n, nN = self.n, self.n * self.N
        qdd = z[:n]
        self._slack = float(max(np.max(z[nN:]), 0.0))
        tau = H @ qdd + h - Dm_hat  # (EE 9)
        self._S = laws_ee.EEState(True, y, H.copy(), h.copy(), Dm_hat, v_W.copy(), w_B.copy(), a_W, wd_B)
        self._out = (tau, qdd, e, ed, Dm_hat)
        return tau

    @property
    def out(self):
        """``(tau, qdd, e_ee, ed_ee, Delta_m_hat)`` of the last step (None before the first)."""
        return self._out

    def log_values(self) -> dict[str, np.ndarray]:
        """``e_ee`` (3) [m] the EE error in W, ``Delta_m_hat`` (n) [N m], ``a_base`` (3) [m/s^2] the base
        acceleration estimate (W), ``qp_iter`` (1) OSQP's iterations this step, ``limit_slack`` (1) the largest
        slack of the joint-position and rate limits in the prediction [rad, rad/s] (0: the limits held)."""
        o = self._out
        e = np.zeros(3) if o is None else o[2]
        Dm = np.zeros(self.n) if o is None else o[4]
        return {"e_ee": e, "Delta_m_hat": Dm, "a_base": self._S.a_W, "qp_iter": np.array([float(self._iter)]),
                "limit_slack": np.array([self._slack])}
