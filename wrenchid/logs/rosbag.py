"""ROS 1 bags and ROS 2 bags, decoded column-wise.

ROS 1 (``.bag``, format 2.0): the records, the index and the messages of each connection are
read by :func:`~wrenchid.logs.wire.rosbag1.read_bag1_records` (the index with numpy, rosbags'
reader when that fails, a record scan when the index is unusable; chunks decompressed ahead by
a worker thread); the payloads are decoded by :class:`~wrenchid.logs.wire.cdr.BulkDecoder` in
the ROS 1 wire format. This module turns each connection into a topic of a
:class:`~wrenchid.logs.ros_topics.RosAssembler` and reports the damage as Issues (errors in
strict mode).

ROS 2 (a directory with ``metadata.yaml``): rosbags reads the metadata, the connections and
the message definitions. With ``mcap`` storage the MCAP files are read by
:mod:`wrenchid.logs.mcap`; with uncompressed ``sqlite3`` storage the ``messages`` table is read
per topic in batches; otherwise (compressed bags) rosbags yields each message's CDR bytes.
Either way the payloads are decoded in batches. For bags that store no definitions, the
standard types come from rosbags' type store.
"""
from __future__ import annotations

import logging
import sqlite3
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.errors import ReaderError

from wrenchid.errors import LogError
from wrenchid.logs.mcap import read_into
from wrenchid.logs.ros_topics import RosAssembler, TopicPlan
from wrenchid.logs.wire.msgdef import MsgRegistry, builtin_definition, parse_schema
from wrenchid.logs.wire.rosbag1 import read_bag1_records
from wrenchid.logs.wire.sink import MessageSink
from wrenchid.recording import ReadOptions, Recording
from wrenchid.yamlfile import read_yaml

__all__ = ["read_bag1", "read_bag2"]

log = logging.getLogger(__name__)

_BATCH = 20_000  # ROS 2 messages decoded per batch


def _registry(msgtype: str, text: str, dialect: str, where: str
              ) -> tuple[MsgRegistry | None, str | None]:
    if not text.strip():
        text = builtin_definition(msgtype, "ros1" if dialect == "ros1" else "ros2") or ""
        if not text.strip():
            return None, f"the bag holds no definition of {msgtype} and it is not a standard type"
    try:
        return parse_schema(msgtype, text, "ros1" if dialect == "ros1" else "ros2",
                            where=where), None
    except LogError as err:
        return None, str(err).removeprefix(f"{where}: ")


# --------------------------------------------------------------------------------------------
# ROS 1


class _Connections:
    """The connections of a ROS 1 bag as topics of an assembler (a
    :class:`~wrenchid.logs.wire.rosbag1.Bag1Handler`)."""

    def __init__(self, path: Path, asm: RosAssembler) -> None:
        self.path = path
        self.asm = asm

    def connection(self, cid: int, topic: str, msgtype: str, definition: str) -> MessageSink:
        reg, note = _registry(msgtype, definition, "ros1", f"{self.path}: topic {topic}")
        return self.asm.add_topic(topic, msgtype, "ros1", reg, note)

    def report(self, kind: str, message: str) -> None:
        if self.asm.options.strict:
            raise LogError(message + " (strict mode)")
        self.asm.issue(kind, "", message)
        log.warning(message)


def read_bag1(path: Path, options: ReadOptions) -> Recording:
    """Read a ROS 1 bag (format 2.0).

    Args:
        path: the ``.bag`` file.
        options: stream overrides, frame convention, wanted streams.

    Returns:
        The Recording; ``metadata`` holds ``chunks`` and ``indexed``.

    Raises:
        LogError: not a bag, no readable chunk, bad override, (strict mode) a damaged bag.
    """
    p = Path(path)
    asm = RosAssembler(p, "bag1", options)
    contents = read_bag1_records(p, _Connections(p, asm))
    asm.metadata.update(chunks=contents.chunks, indexed=contents.indexed)
    return asm.finish()


