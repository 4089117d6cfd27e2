"""Bounded decompression of the blocks of a log (MCAP and ROS 1 chunks, ROS 2 messages and
files): a block decompresses to the size it claims, or to at most the cap the limits allow,
and never further, whatever its compressed bytes say.

Every decompressor is streamed (zstandard's stream reader, lz4's and bz2's incremental
decompressors with a maximum output length), so a compression bomb costs the cap, not its
expansion. A block that decompresses to more than its claim, or that fails, raises
:class:`DecompressError` with the reason; the readers turn it into a skipped chunk or an error
naming the file and the place.
"""

from __future__ import annotations

import bz2
from collections.abc import Iterator
from typing import BinaryIO

import lz4.frame  # type: ignore[import-untyped]
import zstandard

from wrenchid.limits import Limits

__all__ = ["COMPRESSIONS", "DecompressError", "copy_bounded", "decompress", "decompress_into"]

COMPRESSIONS = ("", "none", "zstd", "lz4", "bz2")
"""Compression names understood (``""`` and ``none``: stored as they are)."""

_STEP = 1 << 20
_FEED = 2048


class DecompressError(Exception):
    """A block that does not decompress to what it claims; the message says why."""


def _check(compression: str, data: bytes | memoryview, claim: int | None,
           limits: Limits) -> int:
    """The most bytes to accept: the claim (checked against the limits) or the cap."""
    if compression not in COMPRESSIONS:
        raise DecompressError(f"unknown compression {compression!r}")
    n = len(data)
    if claim is None:
        return limits.decompressed_cap(n)
    why = limits.check_decompressed(claim, n) if compression not in ("", "none") else (
        None if claim == n else f"claims {claim} bytes, but holds {n}")
    if why is not None:
        raise DecompressError(why)
    return claim


def _zstd(data: bytes | memoryview, most: int, known: bool) -> bytes:
    """``known``: ``most`` is the claim (a short result shows a cut frame); else the frames
    are fed in small pieces, so that each call's output stays small and a cut frame is seen."""
    if not known:
        return b"".join(_zstd_pieces(memoryview(data), most))
    try:
        reader = zstandard.ZstdDecompressor().stream_reader(data, read_size=_STEP,
                                                            read_across_frames=True)
        return bytes(reader.read(most + 1))
    except zstandard.ZstdError as err:
        raise DecompressError(f"zstd decompression failed ({err})") from None


def _zstd_pieces(src: memoryview | BinaryIO, most: int) -> Iterator[bytes]:
    """The output of zstd frames read from ``src`` in pieces of :data:`_FEED` bytes (at most
    32768 times that comes out of one piece), until more than ``most`` bytes came out.

    Raises:
        DecompressError: damaged data, or data that end inside a frame.
    """
    d = zstandard.ZstdDecompressor().decompressobj()
    got, pos, started = 0, 0, False
    try:
        while got <= most:
            if isinstance(src, memoryview):
                piece = bytes(src[pos:pos + _FEED])
                pos += len(piece)
            else:
                piece = src.read(_FEED)
            if not piece:
                break
            while piece and got <= most:
                if d.eof:  # the next frame
                    d = zstandard.ZstdDecompressor().decompressobj()
                started = True
                out = d.decompress(piece)
                piece = d.unused_data if d.eof else b""
                got += len(out)
                if out:
                    yield out
    except zstandard.ZstdError as err:
        raise DecompressError(f"zstd decompression failed ({err})") from None
    if got <= most and started and not d.eof:
        raise DecompressError("zstd decompression failed (the data end inside a frame)")


def _lz4(data: bytes | memoryview, most: int) -> bytes:
    parts, got = [], 0
    rest = bytes(data)
    try:
        while rest and got <= most:
            d = lz4.frame.LZ4FrameDecompressor()
            part = d.decompress(rest, max_length=most + 1 - got)
            parts.append(part)
            got += len(part)
            while not d.eof and got <= most and not d.needs_input:
                part = d.decompress(b"", max_length=most + 1 - got)
                if not part:
                    break
                parts.append(part)
                got += len(part)
            if not d.eof:
                if got <= most:
                    raise DecompressError("lz4 decompression failed (the data end inside a "
                                          "frame)")
                break
            rest = d.unused_data
    except RuntimeError as err:
        raise DecompressError(f"lz4 decompression failed ({err})") from None
    return b"".join(parts)


