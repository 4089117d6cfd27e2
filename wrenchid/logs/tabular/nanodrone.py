"""The nanodrone-sysid-benchmark layout (Crazyflie 2.1 Brushless, idsia-robotics, 100 Hz,
world ENU, body FLU, SI units)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from wrenchid.frames import body_flu_to_frd, quat_conjugate, quat_rotate, world_enu_to_ned
from wrenchid.logs.tabular.table import (
    Build,
    Pick,
    Table,
    add_stream,
    apply_overrides,
    finish_build,
    one_clock,
    topic_table,
)
from wrenchid.logs.tabular.units import time_to_ns
from wrenchid.recording import (
    CANONICAL_STREAMS,
    Issue,
    ReadOptions,
    Recording,
    Series,
    Source,
    finalize_series,
    stream_columns,
)

__all__ = ["NANODRONE_POLE_PAIRS", "is_nanodrone", "read_nanodrone"]

IntArray = NDArray[np.int64]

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
    b = Build(table.path, options, fmt, "nanodrone-sysid-benchmark")
    b.metadata.update(table.notes)
    b.issues.extend(table.issues)
    t_ns, t_ok = time_to_ns(table.raw_time["t"], "s", f"{table.path}: column 't'")
    table, t_ns, t_ok = one_clock(b, table, t_ns, t_ok)
    frame = b.frame_of("ros")
    apply_overrides(b, table, t_ns, t_ok, lambda h: "", frame_default="ros")
    done = b.overridden
    num = table.numeric

    def add(stream: str, cols: Sequence[str], unit: str = "",
            opts: ReadOptions | None = None) -> Series | None:
        if stream in done or not all(c in num for c in cols):
            return None
        picks = [Pick(c, k, unit) for c, k in zip(cols, stream_columns(stream, len(cols))
                                                  if stream in CANONICAL_STREAMS else
                                                  tuple(cols), strict=True)]
        return add_stream(b, table, t_ns, t_ok, stream, picks, topic=",".join(cols),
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
    return finish_build(b, topic_table(b, table, t_ns, t_ok, "column"))


def _nanodrone_imu(b: Build, table: Table, t_ns: IntArray, t_ok: NDArray[np.bool_],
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
