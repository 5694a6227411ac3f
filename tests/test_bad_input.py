"""Malformed platform and scenario files: one clear line naming the field, the value and what
was expected; exit code 2; no traceback; nothing half-written."""

import copy
import subprocess
import sys

import pytest
import yaml

from aeroarm.cli import main
from aeroarm.models.platform import PRESET_DIR

from ._urdf import joint, link, robot, serial_urdf, urdf_platform
from ._helpers import set_at as _set

OCTO = yaml.safe_load((PRESET_DIR / "octo_s1000.yaml").read_text())


def platform_with(edit):
    d = copy.deepcopy(OCTO)
    edit(d)
    return d


def _del(path):
    def edit(d):
        node = d
        for k in path[:-1]:
            node = node[k]
        del node[path[-1]]
    return edit


# (case id, edit of the octo preset, substrings the one-line message must contain)
PLATFORM_CASES = [
    ("unknown_key", _set(["uav", "masss"], 7.5), ["uav.masss", "unknown key", "mass"]),
    ("negative_mass", _set(["uav", "mass"], -7.5), ["uav.mass", "-7.5", "greater than 0"]),
    ("zero_mass", _set(["uav", "mass"], 0.0), ["uav.mass", "0.0", "greater than 0"]),
    ("nan_mass", _set(["uav", "mass"], float("nan")), ["uav.mass", "nan", "finite"]),
    ("inertia_not_pd", _set(["uav", "inertia"], [0.36, -0.1, 0.62]), ["uav.inertia", "positive definite"]),
    ("inertia_triangle", _set(["uav", "inertia"], [0.1, 0.1, 0.62]), ["uav.inertia", "triangle inequality"]),
    ("inertia_not_symmetric", _set(["uav", "inertia"], [[0.36, 0.1, 0], [0, 0.36, 0], [0, 0, 0.62]]),
     ["uav.inertia", "symmetric"]),
    ("inertia_wrong_shape", _set(["uav", "inertia"], [0.36, 0.36]), ["uav.inertia"]),
    ("dh_row_wrong_shape", _set(["arm", "dh"], [[0.0, 90.0, 0.0], [0.3, 0, 0, 0], [0.3, 0, 0, 0]]),
     ["arm", "DH row 0", "4 entries", "got 3"]),
    ("links_count", _set(["arm", "links"], [{"mass": 0.1}]), ["arm", "links", "got 1"]),
    ("cannot_hover", _set(["uav", "rotors", "ring", "thrust_max"], 5.0), ["uav.rotors", "hover", "79.14 N"]),
    ("thrust_limits_reversed", _set(["uav", "rotors", "ring", "thrust_min"], 30.0), ["thrust_min < thrust_max"]),
    ("q_home_outside_limits", _set(["arm", "q_home"], [0.0, 120.0, 90.0]), ["q_home[1]", "joint_limits[1]"]),
    ("tau_max_negative", _set(["arm", "tau_max"], [3.0, -7.5, 3.0]), ["arm.tau_max[1]", "-7.5", "greater than 0"]),
    ("tau_max_length", _set(["arm", "tau_max"], [3.0, 7.5]), ["tau_max", "3 entries", "got 2"]),
    ("missing_mass", _del(["uav", "mass"]), ["uav.mass", "required"]),
    ("bad_spin", _set(["uav", "rotors", "ring", "first_spin"], "left"), ["first_spin", "left", "cw"]),
    ("string_for_number", _set(["uav", "mass"], "heavy"), ["uav.mass", "heavy", "valid number"]),
    ("both_dh_and_urdf", _set(["arm", "urdf"], "arm.urdf"), ["exactly one of 'dh'", "'urdf'"]),
    # Massless bodies (issue 12): a load-time error naming the body, never a traceback or a run that diverges.
    ("massless_link_with_inertia", _set(["arm", "links", 2], {"mass": 0.0, "inertia": 1e-3}),
     ["arm.links[2]", "positive mass for a body with inertia", "got mass 0 kg"]),
    ("massless_motor_with_inertia", _set(["arm", "motors", 2], {"link": 2, "mass": 0.0, "inertia": 2.3e-5}),
     ["arm.motors[2]", "positive mass for a body with inertia"]),
    ("massless_tool_with_inertia", _set(["arm", "tool", "body"], {"mass": 0.0, "inertia": 1e-4}),
     ["arm.tool.body", "positive mass for a body with inertia"]),
    ("massless_last_link", lambda d: (_set(["arm", "links", 2], {"mass": 0.0})(d), d["arm"]["tool"].pop("body"),
                                      d["arm"]["motors"].pop(2)),
     ["arm.links[2]", "H(q_home)[2, 2] = 0 kg m^2", "a body that joint 3 moves", "massless"]),
    ("massless_arm", lambda d: (d["arm"].update(links=[{"mass": 0.0}] * 3, motors=d["arm"]["motors"][:1]),
                                d["arm"]["tool"].pop("body")),
     ["arm.links[0]", "a body that joint 1 moves", "every body after it"]),
    ("coaxial_joints_massless_link_between",
     lambda d: d["arm"].update(dh=[[0.0, 0.0, 0.0, 0.0], [0.3, 90.0, 0.0, 0.0], [0.3, 0.0, 0.0, 0.0]],
                               links=[{"mass": 0.0}] + d["arm"]["links"][1:], motors=d["arm"]["motors"][:1] +
                               [{"link": 2, "mass": 0.08}], q_home=[0.0, 0.0, 0.0]),
     ["arm.links[0]", "positive definite H(q_home)", "joints 1, 2 move the same bodies alike"]),
    ("uav_inertia_singular_in_all_but_name", _set(["uav", "inertia"], [0.36, 0.36, 1e-12]),
     ["uav.inertia", "positive definite", "at least 1e-06 of its largest"]),
    ("uav_inertia_zero", _set(["uav", "inertia"], 0.0), ["uav.inertia", "positive moment of inertia"]),
    ("uav_inertia_semidefinite", _set(["uav", "inertia"], [[0.36, 0, 0], [0, 0.36, 0], [0, 0, 0]]),
     ["uav.inertia", "positive definite"]),
]


