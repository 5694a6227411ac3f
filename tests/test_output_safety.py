"""Run folders and summaries that can be trusted: strict JSON, output checked before the run, the
three files of a run as one unit, logs kept by killed runs, refused absurd runs, distinct exit codes."""

import json
import math

import numpy as np
import pytest
import yaml

from aeroarm.cli import main
from aeroarm.controllers.base import Command
from aeroarm.scenarios.build import load_and_build, run_built, summarize
from aeroarm.simulation.result import write_summary


def strict_json(text: str):
    """Parse JSON as RFC 8259 does: a bare NaN, Infinity or -Infinity is an error."""
    def refuse(name):
        raise ValueError(f"bare {name} in JSON")
    return json.loads(text, parse_constant=refuse)


def write(tmp_path, data, name="s.yaml"):
    f = tmp_path / name
    f.write_text(yaml.safe_dump(data))
    return f


class NaNController:
    """Holds the hexa up for 50 ms, then commands a NaN force: the run diverges with NaN in its log."""

    name = "nan"

    def reset(self):
        pass

    def update(self, t, meas, ref):
        return Command(np.array([0.0, 0.0, 80.0 if t < 0.05 else np.nan]), np.zeros(3), np.zeros(3))

    def log_values(self):
        return {}


# -- item 1: strict JSON, null metrics with a reason --------------------------------------------------
def test_diverged_run_summary_is_strict_json_with_null_and_reason(tmp_path):
    b = load_and_build({"platform": "hexa", "sim": {"duration": 0.5, "log_rate": 100, "engine": "python",
                                                    "actuator_model": "ideal_wrench"}})
    b.controller = NaNController()  # (a controller in Python: the python engine runs it)
    res = run_built(b)
    assert res.status == "diverged" and np.isnan(res["p_x"][-1])  # the NaN row is in the log
    write_summary(tmp_path / "summary.json", summarize(res, 0.1, b))
    s = strict_json((tmp_path / "summary.json").read_text())
    m, why = s["metrics"], s["metrics_null_reasons"]
    for name in ("position_error_mean_m", "position_error_max_m", "tilt_max_deg"):
        assert m[name] is None and "not finite" in why[name] and "diverged" in why[name]
    assert 0.0 <= m["saturated_fraction"] <= 1.0 and "saturated_fraction" not in why
    assert m["max_thrust_N"] is None and "ideal_wrench" in why["max_thrust_N"]


def test_write_summary_refuses_a_bare_nan(tmp_path):
    with pytest.raises(ValueError):
        write_summary(tmp_path / "summary.json", {"x": float("nan")})
    assert not (tmp_path / "summary.json").exists()


def test_run_that_ends_at_t0_reports_no_metrics(tmp_path, capsys):
    # Tilted 30 deg at t = 0 with a 10 deg tilt limit: the run ends before its first sample.
    f = write(tmp_path, {"platform": "hexa", "sim": {"duration": 1.0}, "initial": {"rpy_deg": [30.0, 0, 0]},
                         "limits": {"tilt_max_deg": 10}})
    out = tmp_path / "o"
    assert main(["run", str(f), "--out", str(out)]) == 1
    printed = capsys.readouterr().out
    assert "max tilt 0.00" not in printed and "metrics not computed" in printed
    s = strict_json((out / "summary.json").read_text())
    assert s["status"] == "tilt_limit" and s["t_end"] == 0.0 and s["samples"] < 2
    for name in ("position_error_mean_m", "position_error_max_m", "tilt_max_deg", "saturated_fraction"):
        assert s["metrics"][name] is None, name
        assert "t = 0 s" in s["metrics_null_reasons"][name]
    assert main(["report", str(out), "--out", str(tmp_path / "rep")]) == 0  # null metrics on the page
    assert "tilt_limit" in (tmp_path / "rep" / "index.html").read_text()


