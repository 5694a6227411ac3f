"""Figures of runs: states, control signals, disturbance estimates, end-effector error.

Every function returns ``(fig, axes)`` (a :class:`matplotlib.figure.Figure` and a 2-D array of
axes) and never shows anything. Figures are built on :class:`~matplotlib.figure.Figure` directly,
so no pyplot state and no interactive backend is involved (rendering uses Agg).
:func:`save_figure` writes PNG and SVG atomically.

``runs`` arguments take one :class:`~aeroarm.simulation.result.SimResult` or a mapping
``label -> SimResult`` (e.g. ``{"ideal": r0, "disturbed": r1}``). Units on the axes: m, deg,
N, N m, cm (end-effector error).
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..config import atomic_write_bytes

#: Largest number of points drawn per line (longer series are decimated by a stride).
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


def _stride(n: int, max_points: int) -> int:
    return max(1, int(math.ceil(n / max_points)))


#: Fixed margins around and between the panels [inches]: room for tick labels, axis labels and
#: panel titles at the default font sizes. A fixed grid costs nothing to lay out; Matplotlib's
#: constrained layout measured every text of every panel and took about half of a figure's time.
MARGINS = {"left": 0.92, "right": 0.12, "bottom": 0.48, "top": 0.32, "title": 0.36, "wgap": 0.98, "hgap": 0.7}


def _new_figure(nrows: int, ncols: int, title: str | None = None):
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


def _grid(runs: dict, rows: list, *, title: str | None, reference: bool, max_points: int):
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
                t = np.asarray(c["t"], dtype=float)
                s = _stride(t.size, max_points)
                y = np.asarray(c[col], dtype=float)[::s] * scale
                ax.plot(t[::s], y, _RUN_STYLES[k % len(_RUN_STYLES)], lw=1.1, label=label)
                drawn = True
            if reference and refs and j < len(refs):
                first = next(iter(runs.values())).columns
                if refs[j] in first:
                    t = np.asarray(first["t"], dtype=float)
                    s = _stride(t.size, max_points)
                    y = np.asarray(first[refs[j]], dtype=float)[::s] * scale
                    ax.plot(t[::s], y, color="0.45", lw=0.9, ls=":", label="reference")
                    drawn = True
            ax.set_title(panel_title, fontsize=9, y=1.0)  # (a given y skips the title placement pass)
            ax.set_xlabel("t [s]")
            ax.set_ylabel(f"{row_label} [{unit}]")
            ax.grid(True, alpha=0.3)
            if drawn:
                ax.legend(fontsize=7, loc="best")
    return fig, axes


def plot_states(runs, *, groups: Sequence[str] = ("position", "attitude", "joints"), reference: bool = True,
                title: str | None = "States", max_points: int = MAX_POINTS):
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
    return _grid(runs, [table[g] for g in groups], title=title, reference=reference, max_points=max_points)


def plot_ideal_vs_disturbed(ideal, disturbed, **kwargs):
    """:func:`plot_states` of ``{"ideal": ideal, "disturbed": disturbed}``."""
    return plot_states({"ideal": ideal, "disturbed": disturbed}, **kwargs)


def plot_controls(runs, *, prefix: str = "app", title: str | None = None, max_points: int = MAX_POINTS):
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
                 max_points=max_points)


def plot_columns(runs, names: Sequence[str], *, unit: str = "", title: str | None = None, ncols: int = 3,
                 max_points: int = MAX_POINTS):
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
    return _grid(runs, rows, title=title, reference=False, max_points=max_points)


def plot_estimates(result, estimates: Sequence[str], truths: Sequence, *, labels: Sequence[str] | None = None,
                   unit: str = "N", title: str | None = "Disturbance estimates", ncols: int = 3,
                   truth_label: str = "true", max_points: int = MAX_POINTS):
    """Disturbance estimates (log columns ``estimates``) against the true disturbance.

    ``truths`` has one entry per estimate: a log column name (e.g. ``dist_p_x``) or an array of
    the run's length (e.g. a column of :func:`aeroarm.metrics.lumped_force_eq`). ``unit`` labels
    the y axes (``N``, ``N m``). Returns ``(fig, axes)``.
    """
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
    s = _stride(t.size, max_points)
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
        ax.plot(t[::s], y_true[::s], color="0.2", lw=1.0, ls="--", label=true_name)
        ax.plot(t[::s], np.asarray(c[est], dtype=float)[::s], lw=1.1, label=f"estimate ({est})")
        ax.set_title(lab, fontsize=9, y=1.0)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"disturbance [{unit}]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    for k in range(len(estimates), nr * nc):
        axes[k // nc, k % nc].set_visible(False)
    return fig, axes


def plot_ee_error(errors, *, title: str | None = "End-effector error", max_points: int = MAX_POINTS):
    """End-effector error ``e_ee`` (E.2) per axis and its norm [cm] against time.

    ``errors`` is one :class:`aeroarm.metrics.EEError` or a mapping ``label -> EEError``.
    Returns ``(fig, axes)`` with four panels ``e_x, e_y, e_z, ||e||``.
    """
    if hasattr(errors, "e_W"):
        errors = {"run": errors}
    if not isinstance(errors, Mapping) or not errors:
        raise TypeError("errors: expected an EEError or a non-empty mapping label -> EEError")
    fig, axes = _new_figure(1, 4, title)
    names = ("e_x", "e_y", "e_z", "‖e_ee‖")
    for k, (label, e) in enumerate(errors.items()):
        t = np.asarray(e.t, dtype=float)
        s = _stride(t.size, max_points)
        series = (e.e_W[:, 0], e.e_W[:, 1], e.e_W[:, 2], e.norm)
        for j, y in enumerate(series):
            axes[0, j].plot(t[::s], 100.0 * np.asarray(y)[::s], _RUN_STYLES[k % len(_RUN_STYLES)], lw=1.1,
                            label=label)
    for j, name in enumerate(names):
        ax = axes[0, j]
        ax.set_title(name, fontsize=9, y=1.0)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"{name} [cm]")
        ax.grid(True, alpha=0.3)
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
