"""MCAP chunks: decompression, and reading them ahead in groups on a worker thread.

An indexed read takes the chunks the summary lists in groups of about :data:`GROUP_BYTES` of
decompressed records (at most :data:`GROUP_CHUNKS` chunks). A worker thread reads each group's
Message Index records and the chunks that hold a wanted channel and decompresses them one after
the other into one reusable buffer (zstd, lz4 and crc32 release the GIL), :data:`PREFETCH`
groups ahead of the thread that decodes them. Sizes and CRCs are checked; a chunk that fails is
marked with the reason, not raised.
"""

from __future__ import annotations

import zlib
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from itertools import islice
from queue import SimpleQueue

import lz4.frame  # type: ignore[import-untyped]
import numpy as np
import zstandard
from numpy.typing import NDArray

from wrenchid.logs.wire.mcap_records import ChunkIndex, Corrupt, Cursor, ReadAt, message_indexes

__all__ = [
    "GROUP_BYTES",
    "GROUP_CHUNKS",
    "PREFETCH",
    "Group",
    "Part",
    "decompress",
    "decompress_into",
    "group_chunks",
    "load_group",
    "open_chunk",
    "run_prefetched",
]

PREFETCH = 3
"""Groups read and decompressed ahead of the decoding."""
GROUP_BYTES = 8 << 20
"""Decompressed bytes decoded together."""
GROUP_CHUNKS = 64
"""At most this many chunks in a group."""

MessageIndex = dict[int, NDArray[np.uint64]]
"""A chunk's Message Index records: ``{channel: (n, 2) [log_time, offset in the chunk]}``."""


def decompress(compression: str, data: bytes | memoryview, size: int) -> bytes:
    """A chunk's records from its compressed bytes (``size``: the expected length)."""
    if compression == "":
        return bytes(data)
    if compression == "zstd":
        try:
            return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        except zstandard.ZstdError as err:
            raise Corrupt(f"zstd decompression failed ({err})") from None
    if compression == "lz4":
        try:
            return bytes(lz4.frame.decompress(bytes(data)))
        except RuntimeError as err:
            raise Corrupt(f"lz4 decompression failed ({err})") from None
    raise Corrupt(f"unknown chunk compression {compression!r}")


def open_chunk(content: bytes | memoryview) -> tuple[bytes, int]:
    """Decompress and check a Chunk record's content; returns (records, message start time)."""
    c = Cursor(content)
    start = c.u64()
    c.u64()
    size = c.u64()
    crc = c.u32()
    comp = c.string()
    n = c.u64()
    if c.pos + n > len(content):
        raise Corrupt("chunk records run past the record")
    data = decompress(comp, memoryview(content)[c.pos:c.pos + n], size)
    if len(data) != size:
        raise Corrupt(f"decompressed to {len(data)} bytes, expected {size}")
    if crc and zlib.crc32(data) != crc:
        raise Corrupt("CRC mismatch")
    return data, start


def decompress_into(record: bytes, buf: bytearray, pos: int) -> int:
    """Decompress a Chunk record (with its 9-byte head) into ``buf[pos:]``, check its size and
    CRC; returns its size."""
    c = Cursor(record, 9)
    c.u64()
    c.u64()
    size = c.u64()
    crc = c.u32()
    comp = c.string()
    n = c.u64()
    if c.pos + n > len(record):
        raise Corrupt("chunk records run past the record")
    if pos + size > len(buf):
        raise Corrupt(f"chunk holds {size} bytes, more than its index says")
    src = memoryview(record)[c.pos:c.pos + n]
    out = memoryview(buf)[pos:pos + size]
    if comp == "zstd":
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
            raise Corrupt(f"zstd decompression failed ({err})") from None
        if got != size or extra:
            raise Corrupt(f"decompressed to {got if not extra else 'more than'} bytes, "
                          f"expected {size}")
    else:
        data = decompress(comp, src, size)
        if len(data) != size:
            raise Corrupt(f"decompressed to {len(data)} bytes, expected {size}")
        out[:] = data
    if crc and zlib.crc32(out) != crc:
        raise Corrupt("CRC mismatch")
    return size


