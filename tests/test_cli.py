import os
import re

import numpy as np
import pinocchio as pin

from aeroarm.cli import main


def test_check_prints_the_one_screen_summary(capsys):
    assert main(["check", "octo"]) == 0
    out = capsys.readouterr().out
    assert "under-actuated" in out and "total 8.067 kg" in out
    assert "hover thrust per rotor" in out and "thrust margin" in out
    assert re.search(r"M_z\s+-1\.58 \.\.\s+\+1\.58 N m", out)
    assert "reach 0.600 m" in out
    assert "G(q_home) [N m] = [0.    , 1.0447, 0.3538]" in out
    assert out.count("\n") < 40  # one screen
    assert main(["check", "hexa"]) == 0
    out = capsys.readouterr().out
    assert "fully actuated" in out and re.search(r"f_x\s+-24\.54 \.\.\s+\+24\.54 N", out)


def test_model_export_cli(tmp_path, capsys, hexa):
    out = tmp_path / "hexa.urdf"
    assert main(["model", "export", "hexa", "--format", "urdf", "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    m = pin.buildModelFromUrdf(str(out), pin.JointModelFreeFlyer())
    d = m.createData()
    assert abs(pin.computeTotalMass(m, d) - hexa.total_mass) < 1e-12
    assert main(["model", "export", "hexa", "--format", "sdf", "--out", str(tmp_path / "x")]) == 2
    assert "--format: got 'sdf', expected urdf" in capsys.readouterr().err


def test_scenarios_list_and_show(capsys):
    assert main(["scenarios", "list"]) == 0
    assert "hover_open_loop" in capsys.readouterr().out
    assert main(["scenarios", "show", "hover_open_loop"]) == 0
    assert "open_loop" in capsys.readouterr().out
    assert main(["scenarios", "show", "nope"]) == 2
    assert "a library scenario" in capsys.readouterr().err


def test_every_library_scenario_loads_and_runs(tmp_path):
    from aeroarm.scenarios.build import LIBRARY_DIR, load_and_build, run_built

    files = sorted(LIBRARY_DIR.glob("*.yaml"))
    assert files
    for f in files:
        b = load_and_build(f, ["sim.duration=0.1"])
        r = run_built(b)
        assert r.status == "completed", (f.name, r.message)
        assert np.isfinite(r["p_x"]).all()


def test_report_cli(tmp_path, capsys):
    for name in ("a", "b"):
        assert main(["run", "hover_open_loop", "--out", str(tmp_path / name), "--set", "sim.duration=0.3",
                     "--set", "sim.log_rate=100"]) == 0
    assert main(["report", str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(tmp_path / "rep")]) == 0
    assert (tmp_path / "rep" / "index.html").is_file()
    assert main(["report", str(tmp_path / "missing"), "--out", str(tmp_path / "rep2")]) == 2
    assert "missing" in capsys.readouterr().err


def test_reproduce_command_line_defaults():
    from aeroarm.cli import build_parser

    a = build_parser().parse_args(["reproduce", "--out", "x"])
    assert a.plant == "both" and a.duration is None and a.func.__name__ == "_cmd_reproduce"
    a = build_parser().parse_args(["reproduce", "--out", "x", "--plant", "coupled", "--duration", "3"])
    assert a.plant == "coupled" and a.duration == 3.0


def test_exit_codes_0_done_1_ended_early_2_bad_input(tmp_path, capsys):
    assert main(["run", "hover_open_loop", "--out", str(tmp_path / "a"), "--set", "sim.duration=0.05"]) == 0
    # Zero wrench: the UAV falls through the ground at z = -0.01 m.
    assert main(["run", "hover_open_loop", "--out", str(tmp_path / "b"), "--set", "sim.duration=2",
                 "--set", "controller.open_loop.wrench=zero", "--set", "limits.ground_z=-0.01"]) == 1
    assert "ground_strike" in capsys.readouterr().out
    assert main(["run", "hover_open_loop", "--out", str(tmp_path / "c"), "--set", "sim.plant=rigid"]) == 2
    assert "sim.plant" in capsys.readouterr().err


def test_exit_code_3_internal_error_is_one_line_with_the_traceback_elsewhere(monkeypatch, capsys):
    import aeroarm.models.report as report

    def broken(platform):
        return {}["no such key"]  # a bug
    monkeypatch.setattr(report, "platform_summary", broken)
    monkeypatch.delenv("AEROARM_DEBUG", raising=False)
    assert main(["check", "octo"]) == 3
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("aeroarm: internal error: KeyError in aeroarm/") and "report it" in lines[0]
    saved = re.search(r"traceback in (\S+\.txt)", lines[0]).group(1)
    with open(saved) as fh:
        text = fh.read()
    os.unlink(saved)
    assert "Traceback" in text and "broken" in text and "no such key" in text
    monkeypatch.setenv("AEROARM_DEBUG", "1")
    assert main(["check", "octo"]) == 3
    err = capsys.readouterr().err
    assert err.startswith("Traceback") and "internal error: KeyError" in err.strip().splitlines()[-1]
    os.unlink(re.search(r"traceback in (\S+\.txt)", err).group(1))
