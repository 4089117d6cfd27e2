"""The wrenchid layout of tabular logs: a time column (``t`` in s, ``t_ns``, ``t_us``, ``t_ms``
or ``t[unit]``) and columns ``<stream>.<column>[unit]`` (``imu.accel_x``,
``rotor_speed.w0[rpm]``, ``thrust[gf]``); NED/FRD unless ``frame="ros"``. One wide file, or a
directory of per-stream files read onto one :class:`~wrenchid.logs.tabular.table.Build`."""

from __future__ import annotations

import re

from wrenchid.errors import LogError
from wrenchid.logs.tabular.table import (
    SCALAR_STREAMS,
    Build,
    Pick,
    Table,
    add_stream,
    apply_overrides,
    finish_build,
    order_columns,
    override_text,
    rows_at_rate,
    topic_table,
)
from wrenchid.logs.tabular.units import normalise_unit, snake, split_unit, time_to_ns
from wrenchid.recording import CANONICAL_STREAMS, Issue, ReadOptions, Recording

__all__ = ["finish_wrenchid", "read_wrenchid", "time_column"]

_TIME_NAMES = {"t": "s", "time": "s", "t_s": "s", "t_ms": "ms", "t_us": "us", "t_ns": "ns"}


def time_column(table: Table) -> tuple[str, str] | None:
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


def _wrenchid_groups(table: Table, time_header: str) -> dict[str, list[Pick]]:
    groups: dict[str, list[Pick]] = {}
    for h in table.headers:
        if h == time_header or h not in table.numeric:
            continue
        name, unit = split_unit(h)
        if "." in name:
            stream, col = name.split(".", 1)
        elif name in SCALAR_STREAMS or name == "voltage":
            stream, col = name, name
        else:
            stream, col = name, "value"
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_-]*", stream):
            stream = snake(stream)
        groups.setdefault(stream, []).append(Pick(h, col, unit))
    return groups


def read_wrenchid(
    table: Table, options: ReadOptions, fmt: str, build: Build | None = None,
    topic_name: str | None = None, one_of_several: bool = False,
) -> Build:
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
    b = build or Build(table.path, options, fmt, "wrenchid")
    b.issues.extend(table.issues)
    tc = time_column(table)
    if tc is None and options.sample_rate_hz is None:
        cols = ", ".join(table.headers[:12]) or "none"
        raise LogError(f"{table.path}: no usable time column: expected t (s), t_ns, t_us, t_ms "
                       f"or t[unit], got columns {cols}; for rows logged at a fixed rate give "
                       "it with `sample_rate_hz`", param="sample_rate_hz")
    if tc is None:
        t_hdr = ""
        t_ns, t_ok = rows_at_rate(table, float(options.sample_rate_hz or 0.0))
        b.metadata["sample_rate_hz"] = options.sample_rate_hz
    else:
        t_hdr, t_unit = tc
        t_ns, t_ok = time_to_ns(table.raw_time[t_hdr], t_unit, f"{table.path}: column {t_hdr!r}")
    if not t_ok.all():
        b.issues.append(Issue("nonfinite", t_hdr, f"{table.path}: {int((~t_ok).sum())} rows have "
                              f"no time in {t_hdr!r}; dropped"))
    groups = _wrenchid_groups(table, t_hdr)
    apply_overrides(b, table, t_ns, t_ok, lambda h: split_unit(h)[1],
                    missing_ok=one_of_several)
    for stream, all_picks in groups.items():
        if stream in b.overridden:
            continue
        # columns an override took are not read again under their own names
        picks = [p for p in all_picks if p.header not in b.header_stream]
        if not picks or (stream in CANONICAL_STREAMS and len(picks) < len(all_picks)):
            continue
        if stream in CANONICAL_STREAMS:
            order = order_columns(stream, [p.column for p in picks], f"{table.path}")
        else:
            order = [p.column for p in picks]
        by_col = {p.column: p for p in picks}
        if stream in b.streams:
            raise LogError(f"{table.path}: stream {stream} is given twice")
        add_stream(b, table, t_ns, t_ok, stream, [by_col[c] for c in order],
                   topic=topic_name or f"{stream}.*")
    b.metadata.setdefault("files", []).append(str(table.path))
    for k, v in table.notes.items():
        b.metadata.setdefault(k, v)
    b.topics.extend(topic_table(b, table, t_ns, t_ok, "column"))
    return b




def finish_wrenchid(b: Build) -> Recording:
    """The Recording of a build made by :func:`read_wrenchid` (one or several files).

    Raises:
        LogError: an override named columns that no file has.
    """
    for stream, spec in b.options.topics.items():
        if stream not in b.overridden:
            have = ", ".join(t.topic for t in b.topics[:30])
            raise LogError(f"{b.path}: `topics` {stream}={override_text(spec)}: no such "
                           f"column(s); columns: {have}", param="topics")
    return finish_build(b, b.topics)
