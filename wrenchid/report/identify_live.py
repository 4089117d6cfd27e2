"""The interactive figures of a stand identification: the external wrench on the F/T stand
against the model (Fig. 14) and the yaw torque of the three propulsion models (Fig. 15), on the
stand log's clock, sharing a cursor and a time range.

The tables are the ones ``identify --report-data`` wrote (``wrench``, ``yaw_models``); a table of
more than :data:`wrenchid.report.replay_live.FULL_MAX` rows goes into the page as the minimum and
maximum of each channel in :data:`wrenchid.report.replay_live.OVERVIEW_BINS` bins.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from wrenchid.report.figures import AXIS_COLORS
from wrenchid.report.interactive import Group, Line, Panel
from wrenchid.report.replay_live import FULL_MAX, OVERVIEW_BINS
from wrenchid.report.series import display_indices

__all__ = ["YAW_MODELS", "fastest_change", "stand_group"]

YAW_MODELS = (("me_z_speed", "speed ω² only", "#d62728", ()),
              ("me_z_speed_accel", "speed and rotor acceleration", "#1f77b4", ()),
              ("me_z_current", "motor current (8)", "#2ca02c", (5.0, 3.0)))
"""(column, label, colour, dash) of the yaw-torque models of Fig. 15."""

_SPEED = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
          "#7f7f7f")


def _add(g: Group, name: str, frame: pd.DataFrame, columns: list[str]) -> None:
    t = frame["t"].to_numpy(dtype=float)
    vals = frame[columns].to_numpy(dtype=float)
    idx = display_indices(t, vals, OVERVIEW_BINS, (), FULL_MAX)
    g.add_table(name, t, {c: vals[:, j] for j, c in enumerate(columns)}, idx)
    if idx.size < t.size:
        g.note = (f"Not every sample is in the page: the smallest and largest of each of "
                  f"{OVERVIEW_BINS} stretches of the run.")


def _wrench_panels(frame: pd.DataFrame, comps: list[str], speeds: list[str]) -> list[Panel]:
    panels = []
    for c in comps:
        j = ("x", "y", "z").index(c[-1])
        unit = "N" if c.startswith("fe") else "N·m"
        lines = [Line("wrench", f"{c}_sensor", "F/T sensor", "#000000", (), 1.0),
                 Line("wrench", f"{c}_model", "model, measured speeds", AXIS_COLORS[j])]
        if f"{c}_command" in frame and c in ("me_x", "me_y"):
            lines.append(Line("wrench", f"{c}_command", "commanded torque", "#2ca02c",
                              (5.0, 3.0), 1.0))
        panels.append(Panel(f"{c} ({unit})", tuple(lines)))
    if speeds:
        panels.append(Panel("ω_i (rad/s)", tuple(
            Line("wrench", w, f"rotor {w[1:]}", _SPEED[i % len(_SPEED)],
                 () if i % 2 == 0 else (5.0, 3.0), 1.0) for i, w in enumerate(speeds))))
    return panels


def stand_group(key: str, wrench: pd.DataFrame | None, yaw: pd.DataFrame | None,
                speeds: list[str]) -> Group | None:
    """The shared data of the Fig. 14 (chart ``wrench``) and Fig. 15 (chart ``yaw``) views of
    one stand run, or None when neither table is there."""
    g = Group(key)
    if wrench is not None and "t" in wrench:
        comps = [c for c in ("fe_x", "fe_y", "fe_z", "me_x", "me_y", "me_z")
                 if f"{c}_sensor" in wrench and f"{c}_model" in wrench]
        cols = [f"{c}_{k}" for c in comps for k in ("sensor", "model", "command")
                if f"{c}_{k}" in wrench] + speeds
        if comps:
            _add(g, "wrench", wrench, cols)
            g.add_chart("wrench", _wrench_panels(wrench, comps, speeds), markers=False)
    if yaw is not None and "t" in yaw and "me_z_sensor" in yaw:
        models = [m for m in YAW_MODELS if m[0] in yaw]
        _add(g, "yaw", yaw, ["me_z_sensor", *[m[0] for m in models]])
        lines = [Line("yaw", "me_z_sensor", "F/T sensor", "#000000", (), 1.2)]
        lines += [Line("yaw", c, lab, color, dash, 1.0) for c, lab, color, dash in models]
        t = yaw["t"].to_numpy(dtype=float)
        used = yaw["motors_on"].to_numpy(dtype=bool) if "motors_on" in yaw else np.ones(
            t.size, dtype=bool)
        lo, hi = fastest_change(t, yaw["me_z_sensor"].to_numpy(dtype=float), used)
        g.add_chart("yaw", [Panel("m_e,z (N·m)", tuple(lines))], markers=False,
                    presets=[("the fastest change", lo, hi)])
    return g if g.charts else None


def fastest_change(t: np.ndarray, sensor: np.ndarray, used: np.ndarray) -> tuple[float, float]:
    """The window [t_k − 1 s, t_k + 2 s] around the fastest change of the sensor's yaw torque
    while the motors run (the zoom of Fig. 15)."""
    d = np.abs(np.gradient(sensor, t)) if t.size > 2 else np.zeros(t.size)
    d[~used] = 0.0
    k = int(np.nanargmax(d)) if d.size else 0
    return float(t[k]) - 1.0, float(t[k]) + 2.0
