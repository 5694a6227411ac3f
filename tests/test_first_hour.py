"""The first hour of a new user (issue 12): every error of a file at once, preset and scenario names
that agree and are listed, ``check`` and ``model export`` of a scenario file, ``--set`` that never
drops a value silently and can remove a key, and the Python API of the README."""

import copy
import re

import pytest
import yaml

from aeroarm.cli import main
from aeroarm.models.platform import PRESET_DIR

OCTO = yaml.safe_load((PRESET_DIR / "octo_s1000.yaml").read_text())
LINE = re.compile(r"^aeroarm: error: (?P<field>[^:]+(?:: [^:]+)*?): got (?P<value>.+), expected (?P<expected>.+)$")


def run_cli(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def error_lines(err):
    lines = err.strip().splitlines()
    assert "Traceback" not in err
    for line in lines:
        assert LINE.match(line), line  # each line: field, value, expected
    return lines


# -- item: every error of a file at once ------------------------------------------------------------
def test_a_platform_file_with_several_bad_fields_reports_each_on_its_own_line(tmp_path, capsys):
    d = copy.deepcopy(OCTO)
    d["uav"]["mass"] = -1.0
    d["uav"]["masss"] = 7.5
    d["uav"]["rotors"]["ring"]["count"] = "eight"
    d["arm"]["tau_max"] = [3.0, -7.5, 3.0]
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump(d))
    code, out, err = run_cli(["check", str(f)], capsys)
    assert code == 2 and out == ""
    lines = error_lines(err)
    assert lines == [
        "aeroarm: error: bad.yaml: uav.mass: got -1.0, expected greater than 0",
        "aeroarm: error: bad.yaml: uav.rotors.ring.count: got 'eight', expected a valid integer, unable to parse "
        "string as an integer",
        "aeroarm: error: bad.yaml: uav.masss: got 'an unknown key', expected one of the known keys (inertia, "
        "lateral_force_max, mass, rotors)",
        "aeroarm: error: bad.yaml: arm.tau_max[1]: got -7.5, expected greater than 0",
    ]


def test_a_scenario_file_reports_its_own_its_inline_platforms_and_its_gains_errors_at_once(tmp_path, capsys):
    plat = copy.deepcopy(OCTO)
    plat["uav"]["mass"] = 0.0
    data = {"platform": plat, "sim": {"dt": -0.001, "plant": "rigid"},
            "reference": {"type": "helix", "speed": "fast"},
            "disturbances": [{"type": "tornado"}],
            "controller": {"uav": "asmc", "arm": "ndob", "uav_gains": {"k_phii": 1.0}, "arm_gains": {"k_m": "x"}}}
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(data))
    code, _, err = run_cli(["run", str(f), "--out", str(tmp_path / "o")], capsys)
    assert code == 2
    fields = [LINE.match(line)["field"] for line in error_lines(err)]
    assert fields == ["s.yaml: sim.plant", "s.yaml: sim.dt", "s.yaml: reference.speed", "s.yaml: disturbances[0].type",
                      "s.yaml: platform.uav.mass", "s.yaml: controller.uav_gains.k_phii",
                      "s.yaml: controller.arm_gains.k_m"]
    assert "got 'rigid', expected 'decoupled' or 'coupled'" in err and "got 'tornado', expected a known type" in err
    assert not (tmp_path / "o").exists()


def test_a_value_no_member_of_a_union_takes_is_one_line_not_one_per_member(tmp_path, capsys):
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"platform": 5, "controller": {"open_loop": {"wrench": [1, 2, "x", 4, 5, 6]}}}))
    code, _, err = run_cli(["run", str(f), "--out", str(tmp_path / "o")], capsys)
    assert code == 2
    assert error_lines(err) == [
        "aeroarm: error: s.yaml: platform: got 5, expected a valid string",
        "aeroarm: error: s.yaml: controller.open_loop.wrench: got [1, 2, 'x', 4, 5, 6], expected 'hover' or 'zero'",
    ]