# --------------------------------------------------------------------------------------------
# ROS 2


def _bag2_metadata(path: Path) -> dict[str, Any]:
    meta_path = path / "metadata.yaml"
    doc = read_yaml(meta_path, LogError, "the ROS 2 bag metadata")
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise LogError(f"{meta_path}: expected a rosbag2_bagfile_information mapping, "
                       f"got {type(info).__name__}")
    return info


def read_bag2(path: Path, options: ReadOptions) -> Recording:
    """Read a ROS 2 bag directory (``sqlite3`` or ``mcap`` storage).

    Args:
        path: the bag directory (with ``metadata.yaml``), or a directory holding one ``.db3``.
        options: stream overrides, frame convention, wanted streams.

    Returns:
        The Recording; ``metadata`` holds ``storage``, ``ros_distro`` and ``files``.

    Raises:
        LogError: unreadable bag, bad override, (strict mode) damaged storage.
    """
    p = Path(path)
    asm = RosAssembler(p, "bag2", options)
    if not (p / "metadata.yaml").is_file():
        dbs = sorted(p.glob("*.db3")) if p.is_dir() else ([p] if p.suffix == ".db3" else [])
        if len(dbs) != 1:
            raise LogError(f"{p}: expected a ROS 2 bag directory with metadata.yaml (or one .db3 "
                           f"file), got {len(dbs)} .db3 files and no metadata.yaml")
        asm.metadata.update(storage="sqlite3", files=[dbs[0].name])
        _read_with_rosbags(dbs[0], asm)
        return asm.finish()
    info = _bag2_metadata(p)
    storage = str(info.get("storage_identifier", ""))
    files = [str(Path(f).name) for f in info.get("relative_file_paths", []) or []]
    compression = str(info.get("compression_mode", "") or "").lower()
    asm.metadata.update(storage=storage, files=files, ros_distro=info.get("ros_distro"))
    missing = [f for f in files if not (p / f).exists()]
    if missing:
        raise LogError(f"{p}: the bag's metadata.yaml lists files that are missing: "
                       f"{', '.join(missing)}")
    if storage == "mcap" and compression in ("", "none") and files:
        chunks = 0
        for f in files:
            chunks += read_into(p / f, asm).chunks
        asm.metadata["chunks"] = chunks
        return asm.finish()
    _read_with_rosbags(p, asm)
    return asm.finish()


def _read_with_rosbags(path: Path, asm: RosAssembler) -> None:
    try:
        reader = Reader(path)
        reader.open()
    except (ReaderError, OSError, KeyError, ValueError, sqlite3.Error) as err:
        raise LogError(f"{path}: cannot read the ROS 2 bag: {err}") from None
    try:
        plans: dict[int, TopicPlan] = {}
        for c in reader.connections:
            fmt = str(getattr(c.ext, "serialization_format", "cdr"))
            text = c.msgdef.data if c.msgdef.format.name == "MSG" else ""
            reg: MsgRegistry | None
            note: str | None
            if fmt != "cdr":
                reg, note = None, f"serialization format {fmt!r} is not decoded"
            else:
                reg, note = _registry(c.msgtype, text, "ros2", f"{path}: topic {c.topic}")
            plan = asm.add_topic(c.topic, c.msgtype, "cdr" if fmt == "cdr" else fmt, reg, note)
            plan.expect(int(c.msgcount))
            plans[c.id] = plan
        asm.check_overrides()
        active = [c for c in reader.connections if plans[c.id].active]
        passive = [c for c in reader.connections if not plans[c.id].active]
        if passive:
            _passive_times(path, reader, passive, plans)
        if active and not _sqlite_messages(path, reader, active, plans):
            _decode_messages(reader.messages(connections=active), plans)
    except (ReaderError, sqlite3.Error, OSError) as err:
        raise LogError(f"{path}: reading the ROS 2 bag failed: {err}") from None
    finally:
        reader.close()


