"""PX4 ULog logs, read through pyulog.

ULog data are already in the paper's frames (world NED, body FRD; ``vehicle_attitude.q`` is
(w, x, y, z) body FRD -> NED) and SI units, so they are taken as they are unless
``frame="ros"`` forces a REP-103 conversion. Stamps are ``timestamp_sample`` where a message has
it, else ``timestamp`` (µs since boot), converted to ns. When a GPS message
(``vehicle_gps_position``, else ``sensor_gps``) has a UTC time, every stamp is moved onto UTC
by the median ``time_utc_usec − timestamp`` (``metadata["clock"] == "utc"``, the offset in
``metadata["utc_offset_ns"]``); otherwise stamps stay on the boot clock (``"boot"``), unless they
are absolute already (after 2000, as in PX4 SITL logs: ``"utc"`` without an offset).

Canonical streams and their messages (instance 0 unless chosen with ``topics``):

=================  ==========================================================================
imu                ``sensor_combined`` (``accelerometer_m_s2``, ``gyro_rad``); else
                   ``vehicle_angular_velocity`` with ``vehicle_acceleration`` interpolated
attitude           ``vehicle_attitude.q``; else ``vehicle_odometry.q``
position/velocity  ``vehicle_local_position`` (x y z, vx vy vz); else ``vehicle_odometry``
rotor_speed        ``esc_status`` ``esc[i].esc_rpm`` (mechanical RPM: PX4 divides DShot eRPM
                   by ``MOT_POLE_COUNT``/2), the ESCs whose ``actuator_function`` is a motor
rotor_current      ``esc_status`` ``esc[i].esc_current`` (when not zero throughout)
actuator_command   ``actuator_motors.control`` (normalised); else ``actuator_outputs``
                   normalised with the log's PWM/DShot limits
esc_signal         ``actuator_outputs`` motor channels in µs, for PWM outputs
voltage            ``battery_status.voltage_v``
landed (raw)       ``vehicle_land_detected`` (landed, maybe_landed, ground_contact as 0/1)
hover_throttle     ``hover_thrust_estimate.hover_thrust`` (raw; valid samples, unit ``1``)
=================  ==========================================================================

Multi-instance messages are named ``name`` (instance 0) and ``name.N`` (instance N).
"""

from __future__ import annotations

import contextlib
import io
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pyulog import ULog

from wrenchid.errors import LogError
from wrenchid.frames import (
    body_flu_to_frd,
    quat_rotate,
    world_enu_to_ned,
    world_quat_ros_to_ned,
)
from wrenchid.logs.tabular.table import check_rotor_speed
from wrenchid.logs.ulog_meta import file_issues, utc_offset_ns
from wrenchid.logs.ulog_meta import metadata as log_metadata
from wrenchid.recording import (
    CANONICAL_STREAMS,
    EPOCH_2000_NS,
    Issue,
    ReadOptions,
    Recording,
    Series,
    Source,
    TopicInfo,
    TopicSpec,
    count_gaps,
    finalize_series,
    median_rate,
    resolve_candidates,
    stream_columns,
)