def run_cli(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("case,edit,needles", PLATFORM_CASES, ids=[c[0] for c in PLATFORM_CASES])
def test_bad_platform_file(case, edit, needles, tmp_path, capsys):
    f = tmp_path / f"{case}.yaml"
    f.write_text(yaml.safe_dump(platform_with(edit)))
    code, out, err = run_cli(["check", str(f)], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"aeroarm: error: {f.name}: ")
    for n in needles:
        assert n in lines[0], (n, lines[0])
    assert "Traceback" not in err and out == ""


def test_missing_file(tmp_path, capsys):
    code, _, err = run_cli(["check", str(tmp_path / "nope.yaml")], capsys)
    assert code == 2 and "nope.yaml" in err and "no such file" in err and len(err.strip().splitlines()) == 1


def test_yaml_syntax_error(tmp_path, capsys):
    f = tmp_path / "broken.yaml"
    f.write_text("uav:\n  mass: [7.5\n  inertia: 1\n")
    code, _, err = run_cli(["check", str(f)], capsys)
    assert code == 2 and "broken.yaml" in err and "valid YAML" in err and "line" in err


def test_duplicate_key(tmp_path, capsys):
    f = tmp_path / "dup.yaml"
    f.write_text((PRESET_DIR / "octo_s1000.yaml").read_text() + "g: 9.81\n")
    code, _, err = run_cli(["check", str(f)], capsys)
    assert code == 2 and "g" in err and "each key once" in err


def test_urdf_that_does_not_parse(tmp_path, capsys):
    (tmp_path / "arm.urdf").write_text("<robot name='x'><link name='a'></robot")
    d = copy.deepcopy(OCTO)
    arm = d["arm"]
    for k in ("dh", "links", "motors"):
        arm.pop(k)
    arm["urdf"] = "arm.urdf"
    f = tmp_path / "urdf_platform.yaml"
    f.write_text(yaml.safe_dump(d))
    code, _, err = run_cli(["check", str(f)], capsys)
    assert code == 2 and "arm.urdf" in err and "URDF" in err and len(err.strip().splitlines()) == 1


def test_missing_urdf(tmp_path, capsys):
    d = copy.deepcopy(OCTO)
    for k in ("dh", "links", "motors"):
        d["arm"].pop(k)
    d["arm"]["urdf"] = "absent.urdf"
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump(d))
    code, _, err = run_cli(["check", str(f)], capsys)
    assert code == 2 and "absent.urdf" in err and "existing URDF" in err


