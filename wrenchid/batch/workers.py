"""The workers of ``wrenchid batch``: one task per log, run on a local process pool or a Dask
cluster.

A task (:class:`LogTask`) replays one log, computes its fleet row and writes its outputs in one
transaction; it never raises for a bad log, the failure is its outcome (:class:`LogOutcome`).
Locally a :class:`concurrent.futures.ProcessPoolExecutor` (``forkserver`` start method where
available, so each worker starts from a process that has wrenchid imported) runs one log per
task, largest first. A worker that dies (a crash in a native library, the out-of-memory killer)
breaks the pool: the logs that were running are retried one at a time in a pool of their own
after the others, and the one that kills its worker again is recorded as failed. With a Dask
scheduler address the same task function runs on the cluster through :mod:`dask.distributed`
(imported only then).
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import re
import shutil
import socket
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from wrenchid.batch.fleet import fleet_row
from wrenchid.digest import file_sha256
from wrenchid.errors import ConfigError, WrenchidError, one_line
from wrenchid.fileio import Transaction
from wrenchid.outputs.replay import ReplayOutputs, check_out_dir
from wrenchid.replay import ReplayOptions, run_replay
from wrenchid.vehicle import Vehicle

__all__ = ["LogOutcome", "LogTask", "check_scheduler", "default_jobs", "replay_task",
           "run_tasks"]


def default_jobs() -> int:
    """The number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)



