"""The identification section, from the ``--report-data`` directory of ``wrenchid identify``.

Drawn from ``identify.json`` (parameters with standard errors, 95 % intervals and priors; fit
quality on the fitted and the held-out data; provenance) and the tables it names:

* per fit, a wide table with ``<channel>_measured``, ``_predicted``, ``_residual``, the sample
  time ``t``, a ``held_out`` flag and the rotor speeds ``w0, w1, ...`` (rad/s): measured against
  predicted, thrust against Σω² with the fitted lines, residuals against time and against speed,
  and the held-out validation;
* ``wrench`` (stand mode): the external wrench from the F/T sensor against the propulsion model
  (``<c>_sensor``, ``<c>_model``, ``<c>_command``), Fig. 14;
* ``yaw_models`` (stand mode): the yaw torque from the sensor and from the speed,
  speed + rotor-acceleration and motor-current models, Fig. 15;
* ``file_table`` (rotor-stand mode with many files): one row per file.

Per-group coefficients are also laid out as in Table IV (coaxial pairs as [upper, lower]).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from wrenchid.report.decimate import display_line
from wrenchid.report.figures import AXIS_COLORS, Context, new_figure, plot_line, style
from wrenchid.report.html import Block, LiveRef, Num, Section, definition_list, esc, note, table
from wrenchid.report.identify_live import fastest_change, stand_group
from wrenchid.report.inputs import IdentifyData, finite
from wrenchid.report.interactive import Group, data_script

__all__ = [
    "PARAMETER_HEADERS",
    "TABLE_IV_ROWS",
    "fit_channels",
    "identify_figure_count",
    "identify_section",
    "parameter_rows",
    "table_iv",
    "vehicle_chains",
]

PARAMETER_HEADERS = ("parameter", "value", "std error", "95 % low", "95 % high", "unit",
                     "prior", "change vs prior", "fit", "note")

TABLE_IV_ROWS = (
    ("Thrust coefficient", "C_t", "c_t"),
    ("Torque coefficient", "C_q", "c_q"),
    ("Thrust constant", "k_T", "k_t"),
    ("Torque constant", "k_Q", "k_q"),
    ("Motor torque coef.", "K_q,0", "k_q0"),
    ("Motor torque coef.", "K_q,1", "k_q1"),
    ("Rotor inertia", "I_r", "i_r"),
)
"""(name, symbol, key suffix) of the per-group rows of Table IV."""

MAX_SCATTER = 6000
_CHANNEL_UNITS = {"fx": "N", "fy": "N", "fz": "N", "mx": "N·m", "my": "N·m", "mz": "N·m",
                  "thrust": "N", "torque": "N·m"}
_W_COL = re.compile(r"^w(\d+)$")


def _unit(channel: str) -> str:
    return _CHANNEL_UNITS.get(channel, "")


def parameter_rows(params: Sequence[Mapping[str, Any]]) -> list[list[Any]]:
    """Rows of the parameter table (see :data:`PARAMETER_HEADERS`)."""
    rows = []
    for p in params:
        value = finite(p.get("value"))
        prior = finite(p.get("prior"))
        ci = p.get("ci95") or [None, None]
        change = None
        if value is not None and prior not in (None, 0.0):
            change = 100.0 * (value - prior) / abs(prior)
        lo, hi = finite(ci[0]), finite(ci[1])
        cls = ""
        if prior is not None and lo is not None and hi is not None and not lo <= prior <= hi:
            cls = "warn"
        notes = []
        if p.get("applied") is False:
            notes.append("not applied")
        if p.get("derived_from"):
            notes.append(f"from {p['derived_from']}")
        if p.get("note"):
            notes.append(str(p["note"]))
        rows.append([
            str(p.get("key", "")), Num(value, 6), Num(finite(p.get("std_error")), 3),
            Num(lo, 6), Num(hi, 6), str(p.get("unit", "")), Num(prior, 6),
            Num(change, 3, "%", cls), str(p.get("fit", "")), "; ".join(notes),
        ])
    return rows


def fit_channels(fit: Mapping[str, Any], frame: pd.DataFrame) -> list[str]:
    """Channels a fit explains: those with an R² in identify.json and columns in its table."""
    names = list((fit.get("fit") or {}).get("r2", {}) or {})
    if not names:
        names = [c[: -len("_measured")] for c in frame.columns if c.endswith("_measured")]
    return [c for c in names if f"{c}_measured" in frame.columns
            and f"{c}_predicted" in frame.columns]


def _speed_columns(frame: pd.DataFrame) -> list[str]:
    cols = [c for c in frame.columns if _W_COL.match(str(c))]
    return sorted(cols, key=lambda c: int(c[1:]))


def _stride(n: int, limit: int = MAX_SCATTER) -> slice:
    return slice(None, None, max(1, math.ceil(n / limit)))


def _groups(params: Sequence[Mapping[str, Any]]) -> list[str]:
    out: list[str] = []
    for p in params:
        parts = str(p.get("key", "")).split(".")
        if len(parts) == 3 and parts[0] == "propulsion" and parts[1] not in out:
            out.append(parts[1])
    return out


def table_iv(items: Sequence[IdentifyData]) -> tuple[list[str], list[list[Any]]]:
    """Headers and rows of the Table IV layout over every identification in the report.

    Meant for the results of one vehicle (see :func:`vehicle_chains`): later results win for the
    same key (flight mode refines mass and k_T after a stand run). Values identify rejected
    (``applied: false`` and not merely derived, like C_T from k_T; e.g. a non-physical inertia)
    are left out.
    """
    values: dict[str, Mapping[str, Any]] = {}
    for d in items:
        for m in d.manifest.get("modes", []):
            for p in m.get("parameters") or []:
                if p.get("applied", True) is not False or p.get("derived_from"):
                    values[str(p.get("key"))] = p
    params = list(values.values())
    groups = _groups(params)
    heads = ["parameter", "symbol", *groups, "unit"] if groups else ["parameter", "symbol",
                                                                       "value", "unit"]
    rows: list[list[Any]] = []
    if "mass" in values:
        rows.append(["Mass", "𝓜", Num(finite(values["mass"].get("value")))]
                    + [""] * max(0, len(groups) - 1) + [str(values["mass"].get("unit", "kg"))])
    for name, sym, key in TABLE_IV_ROWS:
        cells = [values.get(f"propulsion.{g}.{key}") for g in groups]
        if not any(cells):
            continue
        unit = next(str(c.get("unit", "")) for c in cells if c)
        rows.append([name, sym] + [Num(finite(c.get("value")) if c else None) for c in cells]
                    + [unit])
    width = max(1, len(groups))
    for prefix, name, sym, axes in (("inertia", "Inertia", "𝓘", ("xx", "yy", "zz", "xy", "xz",
                                                                  "yz")),
                                    ("cog", "Center of gravity", "r_g", ("x", "y", "z"))):
        for ax in axes:
            p = values.get(f"{prefix}.{ax}")
            if p is None:
                continue
            rows.append([f"{name} {ax}", f"{sym},{ax}", Num(finite(p.get("value")))]
                        + [""] * (width - 1) + [str(p.get("unit", ""))])
    return heads, rows


def vehicle_chains(items: Sequence[IdentifyData]) -> list[tuple[str, list[IdentifyData]]]:
    """The identifications grouped by the vehicle they were run on (in order of first
    appearance), so that a stand run and the flight run after it share one Table IV while
    unrelated rotors and airframes each get their own."""
    chains: dict[str, list[IdentifyData]] = {}
    for d in items:
        chains.setdefault(str(d.manifest.get("vehicle") or ""), []).append(d)
    return list(chains.items())


def identify_figure_count(d: IdentifyData) -> int:
    """How many figures the blocks of ``d`` draw (approximately, for the progress bar)."""
    n = 0
    for m in d.manifest.get("modes", []):
        primary = {str(p.get("fit")) for p in m.get("parameters") or []}
        with_table = [name for name, fit in (m.get("fits") or {}).items()
                      if fit.get("table") and name in primary]
        n += 4 + (len(with_table) - 1) if with_table else 0
        tables = m.get("tables") or {}
        n += int("wrench" in tables) + int("yaw_models" in tables)
    return n


# ---- figures -------------------------------------------------------------------------------


def _measured_vs_predicted(ctx: Context, frame: pd.DataFrame, channels: Sequence[str],
                           fit: Mapping[str, Any], title: str) -> str:
    n = len(channels)
    ncols = min(n, 3)
    nrows = math.ceil(n / ncols)
    held = frame["held_out"].to_numpy(dtype=bool) if "held_out" in frame else np.zeros(
        len(frame), dtype=bool)
    r2 = (fit.get("fit") or {}).get("r2", {}) or {}
    r2h = ((fit.get("holdout") or {}).get("r2", {}) or {})
    with style():
        fig, axes = new_figure(2.6 * nrows + 0.3, nrows, ncols)
        flat = np.atleast_1d(axes).ravel()
        for ax, c in zip(flat, channels, strict=False):
            m = frame[f"{c}_measured"].to_numpy(dtype=float)
            p = frame[f"{c}_predicted"].to_numpy(dtype=float)
            for sel, color, lab in ((~held, "#1f77b4", "fit data"),
                                    (held, "#ff7f0e", "held out")):
                idx = np.flatnonzero(sel)[_stride(int(sel.sum()))]
                if idx.size:
                    ax.scatter(p[idx], m[idx], s=3, color=color, alpha=0.5, label=lab,
                               rasterized=True, linewidths=0)
            finite_all = np.isfinite(m) & np.isfinite(p)
            if finite_all.any():
                lo = float(min(m[finite_all].min(), p[finite_all].min()))
                hi = float(max(m[finite_all].max(), p[finite_all].max()))
                ax.plot([lo, hi], [lo, hi], color="black", linewidth=0.8)
            t = f"{c}: R² {r2[c]:.5f}" if finite(r2.get(c)) is not None else c
            if finite(r2h.get(c)) is not None:
                t += f", held out {r2h[c]:.5f}"
            ax.set_title(t)
            ax.set_xlabel(f"predicted ({_unit(c)})")
            ax.set_ylabel(f"measured ({_unit(c)})")
        for ax in flat[n:]:
            ax.set_visible(False)
        flat[0].legend(loc="upper left", markerscale=3)
    return ctx.figure(fig, f"{title}: measured against predicted per channel (line: perfect "
                           "agreement; orange: held-out samples not used in the fit).")


def _thrust_vs_speed(ctx: Context, frame: pd.DataFrame, params: Sequence[Mapping[str, Any]],
                     fit_name: str, title: str) -> str | None:
    wcols = _speed_columns(frame)
    channel = "fz" if "fz_measured" in frame else "thrust" if "thrust_measured" in frame else None
    if channel is None or not wcols:
        return None
    sign = -1.0 if channel == "fz" else 1.0
    w = frame[wcols].to_numpy(dtype=float)
    w2 = np.sum(w * w, axis=1)
    thrust = sign * frame[f"{channel}_measured"].to_numpy(dtype=float)
    model = sign * frame[f"{channel}_predicted"].to_numpy(dtype=float)
    held = frame["held_out"].to_numpy(dtype=bool) if "held_out" in frame else np.zeros(
        len(frame), dtype=bool)
    kts = [(str(p["key"]).split(".")[1], finite(p.get("value"))) for p in params
           if str(p.get("key", "")).endswith(".k_t") and p.get("fit") == fit_name]
    # a torque against ω² is only meaningful for one rotor: the yaw torque of a vehicle is a
    # signed sum over rotors spinning both ways
    torque_ch = ("torque" if "torque_measured" in frame else
                 "mz" if "mz_measured" in frame and len(wcols) == 1 else None)
    ncols = 2 if torque_ch else 1
    with style():
        fig, axes = new_figure(3.2, 1, ncols)
        axes = np.atleast_1d(axes)
        ax = axes[0]
        idx = np.flatnonzero(~held)[_stride(int((~held).sum()))]
        ax.scatter(w2[idx], thrust[idx], s=3, color="#1f77b4", alpha=0.45, linewidths=0,
                   rasterized=True, label="measured")
        idx_h = np.flatnonzero(held)[_stride(int(held.sum()))]
        if idx_h.size:
            ax.scatter(w2[idx_h], thrust[idx_h], s=3, color="#ff7f0e", alpha=0.45,
                       linewidths=0, rasterized=True, label="measured, held out")
        ax.scatter(w2[idx], model[idx], s=2, color="black", alpha=0.5, linewidths=0,
                   rasterized=True, label="model")
        xs = np.linspace(0.0, float(np.nanmax(w2)) if w2.size else 1.0, 50)
        one = len(wcols) == 1
        drawn = [(g, k) for g, k in kts if k is not None]
        for g, k in drawn:
            ax.plot(xs, k * xs, linewidth=1.0, linestyle="--",
                    label=f"k_T,{g} {'ω²' if one else 'Σω²'} ({k:.4g})")
        ax.set_xlabel("ω² ((rad/s)²)" if one else "Σ ω_i² ((rad/s)²)")
        ax.set_ylabel("thrust (N)")
        ax.set_title("Thrust against ω²" if one else "Thrust against Σω²")
        ax.legend(loc="upper left", markerscale=3, fontsize=7)
        if torque_ch:
            ax = axes[1]
            m = frame[f"{torque_ch}_measured"].to_numpy(dtype=float)
            pr = frame[f"{torque_ch}_predicted"].to_numpy(dtype=float)
            ax.scatter(w2[idx], m[idx], s=3, color="#2ca02c", alpha=0.45, linewidths=0,
                       rasterized=True, label="measured")
            ax.scatter(w2[idx], pr[idx], s=2, color="black", alpha=0.5, linewidths=0,
                       rasterized=True, label="model")
            ax.set_xlabel("Σ ω_i² ((rad/s)²)")
            ax.set_ylabel(f"{torque_ch} (N·m)")
            ax.set_title("Torque against ω²")
            ax.legend(loc="upper left", markerscale=3, fontsize=7)
    what = "thrust and torque" if torque_ch else "thrust"
    speeds = "the squared rotor speed" if one else "the sum of squared rotor speeds"
    cap = f"{title}: {what} against {speeds}, measured and predicted by the fitted model"
    if drawn and one:
        cap += "; dashed: the fitted line T = k_T ω²"
    elif len(drawn) == 1:
        cap += f"; dashed: T = k_T Σω² with the k_T of group {drawn[0][0]}"
    elif drawn:
        cap += "; dashed: T = k_T Σω² with each group's k_T, as if every rotor were of that group"
    return ctx.figure(fig, cap + ".")


def _time_axis(frame: pd.DataFrame, rows: np.ndarray | None = None
               ) -> tuple[np.ndarray, str, list[float]]:
    """x values, label and log boundaries for plots over time.

    One log: its time. Several logs: their samples one after the other (their clocks all
    start near zero and would overlap), with the boundaries between logs.
    """
    sel = np.arange(len(frame)) if rows is None else rows
    t = frame["t"].to_numpy(dtype=float)[sel]
    if "log" not in frame or frame["log"].iloc[sel].nunique() <= 1:
        return t, "t (s)", []
    logs = frame["log"].to_numpy()[sel]
    x = np.arange(sel.size, dtype=float)
    bounds = [float(i) - 0.5 for i in np.flatnonzero(logs[1:] != logs[:-1]) + 1]
    return x, "sample, log after log (dotted: next log)", bounds


def _held_spans(t: np.ndarray, held: np.ndarray) -> list[tuple[float, float]]:
    if not held.any():
        return []
    x = np.concatenate([[False], held, [False]]).astype(np.int8)
    starts = np.flatnonzero(np.diff(x) == 1)
    ends = np.flatnonzero(np.diff(x) == -1) - 1
    return [(float(t[a]), float(t[b])) for a, b in zip(starts, ends, strict=True)]


def _residuals(ctx: Context, frame: pd.DataFrame, channels: Sequence[str], title: str) -> str:
    t, xlabel, bounds = _time_axis(frame)
    held = frame["held_out"].to_numpy(dtype=bool) if "held_out" in frame else np.zeros(
        t.size, dtype=bool)
    wcols = _speed_columns(frame)
    speed = None
    if wcols:
        w = frame[wcols].to_numpy(dtype=float)
        speed = np.sqrt(np.mean(w * w, axis=1))
    n = len(channels)
    ncols = 2 if speed is not None else 1
    spans = _held_spans(t, held)
    with style():
        fig, axes = new_figure(1.45 * n + 0.5, n, ncols, sharex="col")
        axes = np.asarray(axes).reshape(n, ncols)
        for i, c in enumerate(channels):
            r = frame[f"{c}_residual"].to_numpy(dtype=float)
            ax = axes[i, 0]
            for a, b in spans:
                ax.axvspan(a, b, color="#ff7f0e", alpha=0.15, linewidth=0)
            for bnd in bounds:
                ax.axvline(bnd, color="#888888", linestyle=":", linewidth=0.7)
            tt, rr = display_line(t, r, ctx.max_points or max(t.size, 2))
            ax.plot(tt, rr, ".", markersize=1.2, color="#1f77b4", rasterized=True)
            ax.axhline(0.0, color="black", linewidth=0.6)
            ax.set_ylabel(f"{c} ({_unit(c)})")
            if speed is not None:
                ax = axes[i, 1]
                idx = np.flatnonzero(np.isfinite(r))
                idx = idx[_stride(idx.size)]
                ax.scatter(speed[idx], r[idx], s=2, color="#1f77b4", alpha=0.4, linewidths=0,
                           rasterized=True)
                ax.axhline(0.0, color="black", linewidth=0.6)
        axes[0, 0].set_title("residual against time (orange: held out)")
        axes[-1, 0].set_xlabel(xlabel)
        if speed is not None:
            axes[0, 1].set_title("residual against rotor speed")
            axes[-1, 1].set_xlabel("RMS rotor speed (rad/s)")
    return ctx.figure(fig, f"{title}: residuals (measured − predicted) against time and "
                           "against the RMS rotor speed; a trend or a fan shape would show a "
                           "missing term in the model.")


def _holdout(ctx: Context, frame: pd.DataFrame, channels: Sequence[str], fit: Mapping[str, Any],
             title: str) -> str | None:
    if "held_out" not in frame or not frame["held_out"].any():
        return None
    held = frame["held_out"].to_numpy(dtype=bool)
    rows = np.flatnonzero(held)
    x, xlabel, bounds = _time_axis(frame, rows)
    rms = ((fit.get("holdout") or {}).get("rms_residual", {}) or {})
    n = len(channels)
    with style():
        fig, axes = new_figure(1.45 * n + 0.5, n, 1, sharex=True)
        axes = np.atleast_1d(axes)
        for ax, c in zip(axes, channels, strict=True):
            m = frame[f"{c}_measured"].to_numpy(dtype=float)[rows]
            p = frame[f"{c}_predicted"].to_numpy(dtype=float)[rows]
            if bounds:  # separate logs: no line across a boundary
                cut = np.searchsorted(x, bounds)
                m, p = np.insert(m, cut, np.nan), np.insert(p, cut, np.nan)
                xs = np.insert(x, cut, np.asarray(bounds))
            else:
                xs = x
            plot_line(ax, xs, m, ctx.max_points, color="black", linewidth=0.8,
                      label="measured")
            plot_line(ax, xs, p, ctx.max_points, color="#ff7f0e", linewidth=0.9,
                      label="predicted")
            for bnd in bounds:
                ax.axvline(bnd, color="#888888", linestyle=":", linewidth=0.7)
            lab = f"{c} ({_unit(c)})"
            if finite(rms.get(c)) is not None:
                ax.set_title(f"{c}: RMS error on held-out data {rms[c]:.4g} {_unit(c)}",
                             fontsize=8)
            ax.set_ylabel(lab)
        axes[0].legend(loc="upper right", fontsize=7)
        axes[-1].set_xlabel(xlabel)
    return ctx.figure(fig, f"{title}: held-out validation, the model fitted on the other "
                           "samples predicting the held-out block.")


def _wrench_fig14(ctx: Context, frame: pd.DataFrame, label: str,
                  live: LiveRef | None = None) -> str:
    comps = [c for c in ("fe_x", "fe_y", "fe_z", "me_x", "me_y", "me_z")
             if f"{c}_sensor" in frame and f"{c}_model" in frame]
    t = frame["t"].to_numpy(dtype=float)
    wcols = _speed_columns(frame)
    rows = len(comps) + (1 if wcols else 0)
    commands = False
    with style():
        fig, axes = new_figure(1.2 * rows + 0.6, rows, 1, sharex=True)
        axes = np.atleast_1d(axes)
        for ax, c in zip(axes, comps, strict=False):
            j = ("x", "y", "z").index(c[-1])
            plot_line(ax, t, frame[f"{c}_sensor"].to_numpy(dtype=float), ctx.max_points,
                      color="black", linewidth=0.8, label="F/T sensor")
            plot_line(ax, t, frame[f"{c}_model"].to_numpy(dtype=float), ctx.max_points,
                      color=AXIS_COLORS[j], linewidth=0.9, label="model, measured speeds")
            if f"{c}_command" in frame and c in ("me_x", "me_y"):
                commands = True
                plot_line(ax, t, frame[f"{c}_command"].to_numpy(dtype=float), ctx.max_points,
                          color="#2ca02c", linewidth=0.8, linestyle="--",
                          label="commanded torque")
            unit = "N" if c.startswith("fe") else "N·m"
            ax.set_ylabel(f"{c} ({unit})", fontsize=7.5)
            if c in ("fe_x", "me_x"):
                ax.legend(loc="upper right", ncols=3, fontsize=6.5)
        if wcols:
            ax = axes[-1]
            w = frame[wcols].to_numpy(dtype=float)
            for i in range(len(wcols)):
                plot_line(ax, t, w[:, i], ctx.max_points, linewidth=0.7,
                          linestyle="-" if i % 2 == 0 else "--")
            ax.set_ylabel("ω_i (rad/s)", fontsize=7.5)
        axes[-1].set_xlabel("t (s)")
    cap = ("External wrench on the F/T stand (Fig. 14): the sensor's wrench against −τ from the "
           "measured rotor speeds through the identified model (τ_e = −τ on a fixed vehicle)")
    if commands:
        cap += ", commanded torques dashed green"
    if wcols:
        cap += ", rotor speeds at the bottom"
        cap += " (every other rotor dashed)" if len(wcols) > 1 else ""
    return ctx.figure(fig, cap + f" ({label}).", live=live)


def _yaw_fig15(ctx: Context, frame: pd.DataFrame, label: str,
               live: LiveRef | None = None) -> tuple[str, list[list[Any]]]:
    t = frame["t"].to_numpy(dtype=float)
    sensor = frame["me_z_sensor"].to_numpy(dtype=float)
    models = [(c, lab) for c, lab in (("me_z_speed", "speed ω² only"),
                                      ("me_z_speed_accel", "speed and rotor acceleration"),
                                      ("me_z_current", "motor current (8)"))
              if c in frame]
    used = frame["motors_on"].to_numpy(dtype=bool) if "motors_on" in frame else np.ones(
        t.size, dtype=bool)
    rows: list[list[Any]] = []
    for c, lab in models:
        err = frame[c].to_numpy(dtype=float) - sensor
        ok = used & np.isfinite(err)
        rms = float(np.sqrt(np.mean(err[ok] ** 2))) if ok.any() else None
        mx = float(np.max(np.abs(err[ok]))) if ok.any() else None
        rows.append([lab, Num(rms, 4), Num(mx, 4)])
    # zoom on the fastest change of the sensor's yaw torque
    lo, hi = fastest_change(t, sensor, used)
    t_k = lo + 1.0
    styles = {"me_z_speed": ("#d62728", "-"), "me_z_speed_accel": ("#1f77b4", "-"),
              "me_z_current": ("#2ca02c", "--")}
    with style():
        fig, axes = new_figure(4.6, 2, 1)
        for ax, window in zip(axes, (None, (lo, hi)), strict=True):
            sel = np.ones(t.size, dtype=bool) if window is None else (t >= lo) & (t <= hi)
            plot_line(ax, t[sel], sensor[sel], ctx.max_points, color="black", linewidth=1.0,
                      label="F/T sensor")
            for c, lab in models:
                color, ls = styles[c]
                plot_line(ax, t[sel], frame[c].to_numpy(dtype=float)[sel], ctx.max_points,
                          color=color, linestyle=ls, linewidth=0.9, label=lab)
            ax.set_ylabel("m_e,z (N·m)")
            ax.set_xlabel("t (s)")
        axes[0].set_title("whole run")
        axes[1].set_title(f"zoom on the fastest change, t = {t_k:.2f} s")
        axes[0].legend(loc="upper right", ncols=2, fontsize=7)
    html = ctx.figure(fig, "External yaw torque from three propulsion models (Fig. 15): motor "
                           "speed only, speed and rotor acceleration, and motor current "
                           f"(dashed), against the F/T sensor ({label}).", live=live)
    return html, rows


def _fit_quality_rows(fits: Mapping[str, Mapping[str, Any]]) -> list[list[Any]]:
    rows = []
    for name, f in fits.items():
        q = f.get("fit") or {}
        h = f.get("holdout") or {}
        for c in (q.get("r2") or {}):
            rows.append([
                name, c, Num(finite((q.get("r2") or {}).get(c)), 6),
                Num(finite((q.get("rms_residual") or {}).get(c)), 4),
                Num(finite((h.get("r2") or {}).get(c)), 6),
                Num(finite((h.get("rms_residual") or {}).get(c)), 4),
                _unit(c), Num(finite(q.get("samples"))), Num(finite(q.get("condition_number")),
                                                             4),
            ])
    return rows


def _file_table(ctx: Context, frame: pd.DataFrame, mode: str, label: str) -> str:
    # the full paths are in the provenance; columns empty for every file say nothing
    keep = [c for c in frame.columns if str(c) != "path" and not (
        frame[c].isna().all() or (frame[c].astype(str).str.strip() == "").all())]
    frame = frame[keep]
    heads = [str(c) for c in frame.columns]
    rows = []
    flag_cols = [c for c in frame.columns if str(c).lower() in ("outlier", "flagged", "flags")]
    for _, r in frame.iterrows():
        row: list[Any] = []
        flagged = any(bool(r[c]) and str(r[c]) not in ("", "nan", "False") for c in flag_cols)
        for c in frame.columns:
            v = r[c]
            if isinstance(v, bool | np.bool_):
                row.append("yes" if v else "no")
            elif isinstance(v, int | np.integer):
                row.append(Num(int(v)))
            elif isinstance(v, float | np.floating):
                row.append(Num(finite(v), 5, cls="warn" if flagged else ""))
            else:
                row.append("" if v is None else str(v))
        rows.append(row)
    return table(heads, rows, caption=f"Coefficients across files ({mode}); highlighted rows "
                 "are flagged as outliers", table_id=ctx.anchor(f"files-{label}-{mode}"))


def _fit_figures(ctx: Context, d: IdentifyData, params: Sequence[Mapping[str, Any]],
                 fits: Mapping[str, Any]) -> list[str]:
    """The figures of the fits with parameters: the main fit in full; later fits (e.g. the
    motor-current model) share most channels with it, so only their residuals are drawn."""
    out: list[str] = []
    primary = list(dict.fromkeys(str(p.get("fit")) for p in params))
    first = True
    for name in primary:
        f = fits.get(name)
        if not isinstance(f, Mapping) or not f.get("table"):
            continue
        frame = d.tables.get(str(f["table"]))
        if frame is None or "t" not in frame:
            continue
        channels = fit_channels(f, frame)
        if not channels:
            continue
        title = f"{name} ({d.label})"
        if first:
            thr = _thrust_vs_speed(ctx, frame, params, name, title)
            out += [thr] if thr else []
            out.append(_measured_vs_predicted(ctx, frame, channels, f, title))
            out.append(_residuals(ctx, frame, channels, title))
            hold = _holdout(ctx, frame, channels, f, title)
            out += [hold] if hold else []
            first = False
        else:
            out.append(_residuals(ctx, frame, channels, title))
    return out


def _stand_figures(ctx: Context, d: IdentifyData, m: Mapping[str, Any], anchor: str) -> list[str]:
    """Figs. 14 and 15 of a stand run (and their interactive data), with the yaw-model table."""
    out: list[str] = []
    tables = m.get("tables") or {}
    wr = d.tables.get(str(tables.get("wrench", "")))
    yaw = d.tables.get(str(tables.get("yaw_models", "")))
    group = stand_group(anchor, wr, yaw, _speed_columns(wr) if wr is not None else []) \
        if ctx.interactive else None
    if group is not None:
        out.append(data_script(group))

    def live(chart: str, g: Group | None = group) -> LiveRef | None:
        return LiveRef(g.key, chart) if g is not None and chart in g.charts else None

    if wr is not None and "t" in wr:
        out.append(_wrench_fig14(ctx, wr, d.label, live("wrench")))
    if yaw is not None and "t" in yaw and "me_z_sensor" in yaw:
        fig, rows = _yaw_fig15(ctx, yaw, d.label, live("yaw"))
        out.append(fig)
        out.append(table(["yaw-torque model", "RMS error (N·m)", "largest error (N·m)"],
                         rows, caption="Yaw-torque models against the F/T sensor, motors "
                                       "running",
                         table_id=ctx.anchor(f"yaw-{d.label}-{m.get('mode')}"),
                         row_headers=True))
    return out


def _mode_blocks(ctx: Context, d: IdentifyData) -> list[Block]:
    blocks = []
    for m in d.manifest.get("modes", []):
        mode = str(m.get("mode"))
        params = m.get("parameters") or []
        fits = m.get("fits") or {}
        b = Block(f"Identification ({mode}): {d.label}", ctx.anchor(f"identify-{d.label}-{mode}"))
        logs = [str(x.get("path", "")) for x in m.get("data") or []]
        b.body.append(definition_list([
            ("vehicle", str(d.manifest.get("vehicle", "–"))),
            ("mode", mode),
            ("logs", ", ".join(logs) or "–"),
            ("parameters", Num(len(params))),
        ]))
        for w in m.get("warnings") or []:
            b.body.append(note(str(w), "warn"))
        b.body.append(table(PARAMETER_HEADERS, parameter_rows(params),
                            caption="Identified parameters with standard errors and 95 % "
                                    "intervals; prior: the value in the input vehicle file "
                                    "(highlighted when outside the interval)",
                            table_id=ctx.anchor(f"params-{d.label}-{mode}"), row_headers=True))
        qrows = _fit_quality_rows(fits)
        if qrows:
            b.body.append(table(["fit", "channel", "R² (fit)", "RMS (fit)", "R² (held out)",
                                 "RMS (held out)", "unit", "samples", "condition number"],
                                qrows, caption="Fit quality on the fitted and on the held-out "
                                               "samples",
                                table_id=ctx.anchor(f"quality-{d.label}-{mode}")))
        for name, f in fits.items():
            if f.get("model"):
                b.body.append(f"<p class=\"lead\"><b>{esc(name)}</b>: "
                              f"<code>{esc(f['model'])}</code></p>")
        b.body.extend(_fit_figures(ctx, d, params, fits))
        b.body.extend(_stand_figures(ctx, d, m, b.anchor))
        ft = d.file_tables.get(mode)
        if ft is not None and len(ft):
            b.body.append(_file_table(ctx, ft, mode, d.label))
        b.body.extend(_effectiveness_table(ctx, m, d.label))
        blocks.append(b)
    return blocks


def _effectiveness_table(ctx: Context, m: Mapping[str, Any], label: str) -> list[str]:
    """The rotor effectiveness η of a command-only flight, and its hover check, as tables."""
    out = []
    rotors = m.get("rotor_effectiveness") or []
    if rotors:
        rows = [[Num(int(r["rotor"]) + 1), Num(r["eta"]), f"[{r['ci95'][0]:.4g}, "
                 f"{r['ci95'][1]:.4g}]", Num(r["weakness"]),
                 "likely propulsion fault" if r.get("flagged") else "–"] for r in rotors]
        out.append(table(["rotor", "η", "95 % interval", "weaker than the others", "finding"],
                         rows, caption="Relative thrust of each rotor at the same command (mean "
                                       "1), from the mean torque balance; assumes the vehicle "
                                       "file's CoG, rotor positions and inertia",
                         table_id=ctx.anchor(f"eta-{label}-{m.get('mode')}"), row_headers=True))
    hover = m.get("hover") or []
    if hover:
        rows = [[str(h.get("log", "")), Num(h["implied"]),
                 "–" if h.get("autopilot") is None else Num(h["autopilot"]),
                 str(h.get("source", "")),
                 "–" if h.get("difference") is None else Num(h["difference"])] for h in hover]
        out.append(table(["log", "implied hover command", "autopilot's estimate", "source",
                          "difference"], rows,
                         caption=f"Hover command: {esc(str(hover[0].get('units', '')))}",
                         table_id=ctx.anchor(f"hover-{label}-{m.get('mode')}")))
    return out


def identify_section(ctx: Context, items: Sequence[IdentifyData]) -> Section:
    """The identification section: Table IV over all results, then one block per mode run."""
    sec = Section("Identification", ctx.anchor("identification"))
    sec.intro.append('<p class="lead">Propulsion and rigid-body parameters identified from '
                     "stand and flight logs (Section III, Table IV): linear least squares with "
                     "autocorrelation-robust standard errors; C_T and C_Q in the rev/s "
                     "convention T = ρ C_T n² D⁴, Q = ρ C_Q n² D⁵.</p>")
    chains = vehicle_chains(items)
    for name, chain in chains:
        heads, rows = table_iv(chain)
        if rows:
            of = f" of {name}" if len(chains) > 1 and name else ""
            sec.intro.append(table(heads, rows, caption=f"Identified parameters{of} in the "
                                   "layout of Table IV (coaxial groups side by side)",
                                   table_id=ctx.anchor("table-iv"), row_headers=True))
    for d in items:
        sec.blocks.extend(_mode_blocks(ctx, d))
    return sec
