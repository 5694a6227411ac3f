"""The page of a finished sweep (``aeroarm sweep report DIR``): one self-contained HTML file.

Runs are grouped by their case and grid point (a controller, a plant, ...). Per group:

- the answer to the SPEC's criterion: the fraction of runs with ``metric <= at_most`` (a run that did
  not complete counts as a miss), its Wilson 95 % interval, and whether it is at least ``fraction``
  (``yes`` when the whole interval is, ``no`` when none of it is, ``undecided`` otherwise);
- per metric, over the completed runs: mean, median and 95th percentile, each with its BCa bootstrap
  95 % interval;
- the failure rate (status other than ``completed``) with its Wilson 95 % interval, and the statuses;
- the empirical CDF of the criterion's metric, the metric against each varied parameter, and a
  sensitivity ranking: Spearman's rank correlation of each varied parameter with the metric.

Tables go beside the page as CSV and Markdown (``tables/``), figures as PNG and SVG (``figures/``);
the page embeds them all (base64 PNG) and needs no other file.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from ..config import read_yaml, validate
from ..errors import ConfigError, renamed
from ..reporting.page import Html, render_report
from ..reporting.tables import table_html
from .run import MANIFEST, RESULTS, SPEC_COPY, read_chunks
from .spec import SweepSpec
from .stats import N_RESAMPLES, bootstrap_interval, ecdf, percentile, spearman, wilson_interval

#: The metrics of the statistics table (those a sweep has), in this order.
REPORT_METRICS = ("ee_error_mean_m", "ee_error_max_m", "ee_error_p95_m", "position_error_mean_m",
                  "position_error_max_m", "attitude_error_max_deg", "saturated_fraction", "max_thrust_N",
                  "max_joint_torque_Nm")
COMPLETED = "completed"
#: Metric columns renamed since (old name -> name): a results table written before reads as one written now.
RENAMED_METRICS = {"max_rotor_thrust_N": "max_thrust_N"}


def load_results(sweep_dir: str | Path, field: str = "DIR") -> tuple[SweepSpec, dict, dict[str, np.ndarray]]:
    """The SPEC, manifest and columns (name -> array) of a finished sweep folder."""
    d = Path(sweep_dir)
    if not (d / MANIFEST).is_file() or not (d / SPEC_COPY).is_file():
        raise ConfigError(field, str(sweep_dir), f"a sweep folder (written by aeroarm sweep: {MANIFEST}, {SPEC_COPY})")
    manifest = json.loads((d / MANIFEST).read_text(encoding="utf-8"))
    try:
        spec = validate(SweepSpec, read_yaml(d / SPEC_COPY))
    except ConfigError as exc:
        raise renamed(exc, lambda f: f"{d / SPEC_COPY}: {f}") from None
    if not (d / RESULTS).is_file():
        chunks = read_chunks(d)
        have = 0 if chunks is None else chunks.num_rows
        raise ConfigError(field, str(sweep_dir), f"a finished sweep ({RESULTS}; {have} of {manifest.get('runs', '?')} "
                                                 "runs recorded: the same aeroarm sweep command goes on)")
    t = pq.read_table(d / RESULTS)
    cols = {name: t.column(name).to_numpy(zero_copy_only=False) for name in t.column_names}
    for old, new in RENAMED_METRICS.items():
        if old in cols and new not in cols:
            cols[new] = cols.pop(old)
    return spec, manifest, cols


def _groups(spec: SweepSpec, cols: dict) -> list[tuple[str, dict, np.ndarray]]:
    """(label, {key: value}, row mask) per case and grid point, in the order of the runs."""
    keys = (["case"] if spec.cases else []) + list(spec.grid)
    n = len(cols["run"])
    if not keys:
        return [("all runs", {}, np.ones(n, bool))]
    seen: dict[tuple, list[int]] = {}
    for i in range(n):
        seen.setdefault(tuple(cols[k][i] for k in keys), []).append(i)
    out = []
    for values, rows in seen.items():
        mask = np.zeros(n, bool)
        mask[rows] = True
        label = ", ".join(f"{v}" if k == "case" else f"{k}={v}" for k, v in zip(keys, values))
        out.append((label, dict(zip(keys, values)), mask))
    return out


def _fmt(x: float, digits: int = 4) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.{digits}g}"


def sweep_report(sweep_dir: str | Path, out: str | Path | None = None, *, field: str = "DIR") -> Path:
    """Write the report of the sweep in ``sweep_dir`` into ``out`` (default ``sweep_dir/report``)."""
    spec, manifest, cols = load_results(sweep_dir, field)
    out = Path(out) if out is not None else Path(sweep_dir) / "report"
    groups = _groups(spec, cols)
    crit = spec.criterion
    status = np.asarray(cols["status"], dtype=object)
    ok = status == COMPLETED
    metrics = [m for m in REPORT_METRICS if m in cols]
    if crit.metric not in cols:
        raise ConfigError("criterion.metric", crit.metric, f"a metric of the results ({', '.join(metrics)})")
    seed = spec.seed

    answer, stats_rows, fail_rows, sens_rows = [], [], [], []
    for label, keys, mask in groups:
        n = int(mask.sum())
        y = np.asarray(cols[crit.metric], float)
        hit = mask & ok & (y <= crit.at_most)
        k = int(hit.sum())
        lo, hi = wilson_interval(k, n)
        verdict = "yes" if lo >= crit.fraction else "no" if hi < crit.fraction else "undecided"
        p95, p95_lo, p95_hi = bootstrap_interval(y[mask & ok], percentile(100 * crit.fraction), seed=seed)
        answer.append({"group": label, **keys, "runs": n, f"{crit.metric} <= {crit.at_most:g}": k,
                       "fraction": k / n if n else math.nan, "wilson_low": lo, "wilson_high": hi,
                       f"p{100 * crit.fraction:g} of {crit.metric}": p95, "p_low": p95_lo, "p_high": p95_hi,
                       f"at least {crit.fraction:g}": verdict})
        for m in metrics:
            v = np.asarray(cols[m], float)[mask & ok]
            row = {"group": label, **keys, "metric": m, "n": int(np.isfinite(v).sum())}
            for name, stat in (("mean", np.mean), ("p50", percentile(50)), ("p95", percentile(95))):
                est, a, b = bootstrap_interval(v, stat, seed=seed)
                row.update({name: est, f"{name}_low": a, f"{name}_high": b})
            stats_rows.append(row)
        failed = int((mask & ~ok).sum())
        flo, fhi = wilson_interval(failed, n)
        kinds, counts = np.unique(status[mask], return_counts=True)
        fail_rows.append({"group": label, **keys, "runs": n, "failed": failed,
                          "rate": failed / n if n else math.nan, "wilson_low": flo, "wilson_high": fhi,
                          "statuses": ", ".join(f"{s} {c}" for s, c in zip(kinds, counts))})
        ranked = []
        for p in spec.vary:
            rho, pval, pairs = spearman(np.asarray(cols[p], float)[mask & ok], y[mask & ok])
            ranked.append({"group": label, **keys, "parameter": p, "spearman_rho": rho, "p_value": pval,
                           "pairs": pairs})
        ranked.sort(key=lambda r: -abs(r["spearman_rho"]) if math.isfinite(r["spearman_rho"]) else 0.0)
        for i, r in enumerate(ranked):
            sens_rows.append({**r, "rank": i + 1})

    figures = _figures(spec, cols, groups, ok, crit)
    n_runs = len(cols["run"])
    kinds, counts = np.unique(status, return_counts=True)
    overview = (f"<p>{html.escape(spec.description) if spec.description else ''}</p>"
                f"<p>{n_runs} runs: {spec.samples} draws ({spec.method.replace('_', ' ')}, seed {spec.seed}) of "
                f"{len(spec.vary)} varied parameter(s) ({html.escape(', '.join(spec.vary)) or 'none'}) for each of "
                f"{len(groups)} group(s) ({html.escape(', '.join(g[0] for g in groups))}); statuses: "
                f"{html.escape(', '.join(f'{s} {c}' for s, c in zip(kinds, counts)))}. Every group sees the same "
                "draws. Statistics over the completed runs; intervals are 95 %: BCa bootstrap "
                f"({N_RESAMPLES} resamples) for the mean and percentiles, Wilson for the rates.</p>")
    verdicts = "".join(f"<li><b>{html.escape(r['group'])}</b>: {r[f'at least {crit.fraction:g}']} "
                       f"({_fmt(100 * r['fraction'], 3)} % of runs, 95 % interval {_fmt(100 * r['wilson_low'], 3)}"
                       f"-{_fmt(100 * r['wilson_high'], 3)} %; p{100 * crit.fraction:g} "
                       f"{_fmt(r[f'p{100 * crit.fraction:g} of {crit.metric}'])} "
                       f"[{_fmt(r['p_low'])}, {_fmt(r['p_high'])}])</li>" for r in answer)
    question = (f"<p>Which group keeps <code>{crit.metric}</code> at most {crit.at_most:g} in at least "
                f"{100 * crit.fraction:g} % of its runs? A run that did not complete counts as a miss. "
                "<i>yes</i>: the whole Wilson interval of the fraction is at least the target; <i>no</i>: none "
                f"of it is; <i>undecided</i>: more runs are needed.</p><ul>{verdicts}</ul>")
    sections = [("Sweep", Html(overview)), ("Answer", Html(question + table_html(answer)))]
    tables = [("criterion", answer), ("statistics", stats_rows), ("failures", fail_rows), ("sensitivity", sens_rows)]
    scen = {"SPEC": (Path(sweep_dir) / SPEC_COPY).read_text(encoding="utf-8")}
    return render_report(out, title=f"Sweep {spec.name}", sections=sections, tables=tables, figures=figures,
                         scenarios=scen)


def _one(title: str, size=(7.0, 4.0)):
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    ax = fig.add_subplot(1, 1, 1)
    ax.set_title(title)
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.22, top=0.9)
    return fig, ax


def _figures(spec, cols, groups, ok, crit) -> list:
    from ..reporting.plots import _new_figure

    y = np.asarray(cols[crit.metric], float)
    figs = []
    fig, ax = _one(f"Empirical CDF of {crit.metric} per group")
    for label, _, mask in groups:
        v, F = ecdf(y[mask & ok])
        if len(v):
            ax.step(v, F, where="post", label=label)
    ax.axvline(crit.at_most, color="k", lw=0.8, ls="--")
    ax.axhline(crit.fraction, color="k", lw=0.8, ls=":")
    ax.set_xlabel(crit.metric)
    ax.set_ylabel("fraction of completed runs")
    ax.legend(fontsize=6)
    figs.append(("ecdf", (fig, f"dashed: {crit.at_most:g}; dotted: {crit.fraction:g}")))

    fig, ax = _one("Failure rate per group (Wilson 95 %)")
    for i, (label, _, mask) in enumerate(groups):
        n = int(mask.sum())
        k = int((mask & ~ok).sum())
        lo, hi = wilson_interval(k, n)
        r = k / n if n else math.nan
        ax.errorbar([i], [r], yerr=[[max(0.0, r - lo)], [max(0.0, hi - r)]], fmt="o", capsize=3)
    ax.set_xticks(range(len(groups)))
    ax.set_xticklabels([g[0] for g in groups], rotation=20, fontsize=6, ha="right")
    ax.set_ylabel("failure rate")
    figs.append(("failures", fig))

    if spec.vary:
        ncols = min(3, len(spec.vary))
        nrows = math.ceil(len(spec.vary) / ncols)
        fig, axes = _new_figure(nrows, ncols, f"{crit.metric} against each varied parameter")
        for j, p in enumerate(spec.vary):
            ax = axes[j // ncols, j % ncols]
            x = np.asarray(cols[p], float)
            for label, _, mask in groups:
                # rasterized: in the SVG the points are one embedded image (the PNG is the same bytes); as
                # vector markers, paper_robustness's 16 x 6000 points made a 14 MB SVG in 5 s
                ax.scatter(x[mask & ok], y[mask & ok], s=4, alpha=0.6, label=label, rasterized=True)
            ax.set_xlabel(p, fontsize=7)
            ax.set_ylabel(crit.metric, fontsize=7)
        for j in range(len(spec.vary), nrows * ncols):
            axes[j // ncols, j % ncols].set_visible(False)
        axes[0, 0].legend(fontsize=5)
        figs.append(("scatter", fig))
    return figs
