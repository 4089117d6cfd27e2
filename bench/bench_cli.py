"""Start-up benchmark: how long the command line takes for the things a user types first.

Times, as separate processes (median of ``--repeat`` runs each, in one run):

- ``python -c pass``: the interpreter alone, the floor;
- importing every pipeline at once (``wrenchid.replay``, ``identify``, ``iss``, ``report``,
  ``export``, ``batch``): what each command would cost if the command line imported everything
  at start, the baseline;
- ``wrenchid --version`` and ``wrenchid -h``;
- ``wrenchid inspect`` of a small PX4 ULog (default: pyulog's 1.5 MB ``sample_px4_events.ulg``
  from the shared data folder; ``--ulog`` names another).

and prints each beside the baseline. Targets: ``--version`` under 0.3 s, ``inspect`` of a small
ULog under 1 s.

Usage: ``python bench/bench_cli.py [--repeat 5] [--ulog FILE]``
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_ULOG = ROOT.parent / "shared" / "data" / "pyulog" / "test" / "sample_px4_events.ulg"
EAGER = ("import wrenchid.replay, wrenchid.identify, wrenchid.iss, wrenchid.report, "
         "wrenchid.export, wrenchid.batch")


def _time(cmd: list[str], repeat: int) -> float:
    """Median wall time (s) of ``repeat`` runs of ``cmd``; a failing run stops the benchmark."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        done = subprocess.run(cmd, env=env, capture_output=True, check=False)
        times.append(time.perf_counter() - t0)
        if done.returncode != 0:
            sys.exit(f"bench_cli: {' '.join(cmd)} exited {done.returncode}:\n"
                     f"{done.stderr.decode(errors='replace')}")
    return statistics.median(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--ulog", type=Path, default=DEFAULT_ULOG)
    args = ap.parse_args()
    py = sys.executable
    cli = [py, "-m", "wrenchid"]
    print(f"{os.cpu_count()} cores, median of {args.repeat} runs each")
    floor = _time([py, "-c", "pass"], args.repeat)
    eager = _time([py, "-c", EAGER], args.repeat)
    print(f"  python -c pass                    {floor:6.3f} s")
    print(f"  import every pipeline (baseline)  {eager:6.3f} s")
    rows = [("wrenchid --version", [*cli, "--version"], 0.3), ("wrenchid -h", [*cli, "-h"], None)]
    if args.ulog.is_file():
        rows.append((f"wrenchid inspect {args.ulog.name}", [*cli, "inspect", str(args.ulog)], 1.0))
    else:
        print(f"  (no ULog at {args.ulog}: inspect not measured)")
    for label, cmd, target in rows:
        t = _time(cmd, args.repeat)
        met = "met" if target is not None and t < target else "MISSED"
        goal = "" if target is None else f"  target < {target} s: {met}"
        print(f"  {label:<33} {t:6.3f} s  ({eager / t:4.1f}x faster than the baseline){goal}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
