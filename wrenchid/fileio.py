"""Writing results safely: all files of a command or none, and one JSON encoder.

Every file wrenchid writes goes through a :class:`Transaction`. Each output is first written
under a unique temporary name in its target directory (``.wrenchid-tmp-PID-TOKEN.NAME``, which
keeps the target's suffix for libraries that look at it), then
flushed to disk; only when every output of the transaction is complete are they renamed over
their targets, one ``os.replace`` each, and the directories synced. An exception, Ctrl-C or
SIGTERM at any moment before that removes every temporary file, so a failed command leaves the
output directory as it was. A temporary file of a process killed with SIGKILL (which nothing
can intercept) carries its process id, and the next transaction in that directory removes it
once that process is gone.

>>> with Transaction() as tx:                                # doctest: +SKIP
...     tx.write_text(out / "events.csv", csv_text)
...     table.to_parquet(tx.reserve(out / "estimate.parquet"))

:func:`dumps` is the one JSON encoder: numpy scalars and arrays become Python numbers and lists,
non-finite floats become ``null`` (JSON has no NaN), paths become text, and the output is
deterministic for the same input.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import secrets
import shutil
import signal
import threading
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import asdict, is_dataclass
from pathlib import Path
from types import FrameType, TracebackType
from typing import IO, Any

import numpy as np

from wrenchid.errors import ConfigError, DataError, OutputError
from wrenchid.limits import Limits, format_size

__all__ = ["Transaction", "check_apart", "cleanup_live", "dumps", "loads", "pid_alive",
           "read_json", "sweep_stale", "to_jsonable", "write_text"]

_TMP_RE = re.compile(r"^\.wrenchid-tmp-(\d+)-[0-9a-f]{8}\.")

_live: set[Path] = set()
"""Temporary paths of this process that are not yet renamed or removed."""
_live_lock = threading.Lock()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _temp_name(target: Path) -> Path:
    return target.with_name(f".wrenchid-tmp-{os.getpid()}-{secrets.token_hex(4)}.{target.name}")


def _remove(path: Path) -> None:
    with contextlib.suppress(OSError):
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)


def pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists (this process always; one of another user counts)."""
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def sweep_stale(directory: Path) -> list[Path]:
    """Remove the temporary files that a killed wrenchid process left in ``directory``.

    Only names of the form ``.wrenchid-tmp-PID-TOKEN.NAME`` whose process no longer exists are
    removed. Returns the removed paths.
    """
    removed: list[Path] = []
    try:
        entries = list(os.scandir(directory))
    except OSError:
        return removed
    for entry in entries:
        m = _TMP_RE.match(entry.name)
        if m and not pid_alive(int(m.group(1))):
            _remove(Path(entry.path))
            removed.append(Path(entry.path))
    return removed


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:  # some file systems cannot sync a directory
        pass
    finally:
        os.close(fd)


