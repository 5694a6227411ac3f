"""``aeroarm reproduce``: the pipeline end to end on shortened runs, determinism over process counts,
the claim checks on synthetic inputs (each must be able to fail), and the full decoupled
reproduction (slow) asserting the hard claims of spec Part 2 E.3 that are CI assertions."""

from __future__ import annotations

import csv
import math
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from aeroarm import __version__
from aeroarm.errors import ConfigError
from aeroarm.reproduce import CLAIMS, main_reproduce, paper_jobs, plants_of, reproduce
from aeroarm.reproduce import checks as C
from aeroarm.reproduce.claims import HARD, NOT_EVALUATED, SOFT
from aeroarm.reproduce.data import Windows
from aeroarm.reproduce.jobs import IDEAL_OVERRIDES, case_overrides, default_progress
from aeroarm.scenarios.build import LIBRARY_DIR, load_and_build, run_built

SHORT = 2.5  # s: every run of the pipeline tests
CLAIM_IDS = [str(i) for i in range(5, 18)]


class _Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.imgs: list[str] = []
        self.links: list[str] = []

    def handle_starttag(self, tag, attrs):
        for k, v in attrs:
            if k in ("src", "href"):
                self.links.append(v or "")
            if tag == "img" and k == "src":
                self.imgs.append(v or "")


