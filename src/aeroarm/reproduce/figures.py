"""The figures that answer the paper's Figs. 3-20, per plant.

Helix (section 4.1), for each of the four scenarios: states ideal vs disturbed (Figs. 3, 6, 9,
...), applied control signals ideal vs disturbed (Fig. 4), the disturbance estimates of the
disturbed run against the injected disturbance *and* the lumped disturbance in the controller's
model ``Delta^eq`` (Figs. 5, 10; E.3 item 10), and the end-effector error (E.2). Hover sampling
(section 4.2): NDOBC and ASMC side by side (states, controls, end-effector error) and the
estimates of each. Beyond the paper (:mod:`.beyond`): the end-effector error of the paper's controller
against end-effector-first control on the same run. A line of more than :data:`MAX_POINTS` samples is drawn through its
envelope per pixel column (:class:`aeroarm.reporting.plots.PixelEnvelope`: the image of every sample, from a few
samples a column).

The figures are drawn in worker processes (:func:`render_task`), from :class:`FigureRun`: the log
columns they plot and the end-effector error computed in the parent (where the tables read it
too); a worker computes a disturbed run's lumped disturbances for its estimates figure and sends
them back for claim 10. PNG by default, SVG as well when asked.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ..reporting import (
    figure_bytes,
    plot_controls,
    plot_ee_error,
    plot_estimates,
    plot_ideal_vs_disturbed,
    plot_states,
)
from ..reporting.plots import plot_line, recycle, recycled_figures
from ..simulation.result import SimResult
from .beyond import beyond_figures, beyond_keys
from .data import RunData
from .jobs import DISTURBED, DISTURBED_TILT, HELIX, HELIX_EE_FIRST, HOVER, IDEAL

#: Lines of more samples than this are drawn through their envelope per pixel column (a 30 s log at
#: 1 kHz across a panel some 200 pixels wide: about 800 of its 30001 samples, the same image).
MAX_POINTS = 2000
#: Resolution of the figures on the page and in the PNG files [dots per inch].
DPI = 80

_CTRL = {"ndobc": "NDOBC", "asmc": "ASMC"}
_ACT = {"under": "under-actuated", "full": "fully actuated"}


def lighten(fig):
    """Lighter figures: data lines without anti-aliasing (PNGs about 2.5x smaller, so the page stays
    a few MB), one legend, in the first panel (all panels show the same runs; legends are the
    slowest part of the layout), and time tick labels only under the lowest panel of each column
    (every panel has the same time axis; text is most of a figure's drawing time)."""
    shown = {(ss.rowspan.start, ss.colspan.start) for ax in fig.axes if ax.get_visible()
             for ss in [ax.get_subplotspec()] if ss is not None}
    first = True
    for ax in fig.axes:
        ss = ax.get_subplotspec()
        if ss is not None and (ss.rowspan.stop, ss.colspan.start) in shown:  # a panel below shows them
            ax.tick_params(labelbottom=False)
            ax.set_xlabel("")
        ax.locator_params(nbins=4)  # at most about 5 ticks an axis: fewer labels to lay out and draw
        for line in ax.get_lines():
            line.set_antialiased(False)
        leg = ax.get_legend()
        if leg is not None and ax.get_visible():
            if first:
                first = False
            else:
                leg.remove()
    return fig


def estimates_figure(run: RunData, title: str, *, max_points: int = MAX_POINTS):
    """Estimates ``uav_Delta_p_hat``, ``uav_Delta_o_hat``, ``arm_Delta_m_hat`` of a run against
    ``Delta^eq`` (dashed) and the injected disturbance (dotted). Returns ``(fig, axes)``."""
    eq = run.lumped
    n = run.n_joints
    est = [f"uav_Delta_p_hat_{i}" for i in (1, 2, 3)] + [f"uav_Delta_o_hat_{i}" for i in (1, 2, 3)]
    truths = [eq["p"][:, i] for i in range(3)] + [eq["o"][:, i] for i in range(3)]
    labels = [f"Δp_{a} (inertial)" for a in "xyz"] + [f"Δo_{a} (body)" for a in "xyz"]
    injected = [f"dist_p_{a}" for a in "xyz"] + [f"dist_o_{a}" for a in "xyz"]
    units = ["N"] * 3 + ["N m"] * 3
    if n and "m" in eq:
        est += [f"arm_Delta_m_hat_{i + 1}" for i in range(n)]
        truths += [eq["m"][:, i] for i in range(n)]
        labels += [f"Δm_{i + 1} (joint {i + 1})" for i in range(n)]
        injected += [f"dist_m_{i + 1}" for i in range(n)]
        units += ["N m"] * n
    fig, axes = plot_estimates(run.result, est, truths, labels=labels, unit="N", title=title,
                               truth_label="Δ^eq (controller's model)", max_points=max_points, legends="first")
    nc = axes.shape[1]
    for k, (col, unit) in enumerate(zip(injected, units)):
        ax = axes[k // nc, k % nc]
        if col in run.result.columns:
            plot_line(ax, run.t, run.col(col), max_points=max_points, color="tab:red", lw=0.9, ls=":",
                      label="injected Δ")
        ax.set_ylabel(f"disturbance [{unit}]")
        if k == 0:  # (one legend, in the first panel)
            ax.legend(fontsize=6, loc="best")
    return fig, axes


def helix_figures(plant: str, runs: dict, *, max_points: int = MAX_POINTS) -> list[tuple[str, tuple]]:
    """Figures of the four helix scenarios of one plant (``runs``: (scenario, case) -> RunData)."""
    out = []
    for (act, ctrl), scen in HELIX.items():
        ideal, dist = runs.get((scen, IDEAL)), runs.get((scen, DISTURBED))
        if ideal is None or dist is None or len(ideal.t) < 2 or len(dist.t) < 2:
            continue
        what = f"{_ACT[act]} helix, {_CTRL[ctrl]}, {plant} plant"
        out.append((f"{scen} {plant} states",
                    (plot_ideal_vs_disturbed(ideal.result, dist.result, title=f"States: {what}",
                                             max_points=max_points, legends="first")[0],
                     ("ideal (solid) vs disturbed (dashed); positions [m], Euler angles [deg], joints [deg]; "
                      "reference dotted"))))
        out.append((f"{scen} {plant} controls",
                    (plot_controls({"ideal": ideal.result, "disturbed": dist.result},
                                   title=f"Applied control signals: {what}", max_points=max_points,
                                   legends="first")[0],
                     "body force f [N], body moment M [N m], joint torques τ [N m], after allocation")))
        out.append((f"{scen} {plant} estimates",
                    (estimates_figure(dist, f"Disturbance estimates (disturbed run): {what}",
                                      max_points=max_points)[0],
                     ("estimate (solid) vs the lumped disturbance in the controller's nominal model Δ^eq "
                      "(dashed, computed from plant data: injected disturbance + model mismatch + coupling) "
                      "and the injected disturbance (dotted)"))))
        out.append((f"{scen} {plant} end-effector error",
                    (plot_ee_error({"ideal": ideal.ee, "disturbed": dist.ee},
                                   title=f"End-effector error: {what}", max_points=max_points, legends="first")[0],
                     "e_ee = p_ee - p_ee,d against the level task target (E.2), inertial, cm")))
    return [(name, (lighten(fig), cap)) for name, (fig, cap) in out]


def hover_figures(plant: str, runs: dict, *, max_points: int = MAX_POINTS) -> list[tuple[str, tuple]]:
    """Figures of the two hover-sampling runs of one plant, NDOBC and ASMC side by side."""
    have = {_CTRL[c]: runs[(s, DISTURBED)] for c, s in HOVER.items()
            if (s, DISTURBED) in runs and len(runs[(s, DISTURBED)].t) >= 2}
    if not have:
        return []
    what = f"hover sampling (gust 8-11 s, grasp 12 s, cutting load 16-20 s, cut 20 s), {plant} plant"
    out = [
        (f"hover_sampling {plant} states",
         (plot_states({k: r.result for k, r in have.items()}, title=f"States: {what}", max_points=max_points,
                      legends="first")[0],
          "NDOBC (solid) vs ASMC (dashed), disturbed runs; positions [m], Euler angles [deg], joints [deg]")),
        (f"hover_sampling {plant} controls",
         (plot_controls({k: r.result for k, r in have.items()}, title=f"Applied control signals: {what}",
                        max_points=max_points, legends="first")[0],
          "body force f [N], body moment M [N m], joint torques τ [N m]")),
        (f"hover_sampling {plant} end-effector error",
         (plot_ee_error({k: r.ee for k, r in have.items()}, title=f"End-effector error: {what}",
                        max_points=max_points, legends="first")[0],
          "e_ee against the task target (E.2), cm; E.3 item 17 reads t in [6, 30] s")),
    ]
    for k, r in have.items():
        out.append((f"hover_sampling {plant} estimates {k}",
                    (estimates_figure(r, f"Disturbance estimates: {what}, {k}", max_points=max_points)[0],
                     ("estimate (solid), Δ^eq in the controller's model (dashed), injected (dotted); the "
                      "branch and cutting forces act at the end effector and reach the estimates through "
                      "the arm and (coupled plant, or reaction on) the UAV"))))
    return [(name, (lighten(fig), cap)) for name, (fig, cap) in out]


# -- rendering in worker processes ------------------------------------------------------------------
#: The log columns the figures draw: states and their references, applied controls, the estimates
#: and the injected disturbances (the rest of a log stays in the parent) ...
DRAWN_COLUMNS = re.compile(
    r"^(t|p_[xyz]|roll|pitch|yaw|q_\d+|ref_p_[xyz]|ref_roll|ref_pitch|ref_yaw|ref_q_\d+"
    r"|app_(f|M)_[xyz]|app_tau_\d+|uav_Delta_(p|o)_hat_\d+|arm_Delta_m_hat_\d+|dist_(p|o)_[xyz]|dist_m_\d+)$"
)
#: ... and, of a disturbed run, those its lumped disturbances Delta^eq are computed from (the rates
#: and the attitude; :meth:`RunData.lumped`).
LUMPED_COLUMNS = re.compile(r"^(v_[xyz]|w_[xyz]|quat_[xyzw]|qd_\d+)$")


class FigureRun:
    """What the figures of one run draw, small enough to send to a worker process: the log columns
    of :data:`DRAWN_COLUMNS` (and, of a disturbed run, :data:`LUMPED_COLUMNS`) and the end-effector
    error (E.2) of the parent's :class:`RunData`, where the tables read it too. A disturbed run's
    lumped disturbances ``Delta^eq`` (its estimates figure) are the parent's if it has them, else
    computed in the worker (:attr:`lumped`) and sent back with the figures, for the claims. Answers
    what the figure functions ask of a :class:`RunData`: ``result``, ``t``, ``col``, ``ee``,
    ``lumped``, ``n_joints``. ``columns=False``: the time and the end-effector error alone (what the figures
    of :data:`BEYOND_GROUP` draw)."""

    def __init__(self, run: RunData, *, columns: bool = True):
        job = run.record.job
        self.record = run.record
        self.key = (job.scenario, job.case)
        self.name = run.name
        self.disturbed = job.case == DISTURBED
        res = run.result
        sent = {k: v for k, v in res.columns.items()
                if (DRAWN_COLUMNS.match(k) or (self.disturbed and LUMPED_COLUMNS.match(k))) and (columns or k == "t")}
        self.result = SimResult(sent, res.status, res.message, res.t_end)
        self.n_joints = run.n_joints
        self.ee = run.ee if len(run.t) >= 2 else None  # (the figures leave out a run of fewer samples)
        self._lumped = run.__dict__.get("lumped") if columns else None  # (computed already, or None)

    @property
    def t(self) -> np.ndarray:
        return np.asarray(self.result.columns["t"], dtype=float)

    def col(self, name: str) -> np.ndarray:
        return np.asarray(self.result.columns[name], dtype=float)

    @property
    def lumped(self) -> dict[str, np.ndarray]:
        """:attr:`RunData.lumped` of the run: the same function of the same columns and platform (read
        from the run folder's resolved scenario)."""
        if self._lumped is None:
            self._lumped = RunData(self.record, self.result).lumped
        return self._lumped


@dataclass(frozen=True)
class FigureTask:
    """The figures of one group of runs of one plant: a helix scenario, or ``hover`` (both hover runs)."""

    plant: str
    group: str
    runs: tuple[FigureRun, ...]


@dataclass(frozen=True)
class RenderedTask:
    """What :func:`render_task` sends back: the rendered figures, and the lumped disturbances it
    computed (run name -> :attr:`RunData.lumped`), for the parent's claims."""

    figures: list
    lumped: dict


@dataclass(frozen=True)
class RenderedFigure:
    """A figure rendered to PNG (and SVG, when asked: else None) bytes, with its name and caption."""

    name: str
    caption: str
    png: bytes
    svg: bytes | None = None


class Prerendered:
    """A rendered figure in the place of a Matplotlib figure for :func:`aeroarm.reporting.render_report`.

    ``render_report`` renders each figure through :func:`aeroarm.reporting.figure_bytes`, which
    calls ``savefig(buffer, format=..., dpi=..., metadata=..., pil_kwargs=...)`` and ``get_layout_engine()``; this
    object answers both with the bytes rendered in a worker process, so that the figures of a
    reproduction are drawn in parallel with the runs.
    """

    def __init__(self, fig: RenderedFigure):
        self._fig = fig

    def savefig(self, buf, *, format: str, dpi=None, metadata=None, pil_kwargs=None) -> None:
        data = {"png": self._fig.png, "svg": self._fig.svg}.get(format)
        if data is None:
            raise ValueError(f"format {format!r}: this figure was rendered as "
                             f"{'png and svg' if self._fig.svg is not None else 'png'} only")
        buf.write(data)

    def get_layout_engine(self):
        return None


def figure_group(job) -> str | None:
    """The figure group of a run: its helix scenario (ideal and disturbed), ``hover`` (the disturbed
    hover runs), or None (runs without figures: the extra runs of the soft checks)."""
    if job.scenario in HELIX.values() and job.case in (IDEAL, DISTURBED):
        return job.scenario
    if job.scenario in HOVER.values() and job.case == DISTURBED:
        return "hover"
    return None


#: The figure group of the section "Beyond the paper" (a plant's runs that :func:`.beyond.beyond_figures` draws, the
#: paper's among them: a run may be in two groups). Its figures draw the end-effector error alone: a worker is sent
#: no other column (``FigureRun(run, columns=False)``).
BEYOND_GROUP = "beyond"


def figure_groups(jobs) -> dict[tuple[str, str], list]:
    """``(plant, group) -> jobs`` in the order of ``jobs`` (the order of the figures on the page); the group
    :data:`BEYOND_GROUP` of a plant whose jobs include a run beyond the paper."""
    out: dict[tuple[str, str], list] = {}
    for job in jobs:
        g = figure_group(job)
        if g is not None:
            out.setdefault((job.plant, g), []).append(job)
    keys = set(beyond_keys(drawn=True))
    for plant in dict.fromkeys(j.plant for j in jobs):
        mine = [j for j in jobs if j.plant == plant]
        if any(j.scenario == HELIX_EE_FIRST or j.case == DISTURBED_TILT for j in mine):
            out[(plant, BEYOND_GROUP)] = [j for j in mine if (j.scenario, j.case) in keys]
    return out


def render_task(task: FigureTask, *, dpi: int = DPI, formats=("png",)) -> RenderedTask:
    """Draw and render the figures of one task (this is what a worker process does): PNG, and SVG
    if ``formats`` has it; each figure is recycled for the next one of its layout."""
    runs = {r.key: r for r in task.runs}
    had = {r.name for r in task.runs if r._lumped is not None}
    svg = "svg" in formats
    out = []
    with recycled_figures():
        if task.group == BEYOND_GROUP:
            figs = [(name, (lighten(fig), cap)) for name, (fig, cap) in beyond_figures(task.plant, runs,
                                                                                       max_points=MAX_POINTS)]
        elif task.group == "hover":
            figs = hover_figures(task.plant, runs)
        else:
            figs = helix_figures(task.plant, runs)
        for name, (fig, cap) in figs:
            out.append(RenderedFigure(name, cap, figure_bytes(fig, "png", dpi=dpi),
                                      figure_bytes(fig, "svg", dpi=dpi) if svg else None))
            recycle(fig)
    return RenderedTask(out, {r.name: r._lumped for r in task.runs if r._lumped is not None and r.name not in had})
