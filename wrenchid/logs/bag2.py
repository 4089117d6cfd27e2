"""ROS 2 bags (a directory with ``metadata.yaml``, or one ``.db3`` file), decoded column-wise.

rosbags reads the metadata, the connections and the message definitions. With ``mcap`` storage
the MCAP files are read by :mod:`wrenchid.logs.mcap`; with ``sqlite3`` storage the ``messages``
table is read directly, per topic in batches. Compressed bags are decompressed here, within the
limits of :mod:`wrenchid.limits`: a bag compressed per file (``*.db3.zstd``, ``*.mcap.zstd``) is
decompressed to a temporary folder (at most :attr:`~wrenchid.limits.Limits.ratio` times each
file's size) and read from there; a bag compressed per message has each message decompressed as
it is read, all of them together at most that ratio times the storage's size. A message that
does not decompress, or whose stamp is not an integer, is skipped and reported. For bags that
store no definitions, the standard types come from rosbags' type store.
"""

from __future__ import annotations

import logging
import sqlite3
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.errors import ReaderError

from wrenchid.errors import LogError
from wrenchid.limits import Limits, format_size
from wrenchid.logs.mcap import read_into
from wrenchid.logs.ros_topics import RosAssembler, TopicPlan
from wrenchid.logs.rosbag import registry_for
from wrenchid.logs.wire import decompress as bounded
from wrenchid.logs.wire.msgdef import MsgRegistry
from wrenchid.recording import ReadOptions, Recording
from wrenchid.yamlfile import read_yaml

__all__ = ["read"]

log = logging.getLogger(__name__)

_BATCH = 20_000
"""Messages decoded per batch."""
_BATCH_BYTES = 64 << 20
"""... or fewer, once their payloads hold this many bytes."""


