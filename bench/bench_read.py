"""Read benchmark: wrenchid's MCAP reader against per-message decoding with mcap-ros2-support.

Writes an MCAP file (zstd chunks of 1 MiB, the mcap writer's defaults) holding one hour of a
1 kHz ``sensor_msgs/msg/Imu`` topic and a 500 Hz ``actuator_msgs/msg/Actuators`` topic with four
rotor speeds, then in the same run times

(a) ``wrenchid.logs.open_log`` on the whole file: every message decoded into the ``imu``,
    ``attitude`` and ``rotor_speed`` streams, frames converted, stamps checked;
(b) per-message decoding of the same file with ``mcap.reader`` and
    ``mcap_ros2.decoder.DecoderFactory`` on a prefix (``--baseline-s`` seconds of the log),

and prints IMU messages per second for both and their ratio. Peak memory of (a) is measured in a
child process (growth of the peak resident set, and tracemalloc's peak of traced allocations)
and compared with the size of the decoded arrays.

The payloads are serialised here with numpy (the CDR layout written out by hand) and checked
byte for byte against mcap_ros2's own encoder before the file is written.

Usage: ``python bench/bench_read.py [--minutes 60] [--baseline-s 60] [--keep FILE]``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

IMU_HZ = 1000
ROTOR_HZ = 500
T0_NS = 1_700_000_000_000_000_000
FRAME_ID = b"imu_link\x00"  # 9 bytes with the NUL
ROTOR_FRAME = b"base_link\x00"


def imu_payloads(n: int, rng: np.random.Generator) -> tuple[np.ndarray, bytes, int]:
    """CDR payloads of n Imu messages; returns (stamps ns, concatenated bytes, size each)."""
    # body offsets (after the 4-byte encapsulation header): sec 0, nanosec 4, len 8,
    # frame_id 12..21, orientation at 24 (8-aligned), covariances of 9 doubles after each vector
    dt = np.dtype({
        "names": ["enc", "sec", "nanosec", "len", "frame", "q", "qcov", "w", "wcov", "a", "acov"],
        "formats": ["<u4", "<i4", "<u4", "<u4", "S9", ("<f8", 4), ("<f8", 9), ("<f8", 3),
                    ("<f8", 9), ("<f8", 3), ("<f8", 9)],
        "offsets": [0, 4, 8, 12, 16, 28, 60, 132, 156, 228, 252],
        "itemsize": 324,
    })
    t = T0_NS + np.arange(n, dtype=np.int64) * (1_000_000_000 // IMU_HZ)
    rec = np.zeros(n, dtype=dt)
    rec["enc"] = 0x00000100  # bytes 00 01 00 00: CDR little-endian
    rec["sec"] = t // 1_000_000_000
    rec["nanosec"] = t % 1_000_000_000
    rec["len"] = len(FRAME_ID)
    rec["frame"] = FRAME_ID
    yaw = np.cumsum(rng.normal(0, 1e-3, n))
    rec["q"][:, 2] = np.sin(yaw / 2)  # (x, y, z, w) about z
    rec["q"][:, 3] = np.cos(yaw / 2)
    rec["w"] = rng.normal(0, 0.05, (n, 3))
    rec["a"] = rng.normal(0, 0.2, (n, 3)) + np.array([0.0, 0.0, 9.81])
    rec["qcov"][:, 0] = rec["wcov"][:, 0] = rec["acov"][:, 0] = 1e-4
    return t, rec.tobytes(), dt.itemsize


def rotor_payloads(n: int, rng: np.random.Generator) -> tuple[np.ndarray, bytes, int]:
    """CDR payloads of n actuator_msgs/Actuators with 4 velocities."""
    # body: sec 0, nanosec 4, len 8, frame 12..22, position[] count at 24 (0), velocity[] count
    # at 28 (4), velocities at 32 (8-aligned) .. 64, normalized[] count at 64 (0): 68 bytes
    dt = np.dtype({
        "names": ["enc", "sec", "nanosec", "len", "frame", "npos", "nvel", "vel", "nnorm"],
        "formats": ["<u4", "<i4", "<u4", "<u4", "S10", "<u4", "<u4", ("<f8", 4), "<u4"],
        "offsets": [0, 4, 8, 12, 16, 28, 32, 36, 68],
        "itemsize": 72,
    })
    t = T0_NS + np.arange(n, dtype=np.int64) * (1_000_000_000 // ROTOR_HZ) + 300_000
    rec = np.zeros(n, dtype=dt)
    rec["enc"] = 0x00000100
    rec["sec"] = t // 1_000_000_000
    rec["nanosec"] = t % 1_000_000_000
    rec["len"] = len(ROTOR_FRAME)
    rec["frame"] = ROTOR_FRAME
    rec["nvel"] = 4
    rec["vel"] = 600.0 + rng.normal(0, 20.0, (n, 4))
    return t, rec.tobytes(), dt.itemsize


def imu_payloads_ros1(n: int, rng: np.random.Generator) -> tuple[np.ndarray, bytes, int]:
    """ROS 1 (packed) payloads of n sensor_msgs/Imu messages."""
    frame = FRAME_ID[:-1]  # no NUL in ROS 1
    names = ["seq", "secs", "nsecs", "len", "frame", "q", "qcov", "w", "wcov", "a", "acov"]
    formats = ["<u4", "<u4", "<u4", "<u4", f"S{len(frame)}", ("<f8", 4), ("<f8", 9),
               ("<f8", 3), ("<f8", 9), ("<f8", 3), ("<f8", 9)]
    dt = np.dtype({"names": names, "formats": formats})  # packed: no alignment in ROS 1
    t = T0_NS + np.arange(n, dtype=np.int64) * (1_000_000_000 // IMU_HZ)
    rec = np.zeros(n, dtype=dt)
    rec["seq"] = np.arange(n)
    rec["secs"] = t // 1_000_000_000
    rec["nsecs"] = t % 1_000_000_000
    rec["len"] = len(frame)
    rec["frame"] = frame
    rec["q"][:, 3] = 1.0
    rec["w"] = rng.normal(0, 0.05, (n, 3))
    rec["a"] = rng.normal(0, 0.2, (n, 3)) + np.array([0.0, 0.0, 9.81])
    return t, rec.tobytes(), dt.itemsize


def _bag_benchmarks(minutes: float, tmp: Path) -> None:
    """ROS 1 and ROS 2 (sqlite3) bags of Imu messages: wrenchid against rosbags decoding
    each message with its type store."""
    from rosbags.rosbag1 import Reader as Bag1Reader
    from rosbags.rosbag1 import Writer as Bag1Writer
    from rosbags.rosbag2 import Reader as Bag2Reader
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Bag2Writer
    from rosbags.typesys import Stores, get_typestore

    from wrenchid.logs import open_log

    rng = np.random.default_rng(2)
    n = int(minutes * 60 * IMU_HZ)
    typ = "sensor_msgs/msg/Imu"
    for kind in ("ROS 1 bag", "ROS 2 bag (sqlite3)"):
        ros1 = kind.startswith("ROS 1")
        store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
        t, payloads, size = imu_payloads_ros1(n, rng) if ros1 else imu_payloads(n, rng)
        first = payloads[:size]
        msg = store.deserialize_ros1(first, typ) if ros1 else store.deserialize_cdr(first, typ)
        again = store.serialize_ros1(msg, typ) if ros1 else store.serialize_cdr(msg, typ)
        if bytes(again) != first:
            raise SystemExit(f"the hand-written payload of the {kind} differs from rosbags'")
        path = tmp / ("bench.bag" if ros1 else "bench_bag2")
        w = Bag1Writer(path) if ros1 else Bag2Writer(path, version=9,
                                                        storage_plugin=StoragePlugin.SQLITE3)
        w.open()
        conn = w.add_connection("/imu/data", typ, typestore=store)
        tl = t.tolist()
        for i in range(n):
            w.write(conn, tl[i], payloads[i * size:(i + 1) * size])
        w.close()
        best = float("inf")
        for _ in range(2):
            t0 = time.perf_counter()
            got = len(open_log(path).stream("imu"))
            best = min(best, time.perf_counter() - t0)
        limit = min(n, 60 * IMU_HZ)
        reader = Bag1Reader(path) if ros1 else Bag2Reader(path)
        with reader:
            t0 = time.perf_counter()
            k = 0
            for c, _, raw in reader.messages():
                m = store.deserialize_ros1(raw, c.msgtype) if ros1 else \
                    store.deserialize_cdr(raw, c.msgtype)
                _ = m.linear_acceleration.x
                k += 1
                if k >= limit:
                    break
            base = time.perf_counter() - t0
        print(f"{kind}, {n} Imu messages: wrenchid {best:.2f} s = {got / best:,.0f} messages/s; "
              f"rosbags reader + deserialize per message (first {k}): {k / base:,.0f} "
              f"messages/s; ratio {got / best / (k / base):.1f}x")


def _check_against_mcap_ros2(imu: bytes, rotor: bytes) -> None:
    from mcap_ros2._dynamic import serialize_dynamic

    from wrenchid.logs.ros_schemas import schema_text
    from wrenchid.logs.wire.cdr import MessageDecoder
    from wrenchid.logs.wire.msgdef import parse_schema

    for name, payload in (("sensor_msgs/msg/Imu", imu), ("actuator_msgs/msg/Actuators", rotor)):
        text = schema_text(name)
        msg = MessageDecoder(parse_schema(name, text, "ros2"), "cdr").decode(payload, 4)
        ref = serialize_dynamic(name, text)[name](_plain(msg))
        if ref != payload:
            raise SystemExit(f"the hand-written CDR of {name} differs from mcap_ros2's encoding")


def _plain(v: object) -> object:
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, np.ndarray):
        return v.tolist()
    return v


def write_file(path: Path, minutes: float) -> tuple[int, int]:
    from mcap.writer import Writer

    from wrenchid.logs.ros_schemas import schema_text

    rng = np.random.default_rng(1)
    n_imu = int(minutes * 60 * IMU_HZ)
    n_rot = int(minutes * 60 * ROTOR_HZ)
    t_imu, imu, s_imu = imu_payloads(n_imu, rng)
    t_rot, rot, s_rot = rotor_payloads(n_rot, rng)
    _check_against_mcap_ros2(imu[:s_imu], rot[:s_rot])
    with path.open("wb") as fh:
        w = Writer(fh)
        w.start(profile="ros2", library="wrenchid bench")
        sid_imu = w.register_schema("sensor_msgs/msg/Imu", "ros2msg",
                                    schema_text("sensor_msgs/msg/Imu").encode())
        sid_rot = w.register_schema("actuator_msgs/msg/Actuators", "ros2msg",
                                    schema_text("actuator_msgs/msg/Actuators").encode())
        c_imu = w.register_channel("/imu/data", "cdr", sid_imu)
        c_rot = w.register_channel("/motor_speed", "cdr", sid_rot)
        ratio = IMU_HZ // ROTOR_HZ
        ti, tr = t_imu.tolist(), t_rot.tolist()
        for i in range(n_imu):
            w.add_message(c_imu, ti[i], imu[i * s_imu:(i + 1) * s_imu], ti[i], i)
            if i % ratio == ratio - 1 and i // ratio < n_rot:
                j = i // ratio
                w.add_message(c_rot, tr[j], rot[j * s_rot:(j + 1) * s_rot], tr[j], j)
        w.finish()
    return n_imu, n_rot


def time_wrenchid(path: Path, repeats: int) -> tuple[float, float, int]:
    """Best wall time, the CPU time (both threads) of that run, IMU messages."""
    from wrenchid.logs import open_log

    best, cpu = float("inf"), 0.0
    n = 0
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        rec = open_log(path)
        wall = time.perf_counter() - t
        if wall < best:
            best, cpu = wall, time.process_time() - c
        n = len(rec.stream("imu"))
        del rec
    return best, cpu, n


def time_baseline(path: Path, seconds: float) -> tuple[float, int]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    stop = T0_NS + int(seconds * 1e9)
    n_imu = 0
    with path.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        t = time.perf_counter()
        for _, channel, _, decoded in reader.iter_decoded_messages(ending_before=stop):
            if channel.topic == "/imu/data":
                n_imu += 1
                _ = decoded.linear_acceleration.x
        dt = time.perf_counter() - t
    return dt, n_imu


_CHILD = r"""
import json, sys, tracemalloc
from wrenchid.logs import open_log
import numpy, wrenchid.logs.mcap, wrenchid.logs.wire.cdr  # imports before the baseline
def status_kib(key):
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(key):
                return int(line.split()[1])
    return 0
