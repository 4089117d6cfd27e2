"""``estimate.parquet`` and ``events.csv``, the two tables of a replay output directory.

``estimate.parquet`` (:class:`EstimateTable`), one row per grid sample:
``t`` (s from the log start), ``t_ns`` (absolute, int64), ``fe_x fe_y fe_z`` (N, body FRD),
``me_x me_y me_z`` (N·m, body FRD, about the body origin), ``cd``, ``cd0``, ``contact`` (bool),
``hp_x hp_y hp_z`` (high-pass force, N, body FRD), and, when the log has a force-torque sensor
stream and the vehicle file places the sensor, ``ft_fx ft_fy ft_fz ft_mx ft_my ft_mz``: the
sensor's wrench on the vehicle on the same grid (N, N·m, body FRD about the body origin; NaN
where the sensor has no samples). The schema metadata ``wrenchid.replay`` holds
``format_version``, the wrenchid version, frames, units, estimator and gains.

``events.csv`` (:class:`EventsTable`), one row per event: :data:`EVENT_COLUMNS`; empty fields
where a value does not apply or was not found. A CSV file has no place for a version beyond
its header: its version is that of the ``run.json`` written with it.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import NDArray

from wrenchid.errors import DataError
from wrenchid.fileio import Transaction, dumps
from wrenchid.outputs.common import Node, check_version

__all__ = [
    "ESTIMATE_COLUMNS",
    "ESTIMATE_FORMAT_VERSION",
    "ESTIMATE_REQUIRED",
    "EVENTS_FORMAT_VERSION",
    "EVENT_COLUMNS",
    "EVENT_REQUIRED",
    "FT_COLUMNS",
    "EstimateMeta",
    "EstimateTable",
    "EventsTable",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

ESTIMATE_COLUMNS: tuple[str, ...] = (
    "t", "t_ns", "fe_x", "fe_y", "fe_z", "me_x", "me_y", "me_z", "cd", "cd0", "contact",
    "hp_x", "hp_y", "hp_z",
)
"""Columns of ``estimate.parquet``, in order (the F/T columns follow when present)."""

FT_COLUMNS: tuple[str, ...] = ("ft_fx", "ft_fy", "ft_fz", "ft_mx", "ft_my", "ft_mz")
"""The optional F/T sensor columns of ``estimate.parquet``."""

ESTIMATE_REQUIRED: tuple[str, ...] = ("t", "fe_x", "fe_y", "fe_z", "me_x", "me_y", "me_z")
"""Columns an ``estimate.parquet`` must have to be read; the others are optional."""

ESTIMATE_FORMAT_VERSION = 1
"""The version of ``estimate.parquet`` this wrenchid writes and the newest it reads."""

ESTIMATE_META = "wrenchid.replay"
"""The schema-metadata key of ``estimate.parquet``."""

EVENT_COLUMNS: tuple[str, ...] = (
    "id", "kind", "t_start", "t_end", "peak_force", "point_x", "point_y", "point_z",
    "plane_x", "plane_y", "plane_z", "normal_x", "normal_y", "normal_z",
)
"""Columns of ``events.csv``, in order."""

EVENT_REQUIRED: tuple[str, ...] = EVENT_COLUMNS[:5]
"""Columns an ``events.csv`` must have; the located ones (point, plane, normal) are optional."""

EVENTS_FORMAT_VERSION = 1
"""The version of ``events.csv`` this wrenchid writes and the newest it reads."""

_XYZ = ("x", "y", "z")


# ---- estimate.parquet -----------------------------------------------------------------------


@dataclass(frozen=True)
class EstimateMeta:
    """The schema metadata of ``estimate.parquet``.

    Attributes:
        wrenchid: the version of wrenchid that wrote the file ("" when not recorded).
        estimator: the estimator method, or None.
        gains: ``{"k_force": [...], "k_torque": [...]}`` (1/s), or empty.
        torque_model: the torque model, or None.
        frames: the frames of the columns, in words.
        units: unit by column family.
        format_version: the version of the file's layout.
    """

    wrenchid: str = ""
    estimator: str | None = None
    gains: Mapping[str, list[float]] = field(default_factory=dict)
    torque_model: str | None = None
    frames: str = ""
    units: Mapping[str, str] = field(default_factory=dict)
    format_version: int = ESTIMATE_FORMAT_VERSION

    def to_dict(self) -> dict[str, Any]:
        """The JSON object stored under :data:`ESTIMATE_META`."""
        return {"format_version": ESTIMATE_FORMAT_VERSION, "version": self.wrenchid,
                "frames": self.frames, "units": dict(self.units), "estimator": self.estimator,
                "gains": {k: list(v) for k, v in self.gains.items()},
                "torque_model": self.torque_model}

    @classmethod
    def from_node(cls, n: Node) -> EstimateMeta:
        """Read the metadata object."""
        version = check_version(n.mapping().get("format_version"), ESTIMATE_FORMAT_VERSION,
                                n.where, f"{n.key}.format_version")
        gains = {}
        if not n["gains"].is_null:
            gains = {k: [float(x) for x in g.numbers()] for k, g in n["gains"].items()}
        units = {} if n["units"].is_null else {k: u.text() for k, u in n["units"].items()}
        return cls(n["version"].opt_text() or "", n["estimator"].opt_text(), gains,
                   n["torque_model"].opt_text(), n["frames"].opt_text() or "", units, version)


@dataclass(frozen=True, eq=False)
class EstimateTable:
    """The content of ``estimate.parquet`` (see the module docstring).

    Attributes:
        t: (n,) time (s from the log start), non-decreasing.
        force: (n, 3) f̂_e (N, body FRD).
        torque: (n, 3) m̂_e (N·m, body FRD, about the body origin).
        t_ns: (n,) absolute stamps (ns), or None.
        cd, cd0, contact: (n,) detector signals, or None.
        hp: (n, 3) high-pass force (N, body FRD), or None.
        ft: (n, 6) the F/T sensor's wrench on the vehicle (N, N·m, body FRD about the
            origin; NaN where it has no samples), or None.
        meta: the schema metadata, or None (a table written by other means).
    """

    t: FloatArray
    force: FloatArray
    torque: FloatArray
    t_ns: IntArray | None = None
    cd: BoolArray | None = None
    cd0: BoolArray | None = None
    contact: BoolArray | None = None
    hp: FloatArray | None = None
    ft: FloatArray | None = None
    meta: EstimateMeta | None = None

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def flags(self) -> dict[str, BoolArray]:
        """The detector signals present, by column name (``cd``, ``cd0``, ``contact``)."""
        out = {}
        for name in ("cd", "cd0", "contact"):
            v = getattr(self, name)
            if v is not None:
                out[name] = v
        return out

    def to_arrow(self) -> pa.Table:
        """The Arrow table written as ``estimate.parquet``."""
        def f64(x: FloatArray) -> pa.Array:
            return pa.array(np.ascontiguousarray(x, dtype=float), pa.float64())

        cols: dict[str, Any] = {"t": f64(self.t)}
        if self.t_ns is not None:
            cols["t_ns"] = pa.array(self.t_ns, pa.int64())
        for j, ax in enumerate(_XYZ):
            cols[f"fe_{ax}"] = f64(self.force[:, j])
        for j, ax in enumerate(_XYZ):
            cols[f"me_{ax}"] = f64(self.torque[:, j])
        for name, flag in self.flags.items():
            cols[name] = pa.array(flag, pa.bool_())
        if self.hp is not None:
            for j, ax in enumerate(_XYZ):
                cols[f"hp_{ax}"] = f64(self.hp[:, j])
        if self.ft is not None:
            for j, c in enumerate(FT_COLUMNS):
                cols[c] = f64(self.ft[:, j])
        meta = {ESTIMATE_META: dumps((self.meta or EstimateMeta()).to_dict(), indent=None)}
        return pa.table(cols, metadata=meta)

    def write(self, tx: Transaction, path: str | Path) -> Path:
        """Write ``estimate.parquet`` at ``path`` in the transaction ``tx``."""
        # dictionary encoding only costs time on float columns
        pq.write_table(self.to_arrow(), tx.reserve(path), use_dictionary=False)
        return Path(path)

    @classmethod
    def read(cls, path: str | Path) -> EstimateTable:
        """Read ``estimate.parquet``.

        Raises:
            DataError: a damaged file, a missing or non-numeric column, no samples, times
                that are not finite or go backwards, or metadata of a newer version.
        """
        p = Path(path)
        table = _read_parquet(p)
        names = list(table.column_names)
        missing = [c for c in ESTIMATE_REQUIRED if c not in names]
        if missing:
            raise DataError(f"{p}: missing column(s) {', '.join(missing)}; has "
                            f"{', '.join(names[:12])}")
        meta = _estimate_meta(p, table.schema.metadata or {})

        def num(name: str) -> FloatArray:
            col = table.column(name)
            if not (pa.types.is_floating(col.type) or pa.types.is_integer(col.type)):
                raise DataError(f"{p}: column {name}: expected numbers, got {col.type}")
            return np.asarray(col.to_numpy(), dtype=float)

        def flag(name: str) -> BoolArray | None:
            if name not in names:
                return None
            col = table.column(name)
            if not (pa.types.is_boolean(col.type) or pa.types.is_integer(col.type)):
                raise DataError(f"{p}: column {name}: expected true/false, got {col.type}")
            return np.asarray(col.to_numpy(), dtype=bool)

        t = num("t")
        if t.size == 0:
            raise DataError(f"{p}: the estimate has no samples")
        if not np.all(np.isfinite(t)):
            raise DataError(f"{p}: column t: non-finite times")
        back = np.flatnonzero(np.diff(t) < 0)
        if back.size:
            k = int(back[0]) + 1
            raise DataError(f"{p}: row {k}: time t goes backwards ({t[k - 1]:.6g} s → "
                            f"{t[k]:.6g} s)")
        force = np.column_stack([num(f"fe_{a}") for a in _XYZ])
        torque = np.column_stack([num(f"me_{a}") for a in _XYZ])
        t_ns = None
        if "t_ns" in names:
            col = table.column("t_ns")
            if not pa.types.is_integer(col.type):
                raise DataError(f"{p}: column t_ns: expected integers, got {col.type}")
            t_ns = np.asarray(col.to_numpy(), dtype=np.int64)
        hp = None
        if all(f"hp_{a}" in names for a in _XYZ):
            hp = np.column_stack([num(f"hp_{a}") for a in _XYZ])
        ft = None
        present = [c for c in FT_COLUMNS if c in names]
        if present:
            if len(present) < len(FT_COLUMNS):
                lacking = [c for c in FT_COLUMNS if c not in names]
                raise DataError(f"{p}: missing column(s) {', '.join(lacking)} beside "
                                f"{', '.join(present)} (the F/T columns come together)")
            ft = np.column_stack([num(c) for c in FT_COLUMNS])
        return cls(t, force, torque, t_ns, flag("cd"), flag("cd0"), flag("contact"), hp, ft,
                   meta)


def _read_parquet(p: Path) -> pa.Table:
    try:
        return pq.read_table(p)
    except OSError as err:
        if not p.exists():
            raise DataError(f"{p}: cannot read ({err})") from err
        raise DataError(f"{p}: not a readable parquet file ({err})") from err
    except Exception as err:  # pyarrow's ArrowInvalid and friends for damaged files
        raise DataError(f"{p}: not a readable parquet file ({err})") from err


def _estimate_meta(p: Path, metadata: Mapping[bytes, bytes]) -> EstimateMeta | None:
    raw = metadata.get(ESTIMATE_META.encode())
    if raw is None:
        return None
    where = f"{p}: metadata"
    try:
        doc = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise DataError(f"{where} {ESTIMATE_META}: expected a JSON object ({err})") from None
    return EstimateMeta.from_node(Node(doc, where, ESTIMATE_META))


# ---- events.csv -----------------------------------------------------------------------------


def _num(x: float) -> str:
    return "" if not math.isfinite(x) else repr(float(x))


@dataclass(frozen=True, eq=False)
class EventsTable:
    """The content of ``events.csv``, one entry per event in time order.

    Attributes:
        id: (n,) event ids 1, 2, ...
        kind: the kind of each event (``collision``, ``contact``, ``wind``, ``takeoff``,
            ``landing``).
        t_start, t_end: (n,) onset and end (s from the log start).
        peak_force: (n,) largest ‖f̂_e‖ (N).
        point: (n, 3) contact point on the hull (m, body FRD; NaN: none), or None when the
            file has no such columns.
        plane: (n, 3) a point of the contact plane (m, world NED), or None.
        normal: (n, 3) plane normal (world NED, out of the surface), or None.
    """

    id: IntArray
    kind: tuple[str, ...]
    t_start: FloatArray
    t_end: FloatArray
    peak_force: FloatArray
    point: FloatArray | None = None
    plane: FloatArray | None = None
    normal: FloatArray | None = None

    def __len__(self) -> int:
        return int(self.id.shape[0])

    @classmethod
    def empty(cls) -> EventsTable:
        """A table without events."""
        z = np.zeros(0)
        return cls(np.zeros(0, dtype=np.int64), (), z, z, z)

    @classmethod
    def from_rows(cls, rows: Sequence[Mapping[str, Any]]) -> EventsTable:
        """A table from one mapping per event with the keys of :data:`EVENT_COLUMNS` (a
        located value that is missing is NaN)."""
        def col(key: str) -> FloatArray:
            return np.array([float(r.get(key, math.nan)) for r in rows], dtype=float)

        def block(name: str) -> FloatArray:
            if not rows:
                return np.zeros((0, 3))
            return np.column_stack([col(f"{name}_{a}") for a in _XYZ])

        return cls(np.array([int(r["id"]) for r in rows], dtype=np.int64),
                   tuple(str(r["kind"]) for r in rows), col("t_start"), col("t_end"),
                   col("peak_force"), block("point"), block("plane"), block("normal"))

    def text(self) -> str:
        """The CSV text (every column of :data:`EVENT_COLUMNS`; shortest exact numbers)."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(EVENT_COLUMNS)
        nan3 = np.full((len(self), 3), np.nan)
        located = [nan3 if a is None else a for a in (self.point, self.plane, self.normal)]
        for i in range(len(self)):
            w.writerow([int(self.id[i]), self.kind[i], _num(self.t_start[i]),
                        _num(self.t_end[i]), _num(self.peak_force[i]),
                        *(_num(float(a[i, j])) for a in located for j in range(3))])
        return buf.getvalue()

    def write(self, tx: Transaction, path: str | Path) -> Path:
        """Write ``events.csv`` at ``path`` in the transaction ``tx``."""
        return tx.write_text(path, self.text())

    def to_frame(self) -> pd.DataFrame:
        """The table as a DataFrame (columns of :data:`EVENT_COLUMNS` that are present)."""
        cols: dict[str, Any] = {"id": self.id, "kind": list(self.kind),
                                "t_start": self.t_start, "t_end": self.t_end,
                                "peak_force": self.peak_force}
        for name, arr in (("point", self.point), ("plane", self.plane),
                          ("normal", self.normal)):
            if arr is not None:
                for j, a in enumerate(_XYZ):
                    cols[f"{name}_{a}"] = arr[:, j]
        return pd.DataFrame(cols)

    @classmethod
    def read(cls, path: str | Path, format_version: int = EVENTS_FORMAT_VERSION
             ) -> EventsTable:
        """Read ``events.csv``.

        Args:
            path: the file.
            format_version: the version of the ``run.json`` written with it.

        Raises:
            DataError: unreadable text, a missing column, a value that is not a number (the
                message names the line and the column), or a newer version.
        """
        p = Path(path)
        check_version(format_version, EVENTS_FORMAT_VERSION, str(p))
        try:
            frame = pd.read_csv(p, dtype={"kind": str})
        except pd.errors.EmptyDataError:
            return cls.empty()
        except (OSError, UnicodeDecodeError, pd.errors.ParserError, ValueError) as err:
            raise DataError(f"{p}: not a readable CSV file ({err})") from err
        missing = [c for c in EVENT_REQUIRED if c not in frame.columns]
        if missing:
            raise DataError(f"{p}: missing column(s) {', '.join(missing)}")
        ids = _numbers(frame, "id", p)
        if not np.all(np.isfinite(ids)) or not np.all(ids == np.round(ids)):
            bad = int(np.flatnonzero(~np.isfinite(ids) | (ids != np.round(ids)))[0])
            raise DataError(f"{p}: line {bad + 2}: column id: expected an integer, got "
                            f"{frame['id'].iloc[bad]!r}")
        kinds = tuple("" if isinstance(k, float) else str(k) for k in frame["kind"])

        def located(name: str) -> FloatArray | None:
            cols = [f"{name}_{a}" for a in _XYZ]
            if not all(c in frame.columns for c in cols):
                return None
            return np.column_stack([_numbers(frame, c, p) for c in cols])

        return cls(ids.astype(np.int64), kinds, _numbers(frame, "t_start", p),
                   _numbers(frame, "t_end", p), _numbers(frame, "peak_force", p),
                   located("point"), located("plane"), located("normal"))


def _numbers(frame: pd.DataFrame, name: str, p: Path) -> FloatArray:
    """A column as floats (empty fields NaN); DataError naming the line of a non-number."""
    col = frame[name]
    if pd.api.types.is_numeric_dtype(col) and not pd.api.types.is_bool_dtype(col):
        return np.asarray(col.to_numpy(), dtype=float)
    conv = pd.to_numeric(col, errors="coerce")
    bad = np.flatnonzero(conv.isna().to_numpy() & col.notna().to_numpy())
    if bad.size:
        i = int(bad[0])
        raise DataError(f"{p}: line {i + 2}: column {name}: expected a number, got "
                        f"{col.iloc[i]!r}")
    return np.asarray(conv.to_numpy(), dtype=float)

