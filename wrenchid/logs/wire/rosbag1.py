"""ROS 1 bags (format 2.0): records, the index, and the messages of each connection.

A bag is a sequence of records, each a header (``name=value`` fields, ``op`` giving the kind)
and data. The index (the connection and chunk-info records at ``index_pos``, the index-data
records after each chunk) is read with numpy, one array per index-data record
(:func:`read_index`); when that fails, rosbags' reader reads it. Each chunk that holds a
wanted connection is then decompressed once (in a worker thread, ahead of the decoding) and the
message records of a connection are located with numpy from the index offsets
(:func:`locate_messages`): the record headers of one connection have one layout, checked field
by field for every message, so the payload offsets and log times come out of a few gathers. A
bag without a usable index (recording interrupted, file truncated) is scanned record by record
instead and its intact chunks are read; that is reported.

:func:`read_bag1_records` reads a bag for a :class:`Bag1Handler`, which gives the
:class:`~wrenchid.logs.wire.sink.MessageSink` of each connection and receives the damage.
"""
from __future__ import annotations

import bz2
import struct
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from itertools import islice
from pathlib import Path
from typing import Any, Protocol

import lz4.frame  # type: ignore[import-untyped]
import numpy as np
from numpy.typing import NDArray
from rosbags.rosbag1 import Reader, ReaderError

from wrenchid.errors import LogError
from wrenchid.logs.wire.cdr import byte_view
from wrenchid.logs.wire.sink import MessageSink

__all__ = ["Bag1Contents", "Bag1Handler", "BagIndex", "index_from_rosbags", "locate_messages",
           "read_bag1_records", "read_index"]

_U32 = struct.Struct("<I")
_OP_MSG = 2
_OP_BAG_HEADER = 3
_OP_INDEX = 4
_OP_CHUNK = 5
_OP_CHUNK_INFO = 6
_OP_CONNECTION = 7
_PREFETCH = 3


class _Damaged(Exception):
    pass


def _ros2_type(name: str) -> str:
    """``pkg/Type`` -> ``pkg/msg/Type`` (the spelling rosbags uses for every bag)."""
    parts = name.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else name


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
        return lambda b: bytes(lz4.frame.decompress(b))
    raise _Damaged(f"chunk compression {name!r} is not supported")


def locate_messages(chunk: bytes, offsets: NDArray[np.int64], cid: int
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
class BagIndex:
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


def read_index(path: Path) -> BagIndex:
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
    return BagIndex(list(connections.values()), chunks, entries)


def index_from_rosbags(reader: Any) -> BagIndex:
    """The same description from an opened rosbags reader."""
    entries = {}
    for c in reader.connections:
        idx = reader.indexes.get(c.id, [])
        entries[c.id] = (np.array([(e.chunk_pos, e.offset, e.time) for e in idx], dtype=np.int64)
                         .reshape(-1, 3))
    chunks = {pos: (ch.datapos, ch.datasize, ch.decompressor) for pos, ch in reader.chunks.items()}
    return BagIndex([(c.id, c.topic, c.msgtype, c.msgdef.data) for c in reader.connections],
                    chunks, entries)


@dataclass
class _Chunk:
    """A chunk read ahead: its records, or why it could not be read."""

    pos: int
    data: bytes | None
    error: str | None


class Bag1Handler(Protocol):
    """What :func:`read_bag1_records` reads a bag for."""

    def connection(self, cid: int, topic: str, msgtype: str, definition: str) -> MessageSink:
        """The sink of a connection (type ``pkg/msg/Type``, its ``.msg`` definition text),
        asked once per connection id."""
        ...

    def report(self, kind: str, message: str) -> None:
        """Damage worked around (see :data:`~wrenchid.logs.wire.sink.Report`); may raise."""
        ...


@dataclass
class Bag1Contents:
    """What was found while reading one bag.

    Attributes:
        chunks: chunks read.
        indexed: whether the index drove the read (else the records were scanned).
    """

    chunks: int
    indexed: bool


class _Bag1:
    """One pass over one bag: connections to sinks, then the indexed read or the scan."""

    def __init__(self, path: Path, handler: Bag1Handler) -> None:
        self.path = path
        self.handler = handler
        self.plans: dict[int, MessageSink] = {}
        self.chunks_read = 0
        self.bad_chunks = 0
        self.first_error = ""

    def add_connection(self, cid: int, topic: str, msgtype: str, msgdef: str) -> MessageSink:
        plan = self.plans.get(cid)
        if plan is None:
            plan = self.handler.connection(cid, topic, msgtype, msgdef)
            self.plans[cid] = plan
        return plan

    def bad_chunk(self, pos: int, why: str) -> None:
        self.bad_chunks += 1
        self.first_error = self.first_error or why
        self.handler.report("corrupt", f"{self.path}: chunk at byte {pos}: {why}; chunk skipped")

    # -- indexed bags --------------------------------------------------------------------------

    def indexed(self, index: BagIndex) -> None:
        """Read the chunks that hold active connections, decompressed ahead by a worker."""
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
            located = [(cid, *locate_messages(data, off, cid)) for cid, off in offsets.items()]
        except _Damaged as err:
            self.bad_chunk(pos, str(err))
            return
        self.chunks_read += 1
        for cid, starts, sizes, times in located:
            self.plans[cid].add_messages(data, starts, sizes, times)

    # -- damaged or unindexed bags: scan the records -------------------------------------------

    def scan(self, why: str) -> None:
        """Read the bag record by record (no usable index), and report why and what was read."""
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
        self.handler.report("truncated" if ended else "other", msg)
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
                plan.add_messages(chunk, arr[:, 0], arr[:, 1], arr[:, 2])
            else:
                plan.add_log_times(arr[:, 2])


def _rosbags_index(path: Path, bag: _Bag1, why: str) -> BagIndex | None:
    """The index as rosbags reads it, when the vectorised reader could not; None (after a
    record scan of the whole bag) when the index is unusable."""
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
        return index_from_rosbags(reader)
    finally:
        reader.close()


def read_bag1_records(path: Path, handler: Bag1Handler) -> Bag1Contents:
    """Read a ROS 1 bag (format 2.0) for a handler.

    Raises:
        LogError: not a bag, unreadable, no readable chunk; whatever the handler's report
            raises.
    """
    bag = _Bag1(path, handler)
    index: BagIndex | None
    try:
        index = read_index(path)
    except (_Damaged, struct.error, OSError, UnicodeDecodeError) as err:
        index = _rosbags_index(path, bag, str(err))
        if index is None:
            return Bag1Contents(bag.chunks_read, indexed=False)
    try:
        bag.indexed(index)
    except OSError as err:
        raise LogError(f"{path}: cannot read ({err.strerror or err})") from None
    if bag.bad_chunks and not bag.chunks_read:
        raise LogError(f"{path}: no readable chunk ({bag.bad_chunks} corrupt: "
                       f"{bag.first_error})")
    return Bag1Contents(bag.chunks_read, indexed=True)
