"""The fleet table: one row per replayed log, and what a fleet operator reads from it.

:func:`fleet_row` condenses a :class:`~wrenchid.replay.ReplayResult` into the scalar columns of
:data:`FLEET_COLUMNS` (event counts, peak collision force, free-flight bias, the in-flight
thrust coefficient from hover); :func:`fleet_table` turns rows into the content of
``fleet.parquet`` (:class:`wrenchid.outputs.FleetTable`). :func:`vehicle_summary`,
:func:`trends`, :func:`outliers` and :func:`collision_rates` are the per-vehicle views
(:func:`fleet_views`): ``wrenchid batch`` prints them and writes them into ``fleet.parquet``,
where the fleet section of ``wrenchid report`` reads them.

Thrust coefficient from hover. The accelerometer measures the specific force, the
non-gravitational force per unit mass: in free flight without wind, ``m a = Σ_i k_T,i ω_i² n_i``
(eqs. (1), (5); the rotor thrusts along their axes n_i). With the vehicle file's k_T,i as the
nominal values, the fit is ``m a·u = s · (Σ_i k_T,i ω_i² n_i)·u`` with ``u`` the mean direction of
the nominal thrust, one unknown ``s`` (the ratio of the in-flight to the nominal thrust
coefficient, common to all rotors), solved by :func:`wrenchid.identify.regression.fit_linear`
with its autocorrelation-robust standard error. The effective in-flight coefficient is
``k_T = s · Σ k_T,i ω_i² / Σ ω_i²`` averaged over the samples used: the k_T for a vehicle with one
rotor group, the ω²-weighted mean of the groups otherwise. Samples: free flight (no event
within 0.5 s, not landed, no data gap), speed below 1 m/s when the log has a velocity, nominal
thrust above 20 % of the weight; at least 2 s of them, else the columns are NaN. The mass in
the vehicle file scales the result: a wrong mass gives a proportionally wrong k_T.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy import stats

from wrenchid.align import Flight
from wrenchid.errors import WrenchidError
from wrenchid.frames import GRAVITY
from wrenchid.identify.regression import Design, fit_linear
from wrenchid.outputs.fleet import (
    FLEET_COLUMNS,
    OUTLIER_METRICS,
    Column,
    FleetTable,
    FleetViews,
)
from wrenchid.replay import ReplayResult
from wrenchid.vehicle import Vehicle

__all__ = [
    "FLEET_COLUMNS",
    "OUTLIER_METRICS",
    "Column",
    "HoverThrust",
    "collision_rates",
    "fleet_row",
    "fleet_table",
    "fleet_views",
    "hover_thrust",
    "outliers",
    "trends",
    "vehicle_summary",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class HoverThrust:
    """The in-flight thrust coefficient from hover.

    Attributes:
        kt: effective k_T (N/(rad/s)²).
        kt_se: its standard error.
        ratio: in-flight / nominal thrust coefficient s.
        ratio_se: its standard error (batch means, robust to autocorrelation).
        n_samples: grid samples used.
        duration_s: time they cover (s).
    """

    kt: float
    kt_se: float
    ratio: float
    ratio_se: float
    n_samples: int
    duration_s: float


def hover_thrust(flight: Flight, vehicle: Vehicle, free: BoolArray, *,
                 max_speed: float = 1.0, min_duration_s: float = 2.0,
                 min_thrust_fraction: float = 0.2) -> HoverThrust | None:
    """Fit the thrust coefficient on free-flight hover samples (see the module docstring).

    Args:
        flight: the aligned streams (needs ``imu`` and ``rotor_speed``).
        vehicle: nominal k_T,i, rotor axes and mass.
        free: (n,) free-flight samples (:meth:`wrenchid.detect.Detection.free_flight`).
        max_speed: samples faster than this (m/s) are left out when velocity is logged.
        min_duration_s: less hover time than this gives None.
        min_thrust_fraction: samples whose nominal thrust is below this fraction of the
            weight are left out (spool-up, free fall).

    Returns:
        The fit, or None when the log has too little hover or no rotor speeds.
    """
    if not (flight.has("imu") and flight.has("rotor_speed")):
        return None
    omega = flight.data["rotor_speed"]
    if omega.shape[1] != vehicle.n_rotors:
        return None
    try:
        kt = vehicle.k_t
    except WrenchidError:
        return None
    mask = np.asarray(free, dtype=bool).copy()
    mask &= flight.valid.get("imu", np.ones(len(flight), bool))
    mask &= flight.valid.get("rotor_speed", np.ones(len(flight), bool))
    if flight.has("velocity"):
        v = flight.data["velocity"]
        mask &= flight.valid.get("velocity", np.ones(len(flight), bool))
        mask &= np.linalg.norm(v, axis=1) < max_speed
    w2 = omega * omega
    thrust = w2 @ (kt[:, None] * vehicle.axes)  # (n, 3) nominal thrust, body FRD
    accel = flight.accel
    finite = np.all(np.isfinite(thrust), axis=1) & np.all(np.isfinite(accel), axis=1)
    mask &= finite
    weight = vehicle.mass * GRAVITY
    mask &= np.linalg.norm(np.where(finite[:, None], thrust, 0.0), axis=1) \
        > min_thrust_fraction * weight
    idx = np.flatnonzero(mask)
    if idx.size * flight.dt < min_duration_s:
        return None
    direction = thrust[idx].mean(axis=0)
    direction /= np.linalg.norm(direction)
    x = thrust[idx] @ direction
    y = vehicle.mass * (accel[idx] @ direction)
    design = Design.from_blocks(
        x[:, None, None], y[:, None], sample=idx.astype(np.int64), time=flight.t[idx],
        log=0, channels=("thrust",), names=("kt_ratio",))
    try:
        fit = fit_linear(design, context="hover thrust")
    except WrenchidError:
        return None
    ratio = float(fit.theta[0])
    ratio_se = float(fit.se[0])
    sw2 = w2[idx].sum(axis=1)
    mean_kt = float(np.mean((w2[idx] @ kt) / sw2))
    return HoverThrust(ratio * mean_kt, ratio_se * mean_kt, ratio, ratio_se, int(idx.size),
                       float(idx.size * flight.dt))


def fleet_row(result: ReplayResult) -> dict[str, Any]:
    """The per-log columns of :data:`FLEET_COLUMNS` that a replay determines.

    ``name``, ``log``, ``size_bytes``, ``sha256`` and ``vehicle_file`` are the batch's to fill.
    """
    det, fl = result.detection, result.flight
    counts = dict.fromkeys(("collision", "contact", "wind", "takeoff", "landing"), 0)
    for ev in det.events:
        counts[ev.kind] = counts.get(ev.kind, 0) + 1
    peaks = [ev.peak_force for ev in det.events if ev.kind in ("collision", "contact")]
    contacts = result.isolation.by_event()
    located = sum(1 for ev in det.events if ev.kind in ("collision", "contact")
                  and ev.id in contacts
                  and bool(np.all(np.isfinite(contacts[ev.id].point))))
    b = result.bias
    mean = np.asarray(b.mean, dtype=float)
    hover = hover_thrust(fl, result.vehicle, det.free_flight())
    nan = math.nan
    duration = float(fl.t[-1] - fl.t[0]) if len(fl) > 1 else 0.0
    row: dict[str, Any] = {
        "format": result.log_format,
        "vehicle": result.vehicle.name,
        "start_ns": int(fl.t0_ns),
        "duration_s": duration,
        "flight_s": float(np.count_nonzero(det.flying) * fl.dt),
        "rate_hz": float(fl.rate_hz),
        "collisions": counts["collision"],
        "contacts": counts["contact"],
        "wind_events": counts["wind"],
        "takeoffs": counts["takeoff"],
        "landings": counts["landing"],
        "located": located,
        "peak_force_n": float(max(peaks)) if peaks else nan,
        "bias_s": float(b.duration_s),
        "warnings": len(result.warnings),
    }
    for j, c in enumerate(("bias_fx", "bias_fy", "bias_fz", "bias_mx", "bias_my", "bias_mz")):
        row[c] = float(mean[j])
    row["bias_force_n"] = float(np.linalg.norm(mean[:3]))
    row["bias_torque_nm"] = float(np.linalg.norm(mean[3:]))
    if hover is None:
        row.update(kt_hover=nan, kt_hover_se=nan, kt_ratio=nan, kt_ratio_se=nan, kt_s=0.0)
    else:
        row.update(kt_hover=hover.kt, kt_hover_se=hover.kt_se, kt_ratio=hover.ratio,
                   kt_ratio_se=hover.ratio_se, kt_s=hover.duration_s)
    return row


def fleet_views(frame: pd.DataFrame) -> FleetViews:
    """The per-vehicle views of a fleet table: :func:`vehicle_summary`, :func:`trends`,
    :func:`collision_rates` and :func:`outliers`."""
    return FleetViews(vehicle_summary(frame), trends(frame), collision_rates(frame),
                      outliers(frame))


def fleet_table(rows: Sequence[Mapping[str, object]]) -> FleetTable:
    """The content of ``fleet.parquet`` for the fleet rows ``rows``, with its views.

    Missing or None floats become NaN, missing text the empty string; ``start_time`` is built
    from ``start_ns`` (see :meth:`wrenchid.outputs.FleetTable.from_rows`).
    """
    table = FleetTable.from_rows(rows)
    return FleetTable(table.frame, fleet_views(table.frame))


# ---- per-vehicle views -------------------------------------------------------------------


def _days(frame: pd.DataFrame) -> FloatArray:
    days: FloatArray = np.asarray(
        frame["start_ns"].to_numpy(dtype=np.int64) - int(frame["start_ns"].min()),
        dtype=float) / 86400e9
    return days


def vehicle_summary(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per vehicle: logs, hours, events, peak force, median bias, latest k_T ratio.

    Columns: ``vehicle, logs, hours, flight_hours, collisions, contacts, collisions_per_h,
    peak_force_n, bias_force_n, kt_ratio, kt_ratio_last, first, last``; ``bias_force_n`` and
    ``kt_ratio`` are medians over the vehicle's logs, ``kt_ratio_last`` the newest log's.
    """
    rows = []
    for name, g in frame.groupby("vehicle", sort=True):
        g = g.sort_values(["start_ns", "name"])
        fh = float(g["flight_s"].sum()) / 3600.0
        kt = g["kt_ratio"].to_numpy(dtype=float)
        kt_ok = kt[np.isfinite(kt)]
        n_col = int(g["collisions"].sum())
        rows.append({
            "vehicle": str(name), "logs": len(g),
            "hours": float(g["duration_s"].sum()) / 3600.0, "flight_hours": fh,
            "collisions": n_col, "contacts": int(g["contacts"].sum()),
            "collisions_per_h": n_col / fh if fh > 0 else math.nan,
            "peak_force_n": float(np.nanmax(g["peak_force_n"].to_numpy(dtype=float)))
            if np.isfinite(g["peak_force_n"].to_numpy(dtype=float)).any() else math.nan,
            "bias_force_n": float(np.nanmedian(g["bias_force_n"].to_numpy(dtype=float)))
            if np.isfinite(g["bias_force_n"].to_numpy(dtype=float)).any() else math.nan,
            "kt_ratio": float(np.median(kt_ok)) if kt_ok.size else math.nan,
            "kt_ratio_last": float(kt_ok[-1]) if kt_ok.size else math.nan,
            "first": g["start_time"].iloc[0], "last": g["start_time"].iloc[-1],
        })
    cols = ["vehicle", "logs", "hours", "flight_hours", "collisions", "contacts",
            "collisions_per_h", "peak_force_n", "bias_force_n", "kt_ratio", "kt_ratio_last",
            "first", "last"]
    return pd.DataFrame(rows, columns=cols)


