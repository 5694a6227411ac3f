"""Figures of runs: states, control signals, disturbance estimates, end-effector error.

Every function returns ``(fig, axes)`` (a :class:`matplotlib.figure.Figure` and a 2-D array of
axes) and never shows anything. Figures are built on :class:`~matplotlib.figure.Figure` directly,
so no pyplot state and no interactive backend is involved (rendering uses Agg, through
:class:`TextBitmapCanvas`: each distinct text is rasterized once per process). :func:`save_figure`
writes PNG and SVG atomically.

``runs`` arguments take one :class:`~aeroarm.simulation.result.SimResult` or a mapping
``label -> SimResult`` (e.g. ``{"ideal": r0, "disturbed": r1}``). Units on the axes: m, deg,
N, N m, cm (end-effector error). A line of more than ``max_points`` samples is drawn through its
envelope per pixel column (:class:`PixelEnvelope`: what the image shows of it, at any resolution, with
a fraction of the points); ``legends="first"`` puts one legend in the first panel instead of one in each.
Inside :func:`recycled_figures`, figures handed back with :func:`recycle` are drawn over again.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg
from matplotlib.figure import Figure
from matplotlib.path import Path as MplPath
from matplotlib.patheffects import AbstractPathEffect
from matplotlib.transforms import Bbox

from ..config import atomic_write_bytes

#: Lines of more samples are drawn through their envelope per pixel column (:class:`PixelEnvelope`)
#: and hold at most this many (:func:`decimate`: each line keeps its extrema and ends).
MAX_POINTS = 4000
PANEL_SIZE = (3.6, 2.2)  # inches per subplot
DPI = 110
_RUN_STYLES = ("-", "--", "-.", ":")
_RAD2DEG = 180.0 / math.pi


def _runs(runs) -> dict:
    if isinstance(runs, Mapping):
        if not runs:
            raise ValueError("runs: expected at least one result")
        return dict(runs)
    if hasattr(runs, "columns"):
        return {"run": runs}
    raise TypeError(f"runs: expected a SimResult or a mapping label -> SimResult, got {type(runs).__name__}")


def envelope_indices(x_px, y) -> np.ndarray | None:
    """The samples that draw the same line as all of ``(x_px, y)`` at the resolution of ``x_px``.

    ``x_px`` are the samples' horizontal positions in pixels (non-decreasing, as a time axis maps a
    log), ``y`` their values in any coordinate monotonic in the vertical pixel position. Each pixel
    column ``floor(x_px)`` keeps its first and last sample (so the segments joining it to its
    neighbours are those of the whole line) and one lowest and one highest sample with the samples
    either side of each (so the line's vertical extent in the column, every peak and trough, is the
    whole line's, and so are the segments into and out of a spike, whose stroke can reach the next
    column); a column holding a non-finite value keeps all its samples (the gap Agg leaves in the
    line stays as it is). At most eight samples a column. Returns the sorted indices kept, or None
    when ``x_px`` is not non-decreasing or not finite (draw it all).
    """
    x_px = np.asarray(x_px, dtype=float)
    y = np.asarray(y, dtype=float)
    n = x_px.size
    if n < 3 or not np.isfinite(x_px).all():
        return None
    col = np.floor(x_px)
    step = np.diff(col)
    if (step < 0).any():
        return None
    starts = np.flatnonzero(np.concatenate([[True], step > 0]))
    lens = np.diff(np.append(starts, n))
    seg = np.repeat(np.arange(starts.size), lens)  # each sample's column (numbered from 0)
    keep = [starts, starts + lens - 1]
    with np.errstate(invalid="ignore"):
        for extreme in (np.minimum, np.maximum):
            hit = np.flatnonzero(y == extreme.reduceat(y, starts)[seg])  # (a column with a NaN: none)
            first = np.concatenate([[True], seg[hit][1:] != seg[hit][:-1]])  # its first such sample
            at = hit[first]
            keep += [at, np.maximum(at - 1, 0), np.minimum(at + 1, n - 1)]  # (and its neighbours: see above)
    bad = ~np.isfinite(y)
    if bad.any():
        has_bad = np.zeros(starts.size, dtype=bool)
        has_bad[seg[bad]] = True
        keep.append(np.flatnonzero(has_bad[seg]))
    return _sorted_once(keep, n)


def _sorted_once(indices, n: int) -> np.ndarray:
    """The distinct values of the index arrays ``indices`` (each in ``[0, n)``), sorted: a mask, not a
    sort (``np.unique`` hashes and sorts)."""
    mask = np.zeros(n, dtype=bool)
    for i in indices:
        mask[i] = True
    return np.flatnonzero(mask)


def decimate(t, y, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` thinned to at most ``max_points`` samples that draw the same line to the eye.

    The first and last samples are kept, and the samples between are cut into ``(max_points - 2) // 2``
    buckets of consecutive samples, each drawn by its smallest and its largest sample, in time order
    (min/max decimation): every peak and trough of the series stays on the line, where a stride (every
    k-th sample) steps over spikes shorter than k samples. A bucket's non-finite samples are chosen only
    if it has nothing else (the gap of a diverged run shows). A series of ``max_points`` samples or
    fewer comes back as it is.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape != y.shape or t.ndim != 1:
        raise ValueError(f"decimate: t {t.shape} and y {y.shape}, expected two 1-D arrays of one length")
    max_points = int(max_points)
    if max_points < 4:
        raise ValueError(f"decimate: max_points = {max_points}, expected at least 4")
    n = t.size
    if n <= max_points:
        return t, y
    inner = y[1:-1]
    m = inner.size
    size = -(-m // ((max_points - 2) // 2))  # samples per bucket (ceil): at most (max_points - 2) // 2 buckets
    buckets = -(-m // size)
    pad = buckets * size - m
    finite = np.isfinite(inner)
    lo = np.concatenate([np.where(finite, inner, np.inf), np.full(pad, np.inf)]).reshape(buckets, size)
    hi = np.concatenate([np.where(finite, inner, -np.inf), np.full(pad, -np.inf)]).reshape(buckets, size)
    start = np.arange(buckets) * size
    i_lo = np.minimum(start + np.argmin(lo, axis=1), m - 1)  # (a padded last bucket has a sample first)
    i_hi = np.minimum(start + np.argmax(hi, axis=1), m - 1)
    keep = _sorted_once([[0], 1 + i_lo, 1 + i_hi, [n - 1]], n)  # sorted: time order
    return t[keep], y[keep]


class PixelEnvelope(AbstractPathEffect):
    """The path effect of a long line: it is drawn through :func:`envelope_indices` of all its samples
    ``(x, y)`` (given here; the line itself holds a :func:`decimate` of them, for its data limits and
    the legend's placement), computed from the pixel positions of this rendering, so at the
    resolution it is drawn at: every pixel column of the image gets the line's extent in that column
    and the segments to its neighbours as all the samples draw it, from at most eight samples a column
    (a 30 s log at 1 kHz across a panel about 200 pixels wide: 1000-1700 of its 30001 samples). For
    lines on linear axes (the plot functions of this module); with a rotated or skewed transform the
    line's own path is drawn."""

    def __init__(self, x, y, held):
        """``x, y``: all the samples; ``held``: the x values the line holds (the effect draws the line's
        own path, not the samples, when it is given another path: a legend's handle that copied it)."""
        super().__init__()
        self._x = np.asarray(x, dtype=float)
        self._y = np.asarray(y, dtype=float)
        held = np.asarray(held, dtype=float)
        self._held = (held.size, held[0], held[-1])

    def draw_path(self, renderer, gc, tpath, affine, rgbFace=None):
        m = affine.get_matrix()
        v = tpath.vertices
        if m[0, 1] == 0.0 and m[1, 0] == 0.0 and (len(v), v[0, 0], v[-1, 0]) == self._held:
            keep = envelope_indices(m[0, 0] * self._x + m[0, 2], self._y)  # (pixel x = a x + b)
            if keep is not None:
                tpath = MplPath(np.column_stack([self._x[keep], self._y[keep]]))
                if gc.get_snap() is None and self._x.size > AGG_SNAP_MAX_VERTICES:
                    gc.set_snap(False)  # (as Agg draws all the samples: it snaps no path that long)
        super().draw_path(renderer, gc, tpath, affine, rgbFace)


#: Agg snaps a path of only horizontal and vertical segments to the pixel grid when it has at most
#: this many vertices (``snap=None``, its auto mode): the envelope of a long flat line must not be.
AGG_SNAP_MAX_VERTICES = 1024


def plot_line(ax, t, y, *fmt, max_points: int = MAX_POINTS, **kw):
    """``ax.plot(t, y, *fmt, **kw)``; a line of more than ``max_points`` samples is drawn through its
    pixel-column envelope (:class:`PixelEnvelope`) and holds ``decimate(t, y, max_points)``. Returns
    the line."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.size <= max_points:
        return ax.plot(t, y, *fmt, **kw)[0]
    held = decimate(t, y, max_points)
    (line,) = ax.plot(*held, *fmt, **kw)
    if ax.get_xscale() == "linear" and ax.get_yscale() == "linear":
        line.set_path_effects([PixelEnvelope(t, y, held[0])])
    return line


#: Bitmaps of the texts drawn in this process, by string, font, angle, antialiasing and resolution:
#: (coverage array, column and row of its lower left corner from the text's anchor pixel).
_TEXT_BITMAPS: dict[tuple, tuple] = {}
_TEXT_BITMAPS_MAX = 4096  # (emptied when full: a process drawing many figures keeps at most this many)


class TextBitmapRenderer(RendererAgg):
    """The Agg renderer, rasterizing each distinct text once per process.

    Matplotlib's Agg lays out and rasterizes every text it draws, glyph by glyph, each time (about
    2 ms a text); a figure of the reproduction draws some 60 texts, mostly the same few strings (tick
    labels, axis labels, titles: 2604 texts of 175 strings in 45 figures). This renderer draws a text
    once into a bitmap (with Agg's own ``draw_text``, so with its fonts, hinting and antialiasing),
    keeps the bitmap, and blits it at the text's anchor rounded to the whole pixel, as Matplotlib
    placed texts up to 3.9 (3.10 and later place each glyph to 1/64 pixel: a text lands at most
    half a pixel from where they would put it). Mathtext and TeX go to Agg as they are.
    """

    def draw_text(self, gc, x, y, s, prop, angle, ismath=False, mtext=None):
        if ismath:
            return super().draw_text(gc, x, y, s, prop, angle, ismath, mtext)
        aa = bool(gc.get_antialiased())
        features = mtext.get_fontfeatures() if mtext is not None else None
        language = mtext.get_language() if mtext is not None else None
        key = (s, tuple(prop.get_family()), prop.get_style(), prop.get_variant(), prop.get_weight(),
               prop.get_stretch(), prop.get_size_in_points(), prop.get_file(), float(angle), aa, float(self.dpi),
               None if features is None else tuple(features), language)
        bitmap = _TEXT_BITMAPS.get(key)
        if bitmap is None:
            bitmap = self._text_bitmap(s, prop, angle, aa, mtext)
            if len(_TEXT_BITMAPS) >= _TEXT_BITMAPS_MAX:
                _TEXT_BITMAPS.clear()
            _TEXT_BITMAPS[key] = bitmap
        coverage, dx, dy = bitmap
        if coverage is not None:  # (draw_text_image's y: the bitmap's lower side, rows downwards)
            self._renderer.draw_text_image(coverage, int(round(x)) + dx, int(round(y)) + dy, 0, gc)

    def _text_bitmap(self, s, prop, angle, aa, mtext) -> tuple:
        """Agg's drawing of the text, in black on a transparent scratch canvas with its anchor on a
        whole pixel: the alpha channel is the text's coverage."""
        w, h, _ = self.get_text_width_height_descent(s, prop, False)
        half = int(math.ceil(w + h)) + 4  # (room for the text at any angle around the anchor)
        scratch = RendererAgg(2 * half, 2 * half, self.dpi)
        gc = scratch.new_gc()
        gc.set_antialiased(aa)
        gc.set_foreground((0.0, 0.0, 0.0, 1.0))
        RendererAgg.draw_text(scratch, gc, half, half, s, prop, angle, False, mtext)
        gc.restore()
        alpha = np.asarray(scratch.buffer_rgba())[:, :, 3]
        rows, cols = np.flatnonzero(alpha.any(axis=1)), np.flatnonzero(alpha.any(axis=0))
        if rows.size == 0:  # (blank: spaces)
            return None, 0, 0
        coverage = np.ascontiguousarray(alpha[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1])
        return coverage, int(cols[0]) - half, int(rows[-1]) + 1 - half


class TextBitmapCanvas(FigureCanvasAgg):
    """The Agg canvas with :class:`TextBitmapRenderer` (the figures of this module are made on it)."""

    def get_renderer(self):
        renderer = super().get_renderer()
        if type(renderer) is RendererAgg:  # (a new one: the figure's size or resolution changed)
            renderer.__class__ = TextBitmapRenderer
        return renderer


#: Fixed margins around and between the panels [inches]: room for tick labels, axis labels and
#: panel titles at the default font sizes. A fixed grid costs nothing to lay out; Matplotlib's
#: constrained layout measured every text of every panel and took about half of a figure's time.
MARGINS = {"left": 0.92, "right": 0.12, "bottom": 0.48, "top": 0.32, "title": 0.36, "wgap": 0.98, "hgap": 0.7}


#: Figures handed back with :func:`recycle`, by layout ``(rows, columns, titled)``, while
#: :func:`recycled_figures` is on (None: off, every figure is new).
_FREE: dict[tuple[int, int, bool], list] | None = None
_KEPT: dict[tuple[int, int, bool], list] = {}  # (kept between recycled_figures() blocks of one process)
_FREE_PER_LAYOUT = 4  # (a hover task draws four figures of 3 x 3 panels)


@contextmanager
def recycled_figures():
    """Within this block the plot functions draw into figures handed back with :func:`recycle` (of
    the same layout) instead of building new ones: building a figure (its axes, ticks and texts)
    costs about as much as rendering it. A recycled figure is emptied of its lines and legends and
    its axes limits, colour cycle, visibility and tick labels are reset, so that it renders to the
    same bytes as a new one (tests check it). Only for figures that are rendered and then dropped,
    as a worker process does; the free figures are kept for the next block of the same process."""
    global _FREE
    outer = _FREE
    _FREE = _KEPT
    try:
        yield
    finally:
        _FREE = outer


def recycle(fig) -> None:
    """Hand ``fig`` back for the next figure of its layout (inside :func:`recycled_figures`; a
    figure no longer used: it will be drawn over)."""
    layout = getattr(fig, "_aeroarm_layout", None)
    if _FREE is not None and layout is not None:
        free = _FREE.setdefault(layout, [])
        if len(free) < _FREE_PER_LAYOUT and all(f is not fig for f, _ in free):
            free.append((fig, np.asarray(fig.axes, dtype=object).reshape(layout[0], layout[1])))


def _reused_figure(layout: tuple[int, int, bool], title: str | None):
    free = _FREE.get(layout) if _FREE is not None else None
    if not free:
        return None
    fig, axes = free.pop()
    for ax in fig.axes:
        for line in list(ax.lines):
            line.remove()
        if ax.get_legend() is not None:
            ax.get_legend().remove()
        ax.set_prop_cycle(None)  # the colour cycle from its start
        ax.dataLim.set_points(Bbox.null().get_points())  # limits from the new lines only
        ax.ignore_existing_data_limits = True
        ax.set_autoscale_on(True)
        ax.set_visible(True)
        ax.tick_params(labelbottom=True, labelleft=True)
    if title:
        fig._suptitle.set_text(title)
    return fig, axes


def _new_figure(nrows: int, ncols: int, title: str | None = None):
    layout = (int(nrows), int(ncols), bool(title))
    reused = _reused_figure(layout, title)
    if reused is not None:
        return reused
    w_in = PANEL_SIZE[0] * ncols
    h_in = PANEL_SIZE[1] * nrows + (MARGINS["title"] if title else 0.0)
    fig = Figure(figsize=(w_in, h_in), dpi=DPI)
    TextBitmapCanvas(fig)
    m = MARGINS
    ax_w = (w_in - m["left"] - m["right"] - (ncols - 1) * m["wgap"]) / ncols  # one panel [in]
    top = m["top"] + (m["title"] if title else 0.0)
    ax_h = (h_in - top - m["bottom"] - (nrows - 1) * m["hgap"]) / nrows
    fig.subplots_adjust(left=m["left"] / w_in, right=1.0 - m["right"] / w_in, bottom=m["bottom"] / h_in,
                        top=1.0 - top / h_in, wspace=m["wgap"] / ax_w, hspace=m["hgap"] / ax_h)
    axes = np.atleast_2d(np.asarray(fig.subplots(nrows, ncols, squeeze=False)))
    if title:
        fig.suptitle(title, y=1.0 - 0.5 * m["title"] / h_in, va="center")
    fig._aeroarm_layout = layout
    return fig, axes


def _n_joints(cols: Mapping) -> int:
    n = 0
    while f"q_{n + 1}" in cols:
        n += 1
    return n


# (group, row label, [(column, panel title)], unit, scale, reference columns)
def _state_groups(n_joints: int) -> dict:
    return {
        "position": ("position", [("p_x", "x"), ("p_y", "y"), ("p_z", "z")], "m", 1.0,
                     ["ref_p_x", "ref_p_y", "ref_p_z"]),
        "attitude": ("Euler angles", [("roll", "roll φ"), ("pitch", "pitch θ"), ("yaw", "yaw ψ")], "deg",
                     _RAD2DEG, ["ref_roll", "ref_pitch", "ref_yaw"]),
        "joints": ("joints", [(f"q_{i + 1}", f"q{i + 1}") for i in range(n_joints)], "deg", _RAD2DEG,
                   [f"ref_q_{i + 1}" for i in range(n_joints)]),
    }


#: ``legends`` of the plot functions: a legend in each panel, or in the first panel only (every panel
#: shows the same runs; a legend is one of the costliest parts of a figure to build).
LEGENDS = ("each", "first")


def _legend_check(legends: str) -> bool:
    """True for a legend in the first panel only."""
    if legends not in LEGENDS:
        raise ValueError(f"legends {legends!r}: expected one of {LEGENDS}")
    return legends == "first"


def _grid(runs: dict, rows: list, *, title: str | None, reference: bool, max_points: int, legends: str = "each"):
    first_only = _legend_check(legends)
    legend_shown = False
    rows = [r for r in rows if r[1]]
    if not rows:
        raise ValueError("nothing to plot: none of the requested columns are in the logs")
    ncols = max(len(r[1]) for r in rows)
    fig, axes = _new_figure(len(rows), ncols, title)
    for i, (row_label, panels, unit, scale, refs) in enumerate(rows):
        for j in range(ncols):
            ax = axes[i, j]
            if j >= len(panels):
                ax.set_visible(False)
                continue
            col, panel_title = panels[j]
            drawn = False
            for k, (label, res) in enumerate(runs.items()):
                c = res.columns
                if col not in c:
                    continue
                plot_line(ax, c["t"], np.asarray(c[col], dtype=float) * scale, _RUN_STYLES[k % len(_RUN_STYLES)],
                      max_points=max_points, lw=1.1, label=label)
                drawn = True
            if reference and refs and j < len(refs):
                first = next(iter(runs.values())).columns
                if refs[j] in first:
                    plot_line(ax, first["t"], np.asarray(first[refs[j]], dtype=float) * scale, max_points=max_points,
                          color="0.45", lw=0.9, ls=":", label="reference")
                    drawn = True
            ax.set_title(panel_title, fontsize=9, y=1.0)  # (a given y skips the title placement pass)
            ax.set_xlabel("t [s]")
            ax.set_ylabel(f"{row_label} [{unit}]")
            ax.grid(True, alpha=0.3)
            if drawn and not (first_only and legend_shown):
                ax.legend(fontsize=7, loc="best")
                legend_shown = True
    return fig, axes


def plot_states(runs, *, groups: Sequence[str] = ("position", "attitude", "joints"), reference: bool = True,
                title: str | None = "States", max_points: int = MAX_POINTS, legends: str = "each"):
    """Positions [m], Euler angles [deg] and joint angles [deg] of one or several runs against time.

    One row per group (``position``, ``attitude``, ``joints``), one panel per component; each run
    is a line (ideal solid, disturbed dashed when given in that order), the reference of the first
    run dotted. Returns ``(fig, axes)`` with ``axes`` of shape (rows, columns).
    """
    runs = _runs(runs)
    n = max(_n_joints(r.columns) for r in runs.values())
    table = _state_groups(n)
    unknown = [g for g in groups if g not in table]
    if unknown:
        raise ValueError(f"groups {unknown}: expected some of {list(table)}")
    return _grid(runs, [table[g] for g in groups], title=title, reference=reference, max_points=max_points,
                 legends=legends)


def plot_ideal_vs_disturbed(ideal, disturbed, **kwargs):
    """:func:`plot_states` of ``{"ideal": ideal, "disturbed": disturbed}``."""
    return plot_states({"ideal": ideal, "disturbed": disturbed}, **kwargs)


def plot_controls(runs, *, prefix: str = "app", title: str | None = None, max_points: int = MAX_POINTS,
                  legends: str = "each"):
    """Control signals against time: body force ``f`` [N], body moment ``M`` [N m], joint torques ``τ`` [N m].

    ``prefix`` is ``"app"`` (applied, after allocation and limits) or ``"cmd"`` (commanded).
    Returns ``(fig, axes)``.
    """
    if prefix not in ("app", "cmd"):
        raise ValueError(f"prefix {prefix!r}: expected 'app' (applied) or 'cmd' (commanded)")
    runs = _runs(runs)
    n = max(_n_joints(r.columns) for r in runs.values())
    word = "applied" if prefix == "app" else "commanded"
    rows = [
        ("force f (body)", [(f"{prefix}_f_{a}", f"f_{a}") for a in "xyz"], "N", 1.0, []),
        ("moment M (body)", [(f"{prefix}_M_{a}", f"M_{a}") for a in "xyz"], "N m", 1.0, []),
        ("joint torque τ", [(f"{prefix}_tau_{i + 1}", f"τ{i + 1}") for i in range(n)], "N m", 1.0, []),
    ]
    return _grid(runs, rows, title=title or f"Control signals ({word})", reference=False,
                 max_points=max_points, legends=legends)


def plot_columns(runs, names: Sequence[str], *, unit: str = "", title: str | None = None, ncols: int = 3,
                 max_points: int = MAX_POINTS, legends: str = "each"):
    """Any log columns (e.g. a controller's estimates or surfaces), one panel each.

    Returns ``(fig, axes)``.
    """
    runs = _runs(runs)
    names = list(names)
    if not names:
        raise ValueError("plot_columns: no column names given")
    rows = []
    for i in range(0, len(names), ncols):
        chunk = names[i:i + ncols]
        rows.append(("value", [(c, c) for c in chunk], unit or "-", 1.0, []))
    return _grid(runs, rows, title=title, reference=False, max_points=max_points, legends=legends)


def plot_estimates(result, estimates: Sequence[str], truths: Sequence, *, labels: Sequence[str] | None = None,
                   unit: str = "N", title: str | None = "Disturbance estimates", ncols: int = 3,
                   truth_label: str = "true", max_points: int = MAX_POINTS, legends: str = "each"):
    """Disturbance estimates (log columns ``estimates``) against the true disturbance.

    ``truths`` has one entry per estimate: a log column name (e.g. ``dist_p_x``) or an array of
    the run's length (e.g. a column of :func:`aeroarm.metrics.lumped_force_eq`). ``unit`` labels
    the y axes (``N``, ``N m``). Returns ``(fig, axes)``.
    """
    first_only = _legend_check(legends)
    estimates = list(estimates)
    truths = list(truths)
    if len(estimates) != len(truths):
        raise ValueError(f"{len(estimates)} estimate columns but {len(truths)} truths: "
                         "expected one truth each")
    if not estimates:
        raise ValueError("plot_estimates: no estimate columns given")
    labels = list(labels) if labels is not None else estimates
    if len(labels) != len(estimates):
        raise ValueError(f"{len(labels)} labels for {len(estimates)} estimates")
    c = result.columns
    t = np.asarray(c["t"], dtype=float)
    nc = min(ncols, len(estimates))
    nr = int(math.ceil(len(estimates) / nc))
    fig, axes = _new_figure(nr, nc, title)
    for k, (est, tru, lab) in enumerate(zip(estimates, truths, labels)):
        ax = axes[k // nc, k % nc]
        if est not in c:
            raise ValueError(f"estimate column {est!r} is not in the log")
        if isinstance(tru, str):
            if tru not in c:
                raise ValueError(f"truth column {tru!r} is not in the log")
            y_true, true_name = np.asarray(c[tru], dtype=float), f"{truth_label} ({tru})"
        else:
            y_true, true_name = np.asarray(tru, dtype=float), truth_label
            if y_true.shape != t.shape:
                raise ValueError(f"truth for {est!r} has shape {y_true.shape}, expected {t.shape}")
        plot_line(ax, t, y_true, max_points=max_points, color="0.2", lw=1.0, ls="--", label=true_name)
        plot_line(ax, t, c[est], max_points=max_points, lw=1.1, label=f"estimate ({est})")
        ax.set_title(lab, fontsize=9, y=1.0)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"disturbance [{unit}]")
        ax.grid(True, alpha=0.3)
        if k == 0 or not first_only:
            ax.legend(fontsize=7, loc="best")
    for k in range(len(estimates), nr * nc):
        axes[k // nc, k % nc].set_visible(False)
    return fig, axes


def plot_ee_error(errors, *, title: str | None = "End-effector error", max_points: int = MAX_POINTS,
                  legends: str = "each"):
    """End-effector error ``e_ee`` (E.2) per axis and its norm [cm] against time.

    ``errors`` is one :class:`aeroarm.metrics.EEError` or a mapping ``label -> EEError``.
    Returns ``(fig, axes)`` with four panels ``e_x, e_y, e_z, ||e||``.
    """
    first_only = _legend_check(legends)
    if hasattr(errors, "e_W"):
        errors = {"run": errors}
    if not isinstance(errors, Mapping) or not errors:
        raise TypeError("errors: expected an EEError or a non-empty mapping label -> EEError")
    fig, axes = _new_figure(1, 4, title)
    names = ("e_x", "e_y", "e_z", "‖e_ee‖")
    for k, (label, e) in enumerate(errors.items()):
        series = (e.e_W[:, 0], e.e_W[:, 1], e.e_W[:, 2], e.norm)
        for j, y in enumerate(series):
            plot_line(axes[0, j], e.t, 100.0 * np.asarray(y, dtype=float), _RUN_STYLES[k % len(_RUN_STYLES)],
                  max_points=max_points, lw=1.1, label=label)
    for j, name in enumerate(names):
        ax = axes[0, j]
        ax.set_title(name, fontsize=9, y=1.0)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"{name} [cm]")
        ax.grid(True, alpha=0.3)
        if j == 0 or not first_only:
            ax.legend(fontsize=7, loc="best")
    return fig, axes


# -- files ------------------------------------------------------------------------------------------
#: zlib level of the PNG files (PIL's default is 6): a figure of the reproduction encodes in about
#: half the time (measured 47 -> 28 ms) for some 20 % more bytes (44 -> 53 kB).
PNG_COMPRESS_LEVEL = 3


def figure_bytes(fig, fmt: str, *, dpi: int = DPI) -> bytes:
    """The figure rendered as ``png`` or ``svg`` bytes (no date in the metadata: reproducible SVG).

    A figure with a layout engine (one made elsewhere) keeps the layout of its first rendering
    (the engine is then set to ``"none"``), so later renderings skip the layout pass.
    """
    if fmt not in ("png", "svg"):
        raise ValueError(f"format {fmt!r}: expected 'png' or 'svg'")
    buf = io.BytesIO()
    meta = {"Date": None} if fmt == "svg" else {}
    extra = {"pil_kwargs": {"compress_level": PNG_COMPRESS_LEVEL}} if fmt == "png" else {}
    fig.savefig(buf, format=fmt, dpi=dpi, metadata=meta, **extra)
    if fig.get_layout_engine() is not None:
        fig.set_layout_engine("none")
    return buf.getvalue()


def save_figure(fig, stem: str | Path, *, dpi: int = DPI) -> tuple[Path, Path]:
    """Write ``stem.png`` and ``stem.svg``, each atomically (temporary file, then rename).

    ``fig`` may also be the ``(fig, axes)`` pair a plot function returns. Returns the two paths.
    """
    if isinstance(fig, tuple):
        fig = fig[0]
    stem = Path(stem)
    png = stem.with_name(stem.name + ".png")
    svg = stem.with_name(stem.name + ".svg")
    atomic_write_bytes(png, figure_bytes(fig, "png", dpi=dpi))
    atomic_write_bytes(svg, figure_bytes(fig, "svg", dpi=dpi))
    return png, svg
