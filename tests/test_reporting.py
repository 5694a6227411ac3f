"""Reporting: figures (PNG/SVG), tables (CSV/Markdown), the self-contained report page, run reports."""

from __future__ import annotations

import base64
import csv
import io
import json
import xml.etree.ElementTree as ET
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from aeroarm import __version__
from aeroarm.errors import ConfigError
from aeroarm.metrics import ee_error, paper_table
from aeroarm.reporting import (
    Claim,
    controller_columns,
    load_run,
    main_report,
    plot_controls,
    plot_ee_error,
    plot_estimates,
    plot_ideal_vs_disturbed,
    plot_states,
    render_report,
    report_runs,
    save_figure,
    write_table,
)
from aeroarm.reporting import plots
from aeroarm.reporting.plots import decimate, figure_bytes, recycle, recycled_figures
from aeroarm.scenarios.build import load_and_build, run_built, run_to_dir
from aeroarm.simulation.result import SimResult

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


class _Page(HTMLParser):
    """Collects tags, attributes and text of a page."""

    def __init__(self):
        super().__init__()
        self.tags: list[str] = []
        self.imgs: list[str] = []
        self.links: list[tuple[str, str, str]] = []  # (tag, attribute, value) of every src / href
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        for k, v in attrs:
            if k in ("src", "href"):
                self.links.append((tag, k, v or ""))
            if tag == "img" and k == "src":
                self.imgs.append(v or "")

    def handle_data(self, data):
        self.text.append(data)


def _parse(path: Path) -> _Page:
    p = _Page()
    p.feed(path.read_text(encoding="utf-8"))
    p.close()
    return p


def _check_png(data: bytes) -> None:
    assert data[:8] == PNG_MAGIC


def _check_svg(path: Path) -> None:
    root = ET.parse(path).getroot()
    assert root.tag.endswith("svg")


@pytest.fixture(scope="module")
def runs():
    base = {"platform": "hexa", "sim": {"duration": 1.0, "plant": "decoupled", "log_rate": 200}}
    b0 = load_and_build(base)
    ideal = run_built(b0)
    dist = run_built(load_and_build({**base, "disturbances": [{"type": "sinusoid", "target": "uav_force"}]}))
    return b0.platform, ideal, dist


# -- figures ------------------------------------------------------------------------------------------
def test_plots_return_figure_and_axes_with_units(runs, tmp_path):
    platform, ideal, dist = runs
    fig, axes = plot_ideal_vs_disturbed(ideal, dist)
    assert axes.shape == (3, 3)
    assert axes[0, 0].get_ylabel() == "position [m]" and axes[1, 0].get_ylabel() == "Euler angles [deg]"
    assert axes[2, 2].get_ylabel() == "joints [deg]" and axes[2, 2].get_xlabel() == "t [s]"
    labels = [t.get_text() for t in axes[0, 1].get_legend().get_texts()]
    assert labels == ["ideal", "disturbed", "reference"]
    # the disturbed line carries the data (y in m; short run: no decimation), angles in deg
    assert np.array_equal(axes[0, 1].get_lines()[1].get_ydata(), dist["p_y"])
    assert np.allclose(axes[2, 1].get_lines()[0].get_ydata(), np.degrees(ideal["q_2"]))
    fig2, ax2 = plot_controls(dist)
    assert ax2.shape == (3, 3) and ax2[0, 2].get_ylabel() == "force f (body) [N]"
    assert ax2[2, 0].get_ylabel() == "joint torque τ [N m]"
    fig3, ax3 = plot_states(ideal, groups=("position",))
    assert ax3.shape == (1, 3)
    with pytest.raises(ValueError, match="groups"):
        plot_states(ideal, groups=("velocity",))
    fig4, ax4 = plot_ee_error({"ideal": ee_error(ideal, platform), "disturbed": ee_error(dist, platform)})
    assert ax4.shape == (1, 4) and ax4[0, 3].get_ylabel() == "‖e_ee‖ [cm]"
    png, svg = save_figure((fig, axes), tmp_path / "sub" / "states")
    _check_png(png.read_bytes())
    _check_svg(svg)
    # nothing else (no temporary files) in the folder
    assert sorted(p.name for p in (tmp_path / "sub").iterdir()) == ["states.png", "states.svg"]


