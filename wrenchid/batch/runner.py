"""Replaying many logs: the plan (what to replay, what to skip) and the batch directory; the
workers are in :mod:`wrenchid.batch.workers`.

The batch directory ``DIR`` holds

``DIR/<name>/``
    each log's ``estimate.parquet``, ``events.csv`` and ``run.json``, exactly as
    ``wrenchid replay -o DIR/<name>`` writes them (the names:
    :func:`~wrenchid.batch.inputs.output_names`).
``DIR/fleet.parquet``
    one row per log replayed without error (:data:`~wrenchid.outputs.FLEET_COLUMNS`), in
    log-path order, with the per-vehicle views in its metadata
    (:class:`wrenchid.outputs.FleetTable`).
``DIR/failures.csv``
    one row per log that failed: ``log, name, vehicle_file, error, message`` (``error`` is the
    exception's class, ``message`` the one-line explanation); only the header when none did.
``DIR/batch.json``
    the manifest (:class:`wrenchid.outputs.BatchManifest`): for each log its SHA-256, file
    signature (size, times, inode), vehicle file and its SHA-256, the key of the options, the
    outcome, the seconds it took and its fleet row.

Re-running. A log is skipped when its SHA-256, its vehicle file's SHA-256, the replay options
and the wrenchid version are those of the manifest and its outputs are in place. The SHA-256 is
recomputed only when the file's signature changed (like ``git status``), so an unchanged batch
is checked without reading the logs. A log that failed on its input (a
:class:`~wrenchid.errors.WrenchidError` while reading or computing) is skipped as well, since it
would fail again; a failure for any other reason (a worker that died, a full disk) is retried.
``force=True`` replays everything.

Writing. Each log's three files are written by its worker in one transaction (all or none);
``fleet.parquet``, ``failures.csv`` and ``batch.json`` are written together in one transaction at
the end. The manifest is also saved at least every few seconds while a batch runs, so an
interrupted batch resumes where it stopped. Folders of skipped logs whose name changed are
moved in one transaction before any log is replayed.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from wrenchid import __version__
from wrenchid.batch.fleet import fleet_table
from wrenchid.batch.inputs import (
    DEFAULT_INCLUDE,
    VehicleMap,
    expand_logs,
    load_vehicle_map,
    output_names,
)
from wrenchid.batch.workers import (
    LogOutcome,
    LogTask,
    check_scheduler,
    default_jobs,
    replay_task,
    run_tasks,
)
from wrenchid.digest import file_sha256
from wrenchid.errors import ConfigError, DataError, one_line
from wrenchid.fileio import Transaction, dumps
from wrenchid.outputs.common import check_version, read_json
from wrenchid.outputs.fleet import FAILURE_COLUMNS, FailuresTable, FleetTable, FleetViews
from wrenchid.outputs.manifest import MANIFEST_FORMAT_VERSION, BatchManifest, ManifestEntry
from wrenchid.outputs.replay import REPLAY_FILES, check_out_dir
from wrenchid.replay import ReplayOptions
from wrenchid.vehicle import Vehicle, load_vehicle

try:
    import fcntl
except ImportError:  # no advisory locks on this platform
    fcntl = None  # type: ignore[assignment]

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
    "options_key",
    "replay_task",
    "run_batch",
    "run_tasks",
]

MANIFEST = "batch.json"
FLEET = "fleet.parquet"
FAILURES = "failures.csv"

FLEET_VERSION = 1
"""Version of the fleet-row computation; part of the options key, so a change replays."""

_SAVE_EVERY_S = 5.0
_RUNNING = ".batch-running"
_LOCK = ".batch.lock"

Progress = Callable[[int, int, LogOutcome], None]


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
        views: the per-vehicle views written with the fleet table.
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
    views: FleetViews | None = None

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
    if fcntl is None:
        yield
        return
    fh = (out / _LOCK).open("a+")
    try:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise ConfigError(f"`out_dir` {out}: another wrenchid batch is writing to this "
                              "directory", param="out_dir") from None
        yield
    finally:
        fh.close()


# ---- the manifest -------------------------------------------------------------------------


def _read_manifest(out: Path) -> tuple[dict[str, ManifestEntry], str | None]:
    """The manifest's entries and a warning when it is unreadable (then every log is
    replayed).

    Raises:
        DataError: a manifest of a newer version (it is not overwritten by an older one).
    """
    p = out / MANIFEST
    if not p.is_file():
        return {}, None
    try:
        doc = read_json(p)
    except DataError as err:
        return {}, f"{one_line(str(err))}: the manifest is unreadable; every log is replayed"
    key = "format_version" if "format_version" in doc else "version"
    found = doc.get(key)
    if isinstance(found, int) and not isinstance(found, bool) and found > MANIFEST_FORMAT_VERSION:
        check_version(found, MANIFEST_FORMAT_VERSION, str(p), key)  # refused: newer
    try:
        manifest = BatchManifest.from_dict(doc, str(p))
    except DataError as err:
        return {}, f"{one_line(str(err))}: the manifest is unreadable; every log is replayed"
    return dict(manifest.logs), None


def _write_manifest(out: Path, entries: Mapping[str, ManifestEntry]) -> None:
    with Transaction() as tx:
        BatchManifest(entries).write(tx, out / MANIFEST)


def _remove_outputs(d: Path) -> None:
    """Delete a log folder's replay outputs (and the folder when nothing else is in it)."""
    for name in REPLAY_FILES:
        with contextlib.suppress(OSError):
            (d / name).unlink()
    with contextlib.suppress(OSError):
        d.rmdir()


