"""Drag fit and calibrated thresholds on the real Crazyflie flights (docs/replay.md tables).

Usage::

    python bench/calibrate_crazyflie.py [--data ../shared/data] [--latency-imu 0.0]

The three nominal flights of the nanodrone-sysid-benchmark (Crazyflie 2.1 Brushless, motion
capture, no contact) with the published model (datasets/vehicles/crazyflie21_brushless.yaml):

* the events of each flight replayed as is (published model, automatic thresholds);
* calibrated on each flight in turn: the drag coefficients, the residual spread of f̂_e before
  and after the drag model on the held-out quarter, and the events of the other flights
  replayed with the calibrated file at default settings;
* calibrated on two flights, the third replayed.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from wrenchid.calibrate import CalibrateOptions, calibrate  # noqa: E402
from wrenchid.replay import ReplayOptions, run_replay  # noqa: E402
from wrenchid.vehicle import Vehicle, load_vehicle  # noqa: E402

FLIGHTS = ("square", "random1", "multisine")


def _events(log: Path, vehicle: Vehicle, opts: ReplayOptions) -> str:
    res = run_replay(log, vehicle, opts)
    counts = Counter(e.kind for e in res.detection.events)
    return ", ".join(f"{n} {k}" for k, n in sorted(counts.items())) or "none"


def _mn(values: list[float]) -> str:
    return ", ".join(f"{1000 * v:.1f}" for v in values)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--latency-imu", type=float, default=0.0,
                    help="replay and calibrate with --latency imu=SECONDS")
    args = ap.parse_args()
    folder = args.data / "nanodrone-sysid-benchmark" / "processed" / "train"
    if not folder.is_dir():
        sys.exit(f"{folder}: the nanodrone-sysid-benchmark flights are not there")
    logs = {f: folder / f"{f}_20251017_run1.parquet" for f in FLIGHTS}
    veh = load_vehicle(ROOT / "datasets" / "vehicles" / "crazyflie21_brushless.yaml")
    ropts = ReplayOptions(latency=(("imu", args.latency_imu),) if args.latency_imu else ())
    print("published model, automatic thresholds:")
    for f in FLIGHTS:
        print(f"  {f}: {_events(logs[f], veh, ropts)}")
    print("\n| calibrated on | written | held-out residual std before (mN) | after (mN) | "
          "variance removed | replayed |")
    print("|---|---|---|---|---|---|")
    sets = [(f,) for f in FLIGHTS] + [tuple(x for x in FLIGHTS if x != f) for f in FLIGHTS]
    for cal in sets:
        res = calibrate([logs[f] for f in cal], veh, CalibrateOptions(replay=ropts))
        written = ", ".join(f"{c.name} {c.written:.3g}" for c in res.coefficients
                            if c.written is not None) or "none"
        s = res.spread["holdout"]
        removed = ", ".join(f"{x:.0%}" for x in res.removed_fraction("holdout"))
        others = "; ".join(f"{f}: {_events(logs[f], res.vehicle, ropts)}" for f in FLIGHTS
                           if f not in cal)
        print(f"| {' + '.join(cal)} | {written} | {_mn(s['before'])} | {_mn(s['after'])} | "
              f"{removed} | {others} |")
        det = res.vehicle.detector
        assert det is not None and det.f_c is not None
        print(f"|  | f_c [{_mn(list(np.asarray(det.f_c)))}] mN, f_k {1000 * (det.f_k or 0):.1f}"
              f" mN ({', '.join(res.thresholds['f_c_from'])}) | | | | |")


if __name__ == "__main__":
    main()
