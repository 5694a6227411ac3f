"""aeroarm sweep: the SPEC, its runs, equal tables for any worker count, kill and resume, bad SPECs."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from aeroarm import _jit
from aeroarm.cli import main
from aeroarm.errors import ConfigError
from aeroarm.sweep.run import MACHINE_COLUMNS, run_sweep
from aeroarm.sweep.spec import design, load_sweep, run_seed

pytestmark = pytest.mark.skipif(not _jit.ENABLED, reason="a sweep runs the compiled engine (Numba)")

SPEC = """\
name: small
base: helix_full_ndobc
samples: {samples}
seed: 7
set:
  sim.plant: coupled
  sim.duration: {duration}
  sim.log_rate: 100
vary:
  uncertainty.uav_mass: {{uniform: [0.7, 1.3]}}
  uncertainty.arm_mass: {{normal: [1.0, 0.1]}}
  disturbances[0].scale: {{uniform: [0.5, 2.0]}}
grid:
  controller.uav: [ndobc, asmc]
"""


def write_spec(folder: Path, samples: int = 5, duration: float = 0.3, name: str = "spec.yaml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / name
    p.write_text(SPEC.format(samples=samples, duration=duration))
    return p


def comparable(table) -> dict:
    return {k: table.column(k).to_pylist() for k in table.column_names if k not in MACHINE_COLUMNS}


def assert_same_table(a, b) -> None:
    assert a.column_names == b.column_names
    ca, cb = comparable(a), comparable(b)
    for k in ca:  # bit for bit: floats compared as their bytes (NaN equal to NaN)
        va, vb = ca[k], cb[k]
        if a.schema.field(k).type == "double":
            np.testing.assert_array_equal(np.asarray(va, float).view(np.int64), np.asarray(vb, float).view(np.int64),
                                          err_msg=k)
        else:
            assert va == vb, k


@pytest.fixture(scope="module")
def one_worker(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    spec = write_spec(d)
    return spec, run_sweep(spec, d / "one", workers=1)


def test_the_table_has_a_row_per_run_with_its_parameters_seed_and_metrics(one_worker):
    spec, r = one_worker
    t, sweep = r["table"], r["sweep"]
    assert t.num_rows == 10 == sweep.n_runs
    assert t.column("run").to_pylist() == list(range(10))
    cols = comparable(t)
    assert cols["status"] == ["completed"] * 10
    # samples vary fastest; each grid point sees the same draws (common random numbers)
    assert cols["controller.uav"] == ["ndobc"] * 5 + ["asmc"] * 5
    draws = design(sweep.spec)
    for j, key in enumerate(["uncertainty.uav_mass", "uncertainty.arm_mass", "disturbances[0].scale"]):
        assert cols[key] == draws[:, j].tolist() * 2
    assert cols["seed"] == [run_seed(7, i) for i in range(10)] and len(set(cols["seed"])) == 10
    for m in ("ee_error_mean_m", "ee_error_max_m", "ee_error_p95_m", "position_error_mean_m",
              "attitude_error_max_deg", "saturated_fraction", "max_thrust_N", "max_joint_torque_Nm"):
        assert all(np.isfinite(cols[m])), m
    assert "max_rotor_thrust_N" not in cols  # issue 14's name, once (the same value under two names is none)
    assert len(set(cols["ee_error_max_m"])) == 10  # each run its own parameters
    # the file on disk is the table returned
    assert_same_table(pq.read_table(spec.parent / "one" / "results.parquet"), t)


def test_a_run_of_the_table_is_the_scenario_run_alone_with_its_overrides(one_worker):
    from aeroarm.scenarios.build import load_and_build, run_built, summarize

    _, r = one_worker
    run = r["sweep"].run(7)
    assert "controller.uav=asmc" in run.overrides and f"seed={run.seed}" in run.overrides
    assert "disturbances.0.scale=" + repr(run.params["disturbances[0].scale"]) in run.overrides
    b = load_and_build(run.scenario, list(run.overrides))
    res = run_built(b)
    m = summarize(res, 1.0, b)["metrics"]
    assert r["table"].column("ee_error_max_m")[7].as_py() == m["ee_error_max_m"]
    # max_thrust_N: the largest thrust of one rotor over the run
    thrusts = [k for k in res.columns if k.startswith("T_")]
    assert len(thrusts) == b.platform.uav.n_rotors
    assert r["table"].column("max_thrust_N")[7].as_py() == max(float(np.max(res[k])) for k in thrusts)


def test_a_results_table_written_with_the_former_thrust_name_reports_as_max_thrust_n(one_worker, tmp_path):
    import shutil

    from aeroarm.sweep.report import load_results, sweep_report

    spec, r = one_worker
    old = tmp_path / "old"
    shutil.copytree(spec.parent / "one", old)
    t = pq.read_table(old / "results.parquet")
    pq.write_table(t.rename_columns(["max_rotor_thrust_N" if c == "max_thrust_N" else c for c in t.column_names]),
                   old / "results.parquet")
    _, _, cols = load_results(old)
    assert "max_rotor_thrust_N" not in cols
    np.testing.assert_array_equal(cols["max_thrust_N"], r["table"].column("max_thrust_N").to_numpy())
    page = sweep_report(old, tmp_path / "page")
    assert "max_thrust_N" in page.read_text(encoding="utf-8")


def test_one_and_two_workers_give_the_same_table_bit_for_bit(one_worker, tmp_path):
    spec, r1 = one_worker
    r2 = run_sweep(spec, tmp_path / "two", workers=2, chunk_runs=3)
    assert len(list((tmp_path / "two" / "chunks").glob("chunk_*.parquet"))) == 4  # 10 runs in chunks of 3
    assert_same_table(r1["table"], r2["table"])


def test_the_design_is_seeded_and_stratified(tmp_path):
    sweep_spec = load_sweep(write_spec(tmp_path, samples=40)).spec
    a, b = design(sweep_spec), design(sweep_spec)
    np.testing.assert_array_equal(a, b)
    # Latin hypercube: each of the 40 equal strata of the uniform parameter holds exactly one draw
    u = (a[:, 0] - 0.7) / 0.6
    assert sorted(np.floor(u * 40).astype(int).tolist()) == list(range(40))
    other = design(sweep_spec.model_copy(update={"seed": 8}))
    assert not np.array_equal(a, other)


def test_sobol_random_and_each_distribution(tmp_path):
    from scipy import stats

    from aeroarm.sweep.spec import Distribution, SweepSpec

    u = np.linspace(0.01, 0.99, 99)
    np.testing.assert_allclose(Distribution(normal=[1.0, 0.1]).ppf(u), stats.norm.ppf(u, 1.0, 0.1), rtol=1e-12)
    np.testing.assert_allclose(Distribution(loguniform=[0.1, 10.0]).ppf(u), stats.loguniform.ppf(u, 0.1, 10.0),
                               rtol=1e-12)
    np.testing.assert_allclose(Distribution(lognormal=[0.0, 0.5]).ppf(u), stats.lognorm.ppf(u, 0.5), rtol=1e-10)
    t = Distribution(truncnormal=[1.0, 0.5, 0.8, 1.5]).ppf(u)
    assert t.min() >= 0.8 and t.max() <= 1.5
    assert set(Distribution(choice=[1.0, 2.0, 3.0]).ppf(u).tolist()) == {1.0, 2.0, 3.0}
    for method in ("sobol", "random"):
        s = SweepSpec(base="hover_open_loop", samples=64, seed=3, method=method,
                      vary={"uncertainty.uav_mass": {"uniform": [0.5, 1.5]}})
        x = design(s)[:, 0]
        assert x.shape == (64,) and 0.5 < x.min() and x.max() < 1.5
        np.testing.assert_array_equal(x, design(s)[:, 0])


# -- kill and resume ---------------------------------------------------------------------------------
def _sweep_process(spec: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "aeroarm.cli", "sweep", str(spec), "--out", str(out),
                             "--workers", "2", "--chunk-runs", "2", "--no-report"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def test_a_sweep_killed_with_sigkill_goes_on_where_it_stopped(tmp_path):
    spec = write_spec(tmp_path, samples=20, duration=0.5)
    out = tmp_path / "killed"
    proc = _sweep_process(spec, out)
    deadline = time.monotonic() + 300
    chunks = out / "chunks"
    try:  # kill it once some runs are recorded, before the last
        while time.monotonic() < deadline and proc.poll() is None:
            if chunks.is_dir() and len(list(chunks.glob("chunk_*.parquet"))) >= 2:
                break
            time.sleep(0.005)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    assert not (out / "results.parquet").exists(), "the sweep finished before the kill: nothing was tested"
    before = sorted(chunks.glob("chunk_*.parquet"))
    done = {run for f in before for run in pq.read_table(f).column("run").to_pylist()}
    assert 0 < len(done) < 40
    kept = {f.name: f.read_bytes() for f in before}

    resumed = subprocess.run([sys.executable, "-m", "aeroarm.cli", "sweep", str(spec), "--out", str(out),
                              "--workers", "2", "--chunk-runs", "2", "--no-report"], capture_output=True, text=True,
                             timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    assert f"resumed, {40 - len(done)} run(s) to go" in resumed.stdout
    for name, data in kept.items():  # what was recorded stays as it was
        assert (chunks / name).read_bytes() == data
    assert not list(chunks.glob(".chunk_*")), "a temporary chunk left behind"
    runs = [run for f in chunks.glob("chunk_*.parquet") for run in pq.read_table(f).column("run").to_pylist()]
    assert sorted(runs) == list(range(40))  # every run exactly once

    whole = run_sweep(spec, tmp_path / "whole", workers=2)
    assert_same_table(pq.read_table(out / "results.parquet"), whole["table"])


def test_ctrl_c_keeps_the_finished_runs_and_the_resume_gives_the_whole_table(tmp_path):
    """A real SIGINT to a sweep process: exit 130, the finished runs kept, the resume gives the whole table."""
    spec = write_spec(tmp_path, samples=10, duration=0.5)
    out = tmp_path / "stopped"
    proc = subprocess.Popen([sys.executable, "-m", "aeroarm.cli", "sweep", str(spec), "--out", str(out),
                             "--workers", "1", "--chunk-runs", "1", "--no-report"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    chunks = out / "chunks"
    deadline = time.monotonic() + 300
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if chunks.is_dir() and len(list(chunks.glob("chunk_*.parquet"))) >= 3:
                break
            time.sleep(0.002)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert not (out / "results.parquet").exists(), "the sweep finished before the signal: nothing was tested"
    statuses = [s for f in chunks.glob("chunk_*.parquet") for s in pq.read_table(f).column("status").to_pylist()]
    assert 3 <= len(statuses) < 20 and set(statuses) == {"completed"}
    assert main(["sweep", str(spec), "--out", str(out), "--no-report", "--workers", "2"]) == 0
    whole = run_sweep(spec, tmp_path / "whole", workers=2)
    assert_same_table(pq.read_table(out / "results.parquet"), whole["table"])


def test_a_run_that_ctrl_c_stops_is_not_recorded(tmp_path, monkeypatch, capsys):
    """SIGINT inside a run (one worker: the run is in the main thread) ends that run with status
    interrupted: it is no result, so it is not recorded, and the sweep stops there (exit 130)."""
    import aeroarm.batch as batch

    real, calls = batch.run_built, []

    def fourth_run_gets_ctrl_c(b, **kw):
        calls.append(1)
        if len(calls) == 4:  # SIGINT from inside the loop's row hook: the CLI's handler raises there
            return real(b, on_rows=lambda names, rows: signal.raise_signal(signal.SIGINT), rows_every=4)
        return real(b, **kw)

    monkeypatch.setattr(batch, "run_built", fourth_run_gets_ctrl_c)
    spec = write_spec(tmp_path, samples=4)
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "1", "--chunk-runs", "1", "--no-report"]) == 130
    assert "interrupted" in capsys.readouterr().err
    statuses = [s for f in (out / "chunks").glob("chunk_*.parquet") for s in pq.read_table(f).column("status").to_pylist()]
    assert statuses == ["completed"] * 3
    monkeypatch.setattr(batch, "run_built", real)
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "2", "--no-report"]) == 0
    assert pq.read_table(out / "results.parquet").column("status").to_pylist() == ["completed"] * 8


def test_a_finished_sweep_run_again_runs_nothing(one_worker, capsys):
    spec, _ = one_worker
    assert main(["sweep", str(spec), "--out", str(spec.parent / "one"), "--no-report"]) == 0
    assert "resumed, 0 run(s) to go" in capsys.readouterr().out


# -- bad SPECs ----------------------------------------------------------------------------------------
def _bad(tmp_path, capsys, text: str, out: Path | None = None) -> str:
    spec = tmp_path / "bad.yaml"
    spec.write_text(textwrap.dedent(text))
    out = out if out is not None else tmp_path / "out"
    before = sorted((p.name, p.stat().st_mtime_ns) for p in out.rglob("*")) if out.exists() else None
    code = main(["sweep", str(spec), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("aeroarm: error: "), err
    if before is None:
        assert not out.exists(), "a refused SPEC wrote its folder"
    else:
        assert sorted((p.name, p.stat().st_mtime_ns) for p in out.rglob("*")) == before
    return lines[0]


BASE = "base: hover_open_loop\nset: {sim.duration: 0.2, sim.log_rate: 100}\n"


def test_an_unknown_key_is_refused(tmp_path, capsys):
    line = _bad(tmp_path, capsys, BASE + "samples: 4\nsamplez: 3\n")
    assert "bad.yaml: samplez: got 'an unknown key'" in line and "samples" in line


def test_an_unknown_distribution_is_refused(tmp_path, capsys):
    line = _bad(tmp_path, capsys, BASE + "vary:\n  uncertainty.uav_mass: {unifrom: [0.5, 1.5]}\n")
    assert "vary.uncertainty.uav_mass.unifrom: got 'an unknown key'" in line and "uniform" in line


def test_a_distribution_over_a_field_that_is_not_numeric_is_refused(tmp_path, capsys):
    line = _bad(tmp_path, capsys, BASE + "vary:\n  sim.plant: {uniform: [0, 1]}\n")
    assert "vary.sim.plant: got 'sim.plant', expected a numeric scenario field (it is str 'coupled'" in line


def test_a_dotted_key_that_is_not_in_the_scenario_is_refused(tmp_path, capsys):
    line = _bad(tmp_path, capsys, BASE + "vary:\n  uncertainty.uav_mas: {uniform: [0.5, 1.5]}\n")
    assert "vary.uncertainty.uav_mas: got 'uncertainty.uav_mas', expected a dotted key that exists" in line
    assert "uav_mass" in line
    line = _bad(tmp_path, capsys, BASE + "vary:\n  disturbances[3].scale: {uniform: [0.5, 1.5]}\n")
    assert "vary.disturbances[3].scale" in line and "disturbances is an empty list" in line


def test_zero_samples_are_refused(tmp_path, capsys):
    line = _bad(tmp_path, capsys, BASE + "samples: 0\n")
    assert "bad.yaml: samples: got 0, expected greater than or equal to 1" in line


def test_a_grid_over_an_unknown_controller_is_refused(tmp_path, capsys):
    line = _bad(tmp_path, capsys, BASE.replace("hover_open_loop", "helix_under_ndobc")
                + "grid:\n  controller.uav: [ndobc, lqr]\n")
    assert "bad.yaml: grid.controller.uav: got 'lqr', expected" in line and "asmc" in line


def test_a_distribution_whose_draws_the_scenario_refuses_is_refused(tmp_path, capsys):
    line = _bad(tmp_path, capsys, BASE + "samples: 50\nvary:\n  uncertainty.uav_mass: {normal: [0.2, 0.5]}\n")
    assert "vary.uncertainty.uav_mass: got -" in line and "accepts" in line


def test_a_folder_holding_another_sweep_is_refused(one_worker, tmp_path, capsys):
    spec, _ = one_worker
    other = spec.read_text().replace("seed: 7", "seed: 8")
    line = _bad(tmp_path, capsys, other, out=spec.parent / "one")
    assert "--out" in line and "another SPEC" in line and "a changed SPEC needs a new --out" in line


def test_a_folder_with_other_files_is_refused(tmp_path, capsys):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "notes.txt").write_text("mine")
    line = _bad(tmp_path, capsys, BASE)
    assert "--out" in line and "notes.txt" in line


def test_seed_is_the_sweeps_own(tmp_path, capsys):
    line = _bad(tmp_path, capsys, BASE.replace("sim.log_rate: 100}", "sim.log_rate: 100, seed: 3}"))
    assert "set.seed: got 3" in line


def test_errors_name_the_key_in_the_library_api(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text(BASE.replace("hover_open_loop", "helix_under_ndobc") + "grid:\n  controller.arm: [ndob, nope]\n")
    with pytest.raises(ConfigError, match=r"s\.yaml: grid\.controller\.arm: got 'nope'"):
        load_sweep(p)


# -- Dask -----------------------------------------------------------------------------------------------
def test_a_dask_local_cluster_gives_the_table_of_the_local_run(one_worker, tmp_path, capsys):
    spec, local = one_worker
    # worker processes (processes=True) on 127.0.0.1: each imports aeroarm and loads the cached kernels
    code = main(["sweep", str(spec), "--out", str(tmp_path / "dask"), "--scheduler", "local", "--workers", "2",
                 "--chunk-runs", "3", "--no-report"])
    assert code == 0, capsys.readouterr().err
    got = pq.read_table(tmp_path / "dask" / "results.parquet")
    assert_same_table(local["table"], got)
    assert len(list((tmp_path / "dask" / "chunks").glob("chunk_*.parquet"))) == 4  # one per task of 3 runs


def test_a_scheduler_that_does_not_answer_is_refused(one_worker, tmp_path, capsys):
    spec, _ = one_worker
    code = main(["sweep", str(spec), "--out", str(tmp_path / "d"), "--scheduler", "tcp://127.0.0.1:9",
                 "--no-report"])
    err = capsys.readouterr().err
    assert code == 2 and "--scheduler: got 'tcp://127.0.0.1:9', expected local, or the address of a running" in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "d").exists()  # nothing written


# -- the library sweep ----------------------------------------------------------------------------------
def test_the_library_sweep_paper_robustness_holds_what_the_issue_asks():
    sweep = load_sweep("paper_robustness")
    s = sweep.spec
    assert sweep.case_names == ["helix_under_ndobc", "helix_under_asmc", "helix_full_ndobc", "helix_full_asmc",
                                "hover_sampling_ndobc", "hover_sampling_asmc"]
    assert s.samples >= 1000 and sweep.n_runs == 6 * s.samples and s.set["sim.plant"] == "coupled"
    for k in ("uav_mass", "uav_inertia", "arm_mass", "tool_mass"):
        assert s.vary[f"uncertainty.{k}"].uniform == [0.7, 1.3]
    for i in range(3):
        assert s.vary[f"disturbances[{i}].scale"].uniform == [0.5, 2.0]
        assert all(s.vary[f"disturbances[{i}].phase[{j}]"].uniform == [0.0, 2 * np.pi] for j in range(3))
    assert (s.criterion.metric, s.criterion.at_most, s.criterion.fraction) == ("ee_error_max_m", 0.02, 0.95)
    # in every case, disturbances 0..2 are the three Table D sinusoids
    from aeroarm.scenarios.build import load_and_build

    for c in range(6):
        b = load_and_build(sweep.run(c * s.samples).scenario, list(sweep.run(c * s.samples).overrides))
        assert [(d.type, d.target) for d in b.spec.disturbances[:3]] == [
            ("sinusoid", "uav_force"), ("sinusoid", "uav_moment"), ("sinusoid", "joint")]


def test_the_overrides_a_configuration_shares_are_written_once_not_per_run(monkeypatch):
    """``Sweep.run`` of paper_robustness's 6000 runs took 11 s before the first run (a YAML dump of a
    case's disturbance list per run): the shared overrides are written once per case and grid point,
    and each run's overrides are the same strings as written from scratch."""
    import aeroarm.sweep.spec as S

    sweep = load_sweep("paper_robustness")
    fresh = [sweep.run(i) for i in (0, 999, 4000, 5999)]
    calls = []
    real = S.yaml_value
    monkeypatch.setattr(S, "yaml_value", lambda v: calls.append(v) or real(v))
    again = S.Sweep(sweep.spec, sweep.path, sweep.text, sweep.bases, sweep.grid_points, sweep.samples,
                    sweep.spec_hash, sweep.metrics)
    runs = [again.run(i) for i in range(sweep.n_runs)]
    shared = len(sweep.spec.set) + len(sweep.spec.grid) + max(len(c.set) for c in sweep.spec.cases)
    assert len(calls) <= len(sweep.case_names) * len(sweep.grid_points) * shared  # not 6000 x that
    assert [runs[r.index] for r in fresh] == fresh


