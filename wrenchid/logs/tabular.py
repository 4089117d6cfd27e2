"""The shared core of the tabular readers (CSV and Parquet): units, column names and layouts.

A tabular log is a set of named numeric columns of equal length. The container readers
(:mod:`wrenchid.logs.csv`, :mod:`wrenchid.logs.parquet`) decode the file into a :class:`Table`;
this module recognises the layout and turns the columns into canonical streams:

* the **wrenchid layout**: a time column (``t`` in s, ``t_ns``, ``t_us``, ``t_ms`` or
  ``t[unit]``) and columns ``<stream>.<column>[unit]`` (``imu.accel_x``,
  ``rotor_speed.w0[rpm]``, ``thrust[gf]``); NED/FRD unless ``--frame ros``;
* **thrust-stand exports** (RCbenchmark / Tyto, and the plain 5-column sweep files): columns
  ``Name (unit)`` such as ``Thrust (gf)``, ``Torque (N·m)``, ``ESC signal (µs)``;
* the **nanodrone-sysid-benchmark** layout (Crazyflie 2.1 Brushless, 100 Hz, ENU/FLU).

Units are converted here; the shared conversions of rotor speeds (RPM, electrical RPM) stay in
:func:`wrenchid.recording.finalize_series`.
"""

from __future__ import annotations

import contextlib
import math
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from wrenchid.errors import LogError
from wrenchid.frames import (
    body_flu_to_frd,
    quat_conjugate,
    quat_rotate,
    world_enu_to_ned,
    world_quat_ros_to_ned,
)
from wrenchid.recording import (
    CANONICAL_STREAMS,
    Issue,
    ReadOptions,
    Recording,
    Series,
    Source,
    TopicInfo,
    count_gaps,
    finalize_series,
    median_rate,
    stream_columns,
)

