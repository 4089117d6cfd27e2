"""The regression corpus: hostile inputs that once cost wrenchid gigabytes, minutes or a
traceback, generated (not stored) from the bundled datasets, the seeds and the real logs.

Each :class:`Case` builds its inputs in a folder and names the command line that reads them
and the text the one error line must contain (the input's name). The cases follow the measured
failures: size claims of MCAP, ROS 1 and ROS 2 containers, compression bombs, a bit flip in a
real ULog, edge cases of the CSV and Parquet readers, deep and oversized JSON and YAML.
"""

from __future__ import annotations

import os
import sqlite3
import struct
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from bombs import (
    bag1_file,
    bz2_zeros,
    lz4_zeros,
    mcap_channel,
    mcap_chunk,
    mcap_file,
    mcap_schema,
    zstd_zeros,
)
from mcap.reader import make_reader
from mcap.writer import Writer as McapWriter
from rosbags.rosbag2 import Writer as Bag2Writer
from rosbags.rosbag2.writer import CompressionFormat, CompressionMode
from seeds import (
    ROOT,
    T0,
    ULOG_SAMPLE,
    VEHICLE,
    bag1_bytes,
    bag2_files,
    csv_bytes,
    imu_obj,
    mcap_bytes,
    replay_files,
    typestore,
)

from wrenchid.logs.ros_schemas import schema_text

__all__ = ["CASES", "Case"]

DATASETS = ROOT / "datasets"
GIB = 1 << 30


@dataclass(frozen=True)
class Case:
    """A hostile input: ``build(folder)`` writes it and returns the command line's arguments
    and the name the error line must carry."""

    name: str
    build: Callable[[Path], tuple[list[str], str]]
    needs_shared: bool = False


def _put(data: bytearray, offset: int, width: int, value: int) -> None:
    data[offset:offset + width] = value.to_bytes(width, "little")


def _records(data: bytes) -> list[tuple[int, int, int]]:
    """(position, opcode, content length) of every MCAP record."""
    out, pos = [], 8
    while pos + 9 <= len(data):
        op, length = struct.unpack_from("<BQ", data, pos)
        out.append((pos, op, length))
        if op == 2:
            break
        pos += 9 + length
    return out


def _chunk_index_field(data: bytes, name: str, k: int = 0) -> int:
    """Offset of a field of the k-th Chunk Index record (spec layout)."""
    pos = [p for p, op, _ in _records(data) if op == 8][k] + 9
    ml = struct.unpack_from("<I", data, pos + 32)[0]
    sl = struct.unpack_from("<I", data, pos + 44 + ml)[0]
    return {"offset": pos + 16, "length": pos + 24, "message_index_length": pos + 36 + ml,
            "uncompressed_size": pos + 56 + ml + sl}[name]


def _mcap_edit(name: str, value: int) -> Callable[[Path], tuple[list[str], str]]:
    def build(folder: Path) -> tuple[list[str], str]:
        p = folder / "log.mcap"
        data = bytearray((DATASETS / "multi_collision" / "log.mcap").read_bytes())
        _put(data, _chunk_index_field(data, name), 8, value)
        p.write_bytes(data)
        return ["inspect", str(p)], "log.mcap"
    return build


def _mcap_statistics_bitflip(folder: Path) -> tuple[list[str], str]:
    p = folder / "log.mcap"
    data = bytearray((DATASETS / "multi_collision" / "log.mcap").read_bytes())
    pos = next(p_ for p_, op, _ in _records(data) if op == 11) + 9
    first_count = pos + 48  # after the counts, times, map length and the first u16 id
    data[first_count + 5] ^= 0x01  # bit 40: a Ti messages (8 TiB of stamps)
    p.write_bytes(data)
    return ["inspect", str(p)], "log.mcap"


def _mcap_chunk_record_usize(folder: Path) -> tuple[list[str], str]:
    """The Chunk record itself claims 2^63 bytes, with no footer (read by scanning)."""
    p = folder / "log.mcap"
    data = bytearray((DATASETS / "multi_collision" / "log.mcap").read_bytes())
    pos = next(p_ for p_, op, _ in _records(data) if op == 6)
    _put(data, pos + 9 + 16, 8, 1 << 63)
    p.write_bytes(data[:-40])
    return ["inspect", str(p)], "log.mcap"