def _read_csv(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce") / "out"
    calls = []
    res = reproduce(out, plants=("decoupled",), duration=SHORT, processes=2, mpc=True,
                    progress=lambda done, total, label: calls.append((done, total, label)))
    return out, res, calls


# -- the pipeline -----------------------------------------------------------------------------------
def test_pipeline_writes_page_tables_claims_and_runs(short_run):
    out, res, calls = short_run
    jobs = paper_jobs(("decoupled",), duration=SHORT, mpc=True)
    # progress: one call per finished run, counting up to the total
    assert [c[0] for c in calls] == list(range(1, len(jobs) + 1))
    assert all(c[1] == len(jobs) for c in calls)
    # run folders, as `aeroarm run` writes them
    for job in jobs:
        d = out / "runs" / job.name
        for f in ("log.parquet", "scenario.yaml", "summary.json"):
            assert (d / f).is_file(), d / f
    names = {j.name for j in jobs}
    for scen in ("helix_under_ndobc", "helix_under_asmc", "helix_full_ndobc", "helix_full_asmc"):
        assert f"{scen}__ideal__decoupled" in names and f"{scen}__disturbed__decoupled" in names
    assert "hover_sampling_ndobc__disturbed__decoupled" in names
    assert "hover_sampling_asmc__disturbed__decoupled" in names
    assert res.all_runs_completed
    # the page: self-contained, every image a data: URI, no network reference
    assert res.index_html == out / "index.html"
    text = res.index_html.read_text(encoding="utf-8")
    page = _Page()
    page.feed(text)
    assert page.imgs and all(s.startswith("data:image/png;base64,") for s in page.imgs)
    assert not [u for u in page.links if u.startswith(("http:", "https:", "//"))]
    assert "http://" not in text and "https://" not in text
    assert __version__ in text
    assert "Findings" in text and "Resolved scenarios" in text
    assert "helix_under_ndobc__disturbed__decoupled" in text  # the resolved scenarios are shown
    assert (out / "figures").is_dir() and not list((out / "figures").glob("*.svg"))  # PNG only by default
    assert len(list((out / "figures").glob("*.png"))) == len(page.imgs)
    # Tables 1-4 with the paper's columns, CSV and Markdown, both windows
    for n in ("1", "2", "3", "4"):
        for stem in (f"Table-{n}-decoupled", f"Table-{n}-t-0-416667-s-decoupled"):
            rows = _read_csv(out / "tables" / f"{stem}.csv")
            assert (out / "tables" / f"{stem}.md").is_file()
            assert {"state", "Mean", "SD", "paper Mean", "paper SD"} <= set(rows[0])
    t1 = _read_csv(out / "tables" / "Table-1-decoupled.csv")
    assert [r["state"] for r in t1] == ["x", "y", "z", "roll", "pitch", "yaw"]
    assert float(t1[3]["paper Mean"]) == pytest.approx(13.624)
    t4 = _read_csv(out / "tables" / "Table-4-decoupled.csv")
    assert [r["state"] for r in t4] == ["q1", "q2", "q3"]
    assert float(t4[0]["paper SD"]) == pytest.approx(1.3336)
    # the fully actuated helix beside its linear closed loop, per controller
    for ctrl in ("NDOBC", "ASMC"):
        lin = _read_csv(out / "tables" / f"Fully-actuated-helix-{ctrl}-decoupled-Mean-against-the-linear-closed-"
                                          "loop-analysis-linear.csv")
        assert [r["state"] for r in lin] == ["x", "y", "z", "roll", "pitch", "yaw"]
        assert all(float(r["linear prediction"]) > 0 for r in lin)
    # E.2 for every run
    ee = _read_csv(out / "tables" / "End-effector-error-E-2-all-runs.csv")
    assert {r["run"] for r in ee} == names
    # claims.csv with every claim id 5-17 for the plant, at the top level and beside the tables
    for path in (out / "claims.csv", out / "tables" / "claims.csv"):
        rows = _read_csv(path)
        assert {r["id"] for r in rows if r["plant"] == "decoupled"} == set(CLAIM_IDS)
        assert {r["holds"] for r in rows} <= {"yes", "no", "soft"}
    assert (out / "claims.md").is_file() and (out / "reproduce.json").is_file()
    # every claim part was evaluated (a shortened run may fail a check, but none may crash)
    assert not [c for c in res.claims if c.measured.startswith(NOT_EVALUATED)]
    held, total = res.hard["decoupled"]
    assert total == sum(1 for c in res.claims if c.part == HARD) and 0 <= held <= total
    assert res.wall_time_s > 0


def test_the_analysis_of_the_kept_logs_is_that_of_the_files(short_run):
    # The pipeline analyses the logs its run threads kept in memory; read back from the folders,
    # the same runs give the same claims and tables, character for character.
    from aeroarm.reporting import table_csv
    from aeroarm.reporting.page import slug
    from aeroarm.reproduce.data import RunData
    from aeroarm.reproduce.pipeline import _analyse_plant
    out, res, _ = short_run
    part = _analyse_plant("decoupled", [r.job for r in res.runs], {r.job.name: RunData(r) for r in res.runs},
                          Windows.for_duration(SHORT))
    assert [c.as_row() for c in part.outcomes] == [c.as_row() for c in res.claims]
    assert len(part.tables) >= 12
    for name, data in part.tables:
        assert table_csv(data) == (out / "tables" / f"{slug(name)}.csv").read_text(encoding="utf-8"), name


def test_a_kept_log_is_the_log_in_the_folder(tmp_path):
    from aeroarm.reproduce.jobs import execute_kept
    from aeroarm.simulation.result import SimResult
    job = paper_jobs(("coupled",), duration=0.2, extras=False)[1]
    rec, kept = execute_kept(job, tmp_path)
    disk = SimResult.load_parquet(rec.path / "log.parquet")
    assert list(kept.columns) == list(disk.columns)
    for k, v in kept.columns.items():
        assert v.dtype == disk.columns[k].dtype and v.flags.c_contiguous, k
        assert v.tobytes() == disk.columns[k].tobytes(), k
    assert (kept.status, kept.message, kept.t_end) == (disk.status, disk.message, disk.t_end) == \
           (rec.status, rec.message, rec.t_end)


def test_figures_of_the_sent_columns_are_those_of_the_whole_logs(short_run):
    # A worker draws from FigureRun (the columns the figures plot, the end-effector error and
    # Delta^eq of the parent): every line of every figure is the one the whole log draws.
    from aeroarm.reproduce import figures as F
    from aeroarm.reproduce.data import RunData
    out, res, _ = short_run
    whole = {(r.job.scenario, r.job.case): RunData(r) for r in res.runs}
    sent = {k: F.FigureRun(d) for k, d in whole.items()}
    beyond = lambda plant, runs: F.beyond_figures(plant, runs, max_points=F.MAX_POINTS)  # noqa: E731
    for draw in (F.helix_figures, F.hover_figures, beyond):
        a, b = draw("decoupled", whole), draw("decoupled", sent)
        # 4 helix scenarios x 4; hover 3 + 2; beyond the paper: ee_first (the tilt runs: coupled only)
        assert [n for n, _ in a] == [n for n, _ in b] and len(a) in (16, 5, 1)
        for (name, (fa, _)), (_, (fb, _)) in zip(a, b):
            la = [(ln.get_label(), ln.get_xdata(), ln.get_ydata()) for ax in fa.axes for ln in ax.get_lines()]
            lb = [(ln.get_label(), ln.get_xdata(), ln.get_ydata()) for ax in fb.axes for ln in ax.get_lines()]
            assert len(la) == len(lb) > 0, name
            for (na, xa, ya), (nb, xb, yb) in zip(la, lb):
                assert na == nb and np.array_equal(xa, xb) and np.array_equal(ya, yb, equal_nan=True), (name, na)
    # the lumped disturbances a worker computes from the columns sent are the parent's, bit for bit
    for k, d in whole.items():
        if k[1] == "disturbed" and F.figure_group(d.record.job) is not None:  # (the runs with an estimates figure)
            assert sent[k]._lumped is not None and set(sent[k].lumped) == set(d.lumped)
            assert all(sent[k].lumped[p].tobytes() == d.lumped[p].tobytes() for p in d.lumped), k


def _beyond_rows_from_the_folders(res, plant):
    """The section's numbers recomputed from the run folders (log.parquet, scenario.yaml): E.2's error of each
    run, its mean over the paper's run it is compared with, and the yaw error."""
    from aeroarm.reproduce.beyond import COMPARISONS
    from aeroarm.reproduce.data import RunData
    recs = {(r.job.scenario, r.job.case): r for r in res.runs if r.job.plant == plant}
    out = {}
    for comp, members in COMPARISONS:
        for label, scen, case, base in members:
            if (scen, case) in recs:
                d = RunData(recs[scen, case])  # (read back from its folder)
                yaw = np.degrees(np.abs(np.angle(np.exp(1j * (d.col("yaw") - d.col("ref_psi"))))))
                out[comp, label] = (d.name, 100 * d.ee.norm.mean(), 100 * d.ee.norm.max(), base, yaw.max())
    return out


def _check_beyond_table(out: Path, res, plant: str) -> dict:
    """The table's rows of ``plant`` are the numbers of the runs (CSV at full precision); returns them by
    (comparison, label)."""
    from aeroarm.reproduce.beyond import RATIO, TABLE_TITLE
    from aeroarm.reporting.page import slug
    rows = [r for r in _read_csv(out / "tables" / f"{slug(TABLE_TITLE)}.csv") if r["plant"] == plant]
    assert (out / "tables" / f"{slug(TABLE_TITLE)}.md").is_file()
    want = _beyond_rows_from_the_folders(res, plant)
    got = {(r["helix"], r["controller"]): r for r in rows}
    assert len(got) == len(rows)
    for (comp, label), r in got.items():
        name, mean, mx, base, yaw = want[comp, label]
        assert r["run"] == name and r["compared with"] == base
        assert float(r["mean||e_ee|| [cm]"]) == pytest.approx(mean, rel=1e-12)
        assert float(r["max||e_ee|| [cm]"]) == pytest.approx(mx, rel=1e-12)
        assert float(r[RATIO]) == pytest.approx(mean / want[comp, base][1], rel=1e-12)
        assert float(r["max|yaw error| [deg]"]) == pytest.approx(yaw, rel=1e-12, abs=1e-12)
    return got


def test_beyond_the_paper_section_reads_the_paper_and_ee_first_runs(short_run):
    from aeroarm.reproduce.beyond import RATIO, TABLE_TITLE
    from aeroarm.reporting.page import slug
    # The section, its table and figure, with the numbers of the disturbed helix runs: the paper's NDOBC +
    # NDOB arm and ASMC beside NDOBC + ee_first on the same references, disturbances and seed.
    out, res, _ = short_run
    names = {r.job.name for r in res.runs}
    assert "helix_under_ee_first__disturbed__decoupled" in names
    assert not [n for n in names if "tilt" in n]  # (the tilt runs: the coupled plant only)
    assert "helix_under_ee_mpc__disturbed-10s__decoupled" in names
    got = _check_beyond_table(out, res, "decoupled")
    U, U10 = "under-actuated helix", "under-actuated helix, first 10 s"
    assert list(got) == [(U, "NDOBC + NDOB arm (paper)"), (U, "ASMC + ASMC arm (paper)"), (U, "NDOBC + ee_first"),
                         (U10, "NDOBC + NDOB arm (paper)"), (U10, "NDOBC + ee_first"), (U10, "NDOBC + ee_mpc")]
    ee = float(got[U, "NDOBC + ee_first"]["mean||e_ee|| [cm]"])
    ndob = float(got[U, "NDOBC + NDOB arm (paper)"]["mean||e_ee|| [cm]"])
    assert ee < 0.1 * ndob  # issue 13's target, on this shortened run too
    # the two end-effector-first arms on the same (shortened) run: ee_mpc beside ee_first and the paper's NDOBC
    short = [r for k, r in got.items() if k[0] == U10]
    assert [r["run"] for r in short] == [f"{s}__disturbed-10s__decoupled" for s in
                                         ("helix_under_ndobc", "helix_under_ee_first", "helix_under_ee_mpc")]
    mpc = short[2]
    assert mpc["status"] == "completed" and float(mpc[RATIO]) < 0.1
    text = res.index_html.read_text(encoding="utf-8")
    i = text.index("<h2>Beyond the paper</h2>")
    section = text[i:text.index("</section>", i)]
    assert f"NDOBC + ee_first: mean {ee:.3g} cm" in section and f"mean {ndob:.3g} cm" in section
    assert (out / "figures" / "beyond-decoupled-under-actuated-helix-end-effector-error.png").is_file()
    # the paper's claims read the paper's runs alone: the section's runs are not in any claim's measurement
    assert not [c for c in res.claims if "ee_first" in c.measured]


def test_beyond_the_paper_on_the_coupled_plant_adds_the_tilt_and_leaves_the_claims_alone(tmp_path):
    kw = {"plants": ("coupled",), "duration": 1.0, "figures": False, "extras": False, "processes": 2,
          "progress": lambda *a: None}
    with_b = reproduce(tmp_path / "b", **kw)
    without = reproduce(tmp_path / "n", beyond=False, **kw)
    got = _check_beyond_table(tmp_path / "b", with_b, "coupled")
    assert [k[1] for k in got] == ["NDOBC + NDOB arm (paper)", "ASMC + ASMC arm (paper)", "NDOBC + ee_first",
                                   "NDOBC + NDOB arm (paper)", "NDOBC + ee_first",
                                   "NDOBC, level (paper)", "NDOBC, lateral: tilt"]  # (ee_mpc: only with mpc=True)
    for key in (("fully actuated helix", "NDOBC, lateral: tilt"),):
        scen = (tmp_path / "b" / "runs" / got[key]["run"] / "scenario.yaml").read_text(encoding="utf-8")
        assert "lateral: tilt" in scen, label
    assert "Beyond the paper" in with_b.index_html.read_text(encoding="utf-8")
    assert "Beyond the paper" not in without.index_html.read_text(encoding="utf-8")
    assert not list((tmp_path / "n" / "tables").glob("Beyond*"))
    # the paper's claims and their verdicts do not change with the section's runs
    assert [c.as_row() for c in with_b.claims] == [c.as_row() for c in without.claims]
    # ee_first, the NDOBC's tilt; the first 10 s of NDOBC and ee_first (ee_mpc's run only when asked)
    assert len(with_b.runs) == len(without.runs) + 4
    assert not [r for r in with_b.runs if "ee_mpc" in r.job.name]


def test_claims_have_hard_and_soft_parts_as_in_e3(short_run):
    _, res, _ = short_run
    parts = {(c.id, c.part) for c in res.claims}
    for spec in CLAIMS:
        assert ((spec.id, HARD) in parts) == (spec.hard is not None)
        assert ((spec.id, SOFT) in parts) == (spec.soft is not None)
    soft = [c for c in res.claims if c.part == SOFT]
    assert all(c.holds == "soft" and c.soft_holds is not None for c in soft)
    assert all("soft check would hold" in c.measured for c in soft)
    assert res.claim("9", "decoupled", SOFT).holds == "soft"


def test_every_library_scenario_runs_shortened_on_both_plants():
    names = sorted(p.stem for p in LIBRARY_DIR.glob("*.yaml"))
    assert {"helix_under_ndobc", "helix_full_asmc", "hover_sampling_asmc", "hover_open_loop"} <= set(names)
    for name in names:
        for plant in ("decoupled", "coupled"):
            for extra in ([], list(IDEAL_OVERRIDES)):
                b = load_and_build(name, ["sim.duration=0.5", f"sim.plant={plant}", *extra])
                res = run_built(b)
                assert res.status == "completed", (name, plant, extra, res.message)
                assert res.t_end == pytest.approx(0.5)


def test_reproduce_is_deterministic_over_process_counts(tmp_path):
    kw = {"plants": ("coupled",), "duration": 1.0, "figures": False, "extras": False,
          "progress": lambda *a: None}
    r1 = reproduce(tmp_path / "p1", processes=1, **kw)
    r2 = reproduce(tmp_path / "p2", processes=2, **kw)
    tabs = sorted(p.name for p in (tmp_path / "p1" / "tables").glob("*.csv"))
    assert tabs == sorted(p.name for p in (tmp_path / "p2" / "tables").glob("*.csv"))
    assert any(t.startswith("Table-1") for t in tabs)
    for name in tabs:
        a = (tmp_path / "p1" / "tables" / name).read_text(encoding="utf-8")
        b = (tmp_path / "p2" / "tables" / name).read_text(encoding="utf-8")
        if name == "Runs.csv":  # wall times differ; everything else must not
            a, b = ([{k: v for k, v in r.items() if k not in ("wall time [s]", "real-time factor")}
                     for r in csv.DictReader(x.splitlines())] for x in (a, b))
        assert a == b, name
    assert [(c.id, c.part, c.holds, c.measured) for c in r1.claims] == \
           [(c.id, c.part, c.holds, c.measured) for c in r2.claims]
    for job in paper_jobs(("coupled",), duration=1.0, extras=False):
        la = (tmp_path / "p1" / "runs" / job.name / "log.parquet").read_bytes()
        lb = (tmp_path / "p2" / "runs" / job.name / "log.parquet").read_bytes()
        assert la == lb, job.name


def test_figures_drawn_in_worker_processes_are_those_drawn_serially_and_svg_is_written_when_asked(tmp_path):
    # processes=2: the runs in threads, the figures in forked workers as each group of runs ends;
    # processes=1: everything in this process, one after the other. The same PNG files, byte for byte;
    # formats png,svg adds an SVG of each figure, png alone writes none.
    import xml.etree.ElementTree as ET
    kw = {"plants": ("decoupled",), "duration": 1.0, "extras": False, "beyond": False,
          "progress": lambda *a: None}
    reproduce(tmp_path / "serial", processes=1, formats="png,svg", **kw)
    reproduce(tmp_path / "parallel", processes=2, **kw)
    figs = {d: sorted((tmp_path / d / "figures").glob("*.png")) for d in ("serial", "parallel")}
    assert [p.name for p in figs["serial"]] == [p.name for p in figs["parallel"]]
    assert len(figs["serial"]) == 21  # 4 helix scenarios x 4 figures, hover 3 + 2
    for a, b in zip(figs["serial"], figs["parallel"]):
        assert a.read_bytes() == b.read_bytes(), a.name
    svgs = sorted((tmp_path / "serial" / "figures").glob("*.svg"))
    assert [p.stem for p in svgs] == [p.stem for p in figs["serial"]]
    assert all(ET.parse(p).getroot().tag.endswith("svg") for p in svgs)
    assert not list((tmp_path / "parallel" / "figures").glob("*.svg"))


# -- inputs and entry point -------------------------------------------------------------------------
def test_bad_plants_duration_and_processes_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="plants"):
        reproduce(tmp_path, plants=("rigid",))
    with pytest.raises(ConfigError, match="duration"):
        paper_jobs(("decoupled",), duration=-1.0)
    with pytest.raises(ConfigError, match="--plant"):
        plants_of("all")
    with pytest.raises(ConfigError, match="processes"):
        reproduce(tmp_path, plants=("decoupled",), processes=0, duration=0.1, figures=False, extras=False)
    with pytest.raises(ConfigError, match="formats"):
        reproduce(tmp_path / "f", plants=("decoupled",), duration=0.1, formats=("png", "pdf"))
    assert not (tmp_path / "f").exists()  # refused before anything is written
    assert plants_of("both") == ("decoupled", "coupled") and plants_of("coupled") == ("coupled",)