__all__ = [
    "NOMINAL_RATE_HZ",
    "ROTOR_SPEED_OUTLIER_FACTOR",
    "Table",
    "check_rotor_speed",
    "convert_unit",
    "normalise_unit",
    "read_table",
    "split_unit",
    "time_to_ns",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

NOMINAL_RATE_HZ = 10.0
"""Rate (Hz) at which rows are stamped when a thrust-stand file has no time column."""

ROTOR_SPEED_OUTLIER_FACTOR = 10.0
"""A rotor-speed sample above this multiple of the rotor's median (non-zero) speed is reported
as implausible (kept: identification uses a robust loss)."""

G0 = 9.80665
"""Standard gravity (m/s²), the definition of gram-force and kilogram-force."""
LBF = 4.4482216152605
"""Pound-force (N)."""
OZF = LBF / 16.0
"""Ounce-force (N)."""
INCH = 0.0254
"""Inch (m)."""

# -------------------------------------------------------------------------------------------
# Units

Quantity = Literal[
    "time", "acceleration", "angular_rate", "rotor_speed", "length", "speed", "force", "torque",
    "current", "voltage", "pulse", "command", "unitless",
]

_UNITS: dict[str, dict[str, tuple[float, str]]] = {
    "time": {"s": (1e9, "ns"), "ms": (1e6, "ns"), "us": (1e3, "ns"), "ns": (1.0, "ns")},
    "acceleration": {
        "m/s^2": (1.0, "m/s^2"), "m/s2": (1.0, "m/s^2"), "m/s²": (1.0, "m/s^2"),
        "m*s^-2": (1.0, "m/s^2"), "g": (G0, "m/s^2"), "mg": (G0 * 1e-3, "m/s^2"),
    },
    "angular_rate": {
        "rad/s": (1.0, "rad/s"), "deg/s": (math.pi / 180.0, "rad/s"),
        "dps": (math.pi / 180.0, "rad/s"), "°/s": (math.pi / 180.0, "rad/s"),
    },
    # rotor speeds are converted by finalize_series; the factor here is not applied
    "rotor_speed": {"rad/s": (1.0, "rad/s"), "rpm": (1.0, "rpm"), "erpm": (1.0, "erpm")},
    "length": {"m": (1.0, "m"), "cm": (1e-2, "m"), "mm": (1e-3, "m")},
    "speed": {"m/s": (1.0, "m/s"), "cm/s": (1e-2, "m/s"), "mm/s": (1e-3, "m/s"),
              "km/h": (1.0 / 3.6, "m/s")},
    "force": {
        "n": (1.0, "N"), "mn": (1e-3, "N"), "gf": (G0 * 1e-3, "N"), "g": (G0 * 1e-3, "N"),
        "kgf": (G0, "N"), "kg": (G0, "N"), "lbf": (LBF, "N"), "lb": (LBF, "N"),
        "ozf": (OZF, "N"), "oz": (OZF, "N"),
    },
    "torque": {
        "n*m": (1.0, "N·m"), "nm": (1.0, "N·m"), "n*mm": (1e-3, "N·m"), "nmm": (1e-3, "N·m"),
        "mn*m": (1e-3, "N·m"), "kgf*cm": (G0 * 1e-2, "N·m"), "gf*cm": (G0 * 1e-5, "N·m"),
        "ozf*in": (OZF * INCH, "N·m"), "oz*in": (OZF * INCH, "N·m"),
        "lbf*in": (LBF * INCH, "N·m"), "lbf*ft": (LBF * 0.3048, "N·m"),
    },
    "current": {"a": (1.0, "A"), "ma": (1e-3, "A")},
    "voltage": {"v": (1.0, "V"), "mv": (1e-3, "V")},
    "pulse": {"us": (1.0, "µs"), "ms": (1e3, "µs"), "s": (1e6, "µs")},
    "command": {"1": (1.0, "1"), "%": (1e-2, "1"), "rad/s": (1.0, "rad/s"),
                "rpm": (2.0 * math.pi / 60.0, "rad/s")},
    "unitless": {"1": (1.0, "1")},
}
_DEFAULT_UNIT: dict[str, str] = {
    "time": "s", "acceleration": "m/s^2", "angular_rate": "rad/s", "rotor_speed": "rad/s",
    "length": "m", "speed": "m/s", "force": "n", "torque": "n*m", "current": "a",
    "voltage": "v", "pulse": "us", "command": "1", "unitless": "1",
}


def normalise_unit(unit: str) -> str:
    """A unit spelling reduced for lookup: lower case, ``µ`` as ``u``, products as ``*``.

    ``N·m``, ``N.m``, ``N m``, ``N-m`` and ``N*m`` all become ``n*m``; ``µs`` becomes ``us``.
    """
    u = unit.strip().replace("µ", "u").replace("μ", "u")
    u = re.sub(r"\s*[·⋅×*\-]\s*|\s+", "*", u)
    u = re.sub(r"(?<=[A-Za-z])\.(?=[A-Za-z])", "*", u)
    return u.lower()


def convert_unit(
    values: FloatArray, unit: str, quantity: str, where: str
) -> tuple[FloatArray, str]:
    """Convert samples of ``quantity`` given in ``unit`` to the canonical SI unit.

    Args:
        values: samples (any shape).
        unit: the unit as written ('' for the quantity's default unit).
        quantity: one of the keys of the unit table (``force``, ``torque``, ...).
        where: file and column, for the error message.

    Returns:
        ``(values, unit)``: converted values and the canonical unit label (``N``, ``N·m``...);
        rotor speeds are returned unconverted with ``rad/s``, ``rpm`` or ``erpm``.

    Raises:
        LogError: for a unit the quantity does not know.
    """
    table = _UNITS[quantity]
    key = normalise_unit(unit) if unit.strip() else _DEFAULT_UNIT[quantity]
    if key not in table:
        known = ", ".join(sorted({_display(k) for k in table}))
        raise LogError(f"{where}: unknown unit {unit!r} for {quantity.replace('_', ' ')}; "
                       f"expected one of {known}")
    factor, label = table[key]
    if quantity == "rotor_speed" or factor == 1.0:
        return values, label
    return values * factor, label


def _display(key: str) -> str:
    return {"n": "N", "mn": "mN", "n*m": "N*m", "nm": "Nm", "n*mm": "N*mm", "nmm": "Nmm",
            "mn*m": "mN*m", "a": "A", "ma": "mA", "v": "V", "mv": "mV"}.get(key, key)


_UNIT_SUFFIX = re.compile(r"^(?P<name>.*?)\s*\[(?P<unit>[^\[\]]*)\]\s*$")
_PAREN_SUFFIX = re.compile(r"^(?P<name>.*?)\s*\((?P<unit>[^()]*)\)\s*$")


def split_unit(header: str) -> tuple[str, str]:
    """``'rotor_speed.w0[rpm]'`` -> ``('rotor_speed.w0', 'rpm')``; no suffix gives ``''``."""
    m = _UNIT_SUFFIX.match(header)
    if m is None:
        return header.strip(), ""
    return m.group("name").strip(), m.group("unit").strip()


def _split_paren(header: str) -> tuple[str, str]:
    """``'Thrust (gf)'`` -> ``('thrust', 'gf')`` (base name lower-cased, spaces collapsed)."""
    h = header.strip()
    m = _PAREN_SUFFIX.match(h)
    base, unit = (m.group("name"), m.group("unit")) if m else split_unit(h)
    return re.sub(r"\s+", " ", base.strip().lower()), unit.strip()


def snake(name: str) -> str:
    """A stream name from a header: ``'Mech. Power'`` -> ``mech_power``."""
    s = re.sub(r"[^0-9A-Za-z]+", "_", name.strip().lower()).strip("_")
    if not s:
        return "column"
    return s if not s[0].isdigit() else f"c_{s}"


# -------------------------------------------------------------------------------------------
# Tables


@dataclass
class Table:
    """Decoded columns of one tabular file.

    Attributes:
        path: the file.
        headers: column names in file order.
        numeric: ``{header: (n,) float64}``; NaN where a cell is empty or not a number.
        raw_time: ``{header: (n,) int64 or float64 or object}`` for the columns that may be
            time, kept undecoded so integer nanoseconds stay exact.
        text: headers of text (non-numeric) columns, with their number of non-empty cells.
        n_rows: number of data rows.
        container: ``csv`` or ``parquet``.
        notes: what the container reader noticed (encoding, separator...), for metadata.
        issues: what the container reader worked around (e.g. a last row cut short).
    """

    path: Path
    headers: list[str]
    numeric: dict[str, FloatArray]
    raw_time: dict[str, NDArray[Any]]
    text: dict[str, int]
    n_rows: int
    container: str
    notes: dict[str, Any] = field(default_factory=dict)
    issues: list[Issue] = field(default_factory=list)


_INT64_MAX = int(np.iinfo(np.int64).max)


def time_to_ns(raw: NDArray[Any], unit: str, where: str) -> tuple[IntArray, NDArray[np.bool_]]:
    """Stamps (ns) from a time column, exactly for integer columns.

    Args:
        raw: (n,) integer, float or object (text) values.
        unit: ``s``, ``ms``, ``us`` or ``ns`` (aliases as in :func:`normalise_unit`).
        where: file and column, for messages.

    Returns:
        ``(t_ns, ok)``: stamps and a mask of rows that had a finite time.

    Raises:
        LogError: for an unknown time unit, a column with no usable time, or times that do not
            fit int64 nanoseconds in the stated unit.
    """
    key = normalise_unit(unit) if unit else "s"
    if key not in _UNITS["time"]:
        raise LogError(f"{where}: unknown time unit {unit!r}; expected one of s, ms, us, ns")
    factor = int(_UNITS["time"][key][0])
    limit = _INT64_MAX // factor

    def overflow(biggest: float) -> LogError:
        return LogError(f"{where}: times up to {biggest:.4g} {key} do not fit 64-bit "
                        "nanoseconds (past the year 2262): is the column's unit right? (e.g. "
                        "nanosecond stamps under a seconds header)")

    arr = np.asarray(raw)
    if arr.dtype.kind in "iu":
        if arr.size and int(np.abs(arr.astype(np.float64)).max()) > limit:
            raise overflow(float(np.abs(arr.astype(np.float64)).max()))
        return arr.astype(np.int64) * factor, np.ones(arr.shape[0], dtype=bool)
    if arr.dtype.kind == "O" or arr.dtype.kind in "US":
        ints = np.zeros(arr.shape[0], dtype=np.int64)
        vals = np.full(arr.shape[0], np.nan)
        exact = np.zeros(arr.shape[0], dtype=bool)
        for i, v in enumerate(arr):
            if v is None:
                continue
            if isinstance(v, int | np.integer):
                if abs(int(v)) > limit:
                    raise overflow(float(v))
                ints[i], exact[i] = int(v), True
                continue
            text = str(v).strip()
            if re.fullmatch(r"[+-]?\d+", text):
                if abs(int(text)) > limit:
                    raise overflow(float(text))
                ints[i], exact[i] = int(text), True
            elif text:
                with contextlib.suppress(ValueError):
                    vals[i] = float(text)
        out = np.where(exact, ints * factor, 0)
        fin = np.isfinite(vals) & ~exact
        if fin.any() and float(np.abs(vals[fin]).max()) > limit:
            raise overflow(float(np.abs(vals[fin]).max()))
        out[fin] = np.round(vals[fin] * factor).astype(np.int64)
        ok = exact | fin
        if not ok.any():
            raise LogError(f"{where}: expected numeric times, got none")
        return out.astype(np.int64), ok
    f = np.asarray(arr, dtype=np.float64)
    ok = np.isfinite(f)
    if not ok.any():
        raise LogError(f"{where}: expected numeric times, got none")
    if float(np.abs(f[ok]).max()) > limit:
        raise overflow(float(np.abs(f[ok]).max()))
    out = np.zeros(f.shape[0], dtype=np.int64)
    out[ok] = np.round(f[ok] * factor).astype(np.int64)
    return out, ok


def check_rotor_speed(series: Series, issues: list[Issue]) -> None:
    """Report rotor-speed samples far above the rotor's median speed (kept, not dropped).

    Args:
        series: a ``rotor_speed`` Series (rad/s).
        issues: where the Issue is appended.
    """
    v = series.values
    for j, col in enumerate(series.columns):
        x = v[:, j]
        pos = x[x > 0]
        if pos.size < 3:
            continue
        med = float(np.median(pos))
        bad = np.flatnonzero(x > ROTOR_SPEED_OUTLIER_FACTOR * med)
        if bad.size:
            issues.append(Issue(
                "other", series.name,
                f"{series.name} ({series.source.topic}): {bad.size} samples of {col} exceed "
                f"{ROTOR_SPEED_OUTLIER_FACTOR:g}x its median {med:.4g} rad/s (largest "
                f"{float(x[bad].max()):.4g} rad/s at sample {int(bad[0])}): implausible, kept in "
                "the recording (replay and identify screen them out)",
            ))


# -------------------------------------------------------------------------------------------
# Column roles of the canonical streams

_SPATIAL_VECTORS = {
    "imu": ((0, 3), (3, 6)), "position": ((0, 3),), "velocity": ((0, 3),),
    "wrench_command": ((0, 3), (3, 6)),
}
"""Streams whose column ranges are 3-vectors converted by ``--frame ros``."""


def _quantity(stream: str, column: str) -> str | None:
    """The quantity of a canonical column, or None for raw streams."""
    if stream == "imu":
        return "acceleration" if column.startswith("accel") else "angular_rate"
    if stream == "attitude":
        return "unitless"
    if stream == "position":
        return "length"
    if stream == "velocity":
        return "speed"
    if stream == "rotor_speed":
        return "rotor_speed"
    if stream == "rotor_current":
        return "current"
    if stream == "actuator_command":
        return "command"
    if stream in ("ft_wrench", "wrench_command"):
        return "force" if column.startswith("f") else "torque"
    if stream == "thrust":
        return "force"
    if stream == "torque":
        return "torque"
    if stream == "voltage":
        return "voltage"
    if stream == "esc_signal":
        return "pulse"
    return None


_FIXED = {
    "imu": stream_columns("imu", 6), "attitude": stream_columns("attitude", 4),
    "position": stream_columns("position", 3), "velocity": stream_columns("velocity", 3),
    "ft_wrench": stream_columns("ft_wrench", 6),
    "wrench_command": stream_columns("wrench_command", 6),
    "voltage": ("voltage",),
}
_PER_ROTOR = {"rotor_speed": "w", "rotor_current": "i", "actuator_command": "u"}
_SCALAR = {"thrust": "thrust", "torque": "torque", "esc_signal": "esc_signal"}


def _order_columns(stream: str, cols: Sequence[str], where: str) -> list[str]:
    """Canonical order of the columns given for a canonical stream; errors name what is wrong."""
    given = list(cols)
    if len(set(given)) != len(given):
        dup = sorted({c for c in given if given.count(c) > 1})
        raise LogError(f"{where}: stream {stream}: column {dup[0]} appears twice")
    if stream in _FIXED:
        want = _FIXED[stream]
        unknown = [c for c in given if c not in want]
        missing = [c for c in want if c not in given]
        if unknown or missing:
            what = (f"unknown column(s) {', '.join(unknown)}" if unknown
                    else f"missing column(s) {', '.join(missing)}")
            raise LogError(f"{where}: stream {stream}: expected columns {', '.join(want)}, "
                           f"got {what}")
        return list(want)
    prefix = _PER_ROTOR.get(stream) or _SCALAR.get(stream)
    if prefix is None:
        return given
    if stream in _SCALAR and given == [prefix]:
        return given
    idx: list[int] = []
    for c in given:
        m = re.fullmatch(re.escape(prefix) + r"(\d+)", c)
        if m is None:
            raise LogError(f"{where}: stream {stream}: expected columns {prefix}0, {prefix}1, "
                           f"..., got {c!r}")
        idx.append(int(m.group(1)))
    if sorted(idx) != list(range(len(idx))):
        raise LogError(f"{where}: stream {stream}: expected columns {prefix}0..{prefix}"
                       f"{len(idx) - 1} without gaps, got {', '.join(given)}")
    return [f"{prefix}{i}" for i in range(len(idx))]


@dataclass(frozen=True)
class _Pick:
    """One column of a stream: its header in the file, canonical column name and unit."""

    header: str
    column: str
    unit: str


@dataclass
class _Build:
    """Accumulates the pieces of a Recording while a layout is read."""

    path: Path
    options: ReadOptions
    fmt: str
    layout: str
    issues: list[Issue] = field(default_factory=list)
    streams: dict[str, Series] = field(default_factory=dict)
    header_stream: dict[str, str] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)
    topics: list[TopicInfo] = field(default_factory=list)
    overridden: set[str] = field(default_factory=set)

    def frame_of(self, default: Literal["ros", "ned"]) -> Literal["ros", "ned"]:
        return default if self.options.frame == "auto" else self.options.frame


