"""``aeroarm gains show CONTROLLER [--platform P]``: a controller's gains, their units and defaults, the rule
that makes the derived ones, and the values the controller computes for a platform.

Names, units, defaults and notes come from the gain schema of the registry
(:func:`~aeroarm.controllers.registry.gains_schema`, the notes via :func:`aeroarm.schemas.field_notes`); the
rule is the schema's docstring. The values for a platform are read from the controller itself, built by
:func:`~aeroarm.controllers.registry.build_controller` with empty gains (what a scenario without
``uav_gains`` / ``arm_gains`` runs), so they are whatever the controllers compute, never a second copy of
their rules: :data:`_EFFECTIVE` only says where each controller keeps the value of a key.
"""

from __future__ import annotations

import inspect
import math
from typing import Annotated, Any, Callable, Union, get_args, get_origin

import numpy as np
from pydantic import BaseModel

from ..errors import ConfigError
from .registry import ARM_CONTROLLERS, UAV_CONTROLLERS, build_controller, gains_schema, validate_gains

_SIDES = {"uav": UAV_CONTROLLERS, "arm": ARM_CONTROLLERS}


def _attr(path: str) -> Callable[[Any], Any]:
    def get(ctrl):
        obj = ctrl
        for part in path.split("."):
            obj = getattr(obj, part)
        return obj

    return get


def _k_m(ctrl):
    """The paper's observer gain diag(k_m) (``observer: paper``); with ``nominal_inertia`` it is not used."""
    return np.diag(ctrl.P.K_o).copy() if ctrl.gains.observer == "paper" else None


#: Where a controller holds the value it uses for a key of its gains (the key's default may be a rule, or
#: None). A controller keeping its validated gains as ``.gains`` (ASMC after its pole rules) needs none.
_EFFECTIVE: dict[tuple[str, str], dict[str, Callable[[Any], Any]]] = {
    ("uav", "ndobc"): {k: _attr(f"P.{a}") for k, a in (
        ("k1", "k1"), ("k2", "k2"), ("K_dp", "K_dp"), ("beta_p", "beta_p"), ("K_R", "K_R"), ("K_omega", "K_w"),
        ("K_do", "K_do"), ("beta_o", "beta_o"), ("c", "c"))},
    ("uav", "geometric"): {k: _attr(f"P.{a}") for k, a in (("k_x", "kx"), ("k_v", "kv"), ("k_R", "K_R"),
                                                           ("k_Omega", "K_w"))},
    ("arm", "ndob"): {"gamma": _attr("P.gamma"), "gamma_v": _attr("P.gamma_v"), "gamma_p": _attr("P.gamma_p"),
                      "k_m": _k_m, "q_nom": _attr("arm.q_home"), "Delta_m_hat0": _attr("P.Dm0")},
    ("arm", "computed_torque"): {"K_p": _attr("K_p"), "K_v": _attr("K_v")},
    ("arm", "pd_gravity"): {"K_p": _attr("K_p"), "K_v": _attr("K_v"), "q_nom": _attr("arm.q_home")},
    ("arm", "ee_first"): {"K_p": _attr("P.K_p"), "K_d": _attr("P.K_d")},
}


def resolve_names(name: str) -> list[tuple[str, str]]:
    """``[(side, name)]`` for a controller name: ``asmc`` (UAV and arm), ``uav.asmc``, ``ndobc``, ...;
    an unknown name is a :class:`ConfigError` that lists the known ones."""
    side, dot, bare = name.partition(".")
    if dot and side in _SIDES and bare in _SIDES[side]:
        return [(side, bare)]
    found = [(s, name) for s, names in _SIDES.items() if name in names]
    if not found:
        known = "; ".join(f"{s}: {', '.join(n)}" for s, n in _SIDES.items())
        raise ConfigError("controller", name,
                          f"a controller name ({known}; uav.NAME or arm.NAME for one side)")
    return found


def schema_forms(schema: Any) -> list[type[BaseModel]]:
    """The models a gains schema accepts: one, or the members of a union (ASMC: explicit gains or poles)."""
    origin = get_origin(schema)
    if origin is Annotated:
        return schema_forms(get_args(schema)[0])
    if origin is Union:
        return [m for a in get_args(schema) for m in schema_forms(a)]
    if isinstance(schema, type) and issubclass(schema, BaseModel):
        return [schema]
    return []


