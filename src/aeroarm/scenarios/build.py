"""From a scenario file to objects, a run, and its files (``log.parquet``, ``scenario.yaml``,
``summary.json``)."""

from __future__ import annotations

import copy
import math
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .. import __version__, _jit
from ..config import parse_yaml_value, read_yaml, tagged_member_keys, validate
from ..controllers.actuators import Actuators
from ..controllers.open_loop import OpenLoop, read_script_csv
from ..controllers.registry import build_controller
from ..disturbances.schema import build_disturbances
from ..errors import AeroarmWarning, ConfigError, config_errors, renamed
from ..geometry import euler_zyx_to_R
from ..metrics.ee import ee_target_from_references
from ..models.platform import (Platform, did_you_mean, missing_platform, preset_list, preset_names, preset_path,
                               resolve_platform_path)
from ..models.schema import PlatformSpec
from ..plants.base import PlantState
from ..plants.coupled import CoupledPlant
from ..plants.decoupled import DecoupledPlant
from ..references.library import Helix, Hold, JointHold, JointSine, Quintic
from ..simulation.compiled import check_supported, simulate_compiled
from ..simulation.loop import Limits, SimConfig, simulate
from ..simulation.progress import ProgressLine, rows_every_for
from ..simulation.result import SimResult
from ..simulation.rundir import RunFolderWriter, partial_result
from .schema import ScenarioSpec

LIBRARY_DIR = Path(__file__).resolve().parent / "library"


# -- loading ----------------------------------------------------------------------------------------
def parse_value(text: str, item: str | None = None) -> Any:
    """A ``--set`` value: YAML scalar or list (``2``, ``coupled``, ``[1, 2, 3]``), loaded with the bounds
    of a scenario file (:func:`~aeroarm.config.parse_yaml_value`); ``item`` is the override as written."""
    return parse_yaml_value(text, "--set", text if item is None else item)


@dataclass(frozen=True)
class Unset:
    """An override that removes ``key`` (``aeroarm run --unset KEY``), so that its default applies."""

    key: str

    def __str__(self) -> str:
        return f"--unset {self.key}"


def apply_overrides(data: dict, overrides: list[str | Unset], *, base: Path | None = None) -> dict:
    """Apply ``key.sub=value`` overrides (list items by index: ``disturbances.0.scale=2``). A key under a
    ``platform`` given by name reads that platform (a preset, or a file relative to ``base``) first.

    An override that a later one replaces is refused, never dropped silently: ``--set
    platform.uav.mass=8 --set platform=octo`` (the second replaces the whole platform) and a key set
    twice are errors naming the first (a key under ``platform`` set *after* ``platform`` is fine).

    An :class:`Unset` removes its key (which must be there), so that the default applies (``KEY=~``
    sets YAML null, which is a value of its own: ``t_stop: null`` never stops). Setting a ``type``
    (``reference.type=hold``) switches a tagged mapping to that type: the keys of the old type that
    the new one does not have go, with a warning (:class:`~aeroarm.errors.AeroarmWarning`) naming them.
    """
    data = copy.deepcopy(data)
    done: list[tuple[tuple[str, ...], str, str]] = []  # (key path, option, the override as written), in order
    for item in overrides:
        if isinstance(item, Unset):
            parts = _unset(data, item, base, done)
            done.append((tuple(parts), "--unset", item.key))
            continue
        if "=" not in item:
            raise ConfigError("--set", item, "key=value, e.g. sim.duration=5")
        key, _, raw = item.partition("=")
        parts = key.strip().split(".")
        if not all(parts):
            raise ConfigError("--set", item, "a dotted key such as sim.duration")
        if not raw.strip():
            raise ConfigError("--set", item, "a value after '=' (~ for YAML null; --unset KEY removes a key)")
        node: Any = data
        for i, part in enumerate(parts[:-1]):
            nxt = parts[i + 1]
            if isinstance(node, list):
                idx = _index(part, node, key)
                node = node[idx]
                continue
            if not isinstance(node, dict):
                _not_a_mapping(item, parts[:i], node)
            if part not in node or node[part] is None:
                node[part] = [] if nxt.isdigit() else {}
            elif isinstance(node[part], str) and part == "platform":
                node[part] = read_yaml(_platform_file(node[part], base))
            node = node[part]
        last = parts[-1]
        value = parse_value(raw, item)
        dropped = _switched_type_drops(data, parts, node, value)
        _refuse_lost(done, [tuple(parts)], f"--set {item}")
        _refuse_lost(done, [tuple(parts[:-1]) + (k,) for k in dropped], f"--set {item}", removes=True)
        done.append((tuple(parts), "--set", item))
        if isinstance(node, list):
            node[_index(last, node, key)] = value
        elif isinstance(node, dict):
            if dropped:
                where = ".".join(parts[:-1])
                warnings.warn(AeroarmWarning(
                    f"--set {item}: dropped {', '.join(f'{where}.{k}' for k in dropped)} (keys of type "
                    f"{node.get('type')}, which type {value} does not have)"), stacklevel=2)
                for k in dropped:
                    del node[k]
            node[last] = value
        else:
            _not_a_mapping(item, parts[:-1], node)
    return data