def test_plot_estimates_against_true_disturbance():
    t = np.arange(0, 2.0, 0.01)
    true = np.sin(2 * np.pi * t)
    cols = {"t": t, "dist_p_x": true, "est_dp_x": 0.9 * true, "est_dp_y": 0 * t}
    res = SimResult(cols, "completed", "", 2.0)
    fig, axes = plot_estimates(res, ["est_dp_x", "est_dp_y"], ["dist_p_x", np.zeros_like(t)], unit="N",
                               labels=["Δp x", "Δp y"])
    assert axes.shape == (1, 2)
    assert axes[0, 0].get_ylabel() == "disturbance [N]" and axes[0, 0].get_title() == "Δp x"
    lines = axes[0, 0].get_lines()
    assert np.allclose(lines[0].get_ydata(), true) and np.allclose(lines[1].get_ydata(), 0.9 * true)
    assert controller_columns(res) == ["est_dp_x", "est_dp_y"]
    with pytest.raises(ValueError, match="one truth each"):
        plot_estimates(res, ["est_dp_x"], [])
    with pytest.raises(ValueError, match="not in the log"):
        plot_estimates(res, ["est_nope"], ["dist_p_x"])


# -- tables -------------------------------------------------------------------------------------------
def _spiky(n: int = 30001):
    """30 s at 1 kHz: a slow sine with two one-sample spikes that a stride steps over, and ends unlike
    their neighbours."""
    t = np.linspace(0.0, 30.0, n)
    y = 0.01 * np.sin(2 * np.pi * 0.2 * t)
    y[12345], y[777] = 5.0, -3.0
    y[0], y[-1] = 0.7, -0.4
    return t, y


def test_decimate_keeps_each_lines_extrema_and_ends():
    t, y = _spiky()
    stride = int(np.ceil(t.size / 2000))
    assert 5.0 not in y[::stride] and -3.0 not in y[::stride]  # a stride (every 16th sample) loses both
    td, yd = decimate(t, y, 2000)
    assert 1000 < td.size <= 2000 and np.all(np.diff(td) > 0)
    assert np.array_equal(y[np.searchsorted(t, td)], yd)  # samples of the series, none made up
    assert yd.max() == 5.0 and td[np.argmax(yd)] == t[12345]
    assert yd.min() == -3.0 and td[np.argmin(yd)] == t[777]
    assert (td[0], yd[0], td[-1], yd[-1]) == (t[0], 0.7, t[-1], -0.4)
    # every stretch of 1/50 of the run keeps its own extrema to within one bucket's reach
    for a in range(0, t.size - 600, 600):
        seg = slice(a, a + 600)
        inside = (td >= t[seg][0]) & (td <= t[seg][-1])
        assert yd[inside].max() <= y[seg].max() and yd[inside].min() >= y[seg].min()
        near = (td >= t[max(a - 40, 0)]) & (td <= t[min(a + 640, t.size - 1)])
        assert yd[near].max() >= y[seg].max() and yd[near].min() <= y[seg].min()
    # short series come back whole; a gap (NaN) stays a gap, the finite extrema stay
    assert np.array_equal(decimate(t[:50], y[:50], 2000)[1], y[:50])
    y_gap = y.copy()
    y_gap[20000:20100] = np.nan
    _, yg = decimate(t, y_gap, 2000)
    assert np.isnan(yg).any() and np.nanmax(yg) == 5.0 and np.nanmin(yg) == -3.0
    with pytest.raises(ValueError, match="max_points"):
        decimate(t, y, 3)


