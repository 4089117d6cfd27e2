"""The canonical streams of an ArduPilot DataFlash log, from its decoded messages.

Used by :mod:`wrenchid.logs.dataflash` (which documents the streams); every extractor takes the
message name and the instance asked for (None: the default one) and returns the raw samples.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wrenchid.errors import LogError
from wrenchid.frames import (
    body_flu_to_frd,
    matrix_to_quat,
    rpy_to_matrix,
    world_enu_to_ned,
    world_quat_ros_to_ned,
)
from wrenchid.logs.tabular.table import check_rotor_speed
from wrenchid.logs.wire.dataflash import Records, Scan
from wrenchid.recording import (
    CANONICAL_STREAMS,
    Issue,
    ReadOptions,
    Series,
    Source,
    TopicSpec,
    finalize_series,
    resolve_candidates,
    stream_columns,
)

__all__ = ["DfLog", "build_streams"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

STAMP_LIMIT_US = int(10 * 365.25 * 86400 * 1e6)
"""TimeUS counts microseconds since boot; a stamp beyond ten years is a corrupt record."""

_MOTOR_FUNCTIONS = {**{33 + i: 1 + i for i in range(8)}, **{82 + i: 9 + i for i in range(4)}}
"""ArduPilot ``SERVOn_FUNCTION`` values of Motor1..8 (33..40) and Motor9..12 (82..85)."""
_ROTORS_BY_FRAME_CLASS = {1: 4, 2: 6, 3: 8, 4: 8, 5: 6, 7: 3, 12: 12, 14: 10}
"""``FRAME_CLASS`` quad, hexa, octa, octaquad, Y6, tri, dodecahexa, deca -> motor count."""
_RCOU_CHANNELS = 14
_EARTH_RADIUS_M = 6378100.0
"""ArduPilot's ``RADIUS_OF_EARTH``, behind its own local north/east distances."""
_PER_ROTOR = ("rotor_speed", "rotor_current", "actuator_command")
_INSTANCE_STAMP_TOL_US = 1000
"""Instances logged within this of each other in one pass share the first one's stamps."""


@dataclass
class DfLog:
    """A scanned DataFlash log and what the streams need from it.

    Attributes:
        path: the file.
        scan: the decoded messages.
        params: parameter values (first value of each ``PARM`` name).
        stamps: message name -> (n,) TimeUS (µs, int64); -1 where missing or implausible.
        instances: message name -> (n,) instance values, integers (messages with an instance
            field).
        firmware: the firmware string ('' when the log has none).
        n_rotors: the rotor count the vehicle file gives, if any.
    """

    path: Path
    scan: Scan
    params: dict[str, float]
    stamps: dict[str, IntArray]
    instances: dict[str, NDArray[np.integer[Any]]]
    firmware: str = ""
    n_rotors: int | None = None
    _rows: dict[tuple[str, int | None], IntArray] = field(default_factory=dict, repr=False)
    _instance_values: dict[str, list[int]] = field(default_factory=dict, repr=False)

    def rec(self, msg: str) -> Records:
        """The records of message ``msg``."""
        return self.scan.messages[msg]

    def instance_values(self, msg: str) -> list[int]:
        """The instances of a message, sorted ([] without an instance field)."""
        if msg not in self.instances:
            return []
        got = self._instance_values.get(msg)
        if got is None:
            v = self.instances[msg]
            if v.dtype.kind == "u" and v.dtype.itemsize <= 2:
                got = np.flatnonzero(np.bincount(v)).tolist()  # uint8 instance numbers
            else:
                got = np.unique(v).tolist()
            self._instance_values[msg] = got
        return list(got)

    def default_instance(self, msg: str) -> int | None:
        """The instance a stream uses unless told: the primary EKF core for EKF messages
        (``EK3_PRIMARY``/``EK2_PRIMARY``), else the lowest; None without instances."""
        have = self.instance_values(msg)
        if not have:
            return None
        key = "EK3_PRIMARY" if msg.startswith("XK") else "EK2_PRIMARY" if msg.startswith(
            "NK") else ""
        want = self.params.get(key)
        if want is not None and int(want) in have:
            return int(want)
        return have[0]

    def rows(self, msg: str, inst: int | None) -> IntArray:
        """Indices of the records of ``msg`` (instance ``inst``) with a usable stamp."""
        key = (msg, inst)
        got = self._rows.get(key)
        if got is None:
            ok = self.stamps[msg] >= 0
            if inst is not None and msg in self.instances:
                ok &= self.instances[msg] == inst
            got = np.flatnonzero(ok)
            self._rows[key] = got
        return got

    def topic(self, msg: str, inst: int | None) -> str:
        """The topic name of a message instance: ``IMU[1]``, or ``ATT``."""
        return msg if inst is None or msg not in self.instances else f"{msg}[{inst}]"


