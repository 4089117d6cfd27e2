"""Small valid logs of every format, written by the field's own writers (mcap_ros2, rosbags,
pyarrow) or by the test writer of DataFlash, and where their length fields are.

Each seed is a few kB so that a mutated copy reads in well under a second; :func:`length_fields`
lists the (offset, width) of the size and count fields of a file, found by walking its records
with the format's published layout (not with wrenchid's readers), for the size-field edits.
"""

from __future__ import annotations

import functools
import io
import math
import shutil
import struct
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from _dataflash_writer import DataFlashWriter
from mcap.writer import CompressionType
from mcap_ros2.writer import Writer as McapRos2Writer
from rosbags.rosbag1 import Writer as Bag1Writer
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Bag2Writer
from rosbags.typesys import Stores, get_typestore

from wrenchid.cli import main
from wrenchid.logs.ros_schemas import schema_text

T0 = 1_700_000_000_000_000_000
MS = 1_000_000
ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared" / "data"
ULOG_SMALL = SHARED / "robologs-px4-actions" / "actions" / "ulog_to_csv" / "test" / "input" / \
    "test.ulg"
ULOG_SAMPLE = SHARED / "pyulog" / "test" / "sample.ulg"
VEHICLE = ROOT / "datasets" / "vehicles" / "hummingbird.yaml"
GAINS = ROOT / "datasets" / "gains" / "hummingbird_impedance.yaml"

Field = tuple[int, int]
"""(byte offset, width in bytes) of a little-endian unsigned length or count field."""


@dataclass(frozen=True)
class Seed:
    """A valid input: its files (relative name -> bytes), the input the command reads (a
    relative file or folder name), the command (``{in}`` stands for the input's path, ``{dir}``
    for the case folder) and where the length fields of a file are."""

    name: str
    files: dict[str, bytes]
    argv: tuple[str, ...]
    main: str
    fields: Callable[[bytes], list[Field]] | None = None

    def write(self, folder: Path) -> list[str]:
        """Write the files under ``folder``; returns the command line."""
        for rel, data in self.files.items():
            p = folder / rel
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(data)
        return [a.replace("{in}", str(folder / self.main)).replace("{dir}", str(folder))
                for a in self.argv]


# -- ROS messages ----------------------------------------------------------------------------


def _imu_dict(t: int, k: int) -> dict[str, object]:
    st = {"sec": t // 10**9, "nanosec": t % 10**9}
    return {"header": {"stamp": st, "frame_id": "imu"},
            "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(k / 50), "w": math.cos(k / 50)},
            "orientation_covariance": [0.0] * 9,
            "angular_velocity": {"x": 0.01 * k, "y": 0.0, "z": -0.02},
            "angular_velocity_covariance": [0.0] * 9,
            "linear_acceleration": {"x": 0.1, "y": -0.2, "z": 9.81},
            "linear_acceleration_covariance": [0.0] * 9}


def mcap_bytes(n: int = 40, compression: str = "zstd", chunk_size: int = 1024,
               topic: str = "/imu") -> bytes:
    """An MCAP of ``n`` sensor_msgs/Imu messages at 1 kHz in chunks of ``chunk_size`` bytes."""
    fh = io.BytesIO()
    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
            "none": CompressionType.NONE}[compression]
    w = McapRos2Writer(fh, chunk_size=chunk_size, compression=comp)
    sid = w.register_msgdef("sensor_msgs/msg/Imu", schema_text("sensor_msgs/msg/Imu"))
    for k in range(n):
        t = T0 + k * MS
        w.write_message(topic, sid, _imu_dict(t, k), log_time=t + 1000, publish_time=t)
    w.finish()
    return fh.getvalue()


def typestore(ros1: bool) -> Any:
    return get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)


