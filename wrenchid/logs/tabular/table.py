"""Decoded tables and how their columns become canonical streams, shared by every layout.

A :class:`Table` is what a container reader (CSV, Parquet) decodes; a layout reader picks the
columns of each stream (:class:`Pick`) and accumulates the Recording in a :class:`Build`:
:func:`add_stream` converts units and frames and builds the Series, :func:`apply_overrides`
builds the streams the ``topics`` overrides name, :func:`topic_table` lists the columns and
:func:`finish_build` makes the Recording.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from wrenchid.errors import LogError
from wrenchid.frames import body_flu_to_frd, world_enu_to_ned, world_quat_ros_to_ned
from wrenchid.logs.tabular.units import (
    DEFAULT_UNIT,
    convert_unit,
    display_unit,
    snake,
    split_paren,
    split_unit,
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
    "ROTOR_SPEED_OUTLIER_FACTOR",
    "SCALAR_STREAMS",
    "Build",
    "Pick",
    "Table",
    "add_stream",
    "apply_overrides",
    "check_rotor_speed",
    "finish_build",
    "one_clock",
    "order_columns",
    "override_text",
    "rows_at_rate",
    "topic_table",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

ROTOR_SPEED_OUTLIER_FACTOR = 10.0
"""A rotor-speed sample above this multiple of the rotor's median (non-zero) speed is reported
as implausible (kept: identification uses a robust loss)."""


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


def rows_at_rate(table: Table, rate_hz: float) -> tuple[IntArray, NDArray[np.bool_]]:
    """Stamps (ns) of the rows of a table without a time column logged at ``rate_hz``: row k
    at k / rate, the first at 0.

    Raises:
        LogError: a rate that is not positive and finite.
    """
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise LogError(f"{table.path}: `sample_rate_hz`: expected a positive rate (Hz), got "
                       f"{rate_hz}", param="sample_rate_hz")
    t_ns = np.round(np.arange(table.n_rows, dtype=np.float64) * (1e9 / rate_hz)).astype(np.int64)
    return t_ns, np.ones(table.n_rows, dtype=bool)


# -------------------------------------------------------------------------------------------
# Column roles of the canonical streams

_SPATIAL_VECTORS = {
    "imu": ((0, 3), (3, 6)), "position": ((0, 3),), "velocity": ((0, 3),),
    "wrench_command": ((0, 3), (3, 6)),
}
"""Streams whose column ranges are 3-vectors converted by ``frame="ros"``."""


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
SCALAR_STREAMS = {"thrust": "thrust", "torque": "torque", "esc_signal": "esc_signal"}


def order_columns(stream: str, cols: Sequence[str], where: str) -> list[str]:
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
    prefix = _PER_ROTOR.get(stream) or SCALAR_STREAMS.get(stream)
    if prefix is None:
        return given
    if stream in SCALAR_STREAMS and given == [prefix]:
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
class Pick:
    """One column of a stream: its header in the file, canonical column name and unit."""

    header: str
    column: str
    unit: str


@dataclass
class Build:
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
    b: Build, table: Table, stream: str, picks: Sequence[Pick], rows: NDArray[np.bool_]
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
        raw_units.append(p.unit or display_unit(DEFAULT_UNIT[q]))
    uniq_raw = list(dict.fromkeys(raw_units))
    uniq_lab = list(dict.fromkeys(labels))
    if stream in ("rotor_speed", "actuator_command") and len(uniq_lab) > 1:
        raise LogError(f"{b.path}: stream {stream}: expected one unit for all columns, got "
                       f"{', '.join(uniq_raw)}")
    return out, ",".join(u for u in uniq_raw if u), ",".join(uniq_lab)


def add_stream(
    b: Build,
    table: Table,
    t_ns: IntArray,
    t_ok: NDArray[np.bool_],
    stream: str,
    picks: Sequence[Pick],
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


def _clean_quaternions(b: Build, q: FloatArray, topic: str) -> FloatArray:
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


def topic_table(b: Build, table: Table, t_ns: IntArray, t_ok: NDArray[np.bool_],
                kind: str) -> tuple[TopicInfo, ...]:
    """One TopicInfo per column: count of numeric cells, their rate, and the stream it feeds."""
    out: list[TopicInfo] = []
    for h in table.headers:
        if h in table.numeric:
            rows = ~np.isnan(table.numeric[h]) & t_ok
            ts = _sorted(t_ns[rows])
            unit = split_unit(h)[1] if b.layout == "wrenchid" else split_paren(h)[1]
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


def finish_build(b: Build, topics: Sequence[TopicInfo]) -> Recording:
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


def one_clock(b: Build, table: Table, t_ns: IntArray, t_ok: NDArray[np.bool_]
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
# Overrides: ``topics`` NAME=COLUMN[,COLUMN...][unit]


def _find_header(table: Table, name: str) -> str | None:
    """A header matching ``name``: exactly, ignoring case and unit suffix, or by snake name."""
    if name in table.numeric:
        return name
    low = name.strip().lower()
    for h in table.numeric:
        if h.strip().lower() == low:
            return h
    for h in table.numeric:
        base = split_paren(h)[0]
        if base == low or split_unit(h)[0].lower() == low:
            return h
    for h in table.numeric:
        if snake(split_paren(h)[0]) == snake(name):
            return h
    return None


def _override_picks(b: Build, table: Table, stream: str, text: str,
                    unit_of: Callable[[str], str]) -> list[Pick]:
    """The columns an override names, with canonical column names for the stream."""
    names = [p.strip() for p in text.split(",") if p.strip()]
    picks: list[Pick] = []
    for i, raw in enumerate(names):
        name, unit = split_unit(raw)
        h = _find_header(table, name) or _find_header(table, raw)
        if h is None:
            have = ", ".join(table.headers[:30])
            raise LogError(f"{b.path}: `topics` {stream}: no column {name!r}; columns: {have}",
                           param="topics")
        u = unit if unit else unit_of(h)
        picks.append(Pick(h, str(i), u))
    width = len(picks)
    if stream in CANONICAL_STREAMS:
        cols = stream_columns(stream, width)
        if stream in _FIXED and len(_FIXED[stream]) != width:
            raise LogError(f"{b.path}: `topics` {stream}: expected {len(_FIXED[stream])} columns "
                           f"({', '.join(_FIXED[stream])}), got {width}", param="topics")
    else:
        cols = ("value",) if width == 1 else tuple(f"value{i}" for i in range(width))
    return [replace(p, column=c) for p, c in zip(picks, cols, strict=True)]


def override_text(spec: Any) -> str:
    text: str = spec.topic
    if spec.field:
        text += "." + spec.field_text
    return text


def apply_overrides(b: Build, table: Table, t_ns: IntArray, t_ok: NDArray[np.bool_],
                    unit_of: Callable[[str], str], frame_default: Literal["ros", "ned"] = "ned",
                    options: ReadOptions | None = None, missing_ok: bool = False) -> None:
    """Build the streams the ``topics`` overrides ``NAME=COLUMNS`` name from the columns.

    With ``missing_ok`` (one file of several), overrides naming columns of other files are left
    for those files; :func:`finish_wrenchid` reports any that no file satisfied.
    """
    for stream, spec in b.options.topics.items():
        if stream in b.overridden:
            continue
        text = override_text(spec)
        try:
            picks = _override_picks(b, table, stream, text, unit_of)
        except LogError:
            if missing_ok:
                continue
            raise
        s = add_stream(b, table, t_ns, t_ok, stream, picks, topic=text,
                       frame_default=frame_default, options=options)
        if s is None:
            b.issues.append(Issue("other", stream, f"{b.path}: --topic {stream}={text}: the "
                                  "column(s) hold no samples"))
        b.overridden.add(stream)
