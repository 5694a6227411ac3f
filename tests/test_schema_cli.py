"""``aeroarm schema``, the generated reference page, ``aeroarm scenario init`` and ``aeroarm gains show``."""

import copy
import json
from pathlib import Path

import jsonschema
import pytest
import yaml

from aeroarm.cli import main
from aeroarm.config import validate
from aeroarm.errors import ConfigError
from aeroarm.models.platform import PRESET_DIR
from aeroarm.models.schema import PlatformSpec
from aeroarm.scenarios.build import LIBRARY_DIR
from aeroarm.scenarios.schema import ScenarioSpec
from aeroarm.schemas import field_notes, platform_schema, scenario_schema, split_unit

PAGE_DIR = Path(__file__).resolve().parents[1] / "docs"


def _validator(schema):
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def _library():
    files = sorted(LIBRARY_DIR.glob("*.yaml"))
    assert len(files) >= 5
    return [(f.name, yaml.safe_load(f.read_text(encoding="utf-8"))) for f in files]


def _presets():
    files = sorted(PRESET_DIR.glob("*.yaml"))
    assert len(files) >= 2
    return [(f.name, yaml.safe_load(f.read_text(encoding="utf-8"))) for f in files]


# -- aeroarm schema ----------------------------------------------------------------------------------------


def test_schema_command_prints_and_writes_a_valid_json_schema(tmp_path, capsys):
    for kind in ("platform", "scenario"):
        assert main(["schema", kind]) == 0
        printed = json.loads(capsys.readouterr().out)
        _validator(printed)
        assert printed["$schema"].endswith("2020-12/schema")
        out = tmp_path / f"{kind}.schema.json"
        assert main(["schema", kind, "--out", str(out)]) == 0
        assert json.loads(out.read_text()) == printed
        capsys.readouterr()
    assert main(["schema", "scenario", "--out", str(tmp_path)]) == 2  # a folder in the way
    assert "--out" in capsys.readouterr().err


def test_schemas_accept_every_library_scenario_and_preset():
    scen, plat = _validator(scenario_schema()), _validator(platform_schema())
    for name, data in _library():
        assert not list(scen.iter_errors(data)), name
    for name, data in _presets():
        assert not list(plat.iter_errors(data)), name
        inline = {"platform": data, "controller": {"uav": "ndobc", "arm": "ndob"}}  # a platform given inline
        assert not list(scen.iter_errors(inline)), name


def _set(d, path, value):
    d = copy.deepcopy(d)
    node = d
    *head, last = path
    for k in head:
        node = node.setdefault(k, {})
    node[last] = value
    return d


SCENARIO_MUTATIONS = [
    (("sim", "dtt"), 0.001),  # unknown key
    (("sim", "plant"), "rigid"),
    (("sim", "dt"), -0.001),
    (("sim", "duration"), "long"),
    (("limits", "tilt_max_deg"), 200.0),
    (("reference",), {"type": "spiral"}),
    (("reference",), {"type": "quintic"}),  # end and duration required
    (("disturbances",), [{"type": "gust", "peak": 3}]),
    (("controller", "uav"), "lqr"),
    (("initial", "position"), [0.0, 0.0]),
    (("seed",), -1),
]


@pytest.mark.parametrize("path,value", SCENARIO_MUTATIONS)
def test_scenario_schema_refuses_what_aeroarm_refuses(path, value):
    base = _library()[0][1]
    bad = _set(base, path, value)
    with pytest.raises(ConfigError):
        validate(ScenarioSpec, bad)
    assert list(_validator(scenario_schema()).iter_errors(bad)), (path, value)


