"""The local process pool of ``wrenchid batch``.

A :class:`concurrent.futures.ProcessPoolExecutor` runs one log per task, largest first. The
workers start from a ``forkserver`` process (where available) that has wrenchid imported, so a
task costs no imports. That server is started

* with the same ``wrenchid`` package the command runs (its folder first on ``PYTHONPATH``, and
  ``PYTHONSAFEPATH`` so that the working directory is not put in front: a ``wrenchid/`` folder
  in it is not imported), and
* with one BLAS and OpenMP thread per worker (``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS``,
  ``MKL_NUM_THREADS`` = 1, as Dask's nanny starts its workers): a pool of processes already
  uses every core, and threaded BLAS in each would oversubscribe them (and the results would
  differ in the last bits from a Dask cluster's).

The workers die with the command: each watches the command's process (a pidfd on Linux, else
polling) and exits at once when it is gone, removing its temporary files, so that a SIGKILL or
SIGTERM of the command leaves no worker behind. They ignore Ctrl-C: the command stops them
itself (SIGKILL), then removes what they left half-written, so an interrupted batch leaves no
temporary file.

A worker that dies (a crash in a native library, the out-of-memory killer) breaks the pool: the
logs that were running are retried one at a time in a pool of their own after the others, and
the one that kills its worker again is recorded as failed.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import select
import shutil
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import forkserver
from pathlib import Path
from typing import Any

import wrenchid
from wrenchid.batch.journal import JOURNAL
from wrenchid.batch.task import LogOutcome, LogTask, _one_line
from wrenchid.fileio import cleanup_live, pid_alive, sweep_stale

__all__ = ["WORKER_ENV", "run_pool"]

WORKER_ENV: dict[str, str] = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
                              "MKL_NUM_THREADS": "1"}
"""The environment of the pool's workers besides the command's."""

_PRELOAD = ["wrenchid.batch.task"]


@contextlib.contextmanager
def _worker_environment() -> Iterator[None]:
    """``os.environ`` as the workers get it, for the processes started inside the block."""
    package_root = str(Path(wrenchid.__file__).resolve().parents[1])
    path = os.environ.get("PYTHONPATH", "")
    env = {**WORKER_ENV, "PYTHONSAFEPATH": "1",
           "PYTHONPATH": os.pathsep.join(x for x in (package_root, path) if x)}
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _pool_context() -> Any:
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(_PRELOAD)
        with _worker_environment():
            forkserver.ensure_running()
        return ctx
    return multiprocessing.get_context("spawn")


def _watch(parent: int) -> None:
    """Wait for the process ``parent`` to end, then end this one (its temporary files
    removed)."""
    try:
        fd = os.pidfd_open(parent)
    except ProcessLookupError:  # already gone
        pass
    except (AttributeError, OSError):  # no pidfd here: poll
        while pid_alive(parent):
            time.sleep(0.5)
    else:
        select.select([fd], [], [])
    cleanup_live()
    os._exit(1)


def _init_worker(parent: int) -> None:
    """Pool-worker start-up: quiet logging (the readers' messages are recorded in each
    run.json), Ctrl-C left to the command, and death with the command."""
    logging.getLogger("wrenchid").addHandler(logging.NullHandler())
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_watch, args=(parent,), name="wrenchid-watch", daemon=True).start()


def _crash(task: LogTask, what: str) -> LogOutcome:
    return LogOutcome(task.log, task.name, False, None, "", "WorkerCrash", what, True)


def _new_pool(n: int, ctx: Any) -> ProcessPoolExecutor:
    with _worker_environment():  # for a spawn context (forkserver: already running)
        return ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=_init_worker,
                                   initargs=(os.getpid(),))


def _stop(pool: ProcessPoolExecutor, tasks: Sequence[LogTask]) -> None:
    """Kill the pool's workers at once and remove what they left half-written in the folders
    of ``tasks`` (temporary files of processes that are gone)."""
    workers = dict(getattr(pool, "_processes", None) or {})
    for pid in workers:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
    for p in workers.values():
        with contextlib.suppress(Exception):
            p.join(5.0)
    pool.shutdown(wait=True, cancel_futures=True)
    folders = {Path(t.out_dir) / t.name for t in tasks} | {Path(t.out_dir) / JOURNAL
                                                           for t in tasks}
    for d in folders:
        sweep_stale(d)
        with contextlib.suppress(OSError):
            d.rmdir()  # a folder made for outputs that never came


def _one_pool(queue: Sequence[LogTask], jobs: int, ctx: Any,
              function: Callable[[LogTask], LogOutcome],
              on_done: Callable[[LogOutcome], None]) -> tuple[set[str], bool]:
    """Run ``queue`` on one pool; the logs done, and whether a worker died."""
    done: set[str] = set()
    broken = False
    pool = _new_pool(max(1, min(jobs, len(queue))), ctx)
    try:
        futures: dict[Future[LogOutcome], LogTask] = {pool.submit(function, t): t
                                                      for t in queue}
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
    except BaseException:  # Ctrl-C, SIGTERM: stop the workers now, not after their logs
        _stop(pool, [t for t in queue if t.log not in done])
        raise
    pool.shutdown(wait=True)
    return done, broken


def _marked(running_dirs: set[str]) -> set[str]:
    """The logs that the workers marked as running."""
    marked: set[str] = set()
    for d in running_dirs:
        p = Path(d)
        if p.is_dir():
            for m in p.iterdir():
                with contextlib.suppress(OSError):
                    marked.add(os.fsdecode(m.read_bytes()))
    return marked


def _retry_alone(task: LogTask, ctx: Any, function: Callable[[LogTask], LogOutcome]
                 ) -> LogOutcome:
    pool = _new_pool(1, ctx)
    try:
        outcome = pool.submit(function, task).result()
    except BrokenProcessPool:
        outcome = _crash(task, "the worker process died while replaying this log (twice: a "
                         "crash in a native library or the out-of-memory killer)")
    except BaseException:
        _stop(pool, [task])
        raise
    pool.shutdown(wait=True)
    return outcome


def run_pool(tasks: Sequence[LogTask], jobs: int, function: Callable[[LogTask], LogOutcome],
             on_done: Callable[[LogOutcome], None]) -> None:
    """Run ``tasks`` on a process pool of ``jobs`` workers; see the module docstring for dead
    workers and interruptions."""
    ctx = _pool_context()
    queue = list(tasks)
    suspects: list[LogTask] = []
    running_dirs = {t.running_dir for t in tasks if t.running_dir}
    try:
        while queue:
            for d in running_dirs:
                shutil.rmtree(d, ignore_errors=True)
            done, broken = _one_pool(queue, jobs, ctx, function, on_done)
            if not broken:
                break
            left = [t for t in queue if t.log not in done]
            marked = _marked(running_dirs)
            hit = [t for t in left if t.log in marked]
            if not hit:  # no marks (a worker died before marking): suspect everything left
                hit = left
            suspects.extend(hit)
            queue = [t for t in left if t.log not in marked] if len(hit) < len(left) else []
        for task in suspects:
            on_done(_retry_alone(task, ctx, function))
    finally:
        for d in running_dirs:
            shutil.rmtree(d, ignore_errors=True)