def imu_obj(store: Any, t: int, k: int, ros1: bool) -> Any:
    T = store.types
    stamp = T["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9)
    header = T["std_msgs/msg/Header"](seq=k, stamp=stamp, frame_id="imu") if ros1 else \
        T["std_msgs/msg/Header"](stamp=stamp, frame_id="imu")
    v = T["geometry_msgs/msg/Vector3"]
    z9 = np.zeros(9)
    return T["sensor_msgs/msg/Imu"](
        header=header, orientation=T["geometry_msgs/msg/Quaternion"](0.0, 0.0, 0.0, 1.0),
        orientation_covariance=z9, angular_velocity=v(x=0.01 * k, y=0.0, z=-0.02),
        angular_velocity_covariance=z9, linear_acceleration=v(x=0.1, y=-0.2, z=9.81),
        linear_acceleration_covariance=z9)


def bag1_bytes(folder: Path, n: int = 40, compression: str = "none", chunk: int = 2000) -> bytes:
    """A ROS 1 bag of ``n`` sensor_msgs/Imu messages (rosbags' writer)."""
    path = folder / "seed.bag"
    path.unlink(missing_ok=True)
    store = typestore(True)
    w = Bag1Writer(path)
    if compression != "none":
        w.set_compression(getattr(Bag1Writer.CompressionFormat, compression.upper()))
    w.chunk_threshold = chunk
    w.open()
    c = w.add_connection("/imu", "sensor_msgs/msg/Imu", typestore=store)
    for k in range(n):
        t = T0 + k * MS
        w.write(c, t, store.serialize_ros1(imu_obj(store, t, k, True), "sensor_msgs/msg/Imu"))
    w.close()
    data = path.read_bytes()
    path.unlink()
    return data


def bag2_files(folder: Path, storage: str, n: int = 40) -> dict[str, bytes]:
    """A ROS 2 bag directory (``sqlite3`` or ``mcap`` storage) of ``n`` Imu messages."""
    path = folder / f"seed_{storage}"
    shutil.rmtree(path, ignore_errors=True)
    store = typestore(False)
    plugin = StoragePlugin.SQLITE3 if storage == "sqlite3" else StoragePlugin.MCAP
    w = Bag2Writer(path, version=9, storage_plugin=plugin)
    w.open()
    c = w.add_connection("/imu", "sensor_msgs/msg/Imu", typestore=store)
    for k in range(n):
        t = T0 + k * MS
        w.write(c, t, store.serialize_cdr(imu_obj(store, t, k, False), "sensor_msgs/msg/Imu"))
    w.close()
    out = {f"bag/{p.name}": p.read_bytes() for p in sorted(path.iterdir())}
    shutil.rmtree(path)
    return out


# -- tables ----------------------------------------------------------------------------------


def csv_bytes(n: int = 30) -> bytes:
    """The wrenchid CSV layout: imu and rotor speeds."""
    lines = ["t_ns,imu.accel_x,imu.accel_y,imu.accel_z,imu.gyro_x,imu.gyro_y,imu.gyro_z,"
             "rotor_speed.w0,rotor_speed.w1,rotor_speed.w2,rotor_speed.w3"]
    for k in range(n):
        lines.append(f"{T0 + k * 2 * MS},0.1,-0.2,-9.81,0.01,0.0,{k * 0.001:.3f},"
                     "500,501,499,500.5")
    return ("\n".join(lines) + "\n").encode()


def parquet_bytes(folder: Path, n: int = 30) -> bytes:
    """The wrenchid layout in a parquet file (uint64-free: int64 t_ns)."""
    t = T0 + np.arange(n, dtype=np.int64) * 2 * MS
    cols = {"t_ns": t, "imu.accel_x": np.full(n, 0.1), "imu.accel_y": np.full(n, -0.2),
            "imu.accel_z": np.full(n, -9.81), "imu.gyro_x": np.full(n, 0.01),
            "imu.gyro_y": np.zeros(n), "imu.gyro_z": np.linspace(0, 0.1, n)}
    path = folder / "seed.parquet"
    pq.write_table(pa.table(cols), path)
    data = path.read_bytes()
    path.unlink()
    return data


def dataflash_bytes(n: int = 30) -> bytes:
    """A DataFlash log with FMT, PARM, MSG and IMU records."""
    w = DataFlashWriter()
    w.fmt(128, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns")
    w.fmt(150, "PARM", "QNf", "TimeUS,Name,Value")
    w.fmt(151, "MSG", "QZ", "TimeUS,Message")
    w.fmt(160, "IMU", "QBffffffIIfBBHH",
          "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,EG,EA,T,GH,AH,GHz,AHz")
    w.write("PARM", 1000, "FRAME_CLASS", 1.0)
    w.write("MSG", 1000, "ArduCopter V4.5.0")
    for k in range(n):
        w.write("IMU", 10_000 + k * 2500, 0, 0.01, 0.0, -0.02, 0.1, -0.2, -9.81, 0, 0, 25.0,
                1, 1, 400, 400)
    return w.data()


@functools.cache
def replay_files() -> dict[str, bytes]:
    """The files a replay writes (the bundled takeoff_landing flight, replayed once)."""
    with tempfile.TemporaryDirectory() as d:
        ds = ROOT / "datasets" / "takeoff_landing"
        assert main(["replay", str(ds / "log.mcap"), "--vehicle", str(ds / "vehicle.yaml"),
                     "-o", d]) == 0
        return {p.name: p.read_bytes() for p in sorted(Path(d).iterdir())}


# -- length fields, from each format's layout ------------------------------------------------


def mcap_fields(data: bytes) -> list[Field]:
    """Record lengths of every record; in Chunk, Chunk Index, Message Index and Statistics
    records their size, offset and count fields (https://mcap.dev/spec)."""
    out: list[Field] = []
    pos = 8
    while pos + 9 <= len(data):
        op, length = struct.unpack_from("<BQ", data, pos)
        out.append((pos + 1, 8))
        c = pos + 9
        if op == 6:  # Chunk: start, end, uncompressed size, crc, compression, records length
            out += [(c + 16, 8), (c + 28, 4)]
            sl = struct.unpack_from("<I", data, c + 28)[0]
            out.append((c + 32 + sl, 8))
        elif op == 7:  # Message Index: channel, array byte length, (time, offset) pairs
            out.append((c + 2, 4))
            out += [(c + 6 + 16 * k + 8, 8) for k in range(min(4, max(0, (length - 6) // 16)))]
        elif op == 8:  # Chunk Index
            out += [(c + 16, 8), (c + 24, 8), (c + 32, 4)]
            ml = struct.unpack_from("<I", data, c + 32)[0]
            out += [(c + 36 + ml, 8), (c + 44 + ml, 4)]
            sl = struct.unpack_from("<I", data, c + 44 + ml)[0]
            out += [(c + 48 + ml + sl, 8), (c + 56 + ml + sl, 8)]
        elif op == 11:  # Statistics: message count ... channel counts map
            out += [(c, 8), (c + 8, 2), (c + 10, 4), (c + 22, 4), (c + 42, 4), (c + 48, 8)]
        elif op in (3, 4):  # Schema / Channel: the strings' lengths
            out.append((c + 2 if op == 3 else c + 4, 4))
        elif op == 2:  # Footer: summary start, summary offset start
            out += [(c, 8), (c + 8, 8)]
        if length > len(data):
            break
        pos += 9 + length
    return [f for f in out if f[0] + f[1] <= len(data)]


def bag1_fields(data: bytes) -> list[Field]:
    """Header and data lengths of every record, each header field's length, and the values of
    the fields that are sizes, counts or positions (index_pos, chunk_pos, size, count...)."""
    out: list[Field] = []
    pos = data.find(b"\n") + 1
    sizes = {b"index_pos": 8, b"chunk_pos": 8, b"size": 4, b"count": 4, b"conn_count": 4,
             b"chunk_count": 4, b"ver": 4}
    while pos + 8 <= len(data):
        hl = struct.unpack_from("<I", data, pos)[0]
        out.append((pos, 4))
        h = pos + 4
        if h + hl + 4 > len(data):
            break
        p = h
        while p + 4 <= h + hl:
            fl = struct.unpack_from("<I", data, p)[0]
            out.append((p, 4))
            body = data[p + 4:p + 4 + fl]
            name, eq, _ = body.partition(b"=")
            if eq and name in sizes and fl - len(name) - 1 == sizes[name]:
                out.append((p + 4 + len(name) + 1, sizes[name]))
            p += 4 + fl
        out.append((h + hl, 4))
        dl = struct.unpack_from("<I", data, h + hl)[0]
        pos = h + hl + 4 + dl
    return [f for f in out if f[0] + f[1] <= len(data)]


def ulog_fields(data: bytes) -> list[Field]:
    """The u16 size of every message header after the 16-byte file header."""
    out: list[Field] = []
    pos = 16
    while pos + 3 <= len(data) and len(out) < 4000:
        out.append((pos, 2))
        pos += 3 + struct.unpack_from("<H", data, pos)[0]
    return out


def dataflash_fields(data: bytes) -> list[Field]:
    """The Length byte of every FMT record (``A3 95 80 type length ...``)."""
    out: list[Field] = []
    pos = data.find(b"\xa3\x95\x80")
    while pos >= 0:
        out.append((pos + 4, 1))
        pos = data.find(b"\xa3\x95\x80", pos + 1)
    return out


def parquet_fields(data: bytes) -> list[Field]:
    """The footer length (the u32 before the closing ``PAR1``)."""
    return [(len(data) - 8, 4)] if len(data) >= 12 else []


def sqlite_fields(data: bytes) -> list[Field]:
    """The database header's page size, page count and freelist fields (big-endian, edited as
    bytes like any other field)."""
    return [(16, 2), (28, 4), (32, 4), (36, 4), (56, 4)] if len(data) >= 100 else []