def test_a_file_with_very_many_bad_fields_is_bounded(tmp_path, capsys):
    d = copy.deepcopy(OCTO)
    d["uav"].update({f"extra_{i:03d}": i for i in range(120)})
    f = tmp_path / "many.yaml"
    f.write_text(yaml.safe_dump(d))
    code, _, err = run_cli(["check", str(f)], capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 51
    assert lines[-1] == "aeroarm: error: ... and 70 more problems in the same input"


# -- item: presets and scenarios named consistently; check and export take a scenario -----------------
def test_the_name_check_prints_is_a_name_check_takes(capsys):
    code, out, _ = run_cli(["check", "octo"], capsys)
    assert code == 0
    printed = re.match(r"platform (\S+)", out)[1]
    assert printed == "octo_s1000"
    code, out2, err = run_cli(["check", printed], capsys)
    assert code == 0, err
    assert out2 == out


def test_presets_list_names_each_preset_by_both_names(capsys):
    code, out, _ = run_cli(["presets", "list"], capsys)
    assert code == 0
    rows = [line.split()[:2] for line in out.strip().splitlines()]
    assert rows == [["hexa_tilted", "hexa"], ["octo_s1000", "octo"]]
    assert "octorotor" in out and "hexarotor" in out
    for full, short in rows:  # every listed name loads, and both names give the same platform
        assert run_cli(["check", full], capsys)[1] == run_cli(["check", short], capsys)[1]


def test_a_mistyped_scenario_name_lists_the_library(tmp_path, capsys):
    code, _, err = run_cli(["run", "helix_ful_asmc", "--out", str(tmp_path / "o")], capsys)
    assert code == 2
    (line,) = error_lines(err)
    assert line.startswith("aeroarm: error: scenario: got 'helix_ful_asmc', expected an existing scenario file (no "
                           "such file) or a library scenario (helix_full_asmc, helix_full_ndobc, ")
    assert "hover_open_loop" in line and line.endswith("did you mean 'helix_full_asmc'?")
    code, _, err = run_cli(["scenarios", "show", "hover_open_lop"], capsys)
    assert code == 2 and "did you mean 'hover_open_loop'?" in err


def test_a_mistyped_preset_name_lists_the_presets(tmp_path, capsys):
    code, _, err = run_cli(["check", "octo_s100"], capsys)
    assert code == 2
    (line,) = error_lines(err)
    assert line.startswith("aeroarm: error: file: got 'octo_s100', expected an existing platform or scenario "
                           "file (no such file), a preset (hexa_tilted (hexa), octo_s1000 (octo)) or a library "
                           "scenario (helix_full_asmc")
    assert line.endswith("did you mean 'octo_s1000'?")
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"platform": "hexa_tilt", "sim": {"duration": 0.01}}))
    code, _, err = run_cli(["run", str(f), "--out", str(tmp_path / "o")], capsys)
    assert code == 2
    assert error_lines(err) == ["aeroarm: error: s.yaml: platform: got 'hexa_tilt', expected an existing platform "
                                "YAML file (no such file) or a preset (hexa_tilted (hexa), octo_s1000 (octo); "
                                "aeroarm presets list); did you mean 'hexa_tilted'?"]
    code, _, err = run_cli(["run", "hover_open_loop", "--out", str(tmp_path / "o"), "--set", "platform=octa",
                            "--set", "platform.uav.mass=8"], capsys)
    assert code == 2 and "platform: got 'octa'" in err and "did you mean 'octo'?" in err


def test_a_scenario_written_with_a_full_preset_name_runs(tmp_path, capsys):
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"platform": "octo_s1000", "sim": {"duration": 0.01}}))
    code, out, err = run_cli(["run", str(f), "--out", str(tmp_path / "o")], capsys)
    assert code == 0, err


SCENARIO = {"name": "mine", "platform": "octo", "sim": {"duration": 0.5, "plant": "decoupled"},
            "reference": {"type": "hold"}, "controller": {"uav": "asmc", "arm": "ndob"}}


def test_check_takes_a_scenario_file_or_a_library_name(tmp_path, capsys):
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(SCENARIO))
    code, out, err = run_cli(["check", str(f)], capsys)
    assert code == 0, err
    assert out.startswith(f"scenario mine  ({f}): valid\n  plant decoupled, 0.5 s at dt 0.001 s, reference hold, "
                          "controller uav asmc + arm ndob, 0 disturbance(s)\nplatform octo_s1000  (")
    assert run_cli(["check", "octo"], capsys)[1] in out  # the platform's own summary follows
    code, out, _ = run_cli(["check", "hover_open_loop"], capsys)
    assert code == 0 and out.startswith("scenario hover_open_loop  (")
    # checked as a run would build it: a gain that the controller refuses is an error here too
    f.write_text(yaml.safe_dump({**SCENARIO, "controller": {"uav": "asmc", "arm": "ndob", "uav_gains": {"k_phii": 1}}}))
    code, _, err = run_cli(["check", str(f)], capsys)
    assert code == 2 and error_lines(err)[0].startswith("aeroarm: error: s.yaml: controller.uav_gains.k_phii: ")