def _mcap_message_index_record_length(folder: Path) -> tuple[list[str], str]:
    p = folder / "log.mcap"
    data = bytearray((DATASETS / "multi_collision" / "log.mcap").read_bytes())
    pos = next(p_ for p_, op, _ in _records(data) if op == 7)
    _put(data, pos + 1, 8, (1 << 63) - 1)
    p.write_bytes(data)
    return ["inspect", str(p)], "log.mcap"


def _imu_schema_channel() -> list[bytes]:
    return [mcap_schema(1, "sensor_msgs/msg/Imu", schema_text("sensor_msgs/msg/Imu")),
            mcap_channel(1, 1, "/imu")]


def _good_chunk() -> bytes:
    """The first chunk of a small valid MCAP (zstd), as a record."""
    seed = mcap_bytes(40)
    pos, _, length = next(r for r in _records(seed) if r[1] == 6)
    return seed[pos:pos + 9 + length]


def _mcap_bomb(compression: str, *, summary: bool) -> Callable[[Path], tuple[list[str], str]]:
    def build(folder: Path) -> tuple[list[str], str]:
        p = folder / "bomb.mcap"
        if compression == "zstd":
            records, usize = zstd_zeros(3 * GIB), 3 * GIB
        else:
            records, usize = lz4_zeros(1280 << 20), 1280 << 20
        data = [*_imu_schema_channel(), _good_chunk(),
                mcap_chunk(compression, records, usize, T0)]
        p.write_bytes(mcap_file(data, summary=summary))
        return ["inspect", str(p)], "bomb.mcap"
    return build


def _bag1_bz2_bomb(indexed: bool) -> Callable[[Path], tuple[list[str], str]]:
    def build(folder: Path) -> tuple[list[str], str]:
        p = folder / "bomb.bag"
        p.write_bytes(bag1_file("/imu", "sensor_msgs/Imu", "", bz2_zeros(3 * GIB),
                                "bz2", 3 * GIB, indexed=indexed))
        return ["inspect", str(p)], "bomb.bag"
    return build


def _bag1_positions(which: str) -> Callable[[Path], tuple[list[str], str]]:
    """A valid bag whose header's index position or first chunk-info's chunk position is
    2^64 - 1."""
    def build(folder: Path) -> tuple[list[str], str]:
        p = folder / "far.bag"
        data = bytearray(bag1_bytes(folder, compression="lz4"))
        key = which.encode() + b"="
        at = bytes(data).find(key)
        _put(data, at + len(key), 8, (1 << 64) - 1)
        p.write_bytes(data)
        return ["inspect", str(p)], "far.bag"
    return build


def _bag2_files(folder: Path, storage: str = "sqlite3") -> Path:
    files = bag2_files(folder, storage)
    for rel, data in files.items():
        (folder / rel).parent.mkdir(parents=True, exist_ok=True)
        (folder / rel).write_bytes(data)
    return folder / "bag"


def _bag2_metadata(edit: Callable[[str], str]) -> Callable[[Path], tuple[list[str], str]]:
    def build(folder: Path) -> tuple[list[str], str]:
        bag = _bag2_files(folder)
        meta = bag / "metadata.yaml"
        meta.write_text(edit(meta.read_text()))
        return ["inspect", str(bag)], "bag"
    return build


def _relative_paths(value: str) -> Callable[[str], str]:
    def edit(text: str) -> str:
        lines = text.splitlines()
        k = next(i for i, ln in enumerate(lines) if "relative_file_paths:" in ln)
        indent = lines[k][:len(lines[k]) - len(lines[k].lstrip())]
        lines[k] = f"{indent}relative_file_paths: {value}"
        del lines[k + 1]  # the list item that followed
        return "\n".join(lines) + "\n"
    return edit


def _message_count(text: str) -> str:
    return text.replace("message_count: 40", f"message_count: {1 << 62}")


def _bag2_text_timestamp(folder: Path) -> tuple[list[str], str]:
    bag = _bag2_files(folder)
    db = next(bag.glob("*.db3"))
    con = sqlite3.connect(db)
    con.execute("UPDATE messages SET timestamp = 'soon' WHERE id = 3")
    con.commit()
    con.close()
    return ["inspect", str(bag)], "bag"


def _bag2_fifo(folder: Path) -> tuple[list[str], str]:
    bag = _bag2_files(folder)
    db = next(bag.glob("*.db3"))
    db.unlink()
    os.mkfifo(db)
    return ["inspect", str(bag)], "bag"


