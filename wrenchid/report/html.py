"""Building blocks of the self-contained HTML page: escaping, numbers, tables, figures, sections.

Everything is plain strings: a report is a few megabytes of markup, and a template engine would
add nothing but indirection. The style sheets and scripts are files of the package
(:mod:`wrenchid.report.assets`), inlined. Every number shown in a table carries its exact value
in a ``data-value`` attribute (Python's shortest round-trip ``repr``), so a reader, or a test,
can recover what was drawn from the results without parsing the rounded text.
"""

from __future__ import annotations

import html
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

from wrenchid.report.assets import SCRIPTS, inline_script, inline_style

__all__ = [
    "MISSING",
    "Block",
    "Cell",
    "LiveRef",
    "Num",
    "Raw",
    "Section",
    "breakable",
    "cell_html",
    "definition_list",
    "document",
    "esc",
    "figure_html",
    "fmt",
    "note",
    "slug",
    "table",
]

MISSING = "–"
"""What a table shows for a value that is absent or not finite."""


def esc(text: object) -> str:
    """HTML-escape ``str(text)`` (quotes included, safe inside attributes)."""
    return html.escape(str(text), quote=True)


def slug(text: str) -> str:
    """A lower-case id fragment: letters, digits and single hyphens."""
    s = re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")
    return s or "x"


def fmt(value: float | int | None, digits: int = 5) -> str:
    """A number with ``digits`` significant digits, plain or in e-notation as ``g`` picks.

    None, NaN and infinities give :data:`MISSING`; integers are shown whole.
    """
    if value is None:
        return MISSING
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    v = float(value)
    if not math.isfinite(v):
        return MISSING
    if v == 0.0:
        return "0"
    return f"{v:.{digits}g}"


@dataclass(frozen=True)
class Num:
    """A numeric table cell.

    Attributes:
        value: the exact value (None or non-finite: shown as missing).
        digits: significant digits shown.
        suffix: text after the number (e.g. ``%``), outside the parsed value.
        cls: extra CSS class (``bad``, ``good``, ``warn``).
    """

    value: float | int | None
    digits: int = 5
    suffix: str = ""
    cls: str = ""


@dataclass(frozen=True)
class Raw:
    """Markup inserted as is (already escaped)."""

    markup: str


Cell = str | Num | Raw | float | int | None
"""What a table cell may hold."""


def _data_value(value: float | int | None) -> str | None:
    if value is None or isinstance(value, bool):
        return None
    if isinstance(value, int):
        return str(value)
    v = float(value)
    return repr(v) if math.isfinite(v) else None


_DOT = re.compile(r"(?<=[A-Za-z0-9_])\.(?=[A-Za-z_])")
_LONG_NAME = re.compile(r"[A-Za-z0-9_.]{16,}")


def breakable(text: str) -> str:
    """``text`` escaped, with a line-break opportunity (``<wbr>``) after each dot inside a long
    dotted name (16 characters or more, e.g. ``propulsion.upper.k_t``; paths and short names
    are left alone), so narrow columns wrap there, not past the page."""
    return _LONG_NAME.sub(lambda m: _DOT.sub(".<wbr>", m.group(0)), esc(text))


def cell_html(cell: Cell, tag: str = "td") -> str:
    """One ``<td>``/``<th>``: numbers right-aligned with their exact ``data-value``."""
    if isinstance(cell, Raw):
        return f"<{tag}>{cell.markup}</{tag}>"
    if isinstance(cell, bool):
        return f"<{tag}>{'yes' if cell else 'no'}</{tag}>"
    if isinstance(cell, int | float) or cell is None:
        cell = Num(cell)
    if isinstance(cell, Num):
        classes = " ".join(c for c in ("num", cell.cls) if c)
        dv = _data_value(cell.value)
        attr = f' data-value="{dv}"' if dv is not None else ""
        text = fmt(cell.value, cell.digits)
        suffix = esc(cell.suffix) if dv is not None and cell.suffix else ""
        return f'<{tag} class="{classes}"{attr}>{esc(text)}{suffix}</{tag}>'
    return f"<{tag}>{breakable(cell)}</{tag}>"


def table(
    headers: Sequence[str],
    rows: Iterable[Sequence[Cell]],
    caption: str | None = None,
    table_id: str | None = None,
    cls: str = "",
    row_headers: bool = False,
    row_attrs: Sequence[Mapping[str, str]] | None = None,
) -> str:
    """A ``<table>`` with a header row; ``row_headers`` makes each row's first cell a ``<th>``;
    ``row_attrs``: attributes of each ``<tr>`` of the body (e.g. ``id``, ``data-*``)."""
    attrs = []
    if table_id:
        attrs.append(f'id="{esc(table_id)}"')
    if cls:
        attrs.append(f'class="{esc(cls)}"')
    head = "".join(f'<th scope="col">{esc(h)}</th>' for h in headers)
    body = []
    for i, row in enumerate(rows):
        cells = []
        for j, c in enumerate(row):
            if j == 0 and row_headers and isinstance(c, str):
                cells.append(f'<th scope="row">{breakable(c)}</th>')
            else:
                cells.append(cell_html(c))
        attrs_i = row_attrs[i] if row_attrs is not None and i < len(row_attrs) else {}
        tr = "<tr" + "".join(f' {k}="{esc(v)}"' for k, v in attrs_i.items()) + ">"
        body.append(tr + "".join(cells) + "</tr>")
    cap = f"<caption>{esc(caption)}</caption>" if caption else ""
    open_tag = "<table" + ("".join(" " + a for a in attrs)) + ">"
    return (f'<div class="table-wrap">{open_tag}{cap}<thead><tr>{head}</tr></thead>'
            f"<tbody>{''.join(body)}</tbody></table></div>")


