"""ROS 1 bags and ROS 2 bags, decoded column-wise.

ROS 1 (``.bag``, format 2.0): the index (connection and chunk-info records at ``index_pos``,
the index-data records after each chunk) is read with numpy, one array per index-data record;
when that fails, rosbags' reader reads it. Each chunk that holds a wanted connection is then
decompressed once (in a worker thread, ahead of the decoding) and the message records of a
connection are located with numpy from the index offsets: the record headers of one connection
have one layout, checked field by field for every message, so the payload offsets and log
times come out of a few gathers, and the payloads are decoded by
:class:`~wrenchid.logs.cdr.BulkDecoder` in the ROS 1 wire format. A bag without a usable index
(recording interrupted, file truncated) is scanned record by record instead and its intact
chunks are read; that is reported as an Issue.

ROS 2 (a directory with ``metadata.yaml``): rosbags reads the metadata, the connections and
the message definitions. With ``mcap`` storage the MCAP files are read by
:mod:`wrenchid.logs.mcap`; with uncompressed ``sqlite3`` storage the ``messages`` table is read
per topic in batches; otherwise (compressed bags) rosbags yields each message's CDR bytes.
Either way the payloads are decoded in batches. For bags that store no definitions, the
standard types come from rosbags' type store.
"""
from __future__ import annotations

import bz2
import logging
import sqlite3
import struct
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from itertools import islice
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wrenchid.errors import LogError
from wrenchid.logs.cdr import byte_view
from wrenchid.logs.ros_msgdef import MsgRegistry, builtin_definition, parse_schema
from wrenchid.logs.ros_topics import RosAssembler, TopicPlan
from wrenchid.recording import ReadOptions, Recording

__all__ = ["read_bag1", "read_bag2"]

log = logging.getLogger(__name__)

_U32 = struct.Struct("<I")
_OP_MSG = 2
_OP_BAG_HEADER = 3
_OP_INDEX = 4
_OP_CHUNK = 5
_OP_CHUNK_INFO = 6
_OP_CONNECTION = 7
_PREFETCH = 3
_BATCH = 20_000  # ROS 2 messages decoded per batch


class _Damaged(Exception):
    pass


def _ros2_type(name: str) -> str:
    """``pkg/Type`` -> ``pkg/msg/Type`` (the spelling rosbags uses for every bag)."""
    parts = name.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else name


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
# ROS 1 record parsing


def _fields(header: bytes | memoryview) -> dict[str, tuple[int, int]]:
    """Header fields ``name -> (value offset, value length)`` within the header bytes."""
    out: dict[str, tuple[int, int]] = {}
    pos = 0
    n = len(header)
    while pos + 4 <= n:
        flen = _U32.unpack_from(header, pos)[0]
        start = pos + 4
        end = start + flen
        if end > n:
            raise _Damaged("a record header field runs past the header")
        eq = bytes(header[start:end]).find(b"=")
        if eq < 0:
            raise _Damaged("a record header field has no '='")
        name = bytes(header[start:start + eq]).decode("ascii", errors="replace")
        out[name] = (start + eq + 1, flen - eq - 1)
        pos = end
    return out


def _field_bytes(header: bytes | memoryview, fields: dict[str, tuple[int, int]],
                 name: str) -> bytes:
    if name not in fields:
        raise _Damaged(f"a record header lacks the field {name!r}")
    off, n = fields[name]
    return bytes(header[off:off + n])


def _u32_field(header: bytes | memoryview, fields: dict[str, tuple[int, int]], name: str) -> int:
    raw = _field_bytes(header, fields, name)
    if len(raw) != 4:
        raise _Damaged(f"record header field {name!r} has {len(raw)} bytes, expected 4")
    return int(_U32.unpack(raw)[0])


def _time_field(header: bytes | memoryview, fields: dict[str, tuple[int, int]]) -> int:
    raw = _field_bytes(header, fields, "time")
    if len(raw) != 8:
        raise _Damaged("record header field 'time' is not 8 bytes")
    s, ns = struct.unpack("<II", raw)
    return int(s) * 1_000_000_000 + int(ns)