def test_the_library_sweep_runs_short_and_its_report_answers_per_case(tmp_path, capsys):
    from aeroarm.sweep.spec import LIBRARY_DIR

    text = (LIBRARY_DIR / "paper_robustness.yaml").read_text()
    text = text.replace("samples: 1000 ", "samples: 3 ").replace("  sim.log_rate: 100 ", "  sim.duration: 0.3\n"
                                                                                          "  sim.log_rate: 100 ")
    spec = tmp_path / "short.yaml"
    spec.write_text(text)
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--workers", "2", "--progress"]) == 0
    cap = capsys.readouterr()
    assert "aeroarm: sweep 18 / 18 runs (100 %)" in cap.err and "aeroarm: sweep" not in cap.out
    t = pq.read_table(tmp_path / "out" / "results.parquet")
    assert t.num_rows == 18 and t.column("case").to_pylist()[::3] == load_sweep("paper_robustness").case_names
    page = (tmp_path / "out" / "report" / "index.html").read_text()
    for case in load_sweep("paper_robustness").case_names:
        assert f"<b>{case}</b>: " in page


def test_a_sobol_design_of_a_count_that_is_not_a_power_of_2_is_said():
    import warnings

    from aeroarm.errors import AeroarmWarning
    from aeroarm.sweep.spec import SweepSpec

    spec = SweepSpec(base="hover_open_loop", samples=100, method="sobol",
                     vary={"uncertainty.uav_mass": {"uniform": [0.5, 1.5]}})
    with pytest.warns(AeroarmWarning, match="samples: 100 is not a power of 2.*samples: 128"):
        design(spec)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        design(spec.model_copy(update={"samples": 128}))


