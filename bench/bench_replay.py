"""End-to-end speed and memory of ``wrenchid replay`` and ``wrenchid report`` on a 1-hour log,
beside a baseline tree measured in the same run.

Usage::

    python bench/bench_replay.py --baseline /path/to/other/checkout [--repeats 3] [--seconds 3600]

The log is the hover MCAP of ``bench/bench_estimate.py`` (IMU 1 kHz with the onboard attitude,
rotor speeds 500 Hz, motion-capture pose 250 Hz; built once into ``--cache``). Each command runs
in a fresh interpreter (imports included) with ``PYTHONPATH`` set to this tree or to the
baseline's, the two alternating so that both see the same load; every output is written
(``estimate.parquet``, ``events.csv``, ``run.json``, ``results.mcap``; the report's HTML).
Printed per tree: the median and the spread of the wall times, the CPU time and the peak resident
memory of the process (``VmHWM``), and the ratio baseline / this tree of the medians. The
machine's core count and load average are printed with them: on a shared machine the absolute
times move with the load, the ratios much less.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_CHILD = (
    "import resource, sys, time\n"
    "t0 = time.perf_counter()\n"
    "from wrenchid.cli import main\n"
    "rc = main(sys.argv[1:])\n"
    "dt = time.perf_counter() - t0\n"
    "u = resource.getrusage(resource.RUSAGE_SELF)\n"
    "hwm = [int(x.split()[1]) for x in open('/proc/self/status') if x.startswith('VmHWM:')]\n"
    "import wrenchid\n"
    "print('BENCH', rc, dt, hwm[0] / 1024.0, u.ru_utime + u.ru_stime, wrenchid.__file__)\n"
)


def run(tree: Path, args: list[str]) -> tuple[float, float, float]:
    """Wall time (s), peak RSS (MB) and CPU time (s) of ``wrenchid ARGS`` with ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    res = subprocess.run([sys.executable, "-c", _CHILD, *args], capture_output=True,
                         text=True, cwd=tree, env=env, check=False)
    line = next((x for x in res.stdout.splitlines() if x.startswith("BENCH ")), None)
    if line is None or line.split()[1] != "0":
        raise SystemExit(f"wrenchid {' '.join(args)} failed in {tree}:\n{res.stderr[-2000:]}")
    _, _, dt, mem, cpu, where = line.split(maxsplit=5)
    if not Path(where).resolve().is_relative_to(tree):
        raise SystemExit(f"{tree}: the child imported wrenchid from {where}")
    return float(dt), float(mem), float(cpu)


def summary(name: str, runs: list[tuple[float, float, float]]) -> float:
    walls = [r[0] for r in runs]
    med = statistics.median(walls)
    print(f"    {name:9s} wall median {med:6.2f} s (min {min(walls):6.2f}, max "
          f"{max(walls):6.2f}), CPU {statistics.median(r[2] for r in runs):6.2f} s, peak RSS "
          f"{max(r[1] for r in runs):6.0f} MB")
    return med


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", type=Path, required=True,
                    help="another checkout of wrenchid (e.g. the main branch) to compare with")
    ap.add_argument("--seconds", type=float, default=3600.0, help="log length (s)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "wrenchid-bench",
                    help="where the log is kept between runs")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT / "bench"))
    from bench_estimate import build_mcap  # the same log as bench_estimate --replay

    log = args.cache / f"hover_{int(args.seconds)}s.mcap"
    if not log.exists():
        build_mcap(log, args.seconds)
    vehicle = log.with_suffix(".yaml")
    trees = {"this tree": ROOT, "baseline": args.baseline.resolve()}
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start; "
          f"log {log.name}, {log.stat().st_size / 1e6:.0f} MB")
    replay: dict[str, list[tuple[float, float, float]]] = {k: [] for k in trees}
    report: dict[str, list[tuple[float, float, float]]] = {k: [] for k in trees}
    with tempfile.TemporaryDirectory(prefix="bench-replay-") as tmp:
        for i in range(args.repeats):
            for name, tree in trees.items():
                out = Path(tmp) / f"{name.replace(' ', '_')}_{i}"
                replay[name].append(run(tree, ["replay", str(log), "-v", str(vehicle), "-o",
                                               str(out)]))
                report[name].append(run(tree, ["report", str(out), "-o",
                                               str(out / "report.html")]))
    for title, table in (("replay (all outputs, results.mcap included)", replay),
                         ("report of that replay", report)):
        print(f"{title}:")
        meds = {name: summary(name, runs) for name, runs in table.items()}
        print(f"    ratio baseline / this tree: {meds['baseline'] / meds['this tree']:.2f}x")
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
