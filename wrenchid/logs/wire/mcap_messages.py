"""MCAP messages: finding them in chunks, and walking the data section record by record.

With a chunk's Message Index, the messages of a channel are located with numpy: one gather of
the 23-byte Message record heads at the indexed offsets, checked for every message (opcode,
channel, length inside the chunk), gives the payload offsets, sizes and log times
(:func:`locate`, and :func:`locate_parts` over several chunks decompressed into one buffer).
Without an index, :func:`scan_chunk` walks a chunk's records. :func:`data_records` walks the
data section of a file from the start, for files without a usable summary.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import BinaryIO

import numpy as np
from numpy.typing import NDArray

from wrenchid.logs.wire.cdr import byte_view
from wrenchid.logs.wire.mcap_chunks import MessageIndex, Part
from wrenchid.logs.wire.mcap_records import (
    MAGIC,
    OP_CHANNEL,
    OP_CHUNK,
    OP_DATA_END,
    OP_FOOTER,
    OP_MESSAGE,
    OP_MESSAGE_INDEX,
    OP_SCHEMA,
    REC,
    U16,
    U64,
    Channel,
    Corrupt,
    Schema,
    channel_record,
    message_indexes,
    schema_record,
)
from wrenchid.logs.wire.sink import MessageSink

__all__ = ["DataRecord", "Located", "Truncation", "data_records", "locate", "locate_parts",
           "scan_chunk"]

MESSAGE_HEAD = np.dtype([("op", "u1"), ("length", "<i8"), ("channel", "<u2"),
                         ("sequence", "<u4"), ("log_time", "<i8")])
"""The first 23 bytes of a Message record (log times and lengths fit in int64)."""

Located = tuple[MessageSink, NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]
"""A channel's messages in a buffer: (sink, payload starts, payload sizes, log times)."""

Sinks = Mapping[int, MessageSink | None]
"""Channel id -> its sink (None: not read)."""


def _wanted(sinks: Sinks, cid: int) -> MessageSink | None:
    sink = sinks.get(cid)
    return sink if sink is not None and sink.active else None


def locate(data: bytes, index: MessageIndex, sinks: Sinks) -> list[Located]:
    """Payload offsets, sizes and log times of the active channels' messages in a chunk.

    Raises:
        Corrupt: an index that points outside the chunk or not at its channel's messages.
    """
    heads = byte_view(data, f"V{MESSAGE_HEAD.itemsize}")
    n = len(data)
    out = []
    for cid, arr in index.items():
        sink = _wanted(sinks, cid)
        if sink is None:
            continue
        off = arr[:, 1].view(np.int64)
        if off.size and (off.min() < 0 or off.max() + 31 > n):
            raise Corrupt(f"the message index of channel {cid} points outside the chunk")
        # one gather of opaque 23-byte elements (fast), then read as opcode, length,
        # channel, sequence, log time; the fields are copied out aligned
        head = heads[off].view(MESSAGE_HEAD)
        length = head["length"].astype(np.int64)
        ok = (head["op"] == OP_MESSAGE) & (head["channel"] == cid) & (length >= 22) \
            & (off + 9 + length <= n)
        if not ok.all():
            raise Corrupt(f"the message index of channel {cid} does not match the records")
        out.append((sink, off + 31, length - 22, head["log_time"].astype(np.int64)))
    return out


def locate_parts(buf: bytearray, parts: Sequence[Part], sinks: Sinks) -> list[Located]:
    """:func:`locate` over several chunks decompressed into one buffer: the offsets of a
    channel in all of them, checked against the chunk each belongs to.

    Raises:
        Corrupt: as :func:`locate`, for any of the chunks.
    """
    by_channel: dict[int, list[tuple[NDArray[np.uint64], Part]]] = {}
    found: dict[int, MessageSink] = {}
    for part in parts:
        assert part.index is not None
        for cid, arr in part.index.items():
            sink = _wanted(sinks, cid)
            if sink is not None:
                by_channel.setdefault(cid, []).append((arr, part))
                found[cid] = sink
    heads = byte_view(buf, f"V{MESSAGE_HEAD.itemsize}")
    out = []
    for cid, items in by_channel.items():
        offs = [arr[:, 1].view(np.int64) for arr, _ in items]
        local = np.concatenate(offs) if len(offs) > 1 else offs[0]
        counts = [o.shape[0] for o in offs]
        start = np.repeat(np.array([p.start for _, p in items], dtype=np.int64), counts)
        limit = np.repeat(np.array([p.size for _, p in items], dtype=np.int64), counts)
        if local.size and (local.min() < 0 or bool((local + 31 > limit).any())):
            raise Corrupt(f"the message index of channel {cid} points outside a chunk")
        off = local + start
        head = heads[off].view(MESSAGE_HEAD)
        length = head["length"].astype(np.int64)
        ok = (head["op"] == OP_MESSAGE) & (head["channel"] == cid) & (length >= 22) \
            & (local + 9 + length <= limit)
        if not ok.all():
            raise Corrupt(f"the message index of channel {cid} does not match the records")
        out.append((found[cid], off + 31, length - 22, head["log_time"].astype(np.int64)))
    return out