URDF_MASS_CASES = [
    # (case id, the URDF's links after the massless base, substrings of the one-line message)
    ("massless_link_with_inertia", [link("l1"), link("l2", mass=0.0, inertia=(1e-3, 1e-3, 1e-3))],
     ["link 'l2'", "mass 0 kg", "positive mass for a link with inertia"]),
    ("massless_last_link", [link("l1"), link("l2", mass=None)], ["link 'l2'", "a body that joint 2 moves"]),
    ("zero_mass_last_link", [link("l1"), link("l2", mass=0.0, inertia=(0, 0, 0))],
     ["link 'l2'", "H(q_home)[1, 1] = 0 kg m^2"]),
    ("massless_arm", [link("l1", mass=None), link("l2", mass=None)], ["link 'l1'", "a body that joint 1 moves"]),
    ("inertia_triangle", [link("l1"), link("l2", inertia=(1e-4, 1e-4, 5e-4))], ["link 'l2'", "triangle inequality"]),
    ("negative_mass", [link("l1"), link("l2", mass=-0.1)], ["link 'l2'", "mass >= 0"]),
]


@pytest.mark.parametrize("case,links,needles", URDF_MASS_CASES, ids=[c[0] for c in URDF_MASS_CASES])
def test_bad_urdf_masses(case, links, needles, tmp_path, capsys):
    text = robot([link("base", mass=None), *links, joint("j1", "base", "l1", xyz="0 0 0"),
                  joint("j2", "l1", "l2", axis="0 1 0")])
    f = urdf_platform(tmp_path, text, angles_in="rad")
    code, out, err = run_cli(["check", str(f)], capsys)
    assert code == 2 and out == "" and "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"aeroarm: error: {f.name}: arm.urdf (arm.urdf) link "), err
    for n in needles:
        assert n in lines[0], (n, lines[0])


