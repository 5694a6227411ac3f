"""The one-screen platform summary printed by ``aeroarm check``."""

from __future__ import annotations

import numpy as np

from .authority import wrench_authority
from .multirotor import WRENCH_AXES
from .platform import Platform


def platform_summary(p: Platform) -> str:
    uav = p.uav
    lines = [f"platform {p.spec.name}  ({p.source})"]
    kind = (f"fully actuated (rank {uav.rank}: all six axes)" if uav.fully_actuated else
            f"under-actuated (rank {uav.rank}: lateral force by tilting)")
    lines.append(f"  multirotor: {uav.n_rotors} rotors, {kind}")
    lines.append("  controllable axes: " + ", ".join(f"{a} {'yes' if c else 'no'}"
                                                     for a, c in zip(WRENCH_AXES, uav.controllable)))
    arm_mass = 0.0 if p.arm is None else p.arm.moving_mass
    lines.append(f"  mass: UAV {uav.mass:.3f} kg + arm (moving) {arm_mass:.3f} kg = total {p.total_mass:.3f} kg")
    hover = p.hover_allocation()  # least squares within the thrust limits (what the allocator does)
    T = hover.thrusts
    W = p.total_mass * p.g
    lines.append(f"  hover thrust per rotor [N]: {np.array2string(T, precision=2, separator=', ')}")
    margin = float(np.min(uav.T_max - T))
    lines.append(f"  thrust margin: min (T_max - T_hover) = {margin:.2f} N; total T_max/weight = "
                 f"{float(np.sum(uav.T_max * np.maximum(uav.axes[:, 2], 0))) / W:.2f}")
    # Held at the hover wrench the thrusts produce (feasible by construction), so every range exists.
    auth = wrench_authority(uav, hover.applied)
    lines.append("  wrench authority at hover (other commanded axes held):")
    for k, (lo, hi) in auth.items():
        unit = "N" if k.startswith("f") else "N m"
        rng = f"{lo:+9.2f} .. {hi:+9.2f} {unit}" if np.isfinite(lo) and np.isfinite(hi) else \
            "not computed (the linear program found no thrusts)"
        lines.append(f"    {k:4s} {rng}")
    if p.arm is not None:
        a = p.arm
        q = a.q_home
        p_ee, _ = a.fk(q)
        lines.append(f"  arm: {a.n} joints ({', '.join(a.joint_types)}), reach {a.reach():.3f} m from its base")
        unit = a.spec.angles_in
        default = "" if "angles_in" in a.spec.model_fields_set else ", the default"
        prismatic = " (m for prismatic joints)" if "prismatic" in a.joint_types else ""
        lines.append(f"    q_home = {list(a.spec.q_home)} {unit}{prismatic} as written (arm.angles_in: {unit}{default}) "
                     f"= {np.array2string(q, precision=4, separator=', ')} rad")
        if a.spec.urdf is not None and default:
            lines.append(f"    note: arm.angles_in is not set, so q_home, joint_limits and qd_max are read in {unit}; "
                         "the URDF's own values are in rad")
        lines.append(f"    p_ee(q_home) in B = {np.array2string(p_ee, precision=4, separator=', ')} m")
        H = a.H(q)
        lines.append("    H(q_home) [kg m^2] =")
        for row in H:
            lines.append("      " + np.array2string(row, precision=5, separator=', ', suppress_small=True))
        lines.append(f"    G(q_home) [N m] = {np.array2string(a.G(q), precision=4, separator=', ')}")
        lines.append(f"    tau_max [N m] = {np.array2string(a.tau_max, precision=2, separator=', ')}")
    from ..controllers.gain_report import default_gains_lines

    lines += default_gains_lines(p)
    return "\n".join(lines)
