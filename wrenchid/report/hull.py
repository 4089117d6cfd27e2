"""Where the events touched the vehicle: the contact points on the hull in two orthographic
views (static figure), and the data of the interactive 3D view of each event (hull, rotors,
contact point, force arrow, contact plane), all in the body frame FRD.

The contact plane of an event is the plane through its contact point r_c whose normal is the
direction of the contact force, f/‖f‖ in body axes, as isolation records it in ``run.json``
(``normal_body``: out of the touched surface, toward the vehicle); the force arrow ends at r_c
along that direction. For an event run.json gives no such direction for, the direction of the
largest recorded (high-pass) force of the event is used, as in the static figure, and the view
says so.

Labels of the static views are placed so they do not overlap: points closer than a label's
height share one label (``#5, #6``), and each label takes the first of eight places around its
point that is free (:func:`place_labels`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.patches import Circle
from numpy.typing import NDArray
from scipy.spatial import ConvexHull, QhullError

from wrenchid.outputs import RunRecord
from wrenchid.report.figures import Context, event_color, new_figure, style
from wrenchid.report.html import LiveRef
from wrenchid.report.inputs import finite
from wrenchid.report.replay_view import ReplayView, window

__all__ = ["Label", "event_points", "hull_faces", "hull_figure", "place_labels",
           "view3d_payload"]

FloatArray = NDArray[np.float64]

MAX_LABELLED = 20
"""More label groups than this in a view are not labelled (the events table lists them)."""

_XYZ = ("x", "y", "z")
_FONT_PT = 7.5
_CHAR_PT = 0.62 * _FONT_PT
_LINE_PT = 1.25 * _FONT_PT
_AXES_PT = 3.0 * 72.0
"""The smaller side of one view's axes (points), for converting sizes to data units."""


def _outline(points2: FloatArray) -> FloatArray:
    try:
        h = ConvexHull(points2)
    except (QhullError, ValueError):
        return points2
    idx = [*h.vertices.tolist(), int(h.vertices[0])]
    out: FloatArray = points2[idx]
    return out


def event_points(v: ReplayView, kinds: Sequence[str] | None = None) -> pd.DataFrame:
    """The events of ``kinds`` (default: those replay isolated, ``v.isolated``) with a finite
    contact point."""
    kinds = v.isolated if kinds is None else kinds
    ev = v.events
    cols = [f"point_{a}" for a in _XYZ]
    if not all(c in ev.columns for c in cols):
        return ev.iloc[0:0]
    pts = ev[ev["kind"].astype(str).isin(kinds)]
    ok = np.all(np.isfinite(pts[cols].to_numpy(dtype=float)), axis=1)
    return pts[ok]


def _peak_direction(v: ReplayView, t_start: float, t_end: float) -> FloatArray | None:
    sel = window(v.t, t_start, t_end)
    if sel.stop <= sel.start:
        return None
    f = (v.hp if v.hp is not None else v.force)[sel]
    k = int(np.argmax(np.linalg.norm(f, axis=1)))
    n = float(np.linalg.norm(f[k]))
    return f[k] / n if n > 0 else None


Label = tuple[str, float, float, float, float]
"""``(text, x, y, dx, dy)``: a label at data point (x, y), offset by (dx, dy) points."""


def _overlap(a: tuple[float, float, float, float], b: tuple[float, float, float, float]
             ) -> float:
    w = min(a[2], b[2]) - max(a[0], b[0])
    h = min(a[3], b[3]) - max(a[1], b[1])
    return w * h if w > 0 and h > 0 else 0.0


