"""The sweep report: its interval code against closed forms and SciPy, coverage near nominal, the page."""

from __future__ import annotations

import io
import math
import re

import numpy as np
import pytest
from scipy import stats

from aeroarm.sweep.progress import SweepProgress
from aeroarm.sweep.stats import bootstrap_interval, ecdf, percentile, spearman, wilson_interval

REPS = 400
NOMINAL = 0.95
# three binomial standard deviations of a coverage estimated from REPS repetitions
TOL = 3 * math.sqrt(NOMINAL * (1 - NOMINAL) / REPS)


def test_wilson_matches_its_closed_form_and_scipy():
    for k, n in [(0, 10), (3, 10), (10, 10), (17, 250), (1, 1), (999, 1000)]:
        lo, hi = wilson_interval(k, n)
        ref = stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
        assert lo == pytest.approx(ref.low, abs=1e-12) and hi == pytest.approx(ref.high, abs=1e-12)
    # by hand: k = 0, n = 10, z = 1.959964: upper bound z^2 / (n + z^2)
    z = stats.norm.ppf(0.975)
    assert wilson_interval(0, 10)[1] == pytest.approx(z * z / (10 + z * z), rel=1e-12)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    for n in (7, 200, 1000, 6000):  # no failure / all failed: the bounds 0 and 1 exactly
        assert wilson_interval(0, n)[0] == 0.0 and wilson_interval(n, n)[1] == 1.0


@pytest.mark.parametrize("p,n", [(0.05, 100), (0.3, 50), (0.9, 400)])
def test_wilson_coverage_is_near_nominal(p, n):
    # exact coverage: the binomial probability of the k whose interval holds p
    ks = np.arange(n + 1)
    holds = np.array([lo <= p <= hi for lo, hi in (wilson_interval(int(k), n) for k in ks)])
    coverage = float(stats.binom.pmf(ks, n, p)[holds].sum())
    assert abs(coverage - NOMINAL) < 0.02, coverage
    # and from REPS simulated sweeps
    rng = np.random.default_rng(1)
    hits = [lo <= p <= hi for lo, hi in (wilson_interval(int(k), n) for k in rng.binomial(n, p, REPS))]
    assert abs(np.mean(hits) - NOMINAL) < TOL


def test_bootstrap_of_the_mean_agrees_with_the_t_interval_on_normal_data():
    x = np.random.default_rng(2).normal(3.0, 2.0, 400)
    est, lo, hi = bootstrap_interval(x, np.mean, seed=0)
    t_lo, t_hi = stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=stats.sem(x))
    assert est == x.mean()
    assert lo == pytest.approx(t_lo, abs=0.05 * (t_hi - t_lo)) and hi == pytest.approx(t_hi, abs=0.05 * (t_hi - t_lo))
    assert bootstrap_interval(x, np.mean, seed=0) == (est, lo, hi)  # seeded


@pytest.mark.parametrize("name,draw,stat,truth", [
    ("mean of an exponential", lambda r: r.exponential(1.0, 80), np.mean, 1.0),
    ("p95 of a normal", lambda r: r.normal(0.0, 1.0, 300), percentile(95), stats.norm.ppf(0.95)),
    ("median of a lognormal", lambda r: r.lognormal(0.0, 0.5, 100), percentile(50), 1.0),
])
def test_bootstrap_coverage_is_near_nominal(name, draw, stat, truth):
    rng = np.random.default_rng(3)
    hits = []
    for i in range(REPS):
        _, lo, hi = bootstrap_interval(draw(rng), stat, n_resamples=999, seed=i)
        hits.append(lo <= truth <= hi)
    assert abs(np.mean(hits) - NOMINAL) < TOL, (name, np.mean(hits))


def test_degenerate_samples():
    assert bootstrap_interval([2.0, 2.0, 2.0]) == (2.0, 2.0, 2.0)
    est, lo, hi = bootstrap_interval([1.0])
    assert est == 1.0 and math.isnan(lo) and math.isnan(hi)
    assert all(math.isnan(v) for v in bootstrap_interval([np.nan]))


def test_ecdf_and_spearman():
    v, F = ecdf([3.0, 1.0, np.nan, 2.0])
    assert v.tolist() == [1.0, 2.0, 3.0] and F.tolist() == [1 / 3, 2 / 3, 1.0]
    x = np.linspace(0, 1, 50)
    rho, p, n = spearman(x, np.exp(5 * x))  # any increasing function: rank correlation 1
    assert rho == pytest.approx(1.0) and n == 50
    y = np.random.default_rng(4).normal(size=50)
    assert spearman(x, y)[0] == pytest.approx(stats.spearmanr(x, y).statistic)
    assert math.isnan(spearman(x, np.ones(50))[0])