def _metadata(path: Path) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping, its keys of interest checked."""
    meta_path = path / "metadata.yaml"
    doc = read_yaml(meta_path, LogError, "the ROS 2 bag metadata")
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise LogError(f"{meta_path}: expected a rosbag2_bagfile_information mapping, "
                       f"got {type(info).__name__}")
    files = info.get("relative_file_paths", [])
    if files is None:
        files = []
    if not isinstance(files, list) or not all(isinstance(f, str) and f.strip() for f in files):
        raise LogError(f"{meta_path}: relative_file_paths: expected a list of file names, got "
                       f"{files!r}"[:300])
    for key in ("storage_identifier", "compression_mode", "compression_format"):
        if info.get(key) is not None and not isinstance(info.get(key), str):
            raise LogError(f"{meta_path}: {key}: expected a text, got {info.get(key)!r}"[:300])
    return info


def _files(path: Path, info: dict[str, Any]) -> list[Path]:
    """The storage files the metadata lists, each checked to be a regular file in the bag."""
    files = [path / Path(f).name for f in info.get("relative_file_paths") or []]
    missing = [f.name for f in files if not f.exists()]
    if missing:
        raise LogError(f"{path}: the bag's metadata.yaml lists files that are missing: "
                       f"{', '.join(missing)}")
    odd = [f.name for f in files if not f.is_file()]
    if odd:
        raise LogError(f"{path}: the bag's metadata.yaml lists {odd[0]}, which is not a regular "
                       "file (a folder, pipe or device)")
    return files


def read(path: Path, options: ReadOptions) -> Recording:
    """Read a ROS 2 bag directory (``sqlite3`` or ``mcap`` storage, compressed or not).

    Args:
        path: the bag directory (with ``metadata.yaml``), or a directory holding one ``.db3``.
        options: stream overrides, frame convention, wanted streams.

    Returns:
        The Recording; ``metadata`` holds ``storage``, ``ros_distro`` and ``files``.

    Raises:
        LogError: unreadable bag, bad override, (strict mode) damaged storage.
    """
    p = Path(path)
    asm = RosAssembler(p, "bag2", options)
    if not (p / "metadata.yaml").is_file():
        dbs = sorted(f for f in p.glob("*.db3") if f.is_file()) if p.is_dir() else (
            [p] if p.suffix == ".db3" else [])
        if len(dbs) != 1:
            raise LogError(f"{p}: expected a ROS 2 bag directory with metadata.yaml (or one .db3 "
                           f"file), got {len(dbs)} .db3 files and no metadata.yaml")
        asm.metadata.update(storage="sqlite3", files=[dbs[0].name])
        _read_with_rosbags(dbs[0], asm, p, [(dbs[0], dbs[0])], compressed=False)
        return asm.finish()
    info = _metadata(p)
    storage = str(info.get("storage_identifier") or "")
    files = _files(p, info)
    mode = str(info.get("compression_mode") or "").lower()
    asm.metadata.update(storage=storage, files=[f.name for f in files],
                        ros_distro=info.get("ros_distro"))
    if mode not in ("", "none", "file", "message"):
        raise LogError(f"{p}: compression_mode {mode!r}: expected none, file or message")
    if mode in ("file", "message") and str(info.get("compression_format") or "zstd") != "zstd":
        raise LogError(f"{p}: compression_format {info.get('compression_format')!r}: only "
                       "zstd is supported")
    if mode == "file":
        with tempfile.TemporaryDirectory(prefix="wrenchid-bag2-") as tmp:
            plain = _decompress_files(p, info, files, Path(tmp))
            _read_plain(plain, asm, p, storage, [(plain / f.stem, f) for f in files])
    elif mode == "message":
        if storage != "sqlite3":
            raise LogError(f"{p}: messages compressed one by one are read for sqlite3 storage "
                           f"only, got {storage!r}")
        _read_with_rosbags(p, asm, p, [(f, f) for f in files], compressed=True)
    else:
        _read_plain(p, asm, p, storage, [(f, f) for f in files])
    return asm.finish()


Files = list[tuple[Path, Path]]
"""The storage files of a bag: (the file read, the file named in messages)."""


def _read_plain(path: Path, asm: RosAssembler, label: Path, storage: str, files: Files) -> None:
    """An uncompressed bag: MCAP files by the MCAP reader, sqlite3 through rosbags' metadata
    and direct queries."""
    if storage == "mcap" and files:
        chunks = 0
        for f, _ in files:
            chunks += read_into(f, asm).chunks
        asm.metadata["chunks"] = chunks
        return
    _read_with_rosbags(path, asm, label, files, compressed=False)


def _decompress_files(path: Path, info: dict[str, Any], files: list[Path], tmp: Path) -> Path:
    """A copy of a bag compressed per file, decompressed into ``tmp`` (a bag that is not)."""
    limits = Limits.current()
    for f in files:
        if f.suffix != ".zstd":
            raise LogError(f"{f}: a bag compressed per file should hold .zstd files")
        try:
            with f.open("rb") as src, (tmp / f.stem).open("wb") as dst:
                bounded.copy_bounded("zstd", src, dst, f.stat().st_size, limits)
        except bounded.DecompressError as err:
            raise LogError(f"{f}: cannot decompress the bag file: {err}") from None
        except OSError as err:
            raise LogError(f"{f}: cannot decompress the bag file ({err.strerror or err})") \
                from None
    plain = dict(info, compression_mode="", compression_format="",
                 relative_file_paths=[f.stem for f in files])
    (tmp / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": plain}))
    return tmp


def _count_hint(value: Any, storage_bytes: int) -> int:
    """A message count from the metadata as a hint: an integer of at most one message per 16
    bytes of storage, else 0 (unknown)."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        return 0
    return min(value, storage_bytes // 16)


def _read_with_rosbags(path: Path, asm: RosAssembler, label: Path, files: Files,
                       compressed: bool) -> None:
    """Connections and definitions through rosbags, messages from sqlite directly."""
    try:
        reader = Reader(path)
        reader.open()
    except (ReaderError, OSError, KeyError, ValueError, TypeError, sqlite3.Error) as err:
        raise LogError(f"{label}: cannot read the ROS 2 bag: {err}") from None
    try:
        storage_bytes = sum(f.stat().st_size for f, _ in files)
        plans: dict[int, TopicPlan] = {}
        for c in reader.connections:
            fmt = str(getattr(c.ext, "serialization_format", "cdr"))
            text = c.msgdef.data if c.msgdef.format.name == "MSG" else ""
            reg: MsgRegistry | None
            note: str | None
            if fmt != "cdr":
                reg, note = None, f"serialization format {fmt!r} is not decoded"
            else:
                reg, note = registry_for(c.msgtype, text, "ros2", f"{label}: topic {c.topic}")
            plan = asm.add_topic(c.topic, c.msgtype, "cdr" if fmt == "cdr" else fmt, reg, note)
            hint = _count_hint(c.msgcount, storage_bytes)
            if isinstance(c.msgcount, int) and c.msgcount > hint:
                asm.issue("corrupt", c.topic, f"{label}: metadata.yaml claims {c.msgcount} "
                          f"messages of {c.topic}, more than its storage can hold; ignored")
            plan.expect(hint)
            plans[c.id] = plan
        asm.check_overrides()
        wanted = {(c.topic, c.msgtype): plans[c.id] for c in reader.connections}
        for db, shown in files:
            _sqlite_file(db, shown, wanted, asm, compressed)
    except (ReaderError, OSError) as err:
        raise LogError(f"{label}: reading the ROS 2 bag failed: {err}") from None
    finally:
        reader.close()


def _feed_cdr(plan: TopicPlan, datas: Sequence[bytes], log_ns: NDArray[np.int64]) -> None:
    sizes = np.fromiter(map(len, datas), dtype=np.int64, count=len(datas))
    starts = np.zeros(len(datas), dtype=np.int64)
    np.cumsum(sizes[:-1], out=starts[1:])
    plan.add_cdr(b"".join(datas), starts, sizes, log_ns)


class _TooMuch(Exception):
    """The messages of a bag decompress to more than the limits allow."""


class _Inflate:
    """Decompresses the messages of a bag compressed per message, within an allowance of
    :attr:`~wrenchid.limits.Limits.ratio` times the storage's size in all."""

    def __init__(self, db: Path) -> None:
        self.limits = Limits.current()
        self.size = db.stat().st_size
        self.left = self.limits.decompressed_cap(self.size)
        self.failed = 0
        self.first = ""

    def __call__(self, data: bytes) -> bytes | None:
        try:
            out = bounded.decompress("zstd", data, None, self.limits)
        except bounded.DecompressError as err:
            self.failed += 1
            self.first = self.first or str(err)
            return None
        self.left -= len(out)
        if self.left < 0:
            raise _TooMuch(f"the messages decompress to more than "
                           f"{format_size(self.limits.decompressed_cap(self.size))} in all, "
                           f"{self.limits.cap_reason(self.size)}")
        return out


def _sqlite_file(db: Path, shown: Path, wanted: dict[tuple[str, str], TopicPlan],
                 asm: RosAssembler, compressed: bool) -> None:
    """Read the ``messages`` table of one sqlite3 file (``shown`` in messages), one topic at a
    time in batches; rows whose stamp is not an integer or whose data is not a blob are skipped
    and reported."""
    try:
        con = sqlite3.connect(f"{db.resolve().as_uri()}?mode=ro", uri=True)
    except sqlite3.Error as err:
        raise LogError(f"{shown}: cannot open the sqlite3 storage ({err})") from None
    try:
        inflate = _Inflate(db) if compressed else None
        for tid, name, typ in con.execute("SELECT id, name, type FROM topics").fetchall():
            plan = wanted.get((str(name), str(typ)))
            if plan is None:
                continue
            _sqlite_topic(con, shown, int(tid), plan, asm, inflate)
        if inflate is not None and inflate.failed:
            asm.issue("corrupt", "", f"{shown}: {inflate.failed} message(s) do not decompress "
                      f"(first: {inflate.first}); skipped")
    except sqlite3.Error as err:
        raise LogError(f"{shown}: cannot read the sqlite3 storage ({err})") from None
    except _TooMuch as err:
        raise LogError(f"{shown}: {err}") from None
    finally:
        con.close()


def _sqlite_topic(con: sqlite3.Connection, db: Path, tid: int, plan: TopicPlan,
                  asm: RosAssembler, inflate: _Inflate | None) -> None:
    good = "typeof(timestamp) = 'integer' AND typeof(data) = 'blob'"
    bad = con.execute(f"SELECT count(*), min(quote(timestamp)) FROM messages WHERE topic_id = ? "
                      f"AND NOT ({good})", (tid,)).fetchone()
    if bad and bad[0]:
        asm.issue("corrupt", plan.topic, f"{db}: topic {plan.topic}: {bad[0]} message(s) with "
                  f"a stamp that is not an integer or data that are not bytes (e.g. stamp "
                  f"{str(bad[1])[:40]}); skipped")
    if not plan.active:
        times = con.execute(f"SELECT timestamp FROM messages WHERE topic_id = ? AND {good}",
                            (tid,)).fetchall()
        if times:
            plan.add_log_times(np.asarray(times, dtype=np.int64).reshape(-1))
        return
    cur = con.execute(f"SELECT timestamp, data FROM messages WHERE topic_id = ? AND {good} "
                      "ORDER BY timestamp", (tid,))
    datas: list[bytes] = []
    times_: list[int] = []
    held = 0
    while rows := cur.fetchmany(1000):
        for t, d in rows:
            data = inflate(d) if inflate is not None else d
            if data is None:
                continue
            datas.append(data)
            times_.append(t)
            held += len(data)
            if len(datas) >= _BATCH or held >= _BATCH_BYTES:
                _feed_cdr(plan, datas, np.asarray(times_, dtype=np.int64))
                datas, times_, held = [], [], 0
    if datas:
        _feed_cdr(plan, datas, np.asarray(times_, dtype=np.int64))