def _switched_type_drops(data: dict, parts: list[str], node: Any, value: Any) -> list[str]:
    """The keys beside ``type`` that switching the tagged mapping ``node`` to the type ``value`` drops:
    those the new type does not have (none when ``parts`` does not end in a tagged union's ``type``)."""
    if parts[-1] != "type" or not isinstance(node, dict) or node.get("type") == value:
        return []
    model, path, root = ScenarioSpec, parts[:-1], data
    if path and path[0] == "platform":
        model, path, root = PlatformSpec, path[1:], data.get("platform")
    keys = tagged_member_keys(model, root, path, value)
    if keys is None:
        return []
    return [k for k in node if k != "type" and k not in keys]


def _unset(data: dict, item: Unset, base: Path | None, done: list) -> list[str]:
    """Remove ``item.key`` from ``data`` (a key of a mapping, or an entry of a list by index)."""
    parts = item.key.strip().split(".")
    if not all(parts):
        raise ConfigError("--unset", item.key, "a dotted key such as sim.duration")
    node: Any = data
    for i, part in enumerate(parts):
        if isinstance(node, dict) and isinstance(node.get(part), str) and part == "platform" and i < len(parts) - 1:
            node[part] = read_yaml(_platform_file(node[part], base))
        where = ".".join(parts[:i]) or "the scenario"
        if isinstance(node, dict) and part in node:
            holder, node = node, node[part]
        elif isinstance(node, list) and part.isdigit() and int(part) < len(node):
            holder, node = node, node[int(part)]
        else:
            has = (f"has {', '.join(map(str, node))}" if isinstance(node, dict) and node else
                   f"has entries 0..{len(node) - 1}" if isinstance(node, list) and node else
                   f"is {node!r:.40}" if not isinstance(node, (dict, list)) else "is empty")
            raise ConfigError("--unset", item.key, f"a key the scenario gives ({where} {has}; a key not given "
                                                   f"has its default already)")
    _refuse_lost(done, [tuple(parts)], str(item), removes=True)
    del holder[int(parts[-1]) if isinstance(holder, list) else parts[-1]]
    return parts


def _refuse_lost(done: list, replaced: list[tuple[str, ...]], later: str, removes: bool = False) -> None:
    """Refuse ``later`` (an override as written, with its option) if it replaces or removes a key path
    that an earlier override in ``done`` (path, option, as written) set or removed: that earlier one
    would be lost (the paths in ``replaced`` are what ``later`` replaces)."""
    for path, option, item in done:
        for r in replaced:
            if path[: len(r)] == r:
                key = ".".join(r)
                how = (f"a key that no later override removes ({later} removes {key}, so this would be lost)"
                       if removes else
                       f"{key} set once ({later} sets it again)" if path == r else
                       f"the keys under {key} set after {key} itself ({later} replaces all of {key}, "
                       f"so this value would be lost)")
                raise ConfigError(option, item, how)


def _not_a_mapping(item: str, path: list[str], node: Any) -> None:
    where = ".".join(path)
    shown = repr(node) if len(repr(node)) <= 40 else repr(node)[:37] + "..."
    raise ConfigError("--set", item, f"a key inside a mapping or list ({where} is {shown}, not a mapping)")


def _index(part: str, node: list, key: str) -> int:
    if not part.isdigit() or int(part) >= len(node):
        raise ConfigError(key, part, f"an index 0..{len(node) - 1}")
    return int(part)


def library_path(name: str) -> Path | None:
    p = LIBRARY_DIR / f"{name}.yaml"
    return p if p.is_file() else None


def library_names() -> list[str]:
    return sorted(f.stem for f in LIBRARY_DIR.glob("*.yaml"))


def missing_scenario(field: str, name: str) -> ConfigError:
    """A scenario that is neither a file nor a library name, naming the library (and its closest name)."""
    return ConfigError(field, str(name), f"an existing scenario file (no such file) or a library scenario "
                                         f"({', '.join(library_names())}){did_you_mean(name, library_names())}")


#: Top-level keys only a scenario has (a platform file has ``uav``, and name, g, arm).
_SCENARIO_ONLY_KEYS = ("platform", "sim", "limits", "initial", "reference", "controller", "disturbances",
                       "uncertainty", "seed")


