"""MCAP reader: ROS 2 (CDR), ROS 1 and JSON messages, decoded column-wise.

The file is read at the record level (https://mcap.dev/spec). When the summary section is
intact, its Schema, Channel and Chunk Index records drive the read: chunks are read once, in
groups of about 8 MiB of decompressed records, and decompressed by a worker thread into reused
buffers while the previous group is decoded; the Message Index records locate the messages of
each channel, and the payloads of a channel in a whole group are decoded together by
:class:`~wrenchid.logs.cdr.BulkDecoder` straight out of the buffer. Chunks holding no wanted
channel are not decompressed (their Message Index gives the log times for the topic table).
Without a summary (a truncated file, a writer killed before the end) the records are scanned
from the start, and the intact part is read.

Damage is reported, not fatal: a truncated file and a chunk whose CRC or decompression fails are
recorded as :class:`~wrenchid.recording.Issue` s (``truncated``, ``corrupt``) and logged as
warnings; with ``ReadOptions.strict`` they are errors, and a file with no readable chunk is one.
"""

from __future__ import annotations

import logging
import struct
import zlib
from collections import deque
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from itertools import islice
from pathlib import Path
from queue import SimpleQueue
from typing import Any, BinaryIO

import numpy as np
from numpy.typing import NDArray

from wrenchid.errors import LogError
from wrenchid.logs.cdr import byte_view
from wrenchid.logs.ros_msgdef import Dialect, MsgRegistry, builtin_definition, parse_schema
from wrenchid.logs.ros_topics import RosAssembler, TopicPlan
from wrenchid.recording import ReadOptions, Recording

__all__ = ["MAGIC", "McapContents", "RawMessages", "raw_messages", "read", "read_into"]

log = logging.getLogger(__name__)

MAGIC = b"\x89MCAP0\r\n"

OP_HEADER = 0x01
OP_FOOTER = 0x02
OP_SCHEMA = 0x03
OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_MESSAGE_INDEX = 0x07
OP_CHUNK_INDEX = 0x08
OP_STATISTICS = 0x0B
OP_DATA_END = 0x0F
_NAMES = {1: "Header", 2: "Footer", 3: "Schema", 4: "Channel", 5: "Message", 6: "Chunk",
          7: "Message Index", 8: "Chunk Index", 9: "Attachment", 10: "Attachment Index",
          11: "Statistics", 12: "Metadata", 13: "Metadata Index", 14: "Summary Offset",
          15: "Data End"}

_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_REC = struct.Struct("<BQ")
_FOOTER_SIZE = 1 + 8 + 8 + 8 + 4


class _Corrupt(Exception):
    pass


_Located = tuple["TopicPlan", NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]
_MESSAGE_HEAD = np.dtype([("op", "u1"), ("length", "<i8"), ("channel", "<u2"),
                          ("sequence", "<u4"), ("log_time", "<i8")])
"""The first 23 bytes of a Message record (log times and lengths fit in int64)."""
_PREFETCH = 3  # chunks read and decompressed ahead of the decoding


_GROUP_BYTES = 8 << 20  # decompressed bytes decoded together
_GROUP_CHUNKS = 64


@dataclass
class _Part:
    """One chunk of a group: its index, and where it was decompressed to (start -1: not)."""

    chunk: _ChunkIndex
    index: dict[int, NDArray[np.uint64]] | None
    start: int = -1
    size: int = 0
    error: str | None = None
    note: str | None = None


@dataclass
class _Group:
    parts: list[_Part]
    buf: bytearray


# --------------------------------------------------------------------------------------------
# record parsing


class _Cursor:
    __slots__ = ("buf", "pos")

    def __init__(self, buf: bytes | memoryview, pos: int = 0) -> None:
        self.buf = buf
        self.pos = pos

    def _need(self, n: int) -> None:
        if self.pos + n > len(self.buf):
            raise _Corrupt("record shorter than its fields")

    def u16(self) -> int:
        self._need(2)
        v = _U16.unpack_from(self.buf, self.pos)[0]
        self.pos += 2
        return int(v)

    def u32(self) -> int:
        self._need(4)
        v = _U32.unpack_from(self.buf, self.pos)[0]
        self.pos += 4
        return int(v)

    def u64(self) -> int:
        self._need(8)
        v = _U64.unpack_from(self.buf, self.pos)[0]
        self.pos += 8
        return int(v)

    def raw(self, n: int) -> bytes:
        self._need(n)
        v = bytes(self.buf[self.pos:self.pos + n])
        self.pos += n
        return v

    def string(self) -> str:
        return self.raw(self.u32()).decode("utf-8", errors="replace")

    def strmap(self) -> dict[str, str]:
        end = self.u32() + self.pos
        out = {}
        while self.pos < end:
            k = self.string()
            out[k] = self.string()
        return out