@dataclass
class _Extract:
    """Raw samples of one stream."""

    t_us: IntArray
    values: FloatArray
    topic: str
    msg: str
    field: str | None
    unit: str = ""
    columns: tuple[str, ...] | None = None
    spatial: bool = False
    used: tuple[str, ...] = ()


Extractor = Callable[[DfLog, str, "int | None", list[Issue]], "_Extract | None"]


def _need(log: DfLog, msg: str, topic: str, names: Sequence[str], stream: str) -> None:
    rec = log.rec(msg)
    missing = [n for n in names if not rec.has(n) or not rec.numeric(n)]
    if missing:
        raise LogError(f"{log.path}: --topic {stream}={topic}: {msg} has no numeric field "
                       f"{missing[0]}; fields: {', '.join(rec.mtype.columns)}")


def _columns(log: DfLog, msg: str, inst: int | None, names: Sequence[str], stream: str
             ) -> tuple[IntArray, FloatArray, str]:
    """Stamps, the named fields as columns, and the topic, of one instance."""
    if inst is None:
        inst = log.default_instance(msg)
    topic = log.topic(msg, inst)
    _need(log, msg, topic, names, stream)
    rows = log.rows(msg, inst)
    rec = log.rec(msg)
    vals = np.column_stack([rec.floats(n)[rows] for n in names]) if names else \
        np.empty((rows.size, 0))
    return log.stamps[msg][rows], vals, topic


# -------------------------------------------------------------------------------------------
# Extractors


def _imu(log: DfLog, msg: str, inst: int | None, issues: list[Issue]) -> _Extract | None:
    names = ("AccX", "AccY", "AccZ", "GyrX", "GyrY", "GyrZ")
    t, v, topic = _columns(log, msg, inst, names, "imu")
    return _Extract(t, v, topic, msg, ",".join(names), "m/s^2,rad/s", spatial=True,
                    used=(topic,))


def _quat(log: DfLog, msg: str, inst: int | None, issues: list[Issue]) -> _Extract | None:
    t, q, topic = _columns(log, msg, inst, ("Q1", "Q2", "Q3", "Q4"), "attitude")
    n = np.linalg.norm(q, axis=1)
    good = n > 1e-6
    q = np.where(good[:, None], q / np.where(good, n, 1.0)[:, None], np.nan)
    return _Extract(t, q, topic, msg, "Q1,Q2,Q3,Q4", "1", spatial=True, used=(topic,))


