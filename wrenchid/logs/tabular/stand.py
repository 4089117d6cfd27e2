"""Thrust-stand exports (RCbenchmark / Tyto, and the plain 5-column sweep files): columns
``Name (unit)`` such as ``Thrust (gf)``, ``Torque (N·m)``, ``ESC signal (µs)``, one motor."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from wrenchid.errors import LogError
from wrenchid.logs.tabular.table import (
    Build,
    Pick,
    Table,
    add_stream,
    apply_overrides,
    finish_build,
    one_clock,
    rows_at_rate,
    topic_table,
)
from wrenchid.logs.tabular.units import convert_unit, snake, split_paren, time_to_ns
from wrenchid.recording import (
    CANONICAL_STREAMS,
    Issue,
    ReadOptions,
    Recording,
    Series,
    stream_columns,
)

__all__ = ["NOMINAL_RATE_HZ", "STAND_HEADERLESS", "is_stand_header", "read_stand"]

IntArray = NDArray[np.int64]

NOMINAL_RATE_HZ = 10.0
"""Rate (Hz) at which rows are stamped when a thrust-stand file has no time column."""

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
    bases = {split_paren(h)[0] for h in headers}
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
    b = Build(table.path, options, "rcbenchmark", layout)
    b.metadata.update(table.notes)
    b.issues.extend(table.issues)
    time_hdr, t_ns, t_ok = _stand_time(b, table)
    table, t_ns, t_ok = one_clock(b, table, t_ns, t_ok)
    apply_overrides(b, table, t_ns, t_ok, _unit_of)
    by_base: dict[str, list[str]] = {}
    for h in table.headers:
        if h in table.numeric and h != time_hdr:
            by_base.setdefault(split_paren(h)[0], []).append(h)
    used = _stand_streams(b, table, t_ns, t_ok, by_base)
    for h in table.headers:
        if h in table.numeric and h != time_hdr and h not in used and h not in b.header_stream:
            if np.isnan(table.numeric[h]).all():
                continue
            base, unit = split_paren(h)
            name = snake(base)
            while name in b.streams or name in CANONICAL_STREAMS:
                name += "_"
            add_stream(b, table, t_ns, t_ok, name, [Pick(h, "value", unit)], topic=h)
    return finish_build(b, topic_table(b, table, t_ns, t_ok, "stand column"))


def _unit_of(header: str) -> str:
    return split_paren(header)[1]


def _stand_time(b: Build, table: Table) -> tuple[str | None, IntArray, NDArray[np.bool_]]:
    """The time column (None without one) and the rows' stamps; without a time column the rows
    are one ``sample_rate_hz`` period apart when it is given, else stamped at
    :data:`NOMINAL_RATE_HZ`, which is reported."""
    time_hdr = next((h for h in table.headers if split_paren(h)[0] in _STAND_TIME
                     and h in table.raw_time), None)
    if time_hdr is not None:
        unit = split_paren(time_hdr)[1] or "s"
        t_ns, t_ok = time_to_ns(table.raw_time[time_hdr], unit,
                                f"{table.path}: column {time_hdr!r}")
        if not t_ok.all():
            b.issues.append(Issue("nonfinite", time_hdr,
                                  f"{table.path}: {int((~t_ok).sum())} rows have no time in "
                                  f"{time_hdr!r}; dropped"))
        return time_hdr, t_ns, t_ok
    if b.options.sample_rate_hz is not None:
        t_ns, t_ok = rows_at_rate(table, b.options.sample_rate_hz)
        b.metadata["sample_rate_hz"] = b.options.sample_rate_hz
        return None, t_ns, t_ok
    step = round(1e9 / NOMINAL_RATE_HZ)
    t_ns = np.arange(table.n_rows, dtype=np.int64) * step
    t_ok = np.ones(table.n_rows, dtype=bool)
    b.issues.append(Issue("stamp", "", f"{table.path}: no time column; rows stamped at the "
                          f"nominal {NOMINAL_RATE_HZ:g} Hz ({step / 1e6:g} ms apart), so "
                          "rates and derivatives in time are not real"))
    b.metadata["nominal_rate_hz"] = NOMINAL_RATE_HZ
    return None, t_ns, t_ok


def _first(table: Table, by_base: Mapping[str, list[str]], names: Iterable[str]) -> str | None:
    """The first column, by base name in the order given, that holds a number."""
    for n in names:
        for h in by_base.get(n, []):
            if not np.isnan(table.numeric[h]).all():
                return h
    return None


def _stand_streams(b: Build, table: Table, t_ns: IntArray, t_ok: NDArray[np.bool_],
                   by_base: Mapping[str, list[str]]) -> set[str]:
    """The canonical streams of a stand (those no override gave); returns the columns used."""
    done = b.overridden
    used: set[str] = set()
    for stream, names in (("thrust", _STAND_THRUST), ("torque", _STAND_TORQUE),
                          ("esc_signal", _STAND_ESC), ("voltage", _STAND_VOLTAGE)):
        hdr = _first(table, by_base, sorted(names))
        if hdr is None or stream in done:
            continue
        used.add(hdr)
        s = add_stream(b, table, t_ns, t_ok, stream,
                       [Pick(hdr, stream_columns(stream, 1)[0], _unit_of(hdr))], topic=hdr)
        if s is not None and stream in ("thrust", "torque"):
            _report_negative(b, s, hdr)

    if "rotor_speed" not in done:
        _stand_speed(b, table, t_ns, t_ok, by_base, used)
    cur = _first(table, by_base, sorted(_STAND_CURRENT))
    if cur is not None and "rotor_current" not in done:
        used.add(cur)
        whole = _whole_vehicle_current(b, table, t_ns, cur, by_base)
        stream = "supply_current" if whole else "rotor_current"
        col = "value" if whole else "i0"
        add_stream(b, table, t_ns, t_ok, stream, [Pick(cur, col, _unit_of(cur))], topic=cur)
        if whole:
            s = b.streams.get(stream)
            if s is not None:
                b.streams[stream] = replace(s, unit="A")
    return used


def _report_negative(b: Build, s: Series, header: str) -> None:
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


def _stand_speed(b: Build, table: Table, t_ns: IntArray, t_ok: NDArray[np.bool_],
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
            unit = split_paren(h)[1] or "rpm"
            used.add(h)
            add_stream(b, table, t_ns, t_ok, "rotor_speed", [Pick(h, "w0", unit)], topic=h)
            for z in zero:
                used.add(z)
            return
    if zero:
        b.issues.append(Issue("other", "rotor_speed",
                              f"{b.path}: the speed column(s) {', '.join(zero)} read 0 "
                              "throughout; no rotor_speed"))


def _whole_vehicle_current(b: Build, table: Table, t_ns: IntArray, cur: str,
                           by_base: Mapping[str, list[str]]) -> bool:
    """Whether the current is plausibly more than one motor's: P_mech / P_elec below 0.1."""
    tq = next((h for n in sorted(_STAND_TORQUE) for h in by_base.get(n, [])), None)
    vv = next((h for n in sorted(_STAND_VOLTAGE) for h in by_base.get(n, [])), None)
    sp = b.streams.get("rotor_speed")
    if tq is None or vv is None or sp is None:
        return False
    try:
        q, _ = convert_unit(table.numeric[tq], split_paren(tq)[1], "torque", "")
        i, _ = convert_unit(table.numeric[cur], split_paren(cur)[1], "current", "")
        v, _ = convert_unit(table.numeric[vv], split_paren(vv)[1], "voltage", "")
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