def test_scenario_schema_checks_an_inline_platform_and_the_chosen_controllers_gains():
    from aeroarm.controllers.registry import validate_gains, gains_schema

    v = _validator(scenario_schema())
    octo = yaml.safe_load((PRESET_DIR / "octo_s1000.yaml").read_text())
    bad_platform = {"platform": _set(octo, ("uav", "mass"), -1.0)}
    with pytest.raises(ConfigError):
        validate(PlatformSpec, bad_platform["platform"])
    assert list(v.iter_errors(bad_platform))
    cases = [("uav", "ndobc", {"k11": 4.0}), ("uav", "ndobc", {"k1": -1.0}), ("uav", "pid", {"pos_kp": 3.0}),
             ("uav", "asmc", {"pos_pole": 5.0, "k_v": [1.0, 1.0, 1.0]}), ("arm", "ndob", {"omega_o": 0.0}),
             ("arm", "asmc", {"pole": "fast"}), ("arm", "pd_gravity", {"kp": 1.0})]
    for side, name, gains in cases:
        with pytest.raises(ConfigError):
            validate_gains(gains_schema(side, name), gains, f"controller.{side}_gains")
        doc = {"controller": {side: name, f"{side}_gains": gains}}
        assert list(v.iter_errors(doc)), (side, name, gains)
        # the same gains under another controller are not checked against this one's schema
        other = "geometric" if side == "uav" else "computed_torque"
        assert gains_schema(side, other) is not gains_schema(side, name)
    good = [("uav", "ndobc", {"k1": 3.0, "K_R": [1, 1, 1], "K_omega": [1, 1, 1]}), ("uav", "asmc", {}),
            ("uav", "asmc", {"pos_pole": 4.0}), ("arm", "asmc", {"pole": 10.0}),
            ("arm", "ndob", {"p_q": 10.0})]
    for side, name, gains in good:
        validate_gains(gains_schema(side, name), gains, f"controller.{side}_gains")
        assert not list(v.iter_errors({"controller": {side: name, f"{side}_gains": gains}})), (side, name)


def test_field_notes_come_from_the_models_comments_and_give_units():
    from aeroarm.controllers.ndobc import NDOBCGains
    from aeroarm.scenarios.schema import SimSpec

    notes = field_notes(SimSpec)
    assert notes["dt"] == "s"
    assert notes["engine"].startswith("compiled: the plant step")  # the comment lines above the field
    s = scenario_schema()
    assert s["$defs"]["SimSpec"]["properties"]["dt"]["description"] == "s"
    k2 = s["$defs"]["NDOBCGains"]["properties"]["k2"]["description"]
    assert split_unit(k2) == ("N s/m", "None -> k2_over_m * m")
    assert "omega_n" in field_notes(NDOBCGains)  # inherited from the attitude mixin
    assert split_unit("rad/s, attitude loop natural frequency per axis") == ("rad/s", "attitude loop natural "
                                                                                       "frequency per axis")
    assert split_unit("N/m (per unit e), weight") == ("N/m", "(per unit e), weight")
    assert split_unit("kg m^2/s") == ("kg m^2/s", "")
    for prose in ("damping ratio per axis", "default: the initial position", "A joint past its limit"):
        assert split_unit(prose) == ("", prose)


# -- the reference page ------------------------------------------------------------------------------------


def test_reference_page_is_what_the_schemas_give_now():
    from aeroarm.docs_reference import PAGE, render

    assert PAGE.is_file(), "docs/reference.md is missing: run python -m aeroarm.docs_reference"
    assert PAGE.read_text(encoding="utf-8") == render(), (
        "docs/reference.md differs from the schemas in the code: run python -m aeroarm.docs_reference")


def test_reference_page_lists_every_field_of_every_model():
    from aeroarm.docs_reference import render

    page = render()
    for schema in (platform_schema(), scenario_schema()):
        for name, d in schema["$defs"].items():
            assert f"### {name}\n" in page, name
            section = page.split(f"### {name}\n", 1)[1].split("\n### ", 1)[0]
            for key in d.get("properties", {}):
                assert f"| `{key}` |" in section, (name, key)
    assert "| `dt` | number in (0, 0.1] | `0.001` | s |" in page
    assert "[SimSpec](#def-simspec)" in page and '<a id="def-simspec"></a>' in page
    assert "`controller.uav_gains` (with `uav: ndobc`)" in page
    assert "[reference.md](reference.md)" in (PAGE_DIR / "README.md").read_text()
    assert "docs/reference.md" in (PAGE_DIR.parent / "README.md").read_text()


def test_reference_check_mode_fails_on_a_stale_page(tmp_path, capsys):
    from aeroarm.docs_reference import main as ref_main, render

    page = tmp_path / "reference.md"
    page.write_text(render().replace("| `dt` |", "| `dt_old` |"))
    assert ref_main(["--check", "--out", str(page)]) == 1
    assert "differs" in capsys.readouterr().out
    assert ref_main(["--out", str(page)]) == 0
    assert ref_main(["--check", "--out", str(page)]) == 0


# -- aeroarm scenario init ---------------------------------------------------------------------------------