def _stream_values(
    b: _Build, table: Table, stream: str, picks: Sequence[_Pick], rows: NDArray[np.bool_]
) -> tuple[FloatArray, str, str]:
    """(n, k) converted values, the raw unit text and the canonical unit of a stream."""
    out = np.empty((int(rows.sum()), len(picks)))
    raw_units: list[str] = []
    labels: list[str] = []
    for j, p in enumerate(picks):
        v = table.numeric[p.header][rows]
        where = f"{b.path}: column {p.header!r}"
        q = _quantity(stream, p.column)
        if q is None:
            out[:, j] = v
            labels.append(p.unit)
            raw_units.append(p.unit)
            continue
        conv, label = convert_unit(v, p.unit, q, where)
        out[:, j] = conv
        labels.append(label)
        raw_units.append(p.unit or _display(_DEFAULT_UNIT[q]))
    uniq_raw = list(dict.fromkeys(raw_units))
    uniq_lab = list(dict.fromkeys(labels))
    if stream in ("rotor_speed", "actuator_command") and len(uniq_lab) > 1:
        raise LogError(f"{b.path}: stream {stream}: expected one unit for all columns, got "
                       f"{', '.join(uniq_raw)}")
    return out, ",".join(u for u in uniq_raw if u), ",".join(uniq_lab)


