"""Small URDF arms written in the tests, and platform files that carry them (hexa preset's UAV)."""

from __future__ import annotations

import copy

import yaml

from aeroarm.models.platform import PRESET_DIR

HEXA = yaml.safe_load((PRESET_DIR / "hexa_tilted.yaml").read_text())


def link(name: str, mass: float = 0.1, inertia: tuple = (1e-4, 1e-4, 1e-4), com=(0.1, 0.0, 0.0)) -> str:
    """A URDF link; ``mass=None`` writes no ``<inertial>`` at all."""
    if mass is None:
        return f'<link name="{name}"/>'
    ixx, iyy, izz = inertia
    return (f'<link name="{name}"><inertial><origin xyz="{com[0]} {com[1]} {com[2]}"/><mass value="{mass}"/>'
            f'<inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="0" ixz="0" iyz="0"/></inertial></link>')


def joint(name: str, parent: str, child: str, kind: str = "revolute", axis: str = "0 0 1",
          xyz: str = "0.2 0 0", lower: float = -1.5, upper: float = 1.5, velocity: float = 4.0) -> str:
    lim = "" if kind == "fixed" else f'<limit lower="{lower}" upper="{upper}" effort="5" velocity="{velocity}"/>'
    ax = "" if kind == "fixed" else f'<axis xyz="{axis}"/>'
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}"/>{ax}{lim}</joint>')


def serial_urdf(n: int = 2, **joint_kw) -> str:
    """``base`` - j1 - l1 - j2 - l2 ...: a serial arm of ``n`` revolute joints (z, then y axes)."""
    parts = [link("base", mass=None)]
    parent = "base"
    for i in range(1, n + 1):
        parts.append(link(f"l{i}"))
        parts.append(joint(f"j{i}", parent, f"l{i}", axis="0 0 1" if i == 1 else "0 1 0",
                           xyz="0 0 0" if i == 1 else "0.2 0 0", **joint_kw))
        parent = f"l{i}"
    return robot(parts)


def robot(parts: list[str]) -> str:
    return '<robot name="arm">' + "".join(parts) + "</robot>"


def urdf_platform(tmp_path, urdf_text: str, **arm) -> "Path":
    """A platform file (hexa UAV) whose arm is ``urdf_text`` (written beside it); ``arm`` sets arm keys."""
    (tmp_path / "arm.urdf").write_text(urdf_text)
    d = copy.deepcopy(HEXA)
    n = urdf_text.count('type="revolute"') + urdf_text.count('type="prismatic"')
    d["arm"] = {"urdf": "arm.urdf", "mount": {"position": [0.1, 0.0, -0.2]}, "q_home": [0.0] * n,
                "tau_max": [5.0] * n, **arm}
    f = tmp_path / "urdf_platform.yaml"
    f.write_text(yaml.safe_dump(d))
    return f
