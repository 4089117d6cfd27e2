"""The numpy-assembled MCAP writer against the mcap library's Writer and readers."""

from __future__ import annotations

import io
import struct

import numpy as np
import pytest
import zstandard
from mcap.reader import NonSeekingReader, SeekingReader
from mcap.records import Chunk, ChunkIndex, MessageIndex
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from wrenchid.outputs.mcap_write import McapTopic, write_mcap

T0 = 1_700_000_000 * 10**9


def _topics(rng: np.random.Generator) -> list[McapTopic]:
    """Two fixed-size topics on one grid (written side by side), a fixed-size topic on a
    coarser grid that shares some stamps, a topic of messages of varying size, and an empty
    one."""
    n = 3000
    grid = T0 + np.arange(n, dtype=np.int64) * 2_000_000
    a = rng.integers(0, 256, (n, 21), dtype=np.uint8)
    b = rng.integers(0, 256, (n, 9), dtype=np.uint8)
    coarse = grid[::7]
    c = rng.integers(0, 256, (coarse.size, 40), dtype=np.uint8)
    var_t = np.sort(rng.choice(grid, 25, replace=False))
    var = [bytes(rng.integers(0, 256, int(k), dtype=np.uint8)) for k in rng.integers(1, 300, 25)]
    return [
        McapTopic("/a", "pkg/msg/A", "float64 x", grid, lambda r: a[r], 21),
        McapTopic("/b", "pkg/msg/B", "float64 y", grid, lambda r: b[r], 9,
                  {"note": "side by side with /a"}),
        McapTopic("/c", "pkg/msg/A", "float64 x", coarse, lambda r: c[r], 40),
        McapTopic.of_messages("/v", "pkg/msg/V", "uint8[] d", var_t, var),
        McapTopic.of_messages("/empty", "pkg/msg/E", "uint8[] d", [], []),
    ]


def _library(topics: list[McapTopic], chunk_size: int) -> bytes:
    """The same messages through the mcap Writer."""
    buf = io.BytesIO()
    w = Writer(buf, chunk_size=chunk_size, compression=CompressionType.ZSTD)
    w.start(profile="ros2", library="reference")
    schemas: dict[str, int] = {}
    ids = []
    for tp in topics:
        if tp.schema_name not in schemas:
            schemas[tp.schema_name] = w.register_schema(tp.schema_name, "ros2msg",
                                                        tp.schema.encode())
        ids.append(w.register_channel(tp.topic, "cdr", schemas[tp.schema_name],
                                      dict(tp.metadata)))
    msgs = []
    for i, tp in enumerate(topics):
        rows = np.arange(len(tp.log_time))
        data = tp.payload(rows) if rows.size else []
        for r in rows.tolist():
            msgs.append((int(tp.log_time[r]), i, r, bytes(data[r])))
    for stamp, i, r, d in sorted(msgs, key=lambda m: (m[0], m[1], m[2])):
        w.add_message(ids[i], stamp, d, stamp, r)
    w.add_metadata("wrenchid.test", {"k": "v"})
    w.finish()  # type: ignore[no-untyped-call]
    return buf.getvalue()


def _messages(reader: SeekingReader | NonSeekingReader) -> list[tuple[str, int, int, int, bytes]]:
    return [(ch.topic, m.log_time, m.publish_time, m.sequence, m.data)
            for _s, ch, m in reader.iter_messages()]


@pytest.mark.parametrize("chunk_size", [4096, 1 << 20])
def test_same_file_content_as_the_mcap_writer(rng: np.random.Generator, chunk_size: int) -> None:
    topics = _topics(rng)
    ours = io.BytesIO()
    write_mcap(ours, topics, {"wrenchid.test": {"k": "v"}}, chunk_size=chunk_size)
    theirs = io.BytesIO(_library(topics, chunk_size))
    for buf in (ours, theirs):
        buf.seek(0)
    a = SeekingReader(ours, validate_crcs=True)
    b = SeekingReader(theirs, validate_crcs=True)
    got, want = _messages(a), _messages(b)
    assert len(got) == 3000 * 2 + 429 + 25
    assert got == want
    ours.seek(0)
    assert _messages(NonSeekingReader(ours, validate_crcs=True)) == want  # file order is time order
    sa, sb = a.get_summary(), b.get_summary()
    assert sa is not None and sb is not None and sa.statistics and sb.statistics
    for key in ("message_count", "message_start_time", "message_end_time",
                "channel_message_counts", "schema_count", "channel_count", "metadata_count"):
        assert getattr(sa.statistics, key) == getattr(sb.statistics, key), key
    assert {(c.topic, sa.schemas[c.schema_id].name, tuple(c.metadata.items()))
            for c in sa.channels.values()} == \
        {(c.topic, sb.schemas[c.schema_id].name, tuple(c.metadata.items()))
         for c in sb.channels.values()}
    assert list(a.iter_metadata()) == list(b.iter_metadata())
    if chunk_size == 4096:
        assert sa.statistics.chunk_count > 10


def test_indexes_point_at_their_records(rng: np.random.Generator) -> None:
    """Every message index entry names the offset of a Message record of its channel and log
    time in the decompressed chunk; every chunk index names its chunk and message indexes."""
    buf = io.BytesIO()
    write_mcap(buf, _topics(rng), chunk_size=4096)
    data = buf.getvalue()
    reader = SeekingReader(io.BytesIO(data), validate_crcs=True)
    summary = reader.get_summary()
    assert summary is not None
    checked = 0
    for ci in summary.chunk_indexes:
        chunk = next(iter(StreamReader(io.BytesIO(data[ci.chunk_start_offset:
                                                       ci.chunk_start_offset + ci.chunk_length]),
                                       skip_magic=True, emit_chunks=True,
                                       validate_crcs=True).records))
        assert isinstance(chunk, Chunk) and isinstance(ci, ChunkIndex)
        raw = zstandard.ZstdDecompressor().decompress(chunk.data,
                                                      max_output_size=chunk.uncompressed_size)
        for channel, at in ci.message_index_offsets.items():
            index = next(iter(StreamReader(io.BytesIO(data[at:]), skip_magic=True).records))
            assert isinstance(index, MessageIndex) and index.channel_id == channel
            for stamp, offset in index.records:
                op, length = struct.unpack_from("<BQ", raw, offset)
                assert op == 0x05
                channel_id, _seq, log_time = struct.unpack_from("<HIQ", raw, offset + 9)
                assert (channel_id, log_time) == (channel, stamp)
                assert length >= 22
                checked += 1
        assert ci.message_start_time <= ci.message_end_time
    assert checked == summary.statistics.message_count  # type: ignore[union-attr]


def test_stamps_going_backwards_are_refused() -> None:
    tp = McapTopic.of_messages("/x", "pkg/msg/X", "uint8 a", [2, 1], [b"\0", b"\0"])
    with pytest.raises(ValueError, match="/x"):
        write_mcap(io.BytesIO(), [tp])
