"""Replay outputs made up for the purpose, written through the writers of wrenchid.outputs, with
an exactly known truth."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from wrenchid.detect import DetectorConfig
from wrenchid.estimate import BiasReport, EstimatorGains
from wrenchid.fileio import Transaction
from wrenchid.identify.api import IdentifyOptions, identify
from wrenchid.isolate import Contact
from wrenchid.outputs import (
    ControlRecord,
    EstimateTable,
    EventRecord,
    EventsTable,
    GridRecord,
    InputRecord,
    IsolationSettings,
    OptionsRecord,
    RunInputs,
    RunRecord,
    ThresholdsRecord,
    VehicleRecord,
)
from wrenchid.vehicle import vehicle_from_dict

SYN_RATE = 200.0
SYN_T0_NS = 1_600_000_000_000_000_000
SYN_WALL_X = 1.2
SYN_TRUE_ONSET = 3.0
SYN_DETECT = 3.015
SYN_POINT = (0.17, 0.0, 0.0)
SYN_EST_POINT = (0.165, 0.004, -0.002)
SYN_EST_PLANE = (1.21, 0.02, -1.0)
SYN_EST_NORMAL = (-0.996194698, 0.0, 0.087155743)  # 5° from the true (-1, 0, 0)
SYN_WARNING = "a warning recorded by replay"
SYN_EXTRA_POINT = (0.0, 0.0, 0.05)
NEW_KIND = "tether"
"""An event kind that :data:`wrenchid.detect.EVENT_KINDS` does not list (as a newer detector
might write)."""


def synthetic_run(log: Path, t: np.ndarray, events: EventsTable, bias: BiasReport,
                  isolated: tuple[str, ...] = ("collision", "contact")) -> RunRecord:
    """A run record for a hand-made replay of ``log`` over the times ``t`` that isolated the
    events of the kinds ``isolated``."""
    nan3 = np.full(3, np.nan)
    iso = Contact(2, np.array(SYN_EST_POINT), -0.1, np.array(SYN_EST_PLANE),
                  np.array(SYN_EST_NORMAL), nan3, 20.01, 20, 1.0, 0.001, ())
    recs = tuple(EventRecord(int(i), k, float(a), float(b),
                             SYN_DETECT if i == 2 else np.nan, float(p), iso if i == 2 else None)
                 for i, k, a, b, p in zip(events.id, events.kind, events.t_start, events.t_end,
                                          events.peak_force, strict=True))
    return RunRecord(
        inputs=RunInputs(InputRecord(str(log), "0" * 64, format="mcap", size_bytes=22)),
        vehicle=VehicleRecord.from_dict({
            "name": "box", "mass": 0.55, "hull": {"box": [0.34, 0.34, 0.1]},
            "rotors": [{"position": [0.12, 0.12, 0.0], "diameter": 0.2}]}),
        options=OptionsRecord("hybrid", EstimatorGains(50.0, 30.0), "speed",
                              DetectorConfig().to_dict(),
                              IsolationSettings(isolated, 0.5, 2.0, 0.5)),
        grid=GridRecord(SYN_RATE, int(t.size), float(t[0]), float(t[-1]), SYN_T0_NS),
        streams={},
        control_wrench=ControlRecord("rotor_speed", ("rotor_speed",), "speed"),
        thresholds=ThresholdsRecord(np.array([0.5, 0.5, 0.6]), 1.0, np.full(3, 0.05), 0.2,
                                    "butter", 2, 2.0),
        free_flight_bias=bias,
        events=recs,
        counts={k: int(sum(1 for e in recs if e.kind == k)) for k in
                dict.fromkeys(("collision", "contact", "wind", "takeoff", "landing",
                               *events.kind))},
        packages={"wrenchid": "test"},
        warnings=(SYN_WARNING,),
    )


def synthetic_free(t: np.ndarray) -> np.ndarray:
    """In flight between take-off (1 s) and landing (9 s), 0.5 s away from the collision
    [3.0, 3.4] and the gust [6.0, 6.6]."""
    return (t > 1.0) & (t < 9.0) & ~((t >= 2.5) & (t <= 3.9)) & ~((t >= 5.5) & (t <= 7.1))


def write_synthetic_replay(tmp_path: Path, extra_kind: str | None = None) -> Path:
    """A 10 s replay: landed until a takeoff at 1 s, a wall collision at 3 s, a wind gust at
    6 s, landing at 9 s; a truth that touches the wall (x = 1.2 m, normal −x) from 3.000 s.
    The recorded free-flight bias is the mean, spread and 95th percentile of |·| of the
    estimate over :func:`synthetic_free`. With ``extra_kind``, a fifth event of that kind
    (id 5, [7.5, 7.9] s, a 3 N pull along z at :data:`SYN_EXTRA_POINT` under the body), as a
    detector with a kind the report does not know would write it, isolated like the
    collision."""
    n = int(10 * SYN_RATE)
    t = np.arange(n) / SYN_RATE
    rng = np.random.default_rng(7)
    fe = rng.normal(0.0, 0.02, (n, 3))
    me = rng.normal(0.0, 0.001, (n, 3))
    fe[t < 1.0, 2] = -5.0
    fe[t >= 9.0, 2] = -5.0
    hit = (t >= 3.0) & (t < 3.1)
    fe[hit, 0] = -20.0
    gust = (t >= 6.0) & (t < 6.6)
    fe[gust, 1] = 1.5
    extra = (t >= 7.5) & (t < 7.9) if extra_kind else np.zeros(n, dtype=bool)
    fe[extra, 2] += 3.0
    t_ns = SYN_T0_NS + np.round(t * 1e9).astype(np.int64)
    est = EstimateTable(t, fe, me, t_ns, hit, hit | gust | extra, np.zeros(n, dtype=bool),
                        fe - np.median(fe, axis=0))
    rows: list[dict[str, object]] = [
        {"id": 1, "kind": "takeoff", "t_start": 1.0, "t_end": 1.0, "peak_force": 5.0},
        {"id": 2, "kind": "collision", "t_start": 3.0, "t_end": 3.4, "peak_force": 20.01,
         "point_x": SYN_EST_POINT[0], "point_y": SYN_EST_POINT[1], "point_z": SYN_EST_POINT[2],
         "plane_x": SYN_EST_PLANE[0], "plane_y": SYN_EST_PLANE[1], "plane_z": SYN_EST_PLANE[2],
         "normal_x": SYN_EST_NORMAL[0], "normal_y": SYN_EST_NORMAL[1],
         "normal_z": SYN_EST_NORMAL[2]},
        {"id": 3, "kind": "wind", "t_start": 6.0, "t_end": 6.6, "peak_force": 1.5},
        {"id": 4, "kind": "landing", "t_start": 9.0, "t_end": 9.0, "peak_force": 5.0},
    ]
    if extra_kind:
        rows.append({"id": 5, "kind": extra_kind, "t_start": 7.5, "t_end": 7.9,
                     "peak_force": 3.0, **dict(zip(("point_x", "point_y", "point_z"),
                                                   SYN_EXTRA_POINT, strict=True)),
                     "plane_x": 1.0, "plane_y": 0.0, "plane_z": -0.95,
                     "normal_x": 0.0, "normal_y": 0.0, "normal_z": -1.0})
    events = EventsTable.from_rows(rows)
    free = synthetic_free(t) & ~extra
    w = np.hstack([fe, me])[free]
    bias = BiasReport(w.mean(axis=0), w.std(axis=0), np.percentile(np.abs(w), 95, axis=0),
                      int(free.sum()), float(free.sum() / SYN_RATE))
    out = tmp_path / "synthetic_replay"
    log_dir = tmp_path / "log"
    log_dir.mkdir()
    (log_dir / "log.mcap").write_bytes(b"not read by the report")
    with Transaction() as tx:
        est.write(tx, out / "estimate.parquet")
        events.write(tx, out / "events.csv")
        isolated = ("collision", "contact", *((extra_kind,) if extra_kind else ()))
        synthetic_run(log_dir / "log.mcap", t, events, bias, isolated).write(
            tx, out / "run.json")
    truth = pd.DataFrame({"t": t, "t_ns": t_ns})
    for j, a in enumerate("xyz"):
        truth[f"fe_{a}"] = fe[:, j]
        truth[f"me_{a}"] = me[:, j]
    touching = (t >= SYN_TRUE_ONSET) & (t < 3.1)
    truth["contact"] = touching
    for j, a in enumerate("xyz"):
        truth[f"contact_point_{a}"] = np.where(touching, SYN_POINT[j], np.nan)
    for j, (a, nv) in enumerate(zip("xyz", (-1.0, 0.0, 0.0), strict=True)):
        truth[f"plane_n{a}"] = np.where(touching, nv, np.nan)
        truth[f"plane_p{a}"] = np.where(touching, (SYN_WALL_X, 0.0, 0.0)[j], np.nan)
    truth.to_parquet(log_dir / "truth.parquet", index=False)
    return out


ROTOR_K_T = 9.2e-6
"""Thrust constant of the made-up thrust-stand rotor, N/(rad/s)²."""


def write_rotor_stand(tmp_path: Path) -> Path:
    """The ``--report-data`` folder of a rotor-stand identification of one rotor on a thrust
    stand (a 40 s speed sweep written as an RCbenchmark-style CSV, T = k_T ω², Q = k_Q ω²)."""
    rng = np.random.default_rng(3)
    t = np.arange(0, 40, 0.01)
    w = 300 + 500 * (0.5 - 0.5 * np.cos(2 * np.pi * t / 8.0))
    thrust = ROTOR_K_T * w**2 + rng.normal(0, 0.02, t.size)
    torque = 1.34e-7 * w**2 + rng.normal(0, 0.002, t.size)
    rpm = w * 60 / (2 * np.pi)
    lines = ["Time (s),ESC signal (µs),Torque (N·m),Thrust (N),Motor Optical Speed (RPM)"]
    lines += [f"{a:.3f},1500,{q:.6f},{f:.5f},{r:.1f}"
              for a, q, f, r in zip(t, torque, thrust, rpm, strict=True)]
    csv = tmp_path / "stand.csv"
    csv.write_text("\n".join(lines) + "\n", encoding="utf-8")
    vehicle = vehicle_from_dict({
        "name": "stand", "mass": 0.1, "inertia": [1e-4, 1e-4, 1e-4],
        "rotors": [{"position": [0, 0, 0], "axis": [0, 0, -1], "spin": 1, "group": "main",
                    "diameter": 0.254}], "propulsion": {"main": {}}}, source="stand")
    out = tmp_path / "rotor_stand"
    identify([csv], vehicle, IdentifyOptions()).write_report_data(out)
    return out


@dataclass(frozen=True)
class DemoRun:
    """``wrenchid demo -o out`` run in ``cwd``: its exit status and what it printed."""

    cwd: Path
    code: int
    stdout: str
    stderr: str

    @property
    def out(self) -> Path:
        """The demo's output directory."""
        return self.cwd / "out"