def platform_or_scenario(source: str, field: str = "file") -> tuple[str, Path]:
    """What ``aeroarm check`` or ``model export`` was given: ``("platform", path)`` for a preset or a
    platform file, ``("scenario", path)`` for a library scenario or a scenario file (a mapping with
    scenario keys and no ``uav``). Neither: a :class:`ConfigError` naming the presets and the library."""
    preset = preset_path(source)
    if preset is not None:
        return "platform", preset
    p = Path(source)
    if not p.exists():
        lib = library_path(str(source))
        if lib is not None:
            return "scenario", lib
        names = [*library_names(), *_preset_choices()]
        raise ConfigError(field, str(source), f"an existing platform or scenario file (no such file), a preset "
                                              f"({preset_list()}) or a library scenario "
                                              f"({', '.join(library_names())}){did_you_mean(p.stem, names)}")
    data = read_yaml(p)
    if isinstance(data, dict) and "uav" not in data and any(k in data for k in _SCENARIO_ONLY_KEYS):
        return "scenario", p
    return "platform", p


def _preset_choices() -> list[str]:
    return [n for full, short in preset_names().items() for n in (full, short)]


def load_scenario(source: str | Path | dict, overrides: list[str] | None = None) -> tuple[ScenarioSpec, Path]:
    """Validate a scenario file (or a library name, or a dict); returns the spec and its folder."""
    if isinstance(source, dict):
        data, base = source, Path.cwd()
    else:
        p = scenario_path(source)
        data, base = read_yaml(p), p.resolve().parent
        if not isinstance(data, dict):
            raise ConfigError(str(p), type(data).__name__, "a mapping of scenario keys")
    if overrides:
        data = apply_overrides(data, overrides, base=base)
    return validate_scenario(data), base


def scenario_path(source: str | Path) -> Path:
    """A scenario file, or the file of a library scenario by name; neither: a :class:`ConfigError`
    (field ``scenario``) naming the library and the closest name."""
    p = Path(source)
    if not p.exists() and library_path(str(source)) is not None:
        p = library_path(str(source))
    if not p.exists():
        raise missing_scenario("scenario", str(source))
    return p


def validate_scenario(data: dict) -> ScenarioSpec:
    """The scenario schema, with every problem of the file reported at once: its own keys, an inline
    platform's keys and the gains against the chosen controllers' gain schemas (the platform and the
    gains are checked again, with what needs the built platform, by :func:`build`)."""
    errors: list[ConfigError] = []
    spec = None
    try:
        spec = validate(ScenarioSpec, data)
    except ConfigError as exc:
        errors.append(exc)
    bad = {e.field for err in errors for e in getattr(err, "errors", [err])}
    platform = data.get("platform")
    if isinstance(platform, dict) and not any(f == "platform" or f.startswith("platform.") for f in bad):
        try:
            validate(PlatformSpec, platform)
        except ConfigError as exc:
            errors.append(renamed(exc, lambda f: f"platform.{f}"))
    controller = data.get("controller")
    if isinstance(controller, dict):
        errors.extend(_gains_errors(controller, bad))
    if errors:
        raise config_errors(errors)
    return spec


def _gains_errors(controller: dict, bad: set[str]) -> list[ConfigError]:
    """``controller.uav_gains`` and ``controller.arm_gains`` against the gain schema of the controller
    each names (when the name itself is valid)."""
    from ..controllers.registry import gains_schema, validate_gains

    errors = []
    for role, default in (("uav", "open_loop"), ("arm", "open_loop")):
        name, gains = controller.get(role, default), controller.get(f"{role}_gains")
        if f"controller.{role}" in bad or f"controller.{role}_gains" in bad or not isinstance(gains, dict):
            continue
        schema = gains_schema(role, name) if isinstance(name, str) else None
        if name == "open_loop" and gains:  # would be ignored: refused, each gain named
            errors.extend(ConfigError(f"controller.{role}_gains.{k}", v, f"no {role} gains: controller.{role} is "
                                      f"open_loop, which takes none (set controller.{role} to the controller "
                                      f"they are for)") for k, v in gains.items())
        elif schema is not None:
            try:
                validate_gains(schema, gains, f"controller.{role}_gains")
            except ConfigError as exc:
                errors.append(exc)
    return errors


#: More plant steps than this in one run (``sim.duration / sim.dt``) are refused unless forced: 10^9
#: steps take days at the loop's rate (about 10^5 steps a second on one core).
MAX_STEPS = 1e9


def check_step_count(sim, force: bool = False) -> None:
    """Refuse an absurd number of plant steps (``sim.duration / sim.dt`` > :data:`MAX_STEPS`) unless ``force``."""
    n = sim.duration / sim.dt
    if n > MAX_STEPS and not force:
        raise ConfigError("sim.dt", sim.dt, f"a plant step giving at most {MAX_STEPS:.0e} steps over sim.duration = "
                                            f"{sim.duration:g} s (it gives {n:.3g}; --force runs it anyway)")