def _add_stream(
    b: _Build,
    table: Table,
    t_ns: IntArray,
    t_ok: NDArray[np.bool_],
    stream: str,
    picks: Sequence[_Pick],
    *,
    topic: str,
    frame_default: Literal["ros", "ned"] = "ned",
    options: ReadOptions | None = None,
) -> Series | None:
    """Build one stream from columns; rows where all its columns are empty are not samples."""
    opts = options or b.options
    empty = np.isnan(table.numeric[picks[0].header])
    for p in picks[1:]:
        empty &= np.isnan(table.numeric[p.header])
    present = ~empty & t_ok
    if not present.any():
        return None
    v, raw_unit, label = _stream_values(b, table, stream, picks, present)
    t = t_ns[present]
    frame: Literal["ros", "ned", "none"] = "none"
    if stream in _SPATIAL_VECTORS or stream == "attitude":
        frame = b.frame_of(frame_default)
    if stream == "attitude":
        v = _clean_quaternions(b, v, topic)
        if frame == "ros":
            v = world_quat_ros_to_ned(v)
    elif frame == "ros":
        for lo, hi in _SPATIAL_VECTORS[stream]:
            conv = world_enu_to_ned if stream in ("position", "velocity") else body_flu_to_frd
            v[:, lo:hi] = conv(v[:, lo:hi])
    src = Source(topic=topic, msgtype=b.layout, field=None, frame=frame, stamp="log",
                 unit=label if stream == "rotor_speed" else (raw_unit or label))
    s = finalize_series(stream, t, v, src, opts, b.issues, path=b.path,
                        columns=tuple(p.column for p in picks))
    if stream != "rotor_speed" and stream != "ft_wrench":
        s = replace(s, unit=label)
    if stream == "rotor_speed":
        check_rotor_speed(s, b.issues)
    b.streams[stream] = s
    for p in picks:
        b.header_stream[p.header] = stream
    return s


def _clean_quaternions(b: _Build, q: FloatArray, topic: str) -> FloatArray:
    """Normalise quaternions that are not unit; zero ones become NaN (reported as bad)."""
    n = np.linalg.norm(q, axis=1)
    off = np.abs(n - 1.0)
    bad = ~(n > 1e-9)
    if (off > 1e-2).any():
        b.issues.append(Issue("other", "attitude",
                              f"attitude ({topic}): {int((off > 1e-2).sum())} quaternions are not "
                              f"unit (norm off by up to {float(np.nanmax(off)):.3g}); normalised"))
    fix = (off > 1e-9) & ~bad
    if fix.any():
        q = q.copy()
        q[fix] = q[fix] / n[fix, None]
    if bad.any():
        q = q.copy()
        q[bad] = np.nan
    return q


def _topics(b: _Build, table: Table, t_ns: IntArray, t_ok: NDArray[np.bool_],
            kind: str) -> tuple[TopicInfo, ...]:
    """One TopicInfo per column: count of numeric cells, their rate, and the stream it feeds."""
    out: list[TopicInfo] = []
    for h in table.headers:
        if h in table.numeric:
            rows = ~np.isnan(table.numeric[h]) & t_ok
            ts = _sorted(t_ns[rows])
            unit = split_unit(h)[1] if b.layout == "wrenchid" else _split_paren(h)[1]
            out.append(TopicInfo(
                topic=h, msgtype=kind + (f" [{unit}]" if unit else ""), count=int(rows.sum()),
                first_ns=int(ts[0]) if ts.size else None,
                last_ns=int(ts[-1]) if ts.size else None,
                rate_hz=median_rate(ts), gaps=count_gaps(ts),
                stream=b.header_stream.get(h),
            ))
        elif h in table.text:
            out.append(TopicInfo(topic=h, msgtype="text column", count=table.text[h],
                                 first_ns=None, last_ns=None, rate_hz=0.0))
        else:
            ts = _sorted(t_ns[t_ok])
            out.append(TopicInfo(topic=h, msgtype="time column", count=int(ts.size),
                                 first_ns=int(ts[0]) if ts.size else None,
                                 last_ns=int(ts[-1]) if ts.size else None,
                                 rate_hz=median_rate(ts), gaps=count_gaps(ts)))
    return tuple(out)


def _sorted(t: IntArray) -> IntArray:
    return t if t.size < 2 or bool(np.all(t[1:] >= t[:-1])) else np.sort(t)


def _finish(b: _Build, topics: Sequence[TopicInfo]) -> Recording:
    if not b.streams:
        names = ", ".join(t.topic for t in topics[:12]) or "none"
        raise LogError(f"{b.path}: expected at least one numeric stream, got none "
                       f"(columns: {names})")
    starts = [int(s.t_ns[0]) for s in b.streams.values() if len(s)]
    ends = [int(s.t_ns[-1]) for s in b.streams.values() if len(s)]
    meta = {"layout": b.layout, **b.metadata}
    return Recording(
        path=b.path, format=b.fmt, start_ns=min(starts), end_ns=max(ends), topics=tuple(topics),
        streams=dict(b.streams), issues=tuple(b.issues), metadata=meta,
    )


