"""One self-contained HTML report page: text sections, tables, figures, claims, scenarios.

The page is data plus a template (plain Python string templates, no Jinja2): every image is
embedded as a ``data:`` URI (base64 PNG), the style sheet is inline, and there are no scripts,
web fonts or network references. Tables are also written beside the page as CSV and Markdown,
figures as PNG (and SVG, as asked)::

    OUT/index.html
    OUT/tables/<name>.csv, <name>.md
    OUT/figures/<name>.png, <name>.svg
"""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import yaml

from .. import __version__
from ..config import atomic_write_bytes, atomic_write_text
from ..errors import ConfigError
from .plots import DPI, figure_bytes
from .tables import table_html, write_table

HOLDS = ("yes", "no", "soft")
CLAIM_COLUMNS = ("id", "claim", "measured", "check", "holds", "plant")


class Html(str):
    """Trusted HTML: a section body of this type is inserted as it is (anything else is escaped)."""


@dataclass(frozen=True)
class Claim:
    """One row of the claims table (spec Part 2 E.3).

    id : the claim's number or name; claim : what the paper says; measured : our value(s);
    check : the test applied (threshold); holds : ``yes`` / ``no`` / ``soft`` (a soft check is
    reported, not asserted; ``True``/``False`` are accepted for yes/no); plant : the plant(s) run.
    """

    id: str
    claim: str
    measured: str
    check: str
    holds: str
    plant: str = ""

    def __post_init__(self):
        object.__setattr__(self, "holds", normalize_holds(self.holds))
        for f in ("id", "claim", "measured", "check", "plant"):
            object.__setattr__(self, f, str(getattr(self, f)))


def normalize_holds(v) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    s = str(v).strip().lower()
    if s not in HOLDS:
        raise ValueError(f"claim holds = {v!r}: expected one of {HOLDS} (or True/False)")
    return s


def as_claim(c) -> Claim:
    if isinstance(c, Claim):
        return c
    if isinstance(c, Mapping):
        unknown = set(c) - set(CLAIM_COLUMNS)
        missing = {"id", "claim", "measured", "check", "holds"} - set(c)
        if unknown or missing:
            raise ValueError(f"claim {dict(c)!r}: unknown keys {sorted(unknown)}, missing {sorted(missing)}; "
                             f"expected keys {CLAIM_COLUMNS}")
        return Claim(**{k: c[k] for k in c})
    raise TypeError(f"claim: expected a Claim or a mapping with keys {CLAIM_COLUMNS}, got {type(c).__name__}")


def slug(name: str) -> str:
    """A file- and anchor-safe name: letters, digits, ``-`` and ``_``."""
    s = re.sub(r"[^A-Za-z0-9_-]+", "-", str(name)).strip("-")
    return s or "item"


def _unique_slugs(names, reserved=()) -> list[str]:
    seen: dict[str, int] = {r: 1 for r in reserved}
    out = []
    for n in names:
        s = slug(n)
        if s in seen:
            seen[s] += 1
            s = f"{s}-{seen[s]}"
        else:
            seen[s] = 1
        out.append(s)
    return out


def _items(x) -> list[tuple]:
    if x is None:
        return []
    if isinstance(x, Mapping):
        return list(x.items())
    return [tuple(i) for i in x]


def _paragraphs(body) -> str:
    if isinstance(body, Html):
        return str(body)
    parts = [p.strip() for p in re.split(r"\n\s*\n", str(body)) if p.strip()]
    return "".join(f"<p>{html.escape(p)}</p>" for p in parts)


def _figure_and_caption(v):
    """A figure entry: Figure, (Figure, axes), (Figure, caption) or {"figure": .., "caption": ..}."""
    if isinstance(v, Mapping):
        return v["figure"], str(v.get("caption", ""))
    if isinstance(v, tuple):
        fig = v[0]
        cap = v[1] if len(v) > 1 and isinstance(v[1], str) else ""
        return fig, cap
    return v, ""


