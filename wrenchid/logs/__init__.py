"""Readers that turn real logs into a :class:`~wrenchid.recording.Recording`.

One module per format, each with a ``read(path, options) -> Recording`` function, registered in
:data:`FORMATS`; :func:`open_log` picks the reader from the magic bytes and the suffix. Adding a
format is one module and one registry line.
"""

from __future__ import annotations

import difflib
import importlib
import re
from collections.abc import Callable, Mapping
from dataclasses import replace
from pathlib import Path

from wrenchid.errors import LogError
from wrenchid.recording import CANONICAL_STREAMS, Issue, ReadOptions, Recording

__all__ = ["FORMATS", "detect_format", "open_log"]

Reader = Callable[[Path, ReadOptions], Recording]

FORMATS: dict[str, tuple[str, str]] = {
    "mcap": ("wrenchid.logs.mcap", "read"),
    "bag1": ("wrenchid.logs.rosbag", "read_bag1"),
    "bag2": ("wrenchid.logs.rosbag", "read_bag2"),
    "ulog": ("wrenchid.logs.ulog", "read"),
    "csv": ("wrenchid.logs.csv", "read"),
    "parquet": ("wrenchid.logs.parquet", "read"),
    "dataflash": ("wrenchid.logs.dataflash", "read"),
}
"""Format name -> (module, function) of its reader."""

_MAGIC = (
    (b"\x89MCAP", "mcap"),
    (b"#ROSBAG V2.0", "bag1"),
    (b"ULog\x01\x12\x35", "ulog"),
    (b"PAR1", "parquet"),
    (b"\xa3\x95\x80", "dataflash"),
)
_SUFFIX = {".mcap": "mcap", ".bag": "bag1", ".ulg": "ulog", ".ulog": "ulog", ".csv": "csv",
           ".txt": "csv", ".tsv": "csv", ".db3": "bag2", ".parquet": "parquet",
           ".bin": "dataflash"}
_NAMES = {"mcap": "MCAP", "bag1": "ROS 1 bag", "bag2": "ROS 2 bag", "ulog": "PX4 ULog",
          "csv": "CSV", "parquet": "Parquet", "dataflash": "ArduPilot DataFlash"}


def detect_format(path: str | Path) -> str:
    """The format name of a log, from its magic bytes and suffix.

    Raises:
        LogError: missing or empty file, a suffix that contradicts the content, or an unknown
            format.
    """
    p = Path(path)
    if p.is_dir():
        if (p / "metadata.yaml").is_file():
            return "bag2"
        if any(p.glob("*.csv")):
            return "csv"
        raise LogError(
            f"{p}: expected a ROS 2 bag directory (with metadata.yaml) or a directory of CSV "
            "files, got neither"
        )
    if not p.exists():
        raise LogError(f"{p}: no such file or directory")
    if not p.is_file():
        # a FIFO or device would block or stream forever
        raise LogError(f"{p}: not a regular file or directory (a pipe or device?); save the log "
                       "to a file first")
    try:
        with p.open("rb") as fh:
            head = fh.read(64)
    except OSError as err:
        raise LogError(f"{p}: cannot read ({err.strerror})") from None
    if not head:
        raise LogError(f"{p}: the file is empty")
    by_magic = next((fmt for magic, fmt in _MAGIC if head.startswith(magic)), None)
    if head.startswith(b"SQLite format 3\x00"):
        by_magic = "bag2"
    by_suffix = _SUFFIX.get(p.suffix.lower())
    if by_magic is not None:
        return by_magic
    if by_suffix == "dataflash":
        return by_suffix  # the reader resynchronises past a damaged start, or says what it is
    if by_suffix in ("mcap", "bag1", "ulog", "bag2", "parquet"):
        raise LogError(
            f"{p}: the suffix says {_NAMES[by_suffix]}, but the file does not start with its "
            f"magic bytes (starts with {head[:12]!r})"
        )
    if _looks_like_text(head):
        return "csv"
    known = ", ".join(sorted(_SUFFIX))
    raise LogError(
        f"{p}: unknown log format: expected MCAP, ROS 1/2 bag, PX4 ULog, ArduPilot DataFlash "
        "or CSV "
        f"(suffixes {known}), got binary content starting {head[:12]!r}"
    )


def _looks_like_text(head: bytes) -> bool:
    if head.startswith(b"\xef\xbb\xbf"):
        return True
    if b"\x00" in head:
        return False
    try:
        head.decode("utf-8")
    except UnicodeDecodeError:
        try:
            head.decode("latin-1")
        except UnicodeDecodeError:  # pragma: no cover - latin-1 decodes every byte
            return False
    printable = sum(32 <= b < 127 or b in (9, 10, 13) or b >= 0xA0 for b in head)
    return printable >= 0.9 * len(head)


def _reader(fmt: str) -> Reader:
    module, func = FORMATS[fmt]
    mod = importlib.import_module(module)
    reader: Reader = getattr(mod, func)
    return reader


def open_log(path: str | Path, options: ReadOptions | None = None) -> Recording:
    """Read a log of any supported format into a Recording.

    Args:
        path: a ``.mcap``, ``.bag``, ``.ulg``, ``.bin``, ``.csv`` file, or a ROS 2 bag / CSV
            directory.
        options: stream overrides, frame convention, pole pairs, F/T sensor pose, and which
            streams are wanted.

    Raises:
        LogError: for unreadable input; the message names the file, the place and the problem.
    """
    p = Path(path)
    fmt = detect_format(p)
    if fmt == "bag2" and p.is_file():
        p = p.parent
    opts = options or ReadOptions()
    rec = _reader(fmt)(p, opts)
    typos = _likely_typos(opts.topics)
    if typos:
        rec = replace(rec, issues=(*rec.issues, *typos))
    return rec


def _likely_typos(topics: Mapping[str, object]) -> list[Issue]:
    """An override for a stream wrenchid does not use whose name is one slip from one it does
    (``imuu``): it is read as a raw stream, as asked, and the user is told."""
    out = []
    for name in topics:
        if name in CANONICAL_STREAMS:
            continue
        close = difflib.get_close_matches(name, CANONICAL_STREAMS, n=1, cutoff=0.85)
        if close and not re.fullmatch(rf"{re.escape(close[0])}_?\d+", name):
            out.append(Issue("other", name, f"stream override {name!r} (--topic or the vehicle "
                             "file's topics:) is not a stream wrenchid uses, so it is read as a "
                             f"raw stream; did you mean {close[0]!r}?"))
    return out