def _euler(log: DfLog, msg: str, inst: int | None, issues: list[Issue]) -> _Extract | None:
    """Roll, pitch, yaw (degrees, Z-Y-X) as a quaternion. ``ATT`` is the vehicle frame, which
    ``AHRS_TRIM_X/Y/Z`` rotates from the autopilot frame the IMU and the EKF log in
    (R_att = R_ekf R_trimᵀ); the trim is undone so that attitude and IMU share one body frame."""
    t, rpy, topic = _columns(log, msg, inst, ("Roll", "Pitch", "Yaw"), "attitude")
    trim = np.array([log.params.get(f"AHRS_TRIM_{a}", 0.0) for a in "XYZ"])
    trim = np.where(np.isfinite(trim), trim, 0.0)
    r = rpy_to_matrix(np.radians(rpy))
    if msg == "ATT" and np.any(trim != 0.0):
        r = r @ rpy_to_matrix(trim)
        issues.append(Issue("other", "attitude", f"attitude: {topic} rotated by AHRS_TRIM "
                            f"({', '.join(f'{np.degrees(x):.3f}' for x in trim)} degrees) into "
                            "the autopilot frame the IMU logs in"))
    q = matrix_to_quat(r) if rpy.size else np.empty((0, 4))
    return _Extract(t, q, topic, msg, "Roll,Pitch,Yaw", "deg", spatial=True, used=(topic,))


def _ekf_pos(log: DfLog, msg: str, inst: int | None, issues: list[Issue]) -> _Extract | None:
    t, v, topic = _columns(log, msg, inst, ("PN", "PE", "PD"), "position")
    return _Extract(t, v, topic, msg, "PN,PE,PD", "m", spatial=True, used=(topic,))


def _ekf_vel(log: DfLog, msg: str, inst: int | None, issues: list[Issue]) -> _Extract | None:
    t, v, topic = _columns(log, msg, inst, ("VN", "VE", "VD"), "velocity")
    return _Extract(t, v, topic, msg, "VN,VE,VD", "m/s", spatial=True, used=(topic,))


def lla_to_ned(lla: FloatArray) -> FloatArray:
    """North, east, down (m) of (lat°, lon°, alt m) rows about the first row.

    ArduPilot's own flat-earth distances (``Location::get_distance_NE``): a sphere of radius
    6378100 m, the east distance scaled by the cosine of the mean latitude of the two points.

    Args:
        lla: (n, 3) latitude, longitude (degrees), altitude (m, up).

    Returns:
        (n, 3) NED offsets from the first row (m).
    """
    if lla.shape[0] == 0:
        return np.empty((0, 3))
    lat0, lon0, alt0 = lla[0]
    dlat = np.radians(lla[:, 0] - lat0)
    dlon = np.radians((lla[:, 1] - lon0 + 180.0) % 360.0 - 180.0)
    north = dlat * _EARTH_RADIUS_M
    east = dlon * _EARTH_RADIUS_M * np.cos(np.radians(0.5 * (lla[:, 0] + lat0)))
    return np.column_stack([north, east, -(lla[:, 2] - alt0)])


def _llh(log: DfLog, msg: str, inst: int | None, issues: list[Issue]) -> _Extract | None:
    t, lla, topic = _columns(log, msg, inst, ("Lat", "Lng", "Alt"), "position")
    fix = np.isfinite(lla).all(axis=1) & ~((lla[:, 0] == 0) & (lla[:, 1] == 0))
    t, lla = t[fix], lla[fix]
    if not t.size:
        return None
    issues.append(Issue("other", "position", f"position: from {topic} latitude, longitude and "
                        f"altitude, in metres north/east/down of its first fix ({lla[0, 0]:.7f}°,"
                        f" {lla[0, 1]:.7f}°, {lla[0, 2]:.2f} m)"))
    return _Extract(t, lla_to_ned(lla), topic, msg, "Lat,Lng,Alt", "deg,m", spatial=True,
                    used=(topic,))


def motor_channels(log: DfLog) -> list[tuple[int, int]] | None:
    """(motor number, output channel) pairs in motor order from ``SERVOn_FUNCTION``; None when
    no parameter assigns a motor."""
    pairs = []
    for key, val in log.params.items():
        m = re.fullmatch(r"SERVO(\d+)_FUNCTION", key)
        if m and math.isfinite(val) and int(val) in _MOTOR_FUNCTIONS:
            pairs.append((_MOTOR_FUNCTIONS[int(val)], int(m.group(1))))
    return sorted(pairs) or None