def test_model_export_takes_a_scenario_file(tmp_path, capsys):
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({**SCENARIO, "platform": "hexa"}))
    a, b = tmp_path / "a.urdf", tmp_path / "b.urdf"
    assert run_cli(["model", "export", str(f), "--out", str(a)], capsys)[0] == 0
    assert run_cli(["model", "export", "hexa", "--out", str(b)], capsys)[0] == 0
    assert a.read_text() == b.read_text()
    assert run_cli(["model", "export", "hover_open_loop", "--out", str(tmp_path / "c.urdf")], capsys)[0] == 0


# -- item: no silent override --------------------------------------------------------------------------
@pytest.mark.parametrize("sets,first,why", [
    (["platform.uav.mass=8", "platform=octo"], "platform.uav.mass=8",
     "expected the keys under platform set after platform itself (--set platform=octo replaces all of platform, "
     "so this value would be lost)"),
    (["sim.duration=0.02", "sim.duration=0.03"], "sim.duration=0.02",
     "expected sim.duration set once (--set sim.duration=0.03 sets it again)"),
    (["reference.position=[0, 0, 1]", "reference={type: hold}"], "reference.position=[0, 0, 1]",
     "replaces all of reference"),
], ids=["ancestor_later", "same_key_twice", "mapping_later"])
def test_a_set_that_a_later_set_replaces_is_refused(sets, first, why, tmp_path, capsys):
    argv = ["run", "hover_open_loop", "--out", str(tmp_path / "o")]
    for s in sets:
        argv += ["--set", s]
    code, _, err = run_cli(argv, capsys)
    assert code == 2 and not (tmp_path / "o").exists()
    (line,) = error_lines(err)
    assert line.startswith(f"aeroarm: error: --set: got '{first}', ") and why in line


def test_a_key_under_the_platform_set_after_the_platform_is_applied(tmp_path, capsys):
    from aeroarm.scenarios.build import load_scenario

    spec, _ = load_scenario("hover_open_loop", ["platform=octo", "platform.uav.mass=8"])
    assert spec.platform["uav"]["mass"] == 8 and spec.platform["name"] == "octo_s1000"


@pytest.mark.parametrize("controller,field", [
    ({"uav": "open_loop", "uav_gains": {"k_phi": 1.0}}, "controller.uav_gains.k_phi"),
    ({"uav": "asmc", "arm": "open_loop", "arm_gains": {"k_m": 1.0}}, "controller.arm_gains.k_m"),
], ids=["uav_open_loop", "arm_open_loop"])
def test_gains_for_a_controller_that_is_not_chosen_are_refused_naming_the_field(controller, field, tmp_path, capsys):
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"sim": {"duration": 0.01}, "platform": "octo", "controller": controller}))
    code, _, err = run_cli(["run", str(f), "--out", str(tmp_path / "o")], capsys)
    assert code == 2
    (line,) = error_lines(err)
    role = field.split(".")[1][:3]
    assert line.startswith(f"aeroarm: error: s.yaml: {field}: got 1.0, expected no {role} gains: controller.{role} "
                           "is open_loop, which takes none")


def test_arm_gains_on_a_platform_without_an_arm_are_refused(tmp_path, capsys):
    plat = copy.deepcopy(OCTO)
    del plat["arm"]
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"sim": {"duration": 0.01}, "platform": plat,
                                 "controller": {"uav": "asmc", "arm": "ndob", "arm_gains": {"omega_o": 30.0}}}))
    code, _, err = run_cli(["run", str(f), "--out", str(tmp_path / "o")], capsys)
    assert code == 2
    assert error_lines(err) == [NO_ARM_CONTROLLER.format(arm="ndob"),
                                "aeroarm: error: s.yaml: controller.arm_gains.omega_o: got 30.0, expected no arm "
                                "gains: the platform has no arm"]


NO_ARM_CONTROLLER = ("aeroarm: error: s.yaml: controller.arm: got '{arm}', expected no arm controller: the platform "
                     "has no arm (leave controller.arm out, or give a platform with an arm)")


@pytest.mark.parametrize("arm", ["ndob", "asmc", "computed_torque", "pd_gravity"])
@pytest.mark.parametrize("command", ["run", "check"])
def test_an_arm_controller_on_a_platform_without_an_arm_is_refused(arm, command, tmp_path, capsys):
    # it used to be ignored silently: the run went on with the UAV controller alone
    plat = copy.deepcopy(OCTO)
    del plat["arm"]
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"sim": {"duration": 0.01}, "platform": plat,
                                 "controller": {"uav": "asmc", "arm": arm}}))
    out = tmp_path / "o"
    code, stdout, err = run_cli([command, str(f)] + (["--out", str(out)] if command == "run" else []), capsys)
    assert code == 2
    assert error_lines(err) == [NO_ARM_CONTROLLER.format(arm=arm)]
    assert stdout == "" and sorted(p.name for p in tmp_path.iterdir()) == ["s.yaml"]  # nothing written