def test_long_lines_are_drawn_with_their_spikes():
    t, y = _spiky()
    cols = {"t": t, "p_x": y, "p_y": -y, "p_z": 0 * t}
    fig, axes = plot_states(SimResult(cols, "completed", "", 30.0), groups=("position",), reference=False)
    for ax, (top, bottom) in ((axes[0, 0], (5.0, -3.0)), (axes[0, 1], (3.0, -5.0))):
        line = ax.get_lines()[0]
        assert line.get_ydata().size <= 4000  # (plots.MAX_POINTS)
        assert (line.get_ydata().max(), line.get_ydata().min()) == (top, bottom)
        assert line.get_xdata()[-1] == 30.0


def _column_envelope(X, Y) -> dict[int, tuple[float, float]]:
    """Pixel column c -> (lowest, highest) y of the polyline (X, Y) over c <= x < c + 1: its vertices in
    the column and the points where its segments cross the column's sides."""
    X, Y = np.asarray(X, float), np.asarray(Y, float)
    env: dict[int, list[float]] = {}
    for c, y in zip(np.floor(X).astype(int), Y):
        env.setdefault(int(c), []).append(float(y))
    for b in range(int(np.floor(X[0])) + 1, int(np.floor(X[-1])) + 1):  # each column side the line crosses
        i = int(np.searchsorted(X, b, side="right")) - 1  # the segment (i, i + 1) with X[i] <= b < X[i + 1]
        if i + 1 < X.size and X[i] < b:
            y = float(Y[i] + (Y[i + 1] - Y[i]) * (b - X[i]) / (X[i + 1] - X[i]))
            env.setdefault(b - 1, []).append(y)
            env.setdefault(b, []).append(y)
    return {c: (min(v), max(v)) for c, v in env.items()}


def _noisy(n: int = 30001):
    """``_spiky`` with fast noise (many samples a pixel column, each column's extremes inside it)."""
    t, y = _spiky(n)
    y = y + 0.05 * np.random.default_rng(3).standard_normal(n) * (t > 20)
    return t, y


def test_a_long_line_is_drawn_through_its_envelope_at_the_figures_resolution(monkeypatch):
    # The path Agg is given for a 30001-sample line, in the pixels of the PNG (80 and 110 dpi): in every
    # pixel column it spans what all the samples span (vertices and the segments crossing its sides), from
    # at most four samples a column; and the image is that of all the samples, to a pixel.
    from matplotlib.patheffects import AbstractPathEffect
    t, y = _noisy()
    drawn = []
    draw = AbstractPathEffect.draw_path

    def record(self, renderer, gc, tpath, affine, rgbFace=None):
        drawn.append((affine.transform(tpath.vertices), affine.frozen()))
        return draw(self, renderer, gc, tpath, affine, rgbFace)

    monkeypatch.setattr(AbstractPathEffect, "draw_path", record)
    from PIL import Image
    for dpi in (80, 110):
        fig, axes = plots._new_figure(1, 1)
        line = plots.plot_line(axes[0, 0], t, y, "-", lw=1.1, antialiased=False)
        assert line.get_xdata().size <= plots.MAX_POINTS  # (what the line holds: limits, legend placement)
        drawn.clear()
        png = figure_bytes(fig, "png", dpi=dpi)
        ((path, affine),) = drawn
        full = affine.transform(np.column_stack([t, y]))  # (every sample, in the pixels of this rendering)
        want, got = _column_envelope(full[:, 0], full[:, 1]), _column_envelope(path[:, 0], path[:, 1])
        assert got == want
        columns = len(want)
        assert 100 < columns < 400 and path.shape[0] <= 8 * columns < t.size / 10
        # the image against that of a figure drawing every sample
        fig_all, axes_all = plots._new_figure(1, 1)
        axes_all[0, 0].plot(t, y, "-", lw=1.1, antialiased=False)
        a, b = (np.asarray(Image.open(io.BytesIO(x)).convert("RGB")).astype(int)
                for x in (png, figure_bytes(fig_all, "png", dpi=dpi)))
        a, b = ((np.abs(x - (31, 119, 180)).sum(axis=2) < 60) for x in (a, b))  # the line's pixels (C0)
        lit = a.any(axis=0)
        assert np.array_equal(lit, b.any(axis=0)) and lit.sum() >= columns - 2
        a, b = a[:, lit], b[:, lit]
        top = [np.argmax(m, axis=0) for m in (a, b)]
        bottom = [m.shape[0] - 1 - np.argmax(m[::-1], axis=0) for m in (a, b)]
        assert np.abs(top[0] - top[1]).max() <= 1 and np.abs(bottom[0] - bottom[1]).max() <= 1
        assert (a != b).sum() < 0.02 * b.sum()