@dataclass
class Part:
    """One chunk of a group: its index, and where it was decompressed to (start -1: not).

    Attributes:
        chunk: its Chunk Index record.
        index: its Message Index records (None: none, or unreadable).
        start: offset of its records in the group's buffer, -1 when not decompressed.
        size: size of its records (bytes).
        error: why the chunk is unreadable, when it is.
        note: what was worked around (an unreadable Message Index).
    """

    chunk: ChunkIndex
    index: MessageIndex | None
    start: int = -1
    size: int = 0
    error: str | None = None
    note: str | None = None


@dataclass
class Group:
    """Chunks decompressed one after the other into one buffer."""

    parts: list[Part]
    buf: bytearray


def group_chunks(chunks: Sequence[ChunkIndex]) -> list[list[ChunkIndex]]:
    """Consecutive chunks in groups of at most :data:`GROUP_BYTES` decompressed bytes (a chunk
    larger than that is a group of its own) and :data:`GROUP_CHUNKS` chunks."""
    groups: list[list[ChunkIndex]] = [[]]
    size = 0
    for ci in chunks:
        if groups[-1] and (size + ci.uncompressed_size > GROUP_BYTES
                           or len(groups[-1]) >= GROUP_CHUNKS):
            groups.append([])
            size = 0
        groups[-1].append(ci)
        size += ci.uncompressed_size
    return groups


def load_group(read_at: ReadAt, chunks: Sequence[ChunkIndex], buffers: SimpleQueue[bytearray],
               needed: Callable[[MessageIndex], bool]) -> Group:
    """Read the Message Indexes of some chunks and decompress the chunks that are needed (those
    without a readable index, and those ``needed`` accepts) one after the other into a buffer
    taken from ``buffers`` (grown when too small)."""
    parts: list[Part] = []
    for ci in chunks:
        try:
            index = None
            if ci.message_index and ci.message_index_length:
                first = min(ci.message_index.values())
                index = message_indexes(read_at(first, ci.message_index_length))
            parts.append(Part(ci, index))
        except Corrupt as err:
            # the chunk itself carries every message (and its CRC): read it without
            parts.append(Part(ci, None, note=f"message index unreadable ({err}); the "
                                             "chunk was read without it"))
    wanted = [p for p in parts if p.error is None and (p.index is None or needed(p.index))]
    buf = buffers.get()
    total = sum(p.chunk.uncompressed_size for p in wanted)
    if len(buf) < total:
        buf = bytearray(total)
    pos = 0
    for part in wanted:
        try:
            size = decompress_into(read_at(part.chunk.offset, part.chunk.length), buf, pos)
        except Corrupt as err:
            part.error = str(err)
            continue
        part.start, part.size = pos, size
        pos += size
    return Group(parts, buf)


Loader = Callable[[list[ChunkIndex], SimpleQueue[bytearray]], Group]
"""Loads one group (in the worker thread), taking its buffer from the queue."""


def run_prefetched(groups: Sequence[list[ChunkIndex]], load: Loader,
                   process: Callable[[Group], None]) -> None:
    """``process`` each group in order on this thread while a worker thread ``load`` s the next
    :data:`PREFETCH` groups; the group buffers are reused once processed."""
    buffers: SimpleQueue[bytearray] = SimpleQueue()
    for _ in range(PREFETCH + 1):
        buffers.put(bytearray())
    with ThreadPoolExecutor(max_workers=1) as pool:
        ahead: deque[Future[Group]] = deque()
        todo = iter(groups)
        for g in islice(todo, PREFETCH):
            ahead.append(pool.submit(load, g, buffers))
        while ahead:
            group = ahead.popleft().result()
            nxt = next(todo, None)
            if nxt is not None:
                ahead.append(pool.submit(load, nxt, buffers))
            try:
                process(group)
            finally:
                buffers.put(group.buf)