def _has_outputs(d: Path) -> bool:
    return all((d / n).is_file() for n in REPLAY_FILES)


def options_key(options: ReplayOptions, vehicle_sha256: str) -> str:
    """A digest of everything besides the log that decides a replay's outputs."""
    doc = {"options": options.to_dict(), "vehicle_sha256": vehicle_sha256,
           "wrenchid": __version__, "fleet": FLEET_VERSION}
    return hashlib.sha256(dumps(doc, indent=None, sort_keys=True).encode()).hexdigest()


def _still_valid(prev: ManifestEntry, out: Path) -> bool:
    """Whether an unchanged log's recorded outcome stands: outputs in place, or an input
    failure."""
    if prev.ok:
        return prev.row is not None and _has_outputs(out / prev.name)
    return not prev.retry


# ---- the plan -----------------------------------------------------------------------------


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
    previous: ManifestEntry | None = None
    skip: bool = False


def _make_plans(paths: Sequence[Path], names: Mapping[Path, str], vmap: VehicleMap,
                opts: ReplayOptions, manifest: Mapping[str, ManifestEntry]
                ) -> tuple[list[_Plan], dict[Path, tuple[Vehicle, str]]]:
    """One plan per log, and the vehicles (with their files' SHA-256) they use."""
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
    return plans, vehicles


def _hash_changed(plans: Sequence[_Plan], workers: int) -> None:
    """Fill ``sha256`` from the manifest where the signature is unchanged, else hash."""
    todo = []
    for p in plans:
        prev = p.previous
        if prev is not None and prev.signature == p.signature and prev.sha256:
            p.sha256 = prev.sha256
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


def _mark_skips(plans: Sequence[_Plan], out: Path, force: bool) -> None:
    """Mark the logs whose recorded outcome stands (same content, vehicle and options)."""
    for p in plans:
        prev = p.previous
        if p.vehicle is None or force or prev is None or not p.sha256 \
                or prev.sha256 != p.sha256 or prev.key != p.key:
            continue
        p.skip = _still_valid(prev, out)