def _rotor_count(log: DfLog, n_rotors: int | None) -> int:
    if n_rotors:
        return n_rotors
    fc = log.params.get("FRAME_CLASS")
    return _ROTORS_BY_FRAME_CLASS.get(int(fc), 4) if fc is not None and math.isfinite(fc) else 4


def _motor_order(log: DfLog, stream: str, have: Sequence[int], what: str,
                 issues: list[Issue]) -> list[tuple[int, int]]:
    """(motor number, channel) of the motors whose channel is in ``have``; without motor
    parameters, the first channels in order, with an Issue."""
    pairs = motor_channels(log)
    if pairs is None:
        n = _rotor_count(log, log.n_rotors)
        chans = sorted(have)[:n]
        issues.append(Issue("other", stream, f"{stream}: no SERVOn_FUNCTION parameter assigns "
                            f"a motor (33..40, 82..85); took {what} {_ranges(chans)} in channel "
                            "order as the motors"))
        return [(i + 1, c) for i, c in enumerate(chans)]
    missing = [c for _, c in pairs if c not in have]
    if missing:
        issues.append(Issue("other", stream, f"{stream}: motor channels {_ranges(missing)} have "
                            f"no {what}; those motors are left out"))
    return [(m, c) for m, c in pairs if c in have]


def _ranges(chans: Sequence[int]) -> str:
    return ",".join(map(str, chans))


def _stack(log: DfLog, msg: str, insts: Sequence[int], fld: str, stream: str,
           issues: list[Issue]) -> tuple[IntArray, FloatArray]:
    """One column per instance on the first instance's stamps (interpolated when the
    instances were not logged together)."""
    rec = log.rec(msg)
    rows = [log.rows(msg, i) for i in insts]
    ts = [log.stamps[msg][r] for r in rows]
    vs = [rec.floats(fld)[r] for r in rows]
    t0 = ts[0]
    together = all(t.size == t0.size and (t.size == 0 or int(np.max(np.abs(t - t0)))
                                          <= _INSTANCE_STAMP_TOL_US) for t in ts)
    if together:
        return t0, np.column_stack(vs)
    lo = max(int(t[0]) for t in ts if t.size) if all(t.size for t in ts) else 0
    hi = min(int(t[-1]) for t in ts if t.size) if all(t.size for t in ts) else -1
    keep = (t0 >= lo) & (t0 <= hi)
    tk = t0[keep]
    cols = [np.interp(tk.astype(float), t.astype(float), v) for t, v in zip(ts, vs, strict=True)]
    issues.append(Issue("other", stream, f"{stream}: the {msg} instances were not logged "
                        f"together; instances {_ranges(insts[1:])} are interpolated onto "
                        f"{log.topic(msg, insts[0])}'s stamps"))
    return tk, np.column_stack(cols) if cols else np.empty((tk.size, 0))


def _per_motor(log: DfLog, msg: str, inst: int | None, fld: str, stream: str, unit: str,
               issues: list[Issue]) -> _Extract | None:
    """A per-rotor stream from a multi-instance message (ESC instance i is output channel
    i+1), one column per motor in motor order; one column when ``inst`` is given."""
    have = log.instance_values(msg)
    if not have or inst is not None:
        t, v, topic = _columns(log, msg, inst, [fld], stream)
        return _Extract(t, v, topic, msg, fld, unit, used=(topic,))
    _need(log, msg, msg, [fld], stream)
    order = _motor_order(log, stream, [i + 1 for i in have], f"the {msg} instances for channels",
                         issues)
    insts = [c - 1 for _, c in order]
    if not insts:
        return None
    t, v = _stack(log, msg, insts, fld, stream, issues)
    return _Extract(t, v, msg, msg, fld, unit, used=tuple(log.topic(msg, i) for i in insts))


def _esc_speed(log: DfLog, msg: str, inst: int | None, issues: list[Issue]) -> _Extract | None:
    # RawRPM is the ESC's last report; RPM is slewed between reports (AP_ESC_Telem::get_rpm)
    fld = "RawRPM" if log.rec(msg).has("RawRPM") else "RPM"
    return _per_motor(log, msg, inst, fld, "rotor_speed", "rpm", issues)