def _one_clock(b: _Build, table: Table, t_ns: IntArray, t_ok: NDArray[np.bool_]
               ) -> tuple[Table, IntArray, NDArray[np.bool_]]:
    """Sort the rows of a single-clock table by time and drop duplicate stamps (keeping the
    last row), reporting each once for the file rather than once per column."""
    idx = np.flatnonzero(t_ok)
    t = t_ns[idx]
    if t.size > 1:
        back = int(np.count_nonzero(np.diff(t) < 0))
        if back:
            order = np.argsort(t, kind="stable")
            idx, t = idx[order], t[order]
            b.issues.append(Issue("unsorted", "", f"{table.path}: {back} time stamps go "
                                  "backwards; rows sorted by time"))
        dup = np.flatnonzero(np.diff(t) == 0)
        if dup.size:
            keep = np.ones(t.size, dtype=bool)
            keep[dup] = False
            idx, t = idx[keep], t[keep]
            b.issues.append(Issue("duplicate", "", f"{table.path}: {dup.size} rows repeat the "
                                  "time of the next row; kept the last of each"))
    if idx.size == table.n_rows and (idx.size < 2 or np.all(np.diff(idx) > 0)):
        return table, t_ns, t_ok
    taken = Table(path=table.path, headers=table.headers,
                  numeric={h: v[idx] for h, v in table.numeric.items()},
                  raw_time={h: v[idx] for h, v in table.raw_time.items()}, text=table.text,
                  n_rows=int(idx.size), container=table.container, notes=table.notes,
                  issues=table.issues)
    return taken, t, np.ones(idx.size, dtype=bool)


# -------------------------------------------------------------------------------------------
# Overrides: --topic NAME=COLUMN[,COLUMN...][unit]


def _find_header(table: Table, name: str) -> str | None:
    """A header matching ``name``: exactly, ignoring case and unit suffix, or by snake name."""
    if name in table.numeric:
        return name
    low = name.strip().lower()
    for h in table.numeric:
        if h.strip().lower() == low:
            return h
    for h in table.numeric:
        base = _split_paren(h)[0]
        if base == low or split_unit(h)[0].lower() == low:
            return h
    for h in table.numeric:
        if snake(_split_paren(h)[0]) == snake(name):
            return h
    return None


def _override_picks(b: _Build, table: Table, stream: str, text: str,
                    unit_of: Callable[[str], str]) -> list[_Pick]:
    """The columns an override names, with canonical column names for the stream."""
    names = [p.strip() for p in text.split(",") if p.strip()]
    picks: list[_Pick] = []
    for i, raw in enumerate(names):
        name, unit = split_unit(raw)
        h = _find_header(table, name) or _find_header(table, raw)
        if h is None:
            have = ", ".join(table.headers[:30])
            raise LogError(f"{b.path}: --topic {stream}: no column {name!r}; columns: {have}")
        u = unit if unit else unit_of(h)
        picks.append(_Pick(h, str(i), u))
    width = len(picks)
    if stream in CANONICAL_STREAMS:
        cols = stream_columns(stream, width)
        if stream in _FIXED and len(_FIXED[stream]) != width:
            raise LogError(f"{b.path}: --topic {stream}: expected {len(_FIXED[stream])} columns "
                           f"({', '.join(_FIXED[stream])}), got {width}")
    else:
        cols = ("value",) if width == 1 else tuple(f"value{i}" for i in range(width))
    return [replace(p, column=c) for p, c in zip(picks, cols, strict=True)]


def _override_text(spec: Any) -> str:
    text: str = spec.topic
    if spec.field:
        text += "." + spec.field_text
    return text


# -------------------------------------------------------------------------------------------
# Layout: wrenchid

_TIME_NAMES = {"t": "s", "time": "s", "t_s": "s", "t_ms": "ms", "t_us": "us", "t_ns": "ns"}


def _time_column(table: Table) -> tuple[str, str] | None:
    """The (header, unit) of the wrenchid-layout time column, or None."""
    found: list[tuple[str, str]] = []
    for h in table.headers:
        name, unit = split_unit(h)
        key = name.lower()
        if key in _TIME_NAMES:
            if unit and key not in ("t", "time"):
                implied = _TIME_NAMES[key]
                if normalise_unit(unit) != implied:
                    raise LogError(f"{table.path}: column {h!r}: the name says {implied}, the "
                                   f"suffix says {unit}")
            found.append((h, unit or _TIME_NAMES[key]))
    if len(found) > 1:
        raise LogError(f"{table.path}: expected one time column, got "
                       f"{', '.join(h for h, _ in found)}")
    return found[0] if found else None


def _wrenchid_groups(table: Table, time_header: str) -> dict[str, list[_Pick]]:
    groups: dict[str, list[_Pick]] = {}
    for h in table.headers:
        if h == time_header or h not in table.numeric:
            continue
        name, unit = split_unit(h)
        if "." in name:
            stream, col = name.split(".", 1)
        elif name in _SCALAR or name == "voltage":
            stream, col = name, name
        else:
            stream, col = name, "value"
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_-]*", stream):
            stream = snake(stream)
        groups.setdefault(stream, []).append(_Pick(h, col, unit))
    return groups


def read_wrenchid(
    table: Table, options: ReadOptions, fmt: str, build: _Build | None = None,
    topic_name: str | None = None, one_of_several: bool = False,
) -> _Build:
    """Read a table in the wrenchid layout into (or onto) a build.

    Args:
        table: the decoded file; columns named ``<stream>.<column>[unit]``.
        options: read options (``frame``, ``topics``, ``pole_pairs``...).
        fmt: the Recording format (``csv`` or ``parquet``).
        build: an existing build to add to (a directory of per-stream files).
        topic_name: the Source topic of the streams (default ``<stream>.*``).
        one_of_several: the table is one file of a directory: overrides naming columns of
            other files are left for them.

    Raises:
        LogError: no time column, unknown units, malformed canonical column sets.
    """
    b = build or _Build(table.path, options, fmt, "wrenchid")
    b.issues.extend(table.issues)
    tc = _time_column(table)
    if tc is None:
        cols = ", ".join(table.headers[:12]) or "none"
        raise LogError(f"{table.path}: no usable time column: expected t (s), t_ns, t_us, t_ms "
                       f"or t[unit], got columns {cols}")
    t_hdr, t_unit = tc
    t_ns, t_ok = time_to_ns(table.raw_time[t_hdr], t_unit, f"{table.path}: column {t_hdr!r}")
    if not t_ok.all():
        b.issues.append(Issue("nonfinite", t_hdr, f"{table.path}: {int((~t_ok).sum())} rows have "
                              f"no time in {t_hdr!r}; dropped"))
    groups = _wrenchid_groups(table, t_hdr)
    _apply_overrides(b, table, t_ns, t_ok, lambda h: split_unit(h)[1],
                     missing_ok=one_of_several)
    for stream, all_picks in groups.items():
        if stream in b.overridden:
            continue
        # columns an override took are not read again under their own names
        picks = [p for p in all_picks if p.header not in b.header_stream]
        if not picks or (stream in CANONICAL_STREAMS and len(picks) < len(all_picks)):
            continue
        if stream in CANONICAL_STREAMS:
            order = _order_columns(stream, [p.column for p in picks], f"{table.path}")
        else:
            order = [p.column for p in picks]
        by_col = {p.column: p for p in picks}
        if stream in b.streams:
            raise LogError(f"{table.path}: stream {stream} is given twice")
        _add_stream(b, table, t_ns, t_ok, stream, [by_col[c] for c in order],
                    topic=topic_name or f"{stream}.*")
    b.metadata.setdefault("files", []).append(str(table.path))
    for k, v in table.notes.items():
        b.metadata.setdefault(k, v)
    b.topics.extend(_topics(b, table, t_ns, t_ok, "column"))
    return b