def _bag2_compressed(mode: str, damage: str) -> Callable[[Path], tuple[list[str], str]]:
    """A zstd-compressed ROS 2 bag (``file`` or ``message`` mode) with damaged data."""
    def build(folder: Path) -> tuple[list[str], str]:
        bag = folder / "bag"
        store = typestore(False)
        w = Bag2Writer(bag, version=9)
        w.set_compression(getattr(CompressionMode, mode.upper()), CompressionFormat.ZSTD)
        w.open()
        c = w.add_connection("/imu", "sensor_msgs/msg/Imu", typestore=store)
        for k in range(40):
            t = T0 + k * 1_000_000
            w.write(c, t, store.serialize_cdr(imu_obj(store, t, k, False),
                                              "sensor_msgs/msg/Imu"))
        w.close()
        if damage == "truncate":
            z = next(bag.glob("*.zstd"))
            z.write_bytes(z.read_bytes()[:len(z.read_bytes()) // 2])
        else:
            db = next(bag.glob("*.db3"))
            con = sqlite3.connect(db)
            con.execute("UPDATE messages SET data = X'28B52FFD00DEADBEEF' WHERE id = 5")
            con.commit()
            con.close()
        return ["inspect", str(bag)], "bag"
    return build


def _csv_wide_header(folder: Path) -> tuple[list[str], str]:
    p = folder / "wide.csv"
    cols = ",".join(f"c{k}" for k in range(100_000))
    p.write_text(f"t_ns,{cols}\n" + f"{T0}," + ",".join("1" for _ in range(100_000)) + "\n")
    return ["inspect", str(p)], "wide.csv"


def _csv_long_line(folder: Path) -> tuple[list[str], str]:
    """A header, then one line of 2 GiB: digits, then zeros (a sparse file: no disk is
    used)."""
    p = folder / "long.csv"
    with p.open("wb") as fh:
        fh.write(b"t_ns,imu.accel_x\n1," + b"7" * 200)
        fh.truncate(2 * GIB)
    return ["inspect", str(p)], "long.csv"


def _csv_huge_stamp(folder: Path) -> tuple[list[str], str]:
    p = folder / "stamp.csv"
    text = csv_bytes().decode().splitlines()
    first = text[1].split(",")
    first[0] = str(1 << 70)
    text[1] = ",".join(first)
    p.write_text("\n".join(text) + "\n")
    return ["inspect", str(p)], "stamp.csv"


def _imu_table(n: int = 30) -> dict[str, object]:
    return {"imu.accel_x": np.full(n, 0.1), "imu.accel_y": np.zeros(n),
            "imu.accel_z": np.full(n, -9.81), "imu.gyro_x": np.zeros(n),
            "imu.gyro_y": np.zeros(n), "imu.gyro_z": np.zeros(n)}


def _parquet_year_9999(folder: Path) -> tuple[list[str], str]:
    p = folder / "y9999.parquet"
    t = pa.array(np.arange(253_402_300_000, 253_402_300_030, dtype=np.int64),
                 type=pa.timestamp("s"))
    pq.write_table(pa.table({"t": t, **_imu_table()}), p)
    return ["inspect", str(p)], "y9999.parquet"


def _parquet_uint64(folder: Path) -> tuple[list[str], str]:
    p = folder / "u64.parquet"
    t = pa.array((1 << 63) + np.arange(30, dtype=np.uint64) * 2_000_000, type=pa.uint64())
    pq.write_table(pa.table({"t_ns": t, **_imu_table()}), p)
    return ["inspect", str(p)], "u64.parquet"


def _ulog_bitflip(command: str) -> Callable[[Path], tuple[list[str], str]]:
    """One flipped bit (bit 40: 12 days later) in the timestamp of a sensor_combined message
    in the middle of a real ULog."""
    def build(folder: Path) -> tuple[list[str], str]:
        p = folder / "flip.ulg"
        data = bytearray(ULOG_SAMPLE.read_bytes())
        pos, names, hits = 16, {}, []
        while pos + 3 <= len(data):
            size, kind = struct.unpack_from("<HB", data, pos)
            if kind == ord("A"):
                names[struct.unpack_from("<H", data, pos + 4)[0]] = bytes(
                    data[pos + 6:pos + 3 + size])
            elif kind == ord("D") and names.get(struct.unpack_from("<H", data, pos + 3)[0]) \
                    == b"sensor_combined":
                hits.append(pos)
            pos += 3 + size
        data[hits[len(hits) // 2] + 5 + 5] ^= 0x01  # header, msg_id, then the u64 timestamp
        p.write_bytes(data)
        if command == "inspect":
            return ["inspect", str(p)], "flip.ulg"
        return ["replay", str(p), "--vehicle", str(VEHICLE), "-o", str(folder / "out"),
                "--topic", "rotor_speed=actuator_outputs:output[0,1,2,3]"], "flip.ulg"
    return build


def _imu_stamp_ahead(log_time: bool) -> Callable[[Path], tuple[list[str], str]]:
    """The bundled takeoff-landing flight with one IMU header stamp (the middle message's)
    moved 10^5 s ahead, and with it the message's log time when ``log_time``: a grid laid
    across it would hold 10^8 samples."""
    def build(folder: Path) -> tuple[list[str], str]:
        return _imu_ahead(folder, log_time)
    return build


def _imu_ahead(folder: Path, log_time: bool) -> tuple[list[str], str]:
    p = folder / "ahead.mcap"
    src = DATASETS / "takeoff_landing"
    with (src / "log.mcap").open("rb") as fin, p.open("wb") as fout:
        reader = make_reader(fin)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        middle = summary.statistics.channel_message_counts[1] // 2
        w = McapWriter(fout)
        w.start()
        for sc in summary.schemas.values():
            w.register_schema(sc.name, sc.encoding, sc.data)
        for ch in summary.channels.values():
            w.register_channel(ch.topic, ch.message_encoding, ch.schema_id, ch.metadata)
        k = 0
        for _, ch, m in reader.iter_messages(log_time_order=False):
            data, t = bytearray(m.data), m.log_time
            if ch.topic == "/imu":
                if k == middle:  # CDR: 4 bytes of encapsulation, then header.stamp.sec
                    _put(data, 4, 4, int.from_bytes(data[4:8], "little") + 100_000)
                    t += 100_000 * 10**9 if log_time else 0
                k += 1
            w.add_message(ch.id, t, bytes(data), t if log_time else m.publish_time,
                          m.sequence)
        w.finish()
    return ["replay", str(p), "--vehicle", str(src / "vehicle.yaml"), "-o",
            str(folder / "out")], "ahead.mcap"


def _deep_result(name: str, text: str) -> Callable[[Path], tuple[list[str], str]]:
    """A result folder whose ``name`` (run.json, iss.json) holds ``text``: for run.json the
    other files of a replay, for iss.json that file alone."""
    def build(folder: Path) -> tuple[list[str], str]:
        out = folder / "out"
        out.mkdir()
        if name == "run.json":
            for k, v in replay_files().items():
                (out / k).write_bytes(v)
        (out / name).write_text(text)
        return ["report", str(out), "-o", str(folder / "report.html")], name
    return build


_DEEP = "[" * 100_000 + "]" * 100_000


def _yaml(text: str, command: str) -> Callable[[Path], tuple[list[str], str]]:
    def build(folder: Path) -> tuple[list[str], str]:
        p = folder / "bad.yaml"
        p.write_text(text)
        if command == "iss":
            return ["iss", str(p), "-o", str(folder / "out")], "bad.yaml"
        return ["replay", str(DATASETS / "takeoff_landing" / "log.mcap"), "--vehicle", str(p),
                "-o", str(folder / "out")], "bad.yaml"
    return build


_LAUGHS = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(98 + k)}: &{chr(98 + k)} [*{chr(97 + k)}, *{chr(97 + k)}, *{chr(97 + k)}, "
    f"*{chr(97 + k)}, *{chr(97 + k)}, *{chr(97 + k)}, *{chr(97 + k)}, *{chr(97 + k)}, "
    f"*{chr(97 + k)}]\n" for k in range(8))

CASES: list[Case] = [
    Case("mcap-chunk-index-usize-4GiB", _mcap_edit("uncompressed_size", 4 * GIB)),
    Case("mcap-chunk-index-usize-2^40", _mcap_edit("uncompressed_size", 1 << 40)),
    Case("mcap-chunk-index-usize-2^63", _mcap_edit("uncompressed_size", 1 << 63)),
    Case("mcap-chunk-index-length-2^40", _mcap_edit("length", 1 << 40)),
    Case("mcap-chunk-index-length-2^63", _mcap_edit("length", 1 << 63)),
    Case("mcap-message-index-length-2^40", _mcap_edit("message_index_length", 1 << 40)),
    Case("mcap-message-index-length-2^63", _mcap_edit("message_index_length", 1 << 63)),
    Case("mcap-chunk-offset-2^64-1", _mcap_edit("offset", (1 << 64) - 1)),
    Case("mcap-statistics-bit-flip", _mcap_statistics_bitflip),
    Case("mcap-chunk-record-usize-2^63", _mcap_chunk_record_usize),
    Case("mcap-message-index-record-length", _mcap_message_index_record_length),
    Case("mcap-zstd-bomb-indexed", _mcap_bomb("zstd", summary=True)),
    Case("mcap-zstd-bomb-scanned", _mcap_bomb("zstd", summary=False)),
    Case("mcap-lz4-bomb-indexed", _mcap_bomb("lz4", summary=True)),
    Case("mcap-lz4-bomb-scanned", _mcap_bomb("lz4", summary=False)),
    Case("bag1-bz2-bomb-indexed", _bag1_bz2_bomb(True)),
    Case("bag1-bz2-bomb-scanned", _bag1_bz2_bomb(False)),
    Case("bag1-index-pos-2^64-1", _bag1_positions("index_pos")),
    Case("bag1-chunk-pos-2^64-1", _bag1_positions("chunk_pos")),
    Case("bag2-relative-file-paths-5", _bag2_metadata(_relative_paths("5"))),
    Case("bag2-relative-file-paths-null", _bag2_metadata(_relative_paths("[null]"))),
    Case("bag2-message-count-2^62", _bag2_metadata(_message_count)),
    Case("bag2-text-timestamp", _bag2_text_timestamp),
    Case("bag2-fifo", _bag2_fifo),
    Case("bag2-corrupt-zstd-message", _bag2_compressed("message", "corrupt")),
    Case("bag2-truncated-db3-zstd", _bag2_compressed("file", "truncate")),
    Case("csv-100k-columns", _csv_wide_header),
    Case("csv-2GiB-line", _csv_long_line),
    Case("csv-t-ns-above-int64", _csv_huge_stamp),
    Case("parquet-timestamp-s-year-9999", _parquet_year_9999),
    Case("parquet-uint64-t-ns", _parquet_uint64),
    Case("mcap-imu-stamp-10^5-s-ahead", _imu_stamp_ahead(False)),
    Case("mcap-imu-stamp-and-log-time-10^5-s-ahead", _imu_stamp_ahead(True)),
    Case("ulog-timestamp-bit-flip-inspect", _ulog_bitflip("inspect"), needs_shared=True),
    Case("ulog-timestamp-bit-flip-replay", _ulog_bitflip("replay"), needs_shared=True),
    Case("run-json-100k-deep", _deep_result("run.json", _DEEP)),
    Case("iss-json-100k-deep", _deep_result("iss.json", _DEEP)),
    Case("yaml-billion-laughs", _yaml(_LAUGHS, "replay")),
    Case("yaml-billion-laughs-gains", _yaml(_LAUGHS, "iss")),
    Case("yaml-10k-deep-nesting", _yaml("a: " + "[" * 10_000 + "]" * 10_000 + "\n", "iss")),
    Case("yaml-5000-digit-int", _yaml("mass: " + "9" * 5000 + "\n", "replay")),
    Case("yaml-mass-1e12", _yaml(VEHICLE.read_text().replace("mass: 0.55", "mass: 1.0e12"),
                                 "replay")),
    Case("yaml-mass-1e308", _yaml(VEHICLE.read_text().replace("mass: 0.55", "mass: 1.0e308"),
                                  "replay")),
    Case("yaml-10^6-rotors", _yaml(VEHICLE.read_text().replace(
        "rotors:\n", "rotors:\n" + "  - {spin: 1}\n" * 1_000_000), "replay")),
    Case("yaml-65-rotors", _yaml(VEHICLE.read_text().replace(
        "rotors:\n", "rotors:\n" + "  - {position: [0.1, 0.0, 0.0], axis: [0, 0, -1], spin: 1, "
        "diameter: 0.2, group: main}\n" * 61), "replay")),
]
"""Every measured case, by name."""
