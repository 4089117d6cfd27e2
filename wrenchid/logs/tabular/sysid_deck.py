"""The Bitcraze system-id deck export: a whole Crazyflie on a one-axis load cell.

The firmware's ``collect_data.py`` logs, every 10 ms, the load cell, the motor command, the
battery voltage, the four rotor speeds and the deck's power monitor:

* ``weight[g]`` (older exports; gram-force) or ``thrust[N]`` (newer ones): the thrust of
  the whole vehicle;
* ``pwm``: the motor command ``motorPowerSet.m1`` the script ramps (0-65535). The firmware's
  ``motorsSetRatio`` gives every motor that value (``motorPowerSet.enable`` 2) and, for the
  brushed motors, sets the timer compare to its top 8 bits: ``pwm / 65535`` is the PWM duty
  cycle, the fraction of the battery voltage the motors see (the battery-compensated path of
  the controller is bypassed by the override);
* ``vbat[V]``, ``rpm1..rpm4`` (RPM of the motors M1..M4, from the deck's optical sensors),
  ``v[V]``, ``i[A]``, ``p[W]`` (the deck's voltage, the current of the whole vehicle, power);
  newer exports add ``time[s]``, ``thrust_cmd[PWM]`` and ``torque_x..z[N]``.

The older exports have no time column: their rows are one log period apart, which the reader
cannot know; ``sample_rate_hz`` gives it (100 Hz for ``collect_data.py``).
"""

from __future__ import annotations

from collections.abc import Iterable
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
from wrenchid.logs.tabular.units import snake, split_unit, time_to_ns
from wrenchid.recording import (
    CANONICAL_STREAMS,
    Issue,
    ReadOptions,
    Recording,
    Source,
    finalize_series,
)

__all__ = ["DECK_PWM_FULL", "is_sysid_deck", "read_sysid_deck"]

IntArray = NDArray[np.int64]

DECK_PWM_FULL = 65535.0
"""The firmware's full motor command (``UINT16_MAX``): 100 % PWM duty."""

_SPEEDS = ("rpm1", "rpm2", "rpm3", "rpm4")
_RAW = {"v": "deck_voltage", "i": "supply_current", "p": "electrical_power"}


def _names(headers: Iterable[str]) -> dict[str, str]:
    """Lower-case column name (unit suffix dropped) -> header."""
    return {split_unit(h)[0].strip().lower(): h for h in headers}


def is_sysid_deck(headers: Iterable[str]) -> bool:
    """Whether the columns are a system-id deck export (``pwm``, ``rpm1..rpm4`` and
    ``weight[g]`` or ``thrust[N]``)."""
    names = _names(headers)
    return all(c in names for c in ("pwm", *_SPEEDS)) and ("weight" in names
                                                           or "thrust" in names)


def read_sysid_deck(table: Table, options: ReadOptions, fmt: str) -> Recording:
    """Read a system-id deck export.

    Streams: ``thrust`` (N, the whole vehicle), ``rotor_speed`` (rad/s, M1..M4),
    ``actuator_command`` (``pwm / 65535`` for each of the four motors, unit 1), ``voltage``
    (``vbat``); raw streams ``deck_voltage`` (V), ``supply_current`` (A, the whole vehicle),
    ``electrical_power`` (W) and any other numeric column under its own name.

    Raises:
        LogError: no time column and no ``sample_rate_hz``; unknown units.
    """
    b = Build(table.path, options, fmt, "bitcraze-sysid-deck")
    b.metadata.update(table.notes)
    b.issues.extend(table.issues)
    names = _names(table.headers)
    t_ns, t_ok = _deck_time(b, table, names.get("time"))
    table, t_ns, t_ok = one_clock(b, table, t_ns, t_ok)
    apply_overrides(b, table, t_ns, t_ok, lambda h: split_unit(h)[1])
    done = b.overridden
    force = names.get("weight") or names["thrust"]
    unit = split_unit(force)[1] or ("g" if force == names.get("weight") else "N")
    if "thrust" not in done:
        add_stream(b, table, t_ns, t_ok, "thrust", [Pick(force, "thrust", unit)], topic=force)
    if "rotor_speed" not in done:
        add_stream(b, table, t_ns, t_ok, "rotor_speed",
                   [Pick(names[c], f"w{i}", "rpm") for i, c in enumerate(_SPEEDS)],
                   topic=",".join(names[c] for c in _SPEEDS))
    if "actuator_command" not in done:
        _duty(b, table, t_ns, t_ok, names["pwm"])
    if "vbat" in names and "voltage" not in done:
        add_stream(b, table, t_ns, t_ok, "voltage", [Pick(names["vbat"], "voltage", "V")],
                   topic=names["vbat"])
    for key, h in names.items():
        if h not in table.numeric or h in b.header_stream or h == names.get("time"):
            continue
        stream = _RAW.get(key) or snake(key)
        while stream in b.streams or stream in CANONICAL_STREAMS:
            stream += "_"
        unit = split_unit(h)[1]
        s = add_stream(b, table, t_ns, t_ok, stream, [Pick(h, "value", unit)], topic=h)
        if s is not None:
            b.streams[stream] = replace(s, unit=unit or "1")
    b.metadata["pwm_full"] = DECK_PWM_FULL
    return finish_build(b, topic_table(b, table, t_ns, t_ok, "deck column"))


def _deck_time(b: Build, table: Table, time_hdr: str | None
               ) -> tuple[IntArray, NDArray[np.bool_]]:
    """The rows' stamps: the ``time[s]`` column, else ``sample_rate_hz``."""
    rate = b.options.sample_rate_hz
    if time_hdr is not None and time_hdr in table.raw_time:
        unit = split_unit(time_hdr)[1] or "s"
        t_ns, t_ok = time_to_ns(table.raw_time[time_hdr], unit,
                                f"{table.path}: column {time_hdr!r}")
        if rate is not None:
            b.issues.append(Issue("other", "", f"{table.path}: the file has its own time column "
                                  f"{time_hdr!r}; `sample_rate_hz` ({rate:g} Hz) is not used"))
        return t_ns, t_ok
    if rate is None:
        raise LogError(f"{table.path}: a Bitcraze system-id deck export without a time column "
                       "(one row per log period, whose length the file does not say): give "
                       "the rows' rate with `sample_rate_hz` (collect_data.py logs every 10 ms: "
                       "100 Hz)", param="sample_rate_hz")
    b.metadata["sample_rate_hz"] = rate
    return rows_at_rate(table, rate)


def _duty(b: Build, table: Table, t_ns: IntArray, t_ok: NDArray[np.bool_], header: str) -> None:
    """``actuator_command``: the PWM duty ``pwm / 65535`` of each of the four motors."""
    pwm = table.numeric[header]
    rows = t_ok & np.isfinite(pwm)
    if not rows.any():
        return
    duty = np.repeat((pwm[rows] / DECK_PWM_FULL)[:, None], len(_SPEEDS), axis=1)
    src = Source(header, b.layout, None, "none", "log", "1")
    s = finalize_series("actuator_command", t_ns[rows], duty, src, b.options, b.issues,
                        path=b.path)
    b.streams["actuator_command"] = replace(s, unit="1")
    b.header_stream[header] = "actuator_command"