def place_labels(xy: FloatArray, ids: Sequence[int], scale: float,
                 limit: int = MAX_LABELLED) -> list[Label]:
    """Non-overlapping ``#id`` labels for points of one view.

    Args:
        xy: (n, 2) points (data units).
        ids: the event id of each point.
        scale: points (1/72 in) per data unit.
        limit: most labels; beyond it none are placed.

    Returns:
        One label per group of points closer than a label's height to each other (the group's
        ids in order), each at the first of eight offsets whose box overlaps neither a placed
        box nor a point's marker; the least overlapping one when none is free.
    """
    p = np.asarray(xy, dtype=float).reshape(-1, 2) * scale  # in points
    groups: list[list[int]] = []
    for i in np.argsort(np.asarray(ids), kind="stable").tolist():
        for g in groups:
            if np.hypot(*(p[g[0]] - p[i])) < _LINE_PT:
                g.append(i)
                break
        else:
            groups.append([i])
    if len(groups) > limit:
        return []
    boxes = [(x - 3.5, y - 3.5, x + 3.5, y + 3.5) for x, y in p]  # the markers
    out: list[Label] = []
    for g in groups:
        text = ", ".join(f"#{ids[i]}" for i in g)
        w, h = _CHAR_PT * len(text), _LINE_PT
        x, y = p[g[0]]
        offsets: tuple[tuple[float, float], ...] = (
            (4, 3), (4, -3 - h), (-4 - w, 3), (-4 - w, -3 - h), (-w / 2, 6), (-w / 2, -6 - h),
            (6, -h / 2), (-6 - w, -h / 2))
        best: tuple[float, float] = offsets[0]
        best_cost = np.inf
        for dx, dy in offsets:
            box = (x + dx, y + dy, x + dx + w, y + dy + h)
            cost = sum(_overlap(box, b) for b in boxes)
            if cost < best_cost:
                best, best_cost = (dx, dy), cost
            if cost == 0:
                break
        dx, dy = best
        boxes.append((x + dx, y + dy, x + dx + w, y + dy + h))
        out.append((text, float(x / scale), float(y / scale), float(dx), float(dy)))
    return out


def _view_axes(ax: Any, view: tuple[str, int, int, str, str, float], verts: FloatArray | None,
               rotors: Sequence[tuple[FloatArray, float | None]], span: float) -> None:
    title, ih, iv, xl, yl, sv = view
    if verts is not None:
        poly = _outline(np.column_stack([verts[:, ih], sv * verts[:, iv]]))
        ax.fill(poly[:, 0], poly[:, 1], color="#d0d7de", alpha=0.5, linewidth=0)
        ax.plot(poly[:, 0], poly[:, 1], color="#57606a", linewidth=1.0)
    for pos, dia in rotors:
        if iv == 0 and dia:
            ax.add_patch(Circle((pos[ih], sv * pos[iv]), dia / 2, fill=False,
                                color="#8c959f", linewidth=0.6, linestyle=":"))
        ax.plot(pos[ih], sv * pos[iv], "+", color="#8c959f", markersize=4)
    ax.set_aspect("equal", adjustable="box")
    lim = 1.25 * span
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_xlabel(xl)
    ax.set_ylabel(yl)
    ax.set_title(title)


def _span(verts: FloatArray | None, rotors: Sequence[tuple[FloatArray, float | None]]) -> float:
    span = 0.1
    if verts is not None:
        span = max(span, float(np.abs(verts).max()))
    for pos, dia in rotors:
        span = max(span, float(np.abs(pos).max()) + (dia or 0) / 2)
    return span


def hull_figure(ctx: Context, v: ReplayView, run: RunRecord | None, label: str,
                truth_points: Mapping[int, FloatArray], live: LiveRef | None = None
                ) -> str | None:
    """The contact points on the hull, top and side view (None without isolated events)."""
    pts = event_points(v)
    if not len(pts):
        return None
    veh = run.vehicle if run is not None else None
    verts = veh.hull if veh is not None else None
    rotors = [(r.position, finite(r.diameter)) for r in veh.rotors] if veh is not None else []
    directions = _directions(v, run, pts)
    views = (("top view (from above)", 1, 0, "y, right (m)", "x, forward (m)", 1.0),
             ("side view (from the right)", 0, 2, "x, forward (m)", "up = −z (m)", -1.0))
    span = _span(verts, rotors)
    xyz = pts[["point_x", "point_y", "point_z"]].to_numpy(dtype=float)
    ids = [int(i) for i in pts["id"]]
    kinds = pts["kind"].astype(str).to_numpy()
    scale = _AXES_PT / (2.5 * span)
    with style():
        fig, axes = new_figure(4.0, 1, 2)
        for ax, view in zip(axes, views, strict=True):
            _view_axes(ax, view, verts, rotors, span)
            _, ih, iv, _, _, sv = view
            for kind in dict.fromkeys(kinds):
                sel = kinds == kind
                ax.scatter(xyz[sel, ih], sv * xyz[sel, iv], s=28, color=event_color(kind),
                           edgecolors="black", linewidths=0.5, zorder=3, label=kind)
            many = len(pts) > MAX_LABELLED
            for k, i in enumerate(ids):
                d = directions[i][0]
                if d is not None and not many:
                    ln = 0.35 * span
                    p = xyz[k]
                    # labels and arrows stay out of the layout computation, which they would
                    # slow down
                    ax.annotate("", xy=(p[ih], sv * p[iv]),
                                xytext=(p[ih] - ln * d[ih], sv * (p[iv] - ln * d[iv])),
                                arrowprops={"arrowstyle": "->", "color": event_color(kinds[k]),
                                            "lw": 1.0}).set_in_layout(False)
                tp = truth_points.get(i)
                if tp is not None and np.all(np.isfinite(tp)):
                    ax.plot(tp[ih], sv * tp[iv], "x", color="black", markersize=6)
            two = np.column_stack([xyz[:, ih], sv * xyz[:, iv]])
            for text, x, y, dx, dy in place_labels(two, ids, scale):
                ax.annotate(text, (x, y), textcoords="offset points", xytext=(dx, dy),
                            fontsize=_FONT_PT, va="bottom", ha="left").set_in_layout(False)
    cap = ("Contact points on the vehicle's convex hull (body frame), two orthographic views; "
           "arrows: direction of the contact force")
    if truth_points:
        cap += "; crosses: true contact points"
    if verts is None:
        cap += "; run.json gives no hull, so only the points are drawn"
    if len(pts) > MAX_LABELLED:
        cap += f"; {len(pts)} events, too many to label or draw arrows for"
    return ctx.figure(fig, cap + f" ({label}).", live=live)


