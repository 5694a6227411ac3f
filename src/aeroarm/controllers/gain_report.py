"""The default gains every controller derives for a platform, and the closed-loop poles they give.

``aeroarm check`` prints :func:`default_gains_lines`. Each controller is built with its default gains
(``controller.uav_gains`` / ``arm_gains`` left out) on the platform's nominal model, so what is shown is what a
run would use. The poles are those of the per-axis linear closed loops of docs/controllers.md (nominal model,
hover, and for the arm ``H`` taken diagonal at ``q_home``); the bandwidth shown is the slowest pole [rad/s].
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError

#: Control period the check assumes [s] (Table D ``sim.ctrl_rate`` = 1000 Hz); it matters only for the
#: forward-Euler limits of the observers.
CHECK_DT = 0.001


def _build(cls, *args, **kw):
    """``cls(*args, **kw)`` running the Python law: building a controller for its gains compiles no kernel."""
    return type(cls.__name__, (cls,), {"compiled": False})(*args, **kw)


def _fmt(x, unit: str = "") -> str:
    a = np.atleast_1d(np.asarray(x, dtype=float))
    s = f"{a[0]:.4g}" if np.allclose(a, a[0], rtol=1e-9, atol=0.0) else "[" + ", ".join(f"{v:.4g}" for v in a) + "]"
    return f"{s} {unit}".rstrip()


def _roots(coeffs) -> np.ndarray:
    return np.roots(np.asarray(coeffs, dtype=float))


def _poles(polys) -> str:
    """The roots of each axis' characteristic polynomial; one list when every axis has the same."""
    sets = [np.sort_complex(_roots(c)) for c in polys]

    def show(r):
        # a repeated root comes out of np.roots split by about 1e-5 of its size: shown as repeated
        return ", ".join(f"{z.real:.3g}" if abs(z.imag) < 1e-3 * abs(z) else
                         f"{z.real:.3g}{z.imag:+.3g}j" for z in r)

    slow = min(float(np.min(np.abs(r))) for r in sets)
    if all(len(r) == len(sets[0]) and np.allclose(r, sets[0], rtol=1e-3) for r in sets):
        body = show(sets[0])
    else:
        body = " | ".join(show(r) for r in sets)
    return f"poles {body} 1/s (bandwidth {slow:.3g} rad/s)"


def _uav_lines(platform) -> list[str]:
    from .asmc import ASMC, projection_bounds
    from .ndobc import NDOBC, Geometric, c_bound
    from .pid import PID

    m = float(platform.uav.mass)
    Jd = np.diag(np.asarray(platform.uav.J, dtype=float))
    out = []

    def att(K_R, K_w):
        wn = np.sqrt(K_R / Jd)
        return (f"K_R = {_fmt(K_R, 'N m/rad')}, K_omega = {_fmt(K_w, 'N m s/rad')} "
                f"(omega_n {_fmt(wn, 'rad/s')}, zeta {_fmt(K_w / (2.0 * np.sqrt(K_R * Jd)))})")

    for name, build in (("ndobc", NDOBC), ("geometric", Geometric), ("asmc", ASMC), ("pid", PID)):
        try:
            c = _build(build, platform, None, dt=CHECK_DT, g=platform.g)
        except ConfigError as exc:
            out.append(f"    {name}: refused with its defaults: {exc}")
            continue
        if name == "ndobc":
            P = c.P
            pos = [[1.0, k1] for k1 in P.k1] + [[1.0, k2 / m + K, (k2 * K + b) / m]
                                                for k2, K, b in zip(P.k2, P.K_dp, P.beta_p)]
            out.append(f"    ndobc  position: k1 = {_fmt(P.k1, '1/s')}, k2 = {_fmt(P.k2, 'N s/m')}, "
                       f"K_dp = {_fmt(P.K_dp, '1/s')}, beta_p = {_fmt(P.beta_p)}; "
                       + _poles([np.polymul(pos[i], pos[3 + i]) for i in range(3)]))
            out.append(f"           attitude: {att(P.K_R, P.K_w)}; K_do = {_fmt(P.K_do, '1/s')}, "
                       f"beta_o = {_fmt(P.beta_o)}, c = {P.c:.4g} kg m^2/s (D.4 bound {c_bound(P.K_R, P.K_w, P.J):.4g})")
        elif name == "geometric":
            P = c.P
            out.append(f"    geometric position: k_x = {_fmt(P.kx, 'N/m')}, k_v = {_fmt(P.kv, 'N s/m')}; "
                       + _poles([[m, kv, kx] for kx, kv in zip(P.kx, P.kv)]))
            out.append(f"           attitude: {att(P.K_R, P.K_w)}")
        elif name == "asmc":
            P = c.params
            out.append(f"    asmc   position: Lambda_p = {_fmt(P.lam_p, '1/s')}, K_v = {_fmt(P.k_v, 'N s/m')}, "
                       f"K_p = {_fmt(P.k_p, 'N/m')}, Gamma_p = {_fmt(P.gamma_p, 'N/(m s)')}; "
                       + _poles([[m, m * lam + kv, kp + gm, gm * lam]
                                 for lam, kv, kp, gm in zip(P.lam_p, P.k_v, P.k_p, P.gamma_p)]))
            out.append(f"           attitude: K_Phi = {_fmt(P.k_phi, '1/s')}, Lambda_o = {_fmt(P.lam_o, '1/s')}, "
                       f"K_po = {_fmt(P.k_po, 'N m s')}, K_i = {_fmt(P.k_i, 'N m')}, Gamma_o = {_fmt(P.gamma_o, 'N m')}; "
                       + _poles([[J, J * lam + kv, kp + gm, gm * lam]
                                 for J, lam, kv, kp, gm in zip(Jd, P.lam_o, P.k_po, P.k_i, P.gamma_o)]))
            bp, bo = projection_bounds(c.gains, m, platform.uav.J)
            out.append(f"           projection bounds {_fmt(bp, 'N')}, {_fmt(bo, 'N m')}")
        else:
            P = c.params
            out.append(f"    pid    position (per unit mass): k_p = {_fmt(P.kp, '1/s^2')}, k_i = {_fmt(P.ki, '1/s^3')}, "
                       f"k_d = {_fmt(P.kd, '1/s')}; "
                       + _poles([[1.0, kd, kp, ki] for kp, ki, kd in zip(P.kp, P.ki, P.kd)]))
            out.append(f"           attitude P {_fmt(P.k_att, '1/s')}, rate P {_fmt(P.kp_r, '1/s')} (times J)")
    return out


