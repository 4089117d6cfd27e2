"""Replaying many logs: the plan (what to replay, what to skip), the workers (a local process
pool or a Dask cluster) and the batch directory.

The batch directory ``DIR`` holds

``DIR/<name>/``
    each log's ``estimate.parquet``, ``events.csv`` and ``run.json``, exactly as
    ``wrenchid replay -o DIR/<name>`` writes them (the names:
    :func:`~wrenchid.batch.inputs.output_names`).
``DIR/fleet.parquet``
    one row per log replayed without error (:data:`~wrenchid.batch.fleet.FLEET_COLUMNS`),
    in log-path order.
``DIR/failures.csv``
    one row per log that failed: ``log, name, vehicle_file, error, message`` (``error`` is the
    exception's class, ``message`` the one-line explanation); only the header when none did.
``DIR/batch.json``
    the manifest: for each log its SHA-256, file signature (size, times, inode), vehicle file and
    its SHA-256, the key of the options, the outcome, the seconds it took and its fleet row.

Re-running. A log is skipped when its SHA-256, its vehicle file's SHA-256, the replay options
and the wrenchid version are those of the manifest and its outputs are in place. The SHA-256 is
recomputed only when the file's signature changed (like ``git status``), so an unchanged batch
is checked without reading the logs. A log that failed on its input (a
:class:`~wrenchid.errors.WrenchidError` while reading or computing) is skipped as well, since it
would fail again; a failure for any other reason (a worker that died, a full disk) is retried.
``force=True`` replays everything.

Workers. Locally a :class:`concurrent.futures.ProcessPoolExecutor` (``forkserver`` start method
where available, so each worker starts from a process that has wrenchid imported) runs one log
per task, largest first. A worker that dies (a crash in a native library, the out-of-memory
killer) breaks the pool: the logs that were running are retried one at a time in a pool of
their own after the others, and the one that kills its worker again is recorded as failed.
With a Dask scheduler address the same task function runs on the cluster through
:mod:`dask.distributed` (imported only then); the logs and ``DIR`` must be on a file system
that the client and every worker see under the same paths.

Everything in ``DIR`` is written under a temporary name and renamed; the manifest is saved at
least every few seconds while a batch runs, so an interrupted batch resumes where it stopped.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json
import math
import multiprocessing
import os
import shutil
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from wrenchid import __version__
from wrenchid.batch.fleet import fleet_row, fleet_table
from wrenchid.batch.inputs import (
    DEFAULT_INCLUDE,
    expand_logs,
    load_vehicle_map,
    output_names,
)
from wrenchid.digest import file_sha256
from wrenchid.errors import ConfigError, WrenchidError, one_line
from wrenchid.replay import ReplayOptions
from wrenchid.vehicle import Vehicle, load_vehicle

__all__ = [
    "FAILURES",
    "FAILURE_COLUMNS",
    "FLEET",
    "MANIFEST",
    "REPLAY_FILES",
    "BatchResult",
    "LogOutcome",
    "LogTask",
    "default_jobs",
    "file_sha256",
    "replay_task",
    "run_batch",
    "run_tasks",
]

MANIFEST = "batch.json"
FLEET = "fleet.parquet"
FAILURES = "failures.csv"
FAILURE_COLUMNS: tuple[str, ...] = ("log", "name", "vehicle_file", "error", "message")
"""Columns of ``failures.csv``."""
REPLAY_FILES: tuple[str, ...] = ("estimate.parquet", "events.csv", "run.json")
"""What ``replay`` writes into each log's folder."""

FLEET_VERSION = 1
"""Version of the fleet-row computation; part of the options key, so a change replays."""

_SAVE_EVERY_S = 5.0
_RUNNING = ".batch-running"
_LOCK = ".batch.lock"

Progress = Callable[[int, int, "LogOutcome"], None]


