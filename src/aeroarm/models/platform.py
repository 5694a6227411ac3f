"""A platform: the multirotor, its arm, and the Pinocchio models of both plants."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from ..config import read_yaml, validate
from ..errors import ConfigError, renamed
from .arm import ArmInfo, ArmModel, attach_arm
from .multirotor import Multirotor
from .schema import PlatformSpec

PRESET_DIR = Path(__file__).resolve().parent.parent / "presets"
#: The presets: short name -> file. Each is also known by its full name, the file's stem, which is the
#: ``name`` the file gives and ``aeroarm check`` prints (``octo`` and ``octo_s1000`` are one preset).
PRESETS = {"octo": "octo_s1000.yaml", "hexa": "hexa_tilted.yaml"}


class Platform:
    """UAV + arm, built from a :class:`PlatformSpec`.

    ``base_dir`` resolves relative paths (a URDF) against the folder of the platform file.
    """

    def __init__(self, spec: PlatformSpec, *, base_dir: Path | None = None, source: str = "<inline>"):
        self.spec = spec
        self.source = source
        self.base_dir = base_dir
        self.g = float(spec.g)
        self.uav = Multirotor(spec.uav)
        if spec.arm is not None and spec.arm.urdf:
            check_urdf_tree(spec.arm.urdf, base_dir)
        self.arm = ArmModel(spec.arm, g=self.g, base_dir=base_dir) if spec.arm is not None else None
        self.n_joints = 0 if self.arm is None else self.arm.n
        self._check_hover()

    # -- construction ---------------------------------------------------------------------------
    @classmethod
    def from_file(cls, path: str | Path) -> "Platform":
        """Load a platform file, or a preset by name (``octo``, ``hexa``)."""
        p = resolve_platform_path(path)
        if not p.exists():
            raise missing_platform("platform", path)
        data = read_yaml(p)
        try:
            if not isinstance(data, dict):
                raise ConfigError("(top level)", type(data).__name__, "a mapping with keys name, g, uav, arm")
            spec = validate(PlatformSpec, data)
            return cls(spec, base_dir=p.parent, source=str(p))
        except ConfigError as exc:
            raise renamed(exc, lambda f: f"{p.name}: {f}") from None

    @classmethod
    def from_data(cls, data: dict, *, base_dir: Path | None = None) -> "Platform":
        return cls(validate(PlatformSpec, data), base_dir=base_dir)

    @property
    def total_mass(self) -> float:
        """UAV plus the moving arm [kg]."""
        return self.uav.mass + (0.0 if self.arm is None else self.arm.moving_mass)

    def hover_thrusts(self) -> np.ndarray:
        """Rotor thrusts that hold the whole platform (arm at home) level: least-norm solution [N]."""
        w = self.static_hover_wrench()
        rows = self.uav.wrench_rows
        return np.linalg.pinv(self.uav.B[rows]) @ w[rows]

    def allocator(self, *, compiled: bool = False, priority: str = "yaw_last"):
        """The rotor allocator of this platform, regularised toward its hover thrusts (``compiled``: its
        kernel, for the compiled engine; ``priority``: its priority order, ``sim.allocation_priority``)."""
        from ..controllers.allocation import Allocator

        return Allocator(self.uav, hover_thrusts=self.hover_thrusts(), compiled=compiled, priority=priority)

    def static_hover_wrench(self, q: np.ndarray | None = None) -> np.ndarray:
        """Body wrench ``[f; M]`` (6,) whose force is the total weight through the system CoM."""
        W = self.total_mass * self.g
        c = self.system_com_B(q)
        f = np.array([0.0, 0.0, W])
        return np.concatenate([f, np.cross(c, f)])

    def system_com_B(self, q: np.ndarray | None = None) -> np.ndarray:
        """Centre of mass of UAV + arm in the body frame [m] (UAV CoM is the origin)."""
        if self.arm is None:
            return np.zeros(3)
        q = self.arm.q_home if q is None else q
        pin.centerOfMass(self.arm.model, self.arm.data, q)
        m_arm = self.arm.moving_mass
        return m_arm * self.arm.data.com[0] / self.total_mass

    def hover_allocation(self):
        """The allocator's thrusts for :meth:`static_hover_wrench` (least squares within the thrust
        limits) and what they leave unallocated: an :class:`~aeroarm.controllers.allocation.Allocation`."""
        return self.allocator().solve(self.static_hover_wrench())

    def _check_hover(self) -> None:
        """Refuse a layout whose best thrusts within limits leave part of the hover wrench unproduced.

        The residual of the bounded least-squares hover solution decides, on every commanded axis
        (a pseudo-inverse alone can be inside the limits and still miss the demand: a 3-rotor ring,
        rotors that all spin the same way). Tolerance: the allocator's saturation threshold, so a
        platform that passes hovers unsaturated.
        """
        from ..controllers.allocation import SATURATION_FRACTION

        uav = self.uav
        W = self.total_mass * self.g
        al = self.allocator()
        sol = al.solve(self.static_hover_wrench())
        left = [k for k in uav.wrench_rows if abs(sol.unallocated[k]) > SATURATION_FRACTION * al.w_ref[k]]
        if left:
            from .multirotor import WRENCH_AXES

            missed = ", ".join(f"{WRENCH_AXES[k]} {sol.unallocated[k]:+.3g} {'N' if k < 3 else 'N m'}"
                               for k in left)
            raise ConfigError(
                "uav.rotors",
                f"{uav.n_rotors} rotors, {uav.describe_axes()}, "
                f"max total thrust {float(np.sum(uav.T_max * uav.axes[:, 2])):.2f} N",
                f"a rotor layout that can hover the platform's weight {W:.2f} N ({self.total_mass:.3f} kg) "
                f"with zero moment; the best thrusts within limits leave {missed} unallocated",
            )

    def require_controllable(self, controller: str | None = None) -> None:
        """Refuse a layout that cannot control the wrench axes the UAV feedback law needs.

        The under-actuated law (``asmc``, ``ndobc``, ``geometric``, ``pid`` on an under-actuated
        layout) commands ``f_z`` and the three moments; the fully actuated law all six (a fully
        actuated layout controls them by definition). ``controller``: the name of ``controller.uav``
        in the message; ``None``: every UAV feedback controller.
        """
        from .multirotor import WRENCH_AXES

        uav = self.uav
        missing = uav.missing_axes()
        if not missing:
            return
        needed = ", ".join(WRENCH_AXES[k] for k in uav.needed_axes)
        who = "every UAV feedback controller" if controller is None else f"the UAV controller {controller!r}"
        raise ConfigError(
            "uav.rotors",
            f"{uav.n_rotors} rotors, {uav.describe_axes()}",
            f"a rotor layout that controls {needed}, which {who} needs to hold its attitude "
            f"({', '.join(missing)} not controllable; only controller.uav = open_loop runs without them)",
        )

    # -- Pinocchio models -----------------------------------------------------------------------
    def coupled_model(self) -> tuple[pin.Model, ArmInfo | None]:
        """Floating-base model (spec Part 1 C.3): free-flyer root = UAV (m, J) at its CoM, FLU axes."""
        model = pin.Model()
        model.name = self.spec.name
        root = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "uav_root")
        model.appendBodyToJoint(root, pin.Inertia(self.uav.mass, np.zeros(3), self.uav.J), pin.SE3.Identity())
        model.addFrame(pin.Frame("uav", root, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
        info = None
        if self.spec.arm is not None:
            model, info = attach_arm(model, self.spec.arm, root, base_dir=self.base_dir)
        model.gravity = pin.Motion(np.array([0.0, 0.0, -self.g]), np.zeros(3))
        return model, info


def check_urdf_tree(urdf: str | Path, base_dir: Path | None) -> None:
    """Refuse a URDF whose joints form a cycle (each naming the links of the cycle), before the URDF
    parser sees it (which answers only "not a valid tree"). A file that is not XML is left to the parser."""
    import xml.etree.ElementTree as ET

    path = Path(urdf)
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError):
        return
    children: dict[str, list[str]] = {}
    for joint in root.iter("joint"):
        p, c = joint.find("parent"), joint.find("child")
        if p is not None and c is not None and p.get("link") and c.get("link"):
            children.setdefault(p.get("link"), []).append(c.get("link"))
    done: set[str] = set()
    for start in children:  # depth-first walk along parent -> child; a link met again on the path closes a cycle
        path, stack = [], [(start, iter(children.get(start, ())))]
        if start in done:
            continue
        path.append(start)
        while stack:
            link, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                stack.pop()
                path.pop()
                done.add(link)
            elif nxt in path:
                loop = " -> ".join(path[path.index(nxt):] + [nxt])
                raise ConfigError("arm.urdf", str(urdf), f"a tree of links (its joints form a cycle: {loop})")
            elif nxt not in done:
                path.append(nxt)
                stack.append((nxt, iter(children.get(nxt, ()))))


def preset_names() -> dict[str, str]:
    """Every preset: full name (the file's stem and ``name``) -> its short name."""
    return {Path(f).stem: short for short, f in sorted(PRESETS.items(), key=lambda kv: kv[1])}


def preset_path(name: str | Path) -> Path | None:
    """The file of a preset given by its short or full name (``octo``, ``octo_s1000``); None otherwise."""
    name = str(name)
    if name in PRESETS:
        return PRESET_DIR / PRESETS[name]
    if name in preset_names():
        return PRESET_DIR / f"{name}.yaml"
    return None


def preset_list() -> str:
    """The presets in words, for messages: ``hexa_tilted (hexa), octo_s1000 (octo)``."""
    return ", ".join(f"{full} ({short})" for full, short in preset_names().items())


def resolve_platform_path(path: str | Path) -> Path:
    return preset_path(path) or Path(path)


def did_you_mean(name: str, choices) -> str:
    """``; did you mean 'x'?`` for the choice closest to a mistyped ``name`` (difflib), or nothing."""
    import difflib

    close = difflib.get_close_matches(str(name), list(choices), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def missing_platform(field: str, name: str | Path) -> ConfigError:
    """A platform that is neither a file nor a preset, naming the presets (and the closest of them)."""
    names = [n for full, short in preset_names().items() for n in (full, short)]
    return ConfigError(field, str(name), f"an existing platform YAML file (no such file) or a preset "
                                         f"({preset_list()}; aeroarm presets list)"
                                         f"{did_you_mean(Path(str(name)).stem, names)}")
