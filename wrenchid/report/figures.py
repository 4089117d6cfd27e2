"""Matplotlib figures as inline SVG, and the plotting helpers the sections share.

Figures are built on :class:`matplotlib.figure.Figure` directly (no pyplot, no global figure
registry, no GUI backend) and serialised to SVG with text as paths, so the page renders the same
everywhere without fonts or network. Each SVG is rewritten before it is inlined:

* the XML prolog and the RDF metadata (which carries ``http://`` namespace URIs) are dropped;
* ids that nothing references are removed and the others get a per-figure prefix, because
  every matplotlib SVG reuses the same glyph and clip-path ids and an HTML page must not;
* the root gets ``role="img"`` and an ``aria-label``.

Dense scatter plots are rasterised inside the SVG (``rasterized=True``), which keeps the axes
and text sharp while the points cost a small embedded PNG.
"""

from __future__ import annotations

import io
import re
import zlib
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any, Literal

import matplotlib
import numpy as np
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.figure import Figure
from numpy.typing import ArrayLike

from wrenchid.detect import EVENT_KINDS
from wrenchid.report.decimate import display_line
from wrenchid.report.html import LiveRef, esc, figure_html, slug

__all__ = [
    "AXIS_COLORS",
    "EVENT_COLORS",
    "INSTANT_KINDS",
    "STYLE",
    "event_color",
    "event_kinds",
    "new_figure",
    "plot_line",
    "shade_events",
    "style",
    "to_svg",
]

STYLE: dict[str, Any] = {
    "svg.fonttype": "path",
    "svg.hashsalt": "wrenchid",
    "svg.image_inline": True,
    "font.size": 9.0,
    "axes.titlesize": 9.5,
    "axes.labelsize": 9.0,
    "legend.fontsize": 8.0,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "axes.grid": True,
    "grid.color": "#d0d7de",
    "grid.linewidth": 0.5,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "lines.linewidth": 1.0,
    "legend.frameon": False,
    "figure.dpi": 100,
    "savefig.dpi": 150,
    "path.simplify": True,
    "axes.formatter.useoffset": False,
    "axes.formatter.limits": (-4, 5),
}
"""rcParams applied while a figure is built and saved."""

AXIS_COLORS = ("#d62728", "#2ca02c", "#1f77b4")
"""Colours of the x, y, z components (red, green, blue, as in the paper's plots)."""

KIND_COLORS = {
    "collision": "#e45756",
    "contact": "#f58518",
    "load": "#b279a2",
    "wind": "#72b7b2",
    "takeoff": "#4c78a8",
    "landing": "#4c78a8",
}
"""Colours of the event kinds the report has always drawn."""

_PALETTE = ("#9d755d", "#54a24b", "#eeca3b", "#ff9da6", "#79706e", "#439894", "#d67195",
            "#8c6bb1")
"""Colours for the other kinds, in the order the detector lists them (none of them one of
:data:`KIND_COLORS`, so that a kind never looks like another)."""

INSTANT_KINDS = ("takeoff", "landing")
"""Kinds drawn as a dashed line at their time rather than a shaded span."""


def event_color(kind: str) -> str:
    """The colour of an event kind: its own for the kinds of :data:`KIND_COLORS`, else one of a
    palette, by the kind's place in :data:`wrenchid.detect.EVENT_KINDS`; a kind the detector
    does not list (a file written by a newer wrenchid) gets one picked by the CRC-32 of its
    name, the same in every report."""
    if kind in KIND_COLORS:
        return KIND_COLORS[kind]
    others = [k for k in EVENT_KINDS if k not in KIND_COLORS]
    if kind in others:
        return _PALETTE[others.index(kind) % len(_PALETTE)]
    return _PALETTE[zlib.crc32(kind.encode("utf-8")) % len(_PALETTE)]


def event_kinds(present: set[str] | None = None) -> list[str]:
    """The kinds of :data:`wrenchid.detect.EVENT_KINDS` (then any other in ``present``), in that
    order; only those in ``present`` when given."""
    kinds = list(EVENT_KINDS) + sorted((present or set()) - set(EVENT_KINDS))
    return kinds if present is None else [k for k in kinds if k in present]


EVENT_COLORS = {k: event_color(k) for k in EVENT_KINDS}
"""Shading colour per event kind of the detector (see :func:`event_color` for any kind)."""

FIG_WIDTH = 9.6
"""Figure width (inches); the page scales it to the column width."""


@contextmanager
def style() -> Iterator[None]:
    """The report's rcParams for the duration of the block."""
    with matplotlib.rc_context(STYLE):  # type: ignore[arg-type]
        yield


ShareX = bool | Literal["none", "all", "row", "col"]


def new_figure(height: float, nrows: int = 1, ncols: int = 1, *, sharex: ShareX = False,
               width: float = FIG_WIDTH, **kw: Any) -> tuple[Figure, Any]:
    """A Figure of the report's width and its axes (a single Axes or an array of them)."""
    fig = Figure(figsize=(width, height), layout="constrained")
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=True, **kw)
    return fig, axes