def _fsync_tree(path: Path) -> None:
    if path.is_dir():
        for root, _dirs, files in os.walk(path):
            for name in files:
                _fsync_file(Path(root) / name)
            _fsync_dir(Path(root))
    elif path.exists():
        _fsync_file(path)


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back during the block (on the main thread): a signal that comes
    is handled when the block ends, so the renames of a commit are all done or none is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []

    def hold(signum: int, frame: FrameType | None) -> None:
        pending.append(signum)

    old = {s: signal.signal(s, hold) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
        for signum in dict.fromkeys(pending):
            handler = old[signal.Signals(signum)]
            if callable(handler):
                handler(signum, None)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(signum)


class Transaction:
    """A set of output files (and folders) that appear together or not at all.

    Use it as a context manager. :meth:`reserve` gives the temporary path to write a target to
    (for libraries that write by file name); :meth:`write_text`, :meth:`write_bytes` and
    :meth:`write_json` write one directly; :meth:`reserve_dir` gives a temporary folder for an
    output that is a folder. Leaving the block normally commits: every temporary path is synced
    and renamed over its target, in the order reserved. Leaving it with an exception (Ctrl-C
    included), or a SIGTERM while it is open, removes every temporary path instead.

    Args:
        sync: flush each file to disk before the renames (on by default; tests and the
            benchmarks of very many small files may turn it off).

    Raises:
        OutputError: a target cannot be written or renamed; the message names the target and
            the system's reason. Nothing of the transaction remains.
    """

    def __init__(self, *, sync: bool = True) -> None:
        self._pending: list[tuple[Path, Path]] = []
        self._created: list[Path] = []
        self._sync = sync
        self._closed = False
        self._old_term: Any = None
        self._installed = False

    # -- context management -------------------------------------------------------------
    def __enter__(self) -> Transaction:
        if threading.current_thread() is threading.main_thread():
            with contextlib.suppress(ValueError, OSError):
                self._old_term = signal.signal(signal.SIGTERM, self._on_term)
                self._installed = True
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        try:
            if exc_type is None:
                self.commit()
            else:
                self.abort()
                if isinstance(exc, OSError) and not isinstance(exc, OutputError) \
                        and exc.filename is None and self._pending:
                    # a library's write failed (a full disk) without naming the file: it is
                    # the output being written, the last one reserved
                    target = self._pending[-1][1]
                    raise OutputError(f"{target}: cannot write ({exc.strerror or exc})") \
                        from exc
        finally:
            self._restore_signal()

    def _on_term(self, signum: int, frame: FrameType | None) -> None:
        self.abort()
        self._restore_signal()
        raise SystemExit(128 + signum)

    def _restore_signal(self) -> None:
        if self._installed:
            with contextlib.suppress(ValueError, OSError):
                signal.signal(signal.SIGTERM, self._old_term)
            self._installed = False

    # -- reserving outputs --------------------------------------------------------------
    def reserve(self, target: str | os.PathLike[str]) -> Path:
        """A temporary path in ``target``'s directory to write the file ``target`` to.

        The directory is created when missing. Reserving the same target twice is an error.
        """
        t = Path(target)
        if t.is_dir() and not t.is_symlink():
            raise OutputError(f"{t}: expected a file name, got an existing directory")
        return self._reserve(t)

    def reserve_dir(self, target: str | os.PathLike[str]) -> Path:
        """A new, empty temporary folder that replaces the folder ``target`` on commit."""
        t = Path(target)
        if t.exists() and not t.is_dir():
            raise OutputError(f"{t}: expected a directory, got an existing file")
        tmp = self._reserve(t)
        try:
            tmp.mkdir()
        except OSError as err:
            self.abort()
            raise OutputError(f"{t}: cannot create ({err.strerror or err})") from None
        return tmp

    def _reserve(self, t: Path) -> Path:
        if self._closed:
            raise RuntimeError("the transaction is closed")
        try:
            os.fspath(t).encode("utf-8")
        except UnicodeEncodeError as err:
            byte = os.fsencode(os.fspath(t)[err.start:err.end])
            raise OutputError(f"{t}: cannot write: the name is not UTF-8 text (byte "
                              f"0x{byte.hex()}); choose a name in UTF-8") from None
        if any(t == dst for _, dst in self._pending):
            raise ValueError(f"{t}: reserved twice in one transaction")
        self._make_parents(t.parent)
        tmp = _temp_name(t)
        with _live_lock:
            _live.add(tmp)
        self._pending.append((tmp, t))
        return tmp

    def _make_parents(self, d: Path) -> None:
        missing = []
        while not d.exists() and d != d.parent:
            missing.append(d)
            d = d.parent
        if not d.is_dir():
            raise OutputError(f"{d}: expected a directory, got a file")
        for m in reversed(missing):
            try:
                m.mkdir()
            except FileExistsError:
                continue
            except OSError as err:
                raise OutputError(f"{m}: cannot create the directory "
                                  f"({err.strerror or err})") from None
            self._created.append(m)

    @contextlib.contextmanager
    def open(self, target: str | os.PathLike[str], mode: str = "w",
             encoding: str | None = "utf-8") -> Iterator[IO[Any]]:
        """Open ``target``'s temporary file for writing (``"w"`` text or ``"wb"`` binary)."""
        tmp = self.reserve(target)
        try:
            if "b" in mode:
                with tmp.open(mode) as fh:
                    yield fh
            else:
                with tmp.open(mode, encoding=encoding, newline="") as fh:
                    yield fh
        except OSError as err:
            raise OutputError(f"{target}: cannot write ({err.strerror or err})") from None

    def write_bytes(self, target: str | os.PathLike[str], data: bytes) -> Path:
        """Write ``data`` as ``target``; returns the target."""
        with self.open(target, "wb") as fh:
            fh.write(data)
        return Path(target)

    def write_text(self, target: str | os.PathLike[str], text: str) -> Path:
        """Write ``text`` (UTF-8, newlines as given) as ``target``; returns the target."""
        with self.open(target, "w") as fh:
            fh.write(text)
        return Path(target)

    def write_json(self, target: str | os.PathLike[str], obj: Any, indent: int | None = 2) -> Path:
        """Write ``obj`` through :func:`dumps` as ``target``; returns the target."""
        return self.write_text(target, dumps(obj, indent=indent) + "\n")

    @property
    def targets(self) -> list[Path]:
        """The targets reserved so far, in order."""
        return [dst for _, dst in self._pending]

    # -- ending ---------------------------------------------------------------------------
    def commit(self) -> list[Path]:
        """Sync every temporary path and rename it over its target; returns the targets.

        Called on leaving the ``with`` block normally.
        """
        if self._closed:
            return self.targets
        mode = 0o666 & ~_umask()
        current: Path | None = None
        try:
            for tmp, dst in self._pending:
                current = dst
                if not tmp.exists():
                    raise OutputError(f"{dst}: nothing was written")
                if tmp.is_file():
                    os.chmod(tmp, mode)
                if self._sync:
                    _fsync_tree(tmp)
        except OSError as err:
            self.abort()
            raise OutputError(f"{current}: cannot write ({err.strerror or err})") from None
        except BaseException:
            self.abort()
            raise
        done: list[Path] = []
        with _signals_held():  # Ctrl-C or SIGTERM now: after the last rename, not between
            for tmp, dst in self._pending:
                try:
                    self._rename(tmp, dst)
                except OSError as err:
                    self.abort()
                    raise OutputError(f"{dst}: cannot write ({err.strerror or err})") from None
                done.append(dst)
                with _live_lock:
                    _live.discard(tmp)
        if self._sync:
            for d in {dst.parent for dst in done}:
                _fsync_dir(d)
        for d in {dst.parent for dst in done}:
            sweep_stale(d)
        self._closed = True
        return done

    @staticmethod
    def _rename(tmp: Path, dst: Path) -> None:
        if tmp.is_dir() and dst.is_dir() and not dst.is_symlink():
            old = _temp_name(dst)
            os.replace(dst, old)
            try:
                os.replace(tmp, dst)
            except OSError:
                os.replace(old, dst)
                raise
            _remove(old)
        else:
            os.replace(tmp, dst)

    def abort(self) -> None:
        """Remove every temporary path not yet renamed; the targets stay as they were."""
        for tmp, _ in self._pending:
            with _live_lock:
                present = tmp in _live
                _live.discard(tmp)
            if present:
                _remove(tmp)
        for d in reversed(self._created):  # folders made for outputs that never came
            with contextlib.suppress(OSError):
                d.rmdir()
        self._created.clear()
        self._closed = True


def cleanup_live() -> None:
    """Remove every temporary path of this process still open (for a signal handler or the
    command line's last resort)."""
    with _live_lock:
        paths = list(_live)
        _live.clear()
    for p in paths:
        _remove(p)


def _inside(a: Path, b: Path) -> bool:
    return a == b or b in a.parents


def check_apart(output: str | os.PathLike[str], inputs: Iterable[str | os.PathLike[str]],
                param: str, *, directory: bool = True) -> None:
    """Refuse an output that would change an input: a file output that is an input file; a
    folder output that is an input, lies inside an input folder (a ROS 2 bag, a folder of CSV
    files), or holds an input folder. Paths are compared after resolving links.

    Args:
        output: the output file or folder.
        inputs: the files and folders the command reads.
        param: the parameter that names the output (``out_dir``, ``output``), for the message.
        directory: whether the output is a folder.

    Raises:
        ConfigError: the output overlaps an input.
    """
    out = Path(output).resolve()
    for item in inputs:
        src = Path(item).resolve()
        if not src.exists():
            continue
        what = "folder" if src.is_dir() else "file"
        if out == src:
            why = f"it is the input {what} {item}"
        elif directory and src.is_dir() and _inside(out, src):
            why = f"it lies inside the input folder {item}"
        elif directory and src.is_dir() and _inside(src, out):
            why = f"it holds the input folder {item}"
        else:
            continue
        raise ConfigError(f"`{param}` {output}: {why}; writing there would change the input, "
                          "choose another place", param=param)


def write_text(target: str | os.PathLike[str], text: str) -> Path:
    """Write one text file atomically (a transaction of one file); returns the target."""
    with Transaction() as tx:
        tx.write_text(target, text)
    return Path(target)


# -- JSON ---------------------------------------------------------------------------------

def to_jsonable(x: Any) -> Any:
    """``x`` as plain JSON values: numpy scalars and arrays as numbers and lists, non-finite
    floats as None, paths as text, tuples as lists, dataclasses as dicts, mapping keys as
    text; recursively."""
    if isinstance(x, Mapping):
        return {str(k): to_jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return to_jsonable(x.tolist())
    if isinstance(x, np.generic):
        return to_jsonable(x.item())
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, os.PathLike):
        return os.fspath(x)
    if is_dataclass(x) and not isinstance(x, type):
        return to_jsonable(asdict(x))
    if x is None or isinstance(x, bool | int | str):
        return x
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def dumps(obj: Any, indent: int | None = 2, sort_keys: bool = False) -> str:
    """The JSON text of ``obj`` after :func:`to_jsonable` (strict JSON: no NaN)."""
    return json.dumps(to_jsonable(obj), indent=indent, allow_nan=False, sort_keys=sort_keys)


_JSON_ESCAPE = re.compile(rb"\\.", re.DOTALL)
_JSON_KEEP = bytes(range(256)).translate(None, b'"[]{}')
"""Every byte but the quotes and brackets (deleted before the depth is counted)."""


def _json_depth(data: bytes) -> int:
    """How deeply the arrays and objects of a JSON text nest (brackets inside strings are not
    counted): escapes removed, then only quotes and brackets kept, walked in blocks."""
    marks = np.frombuffer(_JSON_ESCAPE.sub(b"", data).translate(None, delete=_JSON_KEEP),
                          dtype=np.uint8)
    depth, deepest, quoted = 0, 0, 0
    for a in range(0, marks.size, 1 << 22):
        part = marks[a:a + (1 << 22)]
        quote = part == 0x22
        inside = ((np.cumsum(quote, dtype=np.int64) + quoted) % 2).astype(bool) | quote
        quoted = (quoted + int(quote.sum())) % 2
        bare = part[~inside]
        step = (bare == 0x5B).astype(np.int8) + (bare == 0x7B) - (bare == 0x5D) - (bare == 0x7D)
        if step.size:
            level = np.cumsum(step, dtype=np.int64) + depth
            deepest = max(deepest, int(level.max()))
            depth = int(level[-1])
    return deepest


def loads(text: str | bytes, where: str, *, limits: Limits | None = None) -> Any:
    """Parse a JSON document that came from a file, within limits: at most
    :attr:`~wrenchid.limits.Limits.json_bytes` bytes nested at most
    :attr:`~wrenchid.limits.Limits.json_depth` levels deep (wrenchid's own files nest a few
    levels; a file nested thousands deep would exhaust the parser's recursion).

    Args:
        text: the document.
        where: the file (and place), for messages.
        limits: default :meth:`~wrenchid.limits.Limits.current`.

    Raises:
        DataError: invalid JSON, too large, or too deep; the message names ``where``.
    """
    lim = limits or Limits.current()
    data = text.encode("utf-8", "surrogatepass") if isinstance(text, str) else bytes(text)
    if len(data) > lim.json_bytes:
        raise DataError(f"{where}: {format_size(len(data))} of JSON, more than the "
                        f"{format_size(lim.json_bytes)} a result file may have ({lim.hint()})")
    depth = _json_depth(data)
    if depth > lim.json_depth:
        raise DataError(f"{where}: JSON nested {depth} levels deep, more than the "
                        f"{lim.json_depth} a result file may have")
    try:
        return json.loads(data)
    except json.JSONDecodeError as err:
        raise DataError(f"{where}: line {err.lineno}, column {err.colno}: invalid JSON "
                        f"({err.msg})") from None
    except UnicodeDecodeError as err:
        raise DataError(f"{where}: not UTF-8 text (byte {err.start})") from None
    except RecursionError:
        raise DataError(f"{where}: JSON nested too deeply to read") from None


def read_json(path: str | os.PathLike[str]) -> Any:
    """The JSON document of a file, read through :func:`loads` (its size checked first).

    Raises:
        DataError: an unreadable file, or as :func:`loads`.
    """
    p = Path(path)
    lim = Limits.current()
    try:
        if p.exists() and not p.is_file():
            raise DataError(f"{p}: expected a JSON file, got a folder, pipe or device")
        if p.stat().st_size > lim.json_bytes:
            raise DataError(f"{p}: {format_size(p.stat().st_size)} of JSON, more than the "
                            f"{format_size(lim.json_bytes)} a result file may have "
                            f"({lim.hint()})")
        data = p.read_bytes()
    except OSError as err:
        raise DataError(f"{p}: cannot read ({err.strerror or err})") from None
    return loads(data, str(p), limits=lim)

