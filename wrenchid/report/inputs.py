"""Finding and reading the result directories a report is built from.

A result directory is recognised by its marker file:

========================  ==========================================  ==================
marker                    written by                                  kind
========================  ==========================================  ==================
``identify.json``         ``wrenchid identify --report-data DIR``     identification
``estimate.parquet``      ``wrenchid replay -o DIR``                  replay
``iss.json``              ``wrenchid iss -o DIR``                     ISS
``fleet.parquet``         ``wrenchid batch -o DIR``                   fleet
========================  ==========================================  ==================

Each directory named on the command line is searched, itself and two levels below (so the
output folder of ``wrenchid demo`` works as one argument). The per-log replay folders inside
a batch directory are summarised by its fleet section and not searched. Every file is read
completely here, before anything is drawn, so that a damaged file stops the report with one
clear message instead of half a page.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from wrenchid.errors import ConfigError, DataError
from wrenchid.iss import ISS_FILE, SWEEPS_FILE, IssResult
from wrenchid.outputs import (
    EstimateTable,
    EventsTable,
    FailuresTable,
    FleetTable,
    FleetViews,
    RunRecord,
    read_json,
)

__all__ = [
    "MARKERS",
    "FleetData",
    "IdentifyData",
    "IssData",
    "ReplayData",
    "ReportInputs",
    "discover",
    "find_truth",
    "load_fleet",
    "load_inputs",
    "load_replay",
    "read_csv",
    "read_json",
    "read_parquet",
]

MARKERS: Mapping[str, str] = {
    "identify.json": "identify",
    "estimate.parquet": "replay",
    ISS_FILE: "iss",
    "fleet.parquet": "fleet",
}
"""Marker file → result kind."""

SEARCH_DEPTH = 2


def read_parquet(path: Path, required: Sequence[str] = ()) -> pd.DataFrame:
    """A parquet table; DataError for a damaged file or missing columns."""
    try:
        frame = pd.read_parquet(path)
    except OSError as err:
        raise DataError(f"{path}: cannot read ({err})") from err
    except Exception as err:  # pyarrow's ArrowInvalid and friends for damaged files
        raise DataError(f"{path}: not a readable parquet file ({err})") from err
    missing = [c for c in required if c not in frame.columns]
    if missing:
        raise DataError(f"{path}: missing column(s) {', '.join(missing)}; has "
                        f"{', '.join(map(str, frame.columns[:12]))}")
    return frame


def read_csv(path: Path, required: Sequence[str] = ()) -> pd.DataFrame:
    """A CSV table; DataError for unreadable text or missing columns."""
    try:
        frame = pd.read_csv(path)
    except pd.errors.EmptyDataError:
        frame = pd.DataFrame(columns=list(required))
    except (OSError, UnicodeDecodeError, pd.errors.ParserError) as err:
        raise DataError(f"{path}: not a readable CSV file ({err})") from err
    missing = [c for c in required if c not in frame.columns]
    if missing:
        raise DataError(f"{path}: missing column(s) {', '.join(missing)}")
    return frame


@dataclass(frozen=True)
class IdentifyData:
    """An identification report-data directory.

    Attributes:
        path: the directory.
        label: its name relative to the argument it was found under.
        manifest: ``identify.json``.
        tables: every ``*.parquet`` the manifest names, by file name.
        file_tables: the multi-file coefficient tables (``*_table.parquet``), by mode.
    """

    path: Path
    label: str
    manifest: dict[str, Any]
    tables: dict[str, pd.DataFrame]
    file_tables: dict[str, pd.DataFrame] = field(default_factory=dict)

    @property
    def files(self) -> list[Path]:
        """The files this result was read from."""
        names = ["identify.json", *sorted(self.tables)]
        return [self.path / n for n in names]


@dataclass(frozen=True)
class ReplayData:
    """A replay output directory.

    Attributes:
        path: the directory.
        label: its name relative to the argument it was found under.
        estimate: ``estimate.parquet`` (with the F/T sensor's wrench when replay wrote it).
        events: ``events.csv`` (no events when absent).
        run: ``run.json``, or None when absent.
        truth: the simulator's ``truth.parquet`` for the replayed log, when found.
        truth_path: where the truth was found.
        warnings: problems met while reading (missing optional files).
    """

    path: Path
    label: str
    estimate: EstimateTable
    events: EventsTable
    run: RunRecord | None
    truth: pd.DataFrame | None = None
    truth_path: Path | None = None
    warnings: tuple[str, ...] = ()

    @property
    def files(self) -> list[Path]:
        """The files this result was read from."""
        out = [self.path / "estimate.parquet"]
        for name in ("events.csv", "run.json"):
            if (self.path / name).exists():
                out.append(self.path / name)
        if self.truth_path is not None:
            out.append(self.truth_path)
        return out


@dataclass(frozen=True)
class IssData:
    """An ISS output directory.

    Attributes:
        path: the directory.
        label: its name relative to the argument it was found under.
        result: ``iss.json`` and ``iss_sweeps.parquet`` as :meth:`IssResult.read` reads them.
    """

    path: Path
    label: str
    result: IssResult

    @property
    def sweeps(self) -> pd.DataFrame | None:
        """The Remark 3 sweep table, when the directory has it."""
        return self.result.sweeps

    @property
    def files(self) -> list[Path]:
        """The files this result was read from."""
        out = [self.path / ISS_FILE]
        if self.sweeps is not None:
            out.append(self.path / SWEEPS_FILE)
        return out


@dataclass(frozen=True)
class FleetData:
    """One batch directory.

    Attributes:
        path: the directory holding ``fleet.parquet``.
        label: its name relative to the report argument.
        fleet: the fleet table, one row per log.
        views: the per-vehicle views ``wrenchid batch`` wrote with it, or None (a table
            written without them).
        failures: ``failures.csv`` (empty when absent).
    """

    path: Path
    label: str
    fleet: pd.DataFrame
    views: FleetViews | None
    failures: pd.DataFrame


@dataclass(frozen=True)
class ReportInputs:
    """Everything found under the report's arguments, in argument and path order."""

    roots: tuple[Path, ...]
    identify: tuple[IdentifyData, ...] = ()
    replay: tuple[ReplayData, ...] = ()
    iss: tuple[IssData, ...] = ()
    fleet: tuple[FleetData, ...] = ()

    @property
    def count(self) -> int:
        """Number of result directories."""
        return len(self.identify) + len(self.replay) + len(self.iss) + len(self.fleet)


def discover(roots: Sequence[Path]) -> list[tuple[Path, str, str]]:
    """``(directory, kind, label)`` for every result directory under ``roots``.

    Raises:
        ConfigError: an argument that is not a directory.
        DataError: an argument under which no wrenchid result lies.
    """
    if not roots:
        raise ConfigError("report: expected at least one result directory, got none")
    found: list[tuple[Path, str, str]] = []
    seen: set[tuple[Path, str]] = set()
    for root in roots:
        if not root.exists():
            raise ConfigError(f"{root}: no such directory")
        if not root.is_dir():
            raise ConfigError(f"{root}: expected a result directory, got a file")
        here: list[tuple[Path, str, str]] = []
        for d in _walk(root, SEARCH_DEPTH):
            for marker, kind in MARKERS.items():
                if (d / marker).is_file():
                    key = (d.resolve(), kind)
                    if key in seen:
                        continue
                    seen.add(key)
                    rel = d.relative_to(root)
                    label = root.name if str(rel) == "." else str(rel)
                    here.append((d, kind, label or str(root)))
        if not here:
            raise DataError(
                f"{root}: no wrenchid results (expected identify.json from identify's "
                "report data, estimate.parquet from replay, iss.json from iss, or "
                f"fleet.parquet from batch, in the directory or up to {SEARCH_DEPTH} levels "
                "below)")
        found.extend(here)
    return found


def _walk(root: Path, depth: int) -> list[Path]:
    out = [root]
    if depth <= 0 or (root / "fleet.parquet").is_file():
        return out
    try:
        children = sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))
    except OSError as err:
        raise DataError(f"{root}: cannot list ({err.strerror or err})") from err
    for c in children:
        out.extend(_walk(c, depth - 1))
    return out