def test_run_with_a_massless_last_link_is_refused_before_it_starts(tmp_path, capsys):
    # Before: the run started and ended "diverged at 0.001 s" with no cause.
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump(platform_with(lambda d: (_set(["arm", "links", 2], {"mass": 0.0})(d),
                                                         d["arm"]["tool"].pop("body"), d["arm"]["motors"].pop(2)))))
    s = tmp_path / "s.yaml"
    s.write_text(yaml.safe_dump({"platform": str(f), "sim": {"duration": 0.05},
                                 "controller": {"uav": "ndobc", "arm": "pd_gravity"}}))
    code, _, err = run_cli(["run", str(s), "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "arm.links[2]" in err and "a body that joint 3 moves" in err
    assert not (tmp_path / "o").exists()


BASE = link("base", mass=None)
BRANCH_CASES = [
    # (case id, the URDF's parts, the link named, the joints named)
    ("two_joints_on_one_link", [BASE, link("l1"), link("l2"), link("l3"), joint("j1", "base", "l1", xyz="0 0 0"),
                                joint("j2", "l1", "l2", axis="0 1 0"), joint("j3", "l1", "l3", axis="1 0 0")],
     "l1", "('j2', 'j3')"),
    ("two_joints_on_the_root", [BASE, link("l1"), link("l2"), joint("j1", "base", "l1", xyz="0 0 0"),
                                joint("j2", "base", "l2", axis="0 1 0")], "base", "('j1', 'j2')"),
    ("branch_through_a_fixed_link", [BASE, link("l1"), link("l1b", 0.05), link("l2"), link("l3"),
                                     joint("j1", "base", "l1", xyz="0 0 0"), joint("f", "l1", "l1b", kind="fixed"),
                                     joint("j2", "l1b", "l2", axis="0 1 0"), joint("j3", "l1", "l3", axis="0 1 0")],
     "l1", "('j2', 'j3')"),
]


@pytest.mark.parametrize("case,parts,at,joints", BRANCH_CASES, ids=[c[0] for c in BRANCH_CASES])
def test_branching_urdf_is_refused_naming_the_link(case, parts, at, joints, tmp_path, capsys):
    f = urdf_platform(tmp_path, robot(parts), angles_in="rad")
    code, out, err = run_cli(["check", str(f)], capsys)
    assert code == 2 and out == "" and "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"aeroarm: error: {f.name}: arm.urdf (arm.urdf) link '{at}': got "), lines[0]
    assert f"moving joints below it {joints}" in lines[0] and "a serial arm" in lines[0]


FIXED_BRANCH = [BASE, link("l1"), link("cam", 0.05), link("l2"), link("tip", mass=None),
                joint("j1", "base", "l1", xyz="0 0 0"), joint("fc", "l1", "cam", kind="fixed"),
                joint("j2", "l1", "l2", axis="0 1 0"), joint("ft", "l2", "tip", kind="fixed")]


def test_fixed_branch_hangs_off_as_part_of_its_link_but_needs_the_ee_named(tmp_path, capsys):
    f = urdf_platform(tmp_path, robot(FIXED_BRANCH), angles_in="rad")
    code, _, err = run_cli(["check", str(f)], capsys)
    assert code == 2 and "arm.urdf_ee_frame: got 'nothing'" in err and "ends in 2 links (cam, tip" in err
    from aeroarm.models.platform import Platform

    p = Platform.from_file(urdf_platform(tmp_path, robot(FIXED_BRANCH), angles_in="rad", urdf_ee_frame="tip"))
    assert p.arm.n == 2 and p.arm.moving_mass == pytest.approx(0.25)  # l1 + the camera on it + l2
    # mount 0.1 m + j2 0.2 m + the fixed tip 0.2 m along x (the camera would be at 0.3 m)
    assert p.arm.fk(p.arm.q_home)[0] == pytest.approx([0.5, 0.0, -0.2])


def test_check_states_the_unit_q_home_is_read_in(tmp_path, capsys):
    f = urdf_platform(tmp_path, serial_urdf(2), q_home=[0.0, 30.0])
    code, out, _ = run_cli(["check", str(f)], capsys)
    assert code == 0
    assert "q_home = [0.0, 30.0] deg as written (arm.angles_in: deg, the default) = [0.    , 0.5236] rad" in out
    assert "arm.angles_in is not set, so q_home, joint_limits and qd_max are read in deg; the URDF's own " \
           "values are in rad" in out
    f = urdf_platform(tmp_path, serial_urdf(2), q_home=[0.0, 0.5], angles_in="rad")
    code, out, _ = run_cli(["check", str(f)], capsys)
    assert code == 0 and "q_home = [0.0, 0.5] rad as written (arm.angles_in: rad) = [0. , 0.5] rad" in out
    assert "is not set" not in out


SCENARIO_CASES = [
    ("unknown_top_key", {"platfrom": "hexa"}, ["platfrom", "unknown key"]),
    ("bad_plant", {"sim": {"plant": "rigid"}}, ["sim.plant", "rigid", "decoupled", "coupled"]),
    ("rate_not_dividing", {"sim": {"dt": 0.001, "ctrl_rate": 300}}, ["ctrl_rate", "whole number"]),
    ("negative_dt", {"sim": {"dt": -0.001}}, ["sim.dt", "-0.001"]),
    ("initial_q_length", {"initial": {"q": [0.0, 0.0]}}, ["initial.q", "3 entries"]),
    ("bad_reference", {"reference": {"type": "spiral"}}, ["reference", "spiral"]),
    ("bad_disturbance", {"disturbances": [{"type": "tornado"}]}, ["disturbances[0]", "tornado"]),
    ("tilt_bound", {"limits": {"tilt_max_deg": 0}}, ["limits.tilt_max_deg", "greater than 0"]),
    ("inline_platform_error", {"platform": {**copy.deepcopy(OCTO), "g": -9.81}}, ["platform.g", "-9.81"]),
    ("open_loop_tau_length", {"controller": {"open_loop": {"tau": [0.0]}}}, ["open_loop.tau", "3 entries"]),
]


@pytest.mark.parametrize("case,data,needles", SCENARIO_CASES, ids=[c[0] for c in SCENARIO_CASES])
def test_bad_scenario_file(case, data, needles, tmp_path, capsys):
    f = tmp_path / f"{case}.yaml"
    f.write_text(yaml.safe_dump({"sim": {"duration": 0.01}, **data}))
    out_dir = tmp_path / "out"
    code, _, err = run_cli(["run", str(f), "--out", str(out_dir)], capsys)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"aeroarm: error: {f.name}: "), err
    for n in needles:
        assert n in lines[0], (n, lines[0])
    assert not out_dir.exists()  # nothing was written


def test_bad_set_override(tmp_path, capsys):
    code, _, err = run_cli(["run", "hover_open_loop", "--out", str(tmp_path / "o"), "--set", "sim.duration"], capsys)
    assert code == 2 and "--set" in err and "key=value" in err


def test_bad_csv_script(tmp_path, capsys):
    (tmp_path / "script.csv").write_text("time,f\n0,1\n")
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"sim": {"duration": 0.01}, "controller": {"open_loop": {"csv": "script.csv"}}}))
    code, _, err = run_cli(["run", str(f), "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "script.csv" in err and "header" in err and "t,f_x,f_y,f_z" in err


def test_error_leaves_previous_outputs_intact(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "hover_open_loop", "--out", str(out), "--set", "sim.duration=0.05"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump({"sim": {"plant": "rigid"}}))
    assert main(["run", str(f), "--out", str(out)]) == 2
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    capsys.readouterr()


def test_cli_process_exit_code_and_no_traceback(tmp_path):
    f = tmp_path / "neg.yaml"
    f.write_text(yaml.safe_dump(platform_with(_set(["uav", "mass"], -1.0))))
    proc = subprocess.run([sys.executable, "-m", "aeroarm.cli", "check", str(f)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip() == "aeroarm: error: neg.yaml: uav.mass: got -1.0, expected greater than 0"


def one_clean_line(code, err):
    lines = err.strip().splitlines()
    return code == 2 and len(lines) == 1 and lines[0].startswith("aeroarm: error: ") and "Traceback" not in err


@pytest.mark.parametrize("item,where", [("name.x.y=1", "name is 'hover_open_loop'"), ("seed.x=1", "seed is 0"),
                                        ("sim.duration.x=1", "sim.duration is 10.0")])
def test_set_under_a_scalar(item, where, tmp_path, capsys):
    code, _, err = run_cli(["run", "hover_open_loop", "--out", str(tmp_path / "o"), "--set", item], capsys)
    assert one_clean_line(code, err), err
    assert f"--set: got '{item}'" in err and where in err and "not a mapping" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("content", [bytes(range(256)) * 4, b"t,f_x\x00\n0,1\n"], ids=["binary", "nul"])
def test_binary_csv_script(content, tmp_path, capsys):
    (tmp_path / "script.csv").write_bytes(content)
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"sim": {"duration": 0.01}, "controller": {"open_loop": {"csv": "script.csv"}}}))
    code, _, err = run_cli(["run", str(f), "--out", str(tmp_path / "o")], capsys)
    assert one_clean_line(code, err), err
    assert "script.csv" in err


@pytest.fixture
def run_folder(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "hover_open_loop", "--out", str(out), "--set", "sim.duration=0.05"]) == 0
    capsys.readouterr()
    return out