def _esc_current(log: DfLog, msg: str, inst: int | None, issues: list[Issue]
                 ) -> _Extract | None:
    ex = _per_motor(log, msg, inst, "Curr", "rotor_current", "A", issues)
    if ex is None or (ex.values.size and not np.any(ex.values[np.isfinite(ex.values)] != 0)):
        return None
    return ex


def _rcou(log: DfLog, msg: str, inst: int | None, issues: list[Issue]) -> _Extract | None:
    rec = log.rec(msg)
    have = [c for c in range(1, _RCOU_CHANNELS + 1) if rec.has(f"C{c}")]
    order = _motor_order(log, "actuator_command", have, f"{msg} channels", issues)
    if not order:
        return None
    names = [f"C{c}" for _, c in order]
    t, v, topic = _columns(log, msg, inst, names, "actuator_command")
    return _Extract(t, v, topic, msg, ",".join(names), "us", used=(topic,))


def _volt(log: DfLog, msg: str, inst: int | None, issues: list[Issue]) -> _Extract | None:
    t, v, topic = _columns(log, msg, inst, ("Volt",), "voltage")
    return _Extract(t, v, topic, msg, "Volt", "V", used=(topic,))


def _hover(log: DfLog, msg: str, inst: int | None, issues: list[Issue]) -> _Extract | None:
    t, v, topic = _columns(log, msg, inst, ("ThH",), "hover_throttle")
    return _Extract(t, v, topic, msg, "ThH", "1", columns=("value",), used=(topic,))


def _throttle(log: DfLog, msg: str, inst: int | None, issues: list[Issue]) -> _Extract | None:
    t, v, topic = _columns(log, msg, inst, ("ThO",), "throttle_out")
    return _Extract(t, v, topic, msg, "ThO", "1", columns=("value",), used=(topic,))


# -------------------------------------------------------------------------------------------
# Choosing the messages


_CANDIDATES: dict[str, list[tuple[str, Extractor]]] = {
    "imu": [("IMU", _imu)],
    "attitude": [("XKQ", _quat), ("NKQ", _quat), ("ATT", _euler)],
    "position": [("XKF1", _ekf_pos), ("NKF1", _ekf_pos), ("POS", _llh)],
    "velocity": [("XKF1", _ekf_vel), ("NKF1", _ekf_vel)],
    "rotor_speed": [("ESC", _esc_speed)],
    "rotor_current": [("ESC", _esc_current)],
    "actuator_command": [("RCOU", _rcou)],
    "voltage": [("BAT", _volt), ("CURR", _volt)],
    "hover_throttle": [("CTUN", _hover)],
    "throttle_out": [("CTUN", _throttle)],
}
"""Stream -> messages that provide it, best first (EKF3 before EKF2)."""


def _priority(log: DfLog, cands: Sequence[tuple[str, Extractor]], k: int) -> int:
    """Priority of candidate ``k``: the earlier the higher, the EKF that ``AHRS_EKF_TYPE``
    names (3 when absent) before the other."""
    p = len(cands) - k
    if log.params.get("AHRS_EKF_TYPE") == 2:
        p += {"XK": -1, "NK": 1}.get(cands[k][0][:2], 0)
    return p


def _resolve(log: DfLog, text: str, stream: str) -> tuple[str, int | None]:
    """Message and instance of a ``--topic`` target: ``IMU``, ``IMU[1]``."""
    m = re.fullmatch(r"(.+?)(?:\[(\d+)\])?", text.strip())
    msg, idx = (m.group(1), m.group(2)) if m else (text, None)
    if msg not in log.scan.messages:
        names = ", ".join(sorted(log.scan.messages)) or "none"
        raise LogError(f"{log.path}: --topic {stream}={text}: no message {msg!r} in the log; "
                       f"messages: {names}")
    if not np.any(log.stamps[msg] >= 0):
        raise LogError(f"{log.path}: --topic {stream}={text}: {msg} has no usable TimeUS stamp")
    if idx is None:
        return msg, None
    have = log.instance_values(msg)
    if not have:
        raise LogError(f"{log.path}: --topic {stream}={text}: {msg} has no instance field; "
                       f"name it as {msg}")
    if int(idx) not in have:
        raise LogError(f"{log.path}: --topic {stream}={text}: {msg} has no instance {idx}; "
                       f"instances: {_ranges(have)}")
    return msg, int(idx)


