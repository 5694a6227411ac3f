"""The report page of any set of run folders (``aeroarm report RUN_DIR ... --out DIR``).

Each run folder holds what ``aeroarm run`` writes: ``log.parquet``, ``scenario.yaml`` (resolved)
and ``summary.json``. The page has one summary row per run (status, message, plant, the metrics
of ``summary.json`` and the end-effector error of E.2), per run the figures of its states and
control signals (and of the controller's own columns, if any), and each resolved scenario.
"""

from __future__ import annotations

import html
import json
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa

from .. import __version__
from ..config import check_output_dir, parse_yaml_text
from ..errors import ConfigError
from ..metrics.ee import ee_error
from ..simulation.result import SimResult
from ..simulation.rundir import RUN_FILES  # noqa: F401  (the files of a run folder, defined once)
from .page import Html, render_report
from .plots import plot_columns, plot_controls, plot_ee_error, plot_states

#: At most this many controller columns are plotted per run (the rest are listed).
MAX_CONTROLLER_COLUMNS = 12

#: Log columns written by the simulation loop itself (README, "Log columns"); any other column
#: belongs to the controller (estimates, surfaces, desired attitude). Only for logs without groups.
_STANDARD = re.compile(
    r"^(t|p_[xyz]|v_[xyz]|quat_[xyzw]|roll|pitch|yaw|w_[xyz]|q_\d+|qd_\d+|ee_[xyz]|ee_v_[xyz]"
    r"|ref_(p|v|a|ee)_[xyz]|ref_psi|ref_roll|ref_pitch|ref_yaw|ref_q_\d+|ref_qd_\d+"
    r"|(cmd|app)_(f|M)_[xyz]|(cmd|app)_tau_\d+|T_\d+|unalloc_\d+|saturated"
    r"|dist_(p|o)_[xyz]|dist_m_\d+|dist_ee_(F|tau)_[xyz]|joint_limit_\d+)$"
)


def controller_columns(result: SimResult) -> list[str]:
    """Log columns that the simulation loop does not write itself (the controller's): the group the
    run declares (``meta["log_groups"]``), or, for a log written before runs carried their groups,
    the columns the names of :data:`_STANDARD` do not match."""
    groups = result.meta.get("log_groups")
    if isinstance(groups, dict) and isinstance(groups.get("controller"), list):
        return [c for c in groups["controller"] if c in result.columns]
    return [c for c in result.columns if not _STANDARD.match(c)]


@dataclass
class RunFolder:
    """One run folder read back: label, path, result, summary dict, resolved scenario text and that
    text loaded (None without a ``scenario.yaml``)."""

    label: str
    path: Path
    result: SimResult
    summary: dict
    scenario_text: str
    scenario: object = None