def load_and_build(source, overrides: list[str] | None = None, *, force: bool = False):
    """Load and build; errors name the scenario file. ``force`` lifts the limit on the number of steps."""
    name = "scenario" if isinstance(source, dict) else Path(str(source)).name
    if not isinstance(source, dict):
        scenario_path(source)  # a missing file or a mistyped library name: named as given
    try:
        spec, base = load_scenario(source, overrides)
        check_step_count(spec.sim, force)
        return build(spec, base)
    except ConfigError as exc:
        raise renamed(exc, lambda f: f if f.startswith(name) or f.startswith("--") else f"{name}: {f}") from None


def _platform_file(name: str, base: Path | None) -> Path:
    """The file of ``platform: name``: a preset, a path, or a path relative to the scenario's folder."""
    p = resolve_platform_path(name)
    if not p.is_absolute() and not p.exists() and base is not None:
        p = base / p
    if not p.exists():
        raise missing_platform("platform", name)
    return p


def load_platform(spec: ScenarioSpec, base: Path) -> Platform:
    """The scenario's platform; refused if it cannot hover, or if its rotors cannot control the axes
    the chosen UAV feedback controller needs (:meth:`Platform.require_controllable`)."""
    if isinstance(spec.platform, str):
        p = _platform_file(spec.platform, base)
        try:
            platform = Platform.from_file(p)
            if spec.controller.uav != "open_loop":
                platform.require_controllable(spec.controller.uav)
            return platform
        except ConfigError as exc:  # from_file names the file already
            raise renamed(exc, lambda f: f"platform ({p.name}): {f.removeprefix(f'{p.name}: ')}") from None
    try:
        pspec = validate(PlatformSpec, spec.platform)
        platform = Platform(pspec, base_dir=base)
        if spec.controller.uav != "open_loop":
            platform.require_controllable(spec.controller.uav)
        return platform
    except ConfigError as exc:
        raise renamed(exc, lambda f: f"platform.{f}") from None


# -- building ---------------------------------------------------------------------------------------
@dataclass
class Built:
    spec: ScenarioSpec
    platform: Platform
    plant: Any
    controller: Any
    reference: Any
    actuators: Actuators
    disturbances: list
    initial: PlantState
    sim: SimConfig
    limits: Limits
    base: Path
    plant_platform: Platform  # the truth: the nominal platform scaled by ``uncertainty``


def _joint_values(platform: Platform, values, field: str) -> np.ndarray:
    arm = platform.arm
    n = platform.n_joints
    if len(values) != n:
        raise ConfigError(field, list(values), f"{n} entries (one per joint)")
    unit = arm.spec.angles_in
    types = arm.joint_types
    return np.array([math.radians(v) if (unit == "deg" and types[i] == "revolute") else v
                     for i, v in enumerate(values)], dtype=float)


def scaled_platform(platform: Platform, unc) -> Platform:
    """The plant's platform: masses and inertias of the nominal one times the uncertainty factors."""
    if all(getattr(unc, k) == 1.0 for k in ("uav_mass", "uav_inertia", "arm_mass", "tool_mass")):
        return platform
    d = platform.spec.model_dump(mode="python", warnings=False)

    def scale_body(b, f):
        if b is None:
            return
        b["mass"] = b["mass"] * f
        I = b.get("inertia", 0.0)
        b["inertia"] = (np.asarray(I, dtype=float) * f).tolist() if not np.isscalar(I) else I * f

    d["uav"]["mass"] *= unc.uav_mass
    I = np.asarray(d["uav"]["inertia"], dtype=float) * unc.uav_inertia
    d["uav"]["inertia"] = I.tolist()
    if d.get("arm"):
        for b in d["arm"].get("links") or []:
            scale_body(b, unc.arm_mass)
        for b in d["arm"].get("motors") or []:
            scale_body(b, unc.arm_mass)
        scale_body(d["arm"]["tool"].get("body"), unc.tool_mass)
    try:
        return Platform(validate(PlatformSpec, d), base_dir=platform.base_dir, source=platform.source + " (scaled)")
    except ConfigError as exc:
        raise renamed(exc, lambda f: f"uncertainty (scaled platform): {f}") from None