def test_envelope_indices_keep_ends_extremes_and_gaps():
    x = 0.05 * np.arange(60)  # three pixel columns of 20 samples
    y = np.zeros(60)
    y[7], y[12] = 5.0, -2.0  # column 0: a peak and a trough inside
    y[20:40] = np.arange(20.0)  # column 1: rising (its ends are its extremes)
    y[45] = np.nan  # column 2: a gap
    keep = plots.envelope_indices(x, y)
    assert keep.tolist() == [0, 6, 7, 8, 11, 12, 13, 19] + [20, 21, 38, 39] + list(range(40, 60))
    assert plots.envelope_indices(x[::-1], y) is None  # (not a time axis: drawn whole)
    t, yy = _noisy()
    k = plots.envelope_indices(t * 7.0, yy)  # 211 columns
    assert k.size <= 8 * 211 and yy[k].max() == 5.0 and yy[k].min() == yy.min() and (k[0], k[-1]) == (0, t.size - 1)


def test_each_distinct_text_is_rasterized_once_and_drawn_as_agg_draws_it(monkeypatch):
    # A text at a whole pixel: the same pixels as Matplotlib's Agg, at any angle; drawn again (another
    # figure, another place), its bitmap is not made again.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.transforms import IdentityTransform

    def page(canvas):
        fig = Figure(figsize=(3, 2), dpi=100)
        canvas(fig)
        for i, (s, angle) in enumerate((("Δp_x (inertial) [N m]", 0), ("joints [deg]", 90), ("−0.25", 0))):
            fig.text(20 + 60 * i, 40 + 30 * i, s, rotation=angle, transform=IdentityTransform(), fontsize=9)
        return fig

    plots._TEXT_BITMAPS.clear()
    made = []
    make = plots.TextBitmapRenderer._text_bitmap
    monkeypatch.setattr(plots.TextBitmapRenderer, "_text_bitmap",
                        lambda self, *a: made.append(a[0]) or make(self, *a))
    ours = figure_bytes(page(plots.TextBitmapCanvas), "png", dpi=100)
    agg = figure_bytes(page(FigureCanvasAgg), "png", dpi=100)
    from PIL import Image
    a, b = (np.asarray(Image.open(io.BytesIO(x))) for x in (ours, agg))
    assert np.array_equal(a, b) and (a[..., :3] < 128).any()
    assert sorted(made) == sorted(["Δp_x (inertial) [N m]", "joints [deg]", "−0.25"])
    figure_bytes(page(plots.TextBitmapCanvas), "png", dpi=100)
    assert len(made) == 3  # (the same texts again: no bitmap made)
    figure_bytes(page(plots.TextBitmapCanvas), "png", dpi=90)
    assert len(made) == 6  # (another resolution: new bitmaps)
    # the figures of this module are drawn on it
    fig, _ = plot_states(SimResult({"t": np.arange(3.0), "p_x": np.zeros(3)}, "completed", "", 2.0),
                         groups=("position",), reference=False)
    assert isinstance(fig.canvas, plots.TextBitmapCanvas)


def test_a_recycled_figure_renders_as_a_new_one(runs):
    # Three figures of one layout (3 x 3 panels, titled) with other lines, legends and limits: drawn
    # again into the figures handed back, each renders to the bytes of a new figure.
    platform, ideal, dist = runs

    def draw():
        return [plot_states({"ideal": ideal, "disturbed": dist}, legends="first")[0], plot_controls(dist)[0],
                plot_ideal_vs_disturbed(dist, ideal, title="other", groups=("attitude", "position"))[0]]

    fresh = [figure_bytes(f, "png") for f in draw()]
    plots._KEPT.clear()
    with recycled_figures():
        first = draw()
        for f in first:
            figure_bytes(f, "png")
            recycle(f)
        again = draw()
        assert {id(f) for f in again} == {id(f) for f in first}
        assert id(again[0]) == id(first[1]) and id(again[1]) == id(first[0])  # states over controls, and back
        assert [figure_bytes(f, "png") for f in again] == fresh
    assert all(new is not f for new in draw() for f in first)  # outside the block: new figures