def derived_values(side: str, name: str, platform, dt: float) -> dict[str, Any] | None:
    """The value of each gain key that the controller ``name`` uses on ``platform`` with its default gains
    (a scenario without ``<side>_gains``); ``None`` when the platform has no arm for an arm controller."""
    if side == "arm" and platform.arm is None:
        return None
    uav, arm = (name, "open_loop") if side == "uav" else ("open_loop", name)
    built = build_controller(uav, arm, platform=platform, dt=dt, uav_gains={}, arm_gains={})
    ctrl = built.uav if side == "uav" else built.arm
    values: dict[str, Any] = {}
    gains = getattr(ctrl, "gains", None)
    if isinstance(gains, BaseModel):
        values.update({k: getattr(gains, k) for k in type(gains).model_fields})
    for key, get in _EFFECTIVE.get((side, name), {}).items():
        values[key] = get(ctrl)
    return values


def fmt(v: Any) -> str:
    """A value, short: 4 significant digits, arrays as lists, ``-`` for none."""
    if v is None:
        return "-"
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v)).lower()
    if isinstance(v, (int, float, np.integer, np.floating)):
        x = float(v)
        return f"{x:.4g}" if math.isfinite(x) else str(x)
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(fmt(x) for x in np.asarray(v, dtype=object).ravel().tolist()) + "]"
    return str(v)


def _plain(doc: str) -> str:
    import re

    doc = re.sub(r":(?:class|func|meth|mod|data|attr):`~?([^`]+)`", lambda m: m.group(1).split(".")[-1], doc)
    return doc.replace("``", "")


def _table(rows: list[list[str]], head: list[str]) -> list[str]:
    widths = [max(len(r[i]) for r in rows + [head]) for i in range(len(head))]
    widths[-1] = 0  # the note runs on
    line = lambda r: "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip()  # noqa: E731
    rule = line(["-" * len(h) for h in head])
    return [line(head), rule] + [line(r) for r in rows]


def show(name: str, platform: str | None = None, dt: float | None = None) -> tuple[str, list[ConfigError]]:
    """The text of ``aeroarm gains show NAME [--platform P]``, and the errors of the controllers that refuse
    their default gains on that platform (their tables are printed all the same, marked ``refused``)."""
    from ..models.platform import Platform
    from ..scenarios.schema import SimSpec
    from ..schemas import field_notes, split_unit

    pairs = resolve_names(name)
    plat = Platform.from_file(platform) if platform is not None else None
    if dt is None:
        dt = 1.0 / SimSpec().ctrl_rate  # the default control period
    out: list[str] = []
    refused: list[ConfigError] = []
    for side, ctrl_name in pairs:
        schema = gains_schema(side, ctrl_name)
        what = "UAV" if side == "uav" else "arm"
        out.append(f"{ctrl_name}: {what} controller (controller.{side}: {ctrl_name}; its gains go under "
                   f"controller.{side}_gains)")
        if schema is None:
            out += ["  no gains: a scripted command (controller.open_loop: wrench, tau, script or csv)", ""]
            continue
        values = None
        problem = None
        if plat is not None:
            try:
                values = derived_values(side, ctrl_name, plat, dt)
            except ConfigError as exc:  # the defaults do not suit this platform: say so, show the rest
                problem = ConfigError(f"{ctrl_name} with its default gains on {platform}: {exc.field}", exc.value,
                                      exc.expected)
                refused.append(problem)
        forms = schema_forms(schema)
        empty = type(validate_gains(schema, {}, f"controller.{side}_gains"))  # the form empty gains take
        forms.sort(key=lambda f: f is not empty)
        if len(forms) > 1:
            out.append(f"  {len(forms)} forms: a scenario gives the keys of one; empty gains take the first")
        for form in forms:
            notes = field_notes(form)
            doc = _plain(inspect.cleandoc(form.__doc__ or ""))
            out.append("")
            label = "" if len(forms) == 1 else " (the default form)" if form is empty else " (the other form)"
            out.append(f"  {form.__name__}{label}")
            out += ["    " + line if line else "" for line in doc.splitlines()]
            head = ["key", "unit", "default"]
            if plat is not None:
                head.append(f"for {platform} (dt {dt:g} s)")
            head.append("note")
            rows = []
            for key, info in form.model_fields.items():
                unit, note = split_unit(notes.get(key, ""))
                default = ("required" if info.is_required()
                           else fmt(info.get_default(call_default_factory=True)))
                row = [key, unit or "-", default]
                if plat is not None:
                    if problem is not None:
                        row.append("refused")
                    elif values is None:
                        row.append("(no arm)")
                    else:
                        row.append(fmt(values[key]) if key in values else default)
                row.append(note)
                rows.append(row)
            out += ["    " + r for r in _table(rows, head)]
        if problem is not None:
            out.append(f"  its default gains are refused on {platform}: {problem.field.split(': ', 1)[1]}: "
                       f"got {problem.value!r}, expected {problem.expected}")
        elif plat is not None and values is not None:
            out.append(f"  (the values for {platform}: what the controller computes with empty "
                       f"controller.{side}_gains, on the platform's nominal model)")
        out.append("")
    return "\n".join(out).rstrip() + "\n", refused
