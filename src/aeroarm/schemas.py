"""JSON Schemas of the platform and scenario files (``aeroarm schema``), for editors to complete and check.

The schemas are the pydantic models' own (``model_json_schema()``), so they follow the code. Each
field's description is its ``Field(description=...)`` when it has one, else the comment written beside
it in the model (``dt: ... = 0.001  # s``) and the comment lines right above it, the way Sphinx reads
``#:`` comments: the notes that the code already carries become what an editor shows on hover, with no
second copy to keep in step. A note that starts with a unit (``N s/m; None -> k2_over_m * m``) gives
the field's unit (:func:`split_unit`).

Two things the models leave open are filled in for editors: an inline ``platform:`` mapping is checked
against the platform schema, and ``controller.uav_gains`` / ``arm_gains`` against the gain schema of the
chosen controller (``if uav is ndobc then uav_gains is NDOBCGains``). Constraints that only a model
validator checks (``exactly one of dh or urdf``) stay out of the schema: it accepts at least what aeroarm
accepts, and ``aeroarm run`` / ``check`` give the last word.
"""

from __future__ import annotations

import ast
import copy
import inspect
import re
import textwrap
from functools import lru_cache
from typing import Any

from pydantic import BaseModel, TypeAdapter
from pydantic.json_schema import GenerateJsonSchema

JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"
KINDS = ("platform", "scenario")

# -- field notes from the models' comments -----------------------------------------------------------------


@lru_cache(maxsize=None)
def _class_comments(cls: type) -> dict[str, str]:
    """``{field: note}`` for the fields annotated in ``cls``'s own body: the comment lines right above the
    field (no blank line between) and the comment at the end of its line, joined."""
    try:
        lines, _ = inspect.getsourcelines(cls)
    except (OSError, TypeError):  # no source (a frozen install): the descriptions are simply absent
        return {}
    src = textwrap.dedent("".join(lines))
    body = src.splitlines()
    try:
        tree = ast.parse(src)
    except SyntaxError:
        return {}
    node = tree.body[0]
    out: dict[str, str] = {}
    for stmt in getattr(node, "body", []):
        if not (isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name)):
            continue
        above: list[str] = []
        i = stmt.lineno - 2  # the line above, 0-based
        while i >= 0 and body[i].strip().startswith("#"):
            above.insert(0, body[i].strip().lstrip("#").strip())
            i -= 1
        trailing = _trailing_comment(body[stmt.end_lineno - 1])
        note = " ".join(x for x in above + [trailing] if x)
        if note:
            out[stmt.target.id] = note
    return out


def _trailing_comment(line: str) -> str:
    """The comment at the end of one line of code (a ``#`` outside any string literal)."""
    quote = None
    for i, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
        elif ch == "#":
            text = line[i + 1 :].strip()
            return "" if text.startswith("noqa") else text
    return ""


def field_notes(model: type[BaseModel]) -> dict[str, str]:
    """The note of every field of ``model``: its ``Field(description=...)``, else its comments in the
    class that declares it (the most derived one, as pydantic resolves the field)."""
    out: dict[str, str] = {}
    for name, info in model.model_fields.items():
        if info.description:
            out[name] = info.description
            continue
        for klass in model.__mro__:
            if name in klass.__dict__.get("__annotations__", {}):
                note = _class_comments(klass).get(name)
                if note:
                    out[name] = note
                break
    return out


_UNIT_WORDS = {"m", "s", "kg", "N", "rad", "deg", "Hz", "Pa"}
_UNIT_TOKEN = re.compile(r"^[A-Za-z0-9/^*.()-]+$")


def _is_unit_token(tok: str) -> bool:
    words = re.findall(r"[A-Za-z]+", tok)
    return bool(_UNIT_TOKEN.match(tok)) and bool(words) and all(w in _UNIT_WORDS for w in words)


def split_unit(note: str) -> tuple[str, str]:
    """``(unit, rest)`` of a note that starts with a unit written in SI symbols (``m s kg N rad deg Hz
    Pa``, numbers, ``/ ^ * . ( )``) and ended by a comma, a semicolon, `` (`` or the note's end:
    ``"N s/m; None -> k2_over_m * m"`` -> ``("N s/m", "None -> k2_over_m * m")``, ``"N/(m s)"`` a unit;
    ``("", note)`` when the note does not start with one (``"damping ratio per axis"``)."""
    m = re.match(r"\s*(.*?)(?=[,;]| \(|$)(.*)$", note, re.S)
    head, tail = m.group(1), m.group(2)
    tokens = head.split()
    if tokens and all(_is_unit_token(t) for t in tokens) and head.count("(") == head.count(")"):
        return " ".join(tokens), tail.lstrip(",;").strip()
    return "", note.strip()