@pytest.mark.parametrize("platform", ["hexa", "octo"])
def test_scenario_init_writes_a_commented_template_that_runs_as_it_is(platform, tmp_path, capsys):
    from aeroarm.scenarios.build import load_scenario
    from aeroarm.scenarios.schema import InitialSpec, LimitsSpec, SimSpec, UncertaintySpec

    f = tmp_path / "mine.yaml"
    assert main(["scenario", "init", "--platform", platform, "--out", str(f)]) == 0
    text = f.read_text()
    assert text.count("\n#") >= 5 and "  # s\n" in text  # commented, with the units
    spec, _ = load_scenario(f)
    assert spec.platform == platform and spec.controller.uav == "ndobc" and spec.controller.arm == "ndob"
    assert spec.sim == SimSpec() and spec.limits == LimitsSpec() and spec.uncertainty == UncertaintySpec()
    assert not list(_validator(scenario_schema()).iter_errors(yaml.safe_load(text)))
    for model in (SimSpec, LimitsSpec, InitialSpec, UncertaintySpec):  # every key is named, set or not
        for key in model.model_fields:
            assert f"  {key}: " in text or f"  # {key}: " in text, key
    capsys.readouterr()
    assert main(["run", str(f), "--out", str(tmp_path / "run"), "--set", "sim.duration=0.1"]) == 0
    assert "completed" in capsys.readouterr().out


def test_scenario_init_refuses_to_replace_a_file_and_names_a_bad_platform(tmp_path, capsys):
    f = tmp_path / "mine.yaml"
    f.write_text("keep me\n")
    assert main(["scenario", "init", "--out", str(f)]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "a new file" in err and "Traceback" not in err
    assert f.read_text() == "keep me\n"
    assert main(["scenario", "init", "--out", str(tmp_path)]) == 2  # a folder
    capsys.readouterr()
    assert main(["scenario", "init", "--platform", "nope", "--out", str(tmp_path / "n.yaml")]) == 2
    assert "nope" in capsys.readouterr().err and not (tmp_path / "n.yaml").exists()
    assert main(["scenario", "init", "--platform", "octo"]) == 0  # no --out: printed
    assert "platform: octo" in capsys.readouterr().out


def test_scenario_init_names_a_platform_file_relative_to_the_scenario(tmp_path, monkeypatch):
    from aeroarm.scenarios.build import load_and_build

    (tmp_path / "plat").mkdir()
    (tmp_path / "plat" / "mine.yaml").write_text((PRESET_DIR / "octo_s1000.yaml").read_text())
    (tmp_path / "scen").mkdir()
    monkeypatch.chdir(tmp_path)
    assert main(["scenario", "init", "--platform", "plat/mine.yaml", "--out", "scen/s.yaml"]) == 0
    assert yaml.safe_load((tmp_path / "scen" / "s.yaml").read_text())["platform"] == "../plat/mine.yaml"
    monkeypatch.chdir(tmp_path / "plat")  # elsewhere: the path is read against the scenario's folder
    b = load_and_build(tmp_path / "scen" / "s.yaml")
    assert b.platform.arm is not None and b.platform.n_joints == 3


# -- aeroarm gains show ------------------------------------------------------------------------------------


def _rows(text: str, form: str) -> dict[str, list[str]]:
    """The table rows of one gains form in ``gains show`` output: ``{key: cells}``."""
    block = text.split(f"  {form}", 1)[1]
    lines = block.splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip().startswith("key "))
    rows = {}
    for line in lines[start + 2:]:
        if not line.startswith("    ") or not line.strip():
            break
        cells = [c for c in line.strip().split("  ") if c.strip()]
        rows[cells[0].strip()] = [c.strip() for c in cells[1:]]
    return rows


def test_gains_show_lists_every_key_of_every_controller_with_units_and_defaults(capsys):
    from aeroarm.controllers.gains_info import schema_forms
    from aeroarm.controllers.registry import ARM_CONTROLLERS, UAV_CONTROLLERS, gains_schema

    for side, names in (("uav", UAV_CONTROLLERS), ("arm", ARM_CONTROLLERS)):
        for name in names:
            assert main(["gains", "show", f"{side}.{name}"]) == 0
            out = capsys.readouterr().out
            assert out.startswith(f"{name}: {'UAV' if side == 'uav' else 'arm'} controller"), out[:80]
            schema = gains_schema(side, name)
            if schema is None:
                assert "no gains" in out
                continue
            for form in schema_forms(schema):
                rows = _rows(out, form.__name__)
                assert set(rows) == set(form.model_fields), (name, form.__name__)
                rule = form.__doc__.split("\n", 1)[0].replace("``", "")
                assert rule in out  # the rule: the schema's docstring
    assert main(["gains", "show", "ndobc"]) == 0
    rows = _rows(capsys.readouterr().out, "NDOBCGains")
    assert rows["k1"][:2] == ["1/s", "4"] and rows["k2"][:2] == ["N s/m", "-"]
    assert "k2_over_m" in rows["k2"][2]  # the rule of a derived default
    assert main(["gains", "show", "asmc"]) == 0  # a name of both sides: both
    out = capsys.readouterr().out
    assert "asmc: UAV controller" in out and "asmc: arm controller" in out
    assert "ASMCPoles (the default form)" in out and "ArmASMCGains (the other form)" in out