def _feed_cdr(plan: TopicPlan, datas: Sequence[bytes], log_ns: NDArray[np.int64]) -> None:
    sizes = np.fromiter(map(len, datas), dtype=np.int64, count=len(datas))
    starts = np.zeros(len(datas), dtype=np.int64)
    np.cumsum(sizes[:-1], out=starts[1:])
    plan.add_cdr(b"".join(datas), starts, sizes, log_ns)


def _storage_files(path: Path, reader: Any) -> list[Path] | None:
    """The sqlite3 files of an uncompressed ROS 2 bag, else None."""
    if path.is_file():
        return [path] if path.suffix == ".db3" else None
    meta = _bag2_metadata(path)
    mode = str(meta.get("compression_mode", "") or "").lower()
    if meta.get("storage_identifier") != "sqlite3" or mode not in ("", "none"):
        return None
    return [path / Path(f).name for f in meta.get("relative_file_paths", []) or []]


def _sqlite_messages(path: Path, reader: Any, conns: list[Any],
                     plans: dict[int, TopicPlan]) -> bool:
    """Decode the messages of an uncompressed sqlite3 bag by reading its ``messages`` table
    directly, one topic at a time in batches (``zip`` over the rows, no per-message Python);
    False when the bag is not such a bag and rosbags should iterate instead."""
    files = _storage_files(path, reader)
    if not files:
        return False
    wanted = {(c.topic, c.msgtype): plans[c.id] for c in conns}
    try:
        for db in files:
            con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
            try:
                topics = con.execute("SELECT id, name, type FROM topics").fetchall()
                for tid, name, typ in topics:
                    plan = wanted.get((str(name), str(typ)))
                    if plan is None:
                        continue
                    cur = con.execute("SELECT timestamp, data FROM messages WHERE topic_id = ? "
                                      "ORDER BY timestamp", (tid,))
                    while rows := cur.fetchmany(_BATCH):
                        times, datas = zip(*rows, strict=True)
                        _feed_cdr(plan, datas, np.asarray(times, dtype=np.int64))
            finally:
                con.close()
    except sqlite3.Error:
        return False
    return True


def _decode_messages(messages: Iterable[tuple[Any, int, bytes]],
                     plans: dict[int, TopicPlan]) -> None:
    pending: dict[int, tuple[list[bytes], list[int]]] = {}

    def flush(cid: int) -> None:
        datas, times = pending.pop(cid)
        _feed_cdr(plans[cid], datas, np.asarray(times, dtype=np.int64))

    for conn, t, data in messages:
        entry = pending.get(conn.id)
        if entry is None:
            entry = pending[conn.id] = ([], [])
        entry[0].append(data)
        entry[1].append(t)
        if len(entry[0]) >= _BATCH:
            flush(conn.id)
    for cid in list(pending):
        flush(cid)


def _passive_times(path: Path, reader: Any, conns: list[Any],
                   plans: dict[int, TopicPlan]) -> None:
    """Log times of topics that are not decoded; straight from sqlite when the bag is sqlite3
    (no payload read), else by iterating the messages."""
    dbs = sorted(path.glob("*.db3")) if path.is_dir() else [path]
    if dbs and all(d.suffix == ".db3" for d in dbs):
        try:
            by_name = {(c.topic, c.msgtype): plans[c.id] for c in conns}
            for db in dbs:
                con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
                try:
                    names = dict(con.execute("SELECT id, name || char(0) || type FROM topics"))
                    rows = con.execute("SELECT topic_id, timestamp FROM messages").fetchall()
                finally:
                    con.close()
                if not rows:
                    continue
                arr = np.asarray(rows, dtype=np.int64)
                for tid, key in names.items():
                    topic, _, typ = str(key).partition("\x00")
                    plan = by_name.get((topic, typ))
                    if plan is not None:
                        plan.add_log_times(arr[arr[:, 0] == tid, 1])
            return
        except sqlite3.Error:
            pass
    for conn, t, _ in reader.messages(connections=conns):
        plans[conn.id].add_log_times(np.asarray([t], dtype=np.int64))
