"""What one YAML file may stand for is bounded (aliases expanded), and every error message is bounded:
a "billion laughs" file is refused at once with exit 2, never expanded by validation, by a message or
by the resolved-scenario writer."""

import subprocess
import sys
import time

import pytest

from aeroarm.cli import main
from aeroarm.config import YAML_MAX_DEPTH, YAML_MAX_VALUES, read_yaml
from aeroarm.errors import ConfigError, short_repr


def laughs(levels: int = 9, indent: str = "    ") -> str:
    """``levels`` lines of nine aliases each: the last anchor stands for 9^levels strings."""
    lines = [f'{indent}a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    lines += [f"{indent}a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


def _scenario(uav: str, gains: str) -> str:
    return f"name: laughs\nsim: {{duration: 0.02}}\ncontroller:\n  uav: {uav}\n  uav_gains:\n{gains}"


@pytest.mark.parametrize("uav,gains", [
    ("ndobc", laughs() + "    c: *a8\n"),  # a known gain given 9^9 strings: its message used to build the whole repr
    ("open_loop", laughs()),  # never validated: the resolved-scenario writer used to expand it (3.4 GB)
])
def test_billion_laughs_is_refused_at_once(tmp_path, uav, gains):
    f = tmp_path / "laughs.yaml"
    f.write_text(_scenario(uav, gains))
    out = tmp_path / "run"
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "aeroarm.cli", "run", str(f), "--out", str(out)],
                       capture_output=True, text=True, timeout=60)
    wall = time.perf_counter() - t0
    assert p.returncode == 2, (p.returncode, p.stderr[-2000:])
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr[-2000:]
    assert lines[0].startswith("aeroarm: error: laughs.yaml: controller.uav_gains.a"), lines[0]
    assert f"more than {YAML_MAX_VALUES} values once its aliases (*name) are expanded" in lines[0]
    assert len(lines[0]) < 400 and not out.exists()
    assert wall < 30, wall  # the import and the check; it used to take minutes


