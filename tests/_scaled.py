"""Platforms unlike the paper's, for the default-gain tests: a 1.5 kg quadrotor and a 25 kg octorotor,
each with a URDF arm of 2, 4 or 6 joints (heavy elbow, light wrist) sized to its UAV, and the disturbed
helix of Table D with every disturbance scaled to the platform as Table D scales it (forces with the UAV
mass, moments with its inertia, joint torques with each joint's inertia ``H_ii(q_home)``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml

from aeroarm.disturbances.schema import TABLE_D_SINUSOIDS
from aeroarm.models.platform import Platform
from tests._urdf import joint, link, robot

#: The paper's UAV (Table D), the reference of the scaling.
PAPER_MASS = 7.5  # kg
PAPER_J = (0.36, 0.36, 0.62)  # kg m^2

#: name: (mass [kg], inertia [kg m^2], rotors, rotor ring radius [m], T_max [N], c_tau [m], arm mass [kg], arm length [m])
UAVS = {
    "quad": (1.5, (0.02, 0.02, 0.035), 4, 0.225, 10.0, 0.016, 0.12, 0.25),
    "octo25": (25.0, (2.7, 2.7, 4.6), 8, 0.78, 90.0, 0.03, 2.0, 0.7),
}


def _joint_kinds(n: int) -> list[str]:
    """Joint axes: 2 joints = shoulder and elbow pitch; 4 = base yaw, shoulder, elbow, wrist pitch;
    6 = base yaw, shoulder, elbow, wrist roll-pitch-roll."""
    return {2: ["pitch", "pitch"], 4: ["yaw", "pitch", "pitch", "pitch"],
            6: ["yaw", "pitch", "pitch", "roll", "pitch", "roll"]}[n]


def arm_urdf(n: int, mass: float, length: float) -> tuple[str, list[float]]:
    """A serial URDF arm of ``n`` revolute joints, ``mass`` [kg] in all, reach about ``length`` [m]:
    the upper arm carries the elbow motor at its far end (a heavy elbow), the forearm most of the rest;
    the wrist links are light and short, the last one with a small gripper. Returns the URDF text and
    ``q_home`` [rad]."""
    kinds = _joint_kinds(n)
    axis = {"yaw": "0 0 1", "pitch": "0 1 0", "roll": "1 0 0"}
    n_wrist = max(n - 3, 0)
    roles, n_pitch = [], 0
    for k in kinds:
        if k == "pitch" and n_pitch < 2:
            roles.append(("upper", "fore")[n_pitch])
            n_pitch += 1
        else:
            roles.append("bracket" if k == "yaw" else "wrist")
    wrist = 0.12 if n_wrist else 0.0
    share = {"upper": 0.35, "fore": 0.45 + (0.12 - wrist) + (0.08 if "bracket" not in roles else 0.0),
             "bracket": 0.08, "wrist": wrist / max(n_wrist, 1)}
    parts = [link("base", mass=None)]
    parent, q_home, prev_len = "base", [], 0.0
    for i, (k, role) in enumerate(zip(kinds, roles), start=1):
        L = {"upper": 0.5 * length, "fore": 0.4 * length, "bracket": 0.0, "wrist": 0.05 * length}[role]
        last = i == n
        c = {"upper": 0.7 * L, "fore": 0.5 * L, "bracket": 0.0, "wrist": 0.5 * L}[role]
        if last and role == "wrist":
            c = L + 0.05 * length  # the gripper beyond the last wrist joint
        m = share[role] * mass
        r = 0.03 * length
        Ixx = 0.5 * m * r**2
        Iyy = Izz = m * (max(L, 0.1 * length) ** 2 / 12.0 + r**2 / 4.0)
        parts.append(link(f"l{i}", mass=m, inertia=(Ixx, Iyy, Izz), com=(c, 0.0, 0.0)))
        parts.append(joint(f"j{i}", parent, f"l{i}", axis=axis[k], xyz=f"{prev_len} 0 0", lower=-3.0, upper=3.0,
                           velocity=10.0))
        prev_len, parent = L, f"l{i}"
        q_home.append({"upper": 0.9, "fore": -0.6}.get(role, 0.0))
    return robot(parts), q_home


def platform_file(tmp: Path, uav: str, n: int) -> Path:
    """Write ``<uav>_arm<n>.yaml`` (and its URDF) into ``tmp``; tau_max sized to the arm (3x its gravity
    torque at home plus 60 rad/s^2 of its inertia, and at least 5 % of the largest)"""
    m, J, count, radius, T_max, c_tau, arm_mass, arm_len = UAVS[uav]
    urdf, q_home = arm_urdf(n, arm_mass, arm_len)
    (tmp / f"{uav}_arm{n}.urdf").write_text(urdf)
    d = {"name": f"{uav}_arm{n}", "g": 9.81,
         "uav": {"mass": m, "inertia": list(J),
                 "rotors": {"ring": {"count": count, "radius": radius, "first_azimuth_deg": 180.0 / count,
                                     "cant_deg": 0.0, "first_spin": "cw", "c_tau": c_tau, "thrust_min": 0.0,
                                     "thrust_max": T_max}}},
         "arm": {"urdf": f"{uav}_arm{n}.urdf", "angles_in": "rad",
                 "mount": {"position": [0.05 * arm_len / 0.25, 0.0, -0.3 * arm_len]},
                 "q_home": q_home, "tau_max": [100.0] * n, "qd_max": [10.0] * n}}
    f = tmp / f"{uav}_arm{n}.yaml"
    f.write_text(yaml.safe_dump(d))
    arm = Platform.from_file(f).arm
    q = arm.q_home
    G, Hd = np.abs(arm.G(q)), np.diag(arm.H(q))
    d["arm"]["tau_max"] = [float(3.0 * gi + 60.0 * hi + 0.05 * 3.0 * G.max()) for gi, hi in zip(G, Hd)]
    f.write_text(yaml.safe_dump(d))
    return f


def _cycle(values, n):
    return [float(values[i % len(values)]) for i in range(n)]


def paper_joint_accelerations() -> np.ndarray:
    """Table D's joint disturbance amplitudes over the paper arm's ``H_ii(q_home)`` [rad/s^2]."""
    from aeroarm.models.platform import PRESET_DIR

    arm = Platform.from_file(PRESET_DIR / "octo_s1000.yaml").arm
    A, _, _ = TABLE_D_SINUSOIDS["joint"]
    return np.asarray(A, dtype=float) / np.diag(arm.H(arm.q_home))


def disturbed_helix(platform: Path, uav: str, arm: str, duration: float, *, log_rate: int = 100) -> dict:
    """The library's disturbed helix (Table D dist + uncertain) on the coupled plant, scaled to ``platform``."""
    p = Platform.from_file(platform)
    a = p.arm
    n = a.n
    Hd = np.diag(a.H(a.q_home))
    (Ff, ff, fph), (Mm, fm, mph), (_, fj, jph) = (TABLE_D_SINUSOIDS[k] for k in ("uav_force", "uav_moment", "joint"))
    J = np.diag(p.uav.J)
    dist = [
        {"type": "sinusoid", "target": "uav_force", "amplitude": [x * p.uav.mass / PAPER_MASS for x in Ff],
         "frequency_hz": list(ff), "phase": list(fph)},
        {"type": "sinusoid", "target": "uav_moment", "amplitude": [x * J[i] / PAPER_J[i] for i, x in enumerate(Mm)],
         "frequency_hz": list(fm), "phase": list(mph)},
        {"type": "sinusoid", "target": "joint", "amplitude": (_cycle(paper_joint_accelerations(), n) * Hd).tolist(),
         "frequency_hz": _cycle(fj, n), "phase": _cycle(jph, n)},
    ]
    w = 2.0 * math.pi / 10.0
    return {"platform": str(platform),
            "sim": {"plant": "coupled", "actuator_model": "rotors", "dt": 0.001, "duration": duration,
                    "ctrl_rate": 1000, "log_rate": log_rate},
            "initial": {"position": [0.0, 0.0, 0.0], "velocity": [0.4, 1.5 * w, 0.0]},
            "reference": {"type": "helix", "speed": 0.4, "radius": 1.5, "period": 10.0, "psi_deg": 0.0,
                          "arm_amplitude": [math.radians(10.0)] * n, "arm_period": _cycle([12.0, 10.0, 8.0], n)},
            "controller": {"uav": uav, "arm": arm},
            "disturbances": dist,
            "uncertainty": {"uav_mass": 1.2, "uav_inertia": 1.2, "arm_mass": 1.2, "tool_mass": 1.5}}