def default_jobs() -> int:
    """The number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def _signature(path: Path) -> str:
    """Size, modification and change times and inode of a file, or of every file of a folder:
    when this is unchanged, so is the content (the check ``git status`` makes)."""
    def one(p: Path) -> str:
        st = p.stat()
        return f"{st.st_size}:{st.st_mtime_ns}:{st.st_ctime_ns}:{st.st_ino}"

    if path.is_dir():
        h = hashlib.sha256()
        for p in sorted(x for x in path.rglob("*") if x.is_file()):
            h.update(f"{p.relative_to(path)}={one(p)};".encode())
        return "dir:" + h.hexdigest()
    return one(path)


def _size(path: Path) -> int:
    if path.is_dir():
        return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())
    return path.stat().st_size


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
    from wrenchid.replay import run_replay, write_replay

    t0 = time.perf_counter()
    marker = None
    if task.running_dir is not None:
        marker = Path(task.running_dir) / f"{task.name}.{os.getpid()}"
        with contextlib.suppress(OSError):
            marker.parent.mkdir(parents=True, exist_ok=True)
            marker.write_text(task.log, encoding="utf-8")
    try:
        try:
            result = run_replay(task.log, task.vehicle, task.options)
            row = fleet_row(result)
        except WrenchidError as err:
            return _failed(task, err, False, t0)
        except Exception as err:  # a bug or a resource problem: recorded, retried next run
            return _failed(task, err, True, t0, traceback.format_exc(limit=8))
        out = Path(task.out_dir) / task.name
        try:
            write_replay(result, out)
            run = json.loads((out / "run.json").read_text(encoding="utf-8"))
            sha = str(run["inputs"]["log"]["sha256"])
        except (WrenchidError, OSError, ValueError, KeyError) as err:
            return _failed(task, err, True, t0)
        return LogOutcome(task.log, task.name, True, row, sha, seconds=time.perf_counter() - t0)
    finally:
        if marker is not None:
            with contextlib.suppress(OSError):
                marker.unlink()


# ---- executing tasks ------------------------------------------------------------------------


def _pool_context() -> Any:
    methods = multiprocessing.get_all_start_methods()
    if "forkserver" in methods:
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["wrenchid.batch.runner"])
        return ctx
    return multiprocessing.get_context("spawn")


def _quiet_worker() -> None:
    """Pool-worker start-up: the readers' log messages are recorded in each run.json, so the
    workers do not also print them (logging's last-resort handler would)."""
    import logging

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


def _check_scheduler(address: str) -> None:
    """dask.distributed is installed and the scheduler address is reachable."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise ConfigError(
            f"--scheduler {address}: running on a Dask cluster needs dask.distributed, which "
            'is not installed; install it with: pip install "wrenchid[dask]"') from None
    _reachable(address)


def _connect(address: str) -> Any:
    _check_scheduler(address)
    from distributed import Client

    try:
        return Client(address, timeout="10s", set_as_default=False)  # type: ignore[no-untyped-call]
    except (OSError, TimeoutError, ValueError) as err:
        raise ConfigError(f"--scheduler {address}: cannot connect to the Dask scheduler "
                          f"({_one_line(err)})") from None


def _reachable(address: str) -> None:
    """Check a ``tcp://HOST:PORT`` (or ``HOST:PORT``) scheduler address and that something
    listens there, in a few seconds and before a Dask client exists (a client that fails to
    connect retries until its timeout, then complains again when it is collected). Other
    schemes (``tls://``, ``inproc://``...) are left to Dask."""
    import re
    import socket

    m = re.fullmatch(r"(?:tcp://)?\[?([^\[\]/]+?)\]?:(\d{1,5})/?", address.strip())
    if m is None:
        if "://" in address and not address.startswith("tcp://"):
            return
        raise ConfigError(f"--scheduler {address}: expected a scheduler address "
                          "tcp://HOST:PORT (e.g. tcp://10.0.0.5:8786)")
    host, port = m.group(1), int(m.group(2))
    try:
        with socket.create_connection((host, port), timeout=5.0):
            pass
    except OSError as err:
        raise ConfigError(f"--scheduler {address}: cannot connect to the Dask scheduler "
                          f"({err.strerror or err})") from None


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
        raise ConfigError(f"--jobs: expected a positive number of workers, got {n_jobs}")
    used = max(1, min(n_jobs, len(tasks)))
    if tasks:
        _run_pool(tasks, n_jobs, function, on_done)
    return f"process pool, {used} worker{'s' if used != 1 else ''}"


# ---- the batch directory ------------------------------------------------------------------


@dataclass(frozen=True)
class BatchResult:
    """What a batch did.

    Attributes:
        out_dir: the batch directory.
        logs: every log of the batch, in path order.
        names: output folder of each log.
        replayed: outcomes of the logs replayed in this run.
        skipped: logs skipped as unchanged (their previous outcome stands).
        fleet: the fleet table (pandas), as written to ``fleet.parquet``.
        failures: the failures table (pandas), as written to ``failures.csv``.
        seconds: wall time of the run (s).
        bytes_replayed: total size of the logs replayed (B).
        workers: description of the workers.
        written: the files written.
        warnings: messages for the user.
    """

    out_dir: Path
    logs: tuple[Path, ...]
    names: Mapping[Path, str]
    replayed: tuple[LogOutcome, ...]
    skipped: tuple[Path, ...]
    fleet: Any
    failures: Any
    seconds: float
    bytes_replayed: int
    workers: str
    written: tuple[Path, ...]
    warnings: tuple[str, ...] = field(default=())

    @property
    def n_ok(self) -> int:
        """Logs in the fleet table."""
        return len(self.fleet)

    @property
    def n_failed(self) -> int:
        """Logs in the failures table."""
        return len(self.failures)


@contextlib.contextmanager
def _locked(out: Path) -> Iterator[None]:
    """Hold an exclusive lock on the batch directory (one batch writes it at a time)."""
    try:
        import fcntl
    except ImportError:  # no advisory locks on this platform
        yield
        return
    fh = (out / _LOCK).open("a+")
    try:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise ConfigError(f"-o {out}: another wrenchid batch is writing to this "
                              "directory") from None
        yield
    finally:
        fh.close()


def _read_manifest(out: Path) -> tuple[dict[str, dict[str, Any]], str | None]:
    p = out / MANIFEST
    if not p.is_file():
        return {}, None
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
        logs = data["logs"]
        if not isinstance(logs, dict):
            raise TypeError("logs")
    except (OSError, ValueError, KeyError, TypeError) as err:
        return {}, (f"{p}: unreadable manifest ({_one_line(err)}); every log is replayed")
    return {str(k): v for k, v in logs.items() if isinstance(v, dict)}, None


def _json_row(row: Mapping[str, Any]) -> dict[str, Any]:
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in row.items()}


def _atomic_text(path: Path, text: str) -> Path:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(text, encoding="utf-8")
    return tmp


def _write_manifest(out: Path, entries: Mapping[str, Mapping[str, Any]]) -> None:
    doc = {"format": "wrenchid batch manifest", "version": 1, "wrenchid": __version__,
           "logs": {k: entries[k] for k in sorted(entries)}}
    tmp = _atomic_text(out / MANIFEST, json.dumps(doc, indent=1, allow_nan=False) + "\n")
    tmp.replace(out / MANIFEST)


def _remove_outputs(d: Path) -> None:
    """Delete a log folder's replay outputs (and the folder when nothing else is in it)."""
    for name in REPLAY_FILES:
        with contextlib.suppress(OSError):
            (d / name).unlink()
    with contextlib.suppress(OSError):
        d.rmdir()


def _has_outputs(d: Path) -> bool:
    return all((d / n).is_file() for n in REPLAY_FILES)


def _move_into(src: Path, dst: Path) -> None:
    if not dst.exists():
        src.rename(dst)
        return
    for item in src.iterdir():
        target = dst / item.name
        if target.is_dir() and not target.is_symlink():
            shutil.rmtree(target)
        item.replace(target)
    src.rmdir()


def options_key(options: ReplayOptions, vehicle_sha256: str) -> str:
    """A digest of everything besides the log that decides a replay's outputs."""
    doc = {"options": options.to_dict(), "vehicle_sha256": vehicle_sha256,
           "wrenchid": __version__, "fleet": FLEET_VERSION}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


def _still_valid(prev: Mapping[str, Any], out: Path) -> bool:
    """Whether an unchanged log's recorded outcome stands: outputs in place, or an input
    failure."""
    if prev.get("status") == "ok":
        return isinstance(prev.get("row"), dict) and _has_outputs(out / str(prev.get("name")))
    return prev.get("status") == "failed" and not prev.get("retry", True)


@dataclass
class _Plan:
    log: Path
    name: str
    vehicle_file: Path | None
    vehicle: Vehicle | None
    key: str
    signature: str
    size: int
    sha256: str = ""
    previous: dict[str, Any] | None = None
    skip: bool = False


def _hash_changed(plans: Sequence[_Plan], workers: int) -> None:
    """Fill ``sha256`` from the manifest where the signature is unchanged, else hash."""
    todo = []
    for p in plans:
        prev = p.previous
        if prev is not None and prev.get("signature") == p.signature and prev.get("sha256"):
            p.sha256 = str(prev["sha256"])
        elif prev is not None:
            todo.append(p)
    if not todo:
        return

    def digest(p: _Plan) -> None:
        try:
            p.sha256 = file_sha256(p.log)
        except OSError:
            p.sha256 = ""

    with ThreadPoolExecutor(max_workers=max(1, workers)) as pool:
        list(pool.map(digest, todo))


def _relocate(out: Path, plans: Sequence[_Plan], current: set[str]) -> None:
    """Move the folders of skipped logs whose name changed, and remove the old folders of logs
    replayed under a new name. Moves go through temporary names, as one log's new name may
    be another's old one."""
    staged: list[tuple[Path, Path]] = []
    for i, p in enumerate(q for q in plans if q.skip and q.previous is not None
                          and q.previous.get("status") == "ok"
                          and q.previous.get("name") != q.name):
        assert p.previous is not None
        tmp = out / f".batch-move-{i}"
        if tmp.exists():
            shutil.rmtree(tmp)
        (out / str(p.previous["name"])).rename(tmp)
        staged.append((tmp, out / p.name))
    for p in plans:
        prev = p.previous
        if p.skip or prev is None or prev.get("status") != "ok":
            continue
        old = str(prev.get("name"))
        if old != p.name and old.lower() not in current:
            _remove_outputs(out / old)
    for tmp, target in staged:
        if target.exists():
            _remove_outputs(target)
        _move_into(tmp, target)


def _carried(p: _Plan) -> dict[str, Any]:
    """The manifest entry of a skipped log: its previous one under its current name."""
    assert p.previous is not None
    e = dict(p.previous)
    e.update(name=p.name, signature=p.signature, size_bytes=p.size)
    if isinstance(e.get("row"), dict):
        e["row"] = {**e["row"], "name": p.name}
    return e


def _unmapped(p: _Plan, mapping: str) -> dict[str, Any]:
    """The manifest entry of a log that no entry of the mapping file matches."""
    return {"name": p.name, "sha256": p.sha256, "signature": p.signature,
            "size_bytes": p.size, "vehicle_file": "", "vehicle_sha256": "", "key": "",
            "status": "failed", "error": "ConfigError", "retry": True, "seconds": 0.0,
            "message": f"{mapping}: no entry matches this log; add a pattern for it "
                       "(\"**\" matches every log)"}


def run_batch(
    logs: Iterable[str | os.PathLike[str]],
    vehicle: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    options: ReplayOptions | None = None,
    *,
    jobs: int | None = None,
    scheduler: str | None = None,
    force: bool = False,
    include: Sequence[str] = DEFAULT_INCLUDE,
    progress: Progress | None = None,
    function: Callable[[LogTask], LogOutcome] = replay_task,
) -> BatchResult:
    """Replay every log into ``out_dir`` and write the fleet table.

    Args:
        logs: files, directories (searched recursively) or glob patterns.
        vehicle: a vehicle file, or a mapping file of ``pattern: vehicle.yaml`` entries
            (:func:`~wrenchid.batch.inputs.load_vehicle_map`).
        out_dir: the batch directory (created if needed).
        options: replay options, the same for every log.
        jobs: local worker processes (default: the cores this process may use).
        scheduler: a Dask scheduler address instead of the local pool.
        force: replay every log, even unchanged ones.
        include: file-name patterns picked up in directory searches.
        progress: called as ``progress(done, total, outcome)`` after each replayed log.
        function: the task function (tests substitute one; it must be importable by workers).

    Returns:
        What was done; the files are written before it returns.

    Raises:
        ConfigError: bad arguments, no logs, an unusable output directory, a bad mapping
            file, or a Dask scheduler that cannot be reached. VehicleError: a bad vehicle
            file. A log that cannot be replayed never raises: it goes to ``failures.csv``.
    """
    t_start = time.perf_counter()
    opts = options if options is not None else ReplayOptions()
    out = Path(out_dir).expanduser()
    if out.exists() and not out.is_dir():
        raise ConfigError(f"-o {out}: expected a directory, got an existing file")
    if jobs is not None and jobs < 1:
        raise ConfigError(f"--jobs: expected a positive number of workers, got {jobs}")
    if scheduler is not None:
        _check_scheduler(scheduler)  # before anything is written
    vmap = load_vehicle_map(vehicle)
    paths = expand_logs(logs, include, skip=[out])
    names = output_names(paths)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ConfigError(f"-o {out}: cannot create the directory ({err.strerror})") from None
    warnings: list[str] = []
    with _locked(out):
        manifest, problem = _read_manifest(out)
        if problem:
            warnings.append(problem)
        vehicles: dict[Path, tuple[Vehicle, str]] = {}
        plans: list[_Plan] = []
        for log in paths:
            vf = vmap.vehicle_for(log)
            veh = None
            key = ""
            if vf is not None:
                if vf not in vehicles:
                    vehicles[vf] = (load_vehicle(vf), file_sha256(vf))
                veh, vsha = vehicles[vf]
                key = options_key(opts, vsha)
            try:
                sig, size = _signature(log), _size(log)
            except OSError:
                sig, size = "", 0
            plans.append(_Plan(log, names[log], vf, veh, key, sig, size,
                               previous=manifest.get(str(log))))
        if not force:
            _hash_changed(plans, jobs or default_jobs())

        entries: dict[str, dict[str, Any]] = {}
        no_vehicle: list[_Plan] = []
        for p in plans:
            prev = p.previous
            if p.vehicle is None:
                no_vehicle.append(p)
                continue
            if force or prev is None or not p.sha256 or prev.get("sha256") != p.sha256 \
                    or prev.get("key") != p.key:
                continue
            p.skip = _still_valid(prev, out)

        current = {p.name.lower() for p in plans}
        _relocate(out, plans, current)
        for p in plans:
            if p.skip and p.previous is not None:
                entries[str(p.log)] = _carried(p)
        for p in no_vehicle:
            entries[str(p.log)] = _unmapped(p, vmap.describe())
        if no_vehicle:
            unmatched = ", ".join(p.name for p in no_vehicle[:5])
            more = f" and {len(no_vehicle) - 5} more" if len(no_vehicle) > 5 else ""
            warnings.append(f"{len(no_vehicle)} log(s) match no entry of the vehicle mapping "
                            f"and were not replayed ({unmatched}{more}; see failures.csv)")

        # logs recorded by earlier runs but not named now keep their record and folder
        in_batch = {str(p.log) for p in plans}
        kept = {k: v for k, v in manifest.items()
                if k not in in_batch and str(v.get("name", "")).lower() not in current}
        entries.update(kept)
        if kept:
            warnings.append(f"{len(kept)} log(s) of earlier runs are not in this batch: their "
                            f"folders and records stay in {out}, and fleet.parquet lists this "
                            "batch's logs only")

        todo = [p for p in plans if not p.skip and p.vehicle is not None]
        by_log = {str(p.log): p for p in todo}
        running = str(out / _RUNNING) if scheduler is None else None
        tasks = [LogTask(str(p.log), p.name, str(out), p.vehicle, str(p.vehicle_file), opts,
                         p.size, running)
                 for p in sorted(todo, key=lambda q: (-q.size, str(q.log)))
                 if p.vehicle is not None]
        outcomes: list[LogOutcome] = []
        last_save = [time.monotonic()]

        def on_done(o: LogOutcome) -> None:
            p = by_log[o.log]
            outcomes.append(o)
            entry: dict[str, Any] = {
                "name": p.name, "sha256": o.sha256 or p.sha256, "signature": p.signature,
                "size_bytes": p.size, "vehicle_file": str(p.vehicle_file),
                "vehicle_sha256": vehicles[p.vehicle_file][1] if p.vehicle_file else "",
                "key": p.key, "status": "ok" if o.ok else "failed",
                "seconds": round(o.seconds, 4)}
            if o.ok and o.row is not None:
                entry["row"] = _json_row({**o.row, "name": p.name, "log": str(p.log),
                                          "size_bytes": p.size,
                                          "sha256": o.sha256 or p.sha256,
                                          "vehicle_file": str(p.vehicle_file)})
            else:
                entry.update(error=o.error, message=o.message, retry=o.retry)
                if o.detail:
                    entry["traceback"] = o.detail
                _remove_outputs(out / p.name)
            entries[o.log] = entry
            if progress is not None:
                progress(len(outcomes), len(tasks), o)
            if time.monotonic() - last_save[0] > _SAVE_EVERY_S:
                _write_manifest(out, entries)
                last_save[0] = time.monotonic()

        try:
            workers = run_tasks(tasks, on_done, jobs=jobs, scheduler=scheduler,
                                function=function)
        except BaseException:
            _write_manifest(out, entries)
            raise
        written = _finish(out, paths, entries)
    replayed_bytes = sum(by_log[o.log].size for o in outcomes)
    fleet, failures = written[1], written[2]
    return BatchResult(
        out, tuple(paths), names, tuple(sorted(outcomes, key=lambda o: o.log)),
        tuple(p.log for p in plans if p.skip), fleet, failures,
        time.perf_counter() - t_start, replayed_bytes, workers, written[0], tuple(warnings))


def _finish(out: Path, paths: Sequence[Path], entries: Mapping[str, Mapping[str, Any]]
            ) -> tuple[tuple[Path, ...], Any, Any]:
    """Write fleet.parquet, failures.csv and batch.json (temporary names, then renames)."""
    import pandas as pd
    import pyarrow.parquet as pq

    rows = []
    failures = []
    for log in paths:
        e = entries.get(str(log))
        if e is None:
            continue
        if e.get("status") == "ok":
            rows.append(e["row"])
        else:
            failures.append({"log": str(log), "name": e.get("name", ""),
                             "vehicle_file": e.get("vehicle_file", ""),
                             "error": e.get("error", ""), "message": e.get("message", "")})
    table = fleet_table(rows)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(FAILURE_COLUMNS)
    for f in failures:
        w.writerow([f[c] for c in FAILURE_COLUMNS])
    targets = (out / FLEET, out / FAILURES, out / MANIFEST)
    tmp_fleet = out / f".{FLEET}.tmp-{os.getpid()}"
    tmp_fail = None
    try:
        pq.write_table(table, tmp_fleet)
        tmp_fail = _atomic_text(out / FAILURES, buf.getvalue())
        tmp_fleet.replace(targets[0])
        tmp_fail.replace(targets[1])
        _write_manifest(out, entries)
    except OSError as err:
        tmp_fleet.unlink(missing_ok=True)
        if tmp_fail is not None:
            tmp_fail.unlink(missing_ok=True)
        raise ConfigError(f"-o {out}: cannot write the batch outputs ({err.strerror})") from None
    fleet = table.to_pandas()
    fail_frame = pd.DataFrame(failures, columns=list(FAILURE_COLUMNS))
    return targets, fleet, fail_frame