def load_identify(d: Path, label: str) -> IdentifyData:
    """Read an identification report-data directory."""
    manifest = read_json(d / "identify.json")
    modes = manifest.get("modes")
    if not isinstance(modes, list):
        raise DataError(f"{d / 'identify.json'}: expected a list under 'modes' (the layout of "
                        "identify's report data)")
    names: set[str] = set()
    file_tables: dict[str, str] = {}
    for i, m in enumerate(modes):
        if not isinstance(m, dict) or "mode" not in m:
            raise DataError(f"{d / 'identify.json'}: modes[{i}]: expected an object with a "
                            "'mode'")
        for fit in (m.get("fits") or {}).values():
            if isinstance(fit, dict) and fit.get("table"):
                names.add(str(fit["table"]))
        for name in (m.get("tables") or {}).values():
            names.add(str(name))
        if m.get("file_table"):
            file_tables[str(m["mode"])] = str(m["file_table"])
            names.add(str(m["file_table"]))
    tables: dict[str, pd.DataFrame] = {}
    for name in sorted(names):
        p = d / name
        if not p.is_file():
            raise DataError(f"{d / 'identify.json'}: names {name}, which is missing from {d}")
        tables[name] = read_parquet(p)
    ft = {mode: tables[name] for mode, name in file_tables.items()}
    return IdentifyData(d, label, manifest, tables, ft)