def _bz2(data: bytes | memoryview, most: int) -> bytes:
    parts, got = [], 0
    rest = bytes(data)
    try:
        while rest and got <= most:
            d = bz2.BZ2Decompressor()
            part = d.decompress(rest, max_length=most + 1 - got)
            parts.append(part)
            got += len(part)
            while not d.eof and got <= most and not d.needs_input:
                part = d.decompress(b"", max_length=most + 1 - got)
                parts.append(part)
                got += len(part)
            if not d.eof:
                if got <= most:
                    raise DecompressError("bz2 decompression failed (the data end inside a "
                                          "stream)")
                break
            rest = d.unused_data
    except (OSError, ValueError, EOFError) as err:
        raise DecompressError(f"bz2 decompression failed ({err})") from None
    return b"".join(parts)


def decompress(compression: str, data: bytes | memoryview, claim: int | None,
               limits: Limits | None = None) -> bytes:
    """The decompressed bytes of a block.

    Args:
        compression: ``zstd``, ``lz4``, ``bz2``, or ``""`` / ``none`` (stored).
        data: the compressed bytes.
        claim: the decompressed size the container claims (checked against the limits), or
            None when it claims none (the block may then decompress up to the cap).
        limits: default :meth:`~wrenchid.limits.Limits.current`.

    Raises:
        DecompressError: an unknown compression, a claim beyond the limits, a block that
            fails to decompress, or one that decompresses to another size than its claim.
    """
    lim = limits or Limits.current()
    most = _check(compression, data, claim, lim)
    if compression in ("", "none"):
        return bytes(data)
    if compression == "zstd":
        out = _zstd(data, most, claim is not None)
    else:
        out = (_lz4 if compression == "lz4" else _bz2)(data, most)
    if len(out) > most:
        if claim is None:
            raise DecompressError(f"decompresses to {lim.cap_reason(len(data))}")
        raise DecompressError(f"decompresses to more than the {claim} bytes it claims")
    if claim is not None and len(out) != claim:
        raise DecompressError(f"decompressed to {len(out)} bytes, expected {claim}")
    return out


def decompress_into(compression: str, data: bytes | memoryview, out: memoryview,
                    limits: Limits | None = None) -> None:
    """Decompress a block into ``out``, which must be filled exactly (its length is the
    claim, already checked by the caller against the limits).

    Raises:
        DecompressError: as :func:`decompress`.
    """
    size = len(out)
    if compression != "zstd":
        out[:] = decompress(compression, data, size, limits)
        return
    try:
        reader = zstandard.ZstdDecompressor().stream_reader(data, read_size=_STEP,
                                                            read_across_frames=True)
        got = 0
        while got < size:
            k = reader.readinto(out[got:])
            if not k:
                break
            got += k
        extra = reader.read(1)
    except zstandard.ZstdError as err:
        raise DecompressError(f"zstd decompression failed ({err})") from None
    if got != size or extra:
        raise DecompressError(f"decompressed to {got if not extra else 'more than'} bytes, "
                              f"expected {size}")


def copy_bounded(compression: str, src: BinaryIO, dst: BinaryIO, compressed: int,
                 limits: Limits | None = None) -> int:
    """Decompress a whole file (``zstd``) from ``src`` to ``dst``, stopping at the cap for
    ``compressed`` bytes; returns the bytes written.

    Raises:
        DecompressError: not zstd, damaged or cut data, or more than the cap.
    """
    lim = limits or Limits.current()
    if compression != "zstd":
        raise DecompressError(f"unknown file compression {compression!r}")
    cap = lim.decompressed_cap(compressed)
    written = 0
    for part in _zstd_pieces(src, cap):
        written += len(part)
        if written > cap:
            raise DecompressError(f"decompresses to {lim.cap_reason(compressed)}")
        dst.write(part)
    return written
