"""The shared core of the tabular readers (CSV and Parquet): units, column names and layouts.

A tabular log is a set of named numeric columns of equal length. The container readers
(:mod:`wrenchid.logs.csv`, :mod:`wrenchid.logs.parquet`) decode the file into a
:class:`~wrenchid.logs.tabular.table.Table`; :func:`read_table` recognises the layout and
turns the columns into canonical streams:

* the **wrenchid layout** (:mod:`~wrenchid.logs.tabular.wrenchid_layout`): a time column (``t``
  in s, ``t_ns``, ``t_us``, ``t_ms`` or ``t[unit]``) and columns ``<stream>.<column>[unit]``
  (``imu.accel_x``, ``rotor_speed.w0[rpm]``, ``thrust[gf]``); NED/FRD unless ``frame="ros"``;
* **thrust-stand exports** (:mod:`~wrenchid.logs.tabular.stand`; RCbenchmark / Tyto, and the
  plain 5-column sweep files): columns ``Name (unit)`` such as ``Thrust (gf)``,
  ``Torque (N·m)``, ``ESC signal (µs)``;
* the **nanodrone-sysid-benchmark** layout (:mod:`~wrenchid.logs.tabular.nanodrone`;
  Crazyflie 2.1 Brushless, 100 Hz, ENU/FLU);
* the **Bitcraze system-id deck** export (:mod:`~wrenchid.logs.tabular.sysid_deck`; a whole
  Crazyflie on a one-axis load cell: ``weight[g]``, ``pwm``, ``rpm1..rpm4``; rows without a
  time column at ``sample_rate_hz``).

A table without a time column whose layout needs one (the wrenchid layout, the deck) is read
at ``ReadOptions.sample_rate_hz`` when given; without it the reader says so in one line.

Units are converted on reading (:mod:`~wrenchid.logs.tabular.units`); the shared conversions of
rotor speeds (RPM, electrical RPM) stay in :func:`wrenchid.recording.finalize_series`.
"""

from __future__ import annotations

from wrenchid.errors import LogError
from wrenchid.logs.tabular.nanodrone import is_nanodrone, read_nanodrone
from wrenchid.logs.tabular.stand import is_stand_header, read_stand
from wrenchid.logs.tabular.sysid_deck import is_sysid_deck, read_sysid_deck
from wrenchid.logs.tabular.table import Table
from wrenchid.logs.tabular.wrenchid_layout import finish_wrenchid, read_wrenchid, time_column
from wrenchid.recording import ReadOptions, Recording

__all__ = ["read_table"]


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
    if is_sysid_deck(table.headers):
        return read_sysid_deck(table, options, fmt)
    if is_stand_header(table.headers) and _time_column_safe(table) is None:
        return read_stand(table, options)
    return finish_wrenchid(read_wrenchid(table, options, fmt))


def _time_column_safe(table: Table) -> tuple[str, str] | None:
    try:
        return time_column(table)
    except LogError:
        return None