def test_write_table_csv_and_markdown(tmp_path):
    rows = [{"state": "x", "Mean": 0.123456789, "N": 3}, {"state": "roll", "Mean": 13.6, "N": 3}]
    c, m = write_table(rows, tmp_path / "t1")
    back = list(csv.DictReader(io.StringIO(c.read_text())))
    assert back[0]["state"] == "x" and float(back[0]["Mean"]) == 0.123456789 and back[1]["N"] == "3"
    md = m.read_text().splitlines()
    assert md[0] == "| state | Mean | N |" and md[1] == "|---|---|---|" and md[2] == "| x | 0.1235 | 3 |"
    # a mapping of columns and a PaperTable are table-like too
    write_table({"a": [1.0, 2.0], "b": ["u", "v"]}, tmp_path / "t2")
    assert (tmp_path / "t2.csv").read_text().splitlines() == ["a,b", "1.0,u", "2.0,v"]
    with pytest.raises(ValueError, match="different lengths"):
        write_table({"a": [1.0, 2.0], "b": ["u"]}, tmp_path / "t3")


# -- the page -----------------------------------------------------------------------------------------
def test_render_report_is_self_contained(runs, tmp_path):
    platform, ideal, dist = runs
    tab = paper_table(ideal, dist, ("x", "y", "roll"))
    claims = [
        Claim("5", "position is insensitive", "Mean(x,y,z) = 0.4 cm", "<= 2 cm", "yes", "decoupled"),
        {"id": "8", "claim": "ASMC keeps the heading", "measured": "0.7 deg", "check": "<= 1 deg",
         "holds": False, "plant": "coupled"},
        Claim("16", "ratios logged", "1.3", "in [0.25, 4]", "soft"),
    ]
    fig, _ = plot_states({"ideal": ideal, "disturbed": dist})
    out = tmp_path / "rep"
    index = render_report(
        out, title="Table 1 <analogue>", sections={"About": "First paragraph.\n\nSecond & last."},
        tables={"Table 1": tab, "extra": {"k": ["a"], "v": [1.5]}},
        figures={"states": (fig, "ideal vs disturbed"), "controls": plot_controls(dist)},
        claims=claims, scenarios={"hover": "name: hover\nsim: {duration: 1}\n", "as dict": {"a": [1, 2]}},
        version="9.9.9",
    )
    assert index == out / "index.html"
    page = _parse(index)
    html_text = index.read_text(encoding="utf-8")
    assert len(page.imgs) == 2
    for src in page.imgs:
        assert src.startswith("data:image/png;base64,")
        _check_png(base64.b64decode(src.split(",", 1)[1]))
    for tag, attr, v in page.links:
        assert "http://" not in v and "https://" not in v, (tag, attr, v)
    assert not {"script", "link", "iframe"} & set(page.tags)
    assert "@import" not in html_text and "url(" not in html_text
    text = " ".join(page.text)
    assert "Table 1 <analogue>" in text and "9.9.9" in text and "Second & last." in text
    # the tables: values as displayed
    for row in tab.as_rows():
        assert f"{row['Mean']:.4g}" in text and f"{row['SD']:.4g}" in text
    assert "roll" in text and "deg" in text and "cm" in text
    # the claims table: every claim with its verdict
    for c in ("position is insensitive", "ASMC keeps the heading", "ratios logged", "<= 2 cm",
              "in [0.25, 4]"):
        assert c in text
    for verdict in ("yes", "no", "soft"):
        assert f'<tr class="{verdict}">' in html_text
    assert "name: hover" in text and "- 1" in text
    # files beside the page
    for stem in ("Table-1", "extra", "claims"):
        assert (out / "tables" / f"{stem}.csv").is_file() and (out / "tables" / f"{stem}.md").is_file()
    for stem in ("states", "controls"):
        _check_png((out / "figures" / f"{stem}.png").read_bytes())
        _check_svg(out / "figures" / f"{stem}.svg")
    assert "| 5 | position is insensitive |" in (out / "tables" / "claims.md").read_text()