_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Helvetica,Arial,sans-serif;margin:2em auto;
max-width:1400px;padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.6em;margin-bottom:.2em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:1.6em}
h3{font-size:1.05em;margin-bottom:.3em}
.meta{color:#666;font-size:.9em}
table{border-collapse:collapse;margin:.5em 0 1em;font-size:.85em}
th,td{border:1px solid #ccc;padding:.25em .5em;text-align:left;vertical-align:top}
th{background:#f2f2f2}td.num{text-align:right;font-variant-numeric:tabular-nums}
tr.yes td.holds{background:#dff0d8}tr.no td.holds{background:#f2dede}tr.soft td.holds{background:#fcf8e3}
figure{margin:1em 0}figure img{max-width:100%;height:auto;border:1px solid #eee}
figcaption{color:#555;font-size:.9em}
pre{background:#f7f7f7;border:1px solid #ddd;padding:.6em;overflow:auto;max-height:40em;font-size:.8em}
.files{font-size:.8em;color:#666}
"""

_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
<style>{css}</style>
</head>
<body>
<h1>{title}</h1>
<p class="meta">aeroarm {version}</p>
{toc}
{body}
</body>
</html>
"""


def _claims_html(claims: list[Claim]) -> str:
    head = "".join(f"<th>{c}</th>" for c in CLAIM_COLUMNS)
    rows = []
    for c in claims:
        cells = [html.escape(c.id), html.escape(c.claim), html.escape(c.measured), html.escape(c.check)]
        rows.append(f'<tr class="{c.holds}">' + "".join(f"<td>{x}</td>" for x in cells)
                    + f'<td class="holds">{c.holds}</td><td>{html.escape(c.plant)}</td></tr>')
    return f'<table class="claims"><thead><tr>{head}</tr></thead><tbody>{"".join(rows)}</tbody></table>'


#: The figure files a page can write beside it (the page itself embeds the PNG).
FIGURE_FORMATS = ("png", "svg")


def check_figure_formats(formats, field: str = "formats") -> tuple[str, ...]:
    """``formats`` as a tuple of :data:`FIGURE_FORMATS`, ``png`` included (the page embeds it); a
    ConfigError naming ``field`` otherwise."""
    given = formats  # (the message names the value as the caller wrote it)
    if isinstance(formats, str):
        formats = [f for f in formats.replace(",", " ").split() if f]
    out = tuple(dict.fromkeys(str(f).strip().lower() for f in formats))
    if "png" not in out or any(f not in FIGURE_FORMATS for f in out):
        raise ConfigError(field, given, "png, optionally with svg (png,svg): the page embeds the PNG")
    return out


def render_report(out_dir: str | Path, *, title: str, sections=(), tables=None, figures=None, claims=(),
                  scenarios=None, version: str | None = None, dpi: int = DPI,
                  formats=FIGURE_FORMATS) -> Path:
    """Write ``out_dir/index.html``, one self-contained page, and the files beside it.

    Parameters
    ----------
    out_dir : path
        Created if needed.
    title : str
    sections : mapping heading -> text, or sequence of (heading, text)
        Plain text (escaped; blank lines separate paragraphs) or :class:`Html` (inserted as it is).
    tables : mapping name -> table-like, or sequence of (name, table-like)
        See :mod:`aeroarm.reporting.tables`; each is also written as ``tables/<name>.csv`` and ``.md``.
    figures : mapping name -> figure entry, or sequence of (name, entry)
        A Figure, the ``(fig, axes)`` of a plot function, ``(fig, caption)`` or
        ``{"figure": fig, "caption": text}``; embedded as base64 PNG, also written as
        ``figures/<name>.<format>`` for each of ``formats``.
    claims : sequence of :class:`Claim` or mappings with keys ``id claim measured check holds plant``
        Also written as ``tables/claims.csv`` and ``.md``.
    scenarios : mapping name -> YAML text or dict (the resolved scenarios), shown in ``<pre>``
    version : str
        Package version shown on the page (default: this aeroarm's).
    formats : sequence of ``"png"``, ``"svg"``
        The figure files written beside the page (``png`` always: it is the one embedded).

    Returns
    -------
    Path of ``index.html``.
    """
    formats = check_figure_formats(formats)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    version = __version__ if version is None else str(version)
    claims = [as_claim(c) for c in (claims or ())]
    sec_items = _items(sections)
    tab_items = _items(tables)
    fig_items = _items(figures)
    scen_items = _items(scenarios)
    parts: list[str] = []
    toc: list[tuple[str, str]] = []
    # The files beside the page are written by a few threads (each write waits on its fsync, which lets
    # the others go: the 120 files of a reproduction in about 0.1 s instead of 0.35 s); the page last,
    # once every file is written.
    writer = ThreadPoolExecutor(max_workers=8, thread_name_prefix="aeroarm-page")
    written = []
    try:
        _page_parts(parts, toc, out, sec_items, tab_items, fig_items, claims, scen_items, formats, dpi, writer, written)
    finally:
        writer.shutdown(wait=True)
    for w in written:
        w.result()  # (the first error, if a file could not be written: no page then)
    return _write_page(out, title, version, parts, toc)


def _page_parts(parts, toc, out, sec_items, tab_items, fig_items, claims, scen_items, formats, dpi, writer,
                written) -> None:
    """The sections of the page (into ``parts`` and ``toc``); the files beside it sent to ``writer``."""
    for (heading, body), sid in zip(sec_items, _unique_slugs(f"s-{h}" for h, _ in sec_items)):
        toc.append((sid, str(heading)))
        parts.append(f'<section id="{sid}"><h2>{html.escape(str(heading))}</h2>{_paragraphs(body)}</section>')

    if tab_items:
        toc.append(("tables", "Tables"))
        chunk = ['<section id="tables"><h2>Tables</h2>']
        for (name, data), s in zip(tab_items, _unique_slugs((n for n, _ in tab_items),
                                                                 reserved=("claims",) if claims else ())):
            written.append(writer.submit(write_table, data, out / "tables" / s))
            chunk.append(f'<h3 id="t-{s}">{html.escape(str(name))}</h3>{table_html(data)}'
                         f'<p class="files">tables/{s}.csv, tables/{s}.md</p>')
        chunk.append("</section>")
        parts.append("".join(chunk))

    if fig_items:
        toc.append(("figures", "Figures"))
        chunk = ['<section id="figures"><h2>Figures</h2>']
        for (name, entry), s in zip(fig_items, _unique_slugs(n for n, _ in fig_items)):
            fig, caption = _figure_and_caption(entry)
            png = figure_bytes(fig, "png", dpi=dpi)
            written.append(writer.submit(atomic_write_bytes, out / "figures" / f"{s}.png", png))
            for fmt in (f for f in formats if f != "png"):
                written.append(writer.submit(atomic_write_bytes, out / "figures" / f"{s}.{fmt}",
                                             figure_bytes(fig, fmt, dpi=dpi)))
            uri = "data:image/png;base64," + base64.b64encode(png).decode("ascii")
            cap = html.escape(str(name)) + (f": {html.escape(caption)}" if caption else "")
            files = ", ".join(f"figures/{s}.{fmt}" for fmt in formats)
            chunk.append(f'<figure id="f-{s}"><img src="{uri}" alt="{html.escape(str(name))}">'
                         f'<figcaption>{cap} <span class="files">({files})</span>'
                         "</figcaption></figure>")
        chunk.append("</section>")
        parts.append("".join(chunk))

    if claims:
        toc.append(("claims", "Claims"))
        written.append(writer.submit(write_table, [{k: getattr(c, k) for k in CLAIM_COLUMNS} for c in claims],
                                     out / "tables" / "claims"))
        parts.append(f'<section id="claims"><h2>Claims</h2>{_claims_html(claims)}'
                     '<p class="files">tables/claims.csv, tables/claims.md</p></section>')

    if scen_items:
        toc.append(("scenarios", "Scenarios"))
        chunk = ['<section id="scenarios"><h2>Resolved scenarios</h2>']
        for (name, text), s in zip(scen_items, _unique_slugs(n for n, _ in scen_items)):
            if not isinstance(text, str):
                text = yaml.safe_dump(text, sort_keys=False)
            chunk.append(f'<h3 id="sc-{s}">{html.escape(str(name))}</h3><pre>{html.escape(text)}</pre>')
        chunk.append("</section>")
        parts.append("".join(chunk))


def _write_page(out: Path, title: str, version: str, parts: list[str], toc: list[tuple[str, str]]) -> Path:
    toc_html = ("<nav><ul>" + "".join(f'<li><a href="#{i}">{html.escape(h)}</a></li>' for i, h in toc)
                + "</ul></nav>") if toc else ""
    page = _PAGE.format(title=html.escape(title), css=_CSS, version=html.escape(version), toc=toc_html,
                        body="\n".join(parts))
    path = out / "index.html"
    atomic_write_text(path, page)
    return path
