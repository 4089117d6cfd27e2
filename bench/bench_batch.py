"""Throughput of ``wrenchid batch``: logs per minute and MB/s of logs with 1 and 2 workers.

The logs: ``--distinct`` simulated flights of ``--minutes`` each (hover with nominal and worn
propellers, wind and a wall, take-off / collisions / landing), written once as MCAP into
``--cache`` (outside the repository) and reused by later runs; the batch reads ``--logs`` paths
that are hard links to them (copies where links are not possible), so every log is a full
file of its own path and the batch replays each one completely. Each worker count replays all
of them into a fresh directory (``force``); the 1-worker run is the baseline of the scaling
ratio, measured in the same run. Last, an unchanged re-run shows the cost of the skip check.

    .venv/bin/python bench/bench_batch.py                 # 100 logs of 5 minutes
    .venv/bin/python bench/bench_batch.py --logs 20 --minutes 1
    .venv/bin/python bench/bench_batch.py --baseline /tmp/old     # old tree measured first

Each batch runs in a fresh process (``PYTHONPATH`` naming the tree measured). With
``--baseline SRC`` (a source tree holding an older ``wrenchid/``, e.g. from ``git archive``),
each worker count is measured with the baseline first and then this tree, one right after the
other, and the speed-up is their ratio: on a machine shared with other work the two see about
the same load, which absolute figures measured at different times do not.

The cache holds about 65 MB per 5-minute flight and, per worker count, the batch outputs
(about 24 MB per 5-minute log). The page cache is warm after the first pass (the files are read
again by every run), so MB/s is replay throughput, not disk throughput.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

FLIGHTS = (
    ("hover", 1.00, {}),
    ("wind-wall", 1.00, {}),
    ("hover", 0.95, {}),
    ("multi-collision", 1.00, {}),
)
START_NS = 1_700_000_000 * 10**9
DAY_NS = 86_400 * 10**9


def _vehicle_file(cache: Path) -> Path:
    from wrenchid.sim.writers import READ_TOPICS
    from wrenchid.vehicle import load_vehicle

    path = cache / "hummingbird.yaml"
    if not path.exists():
        base = Path(__file__).resolve().parents[1] / "datasets" / "vehicles" / "hummingbird.yaml"
        v = load_vehicle(base)
        replace(v, topics={**dict(v.topics), **READ_TOPICS}, source=None).save(path)
    return path


def _simulate(cache: Path, index: int, minutes: float) -> Path:
    """One distinct flight (cached), stamped ``index`` days after START_NS."""
    from wrenchid.sim.runner import START_NS as SIM_START
    from wrenchid.sim.runner import simulate
    from wrenchid.sim.scenarios import build
    from wrenchid.sim.truth import sensor_streams
    from wrenchid.sim.writers import write_log
    from wrenchid.vehicle import load_vehicle

    name, factor, options = FLIGHTS[index % len(FLIGHTS)]
    d = cache / f"flight{index:02d}-{name}-{minutes:g}min"
    log = d / "log.mcap"
    if log.is_file():
        return log
    nominal = load_vehicle(_vehicle_file(cache))
    true = nominal
    for group, prop in nominal.propulsion.items():
        if prop.k_t is not None and factor != 1.0:
            true = true.with_propulsion(group, k_t=prop.k_t * factor)
    sc = replace(build(name, true, duration=minutes * 60.0, **options), nominal=nominal)
    t0 = time.perf_counter()
    result = simulate(sc, seed=index)
    shift = START_NS + index * DAY_NS - SIM_START
    streams = {k: replace(s, t_ns=s.t_ns + shift) for k, s in sensor_streams(result).items()}
    d.mkdir(parents=True, exist_ok=True)
    path = write_log(d, "mcap", streams)
    print(f"  simulated {name} ({minutes:g} min, k_T x{factor:g}) in "
          f"{time.perf_counter() - t0:.0f} s: {path.stat().st_size / 1e6:.0f} MB", flush=True)
    return path


def _links(cache: Path, sources: list[Path], n: int) -> Path:
    """``n`` log paths, hard links to the distinct flights in turn."""
    d = cache / f"logs-{n}"
    if d.exists():
        shutil.rmtree(d)
    for i in range(n):
        src = sources[i % len(sources)]
        dst = d / f"flight-{i:03d}" / "log.mcap"
        dst.parent.mkdir(parents=True)
        try:
            os.link(src, dst)
        except OSError:
            shutil.copy2(src, dst)
    return d


_CHILD = """
import json, sys, time
import wrenchid
from wrenchid.batch import run_batch
t0 = time.perf_counter()
res = run_batch([sys.argv[1]], sys.argv[2], sys.argv[3], jobs=int(sys.argv[4]), force=True)
secs = time.perf_counter() - t0
print(json.dumps({"seconds": secs, "tree": wrenchid.__file__, "ok": res.n_ok,
                  "failed": res.n_failed, "failures": res.failures.head(3).to_dict("records")}))