def _directions(v: ReplayView, run: RunRecord | None, pts: pd.DataFrame
                ) -> dict[int, tuple[FloatArray | None, str]]:
    """Per event id: the unit contact-force direction (body) and where it came from."""
    recorded: dict[int, FloatArray] = {}
    if run is not None:
        for rec in run.events:
            nb = rec.isolation.normal_body if rec.isolation is not None else None
            if nb is not None and np.all(np.isfinite(nb)) and np.linalg.norm(nb) > 0:
                recorded[rec.id] = np.asarray(nb, dtype=float) / float(np.linalg.norm(nb))
    out: dict[int, tuple[FloatArray | None, str]] = {}
    for _, e in pts.iterrows():
        i = int(e["id"])
        if i in recorded:
            out[i] = (recorded[i], "isolation")
        else:
            out[i] = (_peak_direction(v, float(e["t_start"]), float(e["t_end"])), "peak")
    return out


def hull_faces(verts: FloatArray) -> list[dict[str, Any]]:
    """The faces of the convex hull of ``verts``: coplanar triangles merged into one polygon,
    its corners in order around it, with its outward unit normal.

    Returns:
        ``[{"v": [[x, y, z], ...], "n": [nx, ny, nz]}, ...]``; empty for a flat or degenerate
        set.
    """
    try:
        h = ConvexHull(np.asarray(verts, dtype=float))
    except (QhullError, ValueError):
        return []
    faces: dict[tuple[float, ...], set[int]] = {}
    for simplex, eq in zip(h.simplices, h.equations, strict=True):
        key = tuple(np.round(eq, 9).tolist())
        faces.setdefault(key, set()).update(int(i) for i in simplex)
    out = []
    for key, idx in faces.items():
        n = np.array(key[:3])
        pts = h.points[sorted(idx)]
        c = pts.mean(axis=0)
        u = pts[0] - c
        u /= np.linalg.norm(u)
        w = np.cross(n, u)
        ang = np.arctan2((pts - c) @ w, (pts - c) @ u)
        out.append({"v": pts[np.argsort(ang)].tolist(), "n": n.tolist()})
    return out


def view3d_payload(v: ReplayView, run: RunRecord | None,
                   truth_points: Mapping[int, FloatArray]) -> dict[str, Any] | None:
    """The data of the 3D view (None without isolated events)."""
    pts = event_points(v)
    if not len(pts):
        return None
    veh = run.vehicle if run is not None else None
    verts = veh.hull if veh is not None else None
    rotors = [(r.position, finite(r.diameter)) for r in veh.rotors] if veh is not None else []
    directions = _directions(v, run, pts)
    events = []
    for _, e in pts.iterrows():
        i = int(e["id"])
        d, src = directions[i]
        tp = truth_points.get(i)
        events.append({
            "id": i, "kind": str(e["kind"]), "color": event_color(str(e["kind"])),
            "t0": float(e["t_start"]),
            "point": [float(e[f"point_{a}"]) for a in _XYZ],
            "direction": None if d is None else d.tolist(), "source": src,
            "peak": finite(e.get("peak_force")),
            "truth": tp.tolist() if tp is not None and np.all(np.isfinite(tp)) else None,
        })
    return {"faces": hull_faces(verts) if verts is not None else [],
            "rotors": [{"p": np.asarray(p, dtype=float).tolist(), "r": (dia or 0) / 2}
                       for p, dia in rotors],
            "span": _span(verts, rotors), "events": events}
