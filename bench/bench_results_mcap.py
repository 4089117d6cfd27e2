"""Size and write time of ``results.mcap`` against ``estimate.parquet`` of the same replay.

Usage::

    python bench/bench_results_mcap.py              # bundled multi-collision + 1 hour at 500 Hz
    python bench/bench_results_mcap.py --hours 0.25

Two replays, each written into a fresh temporary directory (best of ``--repeat`` runs):

* the bundled multi-collision flight (``datasets/multi_collision``, 31 s at 500 Hz), replayed
  here;
* a generated 1-hour replay at 500 Hz: estimator-like force and torque (a slow drift plus
  first-order filtered noise), a high-pass signal, attitude and position random walks and
  one collision a minute (with located contacts), built directly as the arrays the two files
  are written from, so only writing is timed.

For each it prints the sizes and write times of ``estimate.parquet`` (the baseline, measured in
the same run) and ``results.mcap``, and their ratios; and, for the generated replay, the
``mcap`` library's ``Writer`` (one ``add_message`` call per message) on the first
``--writer-minutes`` of the same messages, scaled to the hour, against this writer.
"""

from __future__ import annotations

import argparse
import io
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.signal import lfilter

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from wrenchid.fileio import Transaction  # noqa: E402
from wrenchid.outputs import EstimateTable, ResultsMcap, write_replay  # noqa: E402
from wrenchid.outputs.mcap_write import McapTopic  # noqa: E402
from wrenchid.outputs.results_mcap import EventMarkers  # noqa: E402

RATE = 500.0
T0_NS = 1_700_000_000 * 10**9


def generated(hours: float, seed: int = 3) -> tuple[EstimateTable, ResultsMcap]:
    """The two files' content for a generated replay of ``hours`` at 500 Hz."""
    rng = np.random.default_rng(seed)
    n = round(hours * 3600 * RATE)
    t = np.arange(n) / RATE
    t_ns = T0_NS + np.round(t * 1e9).astype(np.int64)

    def smooth(scale: float, k: int, pole: float = 0.9) -> np.ndarray:
        return lfilter([1 - pole], [1, -pole], rng.normal(scale=scale, size=(n, k)), axis=0)

    force = smooth(0.05, 3) + 0.02 * np.sin(2 * np.pi * t / 60)[:, None]
    torque = smooth(0.002, 3)
    hp = smooth(0.03, 3, 0.5)
    flags = np.zeros((n, 5), dtype=bool)
    flags[:, 3:] = True
    events = []
    for k, start in enumerate(range(int(30 * RATE), n - int(RATE), int(60 * RATE))):
        end = start + int(0.5 * RATE)
        force[start:end, 0] -= 20.0 * np.hanning(end - start)
        flags[start:end, :3] = True
        events.append(EventMarkers(k + 1, "collision", int(t_ns[start]), int(t_ns[end]), 20.0,
                                   np.array([0.27, 0.0, 0.03]), np.array([-1.0, 0.0, 0.0]),
                                   np.array([1.0, 2.0, -1.5]), np.array([-1.0, 0.0, 0.0])))
    att = np.zeros((n, 4))
    att[:, 0] = 1.0
    att[:, 1:] = np.cumsum(rng.normal(scale=1e-4, size=(n, 3)), axis=0) % 0.2
    att /= np.linalg.norm(att, axis=1, keepdims=True)
    pos = np.cumsum(rng.normal(scale=1e-3, size=(n, 3)), axis=0)
    ones = np.ones(n, dtype=bool)
    table = EstimateTable(t, force, torque, t_ns, flags[:, 0], flags[:, 1], flags[:, 2], hp)
    return table, ResultsMcap(t_ns, force, torque, hp, flags, att, ones, pos, ones,
                              tuple(events))