def test_completed_run_summary_has_numbers_and_no_reasons(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", "hover_open_loop", "--out", str(out), "--set", "sim.duration=0.05"]) == 0
    capsys.readouterr()
    s = strict_json((out / "summary.json").read_text())
    assert s["metrics_null_reasons"] == {}
    per_joint = s["metrics"].pop("joint_limit_samples")  # (counts per joint, whole numbers)
    assert per_joint == [0, 0, 0]
    assert all(isinstance(v, float) and math.isfinite(v) for v in s["metrics"].values())
    assert {"ee_error_mean_m", "ee_error_max_m", "position_error_mean_m"} <= set(s["metrics"])


# -- item 2: an output that cannot be written is refused before any simulation step ------------------
def _unwritable(kind, tmp_path):
    """An output path of the given kind: an existing file, a path under a file, a read-only folder."""
    f = tmp_path / "a_file"
    f.write_text("not a folder\n")
    if kind == "existing_file":
        return f, f
    if kind == "under_a_file":
        return f / "sub" / "out", f
    ro = tmp_path / "read_only"
    ro.mkdir()
    ro.chmod(0o555)
    return (ro / "out" if kind == "in_read_only" else ro), ro


OUT_COMMANDS = {
    "run": lambda out: ["run", "hover_open_loop", "--out", str(out)],
    "reproduce": lambda out: ["reproduce", "--out", str(out), "--processes", "1"],
    "report": lambda out: ["report", "no_such_run_folder", "--out", str(out)],
}


@pytest.fixture
def no_simulation(monkeypatch):
    """Fails the test if any simulation step is taken."""
    import aeroarm.scenarios.build as build

    def refuse(*a, **k):
        raise AssertionError("a simulation started although --out cannot be written")
    monkeypatch.setattr(build, "simulate", refuse)


@pytest.mark.parametrize("kind", ["existing_file", "under_a_file", "read_only", "in_read_only"])
@pytest.mark.parametrize("command", sorted(OUT_COMMANDS))
def test_unwritable_out_is_refused_before_any_step(command, kind, tmp_path, capsys, no_simulation):
    out, culprit = _unwritable(kind, tmp_path)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    try:
        code = main(OUT_COMMANDS[command](out))
    finally:
        (tmp_path / "read_only").exists() and (tmp_path / "read_only").chmod(0o755)
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"aeroarm: error: --out: got '{out}', expected "), err
    assert ("read-only" in lines[0]) == ("read_only" in kind)
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing created


@pytest.mark.parametrize("kind", ["existing_folder", "under_a_file", "in_read_only"])
def test_model_export_out_that_cannot_be_written(kind, tmp_path, capsys):
    if kind == "existing_folder":
        out = tmp_path / "folder"
        out.mkdir()
    else:
        out, _ = _unwritable(kind, tmp_path)
    try:
        code = main(["model", "export", "octo", "--out", str(out)])
    finally:
        (tmp_path / "read_only").exists() and (tmp_path / "read_only").chmod(0o755)
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert err.startswith(f"aeroarm: error: --out: got '{out}', expected ") and "Traceback" not in err


# -- item 3: a run folder is one unit; killed runs keep their log; a folder in use is refused --------
import os
import random
import signal
import subprocess
import sys
import time

import pyarrow.parquet as pq

from aeroarm.simulation.result import SimResult


def _remove_tree(d):
    import shutil
    shutil.rmtree(d)


def folder_bytes(d):
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}


