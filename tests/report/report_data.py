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


def synthetic_run(log: Path, t: np.ndarray, events: EventsTable,
                  bias: BiasReport) -> RunRecord:
    """A run record for a hand-made replay of ``log`` over the times ``t``."""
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
                              IsolationSettings(("collision", "contact"), 0.5, 2.0, 0.5)),
        grid=GridRecord(SYN_RATE, int(t.size), float(t[0]), float(t[-1]), SYN_T0_NS),
        streams={},
        control_wrench=ControlRecord("rotor_speed", ("rotor_speed",), "speed"),
        thresholds=ThresholdsRecord(np.array([0.5, 0.5, 0.6]), 1.0, np.full(3, 0.05), 0.2,
                                    "butter", 2, 2.0),
        free_flight_bias=bias,
        events=recs,
        counts={k: int(sum(1 for e in recs if e.kind == k)) for k in
                ("collision", "contact", "wind", "takeoff", "landing")},
        packages={"wrenchid": "test"},
        warnings=(SYN_WARNING,),
    )


def synthetic_free(t: np.ndarray) -> np.ndarray:
    """In flight between take-off (1 s) and landing (9 s), 0.5 s away from the collision
    [3.0, 3.4] and the gust [6.0, 6.6]."""
    return (t > 1.0) & (t < 9.0) & ~((t >= 2.5) & (t <= 3.9)) & ~((t >= 5.5) & (t <= 7.1))


def write_synthetic_replay(tmp_path: Path) -> Path:
    """A 10 s replay: landed until a takeoff at 1 s, a wall collision at 3 s, a wind gust at
    6 s, landing at 9 s; a truth that touches the wall (x = 1.2 m, normal −x) from 3.000 s.
    The recorded free-flight bias is the mean, spread and 95th percentile of |·| of the
    estimate over :func:`synthetic_free`."""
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
    t_ns = SYN_T0_NS + np.round(t * 1e9).astype(np.int64)
    est = EstimateTable(t, fe, me, t_ns, hit, hit | gust, np.zeros(n, dtype=bool),
                        fe - np.median(fe, axis=0))
    events = EventsTable.from_rows([
        {"id": 1, "kind": "takeoff", "t_start": 1.0, "t_end": 1.0, "peak_force": 5.0},
        {"id": 2, "kind": "collision", "t_start": 3.0, "t_end": 3.4, "peak_force": 20.01,
         "point_x": SYN_EST_POINT[0], "point_y": SYN_EST_POINT[1], "point_z": SYN_EST_POINT[2],
         "plane_x": SYN_EST_PLANE[0], "plane_y": SYN_EST_PLANE[1], "plane_z": SYN_EST_PLANE[2],
         "normal_x": SYN_EST_NORMAL[0], "normal_y": SYN_EST_NORMAL[1],
         "normal_z": SYN_EST_NORMAL[2]},
        {"id": 3, "kind": "wind", "t_start": 6.0, "t_end": 6.6, "peak_force": 1.5},
        {"id": 4, "kind": "landing", "t_start": 9.0, "t_end": 9.0, "peak_force": 5.0},
    ])
    free = synthetic_free(t)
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
        synthetic_run(log_dir / "log.mcap", t, events, bias).write(tx, out / "run.json")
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
