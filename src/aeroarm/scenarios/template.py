"""``aeroarm scenario init``: a commented scenario file to start from, which ``aeroarm run`` accepts as it is.

The keys, defaults and comments of ``sim``, ``limits``, ``initial`` and ``uncertainty`` are read from
the schema (:class:`~aeroarm.scenarios.schema.ScenarioSpec` and its field notes), so the template
follows the code; the rest (platform, reference, controllers, an example disturbance) is a choice
for a first run: hold the start point with the paper's controllers (NDOBC for the UAV, the NDOB
controller for the arm).
"""

from __future__ import annotations

import json
import os
import textwrap
from pathlib import Path

from .. import __version__
from ..models.platform import PRESETS, Platform
from ..schemas import field_notes
from .schema import InitialSpec, LimitsSpec, SimSpec, UncertaintySpec


_WIDTH = 100
_YAML_WORDS = ("null", "true", "false", "yes", "no", "on", "off", "y", "n", "~")


def _yaml_value(v) -> str:
    """A value as YAML flow (JSON is YAML; plain words stay unquoted)."""
    if isinstance(v, tuple):
        v = list(v)
    if isinstance(v, str) and v.isidentifier() and v.lower() not in _YAML_WORDS:
        return v
    return json.dumps(v)


def _section(key: str, model, indent: str = "  ") -> list[str]:
    """``key:`` and every field of ``model`` at its default, each with its note; a field whose default is
    ``None`` (derived or absent) is written commented out, so that the file names it without setting it."""
    notes = field_notes(model)
    out = [f"{key}:"]
    for name, info in model.model_fields.items():
        default = info.get_default(call_default_factory=True)
        note = notes.get(name, "")
        line = f"{indent}# {name}: null" if default is None else f"{indent}{name}: {_yaml_value(default)}"
        if note and len(line) + 4 + len(note) > _WIDTH:  # a long note goes above its key
            out += textwrap.wrap(note, _WIDTH, initial_indent=f"{indent}# ", subsequent_indent=f"{indent}# ")
            out.append(line)
        else:
            out.append(line + (f"  # {note}" if note else ""))
    return out


def platform_entry(platform: str, out: str | os.PathLike | None) -> str:
    """How the template names the platform: a preset by its name; a file by its path relative to the
    folder the template is written to (scenario files resolve a platform file against their own folder)."""
    if platform in PRESETS:
        return platform
    p = Path(platform).resolve()
    base = Path(out).resolve().parent if out is not None else Path.cwd()
    return Path(os.path.relpath(p, base)).as_posix()


def scenario_template(platform: str = "hexa", out: str | os.PathLike | None = None) -> str:
    """The text of a commented scenario for ``platform`` (a preset name or a platform file; it is loaded
    and checked, so a bad one is a :class:`~aeroarm.errors.ConfigError` here, not at ``run``)."""
    p = Platform.from_file(platform)
    p.require_controllable("ndobc")
    has_arm = p.arm is not None
    name = Path(out).stem if out is not None else "my_scenario"
    entry = platform_entry(platform, out)
    lines = [
        f"# A scenario for aeroarm {__version__}, written by `aeroarm scenario init --platform {platform}`.",
        f"# Run it:  aeroarm run {out if out is not None else 'THIS_FILE.yaml'} --out runs/{name}",
        "# Every key, its unit and its default: docs/reference.md, or `aeroarm schema scenario`.",
        "# Completion and checks in an editor with the YAML language server: write the schema with",
        "# `aeroarm schema scenario --out scenario.schema.json` and make this the first line:",
        "#   # yaml-language-server: $schema=scenario.schema.json",
        "# Lines commented out below are optional keys, shown at their default (null: derived or none).",
        "",
        f"name: {_yaml_value(name)}",
        "description: " + _yaml_value("Hold the start point with NDOBC (UAV)"
                                      + (" and the NDOB arm controller" if has_arm else "")),
        "seed: 0  # the random seed: the same file and seed give the same log, bit for bit",
        "# platform: a preset (octo, hexa), a platform file relative to this file, or the platform inline",
        f"platform: {_yaml_value(entry)}",
        "",
        *_section("sim", SimSpec),
        "",
        *_section("limits", LimitsSpec),
        "",
        *_section("initial", InitialSpec),
        "",
        "# What the controllers track: type hold, helix or quintic (docs/reference.md lists their keys).",
        "reference:",
        "  type: hold",
        "  # position: [0.0, 0.0, 0.0]  # m, inertial; default: the initial position",
        "  psi_deg: 0.0  # deg, heading",
        "  # q: null  # arm angle unit; default: q_home",
        "# reference:  # the paper's helix instead",
        "#   type: helix",
        "#   speed: 0.4  # m/s",
        "#   radius: 1.5  # m",
        "#   period: 10.0  # s",
        "",
        "controller:",
        "  uav: ndobc  # open_loop, ndobc, asmc, geometric, pid",
        ("  arm: ndob  # open_loop, ndob, asmc, computed_torque, pd_gravity" if has_arm
         else "  arm: open_loop  # this platform has no arm"),
        f"  uav_gains: {{}}  # empty: the defaults (aeroarm gains show ndobc --platform {platform})",
        ("  arm_gains: {}" + (f"  # empty: the defaults (aeroarm gains show ndob --platform {platform})"
                               if has_arm else "")),
        "",
        "# Forces and torques on the platform, each with a type:",
        "# constant, sinusoid, gust, branch, cutting_load.",
        "disturbances: []",
        "# disturbances:",
        "#   - type: gust  # a 1-cos gust on the UAV",
        "#     peak_force: 10.0  # N",
        "#     direction: [2.0, 1.0, 0.0]  # inertial",
        "#     t_start: 8.0  # s",
        "#     duration: 3.0  # s",
        "",
        "# The plant = the nominal platform x these factors; the controllers keep the nominal model.",
        *_section("uncertainty", UncertaintySpec),
    ]
    return "\n".join(lines) + "\n"


def write_template(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to a new file ``path``; an existing file is never replaced (``FileExistsError``)."""
    with open(path, "x", encoding="utf-8") as fh:  # "x": fails if the file exists, even if made meanwhile
        fh.write(text)