def _arm_lines(arm) -> list[str]:
    from .asmc_arm import ArmASMC
    from .ee_first import EEFirstArm
    from .ee_mpc import EEMPCArm
    from .ndob_arm import ComputedTorque, NDOBArm, PDGravity

    Hd = np.diag(arm.H(arm.q_home))
    out = [f"    arm (H_ii = diag H(q_home) = {_fmt(Hd, 'kg m^2')}):"]
    for name, build in (("ndob", NDOBArm), ("asmc", ArmASMC), ("computed_torque", ComputedTorque),
                        ("pd_gravity", PDGravity), ("ee_first", EEFirstArm), ("ee_mpc", EEMPCArm)):
        try:
            c = _build(build, arm, None, dt=CHECK_DT)
        except ConfigError as exc:
            out.append(f"    {name}: refused with its defaults: {exc}")
            continue
        if name == "ndob":
            P = c.P
            out.append(f"    ndob   gamma = {_fmt(P.gamma, '1/s')}, gamma_v = {_fmt(P.gamma_v, 'N m s/rad')}, "
                       f"gamma_p = {_fmt(P.gamma_p, 'N m/rad')}, omega_o = {c.gains.omega_o:g} rad/s; "
                       + _poles([[H, H * g + gv, gp] for H, g, gv, gp in
                                 zip(Hd, P.gamma, P.gamma_v, P.gamma_p)]))
        elif name == "asmc":
            out.append(f"    asmc   Lambda_q = {_fmt(c.lam, '1/s')}, K_vq = {_fmt(c.k_v, 'N m s/rad')}, "
                       f"K_pq = {_fmt(c.k_p, 'N m/rad')}, Gamma_q = {_fmt(c.gamma, 'N m')}, "
                       f"bound {_fmt(c.bound, 'N m')}; "
                       + _poles([[H, H * lam + kv, kp + gm, gm * lam]
                                 for H, lam, kv, kp, gm in zip(Hd, c.lam, c.k_v, c.k_p, c.gamma)]))
        elif name == "computed_torque":
            out.append(f"    computed_torque K_p = {_fmt(c.K_p, '1/s^2')}, K_v = {_fmt(c.K_v, '1/s')}; "
                       + _poles([[1.0, kv, kp] for kp, kv in zip(c.K_p, c.K_v)]))
        elif name == "pd_gravity":
            out.append(f"    pd_gravity K_p = {_fmt(c.K_p, 'N m/rad')}, K_v = {_fmt(c.K_v, 'N m s/rad')}; "
                       + _poles([[H, kv, kp] for H, kp, kv in zip(Hd, c.K_p, c.K_v)]))
        elif name == "ee_mpc":  # the unconstrained first move is the discrete LQR's (docs/controllers.md, MPC 4)
            K = c.K_lqr
            out.append(f"    ee_mpc horizon {c.N} x {c.gains.step:g} s; unconstrained move e'' = -K_p e - K_d e' with "
                       f"K_p = {K[0]:.4g} 1/s^2, K_d = {K[1]:.4g} 1/s (the LQR of q_pos, q_vel, r_acc); "
                       + _poles([[1.0, K[1], K[0]]]))
        else:  # the EE task per world axis, e'' + K_d e' + K_p e = 0 (docs/controllers.md, EE 7)
            P = c.P
            _, J, _, _ = c.ee_kinematics(arm.q_home, np.zeros(arm.n))
            smin = float(np.linalg.svd(J, compute_uv=False)[-1])
            out.append(f"    ee_first task: K_p = {_fmt(P.K_p, '1/s^2')}, K_d = {_fmt(P.K_d, '1/s')}; "
                       + _poles([[1.0, kd, kp] for kp, kd in zip(P.K_p, P.K_d)]))
            out.append(f"           posture omega = {c.gains.omega_posture:g} rad/s, observer omega_o = "
                       f"{c.gains.omega_o:g} rad/s; sigma_min(J_p(q_home)) = {smin:.4g} m/rad (DLS below "
                       f"{P.sigma_eps:g})")
    return out


def default_gains_lines(platform) -> list[str]:
    """Lines for ``aeroarm check``: each controller's default gains on ``platform`` and their poles."""
    lines = [f"  default gains on this nominal model (rules of docs/controllers.md; dt = {CHECK_DT:g} s):"]
    lines += _uav_lines(platform)
    if platform.arm is not None:
        lines += _arm_lines(platform.arm)
    return lines