def rss_kib():
    return status_kib("VmRSS:")
path, mode = sys.argv[1], sys.argv[2]
before = rss_kib()
if mode == "tracemalloc":
    tracemalloc.start()
rec = open_log(path)
decoded = sum(s.t_ns.nbytes + s.values.nbytes for s in rec.streams.values())
out = {"decoded": decoded, "rss_before_kib": before,
       # VmHWM is this process's own high-water mark; ru_maxrss would include the RSS the
       # parent had when it forked this child (Linux carries it across exec)
       "rss_peak_kib": status_kib("VmHWM:"),
       "streams": {k: len(s) for k, s in rec.streams.items()}}
if mode == "tracemalloc":
    out["traced_peak"] = tracemalloc.get_traced_memory()[1]
print(json.dumps(out))
"""


def memory(path: Path, mode: str) -> dict[str, int]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(Path(__file__).resolve().parents[1]) + os.pathsep + env.get(
        "PYTHONPATH", "")
    out = subprocess.run([sys.executable, "-c", _CHILD, str(path), mode], check=True,
                         capture_output=True, text=True, env=env)
    result: dict[str, int] = json.loads(out.stdout)
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=60.0, help="length of the log (minutes)")
    ap.add_argument("--baseline-s", type=float, default=60.0,
                    help="seconds of the log decoded by the per-message baseline")
    ap.add_argument("--repeats", type=int, default=3, help="runs of wrenchid's reader (best)")
    ap.add_argument("--keep", type=Path, default=None,
                    help="write the MCAP here and keep it (reused when it exists)")
    ap.add_argument("--bags", type=float, default=5.0,
                    help="minutes of 1 kHz Imu in the ROS 1 / ROS 2 bag benchmarks (0: skip)")
    args = ap.parse_args()
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

    tmp = None
    if args.keep is not None:
        path = args.keep
    else:
        tmp = tempfile.TemporaryDirectory()
        path = Path(tmp.name) / "bench.mcap"
    try:
        if not path.exists():
            t = time.perf_counter()
            n_imu, n_rot = write_file(path, args.minutes)
            print(f"wrote {path}: {n_imu} Imu + {n_rot} Actuators messages, "
                  f"{path.stat().st_size / 1e6:.1f} MB, in {time.perf_counter() - t:.1f} s")
        else:
            print(f"reusing {path} ({path.stat().st_size / 1e6:.1f} MB)")
        cores = os.cpu_count()
        print(f"machine: {cores} cores (os.cpu_count), Python {sys.version.split()[0]}, "
              f"numpy {np.__version__}")

        load = os.getloadavg()[0]
        dt_w, cpu_w, n_w = time_wrenchid(path, args.repeats)
        rate_w = n_w / dt_w
        print(f"(a) wrenchid open_log, whole file: {dt_w:.2f} s, {n_w} IMU messages, "
              f"{rate_w:,.0f} IMU messages/s (CPU {cpu_w:.2f} s over both threads; "
              f"load average {load:.1f} when starting)")

        dt_b, n_b = time_baseline(path, args.baseline_s)
        rate_b = n_b / dt_b
        print(f"(b) mcap + mcap_ros2 DecoderFactory, first {args.baseline_s:g} s of the log: "
              f"{dt_b:.2f} s, {n_b} IMU messages, {rate_b:,.0f} IMU messages/s")
        print(f"ratio (a)/(b): {rate_w / rate_b:.1f}x")

        mem = memory(path, "rss")
        traced = memory(path, "tracemalloc")
        dec = mem["decoded"]
        grow = (mem["rss_peak_kib"] - mem["rss_before_kib"]) * 1024
        print(f"decoded arrays: {dec / 1e6:.0f} MB ({mem['streams']})")
        print(f"peak RSS growth during the read: {grow / 1e6:.0f} MB = {grow / dec:.2f}x the "
              "decoded arrays")
        print(f"tracemalloc peak of traced allocations: {traced['traced_peak'] / 1e6:.0f} MB = "
              f"{traced['traced_peak'] / dec:.2f}x the decoded arrays")
        if args.bags > 0:
            with tempfile.TemporaryDirectory() as bag_dir:
                _bag_benchmarks(args.bags, Path(bag_dir))
    finally:
        if tmp is not None:
            tmp.cleanup()


if __name__ == "__main__":
    main()
