"""Speed of ``wrenchid identify`` against the cost of reading the same logs, in one run.

    .venv/bin/python bench/bench_identify.py [--repeat 3]

Prints, for the bundled stand and excitation logs, the time to read and align them (the
baseline), the time of the identification after reading, their ratio, and how many times faster
than real time the whole job runs. The machine's core count is printed with the results.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from wrenchid.align import align  # noqa: E402
from wrenchid.identify.api import IdentifyOptions, identify_recordings  # noqa: E402
from wrenchid.logs import open_log  # noqa: E402
from wrenchid.recording import ReadOptions  # noqa: E402
from wrenchid.vehicle import load_vehicle  # noqa: E402

CASES = (
    ("stand (F/T, 16 s)", ["datasets/stand/log.mcap"]),
    ("flight (excitation, 12 s)", ["datasets/excitation/log.mcap"]),
    ("stand + flight", ["datasets/stand/log.mcap", "datasets/excitation/log.mcap"]),
)


def _best(fn: object, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()  # type: ignore[operator]
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    vehicle = load_vehicle(ROOT / "datasets" / "vehicles" / "coaxial_hexacopter.yaml")
    opts = IdentifyOptions(topics=("rotor_current=/motor_current:current",))
    read = replace(ReadOptions.build(vehicle, opts.topics), n_rotors=None)
    print(f"cores: {os.cpu_count()}")
    print(f"{'case':28s} {'read+align s':>12s} {'identify s':>11s} {'ratio':>7s} "
          f"{'x real time':>11s}")
    for name, logs in CASES:
        paths = [ROOT / p for p in logs]
        recs = [open_log(p, read) for p in paths]
        duration = sum(r.duration_s for r in recs)

        def read_align(paths: list[Path] = paths) -> None:
            for p in paths:
                align(open_log(p, read))

        def run(recs: list[object] = recs) -> None:  # type: ignore[assignment]
            identify_recordings(recs, vehicle, opts)  # type: ignore[arg-type]

        base = _best(read_align, args.repeat)
        work = _best(run, args.repeat)
        print(f"{name:28s} {base:12.3f} {work:11.3f} {work / base:7.2f} "
              f"{duration / (base + work):11.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