def test_gains_show_refuses_an_unknown_controller_listing_the_names(capsys):
    assert main(["gains", "show", "lqr"]) == 2
    err = capsys.readouterr().err
    assert "controller: got 'lqr'" in err and "ndobc" in err and "computed_torque" in err
    assert "Traceback" not in err and err.count("\n") == 1
    assert main(["gains", "show", "ndobc", "--platform", "nope"]) == 2
    assert "nope" in capsys.readouterr().err


def _light_platform(tmp_path, mass: float, arm: bool = True) -> str:
    data = yaml.safe_load((PRESET_DIR / "octo_s1000.yaml").read_text())
    data["uav"]["mass"] = mass
    if not arm:
        data.pop("arm")
    f = tmp_path / f"octo_{mass:g}{'' if arm else '_no_arm'}.yaml"
    f.write_text(yaml.safe_dump(data))
    return str(f)


def test_gains_show_prints_the_values_the_controllers_derive_for_the_platform(tmp_path, capsys):
    from aeroarm.controllers.gains_info import derived_values, fmt, schema_forms
    from aeroarm.controllers.registry import ARM_CONTROLLERS, UAV_CONTROLLERS, build_controller, gains_schema
    from aeroarm.models.platform import Platform

    heavy, light = "octo", _light_platform(tmp_path, 3.0)
    tables = {}
    for p in (heavy, light):
        assert main(["gains", "show", "ndobc", "--platform", p]) == 0
        out = capsys.readouterr().out
        assert f"for {p} (dt 0.001 s)" in out
        tables[p] = _rows(out, "NDOBCGains")
    # k2's default is a rule of the nominal mass: the column follows the platform
    assert tables[heavy]["k2"][2] != tables[light]["k2"][2]
    ndobc = build_controller("ndobc", "open_loop", platform=Platform.from_file(light), dt=0.001).uav
    assert tables[light]["k2"][2] == fmt(ndobc.P.k2) and tables[light]["K_R"][2] == fmt(ndobc.P.K_R)
    # every key whose default is derived (None) gets the value the controller uses, on both presets
    unused = {"numeric_tau", "k_m"}  # used only with omega_d: numeric, observer: paper
    for preset in ("octo", "hexa"):
        plat = Platform.from_file(preset)
        for side, names in (("uav", UAV_CONTROLLERS), ("arm", ARM_CONTROLLERS)):
            for name in names:
                schema = gains_schema(side, name)
                if schema is None:
                    continue
                values = derived_values(side, name, plat, 0.001)
                for form in schema_forms(schema):
                    for key, info in form.model_fields.items():
                        if key in unused:
                            continue
                        if info.is_required() or info.default is None:
                            assert values.get(key) is not None, (preset, side, name, form.__name__, key)
    assert main(["gains", "show", "asmc", "--platform", "octo"]) == 0  # the explicit gains from the pole rule
    out = capsys.readouterr().out
    asmc = build_controller("asmc", "open_loop", platform=Platform.from_file("octo"), dt=0.001).uav
    assert _rows(out, "ASMCGains (the other form)")["k_v"][2] == fmt(asmc.gains.k_v)
    no_arm = _light_platform(tmp_path, 7.0, arm=False)
    assert main(["gains", "show", "ndob", "--platform", no_arm]) == 0
    assert "(no arm)" in capsys.readouterr().out


def test_gains_show_still_prints_the_table_when_the_platform_refuses_the_defaults(monkeypatch, capsys):
    import aeroarm.controllers.gains_info as gi

    def refuse(side, name, platform, dt):
        raise ConfigError("gains.c", 1.0, "c < 0.0679 (D.4 bound)")

    monkeypatch.setattr(gi, "derived_values", refuse)
    assert main(["gains", "show", "ndobc", "--platform", "octo"]) == 2
    cap = capsys.readouterr()
    rows = _rows(cap.out, "NDOBCGains")
    assert rows["k1"][:3] == ["1/s", "4", "refused"]
    assert "its default gains are refused on octo: gains.c: got 1.0" in cap.out
    assert cap.err == ("aeroarm: error: ndobc with its default gains on octo: gains.c: got 1.0, "
                       "expected c < 0.0679 (D.4 bound)\n")