def unit_label(rec: Records, column: str) -> str:
    """The unit of a decoded field, from FMTU: the UNIT label with the MULT prefix when the
    format does not scale the field itself ('' unknown)."""
    mt = rec.mtype
    if mt.units is None:
        return ""
    i = mt.columns.index(column)
    label = mt.units[i]
    mult = mt.mults[i] if mt.mults is not None else None
    if not label or mult is None or mult == 1.0 or mt.format[i] in "cCeEL":
        return label
    prefix = {1e-1: "d", 1e-2: "c", 1e-3: "m", 1e-6: "µ", 1e-9: "n"}.get(mult)
    return f"{prefix}{label}" if prefix else f"{mult:g} {label}"


def _field_extract(log: DfLog, stream: str, msg: str, inst: int | None, spec: TopicSpec,
                   issues: list[Issue]) -> _Extract | None:
    rec = log.rec(msg)
    fld = spec.field_text or ""
    if len(spec.field) != 1 or not isinstance(spec.field[0], str) or not rec.has(fld):
        raise LogError(f"{log.path}: --topic {stream}={spec.text}: {msg} has no field {fld!r} "
                       f"(DataFlash fields are plain names); fields: "
                       f"{', '.join(rec.mtype.columns)}")
    if not rec.numeric(fld):
        raise LogError(f"{log.path}: --topic {stream}={spec.text}: {msg}.{fld} is text, "
                       "not a number")
    unit = unit_label(rec, fld)
    if stream == "rotor_speed":
        low = fld.lower()
        unit = "erpm" if "erpm" in low else "rpm" if "rpm" in low else "rad/s"
    if stream in _PER_ROTOR:
        return _per_motor(log, msg, inst, fld, stream, unit, issues)
    t, v, topic = _columns(log, msg, inst, [fld], stream)
    if stream in CANONICAL_STREAMS:
        want = len(stream_columns(stream, v.shape[1]))
        if want != v.shape[1]:
            raise LogError(f"{log.path}: --topic {stream}={spec.text}: the stream needs {want} "
                           f"columns, the field gives {v.shape[1]}")
        cols = None
    else:
        cols = ("value",) if v.shape[1] == 1 else tuple(f"value{i}" for i in range(v.shape[1]))
    return _Extract(t, v, topic, msg, fld, unit, columns=cols, used=(topic,))


def _whole(log: DfLog, stream: str, msg: str, inst: int | None) -> _Extract:
    """Every numeric scalar field of a message as a raw stream."""
    rec = log.rec(msg)
    mt = rec.mtype
    names = [c for c, ch in zip(mt.columns, mt.format, strict=True)
             if ch not in "nNZa" and c not in ("TimeUS", mt.instance_field)]
    t, v, topic = _columns(log, msg, inst, names, stream)
    return _Extract(t, v, topic, msg, None, "", columns=tuple(names), used=(topic,))


def _override(log: DfLog, stream: str, spec: TopicSpec, options: ReadOptions,
              issues: list[Issue]) -> tuple[Series | None, tuple[str, ...]]:
    msg, inst = _resolve(log, spec.topic, stream)
    if spec.field:
        ex = _field_extract(log, stream, msg, inst, spec, issues)
    else:
        fn = dict(_CANDIDATES.get(stream, [])).get(msg)
        if fn is not None:
            ex = fn(log, msg, inst, issues)
        elif stream in CANONICAL_STREAMS:
            raise LogError(f"{log.path}: --topic {stream}={spec.text}: name a field for this "
                           f"stream, e.g. {stream}={spec.topic}:FIELD; fields: "
                           f"{', '.join(log.rec(msg).mtype.columns)}")
        else:
            ex = _whole(log, stream, msg, inst)
    if ex is None or ex.t_us.size == 0:
        issues.append(Issue("other", stream, f"--topic {stream}={spec.text}: no usable samples"))
        return None, ()
    return _finish(log, stream, ex, options, issues), ex.used