def trends(frame: pd.DataFrame, metrics: Sequence[str] = ("kt_ratio", "bias_force_n")
           ) -> pd.DataFrame:
    """Least-squares slope of each metric against the log start time, per vehicle.

    Columns: ``vehicle, metric, logs, span_days, slope_per_day, slope_se, change, t``:
    ``change`` is slope × span (the drift over the vehicle's record), ``t`` the slope over its
    standard error (|t| > 3: a drift that noise does not explain). Vehicles with fewer than 3
    usable logs or logs all at one time are left out.
    """
    rows = []
    for name, g in frame.groupby("vehicle", sort=True):
        days_all = _days(g)
        for m in metrics:
            y = g[m].to_numpy(dtype=float)
            ok = np.isfinite(y)
            x = days_all[ok]
            y = y[ok]
            if y.size < 3 or np.ptp(x) <= 0:
                continue
            xc = x - x.mean()
            sxx = float(np.dot(xc, xc))
            slope = float(np.dot(xc, y - y.mean()) / sxx)
            resid = y - y.mean() - slope * xc
            dof = y.size - 2
            se = math.sqrt(float(np.dot(resid, resid)) / dof / sxx) if dof > 0 else math.nan
            span = float(np.ptp(x))
            rows.append({"vehicle": str(name), "metric": m, "logs": int(y.size),
                         "span_days": span, "slope_per_day": slope, "slope_se": se,
                         "change": slope * span,
                         "t": slope / se if se > 0 else math.copysign(math.inf, slope)})
    return pd.DataFrame(rows, columns=["vehicle", "metric", "logs", "span_days",
                                       "slope_per_day", "slope_se", "change", "t"])