def test_reproduce_cli_refuses_a_figure_format_in_one_line_before_writing(tmp_path, capsys):
    from aeroarm.cli import main

    out = tmp_path / "o"
    assert main(["reproduce", "--out", str(out), "--formats", "png,jpg"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--formats: got 'png,jpg'" in err[0] and "png,svg" in err[0], err
    assert not out.exists()


def test_ideal_case_drops_disturbances_and_uncertainty():
    b = load_and_build("hover_sampling_asmc", list(case_overrides("hover_sampling_asmc", "ideal")))
    assert b.spec.disturbances == [] and b.plant_platform is b.platform
    d = load_and_build("hover_sampling_asmc", list(case_overrides("hover_sampling_asmc", "disturbed")))
    assert d.plant_platform.total_mass > d.platform.total_mass
    s2 = load_and_build("helix_under_asmc", list(case_overrides("helix_under_asmc", "disturbed-scale2")))
    assert [x.scale for x in s2.spec.disturbances] == [2.0, 2.0, 2.0]
    rest = load_and_build("helix_under_asmc", list(case_overrides("helix_under_asmc", "ideal-rest")))
    assert np.all(rest.initial.v_W == 0.0) and rest.spec.disturbances == []


def test_windows_scale_with_shortened_runs():
    assert Windows.for_duration(None) == Windows() and Windows.for_duration(30.0).settle == 5.0
    w = Windows.for_duration(3.0)
    assert w.settle == pytest.approx(0.5) and w.hover_end == pytest.approx(3.0) and w.factor == pytest.approx(0.1)


def test_default_progress_prints_only_to_a_terminal(capsys, monkeypatch):
    default_progress(1, 2, "run a")
    assert capsys.readouterr().err == ""  # pytest's stderr is not a terminal

    class Tty:
        def __init__(self):
            self.text = ""

        def isatty(self):
            return True

        def write(self, s):
            self.text += s

        def flush(self):
            pass

    tty = Tty()
    monkeypatch.setattr("sys.stderr", tty)
    default_progress(1, 2, "run a")
    assert tty.text == "[1/2] run a\n"


def test_main_reproduce_prints_report_and_hard_counts(tmp_path, capsys, monkeypatch):
    from aeroarm.reproduce import pipeline

    real = pipeline.reproduce

    def short(out, **kw):
        return real(out, **{**kw, "duration": 0.2, "figures": False, "extras": False, "processes": 1})

    monkeypatch.setattr(pipeline, "reproduce", short)
    assert main_reproduce(tmp_path / "r", "decoupled") == 0
    out = capsys.readouterr().out
    assert f"report: {tmp_path / 'r' / 'index.html'}" in out
    assert "decoupled: " in out and "hard claims hold" in out


# -- the checks on synthetic inputs (each must be able to fail) ------------------------------------
def test_sd_over_mean_rule_of_item_13():
    t = np.linspace(0.0, 30.0, 30001)
    d = np.sin(2 * np.pi * 0.3 * t)
    mean, sd = float(np.mean(np.abs(d))), float(np.std(d))
    assert sd / mean == pytest.approx(math.pi / (2 * math.sqrt(2)), rel=1e-3)
    ok = C.sd_over_mean_sane([("A", "a", mean, sd), ("A", "b", 2 * mean, 2 * sd)])
    assert ok.holds and ok.values["checked"] == 2
    # a constant offset (SD/Mean ~ 0) in a large entry fails ...
    bad = C.sd_over_mean_sane([("A", "a", 1.0, 0.1), ("A", "b", 2 * mean, 2 * sd)])
    assert not bad.holds and "a 0.1" in bad.measured
    # ... a spike (SD/Mean 7) too; a small entry (< 10 % of its group's largest) is not checked
    assert not C.sd_over_mean_sane([("A", "a", 1.0, 7.0)]).holds
    small = C.sd_over_mean_sane([("A", "a", 0.05, 0.0), ("A", "b", mean, sd)])
    assert small.holds and small.values["checked"] == 1
    # groups are apart: the small entry of group B is checked against B's largest only
    assert not C.sd_over_mean_sane([("B", "c", 0.05, 0.0), ("A", "b", mean, sd)]).holds
    assert not C.sd_over_mean_sane([]).holds


def test_spectral_peak_of_item_7():
    t = np.arange(0.0, 30.0 + 1e-9, 1e-3)
    x = 0.05 * np.sin(2 * np.pi * 0.2 * t + 0.3) + 0.01 * np.sin(2 * np.pi * 0.4 * t)
    assert C.spectral_peak_at(t, x, 0.2, t_min=5.0).holds
    assert not C.spectral_peak_at(t, x, 0.4, t_min=5.0).holds
    # E.3's +-0.05 Hz: 0.26 Hz is outside; (0.25 Hz, the y force, is on the edge and counts as inside)
    assert not C.spectral_peak_at(t, x, 0.26, t_min=5.0).holds
    y = 0.05 * np.sin(2 * np.pi * 0.3 * t)
    assert not C.spectral_peak_at(t, y, 0.2, t_min=5.0).holds
    assert C.pitch_settles(0.1).holds and not C.pitch_settles(0.6).holds


def test_tilt_band_of_item_6():
    m, g = 9.7254, 9.81
    ref_roll = (2 / math.pi) * math.degrees(math.atan(10 / (m * g)))
    ref_pitch = (2 / math.pi) * math.degrees(math.atan(8 / (m * g)))
    ok = C.tilt_sensitive(ref_roll, ref_pitch, 0.5, force_x=8, force_y=10, mass=m, g=g)
    assert ok.holds and ok.values["roll_ratio"] == pytest.approx(1.0)
    assert not C.tilt_sensitive(1.6 * ref_roll, ref_pitch, 0.5, force_x=8, force_y=10, mass=m, g=g).holds
    assert not C.tilt_sensitive(ref_roll, 0.4 * ref_pitch, 0.5, force_x=8, force_y=10, mass=m, g=g).holds
    # Mean(phi)[deg] >= 2 Mean(y)[cm]
    assert not C.tilt_sensitive(ref_roll, ref_pitch, ref_roll, force_x=8, force_y=10, mass=m, g=g).holds


def test_other_checks_can_fail():
    assert C.position_insensitive({"x": 1.0, "y": 2.0, "z": 0.1}).holds
    assert not C.position_insensitive({"x": 1.0, "y": 2.01, "z": 0.1}).holds
    assert C.ndobc_not_worse({"x": 0.1}, {"x": 0.2}).holds and not C.ndobc_not_worse({"x": 0.3}, {"x": 0.2}).holds
    assert C.estimate_tracks({"p": 0.1, "m": 0.3}).holds and not C.estimate_tracks({"p": 0.1, "m": 0.31}).holds
    assert C.arm_asmc_larger([0.05, 0.15, 0.2], [0.3, 0.8, 1.1]).holds
    assert not C.arm_asmc_larger([0.05, 0.5, 0.2], [0.3, 0.8, 1.1]).holds      # q2 ratio < 2
    assert not C.arm_asmc_larger([0.4, 0.15, 0.2], [0.3, 0.8, 1.1]).holds      # q1 ratio < 1
    assert not C.arm_asmc_larger([0.05, 0.1, 0.2], [0.3, 3.5, 1.1]).holds      # q2 above 3 deg
    assert C.ee_from_attitude(0.04, 0.01, 0.005).holds
    assert not C.ee_from_attitude(0.04, 0.03, 0.005).holds and not C.ee_from_attitude(0.04, 0.01, 0.03).holds
    assert C.full_actuated_ee(0.02, 0.035, 0.5, 0).holds
    for args in ((0.026, 0.035, 0.5, 0), (0.02, 0.041, 0.5, 0), (0.02, 0.035, 1.1, 0), (0.02, 0.035, 0.5, 1)):
        assert not C.full_actuated_ee(*args).holds
    pred = {"ee_pred": 0.2, "attitude_pred": 6.0}
    c = C.controllers_alike(0.21, 6.2, 1.0, 10.0, **pred)
    assert c.holds and not c.values["spec_band_holds"]  # as predicted; outside the spec's [0.25, 4]
    assert not C.controllers_alike(0.09, 6.0, 1.0, 10.0, **pred).holds  # end effector off its prediction
    assert not C.controllers_alike(0.2, 13.0, 1.0, 10.0, **pred).holds  # attitude off its prediction
    assert not C.controllers_alike(0.2, 6.0, 2.1, 10.0, **pred).holds  # control forces differ
    assert C.controllers_alike(0.5, 2.0, 1.0, 10.0, ee_pred=0.5, attitude_pred=2.0).values["spec_band_holds"]
    f = np.column_stack([np.sin(np.linspace(0, 10, 100)), np.zeros(100), 90 + np.zeros(100)])
    diff, spread = C.force_rms_difference(f, f + 0.01)
    assert diff == pytest.approx(0.01) and spread == pytest.approx(np.sqrt(np.mean((f - f.mean(0)) ** 2)))
    assert C.hover_holds(0.04, 1.0, 0.0, [1, 2, 1], [3, 7.5, 3]).holds
    for args in ((0.06, 1.0, 0.0), (0.04, 2.1, 0.0), (0.04, 1.0, 0.02)):
        assert not C.hover_holds(*args, [1, 2, 1], [3, 7.5, 3]).holds
    assert not C.hover_holds(0.04, 1.0, 0.0, [1, 7.5, 1], [3, 7.5, 3]).holds  # at the clip is not below it
    # the branch-cut transient: measured peak against the linear prediction
    ok = C.hover_holds(0.02, 1.0, 0.0, [1, 2, 1], [3, 7.5, 3], release=(0.066, 0.064), ee_max_all_m=0.07)
    assert ok.holds and "does not hold" in ok.measured  # the spec's 5 cm over the transient is reported
    assert not C.hover_holds(0.02, 1.0, 0.0, [1, 2, 1], [3, 7.5, 3], release=(0.10, 0.064)).holds
    assert not C.hover_holds(0.02, 1.0, 0.0, [1, 2, 1], [3, 7.5, 3], release=(0.03, 0.064)).holds
    assert not C.hover_holds(0.06, 1.0, 0.0, [1, 2, 1], [3, 7.5, 3], release=(0.066, 0.064)).holds
    t = np.linspace(0, 10, 1001)
    roll = np.where(t < 2, 0.1, 0.01)
    assert C.initial_attitude_variation(t, roll).holds
    assert not C.initial_attitude_variation(t, np.full_like(t, 0.01)).holds


# -- the full reproduction (slow) -------------------------------------------------------------------
#: E.3 items that the spec makes CI assertions on the decoupled plant (their hard parts).
CI_HARD = ("5", "6", "7", "8", "10", "11", "12", "13", "14", "15", "16", "17")


@pytest.fixture(scope="module")
def full_decoupled(tmp_path_factory):
    res = reproduce(tmp_path_factory.mktemp("full") / "out", plants=("decoupled",), progress=lambda *a: None)
    assert res.all_runs_completed, [(r.job.name, r.status, r.message) for r in res.runs]
    return res


def _run_data(res, name):
    from aeroarm.reproduce.data import RunData
    rec = [r for r in res.runs if r.job.name == name]
    assert rec, name
    return RunData(rec[0])


@pytest.mark.slow
@pytest.mark.parametrize("ctrl", ["ndobc", "asmc"])
def test_full_reproduction_fully_actuated_helix_follows_the_linear_closed_loop(full_decoupled, ctrl):
    # Item 16's reference: the per-axis Table entries of the disturbed fully actuated helix are the
    # linear closed loops' responses to the Table D sinusoids (mean |.| = 2/pi amplitude).
    from aeroarm.metrics import paper_table
    from aeroarm.reproduce import predictions
    from aeroarm.reproduce.tables import UAV_STATES
    dist = _run_data(full_decoupled, f"helix_full_{ctrl}__disturbed__decoupled")
    ideal = _run_data(full_decoupled, f"helix_full_{ctrl}__ideal__decoupled")
    tab = paper_table(ideal.result, dist.result, UAV_STATES, 0.0)
    pred = predictions.helix_full(dist)
    for i, s in enumerate(("x", "y", "z")):
        assert tab[s].mean == pytest.approx(pred.position_mean_cm[i], rel=0.05), s
    for i, s in enumerate(("roll", "pitch", "yaw")):
        assert tab[s].mean == pytest.approx(pred.attitude_mean_deg[i], rel=0.1), s


#: E.3 items that hold on the coupled plant as well (hard parts). 14, 15 and 16 do not: the heavier
#: coupled hexarotor saturates a rotor at the helix's lateral-demand peaks (finding, docs/findings.md;
#: test_full_reproduction_coupled_fully_actuated_helix_saturates below).
COUPLED_HARD = ("5", "6", "7", "8", "10", "11", "12", "13", "17")


@pytest.fixture(scope="module")
def full_coupled(tmp_path_factory):
    res = reproduce(tmp_path_factory.mktemp("fullc") / "out", plants=("coupled",), progress=lambda *a: None,
                    figures=False, extras=False)
    assert res.all_runs_completed, [(r.job.name, r.status, r.message) for r in res.runs]
    return res


@pytest.mark.slow
@pytest.mark.parametrize("plant, claim_id", [("decoupled", c) for c in CI_HARD] + [("coupled", c) for c in COUPLED_HARD])
def test_full_reproduction_hard_claim(request, plant, claim_id):
    # One test per claim and plant, so that each finding shows with its measured values.
    res = request.getfixturevalue(f"full_{plant}")
    claims = [c for c in res.claims if c.part == HARD and c.id == claim_id and c.plant == plant]
    assert claims, claim_id
    for c in claims:
        assert c.holds == "yes", (c.id, c.check, c.measured)


@pytest.mark.slow
def test_full_reproduction_coupled_fully_actuated_helix_saturates(full_coupled):
    # The finding behind 14-16 on the coupled plant: rotors at their limit, and the allocator
    # (priority: force, roll/pitch, then yaw, spec C.3) gives up yaw, which wanders.
    for ctrl in ("ndobc", "asmc"):
        run = _run_data(full_coupled, f"helix_full_{ctrl}__disturbed__coupled")
        sat = run.col("saturated") > 0
        assert sat.sum() > 500, ctrl
        T = run.cols([c for c in run.result.columns if c.startswith("T_")])
        T_max = run.plant_platform.uav.T_max
        assert np.any(np.isclose(T[sat], T_max, rtol=1e-6)), ctrl
        yaw = np.degrees(np.abs(run.col("yaw")))
        assert yaw.max() > 5.0 and np.degrees(np.abs(run.cols(["roll", "pitch"]))).max() < yaw.max(), ctrl
