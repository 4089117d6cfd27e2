"""The fleet section: what ``wrenchid batch`` found across many logs.

Input: ``fleet.parquet`` (and ``failures.csv`` beside it) in a report argument or up to two
levels below it, read through :class:`wrenchid.outputs.FleetTable`. Per batch directory the
section shows the per-vehicle summary, the trends over time of the in-flight thrust-coefficient
ratio and of the free-flight bias (figures and slopes with their standard errors), collisions
and contacts per flight hour with the exact binomial test of each vehicle against the rest of
the fleet, the logs that stand out from their own vehicle (modified z-score), and the logs that
failed. The statistics are those :mod:`wrenchid.batch.fleet` computed and wrote into
``fleet.parquet``; the section draws them and computes none of them again.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib.dates as mdates
import numpy as np
import pandas as pd

from wrenchid.outputs.fleet import OUTLIER_METRICS, FleetViews
from wrenchid.recording import EPOCH_2000_NS
from wrenchid.report.figures import Context, new_figure, style
from wrenchid.report.html import Block, Cell, Num, Section, definition_list, esc, note, table
from wrenchid.report.inputs import SEARCH_DEPTH, FleetData, load_fleet

__all__ = ["FleetData", "find_fleets", "fleet_section", "fleet_sections", "load_fleet"]

MAX_FAILURES = 50
_COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2",
           "#17becf", "#7f7f7f", "#bcbd22")


def _walk(root: Path, depth: int) -> list[Path]:
    out = [root]
    if depth <= 0:
        return out
    try:
        children = sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))
    except OSError:
        return out
    for c in children:
        out.extend(_walk(c, depth - 1))
    return out


def find_fleets(roots: Sequence[Path]) -> list[tuple[Path, str]]:
    """``(directory, label)`` of every ``fleet.parquet`` in the roots or two levels below."""
    found: list[tuple[Path, str]] = []
    seen: set[Path] = set()
    for root in roots:
        if not root.is_dir():
            continue
        for d in _walk(root, SEARCH_DEPTH):
            if (d / "fleet.parquet").is_file() and d.resolve() not in seen:
                seen.add(d.resolve())
                rel = d.relative_to(root)
                found.append((d, root.name if str(rel) == "." else str(rel)))
    return found


def _dates(frame: pd.DataFrame) -> Any:
    return pd.to_datetime(frame["start_ns"].to_numpy(np.int64), unit="ns").to_numpy()


def _date_axis(ax: Any) -> None:
    loc = mdates.AutoDateLocator()  # type: ignore[no-untyped-call]
    ax.xaxis.set_major_locator(loc)
    ax.xaxis.set_major_formatter(mdates.ConciseDateFormatter(loc))  # type: ignore[no-untyped-call]


def _trend_figure(ctx: Context, f: pd.DataFrame, label: str) -> str | None:
    kt_ok = np.isfinite(f["kt_ratio"].to_numpy(dtype=float)).any()
    vehicles = sorted(f["vehicle"].unique())
    with style():
        fig, axes = new_figure(5.2 if kt_ok else 2.8, 2 if kt_ok else 1, 1, sharex=True)
        axs = list(np.atleast_1d(axes))
        for i, veh in enumerate(vehicles):
            g = f[f["vehicle"] == veh].sort_values("start_ns")
            color = _COLORS[i % len(_COLORS)]
            x = _dates(g)
            row = 0
            if kt_ok:
                y = g["kt_ratio"].to_numpy(dtype=float)
                se = g["kt_ratio_se"].to_numpy(dtype=float)
                ok = np.isfinite(y)
                if ok.any():
                    axs[0].errorbar(x[ok], y[ok], yerr=np.where(np.isfinite(se[ok]),
                                                                2.0 * se[ok], 0.0),
                                    color=color, marker="o", markersize=3.5, linewidth=0.9,
                                    capsize=2, label=veh)
                row = 1
            b = g["bias_force_n"].to_numpy(dtype=float)
            ok = np.isfinite(b)
            axs[row].plot(x[ok], b[ok], color=color, marker="o", markersize=3.5,
                          linewidth=0.9, label=veh)
        if kt_ok:
            axs[0].axhline(1.0, color="#57606a", linewidth=0.8, linestyle="--")
            axs[0].set_ylabel("k_T in flight / nominal")
        axs[-1].set_ylabel("free-flight bias ‖f̂_e‖ (N)")
        axs[-1].set_xlabel("log start (UTC)")
        for ax in axs:
            if ax.get_legend_handles_labels()[0]:
                ax.legend(loc="best", fontsize=7)
        _date_axis(axs[-1])
    cap = ("Per vehicle over time: " + ("the thrust coefficient from hover relative to the "
           "vehicle file (error bars ±2 standard errors; a propeller that wears pulls it below "
           "1) and " if kt_ok else "") + "the norm of the free-flight mean of f̂_e (what the "
           "model leaves unexplained: it grows as the thrust or the mass drift)")
    return ctx.figure(fig, f"{cap} ({label}).")


def _rates_figure(ctx: Context, per: pd.DataFrame, label: str) -> str:
    with style():
        fig, ax = new_figure(max(2.2, 0.5 + 0.35 * len(per)), 1, 1)
        y = np.arange(len(per))
        hours = per["flight_hours"].to_numpy(dtype=float)
        col = np.where(hours > 0, per["collisions"].to_numpy(dtype=float)
                       / np.where(hours > 0, hours, 1.0), 0.0)
        con = np.where(hours > 0, per["contacts"].to_numpy(dtype=float)
                       / np.where(hours > 0, hours, 1.0), 0.0)
        ax.barh(y - 0.18, col, height=0.36, color="#e45756", label="collisions")
        ax.barh(y + 0.18, con, height=0.36, color="#f58518", label="contacts")
        ax.set_yticks(y, list(per["vehicle"]))
        ax.invert_yaxis()
        ax.set_xlabel("events per flight hour")
        ax.legend(loc="lower right", fontsize=7)
    return ctx.figure(fig, f"Collisions and contacts per hour in the air, per vehicle ({label}).")


def _totals(d: FleetData, n_vehicles: int) -> str:
    f = d.fleet
    start = pd.to_datetime(int(f["start_ns"].min()), unit="ns", utc=True)
    end = pd.to_datetime(int(f["start_ns"].max()), unit="ns", utc=True)
    return definition_list([
        ("logs in the fleet table", Num(len(f))),
        ("logs that failed", Num(len(d.failures))),
        ("vehicles", Num(n_vehicles)),
        ("hours in the air", Num(float(f["flight_s"].sum()) / 3600.0, 4)),
        ("collisions", Num(int(f["collisions"].sum()))),
        ("contacts", Num(int(f["contacts"].sum()))),
        ("first log", start.strftime("%Y-%m-%d %H:%M:%S UTC")),
        ("last log", end.strftime("%Y-%m-%d %H:%M:%S UTC")),
    ])


def _vehicles_table(ctx: Context, per: pd.DataFrame, label: str) -> str:
    rows: list[list[Cell]] = [
        [str(r["vehicle"]), Num(int(r["logs"])), Num(float(r["flight_hours"]), 4),
         Num(int(r["collisions"])), Num(int(r["contacts"])),
         Num(float(r["collisions_per_h"]), 4), Num(float(r["peak_force_n"]), 4),
         Num(float(r["bias_force_n"]), 4), Num(float(r["kt_ratio"]), 5),
         Num(float(r["kt_ratio_last"]), 5)] for _, r in per.iterrows()]
    return table(
        ["vehicle", "logs", "flight h", "collisions", "contacts", "collisions/h",
         "peak force (N)", "median bias ‖f̂_e‖ (N)", "median k_T ratio", "latest k_T ratio"],
        rows, caption="Per vehicle", table_id=ctx.anchor(f"fleet-vehicles-{label}"),
        row_headers=True)


def _trends_table(ctx: Context, tr: pd.DataFrame, label: str) -> str:
    if not len(tr):
        return note("Trends need at least 3 logs of a vehicle at different times.")
    rows: list[list[Cell]] = []
    for _, r in tr.iterrows():
        drift = abs(float(r["t"])) > 3.0
        rows.append([str(r["vehicle"]), OUTLIER_METRICS.get(str(r["metric"]), str(r["metric"])),
                     Num(int(r["logs"])), Num(float(r["span_days"]), 4),
                     Num(float(r["slope_per_day"]), 4), Num(float(r["slope_se"]), 2),
                     Num(float(r["change"]), 4),
                     Num(float(r["t"]), 3, cls="bad" if drift else "")])
    return table(
        ["vehicle", "quantity", "logs", "span (days)", "slope per day", "± s.e.",
         "change over span", "t"], rows,
        caption="Trends: least-squares slope against the log start time (|t| > 3 "
        "marked: a drift that the scatter between logs does not explain)",
        table_id=ctx.anchor(f"fleet-trends-{label}"))


def _rates_table(ctx: Context, rates: pd.DataFrame, label: str) -> str:
    rows: list[list[Cell]] = [
        [str(r["vehicle"]), Num(int(r["collisions"])), Num(float(r["flight_hours"]), 4),
         Num(float(r["rate_per_h"]), 4), Num(float(r["rest_rate_per_h"]), 4),
         Num(float(r["ratio"]), 3), Num(float(r["p"]), 3, cls="bad" if float(r["p"]) < 0.01
                                        else "")]
        for _, r in rates.iterrows()]
    return table(
        ["vehicle", "collisions", "flight h", "per hour", "rest of fleet per hour", "ratio",
         "p"], rows,
        caption="Collision rates against the rest of the fleet (one-sided exact binomial "
        "test on the vehicle's share of the collisions given its share of the flight "
        "time; p < 0.01 marked)", table_id=ctx.anchor(f"fleet-rates-{label}"))


def _outliers_table(ctx: Context, out: pd.DataFrame, label: str) -> str:
    if not len(out):
        return note("No log stands out from its own vehicle's logs (modified z-score above "
                    "3.5, vehicles with at least 5 logs).")
    rows: list[list[Cell]] = [
        [str(r["vehicle"]), str(r["name"]),
         pd.Timestamp(r["start_time"]).strftime("%Y-%m-%d %H:%M"),
         OUTLIER_METRICS.get(str(r["metric"]), str(r["metric"])),
         Num(float(r["value"]), 5), Num(float(r["median"]), 5),
         Num(float(r["z"]), 3, cls="bad")] for _, r in out.iterrows()]
    return table(
        ["vehicle", "log", "start (UTC)", "quantity", "value", "vehicle median", "z"],
        rows, caption="Outliers: logs whose modified z-score against their own "
        "vehicle's logs exceeds 3.5 (vehicles with at least 5 logs)",
        table_id=ctx.anchor(f"fleet-outliers-{label}"))


def _views_body(ctx: Context, d: FleetData, views: FleetViews) -> list[str]:
    per = views.vehicles
    body = [_totals(d, len(per)), _vehicles_table(ctx, per, d.label)]
    fig = _trend_figure(ctx, d.fleet, d.label)
    if fig:
        body.append(fig)
    body.append(_trends_table(ctx, views.trends, d.label))
    if int(per["collisions"].sum()) + int(per["contacts"].sum()) > 0:
        body.append(_rates_figure(ctx, per, d.label))
    if len(views.rates) > 1:
        body.append(_rates_table(ctx, views.rates, d.label))
    body.append(_outliers_table(ctx, views.outliers, d.label))
    return body


def _block(ctx: Context, d: FleetData) -> Block:
    f = d.fleet
    blk = Block(f"Fleet {d.label}", ctx.anchor(f"fleet-{d.label}"))
    if not len(f):
        blk.body.append(note(f"{d.path / 'fleet.parquet'} lists no replayed log.", "warn"))
        blk.body.append(_failures_table(ctx, d))
        return blk
    boot = int(np.count_nonzero(f["start_ns"].to_numpy(np.int64) < EPOCH_2000_NS))
    if boot:
        blk.body.append(note(
            f"{boot} log(s) start before the year 2000: their stamps count from the vehicle's "
            "boot (as PX4 ULog stamps do), not from an absolute clock, so their place in the "
            "trends over time says nothing.", "warn"))
    if d.views is None:
        blk.body.append(note(
            f"{d.path / 'fleet.parquet'} was written without the per-vehicle summary, trends, "
            "rates and outliers (by an older wrenchid batch); run the batch again to add "
            "them (unchanged logs are not replayed).", "warn"))
        blk.body.append(_totals(d, int(f["vehicle"].nunique())))
    else:
        blk.body.extend(_views_body(ctx, d, d.views))
    blk.body.append(_failures_table(ctx, d))
    return blk


def _failures_table(ctx: Context, d: FleetData) -> str:
    fl = d.failures
    if not len(fl):
        return note("Every log of the batch was replayed.")
    rows = [[str(r.get("name", "")) if isinstance(r.get("name", ""), str) else "",
             str(r["error"]), str(r["message"])] for _, r in fl.head(MAX_FAILURES).iterrows()]
    cap = f"Logs that failed ({len(fl)}; from failures.csv)"
    if len(fl) > MAX_FAILURES:
        cap += f", the first {MAX_FAILURES}"
    return table(["log", "error", "message"], rows, caption=cap,
                 table_id=ctx.anchor(f"fleet-failures-{d.label}"))


def fleet_section(ctx: Context, items: Sequence[FleetData]) -> Section:
    """The fleet section, one block per batch directory."""
    sec = Section("Fleet: trends, collision rates and outliers", ctx.anchor("fleet"))
    names = ", ".join(sorted({str(v) for d in items for v in d.fleet["vehicle"].unique()}))
    sec.intro.append(
        '<p class="lead">Across the logs of <code>wrenchid batch</code>: the thrust coefficient '
        "from hover (m·a = Σ k_T ω² n, eqs. (1), (5)) against the vehicle file, the free-flight "
        "bias of the external-wrench estimate, and the collisions of each airframe. Vehicles "
        f"are named by their vehicle files: {esc(names or 'none')}.</p>")
    for d in items:
        sec.blocks.append(_block(ctx, d))
    return sec


def fleet_sections(ctx: Context, roots: Sequence[Path]) -> list[Section]:
    """The fleet section when a report argument holds a ``fleet.parquet``; else nothing."""
    found = find_fleets([Path(r) for r in roots])
    if not found:
        return []
    return [fleet_section(ctx, [load_fleet(d, label) for d, label in found])]