def _record(buf: bytes | memoryview, pos: int) -> tuple[dict[str, tuple[int, int]], int, int,
                                                          int, int]:
    """(fields, header start, data start, data length, next record) of the record at ``pos``."""
    n = len(buf)
    if pos + 4 > n:
        raise _Damaged("record header length past the end")
    hl = _U32.unpack_from(buf, pos)[0]
    hstart = pos + 4
    if hstart + hl + 4 > n:
        raise _Damaged("record header past the end")
    fields = _fields(memoryview(buf)[hstart:hstart + hl])
    dl = _U32.unpack_from(buf, hstart + hl)[0]
    dstart = hstart + hl + 4
    if dstart + dl > n:
        raise _Damaged("record data past the end")
    return ({k: (v[0] + hstart, v[1]) for k, v in fields.items()}, hstart, dstart, dl,
            dstart + dl)


def _op(buf: bytes | memoryview, fields: dict[str, tuple[int, int]]) -> int:
    raw = _field_bytes(buf, fields, "op")
    return raw[0] if len(raw) == 1 else -1


def _decompressor(name: str) -> Callable[[bytes], bytes]:
    if name == "none":
        return lambda b: b
    if name == "bz2":
        return bz2.decompress
    if name == "lz4":
        import lz4.frame  # type: ignore[import-untyped]

        return lambda b: bytes(lz4.frame.decompress(b))
    raise _Damaged(f"chunk compression {name!r} is not supported")


