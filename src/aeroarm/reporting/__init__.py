"""Reporting: figures of results and self-contained HTML report pages.

Plot functions return ``(fig, axes)`` and never show; :func:`render_report` writes one
``index.html`` with every image embedded; :func:`report_runs` is the page of a set of run folders
(``aeroarm report``). Reporting only reads results and metrics; the simulator never plots.
"""

from .page import Claim, Html, render_report
from .plots import (
    figure_bytes,
    plot_columns,
    plot_controls,
    plot_ee_error,
    plot_estimates,
    plot_ideal_vs_disturbed,
    plot_states,
    save_figure,
)
from .runs import controller_columns, load_run, main_report, report_runs
from .tables import as_table, table_csv, table_html, table_markdown, write_table

__all__ = [
    "Claim", "Html", "as_table", "controller_columns", "figure_bytes", "load_run", "main_report",
    "plot_columns", "plot_controls", "plot_ee_error", "plot_estimates", "plot_ideal_vs_disturbed",
    "plot_states", "render_report", "report_runs", "save_figure", "table_csv", "table_html",
    "table_markdown", "write_table",
]