def build(spec: ScenarioSpec, base: Path) -> Built:
    platform = load_platform(spec, base)
    n = platform.n_joints
    if not n:  # an arm controller or its gains with no arm: refused, not ignored
        errors = [ConfigError(f"controller.arm_gains.{k}", v, "no arm gains: the platform has no arm")
                  for k, v in spec.controller.arm_gains.items()]
        if spec.controller.arm != "open_loop":
            errors.insert(0, ConfigError("controller.arm", spec.controller.arm,
                                         "no arm controller: the platform has no arm (leave controller.arm out, "
                                         "or give a platform with an arm)"))
        if errors:
            raise config_errors(errors)
    sim = spec.sim
    truth = scaled_platform(platform, spec.uncertainty)
    try:
        engine = _jit.resolve_engine(sim.engine)
    except ValueError as exc:
        raise ConfigError("sim.engine", sim.engine, str(exc).split(", ", 1)[-1]) from None
    plant = CoupledPlant(truth, integrator=sim.integrator, engine=engine) if sim.plant == "coupled" else \
        DecoupledPlant(truth, integrator=sim.integrator, reaction=sim.reaction, arm_gravity=sim.arm_gravity,
                       engine=engine)
    ini = spec.initial
    q0 = platform.arm.q_home.copy() if (n and ini.q is None) else (
        _joint_values(platform, ini.q, "initial.q") if n else np.zeros(0))
    if n and ini.q is not None:
        platform.arm.check_in_limits(q0, ini.q, "initial.q")
    qd0 = np.zeros(n) if ini.qd is None else _joint_values(platform, ini.qd, "initial.qd")
    R0 = euler_zyx_to_R(*[math.radians(a) for a in ini.rpy_deg])
    initial = PlantState(np.array(ini.position, float), R0, np.array(ini.velocity, float),
                         np.array(ini.omega, float), q0, qd0)
    reference = _build_reference(spec, platform, initial)
    controller = _build_controller(spec, platform, base, q0)
    disturbances = build_disturbances(spec.disturbances, n)
    simcfg = SimConfig(sim.dt, sim.duration, sim.ctrl_rate, sim.log_rate)
    lim = spec.limits
    limits = Limits(lim.tilt_max_deg, lim.ground_z, lim.position_bound, lim.velocity_bound, lim.rate_bound,
                    lim.joint_rate_bound, **_joint_limits(truth, sim))
    if engine == "compiled":  # a component the compiled loop does not have: refused now, nothing run or written
        check_supported(plant, controller, reference, disturbances)
    return Built(spec, platform, plant, controller, reference, Actuators(truth, sim.actuator_model, compiled=engine == "compiled",
                                                                       priority=allocation_priority(sim, controller)),
                 disturbances, initial, simcfg, limits, base, truth)


def allocation_priority(sim, controller) -> str:
    """``sim.allocation_priority`` resolved: ``auto`` is ``attitude_first`` when the UAV controller runs the
    saturation-aware full pose (``lateral: tilt``, which keeps its lateral demand feasible, so nothing need be
    given up but the lateral force), else spec C.3's ``yaw_last``."""
    if sim.allocation_priority != "auto":
        return sim.allocation_priority
    lateral = getattr(getattr(controller, "uav", None), "lateral", None)
    return "attitude_first" if getattr(lateral, "tilt", False) else "yaw_last"


#: The hard stops' default (``sim.joint_stop_*`` None): ``omega dt`` of each joint's stop on its own inertia.
STOP_OMEGA_DT = 0.2


def _joint_limits(platform: Platform, sim) -> dict:
    """The run-time joint limits of ``Limits`` (floats, SI) from the arm's model, the mode
    ``sim.joint_limits`` and, for ``stop``, each joint's stop stiffness and damping."""
    mode = sim.joint_limits
    if not platform.n_joints:
        return {"joint_limits": mode}
    arm = platform.arm
    lo, hi = arm.position_limits()
    units = [arm.joint_unit(i) for i in range(arm.n)]
    out = {"joint_limits": mode, "q_lower": tuple(lo.tolist()), "q_upper": tuple(hi.tolist()),
           "qd_max": tuple(arm.rate_limits().tolist()), "joint_units": tuple(units)}
    if mode == "stop":  # from the joint's inertia on the arm's fixed base at q_home, unless given
        m_ii = np.diag(arm.H(arm.q_home))
        w = STOP_OMEGA_DT / sim.dt
        k = np.full(arm.n, sim.joint_stop_stiffness) if sim.joint_stop_stiffness is not None else m_ii * w * w
        c = np.full(arm.n, sim.joint_stop_damping) if sim.joint_stop_damping is not None else 2.0 * m_ii * w
        out.update(stop_stiffness=tuple(k.tolist()), stop_damping=tuple(c.tolist()))
    return out


def _check_time_scale(field: str, values, least: float, what: str) -> None:
    """A reference period or duration shorter than ``least`` [s] is refused: the controller could not
    sample it, and one of 1e-300 s made 2 pi / T infinite (a NaN reference in a completed run)."""
    for i, v in enumerate(np.atleast_1d(np.asarray(values, float))):
        if not v >= least:
            where = f"{field}[{i}]" if np.ndim(values) else field
            raise ConfigError(where, float(v), f"at least {least:g} s ({what})")