def scan_chunk(data: bytes, collect: bool, on_schema: Callable[[Schema], None],
               on_channel: Callable[[Channel], None]) -> MessageIndex:
    """Walk a chunk's records: Schema and Channel records go to the callbacks, in order; with
    ``collect``, the messages' log times and offsets are returned as a Message Index.

    Raises:
        Corrupt: a record that runs past the chunk, or a malformed Schema / Channel.
    """
    found: dict[int, list[tuple[int, int]]] = {}
    pos = 0
    n = len(data)
    while pos + 9 <= n:
        op, length = REC.unpack_from(data, pos)
        end = pos + 9 + length
        if end > n:
            raise Corrupt(f"a record at chunk offset {pos} runs past the chunk")
        if op == OP_MESSAGE:
            if collect:
                cid = U16.unpack_from(data, pos + 9)[0]
                t = U64.unpack_from(data, pos + 15)[0]
                found.setdefault(int(cid), []).append((int(t), pos))
        elif op == OP_SCHEMA:
            on_schema(schema_record(memoryview(data)[pos + 9:end]))
        elif op == OP_CHANNEL:
            on_channel(channel_record(memoryview(data)[pos + 9:end]))
        pos = end
    return {cid: np.asarray(v, dtype=np.uint64).reshape(-1, 2) for cid, v in found.items()}


@dataclass(frozen=True)
class DataRecord:
    """A record of the data section.

    Attributes:
        pos: its file offset.
        op: its opcode.
        content: its content (without the 9-byte head).
        index: for a Chunk, the Message Index records that follow it (None: none, or
            unreadable).
    """

    pos: int
    op: int
    content: bytes
    index: MessageIndex | None = None


@dataclass(frozen=True)
class Truncation:
    """Where the file ends early: at ``pos``, inside a record of opcode ``op`` (None: between
    records, before the summary and footer)."""

    pos: int
    op: int | None


def data_records(fh: BinaryIO, size: int) -> Iterator[DataRecord | Truncation]:
    """The records of the data section in file order, up to the Data End or Footer record.

    A Chunk comes with the Message Index records that follow it, parsed (those are not given
    on their own). A file that ends early gives a :class:`Truncation`, then the chunk before it.
    Each record is read from ``fh`` after the one before has been consumed.
    """
    pos = len(MAGIC)
    pending: tuple[int, bytes] | None = None
    pending_index: list[bytes] = []
    fh.seek(pos)

    def flush() -> DataRecord | None:
        nonlocal pending, pending_index
        out = None
        if pending is not None:
            where, content = pending
            try:
                index = message_indexes(b"".join(pending_index)) if pending_index else None
            except Corrupt:
                index = None  # the chunk is walked record by record instead
            out = DataRecord(where, OP_CHUNK, content, index or None)
        pending, pending_index = None, []
        return out

    while True:
        head = fh.read(9)
        if len(head) < 9:
            yield Truncation(pos, None)
            break
        op, length = REC.unpack_from(head, 0)
        if op in (OP_FOOTER, OP_DATA_END):
            break
        if pos + 9 + length > size:
            yield Truncation(pos, op)
            break
        if op != OP_MESSAGE_INDEX and (chunk := flush()) is not None:
            yield chunk
        content = fh.read(length)
        if op == OP_CHUNK:
            pending = (pos, content)
        elif op == OP_MESSAGE_INDEX and pending is not None:
            pending_index.append(head + content)
        else:
            yield DataRecord(pos, op, content)
        pos += 9 + length
    if (chunk := flush()) is not None:
        yield chunk