def test_run_rows_gives_a_row_per_run_and_an_invalid_run_its_error():
    from aeroarm.batch import INVALID, run_rows

    base = ["sim.duration=0.2", "sim.log_rate=100"]
    items = [(5, "helix_under_ndobc", base), (9, "helix_under_ndobc", [*base, "platform.uav.mass=-1"])]
    seen = []
    rows = run_rows(items, threads=2, on_row=seen.append, invalid_as_status=True)
    assert [r["run"] for r in rows] == [5, 9] and sorted(r["run"] for r in seen) == [5, 9]
    assert rows[0]["status"] == "completed" and np.isfinite(rows[0]["metrics"]["ee_error_max_m"])
    assert rows[1]["status"] == INVALID and "platform.uav.mass" in rows[1]["message"] and rows[1]["metrics"] == {}
    with pytest.raises(ConfigError, match=r"run 9: .*mass"):
        run_rows(items, threads=1)


# -- what the SPEC's hash covers ----------------------------------------------------------------------
@pytest.mark.parametrize("changed", ["platform file", "its URDF", "nothing"])
def test_a_changed_platform_file_or_urdf_is_a_changed_spec(tmp_path, capsys, changed):
    # The hash kept in sweep.json covered the SPEC and the base scenario's text, not the platform file the
    # base names nor that platform's URDF: a changed file resumed the sweep, mixing results of two platforms.
    from tests._scaled import platform_file

    platform = platform_file(tmp_path, "quad", 2)
    urdf = tmp_path / "quad_arm2.urdf"
    (tmp_path / "base.yaml").write_text("name: own_platform\nplatform: quad_arm2.yaml\n"
                                        "sim: {plant: coupled, duration: 0.05, log_rate: 100}\n"
                                        "controller: {uav: ndobc, arm: ndob}\n")
    spec = tmp_path / "spec.yaml"
    spec.write_text("name: own\nbase: base.yaml\nsamples: 2\nseed: 1\n"
                    "vary:\n  uncertainty.uav_mass: {uniform: [0.9, 1.1]}\n")
    out = tmp_path / "out"
    args = ["sweep", str(spec), "--out", str(out), "--workers", "1", "--no-report"]
    assert main(args) == 0
    capsys.readouterr()
    if changed == "platform file":
        text = platform.read_text()
        assert "  mass: 1.5\n" in text
        platform.write_text(text.replace("  mass: 1.5\n", "  mass: 1.6\n"))
    elif changed == "its URDF":
        text = urdf.read_text()
        assert '<mass value="0.078"/>' in text
        urdf.write_text(text.replace('<mass value="0.078"/>', '<mass value="0.08"/>'))
    before = sorted((p.name, p.stat().st_mtime_ns) for p in out.rglob("*"))
    code = main(args)
    std = capsys.readouterr()
    if changed == "nothing":  # the same inputs: the finished sweep, nothing run again
        assert code == 0, std.err
        return
    lines = std.err.strip().splitlines()
    assert code == 2 and len(lines) == 1, std.err
    assert "--out" in lines[0] and "another SPEC" in lines[0] and "a changed SPEC needs a new --out" in lines[0]
    assert sorted((p.name, p.stat().st_mtime_ns) for p in out.rglob("*")) == before  # nothing written