def _apply_overrides(b: _Build, table: Table, t_ns: IntArray, t_ok: NDArray[np.bool_],
                     unit_of: Callable[[str], str], frame_default: Literal["ros", "ned"] = "ned",
                     options: ReadOptions | None = None, missing_ok: bool = False) -> None:
    """Build the streams named by ``--topic NAME=COLUMNS`` (or vehicle topics) from the columns.

    With ``missing_ok`` (one file of several), overrides naming columns of other files are left
    for those files; :func:`finish_wrenchid` reports any that no file satisfied.
    """
    for stream, spec in b.options.topics.items():
        if stream in b.overridden:
            continue
        text = _override_text(spec)
        try:
            picks = _override_picks(b, table, stream, text, unit_of)
        except LogError:
            if missing_ok:
                continue
            raise
        s = _add_stream(b, table, t_ns, t_ok, stream, picks, topic=text,
                        frame_default=frame_default, options=options)
        if s is None:
            b.issues.append(Issue("other", stream, f"{b.path}: --topic {stream}={text}: the "
                                  "column(s) hold no samples"))
        b.overridden.add(stream)


def finish_wrenchid(b: _Build) -> Recording:
    """The Recording of a build made by :func:`read_wrenchid` (one or several files).

    Raises:
        LogError: an override named columns that no file has.
    """
    for stream, spec in b.options.topics.items():
        if stream not in b.overridden:
            have = ", ".join(t.topic for t in b.topics[:30])
            raise LogError(f"{b.path}: --topic {stream}={_override_text(spec)}: no such "
                           f"column(s); columns: {have}")
    return _finish(b, b.topics)


# -------------------------------------------------------------------------------------------
# Layout: thrust-stand exports (RCbenchmark / Tyto and plain sweeps)

_STAND_TIME = {"time"}
_STAND_ESC = {"esc signal", "esc", "esc command", "throttle", "esc pwm"}
_STAND_THRUST = {"thrust", "force", "thrust force"}
_STAND_TORQUE = {"torque"}
_STAND_VOLTAGE = {"voltage", "supply voltage", "battery voltage"}
_STAND_CURRENT = {"current", "motor current", "supply current"}
_STAND_SPEED = ["motor optical speed", "optical speed", "motor electrical speed",
                "electrical speed", "rotation speed", "motor speed", "speed", "rpm",
                "rotational speed"]

STAND_HEADERLESS = ("ESC signal (µs)", "Torque (N·m)", "Thrust (N)", "Speed (RPM)", "Current (A)")
"""Column names given to the headerless 5-column stand sweeps (multicopter_design ``*.txt``)."""


def is_stand_header(headers: Iterable[str]) -> bool:
    """Whether column names look like a thrust-stand export (a thrust, torque or ESC column)."""
    bases = {_split_paren(h)[0] for h in headers}
    return bool(bases & (_STAND_THRUST | _STAND_TORQUE | _STAND_ESC))


def read_stand(table: Table, options: ReadOptions, layout: str = "rcbenchmark") -> Recording:
    """Read a thrust-stand export.

    Streams: ``thrust`` (N), ``torque`` (N·m), ``rotor_speed`` (rad/s), ``rotor_current`` (A),
    ``voltage`` (V), ``esc_signal`` (µs); other numeric columns become raw streams named after
    their headers (``electrical_power``, ``vibration``...) with the logged values and units.

    Raises:
        LogError: unknown units, or no numeric column at all.
    """
    # a stand measures one motor: the vehicle's rotor count does not apply to its columns
    options = replace(options, n_rotors=None)
    b = _Build(table.path, options, "rcbenchmark", layout)
    b.metadata.update(table.notes)
    b.issues.extend(table.issues)
    def unit_of(h: str) -> str:
        return _split_paren(h)[1]

    time_hdr = next((h for h in table.headers if _split_paren(h)[0] in _STAND_TIME
                     and h in table.raw_time), None)
    if time_hdr is not None:
        unit = _split_paren(time_hdr)[1] or "s"
        t_ns, t_ok = time_to_ns(table.raw_time[time_hdr], unit,
                                f"{table.path}: column {time_hdr!r}")
        if not t_ok.all():
            b.issues.append(Issue("nonfinite", time_hdr,
                                  f"{table.path}: {int((~t_ok).sum())} rows have no time in "
                                  f"{time_hdr!r}; dropped"))
    else:
        step = round(1e9 / NOMINAL_RATE_HZ)
        t_ns = np.arange(table.n_rows, dtype=np.int64) * step
        t_ok = np.ones(table.n_rows, dtype=bool)
        b.issues.append(Issue("stamp", "", f"{table.path}: no time column; rows stamped at the "
                              f"nominal {NOMINAL_RATE_HZ:g} Hz ({step / 1e6:g} ms apart), so "
                              "rates and derivatives in time are not real"))
        b.metadata["nominal_rate_hz"] = NOMINAL_RATE_HZ
    table, t_ns, t_ok = _one_clock(b, table, t_ns, t_ok)
    _apply_overrides(b, table, t_ns, t_ok, unit_of)
    done = b.overridden

    by_base: dict[str, list[str]] = {}
    for h in table.headers:
        if h in table.numeric and h != time_hdr:
            by_base.setdefault(_split_paren(h)[0], []).append(h)

    def first(names: Iterable[str]) -> str | None:
        for n in names:
            for h in by_base.get(n, []):
                if not np.isnan(table.numeric[h]).all():
                    return h
        return None

    used: set[str] = set()
    for stream, names in (("thrust", _STAND_THRUST), ("torque", _STAND_TORQUE),
                          ("esc_signal", _STAND_ESC), ("voltage", _STAND_VOLTAGE)):
        hdr = first(sorted(names))
        if hdr is None or stream in done:
            continue
        used.add(hdr)
        s = _add_stream(b, table, t_ns, t_ok, stream,
                        [_Pick(hdr, stream_columns(stream, 1)[0], unit_of(hdr))], topic=hdr)
        if s is not None and stream in ("thrust", "torque"):
            _report_negative(b, s, hdr)

    if "rotor_speed" not in done:
        _stand_speed(b, table, t_ns, t_ok, by_base, used)
    cur = first(sorted(_STAND_CURRENT))
    if cur is not None and "rotor_current" not in done:
        used.add(cur)
        whole = _whole_vehicle_current(b, table, t_ns, cur, by_base)
        stream = "supply_current" if whole else "rotor_current"
        col = "value" if whole else "i0"
        _add_stream(b, table, t_ns, t_ok, stream, [_Pick(cur, col, unit_of(cur))], topic=cur)
        if whole:
            s = b.streams.get(stream)
            if s is not None:
                b.streams[stream] = replace(s, unit="A")
    for h in table.headers:
        if h in table.numeric and h != time_hdr and h not in used and h not in b.header_stream:
            if np.isnan(table.numeric[h]).all():
                continue
            base, unit = _split_paren(h)
            name = snake(base)
            while name in b.streams or name in CANONICAL_STREAMS:
                name += "_"
            _add_stream(b, table, t_ns, t_ok, name, [_Pick(h, "value", unit)], topic=h)
    return _finish(b, _topics(b, table, t_ns, t_ok, "stand column"))