"""


def _measure(src: Path, logs: Path, vehicle: Path, out: Path, workers: int) -> dict[str, object]:
    """One batch of every log (``force``) into a fresh ``out``, in a fresh process that imports
    wrenchid from ``src``."""
    if out.exists():
        shutil.rmtree(out)
    env = {**os.environ, "PYTHONPATH": str(src)}
    # -P: the working directory is not put before PYTHONPATH (run from a checkout, ``-c``
    # would otherwise import the wrenchid there, whatever ``src`` says)
    done = subprocess.run([sys.executable, "-P", "-c", _CHILD, str(logs), str(vehicle), str(out),
                           str(workers)], env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"batch with {src} failed:\n{done.stderr[-2000:]}")
    result: dict[str, object] = json.loads(done.stdout.strip().splitlines()[-1])
    if Path(str(result["tree"])).resolve().parents[1] != src.resolve():
        raise SystemExit(f"the batch meant for {src} imported {result['tree']}")
    return result


def _line(label: str, n: int, mb: float, r: dict[str, object]) -> str:
    secs = float(r["seconds"])  # type: ignore[arg-type]
    return (f"{label}: {secs:7.1f} s  {n / secs * 60:7.1f} logs/min  {mb / secs:6.1f} MB/s  "
            f"({r['ok']} ok, {r['failed']} failed)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", type=int, default=100)
    ap.add_argument("--minutes", type=float, default=5.0)
    ap.add_argument("--distinct", type=int, default=len(FLIGHTS))
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    ap.add_argument("--cache", type=Path, default=Path("/tmp/wrenchid-bench-batch"))
    ap.add_argument("--repeat", type=int, default=1,
                    help="measure each worker count this many times (baseline and this tree "
                    "alternating); the medians are reported")
    ap.add_argument("--baseline", type=Path, default=None, metavar="SRC",
                    help="a source tree (holding wrenchid/) to measure first, for the ratio")
    args = ap.parse_args()

    from wrenchid.batch import run_batch
    from wrenchid.batch.runner import default_jobs

    cache: Path = args.cache
    cache.mkdir(parents=True, exist_ok=True)
    print(f"machine: {os.cpu_count()} cores ({default_jobs()} usable), load average "
          f"{', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    print(f"generating {args.distinct} distinct flights of {args.minutes:g} min into {cache} "
          "(cached)", flush=True)
    sources = [_simulate(cache, i, args.minutes) for i in range(args.distinct)]
    vehicle = _vehicle_file(cache)
    logs = _links(cache, sources, args.logs)
    total_mb = sum(sources[i % len(sources)].stat().st_size for i in range(args.logs)) / 1e6
    print(f"batch: {args.logs} logs, {total_mb:.0f} MB in all", flush=True)

    here = Path(__file__).resolve().parents[1]
    results: dict[int, float] = {}
    for w in (int(x) for x in args.workers.split(",")):
        out = cache / f"out-{w}"
        label = f"{w} worker{'s' if w > 1 else ' '}"
        ratios = []
        times = []
        for k in range(args.repeat):
            tag = f" #{k + 1}" if args.repeat > 1 else ""
            if args.baseline is not None:
                base = _measure(args.baseline, logs, vehicle, out, w)
                print(_line(f"{label}, baseline{tag}", args.logs, total_mb, base), flush=True)
            r = _measure(here, logs, vehicle, out, w)
            times.append(float(r["seconds"]))  # type: ignore[arg-type]
            print(_line(f"{label}{', this tree' if args.baseline else ''}{tag}", args.logs,
                        total_mb, r), flush=True)
            if r["failed"]:
                print(json.dumps(r["failures"], indent=1))
            if args.baseline is not None:
                ratios.append(float(base["seconds"]) / times[-1])  # type: ignore[arg-type]
                print(f"  speed-up over the baseline with {label.strip()}: {ratios[-1]:.2f}x",
                      flush=True)
        results[w] = statistics.median(times)
        if len(ratios) > 1:
            print(f"  median speed-up with {label.strip()} over {len(ratios)} pairs: "
                  f"{statistics.median(ratios):.2f}x (range {min(ratios):.2f}-"
                  f"{max(ratios):.2f}x)", flush=True)
    if 1 in results:
        for w, secs in results.items():
            if w != 1:
                print(f"scaling {w} vs 1 worker: {results[1] / secs:.2f}x "
                      f"(ideal {w:.0f}x on {w} free cores; the machine's other load counts)")
    last = max(results)
    for attempt in ("first, with the imports", "again"):
        t0 = time.perf_counter()
        again = run_batch([logs], vehicle, cache / f"out-{last}", jobs=last)
        print(f"unchanged re-run ({attempt}): {time.perf_counter() - t0:.2f} s for "
              f"{args.logs} logs ({len(again.skipped)} skipped, {len(again.replayed)} replayed)")
    print(f"load average at the end: {', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