def definition_list(items: Iterable[tuple[str, Cell]], cls: str = "facts") -> str:
    """A compact ``<dl>`` of label/value pairs."""
    parts = []
    for label, value in items:
        inner = cell_html(value, "dd")
        parts.append(f"<dt>{esc(label)}</dt>{inner}")
    return f'<dl class="{esc(cls)}">{"".join(parts)}</dl>'


def note(text: str, kind: str = "info") -> str:
    """A highlighted paragraph (``info``, ``warn`` or ``bad``)."""
    return f'<p class="note {esc(kind)}">{esc(text)}</p>'


@dataclass(frozen=True)
class LiveRef:
    """The interactive view of a figure: ``chart`` of the group ``group`` (see
    :mod:`wrenchid.report.interactive`)."""

    group: str
    chart: str


def figure_html(svg: str, caption: str, fig_id: str, live: LiveRef | None = None) -> str:
    """A ``<figure>`` holding one inline SVG and its caption; with ``live``, also the empty
    container its interactive view is drawn into (the SVG then shows only in print and
    without JavaScript)."""
    if live is None:
        return (f'<figure id="{esc(fig_id)}" class="plot">{svg}'
                f"<figcaption>{esc(caption)}</figcaption></figure>")
    return (f'<figure id="{esc(fig_id)}" class="plot live" data-group="{esc(live.group)}" '
            f'data-chart="{esc(live.chart)}">{svg}<div class="iplot"></div>'
            f"<figcaption>{esc(caption)}</figcaption></figure>")


@dataclass
class Block:
    """A titled part of a section (one result directory, one topic)."""

    title: str
    anchor: str
    body: list[str] = field(default_factory=list)

    def html(self, level: int = 3) -> str:
        """The block as a heading plus its body."""
        return (f'<section class="block" id="{esc(self.anchor)}">'
                f"<h{level}>{esc(self.title)}</h{level}>{''.join(self.body)}</section>")


@dataclass
class Section:
    """One top-level section of the report (Identification, Replay, ISS, Provenance)."""

    title: str
    anchor: str
    intro: list[str] = field(default_factory=list)
    blocks: list[Block] = field(default_factory=list)

    def html(self) -> str:
        """The section with its blocks."""
        inner = "".join(self.intro) + "".join(b.html() for b in self.blocks)
        return (f'<section class="top" id="{esc(self.anchor)}">'
                f"<h2>{esc(self.title)}</h2>{inner}</section>")


STYLES = ("static/report.css",)
"""Style sheets of every page."""

INTERACTIVE_STYLES = ("vendor/uPlot.min.css", "static/interactive.css")
"""Style sheets added to an interactive page."""

NOSCRIPT = ("<noscript><p class=\"note\">The figures are static: their interactive versions "
            "(zoom, linked cursors, events, 3D view) need JavaScript.</p></noscript>")


def document(title: str, subtitle: str, sections: Sequence[Section], footer: str,
             interactive: bool = True) -> str:
    """The complete page; ``interactive`` adds the chart library and the page's scripts (a
    static page has only the script that opens collapsed details for printing)."""
    toc_items = []
    for s in sections:
        sub = "".join(f'<li><a href="#{esc(b.anchor)}">{esc(b.title)}</a></li>'
                      for b in s.blocks)
        sub_html = f"<ol>{sub}</ol>" if sub else ""
        toc_items.append(f'<li><a href="#{esc(s.anchor)}">{esc(s.title)}</a>{sub_html}</li>')
    toc = f'<nav class="toc" aria-label="Contents"><ol>{"".join(toc_items)}</ol></nav>'
    body = "".join(s.html() for s in sections)
    styles = STYLES + (INTERACTIVE_STYLES if interactive else ())
    head_script = inline_script("static/boot.js") if interactive else ""
    scripts = "".join(inline_script(n) for n in ("static/print.js",
                                                 *(SCRIPTS if interactive else ())))
    return (
        "<!DOCTYPE html>\n"
        '<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        '<meta name="generator" content="wrenchid">\n'
        f"<title>{esc(title)}</title>\n{inline_style(styles)}\n{head_script}\n</head>\n"
        f'<body>\n<header class="top"><h1>{esc(title)}</h1><p>{esc(subtitle)}</p></header>\n'
        f"{NOSCRIPT if interactive else ''}{toc}\n<main>\n{body}\n</main>\n"
        f"<footer>{esc(footer)}</footer>\n{scripts}\n</body>\n</html>\n"
    )