def tracking_errors(r, n: int) -> tuple[float, np.ndarray]:
    """Mean UAV position error [m] and mean |joint error| per joint [deg] over the whole run."""
    e = np.sqrt(sum((r[f"p_{c}"] - r[f"ref_p_{c}"]) ** 2 for c in "xyz"))
    eq = np.column_stack([r[f"q_{i}"] - r[f"ref_q_{i}"] for i in range(1, n + 1)])
    return float(np.mean(e)), np.degrees(np.mean(np.abs(eq), axis=0))


def table_d_verbatim(uav: str, arm: str, n: int) -> tuple[dict, dict]:
    """The mis-scaled rule: Table D's gains as numbers (the rules evaluated on the paper's 7.5 kg UAV and its
    arm's ``H_ii``, joint values cycled over ``n`` joints), given explicitly, whatever the platform."""
    from aeroarm.controllers.asmc import ASMCPoles
    from aeroarm.controllers.asmc_arm import ArmASMCPoles
    from aeroarm.models.platform import PRESET_DIR

    paper = Platform.from_file(PRESET_DIR / "octo_s1000.yaml")
    Hd = _cycle(np.diag(paper.arm.H(paper.arm.q_home)), n)
    if uav == "asmc":
        ug = ASMCPoles().gains(PAPER_MASS, np.diag(PAPER_J)).model_dump(mode="json")
    else:
        J = np.array(PAPER_J)
        wn, z = np.array([20.0, 20.0, 8.0]), 0.9
        ug = {"k2": 8.0 * PAPER_MASS, "K_R": (J * wn**2).tolist(), "K_omega": (2 * z * wn * J).tolist(), "c": 1.0}
    if arm == "asmc":
        ag = ArmASMCPoles().gains(np.array(Hd)).model_dump(mode="json")
    else:
        ag = {"gamma_v": [26.0 * h for h in Hd], "gamma_p": [259.2 * h for h in Hd]}
    return ug, ag