def test_an_open_loop_arm_on_a_platform_without_an_arm_is_accepted(tmp_path, capsys):
    plat = copy.deepcopy(OCTO)
    del plat["arm"]
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"sim": {"duration": 0.01}, "platform": plat,
                                 "controller": {"uav": "asmc", "arm": "open_loop"}}))
    code, _, err = run_cli(["check", str(f)], capsys)
    assert code == 0, err


def test_unknown_gains_are_checked_against_the_chosen_controller(tmp_path, capsys):
    # ndobc's gain 'k_p_att' is no gain of asmc: named as written, with asmc's gains listed
    code, _, err = run_cli(["run", "helix_full_asmc", "--out", str(tmp_path / "o"), "--set",
                            "controller.uav_gains.k_p_att=1"], capsys)
    assert code == 2
    (line,) = error_lines(err)
    assert line.startswith("aeroarm: error: helix_full_asmc: controller.uav_gains.k_p_att: got 'an unknown key', "
                           "expected one of the known keys (att_lambda, att_pole, ")


# -- item: --set can remove a key; switching reference.type works ---------------------------------------
def test_switching_reference_type_by_set_works_and_says_what_it_drops(tmp_path, capsys):
    from aeroarm.references.library import Hold, Quintic
    from aeroarm.scenarios.build import load_and_build

    with pytest.warns(UserWarning, match=r"--set reference.type=hold: dropped reference.speed, reference.radius, "
                                         r"reference.period, reference.arm_amplitude, reference.arm_period"):
        b = load_and_build("helix_full_asmc", ["reference.type=hold"])
    assert isinstance(b.reference, Hold) and b.spec.reference.type == "hold"
    assert b.spec.reference.psi_deg == 0.0  # a key both types have stays
    with pytest.warns(UserWarning):
        b = load_and_build("helix_full_asmc", ["reference.type=quintic", "reference.end=[1, 0, 2]",
                                               "reference.duration=4"])
    assert isinstance(b.reference, Quintic) and b.spec.reference.end == [1.0, 0.0, 2.0]
    # on the command line: the warning is one line on stderr and the run completes
    code, out, err = run_cli(["run", "helix_full_asmc", "--out", str(tmp_path / "o"), "--set", "sim.duration=0.01",
                              "--set", "reference.type=hold"], capsys)
    assert code == 0, err
    assert err.startswith("aeroarm: warning: --set reference.type=hold: dropped reference.speed, ") \
        and len(err.strip().splitlines()) == 1
    saved = yaml.safe_load((tmp_path / "o" / "scenario.yaml").read_text())
    assert saved["reference"]["type"] == "hold" and "speed" not in saved["reference"]


def test_switching_a_disturbance_type_keeps_the_keys_both_types_have(capsys):
    from aeroarm.scenarios.build import load_scenario

    with pytest.warns(UserWarning, match=r"dropped disturbances.0.amplitude, disturbances.0.frequency_hz"):
        spec, _ = load_scenario({"disturbances": [{"type": "sinusoid", "target": "uav_force", "amplitude": [1, 1, 1],
                                                   "frequency_hz": [1, 1, 1], "t_start": 2.0}]},
                                ["disturbances.0.type=gust"])
    d = spec.disturbances[0]
    assert d.type == "gust" and d.t_start == 2.0 and d.target == "uav_force"


def test_a_set_before_the_type_switch_that_drops_it_is_refused(tmp_path, capsys):
    code, _, err = run_cli(["run", "helix_full_asmc", "--out", str(tmp_path / "o"), "--set", "reference.speed=1",
                            "--set", "reference.type=hold"], capsys)
    assert code == 2
    assert error_lines(err) == ["aeroarm: error: --set: got 'reference.speed=1', expected a key that no later override "
                                "removes (--set reference.type=hold removes reference.speed, so this would be lost)"]