def _report_negative(b: _Build, s: Series, header: str) -> None:
    x = s.values[:, 0]
    if x.size == 0:
        return
    k = int(np.argmax(np.abs(x)))
    if x[k] < 0:
        unit = "N" if s.name == "thrust" else "N·m"
        b.issues.append(Issue("other", s.name,
                              f"{s.name} ({header}): logged negative (largest magnitude "
                              f"{x[k]:.4g} {unit}); the recording keeps the stand's sign "
                              "(identify flips it)"))


def _stand_speed(b: _Build, table: Table, t_ns: IntArray, t_ok: NDArray[np.bool_],
                 by_base: Mapping[str, list[str]], used: set[str]) -> None:
    """rotor_speed from the first speed column that is not zero throughout."""
    zero: list[str] = []
    for base in _STAND_SPEED:
        for h in by_base.get(base, []):
            x = table.numeric[h]
            if np.isnan(x).all():
                continue
            if not np.nanmax(np.abs(x)) > 0:
                zero.append(h)
                continue
            unit = _split_paren(h)[1] or "rpm"
            used.add(h)
            _add_stream(b, table, t_ns, t_ok, "rotor_speed", [_Pick(h, "w0", unit)], topic=h)
            for z in zero:
                used.add(z)
            return
    if zero:
        b.issues.append(Issue("other", "rotor_speed",
                              f"{b.path}: the speed column(s) {', '.join(zero)} read 0 "
                              "throughout; no rotor_speed"))


def _whole_vehicle_current(b: _Build, table: Table, t_ns: IntArray, cur: str,
                           by_base: Mapping[str, list[str]]) -> bool:
    """Whether the current is plausibly more than one motor's: P_mech / P_elec below 0.1."""
    tq = next((h for n in sorted(_STAND_TORQUE) for h in by_base.get(n, [])), None)
    vv = next((h for n in sorted(_STAND_VOLTAGE) for h in by_base.get(n, [])), None)
    sp = b.streams.get("rotor_speed")
    if tq is None or vv is None or sp is None:
        return False
    try:
        q, _ = convert_unit(table.numeric[tq], _split_paren(tq)[1], "torque", "")
        i, _ = convert_unit(table.numeric[cur], _split_paren(cur)[1], "current", "")
        v, _ = convert_unit(table.numeric[vv], _split_paren(vv)[1], "voltage", "")
    except LogError:
        return False
    # the speed stream (rad/s) at the table's rows (a stand table has one clock)
    w = np.full(table.n_rows, np.nan)
    rows = np.searchsorted(t_ns, sp.t_ns)
    inside = (rows < t_ns.size) & (t_ns[np.clip(rows, 0, t_ns.size - 1)] == sp.t_ns)
    w[rows[inside]] = sp.values[inside, 0]
    p_el = v * i
    ok = np.isfinite(q) & np.isfinite(p_el) & np.isfinite(w) & (w > 0) & (p_el > 0)
    if ok.sum() < 5:
        return False
    ok &= p_el >= np.median(p_el[ok])
    ratio = float(np.median(np.abs(q[ok]) * w[ok] / p_el[ok]))
    if ratio < 0.1:
        b.issues.append(Issue("other", "rotor_current",
                              f"{cur}: the mechanical power is only {ratio:.1%} of V·I, so the "
                              "current looks like the whole vehicle's, not this motor's; read as "
                              "raw stream supply_current, not rotor_current"))
        return True
    return False


# -------------------------------------------------------------------------------------------
# Layout: nanodrone-sysid-benchmark (Crazyflie 2.1 Brushless, idsia-robotics)

NANODRONE_POLE_PAIRS = 6
"""Pole pairs the benchmark's authors use to convert the ESC electrical RPM (ω = eRPM·2π/360)."""

_NANODRONE_REQUIRED = ("t", "x", "y", "z", "qw", "qx", "qy", "qz", "vx", "vy", "vz", "wx", "wy",
                       "wz", "ax", "ay", "az", "m1_erpm", "m2_erpm", "m3_erpm", "m4_erpm")


def is_nanodrone(headers: Iterable[str]) -> bool:
    """Whether the columns are the nanodrone-sysid-benchmark layout."""
    hs = set(headers)
    return all(c in hs for c in _NANODRONE_REQUIRED)