def _finish(log: DfLog, stream: str, ex: _Extract, options: ReadOptions,
            issues: list[Issue]) -> Series | None:
    v = ex.values
    frame = "ned" if ex.spatial else "none"
    if ex.spatial and options.frame == "ros":
        frame = "ros"
        if stream == "attitude":
            v = world_quat_ros_to_ned(v)
        elif stream == "imu":
            v = np.hstack([body_flu_to_frd(v[:, :3]), body_flu_to_frd(v[:, 3:6])])
        elif stream in ("position", "velocity"):
            v = world_enu_to_ned(v)
    src = Source(topic=ex.topic, msgtype=ex.msg, field=ex.field,
                 frame=frame,  # type: ignore[arg-type]
                 stamp="log", unit=ex.unit)
    if v.size and np.isnan(v).all() and stream not in options.topics:
        issues.append(Issue("nonfinite", stream, f"{stream} ({ex.topic}): every sample is NaN; "
                            "no stream"))
        return None
    opts = options
    poles = log.params.get("SERVO_BLH_POLES", 0.0)
    if ex.unit == "erpm" and not options.pole_pairs and math.isfinite(poles) and poles >= 2:
        opts = replace(options, pole_pairs=int(poles) // 2)
        issues.append(Issue("other", stream, f"{stream} ({ex.topic}): electrical RPM divided by "
                            f"{int(poles) // 2} pole pairs (SERVO_BLH_POLES {int(poles)})"))
    s = finalize_series(stream, ex.t_us * 1000, v, src, opts, issues, path=log.path,
                        columns=ex.columns)
    if stream == "rotor_speed":
        check_rotor_speed(s, issues)
    else:
        s = replace(s, unit={"us": "µs"}.get(ex.unit, ex.unit))
    return s


def build_streams(log: DfLog, options: ReadOptions, issues: list[Issue]
                  ) -> tuple[dict[str, Series], dict[str, str], dict[str, tuple[str, ...]]]:
    """The streams of a log: the ``--topic`` overrides, then the best message of each stream.

    Returns:
        ``(streams, stream_of_topic, ambiguous)``.
    """
    streams: dict[str, Series] = {}
    stream_of_topic: dict[str, str] = {}
    for stream, spec in options.topics.items():
        s, used = _override(log, stream, spec, options, issues)
        if s is not None:
            streams[stream] = s
            for u in used:
                stream_of_topic.setdefault(u, stream)
    candidates = {stream: [(m, _priority(log, cands, k)) for k, (m, _) in enumerate(cands)
                           if m in log.scan.messages and np.any(log.stamps[m] >= 0)]
                  for stream, cands in _CANDIDATES.items()}
    chosen, ambiguous = resolve_candidates(candidates, options.topics)
    for stream, first in chosen.items():
        if not options.wants(stream):
            continue
        order = [first] + [m for m, _ in sorted(candidates[stream], key=lambda c: -c[1])
                           if m != first]
        for msg in order:
            try:
                ex = dict(_CANDIDATES[stream])[msg](log, msg, None, issues)
            except LogError:  # a message of that name without the fields
                issues.append(Issue("other", stream, f"{stream}: {msg} lacks the fields the "
                                    "stream needs; skipped"))
                continue
            if ex is None or ex.t_us.size == 0:
                continue
            s = _finish(log, stream, ex, options, issues)
            if s is not None:
                streams[stream] = s
                for u in ex.used:
                    stream_of_topic.setdefault(u, stream)
                break
    return streams, stream_of_topic, ambiguous