@pytest.mark.parametrize("text,needles", [
    ('{"metrics": 5', ["valid JSON"]),
    ("[1, 2]", ["got 'list'", "JSON object"]),
    ('{"t_end": "x"}', ["summary.json: t_end", "got 'x'", "a number"]),
    ('{"samples": 2.5}', ["summary.json: samples", "whole number"]),
    ('{"metrics": {"tilt_max_deg": ["deg"]}}', ["metrics.tilt_max_deg", "a number, a list of numbers or null"]),
    ('{"metrics": []}', ["summary.json: metrics", "JSON object"]),
], ids=["truncated", "list", "t_end_string", "samples_float", "metric_list", "metrics_list"])
def test_report_with_a_malformed_summary(text, needles, run_folder, tmp_path, capsys):
    (run_folder / "summary.json").write_text(text)
    code, _, err = run_cli(["report", str(run_folder), "--out", str(tmp_path / "rep")], capsys)
    assert one_clean_line(code, err), err
    for n in needles:
        assert n in err, (n, err)


def test_report_and_export_out_an_existing_file_or_folder(run_folder, tmp_path, capsys):
    f = tmp_path / "a_file"
    f.write_text("x\n")
    code, _, err = run_cli(["report", str(run_folder), "--out", str(f)], capsys)
    assert one_clean_line(code, err) and "--out" in err and f.read_text() == "x\n", err
    code, _, err = run_cli(["model", "export", "octo", "--out", str(tmp_path)], capsys)
    assert one_clean_line(code, err) and "--out" in err and "existing folder" in err, err