def outliers(frame: pd.DataFrame, metrics: Sequence[str] = tuple(OUTLIER_METRICS),
             threshold: float = 3.5, min_logs: int = 5) -> pd.DataFrame:
    """Logs far from their own vehicle's other logs, by the modified z-score.

    ``z = 0.6745 (x − median) / MAD`` over the vehicle's logs (Iglewicz and Hoaglin); logs with
    ``|z| > threshold`` are listed. Vehicles with fewer than ``min_logs`` values of a metric,
    or a zero MAD, are not screened for it.

    Columns: ``vehicle, name, start_time, metric, value, median, z``, sorted by ``|z|``.
    """
    rows = []
    for name, g in frame.groupby("vehicle", sort=True):
        for m in metrics:
            y = g[m].to_numpy(dtype=float)
            ok = np.isfinite(y)
            if np.count_nonzero(ok) < min_logs:
                continue
            med = float(np.median(y[ok]))
            mad = float(np.median(np.abs(y[ok] - med)))
            if mad <= 0:
                continue
            z = 0.6745 * (y - med) / mad
            for i in np.flatnonzero(ok & (np.abs(z) > threshold)):
                rows.append({"vehicle": str(name), "name": str(g["name"].iloc[i]),
                             "start_time": g["start_time"].iloc[i], "metric": m,
                             "value": float(y[i]), "median": med, "z": float(z[i])})
    out = pd.DataFrame(rows, columns=["vehicle", "name", "start_time", "metric", "value",
                                      "median", "z"])
    if len(out):
        out = out.reindex(out["z"].abs().sort_values(ascending=False).index)
        out = out.reset_index(drop=True)
    return out