def read_nanodrone(table: Table, options: ReadOptions, fmt: str) -> Recording:
    """Read the nanodrone-sysid-benchmark layout (world ENU, body FLU, SI units).

    Streams: ``imu`` (specific force rotated from the logged world-frame ``ax, ay, az`` into the
    body with the onboard attitude, gyro ``wx..wz``), ``attitude`` (``qw..qz``), ``position``
    and ``velocity`` (onboard estimate), ``rotor_speed`` (``m1..m4_erpm``, electrical RPM),
    ``actuator_command`` (``m1..m4_thrust``, normalised), ``voltage`` (``Vbat``), and raw
    streams ``mocap_position`` (NED), ``controller_command`` and ``flight_state``.
    """
    b = _Build(table.path, options, fmt, "nanodrone-sysid-benchmark")
    b.metadata.update(table.notes)
    b.issues.extend(table.issues)
    t_ns, t_ok = time_to_ns(table.raw_time["t"], "s", f"{table.path}: column 't'")
    table, t_ns, t_ok = _one_clock(b, table, t_ns, t_ok)
    frame = b.frame_of("ros")
    _apply_overrides(b, table, t_ns, t_ok, lambda h: "", frame_default="ros")
    done = b.overridden
    num = table.numeric

    def add(stream: str, cols: Sequence[str], unit: str = "",
            opts: ReadOptions | None = None) -> Series | None:
        if stream in done or not all(c in num for c in cols):
            return None
        picks = [_Pick(c, k, unit) for c, k in zip(cols, stream_columns(stream, len(cols))
                                                   if stream in CANONICAL_STREAMS else
                                                   tuple(cols), strict=True)]
        return _add_stream(b, table, t_ns, t_ok, stream, picks, topic=",".join(cols),
                           frame_default="ros", options=opts)

    att = add("attitude", ("qw", "qx", "qy", "qz"))
    if "imu" not in done:
        _nanodrone_imu(b, table, t_ns, t_ok, frame)
    add("position", ("x", "y", "z"))
    add("velocity", ("vx", "vy", "vz"))
    pp = options.pole_pairs
    opts = options
    if not pp:
        opts = replace(options, pole_pairs=NANODRONE_POLE_PAIRS)
        b.issues.append(Issue("other", "rotor_speed",
                              f"{table.path}: m1..m4_erpm are electrical RPM and no pole_pairs "
                              f"was given; used {NANODRONE_POLE_PAIRS} (the benchmark's "
                              "conversion ω = eRPM·2π/360)"))
    b.metadata["pole_pairs"] = pp or NANODRONE_POLE_PAIRS
    add("rotor_speed", ("m1_erpm", "m2_erpm", "m3_erpm", "m4_erpm"), "erpm", opts)
    add("actuator_command", ("m1_thrust", "m2_thrust", "m3_thrust", "m4_thrust"), "1")
    add("voltage", ("Vbat",), "V")
    if all(c in num for c in ("x_mocap", "y_mocap", "z_mocap")) and "mocap_position" not in done:
        m = np.column_stack([num[c] for c in ("x_mocap", "y_mocap", "z_mocap")])
        rows = ~np.isnan(m).all(axis=1) & t_ok
        if rows.any():
            v = world_enu_to_ned(m[rows]) if frame == "ros" else m[rows]
            src = Source("x_mocap,y_mocap,z_mocap", b.layout, None, frame, "log", "m")
            s = finalize_series("mocap_position", t_ns[rows], v, src, options, b.issues,
                                path=b.path, columns=("x", "y", "z"))
            b.streams["mocap_position"] = replace(s, unit="m")
            for c in ("x_mocap", "y_mocap", "z_mocap"):
                b.header_stream[c] = "mocap_position"
    cc = [c for c in ("thrust", "torque_roll", "torque_pitch", "torque_yaw") if c in num]
    if cc:
        add("controller_command", cc, "1")
    flags = [c for c in ("is_flying", "is_armed", "can_fly", "is_tumbled", "is_locked")
             if c in num]
    if flags:
        add("flight_state", flags, "1")
    if att is None and "attitude" not in done:
        b.issues.append(Issue("other", "attitude", f"{table.path}: no attitude columns"))
    return _finish(b, _topics(b, table, t_ns, t_ok, "column"))


def _nanodrone_imu(b: _Build, table: Table, t_ns: IntArray, t_ok: NDArray[np.bool_],
                   frame: Literal["ros", "ned"]) -> None:
    """Body FRD specific force from the world-frame acceleration columns, and the gyro."""
    num = table.numeric
    q = np.column_stack([num[c] for c in ("qw", "qx", "qy", "qz")])
    a_w = np.column_stack([num[c] for c in ("ax", "ay", "az")])
    w_b = np.column_stack([num[c] for c in ("wx", "wy", "wz")])
    rows = t_ok & ~(np.isnan(a_w).all(axis=1) & np.isnan(w_b).all(axis=1))
    if not rows.any():
        return
    n = np.linalg.norm(q[rows], axis=1, keepdims=True)
    qn = q[rows] / np.where(n > 0, n, np.nan)
    # a_w is v̇ - g in the world frame (az ≈ +9.8 in hover): the specific force, in the world
    f_b = quat_rotate(quat_conjugate(qn), a_w[rows])
    gyro = w_b[rows]
    if frame == "ros":
        f_b = body_flu_to_frd(f_b)
        gyro = body_flu_to_frd(gyro)
    src = Source("ax,ay,az,wx,wy,wz", b.layout, None, frame, "log", "m/s^2,rad/s")
    b.metadata["imu_accel"] = "world-frame ax, ay, az rotated into the body with qw..qz"
    s = finalize_series("imu", t_ns[rows], np.hstack([f_b, gyro]), src, b.options, b.issues,
                        path=b.path)
    b.streams["imu"] = replace(s, unit="m/s^2,rad/s")
    for c in ("ax", "ay", "az", "wx", "wy", "wz"):
        b.header_stream[c] = "imu"


# -------------------------------------------------------------------------------------------
# Dispatch


def read_table(table: Table, options: ReadOptions, fmt: str) -> Recording:
    """The Recording of one decoded table, by its layout.

    Args:
        table: the decoded columns.
        options: read options.
        fmt: the container's format name for the wrenchid layout (``csv`` or ``parquet``).
    """
    if table.n_rows == 0:
        raise LogError(f"{table.path}: expected data rows after the header, got none")
    if is_nanodrone(table.headers):
        return read_nanodrone(table, options, fmt)
    if is_stand_header(table.headers) and _time_column_safe(table) is None:
        return read_stand(table, options)
    return finish_wrenchid(read_wrenchid(table, options, fmt))


def _time_column_safe(table: Table) -> tuple[str, str] | None:
    try:
        return _time_column(table)
    except LogError:
        return None
