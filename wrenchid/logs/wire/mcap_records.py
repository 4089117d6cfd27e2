"""MCAP records (https://mcap.dev/spec): their layouts, and the summary section.

Every record is an opcode byte, a uint64 content length and the content; integers are little
endian, strings a uint32 length and UTF-8 bytes. This module parses the records the reader
needs (Header, Schema, Channel, Chunk Index, Statistics, Message Index) and the summary
section at the end of the file, whose Schema, Channel and Chunk Index records drive an indexed
read. A record that is shorter than its fields raises :class:`Corrupt`.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "FOOTER_SIZE",
    "MAGIC",
    "RECORD_NAMES",
    "Channel",
    "ChunkIndex",
    "Corrupt",
    "Cursor",
    "Schema",
    "Summary",
    "channel_record",
    "chunk_index_record",
    "message_indexes",
    "read_summary",
    "schema_record",
    "statistics_record",
]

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
RECORD_NAMES = {1: "Header", 2: "Footer", 3: "Schema", 4: "Channel", 5: "Message", 6: "Chunk",
                7: "Message Index", 8: "Chunk Index", 9: "Attachment", 10: "Attachment Index",
                11: "Statistics", 12: "Metadata", 13: "Metadata Index", 14: "Summary Offset",
                15: "Data End"}
"""Opcode -> record name, for messages."""

U16 = struct.Struct("<H")
U32 = struct.Struct("<I")
U64 = struct.Struct("<Q")
REC = struct.Struct("<BQ")
"""Opcode and content length: the 9 bytes that start every record."""
FOOTER_SIZE = 1 + 8 + 8 + 8 + 4


class Corrupt(Exception):
    """A record, chunk or index that does not parse; the message says why."""


class Cursor:
    """Reads the fields of one record's content in order."""

    __slots__ = ("buf", "pos")

    def __init__(self, buf: bytes | memoryview, pos: int = 0) -> None:
        self.buf = buf
        self.pos = pos

    def _need(self, n: int) -> None:
        if self.pos + n > len(self.buf):
            raise Corrupt("record shorter than its fields")

    def u16(self) -> int:
        """The next uint16."""
        self._need(2)
        v = U16.unpack_from(self.buf, self.pos)[0]
        self.pos += 2
        return int(v)

    def u32(self) -> int:
        """The next uint32."""
        self._need(4)
        v = U32.unpack_from(self.buf, self.pos)[0]
        self.pos += 4
        return int(v)

    def u64(self) -> int:
        """The next uint64."""
        self._need(8)
        v = U64.unpack_from(self.buf, self.pos)[0]
        self.pos += 8
        return int(v)

    def raw(self, n: int) -> bytes:
        """The next ``n`` bytes."""
        self._need(n)
        v = bytes(self.buf[self.pos:self.pos + n])
        self.pos += n
        return v

    def string(self) -> str:
        """The next string (uint32 length, UTF-8)."""
        return self.raw(self.u32()).decode("utf-8", errors="replace")

    def strmap(self) -> dict[str, str]:
        """The next string map (uint32 byte length, then key, value strings)."""
        end = self.u32() + self.pos
        out = {}
        while self.pos < end:
            k = self.string()
            out[k] = self.string()
        return out


@dataclass
class Schema:
    """A Schema record: id, type name, encoding (``ros2msg``...), definition bytes."""

    id: int
    name: str
    encoding: str
    data: bytes


@dataclass
class Channel:
    """A Channel record: id, schema id, topic, message encoding (``cdr``, ``ros1``...)."""

    id: int
    schema_id: int
    topic: str
    encoding: str


@dataclass
class ChunkIndex:
    """A Chunk Index record.

    Attributes:
        start: first message log time (ns).
        end: last message log time (ns).
        offset: file offset of the Chunk record.
        length: length of the Chunk record (bytes, with its 9-byte head).
        message_index: channel -> file offset of its Message Index record.
        message_index_length: total length of the chunk's Message Index records (bytes).
        compression: ``""``, ``zstd`` or ``lz4``.
        uncompressed_size: size of the chunk's records (bytes).
    """

    start: int
    end: int
    offset: int
    length: int
    message_index: dict[int, int]
    message_index_length: int
    compression: str
    uncompressed_size: int = 0


def schema_record(content: bytes | memoryview) -> Schema:
    """Parse a Schema record's content."""
    c = Cursor(content)
    sid = c.u16()
    name = c.string()
    enc = c.string()
    data = c.raw(c.u32())
    return Schema(sid, name, enc, data)


