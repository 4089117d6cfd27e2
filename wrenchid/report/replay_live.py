"""The interactive figures of one replay: force, torque and detection signals over the whole
log with the events, sharing a cursor and a time range, and the 3D view of each contact.

What goes into the page (see :mod:`wrenchid.report.series`): a log of at most
:data:`FULL_MAX` samples whole; a longer one as the minimum and maximum of every channel in
each of :data:`OVERVIEW_BINS` bins, plus every sample near each event. "Near" is within 0.5 s of
the event; when that would put more than :data:`FULL_RATE_BUDGET` samples into the page, the
neighbourhood shrinks in steps (:data:`EVENT_PADS`: a margin around the event's start and end
and, for a long event, only its first and last part), and if even the smallest does not fit,
the strongest events keep theirs. The note under each chart says which was done.

The reference (simulated truth or F/T sensor) is thinned the same way on its own clock.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from wrenchid.report.figures import AXIS_COLORS, INSTANT_KINDS, event_color, event_kinds
from wrenchid.report.interactive import Group, Line, Panel
from wrenchid.report.replay_view import ReplayView
from wrenchid.report.series import display_indices, intervals, thin_intervals

__all__ = [
    "EVENT_PADS",
    "FLAG_WORDS",
    "FULL_MAX",
    "FULL_RATE_BUDGET",
    "OVERVIEW_BINS",
    "event_windows",
    "replay_group",
]

FloatArray = NDArray[np.float64]

FULL_MAX = 20_000
"""Logs of at most this many samples go into the page whole."""

OVERVIEW_BINS = 1200
"""Bins of the whole-log min/max envelope of a longer log."""

FULL_RATE_BUDGET = 80_000
"""Most samples kept at the full rate around events, per replay."""

EVENT_PADS: tuple[tuple[float, float], ...] = ((0.5, math.inf), (0.5, 1.0), (0.25, 0.5),
                                               (0.1, 0.25))
"""``(margin, part)`` in s, tried in turn: every sample from ``margin`` before an event to
``margin`` after it, of only its first and last ``part`` seconds when it is longer."""

MAX_FLAG_RUNS = 5000
"""Runs of a binary signal beyond which nearby runs are merged for display."""

FLAG_WORDS = {
    "cd": "collision flag cd (eq. 40)",
    "cd0": "threshold flag cd0 (eq. 41)",
    "contact": "contact flag (‖f̂_e‖ ≥ f_k for T_k)",
}
"""The binary detector signals in words."""

_XYZ = ("x", "y", "z")
_REF = "#222222"


def _windows(spans: Sequence[tuple[float, float]], pad: float, part: float
             ) -> list[tuple[float, float]]:
    out: list[tuple[float, float]] = []
    for a, b in spans:
        if b - a <= 2 * part:
            out.append((a - pad, b + pad))
        else:
            out += [(a - pad, a + part + pad), (b - part - pad, b + pad)]
    return out


def _count(t: FloatArray, windows: Sequence[tuple[float, float]]) -> int:
    """Samples of the sorted times ``t`` inside the union of ``windows``."""
    merged: list[list[float]] = []
    for a, b in sorted(windows):
        if merged and a <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    if not merged:
        return 0
    lo, hi = np.array(merged).T
    return int(np.sum(np.searchsorted(t, hi, "right") - np.searchsorted(t, lo, "left")))


def event_windows(t: FloatArray, events: pd.DataFrame, budget: int = FULL_RATE_BUDGET
                  ) -> tuple[list[tuple[float, float]], str]:
    """The time windows kept at the full rate, and a sentence saying which they are."""
    if not len(events):
        return [], ""
    spans = [(float(a), float(b)) for a, b in zip(events["t_start"], events["t_end"],
                                                   strict=True)]
    for pad, part in EVENT_PADS:
        wins = _windows(spans, pad, part)
        if _count(t, wins) <= budget:
            if math.isinf(part):
                return wins, f"every sample within {pad:g} s of each event"
            return wins, (f"every sample within {pad:g} s of each event's start and end "
                          f"(its first and last {part:g} s when longer)")
    pad, part = EVENT_PADS[-1]
    order = np.argsort(-events["peak_force"].to_numpy(dtype=float), kind="stable")
    wins = []
    kept = total = 0
    for i in order.tolist():
        more = _windows([spans[i]], pad, part)
        total += _count(t, more)  # overlaps counted twice: never over the budget
        if total > budget:
            break
        wins += more
        kept += 1
    return wins, (f"every sample within {pad:g} s of the {kept} strongest of {len(spans)} "
                  "events")


def _channels(v: ReplayView) -> dict[str, FloatArray]:
    cols = {f"fe_{a}": v.force[:, j] for j, a in enumerate(_XYZ)}
    cols.update({f"me_{a}": v.torque[:, j] for j, a in enumerate(_XYZ)})
    if v.hp is not None:
        cols.update({f"hp_{a}": v.hp[:, j] for j, a in enumerate(_XYZ)})
    return cols


def _tables(g: Group, v: ReplayView) -> None:
    wins, how = event_windows(v.t, v.events)
    cols = _channels(v)
    stack = np.column_stack([*cols.values(), np.linalg.norm(v.force, axis=1)])
    idx = display_indices(v.t, stack, OVERVIEW_BINS, wins, FULL_MAX)
    g.add_table("est", v.t, cols, idx)
    g.add_norm("fe_norm", "est", ["fe_x", "fe_y", "fe_z"])
    if idx.size < v.t.size:
        g.note = (f"Not every sample is in the page: {idx.size:,} of {v.t.size:,}, the "
                  f"smallest and largest of each of {OVERVIEW_BINS} stretches of the log "
                  f"and {how}.")
    if v.truth_t is not None and v.truth_wrench is not None:
        names = [f"{p}_{a}" for p in ("fe", "me") for a in _XYZ]
        ridx = display_indices(v.truth_t, v.truth_wrench, OVERVIEW_BINS,
                               event_windows(v.truth_t, v.events)[0], FULL_MAX)
        g.add_table("ref", v.truth_t, {n: v.truth_wrench[:, j] for j, n in enumerate(names)},
                    ridx)


def _events(g: Group, v: ReplayView, row_prefix: str) -> None:
    kinds = {str(k) for k in v.events["kind"]}
    for k in event_kinds(kinds):
        g.kinds[k] = {"color": event_color(k), "instant": k in INSTANT_KINDS}
    for _, e in v.events.iterrows():
        i = int(e["id"])
        g.events.append({"id": i, "kind": str(e["kind"]), "t0": float(e["t_start"]),
                         "t1": float(e["t_end"]), "peak": float(e["peak_force"])
                         if np.isfinite(e["peak_force"]) else None,
                         "row": f"{row_prefix}-ev{i}"})


def _flags(g: Group, v: ReplayView) -> None:
    for name, flag in v.flags.items():
        runs, _ = thin_intervals(intervals(v.t, flag), MAX_FLAG_RUNS, v.duration)
        g.add_flag(name, FLAG_WORDS.get(name, name), runs, v.dt)


def _wrench_panels(v: ReplayView, which: str) -> list[Panel]:
    sym, unit, pre = ("f", "N", "fe") if which == "force" else ("m", "N·m", "me")
    panels = []
    for j, a in enumerate(_XYZ):
        lines = []
        if "ref" in _tables_present(v):
            lines.append(Line("ref", f"{pre}_{a}", f"{v.truth_label} (through the estimator "
                              "dynamics)", _REF, (5.0, 3.0), 1.0))
        lines.append(Line("est", f"{pre}_{a}", f"estimate {sym}̂_e,{a}", AXIS_COLORS[j]))
        panels.append(Panel(f"{sym}̂_e,{a} ({unit})", tuple(lines)))
    return panels


def _tables_present(v: ReplayView) -> set[str]:
    return {"est"} | ({"ref"} if v.truth_t is not None and v.truth_wrench is not None
                      else set())


def _detection_panels(v: ReplayView) -> list[Panel]:
    panels = []
    if v.hp is not None:
        for j, a in enumerate(_XYZ):
            hl: tuple[tuple[float, str, str], ...] = ()
            if v.f_c is not None:
                c = float(v.f_c[j])
                hl = ((c, "#444444", f"+f_c,{a}"), (-c, "#444444", f"−f_c,{a}"))
            panels.append(Panel(f"H(f̂_e,{a}) (N)", (Line(
                "est", f"hp_{a}", f"high-pass force H(f̂_e,{a}) (40)", AXIS_COLORS[j]),), hl))
    hl = ((float(v.f_k), "#b42318", "f_k"),) if v.f_k is not None else ()
    panels.append(Panel("‖f̂_e‖ (N)",
                        (Line("est", "fe_norm", "force magnitude ‖f̂_e‖ (41)", "#333333"),), hl))
    if v.flags:
        panels.append(Panel("signals", flags=tuple(v.flags)))
    return panels


def replay_group(key: str, v: ReplayView, events_table: str,
                 view3d: dict[str, Any] | None = None) -> Group:
    """The shared data of a replay's interactive figures (charts ``force``, ``torque``,
    ``detection``; ``view3d`` when given); ``events_table`` is the id of the events table,
    whose rows are ``<id>-ev<event id>``."""
    g = Group(key)
    _tables(g, v)
    _events(g, v, events_table)
    _flags(g, v)
    g.add_chart("force", _wrench_panels(v, "force"))
    g.add_chart("torque", _wrench_panels(v, "torque"))
    g.add_chart("detection", _detection_panels(v))
    g.view3d = view3d
    return g
