"""Chunked, zstd-compressed MCAP files of many small messages, assembled with numpy.

The ``mcap`` library's ``Writer`` takes one message per call, 14-21 µs each on this machine: a
1-hour replay at 500 Hz has some 5.6 million messages, 80-120 s of writing for a file that the
replay itself computes in about 10 s. This module writes the same records with the messages of
a chunk laid out by whole-array operations: every message of a fixed-size topic is one row of
an array, and consecutive fixed-size topics with the same stamps are written side by side, one
row of each per unit, so that a chunk is joined from a few blocks. Header, Schema, Channel,
ChunkIndex, Statistics, Metadata, MetadataIndex, DataEnd, SummaryOffset and Footer records
are written by ``mcap.records``; the Message, Message Index and Chunk records, whose layouts
are fixed, are packed here. The file is what the ``Writer`` writes with chunking, zstd and
every index: messages in log-time order (ties in channel order) in chunks of about
``chunk_size`` uncompressed bytes (with their CRC), each followed by its message indexes; the
summary repeats the schemas and channels and holds the statistics, the chunk and metadata
indexes and the summary offsets, with the summary CRC. Schemas and channels are written once
after the header, outside the chunks (which the specification allows). Each chunk is
compressed in a worker thread while the next is assembled. The tests read its files back with
the ``mcap`` readers (CRCs checked), ``mcap_ros2``'s decoder, rosbags and wrenchid's reader,
check every index entry against the record it points at, and compare the files with the
``Writer``'s.
"""

from __future__ import annotations