def collision_rates(frame: pd.DataFrame) -> pd.DataFrame:
    """Collisions per flight hour of each vehicle against the rest of the fleet.

    Under equal rates, a vehicle's share of all collisions is binomial with its share of the
    flight time, so the one-sided exact binomial test gives the probability ``p`` of seeing at
    least as many collisions by chance. Columns: ``vehicle, collisions, flight_hours, rate_per_h,
    rest_rate_per_h, ratio, p``; ``p`` is NaN for a fleet of one vehicle or without collisions.
    """
    per = frame.groupby("vehicle", sort=True).agg(
        collisions=("collisions", "sum"), flight_s=("flight_s", "sum"))
    total_c = int(per["collisions"].sum())
    total_t = float(per["flight_s"].sum())
    rows = []
    for name, r in per.iterrows():
        c, t = int(r["collisions"]), float(r["flight_s"])
        rest_c, rest_t = total_c - c, total_t - t
        rate = c / (t / 3600.0) if t > 0 else math.nan
        rest = rest_c / (rest_t / 3600.0) if rest_t > 0 else math.nan
        p = math.nan
        if len(per) > 1 and total_c > 0 and t > 0 and rest_t > 0:
            p = float(stats.binomtest(c, total_c, t / total_t, alternative="greater").pvalue)
        ratio = rate / rest if rest and math.isfinite(rest) and rest > 0 else math.nan
        rows.append({"vehicle": str(name), "collisions": c, "flight_hours": t / 3600.0,
                     "rate_per_h": rate, "rest_rate_per_h": rest, "ratio": ratio, "p": p})
    return pd.DataFrame(rows, columns=["vehicle", "collisions", "flight_hours", "rate_per_h",
                                       "rest_rate_per_h", "ratio", "p"])
