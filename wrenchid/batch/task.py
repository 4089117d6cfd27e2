"""The task of one log, as a worker runs it: replay, fleet row, outputs and journal entry.

A task (:class:`LogTask`) replays one log, computes its fleet row and writes the log's three
files together with its journal entry (:mod:`wrenchid.batch.journal`) in one transaction, the
entry last, so that an entry on disk means complete outputs. It never raises for a bad log: the
failure is its outcome (:class:`LogOutcome`). Before anything is read the log is checked where
the worker runs: a log that is not a regular file or folder (a FIFO, a device) is refused
without being opened, and a log the worker does not see at the path the command gave (storage
that is not shared) is a failure of its own kind (``NotOnWorker``), tried again by the next run.
"""

from __future__ import annotations

import contextlib
import os
import socket
import stat
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from wrenchid.batch.fleet import fleet_row
from wrenchid.batch.inputs import printable
from wrenchid.batch.journal import entry_of, remove_outputs, write_entry
from wrenchid.digest import file_sha256
from wrenchid.errors import WrenchidError, one_line
from wrenchid.fileio import Transaction
from wrenchid.outputs.replay import ReplayOutputs, check_out_dir
from wrenchid.replay import ReplayOptions, run_replay
from wrenchid.vehicle import Vehicle

__all__ = ["NOT_ON_WORKER", "LogOutcome", "LogTask", "input_problem", "replay_task"]

NOT_ON_WORKER = "NotOnWorker"
"""The ``error`` of a log (or batch directory) that the worker does not see."""


@dataclass(frozen=True)
class LogTask:
    """One log to replay.

    Attributes:
        log: the log (absolute path).
        name: its output folder under ``out_dir``.
        out_dir: the batch directory.
        vehicle: the vehicle to replay it with.
        vehicle_file: where the vehicle came from.
        options: the replay options.
        size_bytes: the log's size (for scheduling, largest first).
        running_dir: where the worker marks the tasks it runs (local pool only), or None.
        key: the digest of options, vehicle and versions (for the journal entry).
        signature: the log's file signature as the command saw it (for the journal entry).
        vehicle_sha256: the vehicle file's SHA-256 (for the journal entry).
        sha256: the log's SHA-256 as the command knows it ("" when it did not hash the log).
        journal: write the journal entry with the outputs.
    """

    log: str
    name: str
    out_dir: str
    vehicle: Vehicle
    vehicle_file: str
    options: ReplayOptions
    size_bytes: int = 0
    running_dir: str | None = None
    key: str = ""
    signature: str = ""
    vehicle_sha256: str = ""
    sha256: str = ""
    journal: bool = False


@dataclass(frozen=True)
class LogOutcome:
    """What became of one log.

    Attributes:
        log: the log.
        name: its output folder.
        ok: True when replayed and written.
        row: the fleet row (``ok`` only).
        sha256: the log's SHA-256 ("" when it could not be read).
        error: the exception's class name ("" when ok).
        message: the one-line explanation ("" when ok).
        retry: True for a failure that a re-run should try again (not an input error).
        seconds: time taken by the worker (s).
        detail: traceback of an unexpected exception ("" otherwise).
    """

    log: str
    name: str
    ok: bool
    row: dict[str, Any] | None = None
    sha256: str = ""
    error: str = ""
    message: str = ""
    retry: bool = False
    seconds: float = 0.0
    detail: str = ""


def _one_line(err: BaseException) -> str:
    """The error on one line (as the command line prints it), or its type when it says
    nothing; printable (undecodable bytes of file names as ``\\xNN``)."""
    return printable(one_line(str(err))) or type(err).__name__


