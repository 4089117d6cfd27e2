"""The fleet statistics against closed forms: the thrust coefficient from hover on streams built
from m a = Σ k_T ω² n, trends of exactly linear data, an injected outlier, the binomial test,
and the layout of fleet.parquet."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from wrenchid.align import Flight
from wrenchid.batch.fleet import (
    FLEET_COLUMNS,
    collision_rates,
    fleet_table,
    hover_thrust,
    outliers,
    trends,
    vehicle_summary,
)
from wrenchid.frames import GRAVITY
from wrenchid.vehicle import Vehicle, load_vehicle

DAY_NS = 86_400 * 10**9


def hover_flight(vehicle: Vehicle, true_ratio: float, rng: np.random.Generator, *,
                 seconds: float = 6.0, rate: float = 200.0, accel_noise: float = 0.0,
                 speed: np.ndarray | None = None, drag: np.ndarray | None = None) -> Flight:
    """Streams of a hovering vehicle whose rotors give ``true_ratio`` times the nominal thrust.

    Rotor speeds wander around the hover speeds (different per rotor, so the groups of a
    coaxial vehicle carry different shares); the accelerometer reads the true thrust over the
    mass, plus ``drag`` (N, body) where given, plus white noise.
    """
    n = round(seconds * rate)
    t = np.arange(n) / rate
    hover = vehicle.hover_speeds() / math.sqrt(true_ratio)
    omega = hover[None, :] * (1.0 + 0.03 * np.sin(2 * np.pi * 0.7 * t[:, None]
                                                  + np.arange(vehicle.n_rotors)[None, :]))
    thrust = (omega**2) @ (true_ratio * vehicle.k_t[:, None] * vehicle.axes)
    force = thrust + (drag if drag is not None else 0.0)
    accel = force / vehicle.mass + accel_noise * rng.standard_normal((n, 3))
    gyro = np.zeros((n, 3))
    data = {"imu": np.hstack([accel, gyro]), "rotor_speed": omega,
            "velocity": speed if speed is not None else np.zeros((n, 3))}
    valid = {k: np.ones(n, dtype=bool) for k in data}
    return Flight(t=t, t0_ns=0, rate_hz=rate, data=data, valid=valid, columns={}, sources={})


def test_hover_thrust_exact_on_noise_free_streams(hexacopter_path: Path,
                                                  rng: np.random.Generator) -> None:
    v = load_vehicle(hexacopter_path)
    fl = hover_flight(v, 0.93, rng)
    h = hover_thrust(fl, v, np.ones(len(fl), dtype=bool))
    assert h is not None
    # the regression is exact for data that follow the model
    assert h.ratio == pytest.approx(0.93, rel=1e-9)
    # k_T of the two groups weighted by ω²: computed here from the streams
    w2 = fl.data["rotor_speed"] ** 2
    expected = 0.93 * float(np.mean((w2 @ v.k_t) / w2.sum(axis=1)))
    assert h.kt == pytest.approx(expected, rel=1e-9)
    assert h.duration_s == pytest.approx(6.0)


def test_hover_thrust_single_group_is_the_k_t(hummingbird_path: Path,
                                              rng: np.random.Generator) -> None:
    v = load_vehicle(hummingbird_path)
    fl = hover_flight(v, 0.9, rng, accel_noise=0.05)
    h = hover_thrust(fl, v, np.ones(len(fl), dtype=bool))
    assert h is not None
    # white accelerometer noise of 0.05 m/s² on 1200 samples: the standard error is about
    # 0.05 / 9.81 / sqrt(1200) = 1.5e-4; the estimate lies within 4 of them
    assert abs(h.ratio - 0.9) < 4 * h.ratio_se
    assert 0.5e-4 < h.ratio_se < 5e-4
    assert h.kt == pytest.approx(h.ratio * 5.3e-6, rel=1e-12)


def test_fast_samples_are_left_out(hummingbird_path: Path, rng: np.random.Generator) -> None:
    v = load_vehicle(hummingbird_path)
    n = 1200
    speed = np.zeros((n, 3))
    speed[n // 2:, 0] = 3.0
    drag = np.zeros((n, 3))
    drag[n // 2:, 0] = -1.5  # air drag while flying fast: not thrust
    drag[n // 2:, 2] = -0.8
    fl = hover_flight(v, 0.95, rng, speed=speed, drag=drag)
    h = hover_thrust(fl, v, np.ones(n, dtype=bool))
    assert h is not None
    assert h.ratio == pytest.approx(0.95, rel=1e-9)
    assert h.n_samples == n // 2
    # without the speed limit the drag biases the fit
    h_all = hover_thrust(fl, v, np.ones(n, dtype=bool), max_speed=10.0)
    assert h_all is not None and abs(h_all.ratio - 0.95) > 0.01


def test_too_little_hover_gives_none(hummingbird_path: Path, rng: np.random.Generator) -> None:
    v = load_vehicle(hummingbird_path)
    fl = hover_flight(v, 1.0, rng)
    free = np.zeros(len(fl), dtype=bool)
    free[:300] = True  # 1.5 s at 200 Hz
    assert hover_thrust(fl, v, free) is None
    free[:400] = True  # 2 s
    assert hover_thrust(fl, v, free) is not None
    no_rotors = Flight(fl.t, 0, fl.rate_hz, {"imu": fl.data["imu"]},
                       {"imu": fl.valid["imu"]}, {}, {})
    assert hover_thrust(no_rotors, v, np.ones(len(fl), dtype=bool)) is None


def test_rotors_off_are_not_hover(hummingbird_path: Path, rng: np.random.Generator) -> None:
    v = load_vehicle(hummingbird_path)
    fl = hover_flight(v, 1.0, rng)
    omega = fl.data["rotor_speed"].copy()
    omega[:600] = 5.0  # idle on the ground: the thrust is a small fraction of the weight
    imu = fl.data["imu"].copy()
    imu[:600, 2] = -GRAVITY * 0.0  # resting: the accelerometer shows the floor, not thrust
    fl2 = Flight(fl.t, 0, fl.rate_hz, {"imu": imu, "rotor_speed": omega},
                 {"imu": fl.valid["imu"], "rotor_speed": fl.valid["rotor_speed"]}, {}, {})
    h = hover_thrust(fl2, v, np.ones(len(fl), dtype=bool))
    assert h is not None and h.n_samples == 600
    assert h.ratio == pytest.approx(1.0, rel=1e-9)


# ---- the table and the per-vehicle views ---------------------------------------------------


def _frame(rows: list[dict[str, object]]) -> pd.DataFrame:
    frame: pd.DataFrame = fleet_table(rows).frame
    return frame


def _row(vehicle: str, day: float, **kw: object) -> dict[str, object]:
    base: dict[str, object] = {
        "name": f"{vehicle}-{day}", "vehicle": vehicle, "start_ns": int(day * DAY_NS),
        "duration_s": 600.0, "flight_s": 540.0, "collisions": 0, "contacts": 0,
        "peak_force_n": math.nan, "bias_force_n": 0.05, "bias_torque_nm": 0.001,
        "kt_ratio": 1.0, "kt_ratio_se": 1e-3}
    base.update(kw)
    return base


def test_fleet_table_layout() -> None:
    table = fleet_table([_row("a", 1.5, kt_ratio=None), {"name": "b"}]).to_arrow()
    assert table.column_names == [c.name for c in FLEET_COLUMNS]
    frame = table.to_pandas()
    assert str(frame["start_time"].dtype) == "datetime64[ns, UTC]"
    assert frame["start_time"].iloc[0] == pd.Timestamp(int(1.5 * DAY_NS), unit="ns", tz="UTC")
    # missing numbers are NaN (not null), missing counts 0, missing text empty
    assert math.isnan(frame["kt_ratio"].iloc[0]) and frame["kt_ratio"].isna().sum() == 2
    assert frame["collisions"].iloc[1] == 0 and frame["vehicle"].iloc[1] == ""
    assert table.column("kt_ratio").null_count == 0
    meta = json.loads(table.schema.metadata[b"wrenchid.fleet"])
    assert meta["units"]["bias_fx"] == "N" and meta["units"]["kt_hover"] == "N/(rad/s)²"
    assert meta["format_version"] == 1 and set(meta["views"]) == {"vehicles", "trends",
                                                                   "rates", "outliers"}


def test_trends_recover_a_linear_drift() -> None:
    rows = [_row("hb-01", d, kt_ratio=1.0 - 0.002 * d, bias_force_n=0.05 + 0.01 * d)
            for d in (0, 3, 7, 12, 20)]
    rows += [_row("hb-02", d, kt_ratio=0.99) for d in (1, 5, 9)]
    tr = trends(_frame(rows)).set_index(["vehicle", "metric"])
    kt = tr.loc[("hb-01", "kt_ratio")]
    assert kt["slope_per_day"] == pytest.approx(-0.002, rel=1e-9)
    assert kt["change"] == pytest.approx(-0.04, rel=1e-9)
    assert kt["slope_se"] < 1e-12 and kt["t"] < -1e6
    assert tr.loc[("hb-01", "bias_force_n"), "slope_per_day"] == pytest.approx(0.01, rel=1e-9)
    flat = tr.loc[("hb-02", "kt_ratio")]
    assert flat["slope_per_day"] == pytest.approx(0.0, abs=1e-12)


def test_trend_standard_error_matches_the_scatter(rng: np.random.Generator) -> None:
    # slope of pure noise: |t| > 3 in about 0.3 % of the cases; the standard error is the
    # textbook sigma / sqrt(Sxx) for the known sigma within the sampling error of 60 points
    days = np.arange(60, dtype=float)
    y = 1.0 + 0.004 * rng.standard_normal(days.size)
    tr = trends(_frame([_row("v", float(d), kt_ratio=float(k)) for d, k in zip(days, y,
                                                                              strict=True)]))
    r = tr.set_index("metric").loc["kt_ratio"]
    sxx = float(np.sum((days - days.mean()) ** 2))
    assert r["slope_se"] == pytest.approx(0.004 / math.sqrt(sxx), rel=0.3)
    assert abs(r["t"]) < 4


def test_outliers_find_the_odd_log() -> None:
    ratios = [1.0, 0.998, 1.002, 0.999, 1.001, 0.997, 0.85]
    rows = [_row("hb-01", d, kt_ratio=k) for d, k in enumerate(ratios)]
    rows += [_row("hb-02", d, bias_force_n=0.05) for d in range(6)]  # MAD 0: not screened
    rows += [_row("hb-03", d, kt_ratio=0.5 + d) for d in range(4)]  # too few logs
    out = outliers(_frame(rows))
    assert list(out["name"]) == ["hb-01-6"]
    assert out["metric"].iloc[0] == "kt_ratio"
    # median 0.999; absolute deviations 0, 1, 1, 2, 2, 3, 149 (1e-3): MAD 0.002
    assert out["z"].iloc[0] == pytest.approx(0.6745 * (0.85 - 0.999) / 0.002, rel=1e-9)


def test_collision_rate_test_against_the_closed_form() -> None:
    # 10 collisions in 1 h on one vehicle, none in 9 h on the other: under equal rates each
    # collision falls on the first with probability 1/10, so p = 0.1^10
    rows = [_row("bumpy", 0, flight_s=3600.0, collisions=10),
            _row("calm", 0, flight_s=9 * 3600.0, collisions=0)]
    rates = collision_rates(_frame(rows)).set_index("vehicle")
    assert rates.loc["bumpy", "p"] == pytest.approx(1e-10, rel=1e-9)
    assert rates.loc["bumpy", "rate_per_h"] == pytest.approx(10.0)
    assert rates.loc["calm", "p"] == pytest.approx(1.0)
    single = collision_rates(_frame(rows[:1]))
    assert math.isnan(single["p"].iloc[0])


def test_vehicle_summary_totals() -> None:
    rows = [_row("hb-01", 0, collisions=2, contacts=1, peak_force_n=12.0, kt_ratio=1.0),
            _row("hb-01", 2, collisions=1, peak_force_n=30.0, kt_ratio=0.96),
            _row("hb-01", 1, kt_ratio=0.98),
            _row("hb-02", 0, kt_ratio=math.nan)]
    s = vehicle_summary(_frame(rows)).set_index("vehicle")
    assert s.loc["hb-01", "logs"] == 3 and s.loc["hb-01", "collisions"] == 3
    assert s.loc["hb-01", "flight_hours"] == pytest.approx(3 * 540 / 3600)
    assert s.loc["hb-01", "collisions_per_h"] == pytest.approx(3 / (3 * 540 / 3600))
    assert s.loc["hb-01", "peak_force_n"] == 30.0
    assert s.loc["hb-01", "kt_ratio"] == pytest.approx(0.98)
    assert s.loc["hb-01", "kt_ratio_last"] == pytest.approx(0.96)  # the newest log (day 2)
    assert math.isnan(s.loc["hb-02", "kt_ratio"]) and math.isnan(s.loc["hb-02", "peak_force_n"])