def find_truth(d: Path, run: RunRecord | None) -> Path | None:
    """The simulator's ``truth.parquet`` for the log of a replay, if one can be found.

    Looked for in the replay directory and next to the input log named in ``run.json`` (its
    absolute path, then its path relative to the replay directory, so that results and logs
    moved together are still found).
    """
    candidates = [d / "truth.parquet"]
    for log in (run.inputs.log.candidates() if run is not None else []):
        p = Path(log)
        for base in (p, d / p):
            folder = base if base.is_dir() else base.parent
            candidates.append(folder / "truth.parquet")
    for c in candidates:
        if c.is_file():
            return c
    return None


def load_replay(d: Path, label: str) -> ReplayData:
    """Read a replay output directory (through the readers of :mod:`wrenchid.outputs`)."""
    est = EstimateTable.read(d / "estimate.parquet")
    warnings: list[str] = []
    run_path = d / "run.json"
    run = None
    if run_path.is_file():
        run = RunRecord.read(run_path)
    else:
        warnings.append(f"{run_path}: absent, options and inputs unknown")
    ev_path = d / "events.csv"
    if ev_path.is_file():
        events = EventsTable.read(ev_path, run.format_version if run is not None else 1)
    else:
        events = EventsTable.empty()
        warnings.insert(0, f"{ev_path}: absent, no events shown")
    truth_path = find_truth(d, run)
    truth = None
    if truth_path is not None:
        truth = read_parquet(truth_path, ("t", "fe_x", "fe_y", "fe_z", "me_x", "me_y", "me_z"))
    return ReplayData(d, label, est, events, run, truth, truth_path, tuple(warnings))


def load_fleet(d: Path, label: str) -> FleetData:
    """Read ``fleet.parquet`` and ``failures.csv`` of a batch directory.

    Raises:
        DataError: a damaged file, missing columns or a newer version.
    """
    table = FleetTable.read(d / "fleet.parquet")
    fp = d / "failures.csv"
    failures = FailuresTable.read(fp) if fp.is_file() else FailuresTable.from_rows([])
    return FleetData(d, label, table.frame, table.views, failures.frame)


def load_iss(d: Path, label: str) -> IssData:
    """Read an ISS output directory (:meth:`IssResult.read`)."""
    return IssData(d, label, IssResult.read(d))


_LOADERS: Mapping[str, Callable[[Path, str], Any]] = {
    "identify": load_identify,
    "replay": load_replay,
    "iss": load_iss,
    "fleet": load_fleet,
}


def load_inputs(
    roots: Sequence[str | os.PathLike[str]],
    progress: Callable[[str, int, int], None] | None = None,
) -> ReportInputs:
    """Discover and read every result under ``roots``.

    Args:
        roots: the directories given to ``wrenchid report``.
        progress: called as ``progress(description, done, total)`` after each directory.
    """
    paths = tuple(Path(r) for r in roots)
    found = discover(paths)
    out: dict[str, list[Any]] = {"identify": [], "replay": [], "iss": [], "fleet": []}
    for i, (d, kind, label) in enumerate(found):
        out[kind].append(_LOADERS[kind](d, label))
        if progress is not None:
            progress(f"read {label}", i + 1, len(found))
    return ReportInputs(paths, tuple(out["identify"]), tuple(out["replay"]), tuple(out["iss"]),
                        tuple(out["fleet"]))


def finite(x: Any) -> float | None:
    """``float(x)`` when it is a finite number, else None."""
    if x is None or isinstance(x, bool):
        return None
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None