def input_problem(path: str | os.PathLike[str]) -> str | None:
    """Why ``path`` cannot be read as a log without opening it, or None: not there, or not a
    regular file or folder (a FIFO would block the reader, a device never ends)."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return "no such file or directory"
    except OSError as err:
        return f"cannot read ({err.strerror or err})"
    if stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode):
        return None
    kind = {stat.S_IFIFO: "a FIFO", stat.S_IFCHR: "a character device",
            stat.S_IFBLK: "a block device", stat.S_IFSOCK: "a socket"}
    return f"not a regular file ({kind.get(stat.S_IFMT(st.st_mode), 'a special file')})"


def _where() -> str:
    return f"{socket.gethostname()}, pid {os.getpid()}"


def _fail(task: LogTask, error: str, message: str, retry: bool, t0: float, sha: str = "",
          detail: str = "") -> LogOutcome:
    """The outcome of a failed log; the outputs of an earlier success are removed and the
    failure is journalled (an input failure is not tried again)."""
    outcome = LogOutcome(task.log, task.name, False, None, sha, error, message, retry,
                         time.perf_counter() - t0, detail)
    if task.journal and Path(task.out_dir).is_dir():  # not made here if the worker lacks it
        remove_outputs(Path(task.out_dir) / task.name)
        with contextlib.suppress(WrenchidError, OSError), Transaction() as tx:
            write_entry(tx, Path(task.out_dir), task.log, entry_of(task, outcome))
    return outcome


def _checked(task: LogTask, t0: float) -> LogOutcome | None:
    """The failure of a log that cannot be read here, or of a batch directory that is not
    there, before anything is opened."""
    if not Path(task.out_dir).is_dir():
        return _fail(task, NOT_ON_WORKER, f"{printable(task.out_dir)}: the batch directory is "
                     f"not there on the worker ({_where()}): it must be on storage the command "
                     "and every worker see under the same path", True, t0)
    problem = input_problem(task.log)
    if problem is None:
        return None
    shown = printable(task.log)
    if problem == "no such file or directory":
        return _fail(task, NOT_ON_WORKER, f"{shown}: not found on the worker ({_where()}): "
                     "the workers must see the logs under the paths the command gives them "
                     "(shared storage)", True, t0)
    return _fail(task, "LogError", f"{shown}: {problem}; only regular files and log folders "
                 "are read", True, t0)


def replay_task(task: LogTask) -> LogOutcome:
    """Replay one log into ``out_dir/name`` and compute its fleet row; never raises for a bad
    log (the failure is the outcome)."""
    t0 = time.perf_counter()
    marker = None
    if task.running_dir is not None:
        marker = Path(task.running_dir) / f"{task.name}.{os.getpid()}"
        # bookkeeping for the pool (which log a dead worker was running), not kept: no sync
        with contextlib.suppress(OSError), Transaction(sync=False) as tx:
            tx.write_bytes(marker, os.fsencode(task.log))
    try:
        refused = _checked(task, t0)
        if refused is not None:
            return refused
        return _replay(task, t0)
    finally:
        if marker is not None:
            with contextlib.suppress(OSError):
                marker.unlink()


def _replay(task: LogTask, t0: float) -> LogOutcome:
    try:
        result = run_replay(task.log, task.vehicle, task.options)
        row = fleet_row(result)
    except WrenchidError as err:  # an input failure: skipped while the log is unchanged
        sha = task.sha256
        if not sha:
            with contextlib.suppress(OSError):
                sha = file_sha256(task.log)
        return _fail(task, type(err).__name__, _one_line(err), False, t0, sha)
    except Exception as err:  # a bug or a resource problem: recorded, retried next run
        return _fail(task, type(err).__name__, _one_line(err), True, t0,
                     detail=traceback.format_exc(limit=8))
    sha = result.log_sha256
    try:
        out = check_out_dir(Path(task.out_dir) / task.name)
        outputs = ReplayOutputs.from_result(result, out)
        outcome = LogOutcome(task.log, task.name, True, row, outputs.run.inputs.log.sha256)
        with Transaction() as tx:
            outputs.write(tx, out)
            if task.journal:
                done = LogOutcome(task.log, task.name, True, row, outcome.sha256,
                                  seconds=time.perf_counter() - t0)
                write_entry(tx, Path(task.out_dir), task.log, entry_of(task, done))
    except (WrenchidError, OSError, ValueError, UnicodeError) as err:
        return _fail(task, type(err).__name__, _one_line(err), True, t0, sha)
    return LogOutcome(task.log, task.name, True, row, outcome.sha256,
                      seconds=time.perf_counter() - t0)