def channel_record(content: bytes | memoryview) -> Channel:
    """Parse a Channel record's content."""
    c = Cursor(content)
    cid = c.u16()
    sid = c.u16()
    topic = c.string()
    enc = c.string()
    return Channel(cid, sid, topic, enc)


def chunk_index_record(content: bytes | memoryview) -> ChunkIndex:
    """Parse a Chunk Index record's content."""
    c = Cursor(content)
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
    return ChunkIndex(start, end, offset, length, mi, mil, comp, usize)


def statistics_record(content: bytes | memoryview) -> dict[int, int]:
    """The per-channel message counts of a Statistics record."""
    c = Cursor(content)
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


def message_indexes(buf: bytes | memoryview) -> dict[int, NDArray[np.uint64]]:
    """Message Index records (one after the other) -> ``{channel: (n, 2) [log_time, offset]}``."""
    out: dict[int, NDArray[np.uint64]] = {}
    pos = 0
    while pos + 9 <= len(buf):
        op, length = REC.unpack_from(buf, pos)
        if op != OP_MESSAGE_INDEX or pos + 9 + length > len(buf):
            # the chunk index says these bytes hold Message Index records only
            raise Corrupt(f"byte {pos} of the message indexes is not a Message Index record")
        cid = U16.unpack_from(buf, pos + 9)[0]
        n = U32.unpack_from(buf, pos + 11)[0]
        if n % 16 or 6 + n > length:
            raise Corrupt("malformed Message Index record")
        arr = np.frombuffer(buf, dtype="<u8", count=n // 8, offset=pos + 15).reshape(-1, 2)
        prev = out.get(int(cid))
        out[int(cid)] = arr if prev is None else np.concatenate([prev, arr])
        pos += 9 + length
    return out


@dataclass
class Summary:
    """What the summary section lists.

    Attributes:
        schemas: the Schema records.
        channels: the Channel records.
        chunks: the Chunk Index records, in file order.
        counts: channel -> message count, from the Statistics record (empty without one).
    """

    schemas: list[Schema] = field(default_factory=list)
    channels: list[Channel] = field(default_factory=list)
    chunks: list[ChunkIndex] = field(default_factory=list)
    counts: dict[int, int] = field(default_factory=dict)


ReadAt = Callable[[int, int], bytes]
"""``read_at(offset, n)``: ``n`` bytes of the file from ``offset`` (raises Corrupt when short)."""


def read_summary(read_at: ReadAt, size: int) -> tuple[Summary | None, tuple[str, str] | None]:
    """The summary section of a file of ``size`` bytes.

    Returns:
        ``(summary, problem)``: the summary, or None when the file has none that can drive the
        read (no footer, no summary, no Chunk Index records: the data section must be
        scanned); ``problem`` is ``(issue kind, what)`` when that is damage to report
        (``truncated``: no footer; ``corrupt``: a damaged summary), else None.
    """
    if size < len(MAGIC) * 2 + FOOTER_SIZE:
        return None, None
    tail = read_at(size - len(MAGIC) - FOOTER_SIZE, FOOTER_SIZE + len(MAGIC))
    if tail[-len(MAGIC):] != MAGIC or tail[0] != OP_FOOTER:
        return None, ("truncated", "the file does not end with an MCAP footer "
                                   "(cut short, or still being written)")
    summary_start = U64.unpack_from(tail, 9)[0]
    if summary_start == 0 or summary_start >= size:
        return None, None
    body = read_at(summary_start, size - len(MAGIC) - FOOTER_SIZE - summary_start)
    damaged = ("corrupt", "the summary section is damaged")
    out = Summary()
    pos = 0
    while pos + 9 <= len(body):
        op, length = REC.unpack_from(body, pos)
        if pos + 9 + length > len(body):
            return None, damaged
        content = memoryview(body)[pos + 9:pos + 9 + length]
        try:
            if op == OP_SCHEMA:
                out.schemas.append(schema_record(content))
            elif op == OP_CHANNEL:
                out.channels.append(channel_record(content))
            elif op == OP_CHUNK_INDEX:
                out.chunks.append(chunk_index_record(content))
            elif op == OP_STATISTICS:
                out.counts = statistics_record(content)
        except Corrupt:
            return None, damaged
        pos += 9 + length
    if not out.chunks:
        return None, None  # unchunked, or no chunk indexes: scan the data section
    out.chunks.sort(key=lambda ci: ci.offset)
    return out, None