def _build_reference(spec: ScenarioSpec, platform: Platform, initial: PlantState):
    r = spec.reference
    T_c = 1.0 / spec.sim.ctrl_rate  # s, the control period
    if r.type == "helix":
        _check_time_scale("reference.period", r.period, 2 * T_c, "two control periods: a shorter one cannot be sampled")
        if r.arm_period is not None:
            _check_time_scale("reference.arm_period", r.arm_period, 2 * T_c,
                              "two control periods: a shorter one cannot be sampled")
    if r.type == "quintic":
        _check_time_scale("reference.duration", r.duration, T_c, "one control period")
    n = platform.n_joints
    q_home = platform.arm.q_home if n else np.zeros(0)
    psi = math.radians(r.psi_deg)
    if r.type == "hold":
        qref = q_home if r.q is None else _joint_values(platform, r.q, "reference.q")
        pos = initial.p_W if r.position is None else np.array(r.position, float)
        return Hold(pos, JointHold(qref), psi=psi)
    if r.type == "helix":
        if r.arm_amplitude is not None:
            amp = _joint_values(platform, r.arm_amplitude, "reference.arm_amplitude")
            per = r.arm_period if r.arm_period is not None else [10.0] * n
            if len(per) != n:
                raise ConfigError("reference.arm_period", per, f"{n} entries")
            joints = JointSine(q_home, amp, per)
        else:
            joints = JointHold(q_home)
        return Helix(joints, speed=r.speed, radius=r.radius, period=r.period, origin=initial.p_W, psi=psi)
    return Quintic(JointHold(q_home), start=initial.p_W, end=np.array(r.end, float), duration=r.duration,
                   t0=r.start_time, psi=psi)


def _build_controller(spec: ScenarioSpec, platform: Platform, base: Path, q0: np.ndarray):
    c = spec.controller
    ol = c.open_loop
    n = platform.n_joints
    coupled = spec.sim.plant == "coupled"
    if ol.wrench == "hover":  # at the initial arm configuration
        if coupled:
            w = platform.static_hover_wrench(q0 if n else None)
        else:
            w = np.array([0.0, 0.0, platform.uav.mass * platform.g, 0.0, 0.0, 0.0])
    elif ol.wrench == "zero":
        w = np.zeros(6)
    else:
        w = np.array(ol.wrench, float)
    if ol.tau == "gravity":
        tau = platform.arm.G(q0) if n else np.zeros(0)
    elif ol.tau == "zero":
        tau = np.zeros(n)
    else:
        if len(ol.tau) != n:
            raise ConfigError("controller.open_loop.tau", ol.tau, f"{n} entries (one per joint)")
        tau = np.array(ol.tau, float)
    script = None
    if ol.csv is not None:
        path = Path(ol.csv)
        script = read_script_csv(path if path.is_absolute() else base / path, n)
    elif ol.script is not None:
        for i, row in enumerate(ol.script):
            if len(row) != 7 + n:
                raise ConfigError(f"controller.open_loop.script[{i}]", row, f"{7 + n} numbers (t, wrench, tau)")
        script = np.array(ol.script, float)
        if np.any(np.diff(script[:, 0]) <= 0):
            raise ConfigError("controller.open_loop.script", script[:, 0].tolist(), "strictly increasing times")
    ol = OpenLoop(base_wrench=w, base_tau=tau, script=script, parallel_rotors=not platform.uav.fully_actuated)
    return build_controller(c.uav, c.arm, platform=platform, dt=1.0 / spec.sim.ctrl_rate, uav_gains=c.uav_gains,
                            arm_gains=c.arm_gains, open_loop=ol)


# -- running and files ------------------------------------------------------------------------------
def resolved_dict(spec: ScenarioSpec, platform: Platform) -> dict:
    """The scenario with everything explicit: the platform inlined, version and seed."""
    # warnings=False: pydantic warns on the callable-discriminated rotor union although it
    # serialises it correctly (the round-trip test re-runs the resolved file bit for bit).
    d = spec.model_dump(mode="json", warnings=False)
    pd = platform.spec.model_dump(mode="json", warnings=False)
    if pd.get("arm") and pd["arm"].get("urdf") and platform.base_dir is not None:
        up = Path(pd["arm"]["urdf"])
        if not up.is_absolute():
            pd["arm"]["urdf"] = str((platform.base_dir / up).resolve())
    d["platform"] = pd
    if d["sim"].get("engine") is None:  # the engine the run uses, so that the file re-runs it
        d["sim"]["engine"] = _jit.resolve_engine(None)
    if d["controller"]["open_loop"].get("csv"):
        cp = Path(d["controller"]["open_loop"]["csv"])
        if not cp.is_absolute():
            d["controller"]["open_loop"]["csv"] = str((Path(platform.base_dir or ".") / cp).resolve())
    d["aeroarm_version"] = __version__
    return d


