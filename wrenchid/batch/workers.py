"""The workers of ``wrenchid batch``: one task per log (:mod:`wrenchid.batch.task`), run on a
local process pool (:mod:`wrenchid.batch.pool`) or a Dask cluster.

With a Dask scheduler address the same task function runs on the cluster through
:mod:`dask.distributed` (imported only then). The cluster's workers read the logs and write
``DIR/<name>/`` themselves, under the paths the command gives them (absolute, with symbolic
links resolved): the logs and the batch directory must be on storage that the command and every
worker see under those paths. A worker that dies is the scheduler's to handle: its tasks go to
the other workers (a task that kills three workers is given up, ``KilledWorker``). After each
log the command checks that the outputs the worker wrote are there for it too.
"""

from __future__ import annotations

import os
import re
import socket
from collections.abc import Callable, Sequence
from typing import Any

from wrenchid.batch.pool import run_pool
from wrenchid.batch.task import (
    NOT_ON_WORKER,
    LogOutcome,
    LogTask,
    _one_line,
    input_problem,
    replay_task,
)
from wrenchid.errors import ConfigError

__all__ = ["NOT_ON_WORKER", "LogOutcome", "LogTask", "check_scheduler", "default_jobs",
           "input_problem", "replay_task", "run_tasks"]


def default_jobs() -> int:
    """The number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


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
        run_pool(tasks, n_jobs, function, on_done)
    return f"process pool, {used} worker{'s' if used != 1 else ''}"
