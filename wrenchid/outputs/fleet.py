"""``fleet.parquet`` and ``failures.csv``, the fleet tables of a batch directory.

``fleet.parquet`` (:class:`FleetTable`): one row per replayed log, the columns of
:data:`FLEET_COLUMNS`. Its schema metadata ``wrenchid.fleet`` holds ``format_version``, the
wrenchid version, the units and frames, and ``views``: the per-vehicle summary, the trends, the
collision rates and the outliers that ``wrenchid batch`` computed from the rows
(:class:`FleetViews`), so that readers show them without computing them again. Each view is
``{"columns": [...], "rows": [[...], ...]}``; times are integer nanoseconds (UTC), a missing
number is null, infinities are the texts ``"inf"`` and ``"-inf"``. Files written before the
views were recorded (version 1 without ``views``) read with ``views`` None.

``failures.csv`` (:class:`FailuresTable`): one row per log that failed, the columns of
:data:`FAILURE_COLUMNS`; its version is that of the ``fleet.parquet`` written with it.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from wrenchid import __version__
from wrenchid.errors import DataError
from wrenchid.fileio import Transaction, dumps
from wrenchid.outputs.common import Node, check_version

__all__ = [
    "FAILURE_COLUMNS",
    "FLEET_COLUMNS",
    "FLEET_FORMAT_VERSION",
    "FLEET_REQUIRED",
    "OUTLIER_METRICS",
    "VIEW_COLUMNS",
    "Column",
    "FailuresTable",
    "FleetTable",
    "FleetViews",
]

FLEET_FORMAT_VERSION = 1
"""The version of ``fleet.parquet`` this wrenchid writes and the newest it reads."""

FLEET_META = "wrenchid.fleet"
"""The schema-metadata key of ``fleet.parquet``."""


@dataclass(frozen=True)
class Column:
    """One column of ``fleet.parquet``.

    Attributes:
        name: column name.
        kind: ``str``, ``int``, ``float`` or ``time`` (timestamp, ns, UTC).
        unit: unit of the values ("" when none).
        doc: what the column holds.
    """

    name: str
    kind: str
    unit: str
    doc: str


FLEET_COLUMNS: tuple[Column, ...] = (
    Column("name", "str", "", "output folder of the log under the batch directory"),
    Column("log", "str", "", "absolute path of the log"),
    Column("format", "str", "", "reader format (mcap, bag1, bag2, ulog, csv, parquet)"),
    Column("size_bytes", "int", "B", "size of the log (a folder log: all its files)"),
    Column("sha256", "str", "", "SHA-256 of the log (a folder log: of its files and names)"),
    Column("vehicle", "str", "", "vehicle name from the vehicle file: the airframe"),
    Column("vehicle_file", "str", "", "vehicle file the log was replayed with"),
    Column("start_time", "time", "UTC", "the log's own start time (first stamp)"),
    Column("start_ns", "int", "ns", "the same, as integer nanoseconds of the log's clock"),
    Column("duration_s", "float", "s", "length of the replayed grid"),
    Column("flight_s", "float", "s", "time in the air (not landed)"),
    Column("rate_hz", "float", "Hz", "grid rate"),
    Column("collisions", "int", "", "collision events"),
    Column("contacts", "int", "", "contact events (sustained pushes, loads)"),
    Column("wind_events", "int", "", "slow external forces classified as wind"),
    Column("takeoffs", "int", "", "takeoffs"),
    Column("landings", "int", "", "landings"),
    Column("located", "int", "", "collision/contact events with a contact point on the hull"),
    Column("peak_force_n", "float", "N",
           "largest peak ‖f̂_e‖ of the collision and contact events (NaN: none)"),
    Column("bias_fx", "float", "N", "free-flight mean of f̂_e, x (body FRD)"),
    Column("bias_fy", "float", "N", "free-flight mean of f̂_e, y"),
    Column("bias_fz", "float", "N", "free-flight mean of f̂_e, z"),
    Column("bias_mx", "float", "N·m", "free-flight mean of m̂_e, x"),
    Column("bias_my", "float", "N·m", "free-flight mean of m̂_e, y"),
    Column("bias_mz", "float", "N·m", "free-flight mean of m̂_e, z"),
    Column("bias_force_n", "float", "N", "norm of the free-flight mean force"),
    Column("bias_torque_nm", "float", "N·m", "norm of the free-flight mean torque"),
    Column("bias_s", "float", "s", "free-flight time the bias was computed over"),
    Column("kt_hover", "float", "N/(rad/s)²",
           "effective in-flight thrust coefficient from hover (NaN: not available)"),
    Column("kt_hover_se", "float", "N/(rad/s)²", "its standard error"),
    Column("kt_ratio", "float", "", "in-flight / nominal thrust coefficient"),
    Column("kt_ratio_se", "float", "", "its standard error"),
    Column("kt_s", "float", "s", "hover time used for the thrust coefficient"),
    Column("warnings", "int", "", "warnings of the replay (listed in its run.json)"),
)
"""The columns of ``fleet.parquet``, in order."""

FLEET_REQUIRED: tuple[str, ...] = (
    "name", "vehicle", "start_ns", "duration_s", "flight_s", "collisions", "contacts",
    "peak_force_n", "bias_force_n", "bias_torque_nm", "kt_ratio")
"""Columns a ``fleet.parquet`` must have to be read; missing others are filled (NaN, 0, "")."""

_NUMERIC = ("start_ns", "duration_s", "flight_s", "collisions", "contacts", "kt_ratio")

FAILURE_COLUMNS: tuple[str, ...] = ("log", "name", "vehicle_file", "error", "message")
"""Columns of ``failures.csv``."""

OUTLIER_METRICS: dict[str, str] = {
    "kt_ratio": "k_T ratio",
    "bias_force_n": "bias ‖f̂_e‖ (N)",
    "bias_torque_nm": "bias ‖m̂_e‖ (N·m)",
    "peak_force_n": "peak force (N)",
}
"""Columns screened for outliers within each vehicle, with their display names (the
``metric`` of the trends and outliers views)."""

VIEW_COLUMNS: Mapping[str, tuple[str, ...]] = {
    "vehicles": ("vehicle", "logs", "hours", "flight_hours", "collisions", "contacts",
                 "collisions_per_h", "peak_force_n", "bias_force_n", "kt_ratio",
                 "kt_ratio_last", "first", "last"),
    "trends": ("vehicle", "metric", "logs", "span_days", "slope_per_day", "slope_se",
               "change", "t"),
    "rates": ("vehicle", "collisions", "flight_hours", "rate_per_h", "rest_rate_per_h",
              "ratio", "p"),
    "outliers": ("vehicle", "name", "start_time", "metric", "value", "median", "z"),
}
"""The columns of each fleet view (see :mod:`wrenchid.batch.fleet` for what they mean)."""

_TEXT = frozenset({"vehicle", "metric", "name"})
_INT = frozenset({"logs", "collisions", "contacts"})
_TIME = frozenset({"first", "last", "start_time"})


def _cell_out(name: str, v: Any) -> Any:
    if name in _TEXT:
        return str(v)
    if name in _INT:
        return int(v)
    if name in _TIME:
        return None if pd.isna(v) else int(pd.Timestamp(v).value)
    x = float(v)
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return x if math.isfinite(x) else None


def _cell_in(name: str, node: Node) -> Any:
    if name in _TEXT:
        return node.text()
    if name in _INT:
        return node.integer()
    if name in _TIME:
        return pd.NaT if node.is_null else pd.Timestamp(node.integer(), unit="ns", tz="UTC")
    if node.value in ("inf", "-inf"):
        return math.inf if node.value == "inf" else -math.inf
    return node.number()


@dataclass(frozen=True, eq=False)
class FleetViews:
    """What ``wrenchid batch`` reads from the fleet table, per vehicle.

    Attributes:
        vehicles: one row per vehicle (:data:`VIEW_COLUMNS` ``vehicles``).
        trends: least-squares slopes against the log start time.
        rates: collisions per flight hour against the rest of the fleet.
        outliers: logs far from their own vehicle's other logs.
    """

    vehicles: pd.DataFrame
    trends: pd.DataFrame
    rates: pd.DataFrame
    outliers: pd.DataFrame

    def to_dict(self) -> dict[str, Any]:
        """The JSON object stored under ``views``."""
        out: dict[str, Any] = {}
        for key, cols in VIEW_COLUMNS.items():
            frame: pd.DataFrame = getattr(self, key)
            rows = [[_cell_out(c, r[c]) for c in cols] for _, r in frame.iterrows()]
            out[key] = {"columns": list(cols), "rows": rows}
        return out

    @classmethod
    def from_node(cls, n: Node) -> FleetViews:
        """Read the ``views`` object."""
        frames = {}
        for key, cols in VIEW_COLUMNS.items():
            v = n[key]
            if v["columns"].texts() != cols:
                v["columns"].fail(f"the columns {', '.join(cols)}")
            rows = []
            for r in v["rows"].elements():
                cells = r.elements()
                if len(cells) != len(cols):
                    r.fail(f"a list of {len(cols)} values")
                rows.append([_cell_in(c, cell) for c, cell in zip(cols, cells, strict=True)])
            frames[key] = pd.DataFrame(rows, columns=list(cols))
        return cls(frames["vehicles"], frames["trends"], frames["rates"], frames["outliers"])


def _arrays(frame: pd.DataFrame) -> dict[str, pa.Array]:
    arrays: dict[str, pa.Array] = {}
    for col in FLEET_COLUMNS:
        if col.kind == "time":
            continue
        vals = frame[col.name].tolist() if col.name in frame.columns else [None] * len(frame)
        if col.kind == "str":
            arrays[col.name] = pa.array(["" if v is None else str(v) for v in vals], pa.string())
        elif col.kind == "int":
            arrays[col.name] = pa.array([0 if v is None else int(v) for v in vals], pa.int64())
        else:
            arrays[col.name] = pa.array(
                [math.nan if v is None else float(v) for v in vals], pa.float64())
    arrays["start_time"] = pa.array(arrays["start_ns"].to_pylist(), pa.timestamp("ns", tz="UTC"))
    return arrays


@dataclass(frozen=True, eq=False)
class FleetTable:
    """The content of ``fleet.parquet`` (see the module docstring).

    Attributes:
        frame: one row per log, the columns of :data:`FLEET_COLUMNS` (``start_time`` a UTC
            timestamp).
        views: the per-vehicle views, or None (a file written without them).
        wrenchid: the version of wrenchid that wrote the file ("" when not recorded).
        format_version: the version of the file's layout.
    """

    frame: pd.DataFrame
    views: FleetViews | None = None
    wrenchid: str = __version__
    format_version: int = FLEET_FORMAT_VERSION

    def __len__(self) -> int:
        return len(self.frame)

    @classmethod
    def from_rows(cls, rows: Sequence[Mapping[str, Any]],
                  views: FleetViews | None = None) -> FleetTable:
        """The table of ``rows`` (mappings by column name): a missing or None number is NaN,
        a missing count 0, a missing text ""; ``start_time`` is built from ``start_ns``."""
        records = {c.name: [r.get(c.name) for r in rows] for c in FLEET_COLUMNS
                   if c.kind != "time"}
        frame = pa.table(_arrays(pd.DataFrame(records, dtype=object))).to_pandas()
        return cls(frame[[c.name for c in FLEET_COLUMNS]], views)

    def to_arrow(self) -> pa.Table:
        """The Arrow table written as ``fleet.parquet``."""
        arrays = _arrays(self.frame.astype(object).where(self.frame.notna(), None))
        meta: dict[str, Any] = {
            "format_version": FLEET_FORMAT_VERSION,
            "version": self.wrenchid,
            "units": {c.name: c.unit for c in FLEET_COLUMNS if c.unit},
            "frames": "bias in body FRD about the body origin",
        }
        if self.views is not None:
            meta["views"] = self.views.to_dict()
        return pa.table({c.name: arrays[c.name] for c in FLEET_COLUMNS},
                        metadata={FLEET_META: dumps(meta, indent=None)})

    def write(self, tx: Transaction, path: str | Path) -> Path:
        """Write ``fleet.parquet`` at ``path`` in the transaction ``tx``."""
        pq.write_table(self.to_arrow(), tx.reserve(path))
        return Path(path)

    @classmethod
    def read(cls, path: str | Path) -> FleetTable:
        """Read ``fleet.parquet``.

        Raises:
            DataError: a damaged file, a missing or non-numeric column, a newer version or
                malformed views.
        """
        p = Path(path)
        try:
            table = pq.read_table(p)
        except Exception as err:  # OSError, pyarrow's ArrowInvalid for damaged files
            raise DataError(f"{p}: not a readable parquet file ({err})") from err
        frame = table.to_pandas()
        missing = [c for c in FLEET_REQUIRED if c not in frame.columns]
        if missing:
            raise DataError(f"{p}: missing column(s) {', '.join(missing)}; has "
                            f"{', '.join(map(str, frame.columns[:12]))}")
        for c in _NUMERIC:
            if not np.issubdtype(frame[c].to_numpy().dtype, np.number):
                raise DataError(f"{p}: column {c}: expected numbers, got {frame[c].dtype}")
        for col in FLEET_COLUMNS:
            if col.name in frame.columns or col.kind == "time":
                continue
            frame[col.name] = {"str": "", "int": 0}.get(col.kind, math.nan)
        if "start_time" not in frame.columns:
            frame["start_time"] = pd.to_datetime(frame["start_ns"].to_numpy(np.int64),
                                                 unit="ns", utc=True)
        for c in ("vehicle", "name"):
            frame[c] = frame[c].astype(str)
        meta, views, version = _fleet_meta(p, (table.schema.metadata or {}).get(
            FLEET_META.encode()))
        return cls(frame[[c.name for c in FLEET_COLUMNS]], views, meta, version)


def _fleet_meta(p: Path, raw: bytes | None) -> tuple[str, FleetViews | None, int]:
    if raw is None:
        return "", None, 1
    where = f"{p}: metadata"
    try:
        doc = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise DataError(f"{where} {FLEET_META}: expected a JSON object ({err})") from None
    n = Node(doc, where, FLEET_META)
    version = check_version(n.mapping().get("format_version"), FLEET_FORMAT_VERSION, where,
                            f"{FLEET_META}.format_version")
    views = None if n["views"].is_null else FleetViews.from_node(n["views"])
    return n["version"].opt_text() or "", views, version


@dataclass(frozen=True, eq=False)
class FailuresTable:
    """The content of ``failures.csv``: one row per log that failed (:data:`FAILURE_COLUMNS`;
    ``error`` is the exception's class, ``message`` the one-line explanation)."""

    frame: pd.DataFrame

    def __len__(self) -> int:
        return len(self.frame)

    @classmethod
    def from_rows(cls, rows: Sequence[Mapping[str, Any]]) -> FailuresTable:
        """The table of ``rows`` (mappings by column name; a missing value is "")."""
        return cls(pd.DataFrame([[str(r.get(c, "")) for c in FAILURE_COLUMNS] for r in rows],
                                columns=list(FAILURE_COLUMNS)))

    def text(self) -> str:
        """The CSV text."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(FAILURE_COLUMNS)
        for _, r in self.frame.iterrows():
            w.writerow([r[c] for c in FAILURE_COLUMNS])
        return buf.getvalue()

    def write(self, tx: Transaction, path: str | Path) -> Path:
        """Write ``failures.csv`` at ``path`` in the transaction ``tx``."""
        return tx.write_text(path, self.text())

    @classmethod
    def read(cls, path: str | Path) -> FailuresTable:
        """Read ``failures.csv``; an absent ``name`` or ``vehicle_file`` column is empty.

        Raises:
            DataError: unreadable text or a missing ``log``, ``error`` or ``message`` column.
        """
        p = Path(path)
        try:
            frame = pd.read_csv(p, dtype=str, keep_default_na=False)
        except pd.errors.EmptyDataError:
            frame = pd.DataFrame(columns=list(FAILURE_COLUMNS))
        except (OSError, UnicodeDecodeError, pd.errors.ParserError, ValueError) as err:
            raise DataError(f"{p}: not a readable CSV file ({err})") from err
        missing = [c for c in ("log", "error", "message") if c not in frame.columns]
        if missing:
            raise DataError(f"{p}: missing column(s) {', '.join(missing)}")
        for c in FAILURE_COLUMNS:
            if c not in frame.columns:
                frame[c] = ""
        return cls(frame[list(FAILURE_COLUMNS)].reset_index(drop=True))