def timed(fn: object, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()  # type: ignore[operator]
        best = min(best, time.perf_counter() - t0)
    return best


def compare(label: str, table: EstimateTable, results: ResultsMcap, repeat: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        pq, mc = Path(tmp) / "estimate.parquet", Path(tmp) / "results.mcap"

        def write_table() -> None:
            with Transaction() as tx:
                table.write(tx, pq)

        def write_mcap() -> None:
            with Transaction() as tx:
                results.write(tx, mc)

        t_pq, t_mc = timed(write_table, repeat), timed(write_mcap, repeat)
        s_pq, s_mc = os.path.getsize(pq), os.path.getsize(mc)
    n = len(results)
    print(f"{label}: {n} samples ({n / RATE:.0f} s at {RATE:g} Hz), "
          f"{sum(len(t.log_time) for t in results.topics())} messages")
    print(f"  estimate.parquet  {s_pq / 1e6:9.2f} MB  {t_pq:7.2f} s")
    print(f"  results.mcap      {s_mc / 1e6:9.2f} MB  {t_mc:7.2f} s")
    print(f"  ratio mcap/parquet: size {s_mc / s_pq:.2f} x, write time {t_mc / t_pq:.2f} x; "
          f"{s_mc / n:.0f} bytes and {t_mc / n * 1e6:.2f} us per sample")


def library_writer(topics: list[McapTopic], minutes: float) -> tuple[float, int]:
    """The ``mcap`` Writer on the messages of the first ``minutes``: (seconds, messages)."""
    from mcap.writer import CompressionType, Writer

    end = topics[0].log_time[0] + minutes * 60e9
    msgs = []
    for i, tp in enumerate(topics):
        rows = np.flatnonzero(tp.log_time < end)
        data = tp.payload(rows)
        blobs = [bytes(r) for r in data] if isinstance(data, np.ndarray) else list(data)
        msgs += [(int(tp.log_time[r]), i, int(r), b) for r, b in zip(rows, blobs, strict=True)]
    msgs.sort(key=lambda m: (m[0], m[1]))
    t0 = time.perf_counter()
    w = Writer(io.BytesIO(), compression=CompressionType.ZSTD)
    w.start(profile="ros2", library="bench")
    ids = [w.register_channel(tp.topic, "cdr",
                              w.register_schema(tp.schema_name, "ros2msg", tp.schema.encode()))
           for tp in topics]
    for stamp, i, r, data in msgs:
        w.add_message(ids[i], stamp, data, stamp, r)
    w.finish()  # type: ignore[no-untyped-call]
    return time.perf_counter() - t0, len(msgs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--writer-minutes", type=float, default=2.0)
    args = ap.parse_args()
    print(f"cores: {os.cpu_count()}")
    from wrenchid.outputs import ReplayOutputs
    from wrenchid.replay import run_replay
    from wrenchid.vehicle import load_vehicle

    data = ROOT / "datasets" / "multi_collision"
    result = run_replay(data / "log.mcap", load_vehicle(data / "vehicle.yaml"))
    out = ReplayOutputs.from_result(result, mcap=True)
    assert out.mcap is not None
    compare("multi-collision replay", out.estimate, out.mcap, max(args.repeat, 3))
    with tempfile.TemporaryDirectory() as tmp:  # the replay's own write, all four files
        t = timed(lambda: write_replay(result, Path(tmp)), 3)
        print(f"  write_replay (all four files): {t:.3f} s")
    table, results = generated(args.hours)
    compare(f"generated {args.hours:g}-hour replay", table, results, args.repeat)
    t_lib, m = library_writer(results.topics(), args.writer_minutes)
    scale = args.hours * 60 / args.writer_minutes
    t_ours = timed(lambda: results.write_to(io.BytesIO()), 1)
    print(f"  mcap library Writer, {m} messages of {args.writer_minutes:g} min: {t_lib:.2f} s "
          f"({t_lib / m * 1e6:.1f} us per message), {t_lib * scale:.0f} s for the whole replay "
          f"by scale: {t_lib * scale / t_ours:.1f} x this writer's {t_ours:.1f} s in memory")


if __name__ == "__main__":
    main()