# -- the schemas -------------------------------------------------------------------------------------------


class _WithNotes(GenerateJsonSchema):
    """pydantic's generator, with each model field's note as its description (when it has none)."""

    def model_schema(self, schema):
        out = super().model_schema(schema)
        cls = schema.get("cls")
        if isinstance(cls, type) and issubclass(cls, BaseModel):
            notes = field_notes(cls)
            for name, prop in out.get("properties", {}).items():
                if name in notes and "description" not in prop:
                    prop["description"] = notes[name]
        return out


def model_schema(target: Any) -> dict:
    """JSON Schema (2020-12) of a model or an annotated type, with the field notes as descriptions."""
    if isinstance(target, type) and issubclass(target, BaseModel):
        return target.model_json_schema(schema_generator=_WithNotes)
    return TypeAdapter(target).json_schema(schema_generator=_WithNotes)


def _merge_defs(into: dict, other: dict) -> dict:
    """Move ``other``'s ``$defs`` into ``into``'s (one name, one definition); ``other`` without them."""
    other = copy.deepcopy(other)
    defs = into.setdefault("$defs", {})
    for name, d in other.pop("$defs", {}).items():
        if name in defs and defs[name] != d:
            raise RuntimeError(f"two schema definitions named {name}")  # a bug: rename one model
        defs[name] = d
    return other


def _as_def(into: dict, name: str, schema: dict) -> dict:
    """Add ``schema`` (a model's or a union's) to ``into``'s ``$defs`` under ``name``; a ``$ref`` to it."""
    body = _merge_defs(into, schema)
    defs = into["$defs"]
    if set(body) == {"$ref"}:  # a plain model: its definition is already there
        return body
    if name in defs and defs[name] != body:
        raise RuntimeError(f"two schema definitions named {name}")
    defs[name] = body
    return {"$ref": f"#/$defs/{name}"}


def platform_schema() -> dict:
    """JSON Schema of a platform file (:class:`~aeroarm.models.schema.PlatformSpec`)."""
    from .models.schema import PlatformSpec

    s = model_schema(PlatformSpec)
    s["title"] = "aeroarm platform file"
    return {"$schema": JSON_SCHEMA_DIALECT, **s}


def gain_schemas() -> dict[str, dict[str, Any]]:
    """``{"uav": {name: gains schema}, "arm": {...}}`` of every controller with gains in the registry."""
    from .controllers.registry import ARM_CONTROLLERS, UAV_CONTROLLERS, gains_schema

    out: dict[str, dict[str, Any]] = {"uav": {}, "arm": {}}
    for side, names in (("uav", UAV_CONTROLLERS), ("arm", ARM_CONTROLLERS)):
        for name in names:
            g = gains_schema(side, name)
            if g is not None:
                out[side][name] = g
    return out


def scenario_schema() -> dict:
    """JSON Schema of a scenario file (:class:`~aeroarm.scenarios.schema.ScenarioSpec`), with an inline
    platform checked as a platform file and the gains as the chosen controllers' gain schemas."""
    from .models.schema import PlatformSpec
    from .scenarios.schema import ScenarioSpec

    s = model_schema(ScenarioSpec)
    plat = _as_def(s, "PlatformSpec", model_schema(PlatformSpec))
    s["properties"]["platform"]["anyOf"] = [
        {"type": "string",
         "description": "a preset name (octo, hexa) or a platform file, relative to this file"},
        plat,
    ]
    ctrl = s["$defs"]["ControllerSpec"]
    rules = []
    for side, schemas in gain_schemas().items():
        for name, target in schemas.items():
            ref = _as_def(s, _gains_def_name(side, name, target), model_schema(target))
            rules.append({"if": {"properties": {side: {"const": name}}, "required": [side]},
                          "then": {"properties": {f"{side}_gains": ref}}})
    ctrl["allOf"] = rules
    s["title"] = "aeroarm scenario file"
    return {"$schema": JSON_SCHEMA_DIALECT, **s}


def _gains_def_name(side: str, name: str, target: Any) -> str:
    if isinstance(target, type):
        return target.__name__
    return f"{side.capitalize()}{''.join(p.capitalize() for p in name.split('_'))}GainsForm"


def json_schema(kind: str) -> dict:
    """The JSON Schema of ``kind`` (``platform`` or ``scenario``)."""
    from .errors import ConfigError

    if kind == "platform":
        return platform_schema()
    if kind == "scenario":
        return scenario_schema()
    raise ConfigError("schema", kind, f"one of {', '.join(KINDS)}")