@dataclass
class _Schema:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass
class _Channel:
    id: int
    schema_id: int
    topic: str
    encoding: str


@dataclass
class _ChunkIndex:
    start: int
    end: int
    offset: int
    length: int
    message_index: dict[int, int]
    message_index_length: int
    compression: str
    uncompressed_size: int = 0


def _schema(content: bytes | memoryview) -> _Schema:
    c = _Cursor(content)
    sid = c.u16()
    name = c.string()
    enc = c.string()
    data = c.raw(c.u32())
    return _Schema(sid, name, enc, data)


def _channel(content: bytes | memoryview) -> _Channel:
    c = _Cursor(content)
    cid = c.u16()
    sid = c.u16()
    topic = c.string()
    enc = c.string()
    return _Channel(cid, sid, topic, enc)


def _chunk_index(content: bytes | memoryview) -> _ChunkIndex:
    c = _Cursor(content)
    start, end, offset, length = c.u64(), c.u64(), c.u64(), c.u64()
    n = c.u32()
    stop = c.pos + n
    mi: dict[int, int] = {}
    while c.pos < stop:
        cid = c.u16()
        mi[cid] = c.u64()
    mil = c.u64()
    comp = c.string()
    c.u64()
    usize = c.u64()
    return _ChunkIndex(start, end, offset, length, mi, mil, comp, usize)


def _statistics(content: bytes | memoryview) -> dict[int, int]:
    """The per-channel message counts of a Statistics record."""
    c = _Cursor(content)
    c.u64()
    c.u16()
    c.u32()
    c.u32()
    c.u32()
    c.u32()
    c.u64()
    c.u64()
    stop = c.u32() + c.pos
    out = {}
    while c.pos < stop:
        cid = c.u16()
        out[cid] = c.u64()
    return out


