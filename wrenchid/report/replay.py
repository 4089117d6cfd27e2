"""The replay section: the estimated external wrench over time with the events (Figs. 18, 20),
the collision-detection signals with their thresholds, zooms on each event, the events table,
the contact points on the hull in two orthographic views, the contact planes in the layout of
Table V, and the free-flight bias; with the simulator's ground truth when it is found.

Inputs are what ``wrenchid replay`` writes (``estimate.parquet``, ``events.csv``, ``run.json``,
read through :mod:`wrenchid.outputs`) and, for simulated logs, ``truth.parquet`` next to the
log; on a force-torque stand the reference is the sensor's wrench that replay wrote beside the
estimate. The reference is passed through the first-order dynamics ẋ = K(u − x) with the gains
K_I,f, K_I,m of ``run.json`` before it is drawn, because that is what a perfect estimator
returns (eq. (11)); the raw truth of an impact is a spike tens of times higher that no
estimator can follow. That filter is a comparison transform of the reference, with the
recorded gains and nothing else: the report does not run the estimator, and computes no value
that replay recorded.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.patches import Patch
from numpy.typing import NDArray

from wrenchid.outputs import RunRecord
from wrenchid.report.figures import (
    AXIS_COLORS,
    INSTANT_KINDS,
    Context,
    event_color,
    event_kinds,
    new_figure,
    plot_line,
    shade_events,
    style,
)
from wrenchid.report.html import Block, LiveRef, Num, Section, definition_list, note, table
from wrenchid.report.hull import hull_figure, view3d_payload
from wrenchid.report.inputs import ReplayData, finite
from wrenchid.report.interactive import data_script
from wrenchid.report.replay_live import FLAG_WORDS, replay_group
from wrenchid.report.replay_view import (
    ISOLATED_KINDS,
    ReplayView,
    events_frame,
    isolated_kinds,
    replay_view,
    window,
)

FloatArray = NDArray[np.float64]

_WRENCH = ("fe_x", "fe_y", "fe_z", "me_x", "me_y", "me_z")
_XYZ = ("x", "y", "z")
MAX_ZOOMS = 8

__all__ = [
    "ISOLATED_KINDS",
    "ReplayView",
    "bias_table",
    "events_frame",
    "replay_figure_count",
    "replay_section",
    "replay_view",
    "truth_comparison",
    "truth_errors",
]

def replay_figure_count(d: ReplayData) -> int:
    """How many figures the block of ``d`` draws (for the progress bar)."""
    n = 3
    kinds = set(d.events.kind)
    if kinds - set(INSTANT_KINDS):
        n += 1
    if kinds & set(isolated_kinds(d.run)):
        n += 1
    return n


# ---- figures -------------------------------------------------------------------------------


def _min_width(v: ReplayView) -> float:
    return v.duration / 400.0 if v.duration > 0 else 0.0


def _legend_events(ax: Any, kinds: set[str]) -> None:
    handles = [Patch(color=event_color(k), alpha=0.35, label=k)
               for k in event_kinds(kinds - set(INSTANT_KINDS))]
    if handles:
        ax.legend(handles=handles, loc="upper right", ncols=len(handles))


_INSTANT_LABELS = {"takeoff": "t_t", "landing": "t_l"}


def _wrench_figure(ctx: Context, v: ReplayView, which: str, label: str,
                   live: LiveRef | None) -> str:
    j0 = 0 if which == "force" else 3
    est = v.force if which == "force" else v.torque
    unit = "N" if which == "force" else "N·m"
    sym = "f" if which == "force" else "m"
    spans = v.spans()
    kinds = {s[2] for s in spans}
    with style():
        fig, axes = new_figure(5.4, 3, 1, sharex=True)
        for j, ax in enumerate(axes):
            shade_events(ax, spans, min_width=_min_width(v))
            if v.truth_t is not None and v.truth_wrench is not None:
                plot_line(ax, v.truth_t, v.truth_wrench[:, j0 + j], ctx.max_points,
                          color="#222222", linewidth=0.8, linestyle="--",
                          label=f"{v.truth_label} through the estimator dynamics")
            plot_line(ax, v.t, est[:, j], ctx.max_points, color=AXIS_COLORS[j],
                      label=f"estimate {sym}̂_e,{_XYZ[j]}")
            ax.set_ylabel(f"{sym}̂_e,{_XYZ[j]} ({unit})")
            ax.legend(loc="upper left", fontsize=7)
        for a, _, k in spans:
            if k in INSTANT_KINDS:
                axes[0].annotate(_INSTANT_LABELS.get(k, k), (a, 1.0),
                                 xycoords=("data", "axes fraction"), ha="center",
                                 va="bottom", fontsize=7.5, color=event_color(k))
        _legend_events(axes[-1], kinds)
        axes[-1].set_xlabel("t (s)")
    what = "force" if which == "force" else "torque"
    cap = f"Estimated external {what} (body FRD) over the whole log"
    if kinds - set(INSTANT_KINDS):
        cap += ", events shaded by kind"
    instants = [f"{k} {_INSTANT_LABELS.get(k, '')}".strip() for k in INSTANT_KINDS
                if k in kinds]
    if instants:
        cap += ", " + " and ".join(instants) + " dashed"
    if v.truth_t is not None:
        cap += f"; the {v.truth_label} through the same first-order dynamics dashed black"
    return ctx.figure(fig, cap + f" ({label}).", live=live)


def _detection_figure(ctx: Context, v: ReplayView, label: str, live: LiveRef | None) -> str:
    spans = v.spans()
    rows = (3 if v.hp is not None else 0) + 1 + (1 if v.flags else 0)
    with style():
        fig, axes = new_figure(1.35 * rows + 0.6, rows, 1, sharex=True)
        axes = np.atleast_1d(axes)
        k = 0
        if v.hp is not None:
            for j in range(3):
                ax = axes[k]
                shade_events(ax, spans, min_width=_min_width(v))
                plot_line(ax, v.t, v.hp[:, j], ctx.max_points, color=AXIS_COLORS[j])
                if v.f_c is not None:
                    for s in (1.0, -1.0):
                        ax.axhline(s * v.f_c[j], color="#444444", linestyle="--",
                                   linewidth=0.8)
                ax.set_ylabel(f"high-pass H(f̂_e,{_XYZ[j]}) (N)", fontsize=7.5)
                k += 1
        ax = axes[k]
        shade_events(ax, spans, min_width=_min_width(v))
        plot_line(ax, v.t, np.linalg.norm(v.force, axis=1), ctx.max_points, color="#333333")
        if v.f_k is not None:
            ax.axhline(v.f_k, color="#b42318", linestyle="--", linewidth=0.8)
        ax.set_ylabel("force magnitude ‖f̂_e‖ (N)", fontsize=7.5)
        k += 1
        if v.flags:
            ax = axes[k]
            names = list(v.flags)
            for i, name in enumerate(names):
                plot_line(ax, v.t, v.flags[name].astype(float) * 0.8 + 1.1 * i,
                          ctx.max_points, drawstyle="steps-post", color="#1f4e79")
            ax.set_yticks([1.1 * i + 0.4 for i in range(len(names))],
                          [FLAG_WORDS.get(n, n) for n in names], fontsize=7)
            ax.set_ylim(-0.2, 1.1 * len(names))
            ax.grid(False)
        axes[-1].set_xlabel("t (s)")
    parts = []
    if v.hp is not None:
        thr = " with its thresholds ±f_c dashed" if v.f_c is not None else ""
        parts.append(f"the high-pass force H(f̂_e) of (40){thr}")
    thr = " with the threshold f_k of (41) dashed" if v.f_k is not None else ""
    parts.append(f"the force magnitude ‖f̂_e‖{thr}")
    if v.flags:
        parts.append("and the binary signals: " + ", ".join(FLAG_WORDS.get(n, n)
                                                             for n in v.flags))
    return ctx.figure(fig, "Collision detection: " + ", ".join(parts) + f" ({label}).",
                      live=live)


def _zoom_figure(ctx: Context, v: ReplayView, label: str) -> str | None:
    ev = v.events[~v.events["kind"].astype(str).isin(INSTANT_KINDS)]
    if not len(ev):
        return None
    n_all = len(ev)
    if len(ev) > MAX_ZOOMS:
        ev = ev.nlargest(MAX_ZOOMS, "peak_force").sort_values("t_start")
    n = len(ev)
    ncols = min(n, 4)
    nrows = math.ceil(n / ncols)
    with style():
        fig, axes = new_figure(2.0 * nrows + 0.5, nrows, ncols)
        flat = np.atleast_1d(axes).ravel()
        for ax, (_, e) in zip(flat, ev.iterrows(), strict=False):
            a, b = float(e["t_start"]), float(e["t_end"])
            lo, hi = a - 0.3, max(b + 0.5, a + 1.0)
            ax.axvspan(a, max(b, a + v.dt), color=event_color(str(e["kind"])),
                       alpha=0.22, linewidth=0)
            sel = window(v.t, lo, hi)
            if v.truth_t is not None and v.truth_wrench is not None:
                ts = window(v.truth_t, lo, hi)
                for j in range(3):
                    plot_line(ax, v.truth_t[ts], v.truth_wrench[ts, j], ctx.max_points,
                              color="#222222", linestyle="--", linewidth=0.7)
            for j in range(3):
                plot_line(ax, v.t[sel], v.force[sel, j], ctx.max_points,
                          color=AXIS_COLORS[j], label=f"f̂_e,{_XYZ[j]}")
            ax.set_title(f"#{int(e['id'])} {e['kind']} at {a:.2f} s", fontsize=8)
            ax.set_xlim(lo, hi)
        for ax in flat[n:]:
            ax.set_visible(False)
        flat[0].set_ylabel("f̂_e (N)")
        flat[0].legend(loc="best", fontsize=6.5)
    shown = "every event" if n == n_all else f"the {n} strongest of {n_all} events"
    return ctx.figure(fig, f"Zoom on {shown} other than takeoff/landing: the estimated force "
                           "(x red, y green, z blue)"
                           + (f", {v.truth_label} dashed" if v.truth_t is not None else "")
                           + f" ({label}).")


# ---- tables --------------------------------------------------------------------------------


def truth_comparison(v: ReplayView, truth: pd.DataFrame | None) -> dict[int, dict[str, float]]:
    """Per isolated event: true onset, detection delay, contact-point, normal and plane errors.

    The true onset is the first sample within [t_start − 0.5 s, t_end] where the simulated
    vehicle touches a plane or is pushed (``f_push_*``); the true contact point is the median
    simulated point over the plane-contact samples of that window;
    the plane-position error is the distance ``n_trueᵀ(r_p − p_true)`` of the estimated plane
    point from the true plane, as in Fig. 11; the normal error is the angle between the
    estimated and the true plane normals.
    """
    out: dict[int, dict[str, float]] = {}
    if truth is None or v.truth_t is None or "contact" not in truth.columns:
        return out
    tt = v.truth_t
    touching = truth["contact"].to_numpy().astype(bool)
    pushed = np.zeros(touching.size, dtype=bool)
    if all(f"f_push_{a}" in truth.columns for a in _XYZ):
        pushed = np.linalg.norm(truth[[f"f_push_{a}" for a in _XYZ]].to_numpy(dtype=float),
                                axis=1) > 0
    has_point = all(f"contact_point_{a}" in truth.columns for a in _XYZ)
    has_plane = all(f"plane_n{a}" in truth.columns for a in _XYZ) and all(
        f"plane_p{a}" in truth.columns for a in _XYZ)
    for _, e in v.events.iterrows():
        if str(e["kind"]) not in v.isolated:
            continue
        a, b = float(e["t_start"]), float(e["t_end"])
        w = window(tt, a - 0.5, b)
        onset = np.flatnonzero(touching[w] | pushed[w]) + w.start
        if onset.size == 0:
            continue
        rec: dict[str, float] = {"true_onset": float(tt[onset[0]])}
        win = np.flatnonzero(touching[w]) + w.start
        t_det = finite(e.get("t_detect")) if "t_detect" in e else None
        rec["delay"] = (t_det if t_det is not None else a) - rec["true_onset"]
        if has_point and win.size:
            p = truth[[f"contact_point_{c}" for c in _XYZ]].to_numpy(dtype=float)[win]
            p = p[np.all(np.isfinite(p), axis=1)]
            if p.size:
                tp = np.median(p, axis=0)
                for j, c in enumerate(_XYZ):
                    rec[f"true_point_{c}"] = float(tp[j])
                if all(f"point_{c}" in e for c in _XYZ):
                    ep = np.array([e[f"point_{c}"] for c in _XYZ], dtype=float)
                    if np.all(np.isfinite(ep)):
                        rec["point_error"] = float(np.linalg.norm(ep - tp))
        if has_plane and win.size:
            n_t = truth[[f"plane_n{c}" for c in _XYZ]].to_numpy(dtype=float)[win[0]]
            p_t = truth[[f"plane_p{c}" for c in _XYZ]].to_numpy(dtype=float)[win[0]]
            if all(f"normal_{c}" in e for c in _XYZ) and np.all(np.isfinite(n_t)):
                n_e = np.array([e[f"normal_{c}"] for c in _XYZ], dtype=float)
                if np.all(np.isfinite(n_e)) and np.linalg.norm(n_e) > 0:
                    cosang = float(np.dot(n_e, n_t) / (np.linalg.norm(n_e) * np.linalg.norm(n_t)))
                    rec["normal_error_deg"] = math.degrees(math.acos(max(-1.0, min(1.0, cosang))))
            if all(f"plane_{c}" in e for c in _XYZ) and np.all(np.isfinite(p_t)):
                r_p = np.array([e[f"plane_{c}"] for c in _XYZ], dtype=float)
                if np.all(np.isfinite(r_p)):
                    n_unit = n_t / np.linalg.norm(n_t)
                    rec["plane_distance"] = float(abs(np.dot(n_unit, r_p - p_t)))
        out[int(e["id"])] = rec
    return out


def _events_table(v: ReplayView, cmp: Mapping[int, Mapping[str, float]],
                  table_id: str, group: str) -> str:
    ev = v.events
    heads = ["id", "kind", "t_start (s)", "t_end (s)", "duration (s)", "peak ‖f̂_e‖ (N)"]
    has_det = "t_detect" in ev.columns
    if has_det:
        heads.insert(4, "t_detect (s)")
    has_pt = all(f"point_{a}" in ev.columns for a in _XYZ)
    if has_pt:
        heads += ["r_c,x (m)", "r_c,y (m)", "r_c,z (m)"]
    extra = [c for c in ("flags", "note") if c in ev.columns]
    heads += extra
    if cmp:
        heads += ["true onset (s)", "delay (ms)", "point error (mm)"]
    rows = []
    attrs = []
    for _, e in ev.iterrows():
        a, b = finite(e["t_start"]), finite(e["t_end"])
        attrs.append({"id": f"{table_id}-ev{int(e['id'])}", "data-event": str(int(e["id"])),
                      "data-group": group})
        row: list[Any] = [Num(int(e["id"])), str(e["kind"]), Num(a, 6), Num(b, 6)]
        if has_det:
            row.append(Num(finite(e["t_detect"]), 6))
        row.append(Num(None if a is None or b is None else b - a, 4))
        row.append(Num(finite(e["peak_force"]), 4))
        if has_pt:
            row += [Num(finite(e[f"point_{c}"]), 4) for c in _XYZ]
        for c in extra:
            val = e[c]
            row.append("" if val is None or (isinstance(val, float) and math.isnan(val))
                       else str(val))
        if cmp:
            rec = cmp.get(int(e["id"]), {})
            delay = rec.get("delay")
            perr = rec.get("point_error")
            row += [Num(rec.get("true_onset"), 6),
                    Num(None if delay is None else 1e3 * delay, 3),
                    Num(None if perr is None else 1e3 * perr, 3)]
        rows.append(row)
    if not rows:
        return "<p>No events were detected.</p>"
    return table(heads, rows, caption="Events (events.csv); r_c: contact point in the body "
                 "frame FRD", table_id=table_id, row_attrs=attrs, cls="events")


def table_v_rows(v: ReplayView, name: str,
                 cmp: Mapping[int, Mapping[str, float]]) -> list[list[Any]]:
    """Rows of the Table V layout (reaction/run, x, y, z, n_x, n_y, n_z) for isolated events."""
    ev = v.events
    cols = [f"plane_{a}" for a in _XYZ] + [f"normal_{a}" for a in _XYZ]
    if not all(c in ev.columns for c in cols):
        return []
    rows = []
    for _, e in ev.iterrows():
        if str(e["kind"]) not in v.isolated:
            continue
        row: list[Any] = [f"{name} #{int(e['id'])} {e['kind']}"]
        row += [Num(finite(e[c]), 4) for c in cols]
        if cmp:
            rec = cmp.get(int(e["id"]), {})
            dist = rec.get("plane_distance")
            row += [Num(None if dist is None else 1e3 * dist, 3),
                    Num(rec.get("normal_error_deg"), 3)]
        rows.append(row)
    return rows


def _table_v(ctx: Context, rows: list[list[Any]], with_truth: bool, anchor: str) -> str:
    heads = ["event", "x (m)", "y (m)", "z (m)", "n_x", "n_y", "n_z"]
    if with_truth:
        heads += ["plane error d (mm)", "normal error (°)"]
    return table(heads, rows, caption="Estimated obstacle location and surface normal in the "
                 "layout of Table V (world NED; the normal points out of the surface toward "
                 "the vehicle)" + ("; errors against the simulated plane as in Fig. 11"
                                   if with_truth else ""),
                 table_id=ctx.anchor(anchor), row_headers=True)


def bias_table(run: RunRecord | None) -> tuple[list[list[Any]], str]:
    """Rows (component, mean, std, p95 |·|) of the free-flight bias that replay recorded, and
    where they came from."""
    if run is None:
        return [], "not recorded (the directory has no run.json)"
    b = run.free_flight_bias
    units = ["N"] * 3 + ["N·m"] * 3
    rows: list[list[Any]] = [
        [c, u, Num(finite(b.mean[j])), Num(finite(b.std[j])), Num(finite(b.p95[j]))]
        for j, (c, u) in enumerate(zip(_WRENCH, units, strict=True))]
    src = (f"recorded by replay in run.json ({fmt_s(finite(b.duration_s))} of free flight, "
           f"{b.n_samples} samples)")
    return rows, src


def truth_errors(v: ReplayView) -> list[list[Any]]:
    """Rows (component, unit, RMS of estimate − reference, largest |reference|, samples) against
    the truth or F/T wrench passed through the estimator dynamics, on the estimate's grid.

    The reference is interpolated linearly onto the estimate's sample times; samples outside
    the reference's time span are left out.
    """
    if v.truth_t is None or v.truth_wrench is None or v.truth_t.size < 2:
        return []
    inside = (v.t >= v.truth_t[0]) & (v.t <= v.truth_t[-1])
    est = np.hstack([v.force, v.torque])[inside]
    rows: list[list[Any]] = []
    for j, c in enumerate(_WRENCH):
        ref = np.interp(v.t[inside], v.truth_t, v.truth_wrench[:, j])
        ok = np.isfinite(ref) & np.isfinite(est[:, j])
        if not ok.any():
            continue
        err = est[ok, j] - ref[ok]
        rows.append([c, "N" if j < 3 else "N·m", Num(float(np.sqrt(np.mean(err**2))), 4),
                     Num(float(np.max(np.abs(ref[ok]))), 4), Num(int(ok.sum()))])
    return rows


def fmt_s(seconds: float | None) -> str:
    """A duration in s or min."""
    if seconds is None:
        return "?"
    return f"{seconds / 60:.1f} min" if seconds >= 120 else f"{seconds:.1f} s"


# ---- block ---------------------------------------------------------------------------------


def _log_name(run: RunRecord | None) -> str:
    logs = run.inputs.log.candidates() if run is not None else []
    return ", ".join(logs) if logs else "–"


def _facts(d: ReplayData, v: ReplayView) -> list[tuple[str, Any]]:
    run = d.run
    counts = v.events["kind"].astype(str).value_counts().to_dict() if len(v.events) else {}
    norm = np.linalg.norm(v.force, axis=1)
    method = run.options.estimator if run is not None else None
    tm = run.options.torque_model if run is not None else None
    return [
        ("log", _log_name(run)),
        ("duration (s)", Num(v.duration, 6)),
        ("samples", Num(int(v.t.size))),
        ("rate (Hz)", Num(1.0 / v.dt if v.dt > 0 else None, 5)),
        ("estimator", str(method) if isinstance(method, str) else "–"),
        ("torque model", str(tm) if isinstance(tm, str) else "–"),
        ("K_I,f (1/s)", ", ".join(f"{x:g}" for x in v.k_force) if v.k_force is not None
         else "–"),
        ("K_I,m (1/s)", ", ".join(f"{x:g}" for x in v.k_torque) if v.k_torque is not None
         else "–"),
        ("collision thresholds f_c (N)", ", ".join(f"{x:.4g}" for x in v.f_c)
         if v.f_c is not None else "–"),
        ("force threshold f_k (N)", Num(v.f_k, 4)),
        ("events", ", ".join(f"{n} {k}" for k, n in sorted(counts.items())) or "none"),
        ("peak ‖f̂_e‖ (N)", Num(float(np.nanmax(norm)) if norm.size else None, 4)),
        ("ground truth", str(d.truth_path) if d.truth_path is not None else
         "F/T sensor of the log" if v.truth_t is not None else "none found"),
    ]


def _block(ctx: Context, d: ReplayData, v: ReplayView,
           cmp: Mapping[int, Mapping[str, float]]) -> Block:
    b = Block(f"Replay: {d.label}", ctx.anchor(f"replay-{d.label}"))
    run = d.run
    b.body.append(definition_list(_facts(d, v)))
    for w in d.warnings:
        b.body.append(note(w, "warn"))
    events_id = ctx.anchor(f"events-{d.label}")
    truth_pts = {i: np.array([r.get(f"true_point_{c}", np.nan) for c in _XYZ])
                 for i, r in cmp.items() if "true_point_x" in r}
    group = None
    if ctx.interactive:
        group = replay_group(b.anchor, v, events_id, view3d_payload(v, run, truth_pts))
        b.body.append(data_script(group))

    def live(chart: str) -> LiveRef | None:
        return LiveRef(b.anchor, chart) if group is not None else None

    b.body.append(_wrench_figure(ctx, v, "force", d.label, live("force")))
    b.body.append(_wrench_figure(ctx, v, "torque", d.label, live("torque")))
    terr = truth_errors(v)
    if terr:
        b.body.append(table(["component", "unit", "RMS error", "largest |reference|",
                             "samples"], terr,
                            caption=f"Estimate against the {v.truth_label} passed through the "
                                    "same first-order estimator dynamics (eq. (11))",
                            table_id=ctx.anchor(f"truth-errors-{d.label}"), row_headers=True))
    b.body.append(_detection_figure(ctx, v, d.label, live("detection")))
    zoom = _zoom_figure(ctx, v, d.label)
    if zoom:
        b.body.append(zoom)
    b.body.append(_events_table(v, cmp, events_id, b.anchor))
    hull = hull_figure(ctx, v, run, d.label, truth_pts,
                       live("view3d") if group is not None and group.view3d else None)
    if hull:
        b.body.append(hull)
    rows = table_v_rows(v, d.label, cmp)
    if rows:
        b.body.append(_table_v(ctx, rows, bool(cmp), f"table-v-{d.label}"))
    b.body.extend(_bias_and_delays(ctx, run, d.label, cmp))
    return b


def _bias_and_delays(ctx: Context, run: RunRecord | None, label: str,
                     cmp: Mapping[int, Mapping[str, float]]) -> list[str]:
    out = ["<h4>Free-flight bias</h4>"]
    brows, src = bias_table(run)
    if brows:
        out.append(table(["component", "unit", "mean", "std", "95th percentile of |·|"],
                         brows, caption=f"Free-flight bias of the estimate: {src}",
                         table_id=ctx.anchor(f"bias-{label}"), row_headers=True))
    else:
        out.append(note(f"Free-flight bias: {src}.", "warn"))
    if cmp:
        delays = [r["delay"] for r in cmp.values() if "delay" in r]
        if delays:
            out.append(note(f"Against the simulated truth: {len(cmp)} isolated event(s) "
                            f"matched, detection delay {1e3 * min(delays):.1f} to "
                            f"{1e3 * max(delays):.1f} ms.", "info"))
    return out


def replay_section(ctx: Context, items: Sequence[ReplayData]) -> Section:
    """The replay section, one block per ``wrenchid replay`` output."""
    sec = Section("Replay: external wrench, collisions and contacts", ctx.anchor("replay"))
    sec.intro.append('<p class="lead">The external wrench estimated from the log (hybrid '
                     "estimator (15) unless run.json says otherwise), the collision detector "
                     "(40)-(41) and the collision isolation (42): where the vehicle was "
                     "touched and which way the touched surface faces.</p>")
    all_rows: list[list[Any]] = []
    any_truth = False
    for d in items:
        v = replay_view(d)
        cmp = truth_comparison(v, d.truth)
        any_truth |= bool(cmp)
        sec.blocks.append(_block(ctx, d, v, cmp))
        all_rows.extend(table_v_rows(v, d.label, cmp))
    if len(items) > 1 and all_rows:
        blk = Block("Contact planes across runs (Table V)", ctx.anchor("table-v-all"))
        if any_truth:
            width = max(len(r) for r in all_rows)
            all_rows = [r + [Num(None)] * (width - len(r)) for r in all_rows]
        blk.body.append(_table_v(ctx, all_rows, any_truth, "table-v-runs"))
        sec.blocks.append(blk)
    return sec