def start_long_run(out, seed):
    """``aeroarm run`` in a subprocess (an hour simulated: it is still going when the test acts, on either
    engine; the test kills it)."""
    return subprocess.Popen([sys.executable, "-m", "aeroarm.cli", "run", "hover_open_loop", "--out", str(out),
                             "--set", "sim.duration=3600", "--set", f"seed={seed}"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for_first_flush(proc, out, timeout=120.0):
    log = out.with_name(out.name + ".partial") / "log.parquet"
    t0 = time.monotonic()
    while not log.is_file():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout, "no log flushed"
        time.sleep(0.05)


@pytest.fixture
def earlier_run(tmp_path, capsys):
    """A finished run in tmp_path/out (seed 1) and its files' bytes."""
    out = tmp_path / "out"
    assert main(["run", "hover_open_loop", "--out", str(out), "--set", "sim.duration=0.2", "--set", "seed=1"]) == 0
    capsys.readouterr()
    return out, folder_bytes(out)


def test_sigkill_mid_run_keeps_the_earlier_run_whole_and_the_flushed_log(earlier_run, capsys):
    out, before = earlier_run
    proc = start_long_run(out, seed=2)
    try:
        wait_for_first_flush(proc, out)
        # While it runs, a second run into the same folder is refused (exit 2, one line, the holder's pid).
        assert main(["run", "hover_open_loop", "--out", str(out), "--set", "sim.duration=0.1"]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and f"in use by process {proc.pid}" in err, err
        delay = random.uniform(0.0, 3.0)  # a moment mid-run, after the first flush
        time.sleep(delay)
        assert proc.poll() is None
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.communicate()
    assert proc.returncode == -signal.SIGKILL
    assert folder_bytes(out) == before, f"killed {delay:.2f} s after the first flush"  # not mixed
    partial = out.with_name("out.partial")
    log = SimResult.load_parquet(partial / "log.parquet")
    s = strict_json((partial / "summary.json").read_text())
    assert log.status == s["status"] == "incomplete" and "killed" in s["message"]
    assert len(log.t) >= 256 and np.all(np.diff(log.t) > 0) and log.t[0] == 0.0
    assert 0 < s["samples"] <= len(log.t) and s["seed"] == 2
    assert yaml.safe_load((partial / "scenario.yaml").read_text())["seed"] == 2
    assert main(["report", str(partial), "--out", str(out.parent / "rep")]) == 0  # the partial run reads back
    capsys.readouterr()
    _remove_tree(out.parent / "rep")
    # The killed run's lock does not outlive it: the next run goes, and replaces the partial folder too.
    assert main(["run", "hover_open_loop", "--out", str(out), "--set", "sim.duration=0.1", "--set", "seed=3"]) == 0
    assert strict_json((out / "summary.json").read_text())["seed"] == 3
    assert sorted(p.name for p in out.parent.iterdir()) == ["out"]


@pytest.mark.parametrize("sig,code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_sigterm_or_ctrl_c_ends_the_run_with_its_status_and_log(sig, code, earlier_run):
    out, _ = earlier_run
    proc = start_long_run(out, seed=2)
    try:
        wait_for_first_flush(proc, out)
        time.sleep(random.uniform(0.0, 2.0))
    finally:
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == code, stderr
    assert "Traceback" not in stderr and f"interrupted by {signal.Signals(sig).name}" in stdout
    # The folder is the new run, whole: the three files agree with each other.
    assert sorted(p.name for p in out.parent.iterdir()) == ["out"]
    log = SimResult.load_parquet(out / "log.parquet")
    s = strict_json((out / "summary.json").read_text())
    assert log.status == s["status"] == "interrupted" and signal.Signals(sig).name in s["message"]
    assert s["seed"] == 2 and yaml.safe_load((out / "scenario.yaml").read_text())["seed"] == 2
    assert s["samples"] == len(log.t) >= 256 and 0 < s["t_end"] < 3600.0 and log.t[-1] <= s["t_end"]


def test_streamed_rows_are_the_final_log_bit_for_bit(tmp_path, monkeypatch):
    """Every flush writes the rows of the final log (same values, attitude columns included)."""
    import aeroarm.simulation.rundir as rundir
    from aeroarm.scenarios.build import run_to_dir

    monkeypatch.setattr(rundir, "FLUSH_INTERVAL_S", 0.0)
    monkeypatch.setattr(rundir, "FLUSH_COST_RATIO", 0.0)
    flushed = []
    real = rundir.RunFolderWriter.streamer

    def spy(self, summary_of, meta=None):
        hook = real(self, summary_of, meta)

        def on_rows(names, rows):
            hook(names, rows)
            flushed.append(SimResult.load_parquet(self.partial / "log.parquet"))
        return on_rows
    monkeypatch.setattr(rundir.RunFolderWriter, "streamer", spy)
    res, _ = run_to_dir("hover_open_loop", tmp_path / "o", ["sim.duration=6", "sim.log_rate=100"])
    assert len(flushed) >= 2 and [len(f.t) for f in flushed][:2] == [256, 512]
    for f in flushed:
        assert f.status == "incomplete"
        for name, col in f.columns.items():
            assert np.array_equal(col, res[name][:len(col)]), name


def test_out_holding_other_files_is_refused(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me\n")
    assert main(["run", "hover_open_loop", "--out", str(out), "--set", "sim.duration=0.05"]) == 2
    err = capsys.readouterr().err
    assert "notes.txt" in err and "an earlier run folder" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"] and (out / "notes.txt").read_text() == "keep me\n"


def test_a_run_that_fails_between_its_files_keeps_the_earlier_run(earlier_run, monkeypatch):
    """An error after the new log is written and before the summary is (here: a full disk) leaves the
    earlier run whole: not the new log beside the old summary."""
    import aeroarm.scenarios.build as build
    import aeroarm.simulation.result as result

    out, before = earlier_run
    real = result.write_summary

    def disk_full_at_the_end(path, summary):
        if summary["status"] != "incomplete":
            raise OSError(28, "No space left on device")
        real(path, summary)
    for module in (build, result, sys.modules.get("aeroarm.simulation.rundir")):
        if module is not None and hasattr(module, "write_summary"):
            monkeypatch.setattr(module, "write_summary", disk_full_at_the_end)
    with pytest.raises(OSError):
        build.run_to_dir("hover_open_loop", out, ["sim.duration=0.05", "seed=9"])
    assert folder_bytes(out) == before
    assert not out.with_name(".out.lock").exists()  # the lock is released


# -- item 6: an absurd number of steps is refused unless --force -------------------------------------
def test_absurd_step_count_is_refused_at_once(tmp_path):
    out = tmp_path / "o"
    proc = subprocess.run([sys.executable, "-m", "aeroarm.cli", "run", "hover_open_loop", "--out", str(out),
                           "--set", "sim.dt=1e-12"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "sim.dt: got 1e-12" in lines[0] and "sim.duration = 10 s" in lines[0], lines
    assert "1e+13" in lines[0] and "--force" in lines[0]
    assert not out.exists()


def test_force_lifts_the_step_limit(tmp_path, capsys):
    # 10^13 steps asked, but the run ends at its first step (tilted beyond its limit): --force lets it start.
    argv = ["run", "hover_open_loop", "--out", str(tmp_path / "o"), "--set", "sim.dt=1e-12",
            "--set", "initial.rpy_deg=[30, 0, 0]", "--set", "limits.tilt_max_deg=10"]
    assert main(argv) == 2
    assert main(argv + ["--force"]) == 1
    assert "tilt_limit" in capsys.readouterr().out
    assert strict_json((tmp_path / "o" / "summary.json").read_text())["status"] == "tilt_limit"