def _locate_ros1(chunk: bytes, offsets: NDArray[np.int64], cid: int
                 ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Payload starts, sizes and times of connection ``cid``'s message records in a chunk.

    The records are found at the index offsets; one record's header gives the layout of the
    others (fields at fixed places for a given header length), which is then checked on every
    record. Records that do not fit (e.g. a connection record before the message) are parsed
    one by one.
    """
    n = len(chunk)
    u8 = np.frombuffer(chunk, dtype=np.uint8)
    v4 = byte_view(chunk, "V4")

    def u32(pos: NDArray[np.int64]) -> NDArray[np.int64]:
        return v4[pos].view("<u4").astype(np.int64)

    if offsets.size and (offsets.min() < 0 or offsets.max() + 8 > n):
        raise _Damaged("the bag index points outside a chunk")
    hl = u32(offsets)
    starts = np.empty(offsets.size, dtype=np.int64)
    sizes = np.empty(offsets.size, dtype=np.int64)
    times = np.empty(offsets.size, dtype=np.int64)
    done = np.zeros(offsets.size, dtype=bool)
    for h in np.unique(hl):
        grp = np.flatnonzero(hl == h)
        o = offsets[grp]
        try:
            fields, hstart, _, _, _ = _record(chunk, int(o[0]))
            if _op(chunk, fields) != _OP_MSG:
                continue
            rel = {k: v[0] - hstart for k, v in fields.items()}
            op_at, conn_at, time_at = rel["op"], rel["conn"], rel["time"]
        except (_Damaged, KeyError):
            continue
        base = o + 4
        if (base + h + 4 > n).any():
            continue
        ok = (u8[base + op_at] == _OP_MSG) & (u32(base + conn_at) == cid) \
            & (u32(base + op_at - 7) == 4) & (u32(base + conn_at - 9) == 9) \
            & (u32(base + time_at - 9) == 13)
        dl = u32(base + h)
        ds = base + h + 4
        ok &= ds + dl <= n
        good = grp[ok]
        starts[good] = ds[ok]
        sizes[good] = dl[ok]
        sec = u32(base[ok] + time_at)
        nsec = u32(base[ok] + time_at + 4)
        times[good] = sec * 1_000_000_000 + nsec
        done[good] = True
    for i in np.flatnonzero(~done).tolist():
        pos = int(offsets[i])
        while True:
            fields, _, ds_i, dl_i, nxt = _record(chunk, pos)
            op = _op(chunk, fields)
            if op == _OP_CONNECTION:
                pos = nxt
                continue
            if op != _OP_MSG or _u32_field(chunk, fields, "conn") != cid:
                raise _Damaged("the bag index does not point at a message of its connection")
            starts[i], sizes[i], times[i] = ds_i, dl_i, _time_field(chunk, fields)
            break
    return starts, sizes, times


@dataclass
class _Index:
    """What a ROS 1 bag's index says.

    Attributes:
        connections: ``(id, topic, pkg/msg/Type, message definition)`` per connection.
        chunks: chunk record position -> (data position, data size, decompressor).
        entries: connection -> (n, 3) int64 ``[chunk position, offset in chunk, time ns]``.
    """

    connections: list[tuple[int, str, str, str]]
    chunks: dict[int, tuple[int, int, Callable[[bytes], bytes]]]
    entries: dict[int, NDArray[np.int64]]


def _read_record(fh: Any, with_data: bool = True
                 ) -> tuple[bytes, dict[str, tuple[int, int]], bytes | None, int, int]:
    """(header, fields, data or None, data position, data size) of the record at the file
    position; the data is skipped when not wanted."""
    raw = fh.read(4)
    if len(raw) < 4:
        raise _Damaged("the file ends before a record")
    hl = _U32.unpack(raw)[0]
    header = fh.read(hl)
    raw = fh.read(4)
    if len(header) < hl or len(raw) < 4:
        raise _Damaged("the file ends inside a record header")
    dl = _U32.unpack(raw)[0]
    datapos = fh.tell()
    if with_data:
        data = fh.read(dl)
        if len(data) < dl:
            raise _Damaged("the file ends inside a record")
        return header, _fields(header), data, datapos, dl
    fh.seek(dl, 1)
    return header, _fields(header), None, datapos, dl


def _u64_field(header: bytes, fields: dict[str, tuple[int, int]], name: str) -> int:
    raw = _field_bytes(header, fields, name)
    if len(raw) != 8:
        raise _Damaged(f"record header field {name!r} has {len(raw)} bytes, expected 8")
    return int(struct.unpack("<Q", raw)[0])


def _read_index(path: Path) -> _Index:
    """Read a ROS 1 bag's index: the connection and chunk-info records at ``index_pos`` and the
    index-data records after each chunk, the per-message entries with numpy.

    Raises:
        _Damaged: a missing, truncated or malformed index.
    """
    size = path.stat().st_size
    with path.open("rb") as fh:
        if not fh.readline().startswith(b"#ROSBAG V2.0"):
            raise _Damaged("not a ROS 1 bag 2.0")
        header, fields, _, _, _ = _read_record(fh, with_data=False)
        if _op(header, fields) != _OP_BAG_HEADER:
            raise _Damaged("the first record is not the bag header")
        index_pos = _u64_field(header, fields, "index_pos")
        n_conn = _u32_field(header, fields, "conn_count")
        n_chunk = _u32_field(header, fields, "chunk_count")
        if index_pos == 0:
            raise _Damaged("Bag is not indexed")
        if index_pos >= size:
            raise _Damaged(f"the index position {index_pos} is past the end of the file")
        fh.seek(index_pos)
        connections: dict[int, tuple[int, str, str, str]] = {}
        for _ in range(n_conn):
            header, fields, data, _, _ = _read_record(fh)
            assert data is not None
            if _op(header, fields) != _OP_CONNECTION:
                raise _Damaged("expected a connection record in the index")
            cid = _u32_field(header, fields, "conn")
            topic = _field_bytes(header, fields, "topic").decode("utf-8", errors="replace")
            inner = _fields(data)
            typ = _field_bytes(data, inner, "type").decode("utf-8", errors="replace")
            text = (_field_bytes(data, inner, "message_definition").decode("utf-8", "replace")
                    if "message_definition" in inner else "")
            connections[cid] = (cid, topic, _ros2_type(typ), text)
        infos: list[tuple[int, int]] = []
        for _ in range(n_chunk):
            header, fields, data, _, _ = _read_record(fh)
            assert data is not None
            if _op(header, fields) != _OP_CHUNK_INFO:
                raise _Damaged("expected a chunk info record in the index")
            infos.append((_u64_field(header, fields, "chunk_pos"),
                          _u32_field(header, fields, "count")))
        chunks: dict[int, tuple[int, int, Callable[[bytes], bytes]]] = {}
        parts: dict[int, list[NDArray[np.int64]]] = {}
        for pos, n_conns in infos:
            fh.seek(pos)
            header, fields, _, datapos, datasize = _read_record(fh, with_data=False)
            if _op(header, fields) != _OP_CHUNK:
                raise _Damaged(f"no chunk record at byte {pos}")
            comp = _field_bytes(header, fields, "compression").decode("ascii", "replace")
            chunks[pos] = (datapos, datasize, _decompressor(comp))
            for _ in range(n_conns):
                header, fields, data, _, _ = _read_record(fh)
                assert data is not None
                if _op(header, fields) != _OP_INDEX:
                    raise _Damaged(f"expected index data after the chunk at byte {pos}")
                cid = _u32_field(header, fields, "conn")
                count = _u32_field(header, fields, "count")
                if len(data) != 12 * count:
                    raise _Damaged(f"index data of connection {cid} has {len(data)} bytes for "
                                   f"{count} entries")
                raw = np.frombuffer(data, dtype="<u4").reshape(-1, 3).astype(np.int64)
                arr = np.empty((count, 3), dtype=np.int64)
                arr[:, 0] = pos
                arr[:, 1] = raw[:, 2]
                arr[:, 2] = raw[:, 0] * 1_000_000_000 + raw[:, 1]
                parts.setdefault(cid, []).append(arr)
    entries = {}
    for cid, lst in parts.items():
        arr = np.concatenate(lst) if len(lst) > 1 else lst[0]
        entries[cid] = arr[np.lexsort((arr[:, 1], arr[:, 0], arr[:, 2]))]  # by time, as rosbags
    return _Index(list(connections.values()), chunks, entries)


def _index_from_rosbags(reader: Any) -> _Index:
    """The same description from an opened rosbags reader."""
    entries = {}
    for c in reader.connections:
        idx = reader.indexes.get(c.id, [])
        entries[c.id] = (np.array([(e.chunk_pos, e.offset, e.time) for e in idx], dtype=np.int64)
                         .reshape(-1, 3))
    chunks = {pos: (ch.datapos, ch.datasize, ch.decompressor) for pos, ch in reader.chunks.items()}
    return _Index([(c.id, c.topic, c.msgtype, c.msgdef.data) for c in reader.connections],
                  chunks, entries)


@dataclass
class _Chunk:
    pos: int
    data: bytes | None
    error: str | None


class _Bag1:
    def __init__(self, path: Path, asm: RosAssembler) -> None:
        self.path = path
        self.asm = asm
        self.plans: dict[int, TopicPlan] = {}
        self.chunks_read = 0
        self.bad_chunks = 0
        self.first_error = ""

    def add_connection(self, cid: int, topic: str, msgtype: str, msgdef: str) -> TopicPlan:
        plan = self.plans.get(cid)
        if plan is None:
            reg, note = _registry(msgtype, msgdef, "ros1", f"{self.path}: topic {topic}")
            plan = self.asm.add_topic(topic, msgtype, "ros1", reg, note)
            self.plans[cid] = plan
        return plan

    def bad_chunk(self, pos: int, why: str) -> None:
        self.bad_chunks += 1
        self.first_error = self.first_error or why
        msg = f"{self.path}: chunk at byte {pos}: {why}; chunk skipped"
        if self.asm.options.strict:
            raise LogError(msg + " (strict mode)")
        self.asm.issue("corrupt", "", msg)
        log.warning(msg)

    # -- indexed bags, through rosbags ---------------------------------------------------------

    def indexed(self, index: _Index) -> None:
        counts: dict[tuple[str, str], int] = {}
        for cid, topic, msgtype, text in index.connections:
            self.add_connection(cid, topic, msgtype, text)
            n = index.entries[cid].shape[0] if cid in index.entries else 0
            counts[(topic, msgtype)] = counts.get((topic, msgtype), 0) + n
        for cid, topic, msgtype, _ in index.connections:
            self.plans[cid].expect(counts[(topic, msgtype)])
        # per chunk, per connection: index offsets; log times of connections not decoded
        per_chunk: dict[int, dict[int, NDArray[np.int64]]] = {}
        for cid, *_ in index.connections:
            arr = index.entries.get(cid)
            if arr is None or not arr.shape[0]:
                continue
            plan = self.plans[cid]
            if not plan.active:
                plan.add_log_times(arr[:, 2])
                continue
            order = np.argsort(arr[:, 0], kind="stable")
            arr = arr[order]
            cuts = np.flatnonzero(np.diff(arr[:, 0])) + 1
            for part in np.split(arr, cuts):
                per_chunk.setdefault(int(part[0, 0]), {})[cid] = part[:, 1]
        positions = sorted(per_chunk)

        def load(pos: int) -> _Chunk:
            try:
                datapos, datasize, decompress = index.chunks[pos]
                with self.path.open("rb") as fh:
                    fh.seek(datapos)
                    raw = fh.read(datasize)
                if len(raw) != datasize:
                    return _Chunk(pos, None, "the file ends inside the chunk")
                return _Chunk(pos, decompress(raw), None)
            except _Damaged as err:
                return _Chunk(pos, None, str(err))
            except Exception as err:  # bz2 OSError, lz4 RuntimeError, ...
                return _Chunk(pos, None, f"decompression failed ({err})")

        with ThreadPoolExecutor(max_workers=1) as pool:
            ahead: deque[Future[_Chunk]] = deque()
            todo = iter(positions)
            for pos in islice(todo, _PREFETCH):
                ahead.append(pool.submit(load, pos))
            while ahead:
                got = ahead.popleft().result()
                nxt = next(todo, None)
                if nxt is not None:
                    ahead.append(pool.submit(load, nxt))
                if got.data is None:
                    self.bad_chunk(got.pos, got.error or "unreadable")
                    continue
                self.decode_chunk(got.pos, got.data, per_chunk[got.pos])

    def decode_chunk(self, pos: int, data: bytes, offsets: dict[int, NDArray[np.int64]]) -> None:
        try:
            located = [(cid, *_locate_ros1(data, off, cid)) for cid, off in offsets.items()]
        except _Damaged as err:
            self.bad_chunk(pos, str(err))
            return
        self.chunks_read += 1
        for cid, starts, sizes, times in located:
            self.plans[cid].add_ros1(data, starts, sizes, times)

    # -- damaged or unindexed bags: scan the records -------------------------------------------

    def scan(self, why: str) -> None:
        size = self.path.stat().st_size
        with self.path.open("rb") as fh:
            magic = fh.readline()
            if not magic.startswith(b"#ROSBAG V2.0"):
                raise LogError(f"{self.path}: expected a ROS 1 bag (#ROSBAG V2.0), "
                               f"got {magic[:16]!r}")
            pos = fh.tell()
            ended = ""
            while True:
                head = fh.read(4)
                if not head:
                    break
                if len(head) < 4:
                    ended = f"inside a record at byte {pos}"
                    break
                hl = _U32.unpack(head)[0]
                header = fh.read(hl)
                dlen_raw = fh.read(4)
                if len(header) < hl or len(dlen_raw) < 4:
                    ended = f"inside a record header at byte {pos}"
                    break
                dl = _U32.unpack(dlen_raw)[0]
                if fh.tell() + dl > size:
                    ended = f"inside a record at byte {pos} (its data needs {dl} bytes)"
                    break
                data = fh.read(dl)
                try:
                    fields = _fields(header)
                    op = _op(header, fields)
                    if op == _OP_CHUNK:
                        comp = _field_bytes(header, fields, "compression").decode()
                        self.scan_chunk(pos, _decompressor(comp)(data))
                    elif op == _OP_CONNECTION:
                        self.connection_record(header, fields, data)
                except _Damaged as err:
                    self.bad_chunk(pos, str(err))
                except (OSError, ValueError, RuntimeError) as err:
                    self.bad_chunk(pos, f"decompression failed ({err})")
                pos = fh.tell()
        msg = f"{self.path}: {why}"
        if ended:
            msg += f"; the file is truncated: it ends {ended} (file size {size})"
        msg += f"; read {self.chunks_read} chunks by scanning the records"
        if self.asm.options.strict:
            raise LogError(msg + " (strict mode)")
        self.asm.issue("truncated" if ended else "other", "", msg)
        log.warning(msg)
        if self.bad_chunks and not self.chunks_read:
            raise LogError(f"{self.path}: no readable chunk ({self.first_error})")

    def connection_record(self, header: bytes | memoryview, fields: dict[str, tuple[int, int]],
                          data: bytes) -> None:
        cid = _u32_field(header, fields, "conn")
        topic = _field_bytes(header, fields, "topic").decode("utf-8", errors="replace")
        inner = _fields(data)
        typ = _field_bytes(data, inner, "type").decode("utf-8", errors="replace")
        text = (_field_bytes(data, inner, "message_definition").decode("utf-8", errors="replace")
                if "message_definition" in inner else "")
        self.add_connection(cid, topic, _ros2_type(typ), text)

    def scan_chunk(self, pos: int, chunk: bytes) -> None:
        found: dict[int, list[tuple[int, int, int]]] = {}
        p = 0
        while p < len(chunk):
            fields, hstart, ds, dl, nxt = _record(chunk, p)
            op = _op(chunk, fields)
            if op == _OP_CONNECTION:
                self.connection_record(memoryview(chunk)[hstart:ds - 4],
                                       {k: (v[0] - hstart, v[1]) for k, v in fields.items()},
                                       chunk[ds:ds + dl])
            elif op == _OP_MSG:
                cid = _u32_field(chunk, fields, "conn")
                found.setdefault(cid, []).append((ds, dl, _time_field(chunk, fields)))
            p = nxt
        self.chunks_read += 1
        for cid, items in found.items():
            plan = self.plans.get(cid)
            if plan is None:
                raise _Damaged(f"a message of connection {cid} comes before its connection record")
            arr = np.asarray(items, dtype=np.int64)
            if plan.active:
                plan.add_ros1(chunk, arr[:, 0], arr[:, 1], arr[:, 2])
            else:
                plan.add_log_times(arr[:, 2])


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
    bag = _Bag1(p, asm)
    index: _Index | None
    try:
        index = _read_index(p)
    except (_Damaged, struct.error, OSError, UnicodeDecodeError) as err:
        index = _rosbags_index(p, bag, str(err))
        if index is None:
            asm.metadata.update(chunks=bag.chunks_read, indexed=False)
            return asm.finish()
    try:
        bag.indexed(index)
    except OSError as err:
        raise LogError(f"{p}: cannot read ({err.strerror or err})") from None
    asm.metadata.update(chunks=bag.chunks_read, indexed=True)
    if bag.bad_chunks and not bag.chunks_read:
        raise LogError(f"{p}: no readable chunk ({bag.bad_chunks} corrupt: {bag.first_error})")
    return asm.finish()


def _rosbags_index(path: Path, bag: _Bag1, why: str) -> _Index | None:
    """The index as rosbags reads it, when the vectorised reader could not; None (after a
    record scan of the whole bag) when the index is unusable."""
    from rosbags.rosbag1 import Reader, ReaderError

    reader = Reader(path)
    try:
        reader.open()
    except ReaderError as err:
        msg = str(err)
        if any(w in msg.lower() for w in ("magic", "version", "empty", "encryption")):
            raise LogError(f"{path}: cannot read the ROS 1 bag: {msg}") from None
        bag.scan(f"the bag index is unusable ({why.rstrip('.')})")
        return None
    except (OSError, AssertionError, struct.error, UnicodeDecodeError):
        bag.scan(f"the bag index is unusable ({why.rstrip('.')})")
        return None
    try:
        return _index_from_rosbags(reader)
    finally:
        reader.close()


# --------------------------------------------------------------------------------------------
# ROS 2


def _bag2_metadata(path: Path) -> dict[str, Any]:
    meta_path = path / "metadata.yaml"
    from wrenchid.yamlfile import read_yaml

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
        from wrenchid.logs.mcap import read_into

        chunks = 0
        for f in files:
            chunks += read_into(p / f, asm).chunks
        asm.metadata["chunks"] = chunks
        return asm.finish()
    _read_with_rosbags(p, asm)
    return asm.finish()


def _read_with_rosbags(path: Path, asm: RosAssembler) -> None:
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.errors import ReaderError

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