def test_unset_removes_a_key_so_its_default_applies(tmp_path, capsys):
    from aeroarm.scenarios.build import Unset, load_scenario

    spec, _ = load_scenario("helix_full_asmc", [Unset("uncertainty"), Unset("disturbances.1"), Unset("sim.plant")])
    assert spec.uncertainty.uav_mass == 1.0 and spec.sim.plant == "coupled"  # the defaults
    assert [d.target for d in spec.disturbances] == ["uav_force", "joint"]
    # on the command line, in order with --set; the resolved scenario shows it
    code, _, err = run_cli(["run", "helix_full_asmc", "--out", str(tmp_path / "o"), "--unset", "disturbances",
                            "--set", "sim.duration=0.01", "--unset", "uncertainty"], capsys)
    assert code == 0, err
    saved = yaml.safe_load((tmp_path / "o" / "scenario.yaml").read_text())
    assert saved["disturbances"] == [] and saved["uncertainty"]["uav_mass"] == 1.0


@pytest.mark.parametrize("argv,line", [
    (["--unset", "sim.duraton"], "aeroarm: error: --unset: got 'sim.duraton', expected a key the scenario gives (sim "
                                 "has plant, actuator_model, dt, duration, ctrl_rate, log_rate, reaction; a key not "
                                 "given has its default already)"),
    (["--unset", "disturbances.3"], "aeroarm: error: --unset: got 'disturbances.3', expected a key the scenario gives "
                                    "(disturbances has entries 0..2; a key not given has its default already)"),
    (["--set", "sim.duration=1", "--unset", "sim"], "aeroarm: error: --set: got 'sim.duration=1', expected a key that "
                                                    "no later override removes (--unset sim removes sim, so this "
                                                    "would be lost)"),
    (["--set", "sim.duration="], "aeroarm: error: --set: got 'sim.duration=', expected a value after '=' (~ for YAML "
                                 "null; --unset KEY removes a key)"),
], ids=["missing_key", "missing_index", "set_then_unset", "empty_value"])
def test_unset_and_empty_values_are_refused_when_they_cannot_mean_what_they_say(argv, line, tmp_path, capsys):
    code, _, err = run_cli(["run", "helix_full_asmc", "--out", str(tmp_path / "o"), *argv], capsys)
    assert code == 2 and error_lines(err) == [line]


def test_tilde_sets_yaml_null_which_is_a_value_of_its_own():
    # t_stop: null means "never stops", t_stop absent means the default 20 s: '=~' is not a removal
    from aeroarm.scenarios.build import Unset, load_scenario

    base = {"disturbances": [{"type": "cutting_load", "t_stop": 18.0}]}
    assert load_scenario(base, ["disturbances.0.t_stop=~"])[0].disturbances[0].t_stop is None
    assert load_scenario(base, [Unset("disturbances.0.t_stop")])[0].disturbances[0].t_stop == 20.0


# -- item: the README's Python API saves a run folder and gives the log as a DataFrame -------------------
def _readme_python_block() -> str:
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    section = text.split("\n## Python\n", 1)[1].split("\n## ", 1)[0]
    return section.split("```python\n", 1)[1].split("```", 1)[0]


def test_the_readme_python_example_saves_a_run_folder_and_makes_a_dataframe(tmp_path, monkeypatch):
    """Runs the README's Python block as written (with 0.05 s runs). pandas is not a dependency of aeroarm,
    so a stand-in module records what ``pd.DataFrame`` is given: it must be a table's worth of columns."""
    import builtins
    import types

    import numpy as np

    from aeroarm.simulation.result import SimResult

    made = []

    def data_frame(data):
        assert isinstance(data, dict) and data
        lengths = {len(np.asarray(v)) for v in data.values()}
        assert len(lengths) == 1 and all(np.asarray(v).ndim == 1 for v in data.values())
        made.append(data)
        return data

    stand_in = types.SimpleNamespace(DataFrame=data_frame)

    def imports(name, *args, **kwargs):  # the stand-in for the block's own 'import pandas' only
        return stand_in if name == "pandas" else builtins.__import__(name, *args, **kwargs)

    monkeypatch.chdir(tmp_path)
    code = _readme_python_block().replace('"sim.duration=2"', '"sim.duration=0.05"')
    assert "run_to_dir(" in code and "pd.DataFrame(" in code
    scope: dict = {"__builtins__": {**vars(builtins), "__import__": imports}}
    exec(compile(code, "README.md (Python)", "exec"), scope)
    folder = tmp_path / "runs" / "hover"
    assert sorted(p.name for p in folder.iterdir()) == ["log.parquet", "scenario.yaml", "summary.json"]
    assert scope["summary"]["status"] == "completed" and scope["run"].summary == scope["summary"]
    assert made and set(made[0]) == set(SimResult.load_parquet(folder / "log.parquet").columns)
    assert len(made[0]["t"]) == scope["summary"]["samples"] > 1
