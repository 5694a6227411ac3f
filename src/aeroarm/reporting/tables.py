"""Tables for reports: any table-like value -> header + rows -> CSV, Markdown and HTML.

A *table-like* value is one of

- a mapping of column name -> sequence (all of one length),
- a sequence of row mappings (columns in first-seen order),
- an object with ``as_rows()`` (e.g. :class:`aeroarm.metrics.PaperTable`),
- an object with ``to_dict(orient="records")`` (a pandas DataFrame, which is not a dependency).
"""

from __future__ import annotations

import csv
import html
import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import atomic_write_text

#: Significant digits of floats in Markdown and HTML (CSV keeps full precision).
DISPLAY_DIGITS = 4


@dataclass(frozen=True)
class Table:
    """A normalised table: column names and rows of cell values."""

    header: tuple[str, ...]
    rows: tuple[tuple, ...]


def as_table(data) -> Table:
    """Normalise a table-like value (see the module docstring) to a :class:`Table`."""
    if isinstance(data, Table):
        return data
    if hasattr(data, "as_rows") and callable(data.as_rows):
        return as_table(list(data.as_rows()))
    if hasattr(data, "to_dict") and callable(data.to_dict) and not isinstance(data, Mapping):
        return as_table(list(data.to_dict(orient="records")))
    if isinstance(data, Mapping):
        header = tuple(str(k) for k in data)
        cols = [list(np.atleast_1d(np.asarray(v, dtype=object))) if not isinstance(v, (str, bytes)) else [v]
                for v in data.values()]
        lengths = {len(c) for c in cols}
        if len(lengths) > 1:
            raise ValueError(f"table columns have different lengths: "
                             f"{dict(zip(header, (len(c) for c in cols)))}")
        n = lengths.pop() if lengths else 0
        return Table(header, tuple(tuple(c[i] for c in cols) for i in range(n)))
    if isinstance(data, Sequence) and not isinstance(data, (str, bytes)):
        header: list[str] = []
        for i, row in enumerate(data):
            if not isinstance(row, Mapping):
                raise TypeError(f"table row {i}: expected a mapping of column -> value, "
                                f"got {type(row).__name__}")
            for k in row:
                if str(k) not in header:
                    header.append(str(k))
        rows = tuple(tuple(_get(row, h) for h in header) for row in data)
        return Table(tuple(header), rows)
    raise TypeError(f"expected a table-like value (mapping of columns, list of row mappings, an object with "
                    f"as_rows() or a DataFrame), got {type(data).__name__}")


def _get(row: Mapping, key: str):
    if key in row:
        return row[key]
    for k, v in row.items():
        if str(k) == key:
            return v
    return ""


def _is_float(v) -> bool:
    return isinstance(v, (float, np.floating))


def format_cell(v, *, digits: int = DISPLAY_DIGITS) -> str:
    """A cell for display: floats to ``digits`` significant digits, None and NaN as ``-``."""
    if v is None:
        return "-"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if _is_float(v):
        x = float(v)
        if math.isnan(x):
            return "-"
        return f"{x:.{digits}g}"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return str(v)


def _csv_cell(v) -> str:
    if v is None:
        return ""
    if _is_float(v):
        return repr(float(v))
    if isinstance(v, (np.integer,)):
        return str(int(v))
    return str(v)


def table_csv(data) -> str:
    tab = as_table(data)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(tab.header)
    for row in tab.rows:
        w.writerow([_csv_cell(v) for v in row])
    return buf.getvalue()


def _md_escape(s: str) -> str:
    return s.replace("|", "\\|").replace("\n", " ")


def table_markdown(data, *, digits: int = DISPLAY_DIGITS) -> str:
    tab = as_table(data)
    lines = ["| " + " | ".join(_md_escape(h) for h in tab.header) + " |",
             "|" + "|".join("---" for _ in tab.header) + "|"]
    for row in tab.rows:
        lines.append("| " + " | ".join(_md_escape(format_cell(v, digits=digits)) for v in row) + " |")
    return "\n".join(lines) + "\n"


def table_html(data, *, digits: int = DISPLAY_DIGITS, css_class: str = "data") -> str:
    tab = as_table(data)
    head = "".join(f"<th>{html.escape(h)}</th>" for h in tab.header)
    body = []
    for row in tab.rows:
        cells = []
        for v in row:
            num = _is_float(v) or (isinstance(v, (int, np.integer)) and not isinstance(v, bool))
            cls = ' class="num"' if num else ""
            cells.append(f"<td{cls}>{html.escape(format_cell(v, digits=digits))}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return (f'<table class="{css_class}"><thead><tr>{head}</tr></thead>'
            f"<tbody>{''.join(body)}</tbody></table>")


def write_table(data, stem: str | Path, *, digits: int = DISPLAY_DIGITS) -> tuple[Path, Path]:
    """Write ``stem.csv`` (full precision) and ``stem.md`` (``digits`` significant digits), atomically.

    Returns the two paths.
    """
    stem = Path(stem)
    csv_path = stem.with_name(stem.name + ".csv")
    md_path = stem.with_name(stem.name + ".md")
    atomic_write_text(csv_path, table_csv(data))
    atomic_write_text(md_path, table_markdown(data, digits=digits))
    return csv_path, md_path