# ---- the task that runs on a worker -------------------------------------------------------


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
    """

    log: str
    name: str
    out_dir: str
    vehicle: Vehicle
    vehicle_file: str
    options: ReplayOptions
    size_bytes: int = 0
    running_dir: str | None = None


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
    """The error on one line (as the command line prints it), or its type when it says nothing."""
    return one_line(str(err)) or type(err).__name__


def _failed(task: LogTask, err: BaseException, retry: bool, t0: float,
            detail: str = "") -> LogOutcome:
    sha = ""
    with contextlib.suppress(OSError):
        sha = file_sha256(Path(task.log))
    return LogOutcome(task.log, task.name, False, None, sha, type(err).__name__,
                      _one_line(err), retry, time.perf_counter() - t0, detail)


def replay_task(task: LogTask) -> LogOutcome:
    """Replay one log into ``out_dir/name`` and compute its fleet row; never raises for a bad
    log (the failure is the outcome)."""
    t0 = time.perf_counter()
    marker = None
    if task.running_dir is not None:
        marker = Path(task.running_dir) / f"{task.name}.{os.getpid()}"
        # bookkeeping for the pool (which log a dead worker was running), not kept: no sync
        with contextlib.suppress(OSError), Transaction(sync=False) as tx:
            tx.write_text(marker, task.log)
    try:
        try:
            result = run_replay(task.log, task.vehicle, task.options)
            row = fleet_row(result)
        except WrenchidError as err:
            return _failed(task, err, False, t0)
        except Exception as err:  # a bug or a resource problem: recorded, retried next run
            return _failed(task, err, True, t0, traceback.format_exc(limit=8))
        try:
            out = check_out_dir(Path(task.out_dir) / task.name)
            outputs = ReplayOutputs.from_result(result, out)
            with Transaction() as tx:
                outputs.write(tx, out)
        except (WrenchidError, OSError, ValueError) as err:
            return _failed(task, err, True, t0)
        return LogOutcome(task.log, task.name, True, row, outputs.run.inputs.log.sha256,
                          seconds=time.perf_counter() - t0)
    finally:
        if marker is not None:
            with contextlib.suppress(OSError):
                marker.unlink()


# ---- executing tasks ------------------------------------------------------------------------


def _pool_context() -> Any:
    methods = multiprocessing.get_all_start_methods()
    if "forkserver" in methods:
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["wrenchid.batch.workers"])
        return ctx
    return multiprocessing.get_context("spawn")


def _quiet_worker() -> None:
    """Pool-worker start-up: the readers' log messages are recorded in each run.json, so the
    workers do not also print them (logging's last-resort handler would)."""
    logging.getLogger("wrenchid").addHandler(logging.NullHandler())


def _crash(task: LogTask, what: str) -> LogOutcome:
    return LogOutcome(task.log, task.name, False, None, "", "WorkerCrash", what, True)


def _run_pool(tasks: Sequence[LogTask], jobs: int, function: Callable[[LogTask], LogOutcome],
              on_done: Callable[[LogOutcome], None]) -> None:
    """Run ``tasks`` on a process pool; see the module docstring for dead workers."""
    ctx = _pool_context()
    queue = list(tasks)
    suspects: list[LogTask] = []
    while queue:
        running_dirs = {t.running_dir for t in queue if t.running_dir}
        for d in running_dirs:
            shutil.rmtree(d, ignore_errors=True)
        done: set[str] = set()
        broken = False
        with ProcessPoolExecutor(max_workers=max(1, min(jobs, len(queue))),
                                 mp_context=ctx, initializer=_quiet_worker) as pool:
            futures: dict[Future[LogOutcome], LogTask] = {
                pool.submit(function, t): t for t in queue}
            try:
                for fut in as_completed(futures):
                    task = futures[fut]
                    try:
                        outcome = fut.result()
                    except BrokenProcessPool:
                        broken = True
                        continue
                    except Exception as err:  # the task could not be sent or returned
                        outcome = LogOutcome(task.log, task.name, False, None, "",
                                             type(err).__name__, _one_line(err), True)
                    done.add(task.log)
                    on_done(outcome)
            except BaseException:
                for f in futures:
                    f.cancel()
                raise
        if not broken:
            break
        left = [t for t in queue if t.log not in done]
        marked: set[str] = set()
        for d in running_dirs:
            p = Path(d)
            if p.is_dir():
                for m in p.iterdir():
                    with contextlib.suppress(OSError):
                        marked.add(m.read_text(encoding="utf-8"))
        hit = [t for t in left if t.log in marked]
        if not hit:  # no marks (a worker died before marking): suspect everything left
            hit = left
        suspects.extend(hit)
        queue = [t for t in left if t.log not in marked] if len(hit) < len(left) else []
    for task in suspects:
        with ProcessPoolExecutor(max_workers=1, mp_context=ctx,
                                 initializer=_quiet_worker) as pool:
            try:
                outcome = pool.submit(function, task).result()
            except BrokenProcessPool:
                outcome = _crash(task, "the worker process died while replaying this log "
                                 "(twice: a crash in a native library or the out-of-memory "
                                 "killer)")
        on_done(outcome)
    for d in {t.running_dir for t in tasks if t.running_dir}:
        shutil.rmtree(d, ignore_errors=True)


def check_scheduler(address: str) -> None:
    """dask.distributed is installed and the scheduler address is reachable."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise ConfigError(
            f"`scheduler` {address}: running on a Dask cluster needs dask.distributed, which "
            'is not installed; install it with: pip install "wrenchid[dask]"',
            param="scheduler") from None
    _reachable(address)


def _connect(address: str) -> Any:
    check_scheduler(address)
    from distributed import Client

    try:
        return Client(address, timeout="10s", set_as_default=False)  # type: ignore[no-untyped-call]
    except (OSError, TimeoutError, ValueError) as err:
        raise ConfigError(f"`scheduler` {address}: cannot connect to the Dask scheduler "
                          f"({_one_line(err)})", param="scheduler") from None


def _reachable(address: str) -> None:
    """Check a ``tcp://HOST:PORT`` (or ``HOST:PORT``) scheduler address and that something
    listens there, in a few seconds and before a Dask client exists (a client that fails to
    connect retries until its timeout, then complains again when it is collected). Other
    schemes (``tls://``, ``inproc://``...) are left to Dask."""
    m = re.fullmatch(r"(?:tcp://)?\[?([^\[\]/]+?)\]?:(\d{1,5})/?", address.strip())
    if m is None:
        if "://" in address and not address.startswith("tcp://"):
            return
        raise ConfigError(f"`scheduler` {address}: expected a scheduler address "
                          "tcp://HOST:PORT (e.g. tcp://10.0.0.5:8786)", param="scheduler")
    host, port = m.group(1), int(m.group(2))
    try:
        with socket.create_connection((host, port), timeout=5.0):
            pass
    except OSError as err:
        raise ConfigError(f"`scheduler` {address}: cannot connect to the Dask scheduler "
                          f"({err.strerror or err})", param="scheduler") from None


def _run_dask(tasks: Sequence[LogTask], client: Any,
              function: Callable[[LogTask], LogOutcome],
              on_done: Callable[[LogOutcome], None]) -> None:
    from distributed import as_completed as dask_completed

    futures = [client.submit(function, t, pure=False, priority=len(tasks) - i)
               for i, t in enumerate(tasks)]
    by_key = {f.key: t for f, t in zip(futures, tasks, strict=True)}
    try:
        for fut in dask_completed(futures, loop=client.loop):  # type: ignore[no-untyped-call]
            task = by_key[fut.key]
            try:
                outcome = fut.result()
            except Exception as err:  # KilledWorker, a lost connection
                outcome = LogOutcome(task.log, task.name, False, None, "", type(err).__name__,
                                     f"the task failed on the cluster: {_one_line(err)}", True)
            on_done(outcome)
    finally:
        client.cancel([f for f in futures if not f.done()])


def run_tasks(tasks: Sequence[LogTask], on_done: Callable[[LogOutcome], None], *,
              jobs: int | None = None, scheduler: str | None = None,
              function: Callable[[LogTask], LogOutcome] = replay_task) -> str:
    """Run tasks on a local pool (``jobs`` workers) or on the Dask scheduler at ``scheduler``.

    Args:
        tasks: what to run (submitted in this order).
        on_done: called in this process with each outcome as it arrives.
        jobs: local workers (default: :func:`default_jobs`); ignored with ``scheduler``.
        scheduler: a Dask scheduler address (``tcp://host:8786``), or None for the local pool.
        function: the task function (a module-level function the workers can import).

    Returns:
        A description of the workers, e.g. ``process pool, 2 workers``.

    Raises:
        ConfigError: ``jobs`` below 1, Dask missing, or a scheduler that cannot be reached.
    """
    if scheduler is not None:
        client = _connect(scheduler)
        try:
            n = len(client.scheduler_info().get("workers", {}))
            if tasks:
                _run_dask(tasks, client, function, on_done)
        finally:
            client.close()
        return f"Dask scheduler {scheduler}, {n} worker{'s' if n != 1 else ''}"
    n_jobs = default_jobs() if jobs is None else jobs
    if n_jobs < 1:
        raise ConfigError(f"`jobs`: expected a positive number of workers, got {n_jobs}",
                          param="jobs")
    used = max(1, min(n_jobs, len(tasks)))
    if tasks:
        _run_pool(tasks, n_jobs, function, on_done)
    return f"process pool, {used} worker{'s' if used != 1 else ''}"
