"""Parquet logs: the wrenchid layout in a parquet file, and the nanodrone-sysid-benchmark layout.

The columns are named as in the wrenchid CSV layout (``t_ns`` or ``t``, ``imu.accel_x``,
``rotor_speed.w0[rpm]``...); see :mod:`wrenchid.logs.tabular`. Integer and timestamp time
columns keep exact nanoseconds; booleans read as 0/1; text columns are listed but not read.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from wrenchid.errors import LogError
from wrenchid.logs.tabular import read_table
from wrenchid.logs.tabular.table import Table
from wrenchid.logs.tabular.units import split_unit
from wrenchid.recording import ReadOptions, Recording

__all__ = ["read", "read_parquet_table"]

_TIME_BASES = {"t", "time", "t_s", "t_ms", "t_us", "t_ns"}


def read(path: Path, options: ReadOptions) -> Recording:
    """Read a parquet log.

    Args:
        path: the ``.parquet`` file.
        options: read options (a ``topics`` override ``NAME=COLUMN[,COLUMN...][unit]`` picks
            columns).

    Returns:
        The Recording (``format`` = ``parquet``; ``metadata['layout']`` names the layout).

    Raises:
        LogError: empty, truncated or corrupt file; no time column; unknown units.
    """
    return read_table(read_parquet_table(Path(path)), options, "parquet")


def read_parquet_table(path: Path) -> Table:
    """Decode a parquet file into a :class:`~wrenchid.logs.tabular.table.Table`.

    Raises:
        LogError: the file is empty, truncated, not parquet, or has a column type that cannot
            hold samples where a time column is expected.
    """
    try:
        size = path.stat().st_size
    except OSError as err:
        raise LogError(f"{path}: cannot read ({err.strerror})") from None
    if size == 0:
        raise LogError(f"{path}: the file is empty")
    try:
        tab = pq.read_table(path)
    except (pa.ArrowInvalid, pa.ArrowIOError, OSError) as err:
        msg = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise LogError(f"{path}: not a readable parquet file ({msg})") from None
    headers = [str(n) for n in tab.column_names]
    numeric: dict[str, np.ndarray[Any, np.dtype[np.float64]]] = {}
    raw_time: dict[str, np.ndarray[Any, Any]] = {}
    text: dict[str, int] = {}
    for name in headers:
        col = tab.column(name)
        typ = col.type
        base = split_unit(name)[0].lower()
        if base in _TIME_BASES:
            raw_time[name] = _time_values(path, name, col)
            continue
        if pa.types.is_boolean(typ) or pa.types.is_integer(typ) or pa.types.is_floating(typ) \
                or pa.types.is_decimal(typ):
            arr = col.cast(pa.float64()).to_numpy(zero_copy_only=False)
            numeric[name] = np.asarray(arr, dtype=np.float64)
        else:
            text[name] = len(col) - col.null_count
    notes = {"parquet_rows": tab.num_rows, "parquet_columns": len(headers)}
    return Table(path=path, headers=headers, numeric=numeric, raw_time=raw_time, text=text,
                 n_rows=tab.num_rows, container="parquet", notes=notes)


def _name_factor(name: str) -> int:
    """Nanoseconds per unit of a time column, from its name (``t`` s, ``t_us``, ``t[ms]``)."""
    base, unit = split_unit(name)
    unit = unit.lower().replace("µ", "u").replace("μ", "u")
    if not unit:
        unit = {"t_ms": "ms", "t_us": "us", "t_ns": "ns"}.get(base.lower(), "s")
    return {"s": 1_000_000_000, "ms": 1_000_000, "us": 1_000, "ns": 1}.get(unit, 1_000_000_000)


def _time_values(path: Path, name: str, col: pa.ChunkedArray) -> np.ndarray[Any, Any]:
    typ = col.type
    if pa.types.is_timestamp(typ) or pa.types.is_duration(typ):
        target = pa.timestamp("ns") if pa.types.is_timestamp(typ) else pa.duration("ns")
        ns = np.asarray(col.cast(target).cast(pa.int64()).to_numpy(zero_copy_only=False),
                        dtype=np.int64)
        factor = _name_factor(name)
        return ns if factor == 1 else ns / factor
    if pa.types.is_integer(typ):
        if col.null_count:
            return np.asarray(col.cast(pa.float64()).to_numpy(zero_copy_only=False))
        return np.asarray(col.to_numpy(zero_copy_only=False), dtype=np.int64)
    if pa.types.is_floating(typ) or pa.types.is_decimal(typ):
        return np.asarray(col.cast(pa.float64()).to_numpy(zero_copy_only=False))
    if pa.types.is_string(typ) or pa.types.is_large_string(typ):
        vals = col.to_pylist()
        return np.array(["" if v is None else v for v in vals], dtype=object)
    raise LogError(f"{path}: column {name!r}: expected a numeric time column, got type {typ}")
