"""The overview at the top of the report, and the same facts as plain text lines (for the
terminal summary of ``wrenchid report`` and ``wrenchid demo``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from wrenchid.report.figures import Context
from wrenchid.report.html import Num, Raw, Section, esc, table
from wrenchid.report.inputs import (
    FleetData,
    IdentifyData,
    IssData,
    ReplayData,
    ReportInputs,
    finite,
)

__all__ = ["fleet_summary", "identify_summary", "iss_summary", "overview_section",
           "replay_summary", "summary_lines"]


def identify_summary(d: IdentifyData) -> str:
    """One line per mode: parameter count, the lowest R² of the fits that gave parameters on
    the fitted and on the held-out samples (and where the held-out one is)."""
    parts = []
    for m in d.manifest.get("modes", []):
        params = m.get("parameters") or []
        primary = {str(p.get("fit")) for p in params}
        fit_r2: list[float] = []
        held: list[tuple[float, str]] = []
        for name, f in (m.get("fits") or {}).items():
            if name not in primary:
                continue
            for v in ((f.get("fit") or {}).get("r2") or {}).values():
                if finite(v) is not None:
                    fit_r2.append(float(v))
            for ch, v in ((f.get("holdout") or {}).get("r2") or {}).items():
                if finite(v) is not None:
                    held.append((float(v), f"{name} {ch}"))
        text = f"{m.get('mode')}: {len(params)} parameters"
        if fit_r2:
            text += f", lowest R² {min(fit_r2):.4f}"
        if held:
            worst = min(held)
            text += f", held out {worst[0]:.4f} ({worst[1]})"
        parts.append(text)
    return "; ".join(parts) or "no modes"


def replay_summary(d: ReplayData) -> str:
    """One line: duration, events by kind, peak force."""
    t = d.estimate.t
    dur = float(t[-1] - t[0]) if t.size else 0.0
    kinds: dict[str, int] = {}
    for k in d.events.kind:
        kinds[k] = kinds.get(k, 0) + 1
    f = d.estimate.force
    peak = float(np.nanmax(np.linalg.norm(f, axis=1))) if len(f) else float("nan")
    ev = ", ".join(f"{n} {k}" for k, n in sorted(kinds.items())) or "no events"
    return f"{dur:.1f} s, {ev}, peak ‖f̂_e‖ {peak:.3g} N"


def iss_summary(d: IssData) -> str:
    """One line: verdict, hand-picked and optimal λmin(Q) and γ, L2 gain."""
    r = d.result
    parts = ["locally ISS" if r.feasible else "not provably ISS"]
    lam = finite(r.lmi.point.lambda_min_q)
    if lam is not None:
        parts.append(f"max λmin(Q) {lam:.4g}")
    g = finite(r.gamma_optimum.gamma)
    if g is not None:
        parts.append(f"min γ {g:.4g}")
    l2 = finite(r.linear.l2_gain.gain)
    if l2 is not None:
        parts.append(f"L2 gain {l2:.4g}")
    return ", ".join(parts)


def fleet_summary(d: FleetData) -> str:
    """One line: logs, vehicles, collisions, failures of a batch directory."""
    f = d.fleet
    n_fail = len(d.failures)
    collisions = int(np.nansum(f["collisions"].to_numpy(dtype=float))) if len(f) else 0
    return (f"{len(f)} logs, {f['vehicle'].nunique() if len(f) else 0} vehicles, "
            f"{collisions} collisions, {n_fail} failed")


def summary_lines(inputs: ReportInputs) -> list[str]:
    """The report's overview as text lines, one per result directory."""
    out = []
    for d in inputs.identify:
        out.append(f"identify  {d.label}: {identify_summary(d)}")
    for r in inputs.replay:
        out.append(f"replay    {r.label}: {replay_summary(r)}")
    for s in inputs.iss:
        out.append(f"iss       {s.label}: {iss_summary(s)}")
    for f in inputs.fleet:
        out.append(f"fleet     {f.label}: {fleet_summary(f)}")
    return out


def overview_section(ctx: Context, inputs: ReportInputs) -> Section:
    """A table of every result directory with its one-line summary and a link to it."""
    sec = Section("Overview", ctx.anchor("overview"))
    rows: list[list[Any]] = []
    for d in inputs.identify:
        rows.append(["identification", d.label, identify_summary(d)])
    for r in inputs.replay:
        rows.append(["replay", r.label, replay_summary(r)])
    for s in inputs.iss:
        rows.append(["ISS", s.label, iss_summary(s)])
    for f in inputs.fleet:
        rows.append(["fleet", f.label, fleet_summary(f)])
    sec.intro.append(table(["result", "directory", "summary"],
                           [[k, Raw(f"<code>{esc(lab)}</code>"), text] for k, lab, text in rows],
                           caption="What this report contains", table_id=ctx.anchor("contents")))
    n_events = sum(len(r.events) for r in inputs.replay)
    if inputs.replay:
        sec.intro.append(table(["replays", "events in all", "longest log (s)"], [[
            Num(len(inputs.replay)), Num(n_events),
            Num(max(float(r.estimate.t[-1] - r.estimate.t[0]) for r in inputs.replay),
                6)]], table_id=ctx.anchor("replay-totals")))
    return sec