def test_progress_lines_plain_and_on_a_terminal():
    now = [0.0]
    plain = io.StringIO()
    line = SweepProgress(100, 20, plain, clock=lambda: now[0])
    for _ in range(40):
        now[0] += 0.5
        line.update(1)
    line.close()
    out = plain.getvalue().splitlines()
    # at the first run, then every 10 s of wall time, then at the end: 2 runs a second
    assert out == ["aeroarm: sweep 21 / 100 runs (21 %), 2 runs/s, ETA 40 s",
                   "aeroarm: sweep 41 / 100 runs (41 %), 2 runs/s, ETA 30 s",
                   "aeroarm: sweep 60 / 100 runs (60 %), 2 runs/s, ETA 20 s"]

    class Tty(io.StringIO):
        def isatty(self):
            return True

    tty = Tty()
    now[0] = 0.0
    line = SweepProgress(10, 0, tty, clock=lambda: now[0])
    for _ in range(10):
        now[0] += 1.0
        line.update(1)
    line.close()
    text = tty.getvalue()
    assert "\n" not in text and text.count("\r") == 11 and text.endswith("\r\033[K")
    assert "aeroarm: sweep 10 / 10 runs (100 %), 1 runs/s, ETA 0 s" in text


# -- the page -----------------------------------------------------------------------------------------
def _fake_sweep(folder):
    """A finished sweep folder with synthetic results: two controllers, one clearly better."""
    import json

    import pyarrow as pa
    import pyarrow.parquet as pq

    folder.mkdir()
    (folder / "sweep.yaml").write_text(
        "name: fake\nbase: hover_open_loop\nsamples: 200\nvary:\n  uncertainty.uav_mass: {uniform: [0.7, 1.3]}\n"
        "  disturbances[0].scale: {uniform: [0.5, 2.0]}\ngrid:\n  controller.uav: [good, bad]\n")
    (folder / "sweep.json").write_text(json.dumps({"name": "fake", "spec_hash": "0", "runs": 400}))
    rng = np.random.default_rng(5)
    mass = np.tile(rng.uniform(0.7, 1.3, 200), 2)
    scale = np.tile(rng.uniform(0.5, 2.0, 200), 2)
    ctrl = ["good"] * 200 + ["bad"] * 200
    err = np.where(np.array(ctrl) == "good", 0.01, 0.03) * mass ** 2 + 0.0005 * rng.normal(size=400)
    status = ["completed"] * 400
    status[250] = status[300] = "diverged"
    err[[250, 300]] = np.nan
    pq.write_table(pa.table({"run": np.arange(400), "status": status, "message": [""] * 400, "controller.uav": ctrl,
                             "uncertainty.uav_mass": mass, "disturbances[0].scale": scale, "seed": np.arange(400),
                             "ee_error_max_m": err, "ee_error_mean_m": err / 2, "wall_s": np.ones(400),
                             "host": ["h"] * 400}), folder / "results.parquet")
    return folder


def test_the_page_holds_its_sections_and_answers_the_question(tmp_path):
    from aeroarm.sweep.report import sweep_report

    page = sweep_report(_fake_sweep(tmp_path / "fake"))
    text = page.read_text()
    for heading in ("Sweep", "Answer", "criterion", "statistics", "failures", "sensitivity"):
        assert f">{heading}<" in text, heading
    for fig in ("ecdf", "failures", "scatter"):
        assert f'id="f-{fig}"' in text
    assert text.count("data:image/png;base64,") == 3
    assert not re.search(r"(src|href)=\"(?!data:|#)", text), "the page refers to another file"
    assert "<b>controller.uav=good</b>: yes" in text and "<b>controller.uav=bad</b>: no" in text
    crit = (tmp_path / "fake" / "report" / "tables" / "criterion.csv").read_text().splitlines()
    assert crit[0].startswith("group,controller.uav,runs,ee_error_max_m <= 0.02,fraction,wilson_low,wilson_high")
    fail = (tmp_path / "fake" / "report" / "tables" / "failures.csv").read_text().splitlines()
    assert fail[2].startswith("controller.uav=bad,bad,200,2,0.01,")
    sens = (tmp_path / "fake" / "report" / "tables" / "sensitivity.csv").read_text().splitlines()
    # the mass drives the error, the disturbance scale does not: ranked first, in each group
    assert sens[1].split(",")[2] == "uncertainty.uav_mass" and sens[1].endswith(",1")
    stats_csv = (tmp_path / "fake" / "report" / "tables" / "statistics.csv").read_text()
    assert "mean_low" in stats_csv and "p95_high" in stats_csv
    # the scatter's SVG holds its 400 points as one image, not 400 vector markers (vector axes and text)
    svg = (tmp_path / "fake" / "report" / "figures" / "scatter.svg").read_text()
    assert "<image" in svg and svg.count("<use xlink:href=\"#m") < 50  # (markers; glyphs are #DejaVuSans-*)


def test_an_unfinished_sweep_has_no_report_yet(tmp_path):
    from aeroarm.errors import ConfigError
    from aeroarm.sweep.report import sweep_report

    d = _fake_sweep(tmp_path / "fake")
    (d / "results.parquet").unlink()
    with pytest.raises(ConfigError, match=r"a finished sweep \(results.parquet; 0 of 400 runs recorded"):
        sweep_report(d)


def test_the_report_command(tmp_path, capsys):
    from aeroarm.cli import main

    d = _fake_sweep(tmp_path / "fake")
    assert main(["sweep", "report", str(d), "--out", str(tmp_path / "page")]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {tmp_path / 'page' / 'index.html'}"
    assert (tmp_path / "page" / "tables" / "sensitivity.csv").is_file()
    (tmp_path / "plain").mkdir()
    assert main(["sweep", "report", str(tmp_path / "plain")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "DIR: got" in err[0] and "a sweep folder (written by aeroarm sweep" in err[0]
    assert not (tmp_path / "plain" / "report").exists()
