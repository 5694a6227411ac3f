"""Figures of runs: states, control signals, disturbance estimates, end-effector error.

Every function returns ``(fig, axes)`` (a :class:`matplotlib.figure.Figure` and a 2-D array of
axes) and never shows anything. Figures are built on :class:`~matplotlib.figure.Figure` directly,
so no pyplot state and no interactive backend is involved (rendering uses Agg).
:func:`save_figure` writes PNG and SVG atomically.

``runs`` arguments take one :class:`~aeroarm.simulation.result.SimResult` or a mapping
``label -> SimResult`` (e.g. ``{"ideal": r0, "disturbed": r1}``). Units on the axes: m, deg,
N, N m, cm (end-effector error). Long lines are thinned by :func:`decimate` (each keeps its
extrema and ends); ``legends="first"`` puts one legend in the first panel instead of one in each.
Inside :func:`recycled_figures`, figures handed back with :func:`recycle` are drawn over again.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.transforms import Bbox

from ..config import atomic_write_bytes

#: Largest number of points drawn per line (longer series are thinned by :func:`decimate`, which keeps
#: each line's extrema and ends).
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
    keep = np.unique(np.concatenate([[0], 1 + i_lo, 1 + i_hi, [n - 1]]))  # sorted: time order
    return t[keep], y[keep]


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
                t, y = decimate(c["t"], np.asarray(c[col], dtype=float) * scale, max_points)
                ax.plot(t, y, _RUN_STYLES[k % len(_RUN_STYLES)], lw=1.1, label=label)
                drawn = True
            if reference and refs and j < len(refs):
                first = next(iter(runs.values())).columns
                if refs[j] in first:
                    t, y = decimate(first["t"], np.asarray(first[refs[j]], dtype=float) * scale, max_points)
                    ax.plot(t, y, color="0.45", lw=0.9, ls=":", label="reference")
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
        ax.plot(*decimate(t, y_true, max_points), color="0.2", lw=1.0, ls="--", label=true_name)
        ax.plot(*decimate(t, c[est], max_points), lw=1.1, label=f"estimate ({est})")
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
            axes[0, j].plot(*decimate(e.t, 100.0 * np.asarray(y, dtype=float), max_points),
                            _RUN_STYLES[k % len(_RUN_STYLES)], lw=1.1, label=label)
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
def figure_bytes(fig, fmt: str, *, dpi: int = DPI) -> bytes:
    """The figure rendered as ``png`` or ``svg`` bytes (no date in the metadata: reproducible SVG).

    A figure with a layout engine (one made elsewhere) keeps the layout of its first rendering
    (the engine is then set to ``"none"``), so later renderings skip the layout pass.
    """
    if fmt not in ("png", "svg"):
        raise ValueError(f"format {fmt!r}: expected 'png' or 'svg'")
    buf = io.BytesIO()
    meta = {"Date": None} if fmt == "svg" else {}
    fig.savefig(buf, format=fmt, dpi=dpi, metadata=meta)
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