def run_built(b: Built, on_rows=None, rows_every: int = 256) -> SimResult:
    """Run a built scenario on its engine (the whole loop in a kernel, or the Python loop); ``on_rows`` and
    ``rows_every`` are the streaming hook of :func:`~aeroarm.simulation.loop.simulate` (how often it is
    called changes no result)."""
    run = simulate_compiled if b.plant.engine == "compiled" else simulate
    res = run(b.plant, b.controller, b.reference, actuators=b.actuators, initial=b.initial, sim=b.sim,
              limits=b.limits, disturbances=b.disturbances, rng=np.random.default_rng(b.spec.seed), meta=_meta(b),
              on_rows=on_rows, rows_every=rows_every)
    add_ee_target(res, b.platform)
    return res


def add_ee_target(res: SimResult, platform: Platform) -> None:
    """The log's ``ref_ee_x ref_ee_y ref_ee_z``: the end-effector target of spec Part 2 E.2,
    ``p_ee,d = P_d + R_z(psi_d) fk(q_d)`` (docs/scenarios.md), from the logged references and the
    nominal platform's forward kinematics (a log without samples gets none)."""
    if "ref_p_x" not in res.columns:
        return
    p_d = ee_target_from_references(res, platform)
    for i, axis in enumerate("xyz"):
        res.columns[f"ref_ee_{axis}"] = p_d[:, i].copy()
    if "log_groups" in res.meta:
        res.meta["log_groups"]["reference"] += ["ref_ee_x", "ref_ee_y", "ref_ee_z"]


def _meta(b: Built) -> dict:
    return {"scenario": b.spec.name, "seed": b.spec.seed, "plant": b.spec.sim.plant}


def run_to_dir(source, out: str | Path, overrides: list[str] | None = None, *,
               out_field: str = "out", force: bool = False, progress=None) -> tuple[SimResult, dict]:
    """Load, build, run and write ``log.parquet``, ``scenario.yaml`` and ``summary.json`` into ``out``.

    The folder is written as one unit (:class:`~aeroarm.simulation.rundir.RunFolderWriter`):
    ``out`` is checked and locked before the first step, the run goes into ``out.partial`` (its log
    streamed there every few seconds, its summary ``incomplete``) and replaces ``out`` at the end.
    ``out_field`` names ``out`` in errors (the CLI's ``--out``); ``force`` as in :func:`load_and_build`.
    ``progress``, a stream (``sys.stderr``), gets a progress line while the run goes
    (:class:`~aeroarm.simulation.progress.ProgressLine`); it goes nowhere else.
    """
    b = load_and_build(source, overrides, force=force)
    resolved = resolved_dict(b.spec, b.platform)
    with RunFolderWriter(out, field=out_field) as folder:
        t0 = time.perf_counter()
        folder.start(yaml.safe_dump(resolved, sort_keys=False),
                     summarize(partial_result([], np.zeros((0, 0)), _meta(b)), 0.0, b))

        def summary_so_far(res: SimResult) -> dict:
            return summarize(res, time.perf_counter() - t0, b)

        stream = folder.streamer(summary_so_far, _meta(b))
        if progress is None:
            res = run_built(b, on_rows=stream)
        else:
            line = ProgressLine(b.sim.duration, progress)

            def stream_and_show(names, rows):
                stream(names, rows)
                line.on_rows(names, rows)

            line.start()
            try:
                res = run_built(b, on_rows=stream_and_show, rows_every=rows_every_for(b.sim.log_rate))
            finally:
                line.close()
        summary = summarize(res, time.perf_counter() - t0, b)
        folder.commit(res, summary)
    return res, summary


#: Fewest log samples a metric over the run is computed from: a run that ends at t = 0 (0 or 1
#: samples) has nothing to measure, and its metrics are null with this reason, not 0.
MIN_SAMPLES_FOR_METRICS = 2