def _message_indexes(buf: bytes | memoryview) -> dict[int, NDArray[np.uint64]]:
    """Message Index records (one after the other) -> ``{channel: (n, 2) [log_time, offset]}``."""
    out: dict[int, NDArray[np.uint64]] = {}
    pos = 0
    while pos + 9 <= len(buf):
        op, length = _REC.unpack_from(buf, pos)
        if op != OP_MESSAGE_INDEX or pos + 9 + length > len(buf):
            # the chunk index says these bytes hold Message Index records only
            raise _Corrupt(f"byte {pos} of the message indexes is not a Message Index record")
        cid = _U16.unpack_from(buf, pos + 9)[0]
        n = _U32.unpack_from(buf, pos + 11)[0]
        if n % 16 or 6 + n > length:
            raise _Corrupt("malformed Message Index record")
        arr = np.frombuffer(buf, dtype="<u8", count=n // 8, offset=pos + 15).reshape(-1, 2)
        prev = out.get(int(cid))
        out[int(cid)] = arr if prev is None else np.concatenate([prev, arr])
        pos += 9 + length
    return out


def _decompress(compression: str, data: bytes | memoryview, size: int) -> bytes:
    if compression == "":
        return bytes(data)
    if compression == "zstd":
        import zstandard

        try:
            return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        except zstandard.ZstdError as err:
            raise _Corrupt(f"zstd decompression failed ({err})") from None
    if compression == "lz4":
        import lz4.frame  # type: ignore[import-untyped]

        try:
            return bytes(lz4.frame.decompress(bytes(data)))
        except RuntimeError as err:
            raise _Corrupt(f"lz4 decompression failed ({err})") from None
    raise _Corrupt(f"unknown chunk compression {compression!r}")


def _open_chunk(content: bytes | memoryview) -> tuple[bytes, int]:
    """Decompress and check a Chunk record's content; returns (records, message start time)."""
    c = _Cursor(content)
    start = c.u64()
    c.u64()
    size = c.u64()
    crc = c.u32()
    comp = c.string()
    n = c.u64()
    if c.pos + n > len(content):
        raise _Corrupt("chunk records run past the record")
    data = _decompress(comp, memoryview(content)[c.pos:c.pos + n], size)
    if len(data) != size:
        raise _Corrupt(f"decompressed to {len(data)} bytes, expected {size}")
    if crc and zlib.crc32(data) != crc:
        raise _Corrupt("CRC mismatch")
    return data, start


# --------------------------------------------------------------------------------------------
# the reader


@dataclass
class McapContents:
    """What was found while reading one MCAP file (several files feed one assembler in ROS 2
    bags split into several MCAP files).

    Attributes:
        chunks: chunks read.
        bad_chunks: chunks skipped as corrupt.
        messages: messages located.
        profile: the Header record's profile.
        library: the Header record's library.
        indexed: whether the summary drove the read.
    """

    chunks: int = 0
    bad_chunks: int = 0
    messages: int = 0
    profile: str = ""
    library: str = ""
    indexed: bool = False
    first_error: str = ""
    schemas: dict[int, _Schema] = field(default_factory=dict)
    channels: dict[int, _Channel] = field(default_factory=dict)


class _Reader:
    def __init__(self, path: Path, fh: BinaryIO, size: int, asm: RosAssembler,
                 contents: McapContents) -> None:
        self.path = path
        self.fh = fh
        self.size = size
        self.asm = asm
        self.c = contents
        self.plans: dict[int, TopicPlan | None] = {}
        self.loose: dict[int, list[tuple[int, bytes]]] = {}
        self.summary_problem: tuple[str, str] | None = None  # (issue kind, what)
        self.truncation_noted = False

    # -- schemas and channels ------------------------------------------------------------------

    def add_schema(self, s: _Schema) -> None:
        self.c.schemas.setdefault(s.id, s)

    def add_channel(self, ch: _Channel) -> None:
        if ch.id in self.plans:
            return
        self.c.channels[ch.id] = ch
        schema = self.c.schemas.get(ch.schema_id)
        msgtype = schema.name if schema is not None else ""
        enc = ch.encoding
        reg: MsgRegistry | None = None
        note: str | None = None
        where = f"{self.path}: topic {ch.topic}"
        if enc in ("cdr", "ros1"):
            dialect: Dialect = "ros2" if enc == "cdr" else "ros1"
            if schema is None:
                note = f"channel {ch.id} names schema {ch.schema_id}, which the file lacks"
            elif schema.encoding not in ("ros2msg", "ros1msg"):
                note = f"schema encoding {schema.encoding or 'none'} is not supported"
            else:
                text = schema.data.decode("utf-8", errors="replace")
                if not text.strip():
                    text = builtin_definition(msgtype, dialect) or ""
                if not text.strip():
                    note = f"the schema of {msgtype} is empty and the type is not a known one"
                else:
                    try:
                        reg = parse_schema(msgtype, text, dialect, where=where)
                    except LogError as err:
                        note = str(err).removeprefix(f"{where}: ")
        elif enc != "json":
            note = f"message encoding {enc!r} is not decoded"
        self.plans[ch.id] = self.asm.add_topic(ch.topic, msgtype, enc, reg, note)

    def plan(self, cid: int) -> TopicPlan | None:
        return self.plans.get(cid)

    # -- records -------------------------------------------------------------------------------

    def read_at(self, offset: int, n: int) -> bytes:
        self.fh.seek(offset)
        data = self.fh.read(n)
        if len(data) != n:
            raise _Corrupt(f"the file ends at byte {self.size}, inside a record at byte {offset}")
        return data

    def summary(self) -> list[_ChunkIndex] | None:
        """Schemas, channels and chunk indexes from the summary, or None without one."""
        if self.size < len(MAGIC) * 2 + _FOOTER_SIZE:
            return None
        tail = self.read_at(self.size - len(MAGIC) - _FOOTER_SIZE, _FOOTER_SIZE + len(MAGIC))
        if tail[-len(MAGIC):] != MAGIC or tail[0] != OP_FOOTER:
            self.summary_problem = ("truncated", "the file does not end with an MCAP footer "
                                    "(cut short, or still being written)")
            return None
        summary_start = _U64.unpack_from(tail, 9)[0]
        if summary_start == 0 or summary_start >= self.size:
            return None
        body = self.read_at(summary_start, self.size - len(MAGIC) - _FOOTER_SIZE - summary_start)
        schemas, channels, chunks = [], [], []
        counts: dict[int, int] = {}
        pos = 0
        while pos + 9 <= len(body):
            op, length = _REC.unpack_from(body, pos)
            if pos + 9 + length > len(body):
                self.summary_problem = ("corrupt", "the summary section is damaged")
                return None
            content = memoryview(body)[pos + 9:pos + 9 + length]
            try:
                if op == OP_SCHEMA:
                    schemas.append(_schema(content))
                elif op == OP_CHANNEL:
                    channels.append(_channel(content))
                elif op == OP_CHUNK_INDEX:
                    chunks.append(_chunk_index(content))
                elif op == OP_STATISTICS:
                    counts = _statistics(content)
            except _Corrupt:
                self.summary_problem = ("corrupt", "the summary section is damaged")
                return None
            pos += 9 + length
        if not chunks:
            return None  # unchunked, or no chunk indexes: scan the data section
        for s in schemas:
            self.add_schema(s)
        for ch in channels:
            self.add_channel(ch)
        for cid, n in counts.items():
            plan = self.plans.get(cid)
            if plan is not None and plan.active:
                plan.expect(n)
        return sorted(chunks, key=lambda ci: ci.offset)

    def header(self) -> None:
        head = self.read_at(0, min(self.size, 8 + 9 + 4096))
        if len(head) < 17 or head[8] != OP_HEADER:
            return
        try:
            length = _U64.unpack_from(head, 9)[0]
            if 17 + length <= len(head):
                c = _Cursor(memoryview(head)[17:17 + length])
                self.c.profile = c.string()
                self.c.library = c.string()
        except _Corrupt:
            pass

    # -- chunks --------------------------------------------------------------------------------

    def chunk(self, where: int, content: bytes | memoryview,
              index: dict[int, NDArray[np.uint64]] | None) -> None:
        """Process one chunk found by the linear scan (``content``: the record's content).

        ``index`` holds the chunk's Message Index records; without them the chunk's records
        are walked one by one.
        """
        if index is not None and not self._needed(index):
            self._index_times(index)
            self.c.chunks += 1
            return
        try:
            data, _ = _open_chunk(content)
        except _Corrupt as err:
            self._bad_chunk(where, str(err))
            return
        self._decoded_chunk(where, data, index)

    def _decoded_chunk(self, where: int, data: bytes,
                       index: dict[int, NDArray[np.uint64]] | None) -> None:
        try:
            if index is None or any(cid not in self.plans for cid in index):
                found = self._scan_records(data, index is None)
                if index is None:
                    index = found
            located = self._locate(data, index)
        except _Corrupt as err:
            self._bad_chunk(where, str(err))
            return
        self._index_times(index)
        for plan, starts, sizes, log_ns in located:
            self.c.messages += int(starts.size)
            self._feed(plan, data, starts, sizes, log_ns)
        self.c.chunks += 1

    def _index_times(self, index: dict[int, NDArray[np.uint64]]) -> None:
        """Log times of the channels that are not decoded, from the Message Index."""
        for cid, arr in index.items():
            p = self.plans.get(cid)
            if p is not None and not p.active:
                p.add_log_times(arr[:, 0].astype(np.int64))
                self.c.messages += int(arr.shape[0])

    def _chunk_note(self, where: int, what: str) -> None:
        msg = f"{self.path}: chunk at byte {where}: {what}"
        if self.asm.options.strict:
            raise LogError(msg + " (strict mode)")
        self.asm.issue("corrupt", "", msg)
        log.warning(msg)

    def _bad_chunk(self, where: int, why: str) -> None:
        self.c.bad_chunks += 1
        self.c.first_error = self.c.first_error or why
        msg = f"{self.path}: chunk at byte {where}: {why}; chunk skipped"
        if self.asm.options.strict:
            raise LogError(msg + " (strict mode)")
        self.asm.issue("corrupt", "", msg)
        log.warning(msg)

    def _scan_records(self, data: bytes, collect: bool) -> dict[int, NDArray[np.uint64]]:
        """Walk a chunk's records: register schemas and channels; message offsets if asked."""
        found: dict[int, list[tuple[int, int]]] = {}
        pos = 0
        n = len(data)
        while pos + 9 <= n:
            op, length = _REC.unpack_from(data, pos)
            end = pos + 9 + length
            if end > n:
                raise _Corrupt(f"a record at chunk offset {pos} runs past the chunk")
            if op == OP_MESSAGE:
                if collect:
                    cid = _U16.unpack_from(data, pos + 9)[0]
                    t = _U64.unpack_from(data, pos + 15)[0]
                    found.setdefault(int(cid), []).append((int(t), pos))
            elif op == OP_SCHEMA:
                self.add_schema(_schema(memoryview(data)[pos + 9:end]))
            elif op == OP_CHANNEL:
                self.add_channel(_channel(memoryview(data)[pos + 9:end]))
            pos = end
        return {cid: np.asarray(v, dtype=np.uint64).reshape(-1, 2) for cid, v in found.items()}

    def _locate(self, data: bytes, index: dict[int, NDArray[np.uint64]]) -> list[_Located]:
        """Payload offsets, sizes and log times of the decoded channels' messages in a chunk."""
        heads = byte_view(data, f"V{_MESSAGE_HEAD.itemsize}")
        n = len(data)
        out = []
        for cid, arr in index.items():
            plan = self.plans.get(cid)
            if plan is None or not plan.active:
                continue
            off = arr[:, 1].view(np.int64)
            if off.size and (off.min() < 0 or off.max() + 31 > n):
                raise _Corrupt(f"the message index of channel {cid} points outside the chunk")
            # one gather of opaque 23-byte elements (fast), then read as opcode, length,
            # channel, sequence, log time; the fields are copied out aligned
            head = heads[off].view(_MESSAGE_HEAD)
            length = head["length"].astype(np.int64)
            ok = (head["op"] == OP_MESSAGE) & (head["channel"] == cid) & (length >= 22) \
                & (off + 9 + length <= n)
            if not ok.all():
                raise _Corrupt(f"the message index of channel {cid} does not match the records")
            out.append((plan, off + 31, length - 22, head["log_time"].astype(np.int64)))
        return out

    def _feed(self, plan: TopicPlan, data: bytes | bytearray, starts: NDArray[np.int64],
              sizes: NDArray[np.int64], log_ns: NDArray[np.int64]) -> None:
        if plan.encoding == "cdr":
            plan.add_cdr(data, starts, sizes, log_ns)
        elif plan.encoding == "ros1":
            plan.add_ros1(data, starts, sizes, log_ns)
        elif plan.encoding == "json":
            plan.add_json([bytes(data[s:s + z]) for s, z in zip(starts.tolist(), sizes.tolist(),
                                                                  strict=True)], log_ns)

    # -- the two ways through the file ---------------------------------------------------------

    def indexed(self, chunks: list[_ChunkIndex]) -> None:
        """Read the chunks the summary lists, in file order, a group of chunks at a time.

        A worker thread reads the next groups' Message Indexes and chunks and decompresses
        them into reusable buffers (zstd, lz4 and crc32 release the GIL) while this thread
        decodes the current group. A group is decoded as one buffer: each channel's messages
        of all its chunks are located and decoded together.
        """
        self.c.indexed = True
        groups: list[list[_ChunkIndex]] = [[]]
        size = 0
        for ci in chunks:
            if groups[-1] and (size + ci.uncompressed_size > _GROUP_BYTES
                               or len(groups[-1]) >= _GROUP_CHUNKS):
                groups.append([])
                size = 0
            groups[-1].append(ci)
            size += ci.uncompressed_size
        buffers: SimpleQueue[bytearray] = SimpleQueue()
        for _ in range(_PREFETCH + 1):
            buffers.put(bytearray())
        with ThreadPoolExecutor(max_workers=1) as pool:
            ahead: deque[Future[_Group]] = deque()
            todo = iter(groups)
            for g in islice(todo, _PREFETCH):
                ahead.append(pool.submit(self._load_group, g, buffers))
            while ahead:
                group = ahead.popleft().result()
                nxt = next(todo, None)
                if nxt is not None:
                    ahead.append(pool.submit(self._load_group, nxt, buffers))
                try:
                    self._process_group(group)
                finally:
                    buffers.put(group.buf)

    def _load_group(self, chunks: list[_ChunkIndex], buffers: SimpleQueue[bytearray]) -> _Group:
        """Read the Message Indexes of some chunks and the chunks that are needed, decompressed
        one after the other into one buffer (runs in the worker)."""
        parts: list[_Part] = []
        for ci in chunks:
            try:
                index = None
                if ci.message_index and ci.message_index_length:
                    first = min(ci.message_index.values())
                    index = _message_indexes(self.read_at(first, ci.message_index_length))
                parts.append(_Part(ci, index))
            except _Corrupt as err:
                # the chunk itself carries every message (and its CRC): read it without
                parts.append(_Part(ci, None, note=f"message index unreadable ({err}); the "
                                                  "chunk was read without it"))
        needed = [p for p in parts if p.error is None
                  and (p.index is None or self._needed(p.index))]
        buf = buffers.get()
        total = sum(p.chunk.uncompressed_size for p in needed)
        if len(buf) < total:
            buf = bytearray(total)
        pos = 0
        for part in needed:
            try:
                size = self._decompress_into(self.read_at(part.chunk.offset, part.chunk.length),
                                             buf, pos)
            except _Corrupt as err:
                part.error = str(err)
                continue
            part.start, part.size = pos, size
            pos += size
        return _Group(parts, buf)

    def _decompress_into(self, record: bytes, buf: bytearray, pos: int) -> int:
        """Decompress a Chunk record into ``buf[pos:]``, check its size and CRC; its size."""
        c = _Cursor(record, 9)
        c.u64()
        c.u64()
        size = c.u64()
        crc = c.u32()
        comp = c.string()
        n = c.u64()
        if c.pos + n > len(record):
            raise _Corrupt("chunk records run past the record")
        if pos + size > len(buf):
            raise _Corrupt(f"chunk holds {size} bytes, more than its index says")
        src = memoryview(record)[c.pos:c.pos + n]
        out = memoryview(buf)[pos:pos + size]
        if comp == "zstd":
            import zstandard

            try:
                reader = zstandard.ZstdDecompressor().stream_reader(src, read_size=n)
                got = 0
                while got < size:
                    k = reader.readinto(out[got:])
                    if not k:
                        break
                    got += k
                extra = reader.read(1)
            except zstandard.ZstdError as err:
                raise _Corrupt(f"zstd decompression failed ({err})") from None
            if got != size or extra:
                raise _Corrupt(f"decompressed to {got if not extra else 'more than'} bytes, "
                               f"expected {size}")
        else:
            data = _decompress(comp, src, size)
            if len(data) != size:
                raise _Corrupt(f"decompressed to {len(data)} bytes, expected {size}")
            out[:] = data
        if crc and zlib.crc32(out) != crc:
            raise _Corrupt("CRC mismatch")
        return size

    def _needed(self, index: dict[int, NDArray[np.uint64]]) -> bool:
        for cid in index:
            p = self.plans.get(cid)
            if p is None or p.active:
                return True
        return False

    def _process_group(self, group: _Group) -> None:
        buf = group.buf
        whole: list[_Part] = []
        for part in group.parts:
            if part.note is not None and part.error is None:
                self._chunk_note(part.chunk.offset, part.note)
            if part.error is not None:
                self._bad_chunk(part.chunk.offset, part.error)
            elif part.start < 0:
                assert part.index is not None
                self._index_times(part.index)
                self.c.chunks += 1
            elif part.index is None or any(cid not in self.plans for cid in part.index):
                # no index, or channels defined inside the chunk: walk its records, after the
                # chunks before it so that the messages stay in file order
                self._located_parts(buf, whole)
                whole = []
                chunk = bytes(buf[part.start:part.start + part.size])
                self._decoded_chunk(part.chunk.offset, chunk, part.index)
            else:
                whole.append(part)
        self._located_parts(buf, whole)

    def _located_parts(self, buf: bytearray, whole: list[_Part]) -> None:
        """Feed indexed, decompressed chunks of a group in one batch."""
        if not whole:
            return
        try:
            located = self._locate_parts(buf, whole)
        except _Corrupt:
            for part in whole:  # find the damaged chunk: one at a time
                self._decoded_chunk(part.chunk.offset,
                                    bytes(buf[part.start:part.start + part.size]), part.index)
            return
        for part in whole:
            assert part.index is not None
            self._index_times(part.index)
            self.c.chunks += 1
        for plan, starts, sizes, log_ns in located:
            self.c.messages += int(starts.size)
            self._feed(plan, buf, starts, sizes, log_ns)

    def _locate_parts(self, buf: bytearray, parts: list[_Part]) -> list[_Located]:
        """:meth:`_locate` over several chunks decompressed into one buffer: the offsets of a
        channel in all of them, checked against the chunk each belongs to."""
        by_channel: dict[int, list[tuple[NDArray[np.uint64], _Part]]] = {}
        plans: dict[int, TopicPlan] = {}
        for part in parts:
            assert part.index is not None
            for cid, arr in part.index.items():
                plan = self.plans.get(cid)
                if plan is not None and plan.active:
                    by_channel.setdefault(cid, []).append((arr, part))
                    plans[cid] = plan
        heads = byte_view(buf, f"V{_MESSAGE_HEAD.itemsize}")
        out = []
        for cid, items in by_channel.items():
            offs = [arr[:, 1].view(np.int64) for arr, _ in items]
            local = np.concatenate(offs) if len(offs) > 1 else offs[0]
            counts = [o.shape[0] for o in offs]
            start = np.repeat(np.array([p.start for _, p in items], dtype=np.int64), counts)
            limit = np.repeat(np.array([p.size for _, p in items], dtype=np.int64), counts)
            if local.size and (local.min() < 0 or bool((local + 31 > limit).any())):
                raise _Corrupt(f"the message index of channel {cid} points outside a chunk")
            off = local + start
            head = heads[off].view(_MESSAGE_HEAD)
            length = head["length"].astype(np.int64)
            ok = (head["op"] == OP_MESSAGE) & (head["channel"] == cid) & (length >= 22) \
                & (local + 9 + length <= limit)
            if not ok.all():
                raise _Corrupt(f"the message index of channel {cid} does not match the records")
            out.append((plans[cid], off + 31, length - 22, head["log_time"].astype(np.int64)))
        return out

    def linear(self) -> None:
        pos = len(MAGIC)
        pending: tuple[int, bytes] | None = None
        pending_index: list[bytes] = []
        self.fh.seek(pos)

        def flush() -> None:
            nonlocal pending, pending_index
            if pending is not None:
                where, content = pending
                try:
                    index = _message_indexes(b"".join(pending_index)) if pending_index else None
                except _Corrupt:
                    index = None  # the chunk is walked record by record instead
                self.chunk(where, content, index or None)
            pending, pending_index = None, []

        while True:
            head = self.fh.read(9)
            if len(head) == 0:
                self._truncated(pos, None)
                break
            if len(head) < 9:
                self._truncated(pos, None)
                break
            op, length = _REC.unpack_from(head, 0)
            if op in (OP_FOOTER, OP_DATA_END):
                break
            if pos + 9 + length > self.size:
                self._truncated(pos, op)
                break
            if op != OP_MESSAGE_INDEX:
                flush()
            content = self.fh.read(length)
            if op == OP_CHUNK:
                pending = (pos, content)
            elif op == OP_MESSAGE_INDEX and pending is not None:
                pending_index.append(head + content)
            else:
                try:
                    self._record(pos, op, content)
                except _Corrupt as err:
                    self._bad_chunk(pos, f"malformed {_NAMES.get(op, 'record')} record ({err})")
            pos += 9 + length
        flush()

    def _record(self, pos: int, op: int, content: bytes) -> None:
        """A record outside chunks (other than Chunk and Message Index) in the linear scan."""
        if op == OP_SCHEMA:
            self.add_schema(_schema(content))
        elif op == OP_CHANNEL:
            self.add_channel(_channel(content))
        elif op == OP_MESSAGE:
            self._loose(content)
        elif op == OP_HEADER and pos == len(MAGIC):
            c = _Cursor(content)
            self.c.profile = c.string()
            self.c.library = c.string()

    def note_summary(self) -> None:
        """Report a missing or damaged summary after the data section was read without it."""
        assert self.summary_problem is not None
        kind, what = self.summary_problem
        msg = f"{self.path}: {what}; the messages were read by scanning the data section"
        if self.asm.options.strict:
            raise LogError(msg + " (strict mode)")
        self.asm.issue(kind, "", msg)
        log.warning(msg)

    def _truncated(self, pos: int, op: int | None) -> None:
        self.truncation_noted = True
        what = f"inside a {_NAMES.get(op, 'record')} record at byte {pos}" if op is not None \
            else f"at byte {pos}, before the summary and footer"
        msg = (f"{self.path}: the file is truncated: it ends {what} (file size {self.size}); "
               f"read the intact part")
        if self.asm.options.strict:
            raise LogError(msg + " (strict mode)")
        self.asm.issue("truncated", "", msg)
        log.warning(msg)

    def _loose(self, content: bytes) -> None:
        c = _Cursor(content)
        cid = c.u16()
        c.u32()
        t = c.u64()
        c.u64()
        self.loose.setdefault(cid, []).append((t, content[22:]))

    def flush_loose(self) -> None:
        """Decode the messages found outside chunks (unchunked files)."""
        for cid, items in self.loose.items():
            plan = self.plans.get(cid)
            if plan is None:
                continue
            log_ns = np.asarray([t for t, _ in items], dtype=np.int64)
            self.c.messages += len(items)
            if not plan.active:
                plan.add_log_times(log_ns)
                continue
            sizes = np.asarray([len(d) for _, d in items], dtype=np.int64)
            starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
            self._feed(plan, b"".join(d for _, d in items), starts, sizes, log_ns)
        self.loose = {}


def read_into(path: Path, asm: RosAssembler, scan: bool = False) -> McapContents:
    """Read one MCAP file into an assembler (used for MCAP files and ROS 2 bags).

    Args:
        path: the file.
        asm: receives the topics and messages.
        scan: walk the records from the start even when the summary is intact.

    Raises:
        LogError: not an MCAP file, unreadable, or (strict mode) damaged.
    """
    contents = McapContents()
    try:
        fh = path.open("rb")
    except OSError as err:
        raise LogError(f"{path}: cannot read ({err.strerror})") from None
    with fh:
        size = path.stat().st_size
        magic = fh.read(len(MAGIC))
        if magic != MAGIC:
            raise LogError(f"{path}: expected the MCAP magic bytes, got {magic[:8]!r}")
        r = _Reader(path, fh, size, asm, contents)
        try:
            r.header()
            chunks = None if scan else r.summary()
            if chunks is not None:
                r.indexed(chunks)
            else:
                r.linear()
                if r.summary_problem is not None and not r.truncation_noted:
                    r.note_summary()
            r.flush_loose()
        except OSError as err:
            raise LogError(f"{path}: cannot read ({err.strerror or err})") from None
    if contents.bad_chunks and not contents.chunks and not contents.messages:
        raise LogError(f"{path}: no readable chunk ({contents.bad_chunks} corrupt: "
                       f"{contents.first_error})")
    return contents


def read(path: Path, options: ReadOptions) -> Recording:
    """Read an MCAP file.

    Args:
        path: the ``.mcap`` file.
        options: stream overrides, frame convention, wanted streams (``frozenset()`` for the
            topic table only, which reads no message payload when the file is indexed).

    Returns:
        The Recording; ``metadata`` holds ``profile``, ``library``, ``chunks`` and
        ``indexed``.

    Raises:
        LogError: unreadable file, bad override, or (strict mode) a damaged file.
    """
    p = Path(path)
    asm = RosAssembler(p, "mcap", options)
    contents = read_into(p, asm)
    asm.metadata.update(profile=contents.profile, library=contents.library,
                        chunks=contents.chunks, indexed=contents.indexed)
    return asm.finish()



@dataclass(frozen=True)
class RawMessages:
    """The messages of one topic as the record-level parser finds them.

    Attributes:
        topic: topic name.
        msgtype: schema name.
        encoding: message encoding (``cdr``, ``ros1``, ``json``...).
        log_ns: (n,) log times (ns), in file order.
        data: the n payloads, byte for byte (CDR with its encapsulation header).
    """

    topic: str
    msgtype: str
    encoding: str
    log_ns: NDArray[np.int64]
    data: list[bytes]


class _RawPlan(TopicPlan):
    def __init__(self, owner: RosAssembler, topic: str, msgtype: str, encoding: str) -> None:
        super().__init__(owner, topic, msgtype, encoding, None, None)
        self.times: list[NDArray[np.int64]] = []
        self.payloads: list[bytes] = []

    @property
    def active(self) -> bool:
        return True

    def add_cdr(self, buf: Any, starts: NDArray[Any], sizes: NDArray[Any],
                log_ns: NDArray[Any]) -> None:
        self.times.append(np.asarray(log_ns, dtype=np.int64))
        self.payloads.extend(bytes(buf[s:s + z]) for s, z in zip(starts.tolist(), sizes.tolist(),
                                                                 strict=True))

    add_ros1 = add_cdr

    def add_json(self, datas: Sequence[bytes], log_ns: NDArray[Any]) -> None:
        self.times.append(np.asarray(log_ns, dtype=np.int64))
        self.payloads.extend(datas)


class _RawCollector(RosAssembler):
    def add_topic(self, topic: str, msgtype: str, encoding: str,
                  registry: MsgRegistry | None, note: str | None = None) -> TopicPlan:
        key = (topic, msgtype)
        plan = self.plans.get(key)
        if plan is None:
            plan = self.plans[key] = _RawPlan(self, topic, msgtype, encoding)
        return plan


def raw_messages(path: str | Path, scan: bool = False) -> dict[str, RawMessages]:
    """Every message of an MCAP file as located by this module's record parser, undecoded.

    Args:
        path: the file.
        scan: walk the records from the start instead of using the summary and indexes.

    Returns:
        ``{topic: RawMessages}``.

    Raises:
        LogError: unreadable file.
    """
    p = Path(path)
    asm = _RawCollector(p, "mcap", ReadOptions())
    read_into(p, asm, scan=scan)
    out = {}
    for (topic, msgtype), plan in asm.plans.items():
        assert isinstance(plan, _RawPlan)
        times = np.concatenate(plan.times) if plan.times else np.empty(0, dtype=np.int64)
        out[topic] = RawMessages(topic, msgtype, plan.encoding, times, plan.payloads)
    return out