def test_broken_pipe_is_quiet():
    """``aeroarm check octo | head -1``: the reader is gone before the summary is printed."""
    proc = subprocess.Popen([sys.executable, "-m", "aeroarm.cli", "check", "octo"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()  # before the child has imported anything, so its first write meets a closed pipe
    err = proc.stderr.read().decode()
    proc.wait(timeout=120)
    assert err == "" and proc.returncode == 141, (proc.returncode, err)


CYCLE_URDF = """<robot name="loop">
  <link name="a"/><link name="b"/><link name="c"/>
  <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
    <limit effort="5" velocity="2" lower="-1" upper="1"/></joint>
  <joint name="j2" type="revolute"><parent link="b"/><child link="c"/><axis xyz="0 0 1"/>
    <limit effort="5" velocity="2" lower="-1" upper="1"/></joint>
  <joint name="j3" type="revolute"><parent link="c"/><child link="{back}"/><axis xyz="0 0 1"/>
    <limit effort="5" velocity="2" lower="-1" upper="1"/></joint>
</robot>
"""


@pytest.mark.parametrize("back,loop", [("a", "a -> b -> c -> a"), ("b", "b -> c -> b")])
def test_urdf_with_a_cycle(back, loop, tmp_path):
    (tmp_path / "loop.urdf").write_text(CYCLE_URDF.format(back=back))
    d = copy.deepcopy(OCTO)
    for k in ("dh", "links", "motors"):
        d["arm"].pop(k)
    d["arm"]["urdf"] = "loop.urdf"
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump(d))
    proc = subprocess.run([sys.executable, "-m", "aeroarm.cli", "check", str(f)], capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip() == ("aeroarm: error: p.yaml: arm.urdf: got 'loop.urdf', expected a tree of links "
                                   f"(its joints form a cycle: {loop})"), proc.stderr