def summarize(res: SimResult, wall: float, b: Built) -> dict:
    """The ``summary.json`` of a run: status, message, timing and basic metrics.

    Strict JSON: a metric that cannot be computed (too few samples, a non-finite value in the log,
    no rotor thrusts with ``ideal_wrench``) is ``null``, and ``metrics_null_reasons`` says why.
    """
    c = res.columns
    n = int(len(c.get("t", ())))
    metrics: dict = {}
    reasons: dict = {}

    def put(name: str, compute, unavailable: str | None = None) -> None:
        if unavailable is None and n < MIN_SAMPLES_FOR_METRICS:
            unavailable = (f"the log has {n} sample(s) (the run ended at t = {res.t_end:g} s); a metric over "
                           f"the run needs at least {MIN_SAMPLES_FOR_METRICS}")
        if unavailable is None:
            with np.errstate(invalid="ignore"):
                value = float(compute())
            if math.isfinite(value):
                metrics[name] = value
                return
            unavailable = f"not finite ({value}): the log holds NaN or inf values (status {res.status})"
        metrics[name] = None
        reasons[name] = unavailable

    def e_pos():
        return np.sqrt((c["p_x"] - c["ref_p_x"]) ** 2 + (c["p_y"] - c["ref_p_y"]) ** 2
                       + (c["p_z"] - c["ref_p_z"]) ** 2)

    def tilt_deg():  # angle between b3 and e3: cos = 1 - 2 (q_x^2 + q_y^2)
        return np.degrees(np.arccos(np.clip(1 - 2 * (c["quat_x"] ** 2 + c["quat_y"] ** 2), -1, 1)))

    put("position_error_mean_m", lambda: np.mean(e_pos()))
    put("position_error_max_m", lambda: np.max(e_pos()))
    put("position_error_p95_m", lambda: np.percentile(e_pos(), 95))
    put("tilt_max_deg", lambda: np.max(tilt_deg()))

    def e_att():  # the angle of R_d^T R [deg]: R_d the controller's desired attitude, else the reference's
        keys = [f"uav_rpy_d_{i}" for i in (1, 2, 3)]
        rpy_d = [c[k] for k in keys] if all(k in c for k in keys) else [c["ref_roll"], c["ref_pitch"], c["ref_yaw"]]
        q = np.stack([c["quat_w"], c["quat_x"], c["quat_y"], c["quat_z"]], axis=1)
        h = [0.5 * a for a in rpy_d]  # the ZYX quaternion of the desired roll, pitch, yaw
        cr, sr, cp, sp, cy, sy = np.cos(h[0]), np.sin(h[0]), np.cos(h[1]), np.sin(h[1]), np.cos(h[2]), np.sin(h[2])
        qd = np.stack([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                       cr * cp * sy - sr * sp * cy], axis=1)
        return np.degrees(2.0 * np.arccos(np.clip(np.abs(np.sum(q * qd, axis=1)), 0.0, 1.0)))

    put("attitude_error_mean_deg", lambda: np.mean(e_att()))
    put("attitude_error_max_deg", lambda: np.max(e_att()))
    put("saturated_fraction", lambda: np.mean(c["saturated"]))
    rotors = b.spec.sim.actuator_model == "rotors"
    # the largest thrust of one rotor over the run [N] (issue 14's name; ``max_rotor_thrust_N`` before)
    put("max_thrust_N", lambda: np.max([np.max(c[k]) for k in c if k.startswith("T_")]),
        None if rotors else f"actuator_model {b.spec.sim.actuator_model}: no rotor thrusts")

    def e_ee():  # |ee - ref_ee|, the end-effector error against the E.2 target
        return np.sqrt(sum((c[f"ee_{a}"] - c[f"ref_ee_{a}"]) ** 2 for a in "xyz"))

    no_target = None if "ref_ee_x" in c else "the log has no ref_ee_* columns (a run without logged samples)"
    put("ee_error_mean_m", lambda: np.mean(e_ee()), no_target)
    put("ee_error_max_m", lambda: np.max(e_ee()), no_target)
    put("ee_error_p95_m", lambda: np.percentile(e_ee(), 95), no_target)
    n_j = b.platform.n_joints
    put("max_joint_torque_Nm", lambda: np.max([np.max(np.abs(c[f"app_tau_{i + 1}"])) for i in range(n_j)]),
        None if n_j else "the platform has no arm")
    # per joint: logged samples with joint_limit_i = 1 (past a position limit or qd_max since the last one)
    metrics["joint_limit_samples"] = [int(np.count_nonzero(c.get(f"joint_limit_{i + 1}", ())))
                                      for i in range(b.platform.n_joints)]
    summary = {
        "status": res.status,
        "message": res.message,
        "scenario": b.spec.name,
        "seed": b.spec.seed,
        "plant": b.spec.sim.plant,
        "engine": b.plant.engine,
        "actuator_model": b.spec.sim.actuator_model,
        "aeroarm_version": __version__,
        "t_end": res.t_end,
        "samples": n,
        "wall_time_s": round(wall, 4),
        "real_time_factor": round(res.t_end / wall, 3) if wall > 0 else None,
        "metrics": metrics,
        "metrics_null_reasons": reasons,
        "joint_limits": b.spec.sim.joint_limits,
    }
    if wall <= 0:
        summary["real_time_factor_null_reason"] = "no measurable wall time"
    return summary
