"""The data of the interactive figures: what the page's script (``static/report.js``) draws.

Every interactive figure keeps its static SVG (shown when printing and without JavaScript) and
gains an empty ``<div class="iplot">`` that the script fills. The figures of one block (the
force, torque and detection figures of one replay, say) share a :class:`Group`: one JSON
document in the page holding

* ``tables``: sample times and channels, each written by :func:`wrenchid.report.series.encode`
  at the samples :func:`wrenchid.report.series.display_indices` picks;
* ``derived``: channels the script computes from others (the force magnitude);
* ``flags``: binary signals as lists of ``[t_first, t_last]`` runs;
* ``events``: id, kind, time span and the id of the event's row in the events table;
* ``kinds``: the colour of each event kind, and whether it is an instant (a line, not a span);
* ``charts``: per figure, its panels (y label, lines, threshold lines, flag rows) and preset
  time ranges;
* ``view3d``: the hull, rotors and contact points of the 3D view, when the block has one.

Figures of one group share their cursor and their time range (zooming one zooms all).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from wrenchid.fileio import dumps
from wrenchid.report.html import LiveRef, esc
from wrenchid.report.series import encode, time_step

__all__ = ["FORMAT", "Group", "Line", "LiveRef", "Panel", "data_script"]

FORMAT = 1
"""Version of the JSON layout the script reads."""


@dataclass(frozen=True)
class Line:
    """One plotted channel of a panel.

    Attributes:
        table: the table holding it.
        series: its name there (or in ``derived``).
        label: legend text.
        color: CSS colour.
        dash: dash pattern in pixels (empty: solid).
        width: line width in pixels.
    """

    table: str
    series: str
    label: str
    color: str
    dash: tuple[float, ...] = ()
    width: float = 1.2

    def to_dict(self) -> dict[str, Any]:
        """The JSON object."""
        return {"table": self.table, "series": self.series, "label": self.label,
                "color": self.color, "dash": list(self.dash), "width": self.width}


@dataclass(frozen=True)
class Panel:
    """One plot area of a chart, stacked with the others over the shared time axis.

    Attributes:
        ylabel: y-axis label.
        lines: the channels drawn.
        hlines: ``(y, colour, label)`` dashed horizontal lines (thresholds); the y range always
            includes them.
        flags: names of binary signals drawn as rows of bars (a flag panel has no lines).
    """

    ylabel: str
    lines: tuple[Line, ...] = ()
    hlines: tuple[tuple[float, str, str], ...] = ()
    flags: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """The JSON object."""
        return {"ylabel": self.ylabel, "lines": [ln.to_dict() for ln in self.lines],
                "hlines": [{"y": y, "color": c, "label": lab} for y, c, lab in self.hlines],
                "flags": list(self.flags)}


@dataclass
class Group:
    """The shared data of the interactive figures of one block.

    Attributes:
        key: unique in the page (the block's anchor).
        note: a line shown under each chart (how the data were thinned).
    """

    key: str
    note: str = ""
    tables: dict[str, dict[str, Any]] = field(default_factory=dict)
    derived: dict[str, dict[str, Any]] = field(default_factory=dict)
    flags: dict[str, dict[str, Any]] = field(default_factory=dict)
    events: list[dict[str, Any]] = field(default_factory=list)
    kinds: dict[str, dict[str, Any]] = field(default_factory=dict)
    charts: dict[str, dict[str, Any]] = field(default_factory=dict)
    view3d: dict[str, Any] | None = None

    def add_table(self, name: str, t: ArrayLike, columns: Mapping[str, ArrayLike],
                  indices: ArrayLike | None = None) -> None:
        """A table of channels sampled at ``t``, written at the samples ``indices`` (all when
        None)."""
        tt = np.asarray(t, dtype=float)
        idx = np.arange(tt.size) if indices is None else np.asarray(indices, dtype=np.int64)
        self.tables[name] = {
            "t": encode(tt[idx], time_step(tt)),
            "series": {k: encode(np.asarray(v, dtype=float)[idx]) for k, v in columns.items()},
        }

    def add_norm(self, name: str, table: str, parts: Sequence[str]) -> None:
        """A channel the script computes as the Euclidean norm of ``parts`` of ``table``."""
        self.derived[name] = {"table": table, "norm": list(parts)}

    def add_flag(self, name: str, label: str, runs: Sequence[tuple[float, float]],
                 dt: float) -> None:
        """A binary signal as runs ``(t_first, t_last)`` of true samples; a run is drawn
        ``dt`` (the sample interval) wider, to the next sample."""
        self.flags[name] = {"label": label, "dt": dt,
                            "runs": [[float(a), float(b)] for a, b in runs]}

    def add_chart(self, name: str, panels: Sequence[Panel], markers: bool = True,
                  presets: Sequence[tuple[str, float, float]] = ()) -> LiveRef:
        """A figure of stacked panels; ``markers``: event markers above its first panel;
        ``presets``: ``(label, t0, t1)`` time ranges offered as buttons."""
        self.charts[name] = {"panels": [p.to_dict() for p in panels], "markers": markers,
                             "presets": [{"label": lab, "range": [float(a), float(b)]}
                                         for lab, a, b in presets]}
        return LiveRef(self.key, name)

    def payload(self) -> dict[str, Any]:
        """The JSON document of the group."""
        out: dict[str, Any] = {"format": FORMAT, "key": self.key, "note": self.note,
                               "tables": self.tables, "derived": self.derived,
                               "flags": self.flags, "events": self.events,
                               "kinds": self.kinds, "charts": self.charts}
        if self.view3d is not None:
            out["view3d"] = self.view3d
        return out


def data_script(group: Group) -> str:
    """The ``<script type="application/json">`` element holding ``group`` (every ``<`` escaped,
    so no text inside can close the element)."""
    text = dumps(group.payload(), indent=None).replace("<", "\\u003c")
    return (f'<script type="application/json" class="wr-data" '
            f'id="wr-data-{esc(group.key)}">{text}</script>')
