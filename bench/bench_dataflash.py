"""Speed of the ArduPilot DataFlash reader against pymavlink's DFReader, on one file in one run.

    .venv/bin/python bench/bench_dataflash.py [--minutes 60] [--source LOG.BIN]

A log of ``--minutes`` is written into a temporary directory from a real one (default
``../shared/data/rrc_fault_tolerant_control/good_prop_hover_1.BIN``, ArduCopter 4.1.3, 96 s):
its records as they are, then its timestamped data records again and again with ``TimeUS``
moved on by the log's length each time, so the message set, the definitions and the rates are
the real log's. On it are timed (seconds, best of three for wrenchid):

* wrenchid: ``wrenchid.logs.dataflash.read`` (scan, decode, streams, topics, metadata);
* its record walk alone, compiled, against the same walk as a plain Python loop;
* pymavlink: ``DFReader_binary(path)`` and ``recv_msg()`` until None (one pass).

Prints the sizes, the core count, MB/s and records/s, and the ratio pymavlink / wrenchid.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from wrenchid.logs.dataflash import read
from wrenchid.logs.wire import dataflash as wire
from wrenchid.recording import ReadOptions

ROOT = Path(__file__).resolve().parents[1]
SOURCE = ROOT.parent / "shared" / "data" / "rrc_fault_tolerant_control" / "good_prop_hover_1.BIN"
_SETUP = {"FMT", "FMTU", "UNIT", "MULT", "PARM"}
"""Messages written once at the start of a log, not repeated."""


def best(fn: Callable[[], object], repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def write_long_log(source: Path, out: Path, minutes: float) -> int:
    """``out``: ``source`` then its data records repeated with shifted TimeUS; the record
    count."""
    s = wire.scan(source)
    data = np.fromfile(source, dtype=np.uint8)
    offs, lens, stamped = [], [], []
    for name, rec in s.messages.items():
        offs.append(rec.offsets)
        lens.append(np.full(len(rec), rec.mtype.length))
        shift = name not in _SETUP and rec.mtype.columns[:1] == ("TimeUS",) and \
            rec.mtype.format[:1] == "Q"
        stamped.append(np.full(len(rec), shift))
    o, n, st = np.concatenate(offs), np.concatenate(lens), np.concatenate(stamped)
    order = np.argsort(o)
    o, n, st = o[order], n[order], st[order]
    t_all = np.concatenate([r.values("TimeUS").astype(np.int64) for k, r in s.messages.items()
                            if k not in _SETUP and r.has("TimeUS")])
    span = int(t_all.max() - t_all.min()) + 1000
    keep = st.astype(bool)
    idx = np.concatenate([np.arange(a, a + b) for a, b in zip(o[keep], n[keep], strict=True)])
    body = data[idx]
    starts = np.cumsum(np.concatenate([[0], n[keep][:-1]]))
    tpos = (starts + 3)[:, None] + np.arange(8)
    t0 = body[tpos].copy().view("<u8").ravel()
    reps = max(0, math.ceil(minutes * 60e6 / span) - 1)
    with out.open("wb") as fh:
        fh.write(data[: int(o[-1] + n[-1])].tobytes())
        for r in range(1, reps + 1):
            body[tpos] = (t0 + np.uint64(r * span)).view(np.uint8).reshape(-1, 8)
            fh.write(body.tobytes())
    return int(o.size + reps * keep.sum())


def python_walk(data: bytes) -> int:
    """The record walk as a plain Python loop (no resynchronisation bookkeeping)."""
    lengths = {128: 89}
    pos, n, count = 0, len(data), 0
    while pos + 3 <= n:
        if data[pos] == 0xA3 and data[pos + 1] == 0x95 and data[pos + 2] in lengths:
            size = lengths[data[pos + 2]]
            if pos + size > n:
                break
            if data[pos + 2] == 128:
                lengths[data[pos + 3]] = data[pos + 4]
            count += 1
            pos += size
        else:
            pos += 1
    return count


def pymavlink_loop(path: Path) -> int:
    from pymavlink import DFReader

    r = DFReader.DFReader_binary(str(path))
    count = 0
    while r.recv_msg() is not None:
        count += 1
    return count


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--source", type=Path, default=SOURCE)
    args = ap.parse_args()
    if not args.source.is_file():
        raise SystemExit(f"{args.source}: no such file (pass --source LOG.BIN)")
    print(f"cores: {os.cpu_count()}")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "long.bin"
        n_rec = write_long_log(args.source, path, args.minutes)
        mb = path.stat().st_size / 1e6
        opts = ReadOptions()
        rec = read(path, opts)  # compiles the kernels on a first run (cached after)
        print(f"log: {mb:.1f} MB, {n_rec} records, {rec.duration_s / 60:.1f} min, "
              f"{len(rec.topics)} topics, streams {', '.join(rec.streams)}")
        ours = best(lambda: read(path, opts))
        buf = np.fromfile(path, dtype=np.uint8)
        walk = best(lambda: wire._walk(buf, wire._SIZES))
        raw = path.read_bytes()
        t0 = time.perf_counter()
        n_py = python_walk(raw)
        py_walk = time.perf_counter() - t0
        t0 = time.perf_counter()
        n_ref = pymavlink_loop(path)
        ref = time.perf_counter() - t0
    print(f"wrenchid read:   {ours:7.3f} s  {mb / ours:7.1f} MB/s  {n_rec / ours / 1e6:6.2f} M "
          "records/s")
    print(f"  record walk:   {walk:7.3f} s compiled, {py_walk:.3f} s as a Python loop "
          f"({n_py} records)")
    print(f"pymavlink loop:  {ref:7.3f} s  {mb / ref:7.1f} MB/s  {n_ref / ref / 1e6:6.2f} M "
          f"records/s ({n_ref} messages)")
    print(f"ratio pymavlink / wrenchid: {ref / ours:.1f}x")


if __name__ == "__main__":
    main()