_PROLOG = re.compile(r"^.*?(?=<svg\b)", re.S)
_METADATA = re.compile(r"<metadata>.*?</metadata>\s*", re.S)
_ID = re.compile(r'\sid="([^"]+)"')
_REF = re.compile(r"#([A-Za-z_][\w.\-]*)")


def to_svg(fig: Figure, label: str, prefix: str) -> str:
    """Serialise ``fig`` to an SVG string fit to inline in an HTML page.

    Args:
        fig: the figure (built inside :func:`style`).
        label: accessible description (``aria-label``).
        prefix: unique per figure in the page; prefixed to every id the SVG keeps.
    """
    buf = io.StringIO()
    with style():
        fig.savefig(buf, format="svg", metadata={"Date": None})
    text = _PROLOG.sub("", buf.getvalue(), count=1)
    text = _METADATA.sub("", text, count=1)
    ids = set(_ID.findall(text))
    referenced = {m for m in _REF.findall(text) if m in ids}

    def fix_id(m: re.Match[str]) -> str:
        name = m.group(1)
        return f' id="{prefix}-{name}"' if name in referenced else ""

    def fix_ref(m: re.Match[str]) -> str:
        name = m.group(1)
        return f"#{prefix}-{name}" if name in referenced else m.group(0)

    text = _ID.sub(fix_id, text)
    text = _REF.sub(fix_ref, text)
    text = text.replace("<svg ", f'<svg role="img" aria-label="{esc(label)}" ', 1)
    return text.strip()


def plot_line(ax: Any, t: ArrayLike, y: ArrayLike, max_points: int | None = 1600,
              **kw: Any) -> None:
    """Plot one channel, decimated to min/max envelopes when ``max_points`` is set."""
    tt = np.asarray(t, dtype=float)
    yy = np.asarray(y, dtype=float)
    if max_points is not None:
        tt, yy = display_line(tt, yy, max_points)
    ax.plot(tt, yy, **kw)


def shade_events(ax: Any, spans: Sequence[tuple[float, float, str]], *,
                 min_width: float = 0.0, alpha: float = 0.22) -> None:
    """Shade ``(t_start, t_end, kind)`` spans; very short events are widened to ``min_width``.

    One collection per kind (not one patch per event), so a long log with hundreds of events
    draws as fast as a short one; the :data:`INSTANT_KINDS` are dashed vertical lines.
    """
    boxes: dict[str, list[list[tuple[float, float]]]] = {}
    marks: dict[str, list[list[tuple[float, float]]]] = {}
    for a, b, kind in spans:
        if kind in INSTANT_KINDS:
            marks.setdefault(kind, []).append([(a, 0.0), (a, 1.0)])
            continue
        if b - a < min_width:
            mid = 0.5 * (a + b)
            a, b = mid - 0.5 * min_width, mid + 0.5 * min_width
        boxes.setdefault(kind, []).append([(a, 0.0), (b, 0.0), (b, 1.0), (a, 1.0)])
    # x in data units, y in axes fraction: the shading spans the axes whatever the y limits
    trans = ax.get_xaxis_transform()
    for kind, polys in boxes.items():
        ax.add_collection(PolyCollection(polys, facecolors=event_color(kind),
                                         alpha=alpha, linewidths=0, transform=trans,
                                         zorder=0.5), autolim=False)
    for kind, lines in marks.items():
        ax.add_collection(LineCollection(lines, colors=event_color(kind), linestyles="--",
                                         linewidths=0.9, transform=trans), autolim=False)


class Context:
    """Per-report state shared by the sections: figure numbering, ids, decimation, progress.

    Attributes:
        max_points: display points per line (None: plot every sample).
        progress: called as ``progress(description, done, total)`` after each figure when set.
        total_figures: expected number of figures (for the progress bar), may be 0.
        interactive: whether figures get their interactive view (False: static SVG only, no
            script in the page).
    """

    def __init__(self, max_points: int | None = 1600,
                 progress: Any = None, total_figures: int = 0,
                 interactive: bool = True) -> None:
        self.max_points = max_points
        self.progress = progress
        self.total_figures = total_figures
        self.interactive = interactive
        self.figures = 0
        self._anchors: set[str] = set()

    def anchor(self, base: str) -> str:
        """An id unique in the page, derived from ``base``."""
        stem = slug(base)
        name, k = stem, 2
        while name in self._anchors:
            name = f"{stem}-{k}"
            k += 1
        self._anchors.add(name)
        return name

    def figure(self, fig: Figure, caption: str, label: str | None = None,
               live: LiveRef | None = None) -> str:
        """The ``<figure>`` markup of ``fig`` with a numbered caption; ``live`` names its
        interactive view (ignored in a static report)."""
        self.figures += 1
        n = self.figures
        svg = to_svg(fig, label or caption, f"f{n}")
        fig.clear()
        if self.progress is not None:
            self.progress(f"figure {n}", n, max(self.total_figures, n))
        return figure_html(svg, f"Figure {n}. {caption}", f"fig-{n}",
                           live if self.interactive else None)