__all__ = ["read"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

_MOTOR_FUNCTION_FIRST = 101
"""PX4 ``OUTPUT_FUNCTION_MOTOR1``; motors are 101..112."""
_MOTOR_FUNCTION_LAST = 112
_ESC_CONNECTION_DSHOT = 5
_ROTORS_BY_MAV_TYPE = {2: 4, 13: 6, 14: 8, 15: 3}
"""MAV_TYPE quadrotor, hexarotor, octorotor, tricopter -> rotor count."""


class _WatchedFile(io.BufferedReader):
    """A file that remembers where a read came back short (a message cut by truncation)."""

    short_read_at: int | None = None
    after_header: bool = False

    def read(self, size: int | None = -1, /) -> bytes:
        data = super().read(size)
        want = -1 if size is None else size
        # a clean end of file is an empty read of the next 3-byte message header; a short
        # read, or an empty read of the payload right after a header, is a cut message
        cut = 0 < len(data) < want or (len(data) == 0 and want > 0 and self.after_header)
        if cut and self.short_read_at is None:
            self.short_read_at = self.tell() - len(data)
        self.after_header = want == 3 and len(data) == 3
        return data


@dataclass
class _Log:
    """A parsed ULog and what the parser noticed."""

    path: Path
    ulog: Any
    printed: list[str]
    truncated_at: int | None
    size: int
    topics: dict[str, Any] = field(default_factory=dict)
    pole_pairs: int = 0
    n_rotors: int | None = None


def _load(path: Path) -> _Log:
    try:
        size = path.stat().st_size
    except OSError as err:
        raise LogError(f"{path}: cannot read ({err.strerror})") from None
    if size == 0:
        raise LogError(f"{path}: the file is empty")
    out = io.StringIO()
    raw = io.FileIO(path, "rb")
    fh = _WatchedFile(raw)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
            ulog = ULog(fh)
    except Exception as err:  # pyulog raises ULogException, struct/Index/Key errors
        msg = str(err) or type(err).__name__
        raise LogError(f"{path}: not a readable PX4 ULog ({msg})") from None
    finally:
        fh.close()
    printed = [ln.strip() for ln in out.getvalue().splitlines() if ln.strip()]
    log = _Log(path, ulog, printed, fh.short_read_at, size)
    for d in ulog.data_list:
        name = d.name if d.multi_id == 0 else f"{d.name}.{d.multi_id}"
        log.topics[name] = d
    return log


def _stamps_us(d: Any) -> tuple[NDArray[np.int64], str]:
    """Sample stamps (µs) of a message and which field they came from."""
    ts = np.asarray(d.data["timestamp"], dtype=np.int64)
    if "timestamp_sample" in d.data:
        tsamp = np.asarray(d.data["timestamp_sample"], dtype=np.int64)
        return np.where(tsamp > 0, tsamp, ts), "timestamp_sample"
    return ts, "timestamp"


def _fields(d: Any) -> list[str]:
    return [k for k in d.data if not re.search(r"(^|\.)_padding", k)]


def _field_summary(d: Any) -> str:
    names = dict.fromkeys(re.sub(r"\[\d+\]", "[i]", k) for k in _fields(d))
    return ", ".join(names)


@dataclass
class _Extract:
    """Raw samples of one stream from one message."""

    t_us: NDArray[np.int64]
    values: FloatArray
    field: str | None
    unit: str = ""
    columns: tuple[str, ...] | None = None
    spatial: bool = False
    stamp: str = "timestamp"


def _need(log: _Log, d: Any, topic: str, names: Sequence[str], stream: str) -> None:
    missing = [n for n in names if n not in d.data]
    if missing:
        raise LogError(f"{log.path}: `topics` {stream}={topic}: the message has no field "
                       f"{missing[0]}; fields: {_field_summary(d)}", param="topics")


def _cols(d: Any, names: Sequence[str]) -> FloatArray:
    return np.column_stack([np.asarray(d.data[n], dtype=np.float64) for n in names])


def _vec(base: str, n: int = 3) -> list[str]:
    return [f"{base}[{i}]" for i in range(n)]


# -------------------------------------------------------------------------------------------
# Extractors: (log, data, topic) -> _Extract or None


def _imu(log: _Log, d: Any, topic: str, issues: list[Issue]) -> _Extract | None:
    if d.name == "vehicle_angular_velocity":
        acc = _instance(log, "vehicle_acceleration")
        _need(log, d, topic, _vec("xyz"), "imu")
        if acc is None:
            raise LogError(f"{log.path}: `topics` imu={topic}: the log has no "
                           "vehicle_acceleration to pair with the angular velocity", param="topics")
        t_g, stamp = _stamps_us(d)
        t_a, _ = _stamps_us(acc)
        order = np.argsort(t_a, kind="stable")
        a = _cols(acc, _vec("xyz"))[order]
        ta = t_a[order].astype(np.float64)
        inside = (t_g >= ta[0]) & (t_g <= ta[-1])
        t_g = t_g[inside]
        acc_i = np.column_stack([np.interp(t_g.astype(np.float64), ta, a[:, j])
                                 for j in range(3)])
        gyro = _cols(d, _vec("xyz"))[inside]
        issues.append(Issue("other", "imu", f"imu: angular rate from {topic}, specific force "
                            "from vehicle_acceleration interpolated onto its stamps"))
        return _Extract(t_g, np.hstack([acc_i, gyro]), "vehicle_acceleration.xyz + xyz",
                        "m/s^2,rad/s", spatial=True, stamp=stamp)
    names = [*_vec("accelerometer_m_s2"), *_vec("gyro_rad")]
    _need(log, d, topic, names, "imu")
    t, stamp = _stamps_us(d)
    return _Extract(t, _cols(d, names), "accelerometer_m_s2, gyro_rad", "m/s^2,rad/s",
                    spatial=True, stamp=stamp)


def _attitude(log: _Log, d: Any, topic: str, issues: list[Issue]) -> _Extract | None:
    _need(log, d, topic, _vec("q", 4), "attitude")
    t, stamp = _stamps_us(d)
    q = _cols(d, _vec("q", 4))
    n = np.linalg.norm(q, axis=1)
    q = np.where((n > 1e-6)[:, None], q / np.where(n > 1e-6, n, 1.0)[:, None], np.nan)
    return _Extract(t, q, "q", "1", spatial=True, stamp=stamp)


def _odometry_frames(d: Any) -> tuple[str, str, str]:
    """Field names of position, velocity, and the velocity frame kind ('world'/'body'/'?')."""
    if "position[0]" in d.data:
        pos, vel = "position", "velocity"
        vf = int(np.median(d.data["velocity_frame"])) if "velocity_frame" in d.data else 1
        kind = {1: "world", 2: "world", 3: "body"}.get(vf, "?")
    else:
        pos, vel = "x", "vx"
        vf = int(np.median(d.data["velocity_frame"])) if "velocity_frame" in d.data else 0
        kind = {0: "world", 1: "world", 3: "body"}.get(vf, "?")
    return pos, vel, kind


def _position(log: _Log, d: Any, topic: str, issues: list[Issue]) -> _Extract | None:
    if d.name == "vehicle_odometry":
        pos, _, _ = _odometry_frames(d)
        names = _vec(pos) if pos == "position" else ["x", "y", "z"]
    else:
        names = ["x", "y", "z"]
    _need(log, d, topic, names, "position")
    t, stamp = _stamps_us(d)
    ok = _valid_rows(d, ("xy_valid", "z_valid"), topic, "position", issues)
    if not ok.any():
        return None
    return _Extract(t[ok], _cols(d, names)[ok], ",".join(names), "m", spatial=True, stamp=stamp)


def _velocity(log: _Log, d: Any, topic: str, issues: list[Issue]) -> _Extract | None:
    t, stamp = _stamps_us(d)
    if d.name == "vehicle_odometry":
        _, vel, kind = _odometry_frames(d)
        names = _vec(vel) if vel == "velocity" else ["vx", "vy", "vz"]
        _need(log, d, topic, names, "velocity")
        v = _cols(d, names)
        if kind == "body":
            v = quat_rotate(_cols(d, _vec("q", 4)), v)
        elif kind == "?":
            issues.append(Issue("unsupported", "velocity", f"velocity ({topic}): unknown "
                                "velocity_frame; velocity not read from it"))
            return None
        return _Extract(t, v, ",".join(names), "m/s", spatial=True, stamp=stamp)
    names = ["vx", "vy", "vz"]
    _need(log, d, topic, names, "velocity")
    ok = _valid_rows(d, ("v_xy_valid", "v_z_valid"), topic, "velocity", issues)
    if not ok.any():
        return None
    return _Extract(t[ok], _cols(d, names)[ok], "vx,vy,vz", "m/s", spatial=True, stamp=stamp)


def _valid_rows(d: Any, flags: Sequence[str], topic: str, stream: str,
                issues: list[Issue]) -> NDArray[np.bool_]:
    """Rows the estimator does not flag invalid (``xy_valid``, ``z_valid``...); the others are
    dropped with one Issue."""
    n = len(d.data["timestamp"])
    if not all(f in d.data for f in flags):
        return np.ones(n, dtype=bool)
    ok: NDArray[np.bool_] = np.asarray(
        np.all(np.column_stack([np.asarray(d.data[f]) != 0 for f in flags]), axis=1), dtype=bool)
    if not ok.all():
        what = "all" if not ok.any() else f"{int((~ok).sum())} of {n}"
        issues.append(Issue("other", stream, f"{stream} ({topic}): {what} samples are flagged "
                            f"invalid by the estimator ({', '.join(dict.fromkeys(flags))}); "
                            "dropped"))
    return ok


def _esc_motor_slots(log: _Log, d: Any, issues: list[Issue]) -> list[int]:
    slots = sorted({int(m.group(1)) for k in d.data
                    if (m := re.match(r"esc\[(\d+)\]\.esc_rpm$", k))})
    if not slots:
        return []
    funcs: dict[int, int] = {}
    for i in slots:
        key = f"esc[{i}].actuator_function"
        if key in d.data:
            f = np.asarray(d.data[key], dtype=np.int64)
            f = f[f != 0]
            if f.size:
                vals, counts = np.unique(f, return_counts=True)
                funcs[i] = int(vals[np.argmax(counts)])
    motors = {i: f for i, f in funcs.items() if _MOTOR_FUNCTION_FIRST <= f <= _MOTOR_FUNCTION_LAST}
    if motors:
        return sorted(motors, key=lambda i: motors[i])
    count = int(np.max(d.data["esc_count"])) if "esc_count" in d.data else len(slots)
    return slots[:count]


def _rotor_speed(log: _Log, d: Any, topic: str, issues: list[Issue]) -> _Extract | None:
    _need(log, d, topic, ["esc_count"], "rotor_speed")
    slots = _esc_motor_slots(log, d, issues)
    if not slots:
        n = len(d.data["timestamp"])
        issues.append(Issue("other", "rotor_speed",
                            f"{topic}: present but reports no ESCs (esc_count = 0 in all {n} "
                            "messages); no rotor_speed"))
        return None
    t, stamp = _stamps_us(d)
    rpm = _cols(d, [f"esc[{i}].esc_rpm" for i in slots])
    params = log.ulog.initial_parameters
    pole_count = params.get("MOT_POLE_COUNT")
    conn = int(np.median(d.data["esc_connectiontype"])) if "esc_connectiontype" in d.data else -1
    pp = log.pole_pairs
    if conn == _ESC_CONNECTION_DSHOT and pole_count and pp and 2 * pp != int(pole_count):
        rpm = rpm * (int(pole_count) / 2.0) / pp
        issues.append(Issue("other", "rotor_speed",
                            f"{topic}: PX4 converted the DShot eRPM with MOT_POLE_COUNT = "
                            f"{int(pole_count)}, the vehicle file says {pp} pole pairs; "
                            "rescaled to the vehicle file's"))
    return _Extract(t, rpm, "esc[" + ",".join(map(str, slots)) + "].esc_rpm", "rpm",
                    stamp=stamp)


def _rotor_current(log: _Log, d: Any, topic: str, issues: list[Issue]) -> _Extract | None:
    slots = _esc_motor_slots(log, d, [])
    keys = [f"esc[{i}].esc_current" for i in slots]
    if not slots or not all(k in d.data for k in keys):
        return None
    cur = _cols(d, keys)
    if not np.any(cur != 0):
        return None
    t, stamp = _stamps_us(d)
    return _Extract(t, cur, "esc[" + ",".join(map(str, slots)) + "].esc_current", "A",
                    stamp=stamp)


def _rotor_count(log: _Log, options_n: int | None) -> int | None:
    params = log.ulog.initial_parameters
    if options_n:
        return options_n
    if params.get("CA_ROTOR_COUNT"):
        return int(params["CA_ROTOR_COUNT"])
    mt = params.get("MAV_TYPE")
    return _ROTORS_BY_MAV_TYPE.get(int(mt)) if mt is not None else None


def _actuator_motors(log: _Log, d: Any, topic: str, issues: list[Issue]) -> _Extract | None:
    keys = sorted((k for k in d.data if re.fullmatch(r"control\[\d+\]", k)),
                  key=lambda k: int(k[8:-1]))
    if not keys:
        raise LogError(f"{log.path}: `topics` actuator_command={topic}: the message has no "
                       f"control[i] fields; fields: {_field_summary(d)}", param="topics")
    vals = _cols(d, keys)
    n = log.n_rotors
    if n is None:
        used = ~np.isnan(vals).all(axis=0)
        n = int(np.flatnonzero(used)[-1]) + 1 if used.any() else 0
    if n == 0:
        return None
    t, stamp = _stamps_us(d)
    return _Extract(t, vals[:, :n], f"control[0..{n - 1}]", "1", stamp=stamp)


def _output_channels(log: _Log, d: Any) -> list[int]:
    params = log.ulog.initial_parameters
    funcs = {}
    for k, v in params.items():
        m = re.fullmatch(r"PWM_MAIN_FUNC(\d+)", k)
        if m and _MOTOR_FUNCTION_FIRST <= int(v) <= _MOTOR_FUNCTION_LAST:
            funcs[int(m.group(1)) - 1] = int(v)
    if funcs and d.multi_id == 0:
        return sorted(funcs, key=lambda i: funcs[i])
    keys = sorted((k for k in d.data if re.fullmatch(r"output\[\d+\]", k)),
                  key=lambda k: int(k[7:-1]))
    n = log.n_rotors
    if n:
        return list(range(min(n, len(keys))))
    return [i for i, k in enumerate(keys) if np.any(np.asarray(d.data[k]) != 0)]


def _pwm_limits(log: _Log, ch: int) -> tuple[float, float, bool]:
    """(min, max) µs of output channel ``ch`` (0-based) from the log's parameters."""
    p = log.ulog.initial_parameters
    for lo_key, hi_key in ((f"PWM_MAIN_MIN{ch + 1}", f"PWM_MAIN_MAX{ch + 1}"),
                           ("PWM_MAIN_MIN", "PWM_MAIN_MAX"), ("PWM_MIN", "PWM_MAX")):
        lo, hi = p.get(lo_key), p.get(hi_key)
        if lo is not None and hi is not None and lo >= 0 and hi > lo:
            return float(lo), float(hi), True
    return 1000.0, 2000.0, False


def _outputs(log: _Log, d: Any, topic: str, issues: list[Issue], *, as_pulse: bool
             ) -> _Extract | None:
    chans = _output_channels(log, d)
    if not chans:
        return None
    vals = _cols(d, [f"output[{i}]" for i in chans])
    t, stamp = _stamps_us(d)
    params = log.ulog.initial_parameters
    hi = float(np.nanmax(vals)) if vals.size else 0.0
    dshot = bool(params.get("DSHOT_CONFIG", 0)) and hi <= 1999.0 and hi > 2.0
    pwm = not dshot and hi > 2.0
    field_text = "output[" + ",".join(map(str, chans)) + "]"
    if as_pulse:
        if not pwm:
            return None
        return _Extract(t, vals, field_text, "us", stamp=stamp)
    if dshot:
        u = np.clip((vals - 1.0) / 1998.0, 0.0, 1.0)
        issues.append(Issue("other", "actuator_command", f"actuator_command ({topic}): DShot "
                            "outputs 1..1999 scaled to 0..1"))
    elif pwm:
        u = np.empty_like(vals)
        assumed = False
        for j, ch in enumerate(chans):
            lo, hi_us, known = _pwm_limits(log, ch)
            assumed |= not known
            u[:, j] = np.clip((vals[:, j] - lo) / (hi_us - lo), 0.0, 1.0)
        if assumed:
            issues.append(Issue("other", "actuator_command", f"actuator_command ({topic}): no "
                                "PWM limits in the parameters; assumed 1000-2000 µs"))
    else:
        u = vals
    return _Extract(t, u, field_text, "1", stamp=stamp)


def _esc_signal(log: _Log, d: Any, topic: str, issues: list[Issue]) -> _Extract | None:
    return _outputs(log, d, topic, issues, as_pulse=True)


def _command(log: _Log, d: Any, topic: str, issues: list[Issue]) -> _Extract | None:
    if d.name == "actuator_outputs":
        return _outputs(log, d, topic, issues, as_pulse=False)
    return _actuator_motors(log, d, topic, issues)


def _voltage(log: _Log, d: Any, topic: str, issues: list[Issue]) -> _Extract | None:
    _need(log, d, topic, ["voltage_v"], "voltage")
    t, stamp = _stamps_us(d)
    v = _cols(d, ["voltage_v"])
    v[v <= 0] = np.nan  # 0 V means "no battery reading" in PX4
    if np.isnan(v).all():
        return None
    return _Extract(t, v, "voltage_v", "V", stamp=stamp)


def _landed(log: _Log, d: Any, topic: str, issues: list[Issue]) -> _Extract | None:
    names = [n for n in ("landed", "maybe_landed", "ground_contact") if n in d.data]
    if not names:
        raise LogError(f"{log.path}: `topics` landed={topic}: the message has no landed field; "
                       f"fields: {_field_summary(d)}", param="topics")
    t, stamp = _stamps_us(d)
    return _Extract(t, _cols(d, names), ",".join(names), "1", columns=tuple(names), stamp=stamp)


def _hover(log: _Log, d: Any, topic: str, issues: list[Issue]) -> _Extract | None:
    _need(log, d, topic, ["hover_thrust"], "hover_throttle")
    (t, stamp), v = _stamps_us(d), _cols(d, ["hover_thrust"])
    v[np.asarray(d.data.get("valid", np.ones(len(t)))) == 0] = np.nan  # before convergence
    ok = not np.isnan(v).all()
    return _Extract(t, v, "hover_thrust", "1", columns=("value",), stamp=stamp) if ok else None


Extractor = Callable[[_Log, Any, str, list[Issue]], "_Extract | None"]

_AUTO: dict[str, list[tuple[str, int, Extractor]]] = {
    "imu": [("sensor_combined", 2, _imu), ("vehicle_angular_velocity", 1, _imu)],
    "attitude": [("vehicle_attitude", 2, _attitude), ("vehicle_odometry", 1, _attitude)],
    "position": [("vehicle_local_position", 2, _position), ("vehicle_odometry", 1, _position)],
    "velocity": [("vehicle_local_position", 2, _velocity), ("vehicle_odometry", 1, _velocity)],
    "rotor_speed": [("esc_status", 2, _rotor_speed)],
    "rotor_current": [("esc_status", 2, _rotor_current)],
    "actuator_command": [("actuator_motors", 2, _command), ("actuator_outputs", 1, _command)],
    "esc_signal": [("actuator_outputs", 1, _esc_signal)],
    "voltage": [("battery_status", 2, _voltage)],
    "landed": [("vehicle_land_detected", 2, _landed)],
    "hover_throttle": [("hover_thrust_estimate", 2, _hover)],
}
"""Stream -> candidate messages (name, priority, extractor)."""

_BY_STREAM: dict[str, Extractor] = {
    "imu": _imu, "attitude": _attitude, "position": _position, "velocity": _velocity,
    "rotor_speed": _rotor_speed, "rotor_current": _rotor_current, "actuator_command": _command,
    "esc_signal": _esc_signal, "voltage": _voltage, "landed": _landed, "hover_throttle": _hover}


def _instance(log: _Log, name: str) -> Any:
    """The lowest instance of a message, or None."""
    ds = [d for d in log.ulog.data_list if d.name == name]
    return min(ds, key=lambda d: d.multi_id) if ds else None


def _resolve_topic(log: _Log, topic: str, stream: str) -> tuple[str, Any]:
    if topic in log.topics:
        return topic, log.topics[topic]
    m = re.fullmatch(r"(.+)\.0", topic)
    if m and m.group(1) in log.topics:
        return m.group(1), log.topics[m.group(1)]
    names = ", ".join(sorted(log.topics)) or "none"
    raise LogError(f"{log.path}: `topics` {stream}={topic}: no message {topic!r} in the log; "
                   f"messages: {names}", param="topics")


def _field_values(log: _Log, d: Any, topic: str, spec: TopicSpec, stream: str
                  ) -> tuple[FloatArray, tuple[str, ...]]:
    """The columns a ``TOPIC:field`` names: one scalar field, or all elements of an array."""
    path = spec.field_text or ""
    fields = _fields(d)
    if spec.has_list:
        paths = spec.expanded()
        missing = [q for q in paths if q not in d.data]
        if missing:
            raise LogError(f"{log.path}: `topics` {stream}={topic}:{path}: {topic} has no field "
                           f"{missing[0]!r}; fields: {_field_summary(d)}", param="topics")
        return _cols(d, paths), tuple(paths)
    if path in d.data:
        return _cols(d, [path]), (path,)
    elems = [k for k in fields if re.fullmatch(re.escape(path) + r"\[\d+\]", k)]
    if elems:
        elems.sort(key=lambda k: int(k[len(path) + 1:-1]))
        return _cols(d, elems), tuple(elems)
    nested = [k for k in fields if k.startswith((path + ".", path + "["))]
    if nested:
        raise LogError(f"{log.path}: `topics` {stream}={topic}:{path}: {path} is a structure; "
                       f"name one of its numeric fields, e.g. {nested[0]}", param="topics")
    raise LogError(f"{log.path}: `topics` {stream}={topic}:{path}: {topic} has no field "
                   f"{path!r}; fields: {_field_summary(d)}", param="topics")


# -------------------------------------------------------------------------------------------


def read(path: Path, options: ReadOptions) -> Recording:
    """Read a PX4 ULog.

    Args:
        path: the ``.ulg`` file.
        options: read options; a ``topics`` override ``NAME=MESSAGE[:field]`` chooses a message
            (``name`` or ``name.N`` for instance N) or any numeric field, e.g.
            ``battery_status:voltage_v`` or ``esc_status:esc[2].esc_rpm``.

    Returns:
        The Recording (format ``ulog``); corruption, truncation, dropouts and pyulog's messages
        are Issues; ``metadata`` holds the parameters, info and logged messages.

    Raises:
        LogError: an empty or unreadable file, a file cut before any data, a message or field
            named in ``topics`` that the log does not have.
    """
    p = Path(path)
    log = _load(p)
    u = log.ulog
    issues: list[Issue] = []
    file_issues(log, issues)
    if not log.topics:
        why = "the file is cut before any data" if log.truncated_at is not None or \
            u.file_corruption else "the log holds no data messages"
        raise LogError(f"{p}: expected logged messages, got none ({why})")
    log.pole_pairs = options.pole_pairs or 0
    log.n_rotors = _rotor_count(log, options.n_rotors)
    streams, stream_of_topic, ambiguous = _streams(log, options, issues)
    topics = []
    for name in sorted(log.topics):
        d = log.topics[name]
        t_us, _ = _stamps_us(d)
        t = np.sort(t_us) * 1000
        topics.append(TopicInfo(
            topic=name, msgtype=d.name, count=int(t.size),
            first_ns=int(t[0]) if t.size else None, last_ns=int(t[-1]) if t.size else None,
            rate_hz=median_rate(t), gaps=count_gaps(t), stream=stream_of_topic.get(name),
            candidates=tuple(s for s, ts in ambiguous.items() if name in ts),
        ))
    start = int(u.start_timestamp) * 1000
    end = int(u.last_timestamp) * 1000
    for s in streams.values():
        if len(s):
            start = min(start, int(s.t_ns[0]))
            end = max(end, int(s.t_ns[-1]))
    metadata = log_metadata(log)
    utc = utc_offset_ns(log) if start < EPOCH_2000_NS else None
    if utc is None:
        metadata["clock"] = "boot" if start < EPOCH_2000_NS else "utc"  # SITL: already UTC
    else:
        off, source = utc
        streams = {k: replace(s, t_ns=s.t_ns + off) for k, s in streams.items()}
        topics = [replace(ti, first_ns=None if ti.first_ns is None else ti.first_ns + off,
                          last_ns=None if ti.last_ns is None else ti.last_ns + off)
                  for ti in topics]
        start, end = start + off, end + off
        metadata["logged_messages"] = [(t + off, lvl, m)
                                       for t, lvl, m in metadata["logged_messages"]]
        metadata["dropouts"] = [(t + off, d) for t, d in metadata["dropouts"]]
        metadata["clock"] = "utc"
        metadata["utc_offset_ns"] = off
        metadata["utc_source"] = source
    return Recording(path=p, format="ulog", start_ns=start, end_ns=end, topics=tuple(topics),
                     streams=streams, issues=tuple(issues), ambiguous=ambiguous,
                     metadata=metadata)


def _streams(log: _Log, options: ReadOptions, issues: list[Issue]
             ) -> tuple[dict[str, Series], dict[str, str], dict[str, tuple[str, ...]]]:
    streams: dict[str, Series] = {}
    stream_of_topic: dict[str, str] = {}
    for stream, spec in options.topics.items():
        name, d = _resolve_topic(log, spec.topic, stream)
        s = _override_stream(log, stream, name, d, spec, options, issues)
        if s is not None:
            streams[stream] = s
            stream_of_topic.setdefault(name, stream)
    candidates: dict[str, list[tuple[str, int]]] = {}
    for stream, cands in _AUTO.items():
        for msg, prio, _ in cands:
            d = _instance(log, msg)
            if d is not None:
                name = d.name if d.multi_id == 0 else f"{d.name}.{d.multi_id}"
                candidates.setdefault(stream, []).append((name, prio))
    chosen, ambiguous = resolve_candidates(candidates, options.topics)
    for stream, first in chosen.items():
        if not options.wants(stream):
            continue
        # the chosen message first, then the others by priority (an empty esc_status, an
        # actuator_motors without data... fall through to the next candidate)
        order = [first] + [n for n, _ in sorted(candidates[stream], key=lambda c: -c[1])
                           if n != first]
        for name in order:
            d = log.topics[name]
            ex = next(e for m, _, e in _AUTO[stream] if m == d.name)
            got = ex(log, d, name, issues)
            if got is None:
                continue
            s = _finish_stream(log, stream, name, d.name, got, options, issues)
            if s is not None:
                streams[stream] = s
                stream_of_topic.setdefault(name, stream)
                break
    return streams, stream_of_topic, ambiguous


def _override_stream(log: _Log, stream: str, name: str, d: Any, spec: TopicSpec,
                     options: ReadOptions, issues: list[Issue]) -> Series | None:
    if spec.field:
        vals, keys = _field_values(log, d, name, spec, stream)
        t, stamp = _stamps_us(d)
        unit = ""
        if stream == "rotor_speed":
            unit = "rpm" if "rpm" in (spec.field_text or "").lower() else "rad/s"
        if stream in CANONICAL_STREAMS:
            want = len(stream_columns(stream, vals.shape[1]))
            if want != vals.shape[1]:
                raise LogError(f"{log.path}: `topics` {stream}={spec.text}: the stream needs "
                               f"{want} columns, the field gives {vals.shape[1]}", param="topics")
            cols = None
        else:
            cols = ("value",) if len(keys) == 1 else tuple(f"value{i}" for i in range(len(keys)))
        ex = _Extract(t, vals, spec.field_text, unit, columns=cols,
                      spatial=stream in ("imu", "attitude", "position", "velocity"), stamp=stamp)
        return _finish_stream(log, stream, name, d.name, ex, options, issues)
    if stream in _BY_STREAM:
        got = _BY_STREAM[stream](log, d, name, issues)
        if got is None:
            issues.append(Issue("other", stream, f"--topic {stream}={spec.text}: no usable "
                                "samples"))
            return None
        return _finish_stream(log, stream, name, d.name, got, options, issues)
    if stream in CANONICAL_STREAMS:
        raise LogError(f"{log.path}: `topics` {stream}={spec.text}: name a field for this stream, "
                       f"e.g. {stream}={name}:FIELD; fields: {_field_summary(d)}", param="topics")
    names = [k for k in _fields(d) if k not in ("timestamp", "timestamp_sample")]
    t, stamp = _stamps_us(d)
    vals = _cols(d, names)
    # a field the vehicle never filled (NaN throughout) would make every sample non-finite
    empty = np.zeros(len(names), dtype=bool)
    if vals.size:
        empty = np.asarray(~np.isfinite(vals).any(axis=0), dtype=bool)
    if empty.any() and not empty.all():
        flags = [bool(e) for e in empty]
        dropped = [n for n, e in zip(names, flags, strict=True) if e]
        issues.append(Issue("other", stream, f"{log.path}: --topic {stream}={spec.text}: "
                            f"field(s) {', '.join(dropped)} hold no finite value; left out"))
        names = [n for n, e in zip(names, flags, strict=True) if not e]
        vals = vals[:, ~empty]
    ex = _Extract(t, vals, None, "", columns=tuple(names), stamp=stamp)
    return _finish_stream(log, stream, name, d.name, ex, options, issues)


def _finish_stream(log: _Log, stream: str, topic: str, msgtype: str, ex: _Extract,
                   options: ReadOptions, issues: list[Issue]) -> Series | None:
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
    src = Source(topic=topic, msgtype=msgtype, field=ex.field,
                 frame=frame,  # type: ignore[arg-type]
                 stamp="header" if ex.stamp == "timestamp_sample" else "log", unit=ex.unit)
    t_ns = ex.t_us.astype(np.int64) * 1000
    if np.isnan(v).all() and stream not in options.topics:
        issues.append(Issue("nonfinite", stream, f"{stream} ({topic}): every sample is NaN; "
                            "no stream"))
        return None
    s = finalize_series(stream, t_ns, v, src, options, issues, path=log.path, columns=ex.columns)
    if stream != "rotor_speed":
        s = replace(s, unit=_unit_label(stream, ex.unit))
    else:
        check_rotor_speed(s, issues)
    return s


def _unit_label(stream: str, unit: str) -> str:
    return {"us": "µs"}.get(unit, unit)
