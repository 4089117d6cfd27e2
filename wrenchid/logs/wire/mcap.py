"""The MCAP record reader: from the bytes of a file to the messages of each channel.

When the summary section is intact (:func:`~wrenchid.logs.wire.mcap_records.read_summary`),
its Schema, Channel and Chunk Index records drive the read: chunks are read once, in groups
decompressed ahead by a worker thread (:mod:`wrenchid.logs.wire.mcap_chunks`); the Message
Index records locate the messages of each channel (:mod:`wrenchid.logs.wire.mcap_messages`),
and the payloads of a channel in a whole group reach its sink
(:class:`~wrenchid.logs.wire.sink.MessageSink`) together, straight out of the buffer. Chunks
holding no active channel are not decompressed (their Message Index gives the log times).
Without a summary (a truncated file, a writer killed before the end) the records are scanned
from the start, and the intact part is read.

Damage is reported, not fatal: a truncated file and a chunk whose CRC or decompression fails go
to the handler's ``report`` (``truncated``, ``corrupt``), which may raise; a file with no
readable chunk is an error.

:func:`read_mcap` reads a file for a :class:`McapHandler` (which turns channels into sinks);
:func:`raw_messages` gives every message's bytes, for checks against other readers.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, Protocol

import numpy as np
from numpy.typing import NDArray

from wrenchid.errors import LogError
from wrenchid.logs.wire.mcap_chunks import (
    Group,
    MessageIndex,
    Part,
    group_chunks,
    load_group,
    open_chunk,
    run_prefetched,
)
from wrenchid.logs.wire.mcap_messages import (
    DataRecord,
    Truncation,
    data_records,
    locate,
    locate_parts,
    scan_chunk,
)
from wrenchid.logs.wire.mcap_records import (
    MAGIC,
    OP_CHANNEL,
    OP_CHUNK,
    OP_HEADER,
    OP_MESSAGE,
    OP_SCHEMA,
    RECORD_NAMES,
    U64,
    Channel,
    ChunkIndex,
    Corrupt,
    Cursor,
    Schema,
    channel_record,
    read_summary,
    schema_record,
)
from wrenchid.logs.wire.sink import MessageSink

__all__ = ["McapContents", "McapHandler", "RawMessages", "raw_messages", "read_mcap"]

log = logging.getLogger(__name__)


@dataclass
class McapContents:
    """What was found while reading one MCAP file (several files feed one handler in ROS 2
    bags split into several MCAP files).

    Attributes:
        chunks: chunks read.
        bad_chunks: chunks skipped as corrupt.
        messages: messages located.
        profile: the Header record's profile.
        library: the Header record's library.
        indexed: whether the summary drove the read.
        first_error: why the first bad chunk was skipped.
        schemas: the Schema records by id.
        channels: the Channel records by id.
    """

    chunks: int = 0
    bad_chunks: int = 0
    messages: int = 0
    profile: str = ""
    library: str = ""
    indexed: bool = False
    first_error: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)


class McapHandler(Protocol):
    """What :func:`read_mcap` reads a file for."""

    def channel(self, channel: Channel, schema: Schema | None) -> MessageSink | None:
        """The sink of a channel (None: not read), asked once per channel id."""
        ...

    def report(self, kind: str, message: str) -> None:
        """Damage worked around (see :data:`~wrenchid.logs.wire.sink.Report`); may raise."""
        ...


class _Reader:
    """One pass over one file: channels to sinks, then the indexed or the linear read."""

    def __init__(self, path: Path, fh: BinaryIO, size: int, handler: McapHandler,
                 contents: McapContents) -> None:
        self.path = path
        self.fh = fh
        self.size = size
        self.handler = handler
        self.report = handler.report
        self.c = contents
        self.sinks: dict[int, MessageSink | None] = {}
        self.loose: dict[int, list[tuple[int, bytes]]] = {}
        self.summary_problem: tuple[str, str] | None = None  # (issue kind, what)
        self.truncation_noted = False

    # -- schemas, channels, the file -----------------------------------------------------------

    def add_schema(self, s: Schema) -> None:
        self.c.schemas.setdefault(s.id, s)

    def add_channel(self, ch: Channel) -> None:
        if ch.id in self.sinks:
            return
        self.c.channels[ch.id] = ch
        self.sinks[ch.id] = self.handler.channel(ch, self.c.schemas.get(ch.schema_id))

    def read_at(self, offset: int, n: int) -> bytes:
        self.fh.seek(offset)
        data = self.fh.read(n)
        if len(data) != n:
            raise Corrupt(f"the file ends at byte {self.size}, inside a record at byte {offset}")
        return data

    def header(self) -> None:
        head = self.read_at(0, min(self.size, 8 + 9 + 4096))
        if len(head) < 17 or head[8] != OP_HEADER:
            return
        try:
            length = U64.unpack_from(head, 9)[0]
            if 17 + length <= len(head):
                c = Cursor(memoryview(head)[17:17 + length])
                self.c.profile = c.string()
                self.c.library = c.string()
        except Corrupt:
            pass

    def summary(self) -> list[ChunkIndex] | None:
        """Schemas, channels and chunk indexes from the summary, or None without one."""
        summary, self.summary_problem = read_summary(self.read_at, self.size)
        if summary is None:
            return None
        for s in summary.schemas:
            self.add_schema(s)
        for ch in summary.channels:
            self.add_channel(ch)
        for cid, n in summary.counts.items():
            sink = self.sinks.get(cid)
            if sink is not None and sink.active:
                sink.expect(n)
        return summary.chunks

    # -- damage --------------------------------------------------------------------------------

    def chunk_note(self, where: int, what: str) -> None:
        self.report("corrupt", f"{self.path}: chunk at byte {where}: {what}")

    def bad_chunk(self, where: int, why: str) -> None:
        self.c.bad_chunks += 1
        self.c.first_error = self.c.first_error or why
        self.report("corrupt", f"{self.path}: chunk at byte {where}: {why}; chunk skipped")

    def truncated(self, pos: int, op: int | None) -> None:
        self.truncation_noted = True
        what = f"inside a {RECORD_NAMES.get(op, 'record')} record at byte {pos}" \
            if op is not None else f"at byte {pos}, before the summary and footer"
        self.report("truncated", f"{self.path}: the file is truncated: it ends {what} (file "
                                 f"size {self.size}); read the intact part")

    def note_summary(self) -> None:
        """Report a missing or damaged summary after the data section was read without it."""
        assert self.summary_problem is not None
        kind, what = self.summary_problem
        self.report(kind, f"{self.path}: {what}; the messages were read by scanning the data "
                          "section")

    # -- messages of chunks --------------------------------------------------------------------

    def needed(self, index: MessageIndex) -> bool:
        """Whether a chunk holds a channel that is active or not known yet."""
        for cid in index:
            s = self.sinks.get(cid)
            if s is None or s.active:
                return True
        return False

    def index_times(self, index: MessageIndex) -> None:
        """Log times of the channels that are not decoded, from the Message Index."""
        for cid, arr in index.items():
            s = self.sinks.get(cid)
            if s is not None and not s.active:
                s.add_log_times(arr[:, 0].astype(np.int64))
                self.c.messages += int(arr.shape[0])

    def chunk(self, where: int, content: bytes | memoryview, index: MessageIndex | None) -> None:
        """Process one chunk found by the linear scan (``content``: the record's content).

        ``index`` holds the chunk's Message Index records; without them the chunk's records
        are walked one by one.
        """
        if index is not None and not self.needed(index):
            self.index_times(index)
            self.c.chunks += 1
            return
        try:
            data, _ = open_chunk(content)
        except Corrupt as err:
            self.bad_chunk(where, str(err))
            return
        self.decoded_chunk(where, data, index)

    def decoded_chunk(self, where: int, data: bytes, index: MessageIndex | None) -> None:
        try:
            if index is None or any(cid not in self.sinks for cid in index):
                found = scan_chunk(data, index is None, self.add_schema, self.add_channel)
                if index is None:
                    index = found
            located = locate(data, index, self.sinks)
        except Corrupt as err:
            self.bad_chunk(where, str(err))
            return
        self.index_times(index)
        for sink, starts, sizes, log_ns in located:
            self.c.messages += int(starts.size)
            sink.add_messages(data, starts, sizes, log_ns)
        self.c.chunks += 1

    # -- the indexed read ----------------------------------------------------------------------

    def indexed(self, chunks: list[ChunkIndex]) -> None:
        """Read the chunks the summary lists, in file order, a group of chunks at a time.

        A worker thread reads the next groups' Message Indexes and chunks and decompresses
        them into reusable buffers while this thread decodes the current group. A group is
        decoded as one buffer: each channel's messages of all its chunks are located and
        decoded together.
        """
        self.c.indexed = True
        run_prefetched(group_chunks(chunks),
                       lambda g, buffers: load_group(self.read_at, g, buffers, self.needed),
                       self.process_group)

    def process_group(self, group: Group) -> None:
        buf = group.buf
        whole: list[Part] = []
        for part in group.parts:
            if part.note is not None and part.error is None:
                self.chunk_note(part.chunk.offset, part.note)
            if part.error is not None:
                self.bad_chunk(part.chunk.offset, part.error)
            elif part.start < 0:
                assert part.index is not None
                self.index_times(part.index)
                self.c.chunks += 1
            elif part.index is None or any(cid not in self.sinks for cid in part.index):
                # no index, or channels defined inside the chunk: walk its records, after the
                # chunks before it so that the messages stay in file order
                self.located_parts(buf, whole)
                whole = []
                chunk = bytes(buf[part.start:part.start + part.size])
                self.decoded_chunk(part.chunk.offset, chunk, part.index)
            else:
                whole.append(part)
        self.located_parts(buf, whole)

    def located_parts(self, buf: bytearray, whole: list[Part]) -> None:
        """Feed indexed, decompressed chunks of a group in one batch."""
        if not whole:
            return
        try:
            located = locate_parts(buf, whole, self.sinks)
        except Corrupt:
            for part in whole:  # find the damaged chunk: one at a time
                self.decoded_chunk(part.chunk.offset,
                                   bytes(buf[part.start:part.start + part.size]), part.index)
            return
        for part in whole:
            assert part.index is not None
            self.index_times(part.index)
            self.c.chunks += 1
        for sink, starts, sizes, log_ns in located:
            self.c.messages += int(starts.size)
            sink.add_messages(buf, starts, sizes, log_ns)

    # -- the linear read -----------------------------------------------------------------------

    def linear(self) -> None:
        """Walk the data section from the start (no usable summary, or asked to)."""
        for item in data_records(self.fh, self.size):
            if isinstance(item, Truncation):
                self.truncated(item.pos, item.op)
            elif item.op == OP_CHUNK:
                self.chunk(item.pos, item.content, item.index)
            else:
                try:
                    self.record(item)
                except Corrupt as err:
                    self.bad_chunk(item.pos, f"malformed {RECORD_NAMES.get(item.op, 'record')} "
                                             f"record ({err})")

    def record(self, rec: DataRecord) -> None:
        """A record outside chunks (other than Chunk and Message Index) in the linear scan."""
        if rec.op == OP_SCHEMA:
            self.add_schema(schema_record(rec.content))
        elif rec.op == OP_CHANNEL:
            self.add_channel(channel_record(rec.content))
        elif rec.op == OP_MESSAGE:
            c = Cursor(rec.content)
            cid = c.u16()
            c.u32()
            t = c.u64()
            c.u64()
            self.loose.setdefault(cid, []).append((t, rec.content[22:]))
        elif rec.op == OP_HEADER and rec.pos == len(MAGIC):
            c = Cursor(rec.content)
            self.c.profile = c.string()
            self.c.library = c.string()

    def flush_loose(self) -> None:
        """Feed the messages found outside chunks (unchunked files)."""
        for cid, items in self.loose.items():
            sink = self.sinks.get(cid)
            if sink is None:
                continue
            log_ns = np.asarray([t for t, _ in items], dtype=np.int64)
            self.c.messages += len(items)
            if not sink.active:
                sink.add_log_times(log_ns)
                continue
            sizes = np.asarray([len(d) for _, d in items], dtype=np.int64)
            starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
            sink.add_messages(b"".join(d for _, d in items), starts, sizes, log_ns)
        self.loose = {}


def read_mcap(path: Path, handler: McapHandler, scan: bool = False) -> McapContents:
    """Read one MCAP file for a handler.

    Args:
        path: the file.
        handler: gives the sink of each channel and receives the damage.
        scan: walk the records from the start even when the summary is intact.

    Raises:
        LogError: not an MCAP file, unreadable, no readable chunk; whatever the handler's
            report raises.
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
        r = _Reader(path, fh, size, handler, contents)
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


# --------------------------------------------------------------------------------------------
# every message's bytes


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


class _RawSink:
    """Keeps every payload of a (topic, type)."""

    def __init__(self, encoding: str) -> None:
        self.encoding = encoding
        self.times: list[NDArray[np.int64]] = []
        self.payloads: list[bytes] = []

    @property
    def active(self) -> bool:
        return True

    def expect(self, n: int) -> None:
        pass

    def add_log_times(self, log_ns: NDArray[Any]) -> None:  # pragma: no cover - always active
        pass

    def add_messages(self, buf: Any, starts: NDArray[Any], sizes: NDArray[Any],
                     log_ns: NDArray[Any]) -> None:
        self.times.append(np.asarray(log_ns, dtype=np.int64))
        self.payloads.extend(bytes(buf[s:s + z]) for s, z in zip(starts.tolist(), sizes.tolist(),
                                                                 strict=True))


class _RawHandler:
    def __init__(self) -> None:
        self.sinks: dict[tuple[str, str], _RawSink] = {}

    def channel(self, channel: Channel, schema: Schema | None) -> MessageSink | None:
        key = (channel.topic, schema.name if schema is not None else "")
        sink = self.sinks.get(key)
        if sink is None:
            sink = self.sinks[key] = _RawSink(channel.encoding)
        return sink

    def report(self, kind: str, message: str) -> None:
        log.warning(message)


def raw_messages(path: str | Path, scan: bool = False) -> dict[str, RawMessages]:
    """Every message of an MCAP file as located by the record parser, undecoded.

    Args:
        path: the file.
        scan: walk the records from the start instead of using the summary and indexes.

    Returns:
        ``{topic: RawMessages}``.

    Raises:
        LogError: unreadable file.
    """
    handler = _RawHandler()
    read_mcap(Path(path), handler, scan=scan)
    out = {}
    for (topic, msgtype), sink in handler.sinks.items():
        times = np.concatenate(sink.times) if sink.times else np.empty(0, dtype=np.int64)
        out[topic] = RawMessages(topic, msgtype, sink.encoding, times, sink.payloads)
    return out