def test_render_report_writes_the_figure_formats_asked_for(runs, tmp_path):
    platform, ideal, dist = runs
    fig, _ = plot_states(ideal)
    render_report(tmp_path / "png", title="t", figures={"states": fig}, formats=("png",))
    assert sorted(p.name for p in (tmp_path / "png" / "figures").iterdir()) == ["states.png"]
    assert "figures/states.svg" not in (tmp_path / "png" / "index.html").read_text(encoding="utf-8")
    render_report(tmp_path / "both", title="t", figures={"states": fig}, formats="png,svg")
    assert sorted(p.name for p in (tmp_path / "both" / "figures").iterdir()) == ["states.png", "states.svg"]
    _check_svg(tmp_path / "both" / "figures" / "states.svg")
    for bad in (("svg",), ("png", "jpg"), "pdf"):
        with pytest.raises(ConfigError, match="formats"):
            render_report(tmp_path / "bad", title="t", figures={"states": fig}, formats=bad)
    assert not (tmp_path / "bad").exists()


def test_claims_refuse_an_unknown_verdict(tmp_path):
    with pytest.raises(ValueError, match="expected one of"):
        Claim("1", "x", "y", "z", "maybe")
    with pytest.raises(ValueError, match="unknown keys"):
        render_report(tmp_path, title="t", claims=[{"id": 1, "claim": "c", "measured": "m", "check": "k",
                                                    "holds": "yes", "verdict": "?"}])


# -- run folders --------------------------------------------------------------------------------------
def test_report_runs_on_two_run_folders(tmp_path):
    a, b = tmp_path / "hover", tmp_path / "octo_gust"
    run_to_dir("hover_open_loop", a, ["sim.duration=0.5", "sim.log_rate=100"])
    run_to_dir({"name": "octo_sine", "platform": "octo",
                "sim": {"duration": 0.5, "plant": "decoupled", "log_rate": 100},
                "disturbances": [{"type": "sinusoid", "target": "uav_force"}]}, b)
    out = tmp_path / "report"
    index = main_report([a, b], out)
    assert index == out / "index.html" and index.is_file()
    page = _parse(index)
    assert len(page.imgs) == 6  # states, controls, end-effector error per run
    assert all(s.startswith("data:image/png;base64,") for s in page.imgs)
    assert all("http://" not in v and "https://" not in v for _, _, v in page.links)
    text = " ".join(page.text)
    assert "hover_open_loop" in text and "octo_sine" in text and "completed 0.5 s" in text
    assert "coupled" in text and "decoupled" in text and __version__ in text
    assert "aeroarm_version: " + __version__ in text  # the resolved scenario in <pre>
    figs = sorted(p.name for p in (out / "figures").iterdir())
    assert len(figs) == 12 and not [f for f in figs if f.endswith(".tmp")]
    for f in (out / "figures").iterdir():
        if f.suffix == ".png":
            _check_png(f.read_bytes())
        else:
            _check_svg(f)
    rows = list(csv.DictReader(io.StringIO((out / "tables" / "run-summary.csv").read_text())))
    assert [r["run"] for r in rows] == ["hover", "octo_gust"]
    summary = json.loads((a / "summary.json").read_text())
    assert float(rows[0]["position_error_max_m"]) == summary["metrics"]["position_error_max_m"]
    assert rows[1]["status"] == "completed" and float(rows[1]["ee_error_max_m"]) > 0.0


def test_load_run_refuses_a_folder_without_a_log(tmp_path):
    with pytest.raises(ConfigError, match="no log.parquet"):
        load_run(tmp_path)
    with pytest.raises(ConfigError, match="no such folder"):
        report_runs([tmp_path / "missing"], tmp_path / "out")