def _relocate(out: Path, plans: Sequence[_Plan], current: set[str]) -> None:
    """Move the folders of skipped logs whose name changed (one transaction: every folder is
    moved to a temporary name first, as one log's new name may be another's old one), and
    remove the old folders of logs replayed under a new name."""
    moves = [p for p in plans if p.skip and p.previous is not None and p.previous.ok
             and p.previous.name != p.name]
    for p in plans:
        prev = p.previous
        if p.skip or prev is None or not prev.ok:
            continue
        if prev.name != p.name and prev.name.lower() not in current:
            _remove_outputs(out / prev.name)
    if not moves:
        return
    with Transaction() as tx:
        for p in moves:
            assert p.previous is not None
            tmp = tx.reserve_dir(out / p.name)
            try:
                os.replace(out / p.previous.name, tmp)
            except OSError as err:
                raise ConfigError(f"{out / p.previous.name}: cannot move to {out / p.name} "
                                  f"({err.strerror or err})") from None


def _carried(p: _Plan) -> ManifestEntry:
    """The manifest entry of a skipped log: its previous one under its current name."""
    assert p.previous is not None
    row = None if p.previous.row is None else {**p.previous.row, "name": p.name}
    return replace(p.previous, name=p.name, signature=p.signature, size_bytes=p.size, row=row)


def _unmapped(p: _Plan, mapping: str) -> ManifestEntry:
    """The manifest entry of a log that no entry of the mapping file matches."""
    return ManifestEntry(p.name, p.sha256, p.signature, p.size, status="failed",
                         error="ConfigError", retry=True,
                         message=f"{mapping}: no entry matches this log; add a pattern for it "
                                 "(\"**\" matches every log)")


def _entries_before(plans: Sequence[_Plan], manifest: Mapping[str, ManifestEntry],
                    mapping: str, out: Path) -> tuple[dict[str, ManifestEntry], list[str]]:
    """The manifest entries that stand before any log is replayed (skipped logs, logs without
    a vehicle, logs of earlier runs not in this batch), and the warnings about them."""
    warnings: list[str] = []
    entries: dict[str, ManifestEntry] = {}
    for p in plans:
        if p.skip and p.previous is not None:
            entries[str(p.log)] = _carried(p)
    no_vehicle = [p for p in plans if p.vehicle is None]
    for p in no_vehicle:
        entries[str(p.log)] = _unmapped(p, mapping)
    if no_vehicle:
        unmatched = ", ".join(p.name for p in no_vehicle[:5])
        more = f" and {len(no_vehicle) - 5} more" if len(no_vehicle) > 5 else ""
        warnings.append(f"{len(no_vehicle)} log(s) match no entry of the vehicle mapping "
                        f"and were not replayed ({unmatched}{more}; see failures.csv)")
    # logs recorded by earlier runs but not named now keep their record and folder
    in_batch = {str(p.log) for p in plans}
    current = {p.name.lower() for p in plans}
    kept = {k: v for k, v in manifest.items()
            if k not in in_batch and v.name.lower() not in current}
    entries.update(kept)
    if kept:
        warnings.append(f"{len(kept)} log(s) of earlier runs are not in this batch: their "
                        f"folders and records stay in {out}, and fleet.parquet lists this "
                        "batch's logs only")
    return entries, warnings


class _Recorder:
    """Records each outcome as it arrives: the manifest entry, the progress callback, and the
    manifest saved every few seconds."""

    def __init__(self, out: Path, plans: Sequence[_Plan], entries: dict[str, ManifestEntry],
                 vehicles: Mapping[Path, tuple[Vehicle, str]], total: int,
                 progress: Progress | None) -> None:
        self.out = out
        self.by_log = {str(p.log): p for p in plans}
        self.entries = entries
        self.vehicles = vehicles
        self.total = total
        self.progress = progress
        self.outcomes: list[LogOutcome] = []
        self.last_save = time.monotonic()

    def __call__(self, o: LogOutcome) -> None:
        p = self.by_log[o.log]
        self.outcomes.append(o)
        sha = o.sha256 or p.sha256
        common: dict[str, Any] = {
            "name": p.name, "sha256": sha, "signature": p.signature, "size_bytes": p.size,
            "vehicle_file": str(p.vehicle_file),
            "vehicle_sha256": self.vehicles[p.vehicle_file][1] if p.vehicle_file else "",
            "key": p.key, "seconds": round(o.seconds, 4)}
        if o.ok and o.row is not None:
            row = {**o.row, "name": p.name, "log": str(p.log), "size_bytes": p.size,
                   "sha256": sha, "vehicle_file": str(p.vehicle_file)}
            entry = ManifestEntry(**common, status="ok", row=row)
        else:
            entry = ManifestEntry(**common, status="failed", error=o.error, message=o.message,
                                  retry=o.retry, traceback=o.detail)
            _remove_outputs(self.out / p.name)
        self.entries[o.log] = entry
        if self.progress is not None:
            self.progress(len(self.outcomes), self.total, o)
        if time.monotonic() - self.last_save > _SAVE_EVERY_S:
            _write_manifest(self.out, self.entries)
            self.last_save = time.monotonic()