def test_a_huge_value_in_a_message_is_not_built_whole():
    # ConfigError of a value standing for 9^9 items, in a subprocess (the old code takes minutes).
    code = ("from aeroarm.errors import ConfigError\nx = ['lol'] * 9\nfor _ in range(8): x = [x] * 9\n"
            "print(len(str(ConfigError('controller.uav_gains.c', x, 'a valid number'))))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30)
    assert p.returncode == 0 and int(p.stdout) < 300, (p.stdout, p.stderr[-2000:])


def test_short_repr_is_repr_when_short_and_bounded_otherwise():
    class Obj:
        def __repr__(self):
            return "Obj()"

    for v in (1, -3, 2.5, float("nan"), "abc", b"x", None, True, [], [1, "a"], (), (1,), (1, 2), {}, {"a": [1, (2,)]},
              set(), {3}, frozenset(), frozenset({4}), Obj(), list(range(30)), "x" * 500, list(range(1000))):
        r = repr(v)
        assert short_repr(v) == (r if len(r) <= 120 else r[:117] + "..."), v
    a = [1]
    a.append(a)
    assert short_repr(a) == repr(a) == "[1, [...]]"
    assert short_repr(10 ** 100000) == "<an integer of about 100000 digits>"  # repr would raise ValueError
    e = ConfigError("k" * 10000, "v" * 10000, "e" * 10000)
    assert len(str(e)) < 1000 and str(e).startswith("kkk") and "..." in str(e)


@pytest.mark.parametrize("text,needles", [
    ("a: &a [*a]\n", ["a[0] (line 1)", "an alias inside the value of its own anchor"]),
    ("a: " + "[" * 100 + "]" * 100 + "\n", [f"values nested more than {YAML_MAX_DEPTH} levels deep"]),
    # nesting through aliases: each anchor one level deeper than the last
    ("".join(f"a{i}: &a{i} [*a{i - 1}]\n" if i else "a0: &a0 [1]\n" for i in range(80)),
     [f"values nested more than {YAML_MAX_DEPTH} levels deep (aliases expanded)"]),
    ("? [1, 2]\n: 3\n", ["line 1", "a list as a key", "a plain key"]),
    ("seed: 1" + "0" * 5000 + "\n", ["line 1", "an integer of 5001 characters", "at most 1000 digits"]),
    ("name: 2001-99-99\n", ["line 1", "'2001-99-99'", "a valid YAML timestamp (month must be in 1..12)"]),
    ("seed: !!float abc\n", ["line 1", "'abc'", "a valid YAML float"]),
    ("seed: !!int abc\n", ["line 1", "'abc'", "a valid YAML int"]),
])
def test_yaml_that_cannot_be_read_as_data_is_a_clean_error(tmp_path, capsys, text, needles):
    f = tmp_path / "s.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError) as exc:
        read_yaml(f)
    assert str(exc.value).startswith("s.yaml: ")
    code = main(["run", str(f), "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    for n in needles:
        assert n in err, (n, err)


def test_a_plain_file_within_the_bounds_loads_as_before(tmp_path):
    # Aliases that stay within the bounds keep working (one gain table shared by two scenarios' keys).
    f = tmp_path / "ok.yaml"
    f.write_text("x: &v [1, 2, 3]\ny: *v\nz: {a: *v}\n" + laughs(5, indent=""))
    d = read_yaml(f)
    assert d["x"] == d["y"] == d["z"]["a"] == [1, 2, 3] and len(d["a4"]) == 9
    assert read_yaml(f) == d


def flow_laughs(levels: int = 9) -> str:
    """:func:`laughs` on one line (a ``--set`` value): the last anchor stands for 9^levels strings."""
    items = ["&a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    items += [f"&a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, levels)]
    return "[" + ", ".join(items) + "]"


@pytest.mark.parametrize("key,value,needles", [
    ("controller.uav_gains.c", flow_laughs(),
     [f"expected at most {YAML_MAX_VALUES} values in one --set value",
      f"(it has more than {YAML_MAX_VALUES} values once its aliases (*name) are expanded)"]),
    ("reference", "[" * 100 + "]" * 100,
     [f"expected at most {YAML_MAX_DEPTH} levels of lists and mappings (it has values nested more than "
      f"{YAML_MAX_DEPTH} levels deep)"]),
    ("reference", "[" * 5000 + "]" * 5000, ["expected a valid YAML value (exceeded maximum nesting depth)"]),
    ("reference", "[&x [*x]]", ["expected aliases (*name) of values that do not contain them"]),
    ("seed", "1" + "0" * 5000, ["expected a number of at most 1000 digits (it has an integer of 5001 characters)"]),
    ("reference", "{type: hold, type: helix}", ["expected each key once (it has a second value for type)"]),
    ("reference", "{type: *undefined}", ["expected a valid YAML value (found undefined alias)"]),
], ids=["laughs", "deep", "deeper_than_libyaml", "self_alias", "huge_int", "key_twice", "undefined_alias"])
def test_a_set_value_is_loaded_with_the_bounds_of_a_file(key, value, needles, tmp_path, capsys):
    # --set values were read by yaml.safe_load: no bounds (a traceback for 5000 levels or 5000 digits),
    # a key given twice silently the last one (the run went on with reference.type helix).
    out = tmp_path / "run"
    code = main(["run", "hover_open_loop", "--out", str(out), "--set", f"{key}={value}"])
    std = capsys.readouterr()
    lines = std.err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "Traceback" not in std.err, std.err[-2000:]
    assert lines[0].startswith(f"aeroarm: error: --set: got '{key}={value[:20]}"), lines[0]
    for n in needles:
        assert n in lines[0], (n, lines[0])
    assert len(lines[0]) < 500 and std.out == "" and not out.exists()


def test_a_set_value_that_is_not_yaml_is_still_its_text():
    from aeroarm.scenarios.build import load_scenario

    spec, _ = load_scenario("hover_open_loop", ["description=a: b: c", "name=x &y", "reference.position=[1, 2, 3]"])
    assert spec.description == "a: b: c" and spec.name == "x &y" and spec.reference.position == [1.0, 2.0, 3.0]


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    from aeroarm.scenarios.build import run_to_dir

    d = tmp_path_factory.mktemp("run") / "hover"
    run_to_dir("hover_open_loop", d, ["sim.duration=0.05", "sim.log_rate=100"])
    return d


@pytest.mark.parametrize("hostile,needles", [
    # the platform of a run folder given 9^9 strings (refused whole, not only where it is read)
    (lambda text: laughs(indent="") + text.replace("platform:\n", "platform:\n  junk: *a8\n", 1),
     [f"more than {YAML_MAX_VALUES} values once its aliases (*name) are expanded"]),
    # deeper than libyaml: a RecursionError in the report (exit 3) before
    (lambda text: text.replace("platform:\n", "platform:\n  junk: " + "[" * 100_000 + "]" * 100_000 + "\n", 1),
     ["exceeded maximum nesting depth", "expected valid YAML"]),
    (lambda text: text.replace("platform:\n", "platform:\n  junk: " + "[" * 100 + "]" * 100 + "\n", 1),
     [f"values nested more than {YAML_MAX_DEPTH} levels deep"]),
    # more digits than Python reads: a ValueError in the report (exit 3) before
    (lambda text: text.replace("seed: 0\n", "seed: 1" + "0" * 100_000 + "\n", 1),
     ["an integer of 100001 characters", "at most 1000 digits"]),
    (lambda text: text + "seed: 1\n", ["seed", "each key once"]),
], ids=["laughs", "deeper_than_libyaml", "deep", "huge_int", "key_twice"])
def test_report_reads_a_run_folders_scenario_with_the_bounds_of_a_file(run_folder, tmp_path, hostile, needles):
    # `aeroarm report` read scenario.yaml with a plain yaml.safe_load: no bounds (a traceback, exit 3,
    # for deep nesting or a huge integer; a 9^9-value platform or a key given twice went on silently).
    run = tmp_path / "hostile"
    run.mkdir()
    for f in run_folder.iterdir():
        (run / f.name).write_bytes(f.read_bytes())
    sc = run / "scenario.yaml"
    sc.write_text(hostile(sc.read_text(encoding="utf-8")), encoding="utf-8")
    out = tmp_path / "report"
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "aeroarm.cli", "report", str(run), "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    wall = time.perf_counter() - t0
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1 and "Traceback" not in p.stderr, (p.returncode, p.stderr[-2000:])
    assert lines[0].startswith(f"aeroarm: error: {sc}"), lines[0]
    for n in needles:
        assert n in lines[0], (n, lines[0])
    assert len(lines[0]) < 500 and not out.exists() and wall < 60, wall


def test_report_of_a_plain_run_folder_still_computes_the_end_effector_error(run_folder, tmp_path):
    from aeroarm.reporting import load_run, report_runs

    run = load_run(run_folder)
    assert run.scenario["platform"]["uav"]["mass"] > 0  # the resolved scenario, loaded once
    report_runs([run_folder], tmp_path / "report")
    rows = (tmp_path / "report" / "tables" / "run-summary.csv").read_text()
    assert "ee_error_max_m" in rows.splitlines()[0]