def load_run(path: str | Path, label: str | None = None) -> RunFolder:
    """Read a run folder; a folder without ``log.parquet`` is a :class:`ConfigError`.

    A missing ``summary.json`` or ``scenario.yaml`` is tolerated (status and message then come
    from the log's metadata) and noted on the page. A ``scenario.yaml`` that is not YAML, or that
    breaks the bounds of every YAML file the toolkit reads (:func:`aeroarm.config.parse_yaml_text`:
    nesting, aliases expanded, integer digits), is a :class:`ConfigError` naming the file.
    """
    p = Path(path)
    log = p / "log.parquet"
    if not p.is_dir():
        raise ConfigError(str(p), "no such folder", "a run folder written by `aeroarm run`")
    if not log.is_file():
        raise ConfigError(str(p), "no log.parquet",
                          "a run folder written by `aeroarm run` (log.parquet, scenario.yaml, summary.json)")
    try:
        result = SimResult.load_parquet(log)
    except (OSError, ValueError, KeyError, pa.ArrowException) as exc:
        raise ConfigError(str(log), type(exc).__name__, "a Parquet log written by `aeroarm run`") from None
    summary: dict = {}
    sp = p / "summary.json"
    if sp.is_file():
        try:
            summary = json.loads(sp.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise ConfigError(str(sp), exc.msg, "valid JSON written by `aeroarm run`") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(str(sp), type(exc).__name__, "a readable UTF-8 JSON file") from None
        _check_summary(sp, summary)
    sc = p / "scenario.yaml"
    scenario_text, scenario = "# no scenario.yaml in this run folder\n", None
    if sc.is_file():
        try:
            scenario_text = sc.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(str(sc), type(exc).__name__, "a readable UTF-8 YAML file") from None
        scenario = parse_yaml_text(scenario_text, str(sc))
    return RunFolder(label or p.name, p, result, summary, scenario_text, scenario)


#: The keys of ``summary.json`` the page reads: the types they must have when present, in words.
_SUMMARY_TYPES = {"t_end": ((int, float), "a number"), "samples": (int, "a whole number"),
                  "metrics": (dict, "a JSON object"), "status": (str, "a string"), "message": (str, "a string"),
                  "scenario": (str, "a string"), "plant": (str, "a string")}


def _check_summary(path: Path, summary) -> None:
    """A ``summary.json`` the page can read: a mapping whose known keys have their types, its metrics
    numbers or null."""
    if not isinstance(summary, dict):
        raise ConfigError(str(path), type(summary).__name__, "a JSON object written by `aeroarm run`")
    for key, (types, words) in _SUMMARY_TYPES.items():
        v = summary.get(key)
        if v is not None and (not isinstance(v, types) or isinstance(v, bool)):
            raise ConfigError(f"{path}: {key}", v, f"{words} (as `aeroarm run` writes it)")
    def number(x):
        return isinstance(x, (int, float)) and not isinstance(x, bool)

    for key, v in (summary.get("metrics") or {}).items():  # a number, a list of numbers (per joint), or null
        if v is not None and not number(v) and not (isinstance(v, list) and all(number(x) for x in v)):
            raise ConfigError(f"{path}: metrics.{key}", v,
                              "a number, a list of numbers or null (as `aeroarm run` writes it)")


def _platform_of(data):
    """The platform of a resolved scenario (as loaded by :func:`load_run`), or None (no scenario, no
    arm, or not loadable)."""
    from ..models.platform import Platform

    if not isinstance(data, dict) or not isinstance(data.get("platform"), (dict, str)):
        return None
    try:
        if isinstance(data["platform"], str):
            return Platform.from_file(data["platform"])
        return Platform.from_data(data["platform"])
    except ConfigError:
        return None


def _summary_row(run: RunFolder, ee: dict | None) -> dict:
    s, r = run.summary, run.result
    row = {
        "run": run.label,
        "scenario": s.get("scenario", r.meta.get("scenario", "")),
        "status": s.get("status", r.status),
        "message": s.get("message", r.message),
        "plant": s.get("plant", r.meta.get("plant", "")),
        "actuator_model": s.get("actuator_model", ""),
        "t_end_s": float(s.get("t_end", r.t_end)),
        "samples": int(s.get("samples", len(r.columns.get("t", [])))),
        "wall_time_s": s.get("wall_time_s"),
        "real_time_factor": s.get("real_time_factor"),
        "aeroarm_version": s.get("aeroarm_version", ""),
    }
    for k, v in (s.get("metrics") or {}).items():
        row[k] = v
    if ee is not None:
        row["ee_error_mean_m"] = ee["mean_norm_m"]
        row["ee_error_max_m"] = ee["max_norm_m"]
    return row


def _unique_labels(paths: Sequence[Path]) -> list[str]:
    labels = [p.name or str(p) for p in paths]
    if len(set(labels)) == len(labels):
        return labels
    return [f"{i + 1}-{lab}" for i, lab in enumerate(labels)]


def report_runs(run_dirs: Sequence[str | Path], out_dir: str | Path, *, title: str | None = None) -> Path:
    """Write the report page of the run folders ``run_dirs`` into ``out_dir``; returns ``index.html``.

    Per run: a summary row (status, message, plant, ``summary.json`` metrics, mean/max
    ``||e_ee||``), figures of states (with references), applied control signals, the
    end-effector error and the controller's own log columns, and the resolved scenario.
    """
    check_output_dir(out_dir, "out_dir")  # before reading the runs
    paths = [Path(p) for p in run_dirs]
    if not paths:
        raise ConfigError("run folders", [], "at least one run folder")
    runs = [load_run(p, lab) for p, lab in zip(paths, _unique_labels(paths))]
    rows, figures, notes = [], [], []
    for run in runs:
        res = run.result
        n = len(res.columns.get("t", []))
        ee_sum = None
        if n == 0:
            notes.append(f"{run.label}: the log has no samples; no figures.")
            rows.append(_summary_row(run, None))
            continue
        one = {run.label: res}
        fig_states = plot_states(one, title=f"{run.label}: states")[0]
        figures.append((f"{run.label} states",
                        (fig_states, "positions [m], Euler angles [deg], joints [deg]; reference dotted")))
        fig_ctrl = plot_controls(one, title=f"{run.label}: control signals")[0]
        figures.append((f"{run.label} controls",
                        (fig_ctrl, "applied body force [N], body moment [N m], joint torques [N m]")))
        platform = _platform_of(run.scenario)
        if platform is None:
            notes.append(f"{run.label}: no loadable platform in scenario.yaml; "
                         "end-effector error not computed.")
        else:
            e = ee_error(res, platform)
            ee_sum = e.summary()
            figures.append((f"{run.label} end-effector error",
                            (plot_ee_error({run.label: e}, title=f"{run.label}: end-effector error")[0],
                             "e_ee = p_ee - p_ee,d with the level task target (spec Part 2 E.2), cm")))
        extra = controller_columns(res)
        if extra:
            shown = extra[:MAX_CONTROLLER_COLUMNS]
            if len(extra) > len(shown):
                notes.append(f"{run.label}: controller columns not plotted: {', '.join(extra[len(shown):])}.")
            figures.append((f"{run.label} controller columns",
                            (plot_columns(one, shown, title=f"{run.label}: controller columns")[0],
                             "columns named by the controller (see its documentation for units)")))
        rows.append(_summary_row(run, ee_sum))
    listing = "".join(f"<li><code>{html.escape(str(r.path))}</code>: {html.escape(r.label)}</li>"
                      for r in runs)
    sections = [("Runs", Html(f"<p>{len(runs)} run folder(s):</p><ul>{listing}</ul>"))]
    if notes:
        sections.append(("Notes", "\n\n".join(notes)))
    return render_report(
        out_dir,
        title=title or f"aeroarm report: {len(runs)} run(s)",
        sections=sections,
        tables=[("run summary", rows)],
        figures=figures,
        claims=(),
        scenarios=[(r.label, r.scenario_text) for r in runs],
        version=__version__,
    )


def main_report(run_dirs: Sequence[str | Path], out: str | Path) -> Path:
    """Entry point of ``aeroarm report RUN_DIR ... --out DIR``: writes the page, returns its path."""
    return report_runs([Path(p) for p in run_dirs], Path(out))