def _check_arguments(out_dir: str | os.PathLike[str], jobs: int | None,
                     scheduler: str | None) -> Path:
    out = check_out_dir(Path(out_dir).expanduser())
    if jobs is not None and jobs < 1:
        raise ConfigError(f"`jobs`: expected a positive number of workers, got {jobs}",
                          param="jobs")
    if scheduler is not None:
        check_scheduler(scheduler)  # before anything is written
    return out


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
            file. DataError: a manifest written by a newer wrenchid. A log that cannot be
            replayed never raises: it goes to ``failures.csv``.
    """
    t_start = time.perf_counter()
    opts = options if options is not None else ReplayOptions()
    out = _check_arguments(out_dir, jobs, scheduler)
    vmap = load_vehicle_map(vehicle)
    paths = expand_logs(logs, include, skip=[out])
    names = output_names(paths)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ConfigError(f"`out_dir` {out}: cannot create the directory ({err.strerror})",
                          param="out_dir") from None
    with _locked(out):
        manifest, problem = _read_manifest(out)
        plans, vehicles = _make_plans(paths, names, vmap, opts, manifest)
        if not force:
            _hash_changed(plans, jobs or default_jobs())
        _mark_skips(plans, out, force)
        _relocate(out, plans, {p.name.lower() for p in plans})
        entries, warnings = _entries_before(plans, manifest, vmap.describe(), out)
        if problem:
            warnings.insert(0, problem)
        todo = sorted((p for p in plans if not p.skip and p.vehicle is not None),
                      key=lambda q: (-q.size, str(q.log)))
        running = str(out / _RUNNING) if scheduler is None else None
        tasks = [LogTask(str(p.log), p.name, str(out), p.vehicle, str(p.vehicle_file), opts,
                         p.size, running) for p in todo if p.vehicle is not None]
        record = _Recorder(out, plans, entries, vehicles, len(tasks), progress)
        try:
            workers = run_tasks(tasks, record, jobs=jobs, scheduler=scheduler,
                                function=function)
        except BaseException:
            _write_manifest(out, entries)
            raise
        written, table, failures = _finish(out, paths, entries)
    replayed_bytes = sum(record.by_log[o.log].size for o in record.outcomes)
    return BatchResult(
        out, tuple(paths), names, tuple(sorted(record.outcomes, key=lambda o: o.log)),
        tuple(p.log for p in plans if p.skip), table.frame, failures.frame,
        time.perf_counter() - t_start, replayed_bytes, workers, written, tuple(warnings),
        table.views)


def _finish(out: Path, paths: Sequence[Path], entries: Mapping[str, ManifestEntry]
            ) -> tuple[tuple[Path, ...], FleetTable, FailuresTable]:
    """Write fleet.parquet, failures.csv and batch.json, in one transaction."""
    rows = []
    failures = []
    for log in paths:
        e = entries.get(str(log))
        if e is None:
            continue
        if e.ok and e.row is not None:
            rows.append(e.row)
        else:
            failures.append({"log": str(log), "name": e.name, "vehicle_file": e.vehicle_file,
                             "error": e.error, "message": e.message})
    table = fleet_table(rows)
    fail = FailuresTable.from_rows(failures)
    targets = (out / FLEET, out / FAILURES, out / MANIFEST)
    with Transaction() as tx:
        table.write(tx, targets[0])
        fail.write(tx, targets[1])
        BatchManifest(entries).write(tx, targets[2])
    return targets, table, fail
