"""Compression bombs and hand-built containers for them, made in milliseconds.

* :func:`zstd_zeros`: a zstd frame of RLE blocks (the format's own run-length block type), 4
  bytes per 128 KiB of zeros: 3 GiB in 98 kB.
* :func:`lz4_zeros`: an lz4 frame of independent blocks of zeros; every block compresses to the
  same bytes, so the frame is one block repeated.
* :func:`bz2_zeros`: bzip2 streams of zeros, concatenated (a valid multi-stream bzip2 file).
* :func:`mcap_file`: an MCAP file from records (opcode, content), with or without a summary.
* :func:`bag1_file`: a ROS 1 bag (format 2.0) from connections and chunks of raw bytes.

All follow the published formats (https://mcap.dev/spec, the ROS bag 2.0 format, RFC 8878 for
zstd) and share no code with wrenchid.
"""

from __future__ import annotations

import bz2
import struct
import zlib

import lz4.frame

__all__ = ["bag1_file", "bz2_zeros", "lz4_zeros", "mcap_file", "mcap_record", "zstd_zeros"]


def zstd_zeros(total: int, block: int = 128 << 10) -> bytes:
    """A zstd frame that decompresses to ``total`` zero bytes (no content size declared)."""
    n = max(1, total // block)
    out = bytearray(struct.pack("<I", 0xFD2FB528))
    out += bytes([0x00, 7 << 3])  # no content size, no checksum; window 128 KiB
    for i in range(n):
        out += ((block << 3) | (1 << 1) | int(i == n - 1)).to_bytes(3, "little") + b"\x00"
    return bytes(out)


def lz4_zeros(total: int) -> bytes:
    """An lz4 frame that decompresses to ``total`` zero bytes (rounded up to 4 MiB)."""
    c = lz4.frame.LZ4FrameCompressor(block_size=lz4.frame.BLOCKSIZE_MAX4MB, block_linked=False,
                                     auto_flush=True, content_checksum=False)
    head = c.begin()
    block = c.compress(bytes(4 << 20))
    return head + block * max(1, -(-total // (4 << 20))) + c.flush()


def bz2_zeros(total: int) -> bytes:
    """Concatenated bzip2 streams that decompress to ``total`` zero bytes (40 MiB steps)."""
    step = 40 << 20
    one = bz2.compress(bytes(step), 9)
    return one * max(1, -(-total // step))


# -- MCAP ------------------------------------------------------------------------------------


def _s(text: str | bytes) -> bytes:
    b = text.encode() if isinstance(text, str) else text
    return struct.pack("<I", len(b)) + b


def mcap_record(op: int, content: bytes) -> bytes:
    """One record: opcode, uint64 content length, content."""
    return struct.pack("<BQ", op, len(content)) + content


def mcap_schema(sid: int, name: str, text: str) -> bytes:
    """A Schema record (ros2msg)."""
    return mcap_record(3, struct.pack("<H", sid) + _s(name) + _s("ros2msg") + _s(text))


def mcap_channel(cid: int, sid: int, topic: str) -> bytes:
    """A Channel record (cdr)."""
    return mcap_record(4, struct.pack("<HH", cid, sid) + _s(topic) + _s("cdr") + _s(b""))


def mcap_chunk(compression: str, records: bytes, usize: int, t: int = 0) -> bytes:
    """A Chunk record of compressed ``records`` claiming ``usize`` bytes uncompressed (CRC 0:
    not checked)."""
    return mcap_record(6, struct.pack("<QQQI", t, t, usize, 0) + _s(compression)
                       + struct.pack("<Q", len(records)) + records)


def mcap_file(data: list[bytes], *, summary: bool, usizes: list[int] | None = None) -> bytes:
    """An MCAP file of the data-section records ``data`` (after the Header), a Data End, and
    with ``summary`` a summary section: the Schema and Channel records again and a Chunk Index
    per chunk (``usizes``: the uncompressed sizes the indexes claim, default each chunk's own).
    """
    out = bytearray(b"\x89MCAP0\r\n")
    out += mcap_record(1, _s("ros2") + _s("hostile"))
    chunk_at: list[tuple[int, bytes]] = []
    for rec in data:
        if rec[0] == 6:
            chunk_at.append((len(out), rec))
        out += rec
    out += mcap_record(15, struct.pack("<I", 0))
    start = 0
    if summary:
        start = len(out)
        for rec in data:
            if rec[0] in (3, 4):
                out += rec
        for k, (pos, rec) in enumerate(chunk_at):
            t0, t1, usize = struct.unpack_from("<QQQ", rec, 9)
            sl = struct.unpack_from("<I", rec, 9 + 28)[0]
            comp = rec[9 + 32:9 + 32 + sl]
            clen = struct.unpack_from("<Q", rec, 9 + 32 + sl)[0]
            if usizes is not None:
                usize = usizes[k]
            out += mcap_record(8, struct.pack("<QQQQ", t0, t1, pos, len(rec)) + _s(b"")
                               + struct.pack("<Q", 0) + _s(comp) + struct.pack("<QQ", clen, usize))
    out += mcap_record(2, struct.pack("<QQI", start, 0, 0))
    out += b"\x89MCAP0\r\n"
    return bytes(out)


# -- ROS 1 bags ------------------------------------------------------------------------------


def _fields(**fields: bytes) -> bytes:
    out = b""
    for k, v in fields.items():
        item = k.encode() + b"=" + v
        out += struct.pack("<I", len(item)) + item
    return out


def _rec(header: bytes, data: bytes) -> bytes:
    return struct.pack("<I", len(header)) + header + struct.pack("<I", len(data)) + data


def bag1_file(topic: str, msgtype: str, definition: str, chunk_data: bytes, compression: str,
              usize: int, *, indexed: bool, index_pos: int | None = None) -> bytes:
    """A bag with one connection (id 0) and one chunk of raw (already compressed) bytes that
    claims ``usize`` bytes uncompressed, with one index entry at offset 0; ``indexed``: with the
    index section (``index_pos`` overrides where the header says it is)."""
    md5 = zlib.crc32(definition.encode()).to_bytes(4, "little").hex() * 4
    conn = _rec(_fields(op=b"\x07", conn=struct.pack("<I", 0), topic=topic.encode()),
                _fields(topic=topic.encode(), type=msgtype.encode(), md5sum=md5.encode(),
                        message_definition=definition.encode()))
    t = struct.pack("<II", 1_700_000_000, 0)
    magic = b"#ROSBAG V2.0\n"
    head_len = 4096
    chunk_pos = len(magic) + head_len
    chunk = _rec(_fields(op=b"\x05", compression=compression.encode(),
                         size=struct.pack("<I", usize)), chunk_data)
    index = _rec(_fields(op=b"\x04", ver=struct.pack("<I", 1), conn=struct.pack("<I", 0),
                         count=struct.pack("<I", 1)), t + struct.pack("<I", 0))
    pos = chunk_pos + len(chunk) + len(index)
    info = _rec(_fields(op=b"\x06", ver=struct.pack("<I", 1),
                        chunk_pos=struct.pack("<Q", chunk_pos), start_time=t, end_time=t,
                        count=struct.pack("<I", 1)), struct.pack("<II", 0, 1))
    where = (pos if index_pos is None else index_pos) if indexed else 0
    fields = _fields(op=b"\x03", index_pos=struct.pack("<Q", where),
                     conn_count=struct.pack("<I", 1 if indexed else 0),
                     chunk_count=struct.pack("<I", 1 if indexed else 0))
    pad = head_len - 8 - len(fields)
    header = _rec(fields, b" " * pad)
    assert len(header) == head_len
    return magic + header + chunk + index + (conn + info if indexed else b"")