import itertools
import struct
import zlib
from collections import deque
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import IO

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.records import (
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from numpy.typing import NDArray

__all__ = ["CHUNK_SIZE", "McapTopic", "write_mcap"]

CHUNK_SIZE = 1024 * 1024
"""Uncompressed bytes per chunk (the ``mcap`` Writer's default)."""

MAGIC = b"\x89MCAP0\r\n"
_OP_MESSAGE, _OP_MESSAGE_INDEX = 0x05, 0x07
_OP_SCHEMA, _OP_CHANNEL, _OP_STATISTICS, _OP_CHUNK_INDEX, _OP_METADATA_INDEX = 3, 4, 11, 8, 13
_OP_FOOTER, _OP_CHUNK = 0x02, 0x06
_MESSAGE_HEAD = np.dtype([("op", "u1"), ("length", "<u8"), ("channel", "<u2"),
                          ("sequence", "<u4"), ("log_time", "<u8"), ("publish_time", "<u8")])
"""The fixed part of a Message record (31 bytes, packed)."""

Int64Array = NDArray[np.int64]
Payloads = Callable[[Int64Array], "NDArray[np.uint8] | Sequence[bytes]"]


@dataclass(frozen=True)
class McapTopic:
    """One channel and its messages.

    Attributes:
        topic: the topic name.
        schema_name: ``pkg/msg/Type``.
        schema: the ``ros2msg`` definition text.
        log_time: (n,) non-decreasing stamps (ns); also the publish times.
        payload: ``rows -> messages``: an (m, k) byte array for a fixed size ``size``, or a
            sequence of m ``bytes``.
        size: bytes per message (int), or (n,) sizes.
        metadata: the channel's metadata.
    """

    topic: str
    schema_name: str
    schema: str
    log_time: Int64Array
    payload: Payloads
    size: int | Int64Array
    metadata: Mapping[str, str] = field(default_factory=dict)

    @classmethod
    def of_messages(cls, topic: str, schema_name: str, schema: str, log_time: Sequence[int],
                    messages: Sequence[bytes]) -> McapTopic:
        """A topic of messages serialised one by one."""
        msgs = list(messages)
        sizes = np.array([len(m) for m in msgs], dtype=np.int64)
        return cls(topic, schema_name, schema, np.asarray(log_time, dtype=np.int64),
                   lambda rows: [msgs[int(r)] for r in rows], sizes)

    def sizes(self) -> Int64Array:
        """(n,) bytes of each message."""
        if isinstance(self.size, int):
            return np.full(len(self.log_time), self.size, dtype=np.int64)
        return np.asarray(self.size, dtype=np.int64)


@dataclass(frozen=True)
class _Source:
    """Topics whose messages are written side by side: one topic, or consecutive fixed-size
    topics with the same stamps, whose messages of one row form one unit of the file."""

    members: tuple[int, ...]
    log_time: Int64Array
    sizes: Int64Array  # (n,) bytes of a unit, records included
    member_sizes: tuple[Int64Array, ...]  # (n,) bytes of each member's records


def _sources(topics: Sequence[McapTopic]) -> list[_Source]:
    groups: list[list[int]] = []
    for i, tp in enumerate(topics):
        prev = topics[groups[-1][-1]] if groups else None
        if (prev is not None and isinstance(tp.size, int) and isinstance(prev.size, int)
                and np.array_equal(prev.log_time, tp.log_time)):
            groups[-1].append(i)
        else:
            groups.append([i])
    out = []
    for g in groups:
        member = tuple(topics[i].sizes() + _MESSAGE_HEAD.itemsize for i in g)
        out.append(_Source(tuple(g), np.asarray(topics[g[0]].log_time, np.int64),
                           np.sum(member, axis=0), member))
    return out


def _records(topics: Sequence[McapTopic], src: _Source, rows: Int64Array
             ) -> NDArray[np.uint8] | list[bytes]:
    """The Message records of ``rows`` of a source: (m, unit bytes), or one bytes per row."""
    blocks: list[NDArray[np.uint8]] = []
    for i in src.members:
        payload = topics[i].payload(rows)
        head = np.zeros(rows.size, dtype=_MESSAGE_HEAD)
        head["op"] = _OP_MESSAGE
        head["channel"] = i + 1
        head["sequence"] = rows
        head["log_time"] = src.log_time[rows]
        head["publish_time"] = src.log_time[rows]
        if not isinstance(payload, np.ndarray):
            head["length"] = [_MESSAGE_HEAD.itemsize - 9 + len(d) for d in payload]
            return [h.tobytes() + bytes(d) for h, d in zip(head, payload, strict=True)]
        head["length"] = _MESSAGE_HEAD.itemsize - 9 + payload.shape[1]
        blocks += [head.view(np.uint8).reshape(rows.size, -1), payload]
    return np.concatenate(blocks, axis=1)


def _chunk(topics: Sequence[McapTopic], sources: Sequence[_Source], which: Int64Array,
           rows: Int64Array, total: int) -> bytes:
    """The records of one chunk: the units ``rows`` of ``sources[which]``, in this order.

    Within a chunk the rows of a source are consecutive, so each source's records are built
    at once and joined in runs of consecutive units.
    """
    brk = (np.flatnonzero((np.diff(which) != 0) | (np.diff(rows) != 1)) + 1).tolist()
    which_l, rows_l = which.tolist(), rows.tolist()
    built: dict[int, tuple[int, memoryview | list[bytes], int]] = {}
    for s in np.unique(which).tolist():
        sel = rows[which == s]
        recs = _records(topics, sources[s], np.arange(sel[0], sel[-1] + 1))
        if isinstance(recs, np.ndarray):
            built[s] = (int(sel[0]), memoryview(recs.tobytes()), recs.shape[1])
        else:
            built[s] = (int(sel[0]), recs, 0)
    pieces: list[bytes | memoryview] = []
    for a, b in itertools.pairwise([0, *brk, len(which_l)]):
        first, recs_s, unit = built[which_l[a]]
        r0, r1 = rows_l[a] - first, rows_l[b - 1] - first + 1
        if isinstance(recs_s, memoryview):
            pieces.append(recs_s[r0 * unit:r1 * unit])
        else:
            pieces.extend(recs_s[r0:r1])
    data = b"".join(pieces)
    if len(data) != total:  # pragma: no cover - the sizes are computed from the same payloads
        raise AssertionError(f"chunk of {len(data)} bytes, expected {total}")
    return data


def _index_entries(sources: Sequence[_Source], which: Int64Array, rows: Int64Array,
                   starts: Int64Array) -> dict[int, tuple[Int64Array, Int64Array]]:
    """``{channel id: (log times, offsets in the chunk)}`` of the units of one chunk."""
    out = {}
    for s in np.unique(which).tolist():
        sel = which == s
        r, offset = rows[sel], starts[sel].copy()
        src = sources[s]
        for i, sizes in zip(src.members, src.member_sizes, strict=True):
            out[i + 1] = (src.log_time[r], offset.copy())
            offset += sizes[r]
    return out


def _message_index(channel: int, times: Int64Array, offsets: Int64Array) -> bytes:
    pairs = np.empty((times.size, 2), dtype="<u8")
    pairs[:, 0] = times
    pairs[:, 1] = offsets
    n = pairs.nbytes
    return struct.pack("<BQHI", _OP_MESSAGE_INDEX, 2 + 4 + n, channel, n) + pairs.tobytes()


class _Output:
    """The stream being written, its position and the summary being gathered."""

    def __init__(self, stream: IO[bytes]) -> None:
        self.stream = stream
        self.pos = 0
        self.rb = RecordBuilder()
        self.chunk_indexes: list[ChunkIndex] = []
        self.metadata_indexes: list[MetadataIndex] = []

    def write(self, data: bytes) -> int:
        """Write ``data``; returns the offset it was written at."""
        at = self.pos
        self.stream.write(data)
        self.pos += len(data)
        return at

    def take(self) -> bytes:
        """The records built so far in :attr:`rb` (emptied)."""
        data: bytes = self.rb.end()  # type: ignore[no-untyped-call]
        return data

    def record(self, rec: Header | Schema | Channel | Metadata | DataEnd) -> int:
        rec.write(self.rb)
        return self.write(self.take())


@dataclass(frozen=True)
class _Built:
    """One chunk's uncompressed records, its time span and its message index entries."""

    data: bytes
    start_time: int
    end_time: int
    entries: dict[int, tuple[Int64Array, Int64Array]]


def _built_chunks(topics: Sequence[McapTopic], chunk_size: int) -> Iterator[_Built]:
    """The chunks of the file in order: messages in log-time order (ties in channel order)
    cut where the running size passes a multiple of ``chunk_size``."""
    sources = _sources(topics)
    times = np.concatenate([s.log_time for s in sources])
    which = np.concatenate([np.full(s.log_time.size, i, np.int64) for i, s in enumerate(sources)])
    rows = np.concatenate([np.arange(s.log_time.size, dtype=np.int64) for s in sources])
    order = np.lexsort((which, times))
    times, which, rows = times[order], which[order], rows[order]
    size = np.concatenate([s.sizes for s in sources])[order]
    ends = np.cumsum(size)
    starts = ends - size
    cut = np.flatnonzero(np.diff(starts // chunk_size)) + 1
    for a, b in itertools.pairwise([0, *cut.tolist(), int(times.size)]):
        local = starts[a:b] - starts[a]
        data = _chunk(topics, sources, which[a:b], rows[a:b], int(ends[b - 1] - starts[a]))
        yield _Built(data, int(times[a:b].min()), int(times[a:b].max()),
                     _index_entries(sources, which[a:b], rows[a:b], local))


def _chunk_head(built: _Built, compressed: bytes, crc: int) -> bytes:
    """A Chunk record up to its data (the layout ``mcap.records.Chunk`` writes)."""
    body = 8 + 8 + 8 + 4 + 4 + 4 + 8 + len(compressed)
    return struct.pack("<BQQQQII4sQ", _OP_CHUNK, body, built.start_time, built.end_time,
                       len(built.data), crc, 4, b"zstd", len(compressed))


def _write_chunks(out: _Output, topics: Sequence[McapTopic], chunk_size: int,
                  level: int) -> None:
    """Write every chunk and its message indexes; each chunk is compressed (and its CRC
    computed) in a worker thread while the next one is assembled."""
    zc = zstandard.ZstdCompressor(level=level)

    def pack(data: bytes) -> tuple[bytes, int]:
        return zc.compress(data), zlib.crc32(data)

    def flush(built: _Built, packed: tuple[bytes, int]) -> None:
        compressed, crc = packed
        chunk_at = out.write(_chunk_head(built, compressed, crc))
        out.write(compressed)
        index_at = out.pos
        offsets = {ch: out.write(_message_index(ch, t, o))
                   for ch, (t, o) in sorted(built.entries.items())}
        out.chunk_indexes.append(ChunkIndex(
            message_start_time=built.start_time, message_end_time=built.end_time,
            chunk_start_offset=chunk_at, chunk_length=index_at - chunk_at,
            message_index_offsets=offsets, message_index_length=out.pos - index_at,
            compression="zstd", compressed_size=len(compressed),
            uncompressed_size=len(built.data)))

    pending: deque[tuple[_Built, Future[tuple[bytes, int]]]] = deque()
    with ThreadPoolExecutor(max_workers=1) as pool:
        for built in _built_chunks(topics, chunk_size):
            pending.append((built, pool.submit(pack, built.data)))
            if len(pending) > 1:
                done, fut = pending.popleft()
                flush(done, fut.result())
        while pending:
            done, fut = pending.popleft()
            flush(done, fut.result())


def _write_summary(out: _Output, schemas: Sequence[Schema], channels: Sequence[Channel],
                   stats: Statistics) -> None:
    """The summary section (schemas, channels, statistics, indexes, offsets) and the footer."""
    start = out.pos
    body = bytearray()
    groups: list[SummaryOffset] = []
    for opcode, recs in ((_OP_SCHEMA, schemas), (_OP_CHANNEL, channels),
                         (_OP_STATISTICS, [stats]), (_OP_CHUNK_INDEX, out.chunk_indexes),
                         (_OP_METADATA_INDEX, out.metadata_indexes)):
        if not recs:
            continue
        for rec in recs:
            rec.write(out.rb)
        data = out.take()
        groups.append(SummaryOffset(group_opcode=opcode, group_start=start + len(body),
                                    group_length=len(data)))
        body += data
    offsets_at = start + len(body)
    for g in groups:
        g.write(out.rb)
    body += out.take()
    crc = zlib.crc32(bytes(body))
    crc = zlib.crc32(struct.pack("<BQQQ", _OP_FOOTER, 20, start, offsets_at), crc)
    out.write(bytes(body))
    Footer(summary_start=start, summary_offset_start=offsets_at, summary_crc=crc).write(out.rb)
    out.write(out.take())
    out.write(MAGIC)


def write_mcap(stream: IO[bytes], topics: Sequence[McapTopic],
               metadata: Mapping[str, Mapping[str, str]] | None = None, *,
               chunk_size: int = CHUNK_SIZE, level: int = 1, profile: str = "ros2",
               library: str = "wrenchid") -> None:
    """Write an MCAP file of ``topics`` (``ros2msg`` schemas, ``cdr`` messages) to ``stream``.

    Args:
        stream: a binary stream, written from its current position on.
        topics: the channels, numbered 1, 2, ... in this order; one schema per distinct
            schema name.
        metadata: ``{name: {key: value}}`` Metadata records.
        chunk_size: uncompressed bytes per chunk.
        level: zstd compression level (1: on replay results no larger than 3, and faster).
        profile: the MCAP profile.
        library: the writer's name in the header.

    Raises:
        ValueError: a topic whose stamps go backwards.
    """
    for tp in topics:
        if np.any(np.diff(tp.log_time) < 0):
            raise ValueError(f"{tp.topic}: expected non-decreasing log times")
    out = _Output(stream)
    out.write(MAGIC)
    out.record(Header(profile=profile, library=library))
    schema_ids: dict[str, int] = {}
    schemas: list[Schema] = []
    channels: list[Channel] = []
    for i, tp in enumerate(topics):
        if tp.schema_name not in schema_ids:
            schema_ids[tp.schema_name] = len(schemas) + 1
            schemas.append(Schema(id=len(schemas) + 1, name=tp.schema_name, encoding="ros2msg",
                                  data=tp.schema.encode()))
            out.record(schemas[-1])
        channels.append(Channel(id=i + 1, schema_id=schema_ids[tp.schema_name], topic=tp.topic,
                                message_encoding="cdr", metadata=dict(tp.metadata)))
        out.record(channels[-1])
    if topics:
        _write_chunks(out, topics, chunk_size, level)
    counts = [len(t.log_time) for t in topics]
    for name, data in (metadata or {}).items():
        at = out.record(Metadata(name=name, metadata=dict(data)))
        out.metadata_indexes.append(MetadataIndex(offset=at, length=out.pos - at, name=name))
    out.record(DataEnd(data_section_crc=0))
    times = [t.log_time for t in topics if len(t.log_time)]
    stats = Statistics(
        message_count=sum(counts), schema_count=len(schemas), channel_count=len(channels),
        attachment_count=0, metadata_count=len(out.metadata_indexes),
        chunk_count=len(out.chunk_indexes),
        message_start_time=int(min(t.min() for t in times)) if times else 0,
        message_end_time=int(max(t.max() for t in times)) if times else 0,
        channel_message_counts={i + 1: c for i, c in enumerate(counts) if c})
    _write_summary(out, schemas, channels, stats)
