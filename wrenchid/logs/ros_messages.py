"""Which ROS message types give which wrenchid streams, and how they are converted.

Every supported type has :class:`StreamRule` s: the fields to decode, a priority, and a function
that turns the decoded columns into the stream's canonical values. :func:`rules_for` gives the
rules of a topic; the topic name adjusts priorities (motion capture over onboard estimates, raw
IMU over filtered, commands apart from measurements). The highest priority wins a stream; two
different topics tied at the top make the stream ambiguous (reported, not an error).

Frames. With ``convert`` true (REP-103 sources: every ROS type except ``px4_msgs``, unless
``frame="ned"``) world vectors go ENU -> NED, body vectors FLU -> FRD and orientations from
``(FLU body in ENU)`` to ``(FRD body in NED)``; with ``convert`` false the values are taken as
NED/FRD already. ROS quaternions are ``(x, y, z, w)``, stream quaternions ``(w, x, y, z)``.

Stamps. A ``std_msgs/Header`` stamp (or a px4 ``timestamp_sample``/``timestamp`` in µs) is used
when :func:`choose_stamps` finds it sane; otherwise the log (receive) time.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from wrenchid.frames import ENU_TO_NED, FLU_TO_FRD, matrix_to_quat, quat_multiply, quat_rotate
from wrenchid.logs.wire.msgdef import MsgRegistry, normalize_type
from wrenchid.logs.wire.selectors import Resolved, Selector
from wrenchid.recording import Issue

__all__ = [
    "COMMAND_TOPIC",
    "MOCAP_TOPIC",
    "RAW_TOPIC",
    "StampChoice",
    "StreamRule",
    "choose_stamps",
    "converts",
    "field_rule",
    "rules_for",
    "stamp_fields",
    "stamps_from_columns",
]

FloatArray = NDArray[np.float64]
Columns = Sequence[NDArray[Any]]

MOCAP_TOPIC = re.compile(
    r"mocap|vicon|optitrack|qualisys|motion_capture|vrpn|natnet|vision|ground_?truth",
    re.IGNORECASE,
)
"""Topic names of external pose sources (motion capture, simulator truth, vision): +20."""

BODY_TOPIC = re.compile(r"(^|/|_)body($|/|_)", re.IGNORECASE)
RAW_TOPIC = re.compile(r"(^|/|_)raw($|/|_)|data_raw", re.IGNORECASE)
"""Topic names of raw IMU data (``/mavros/imu/data_raw``): +5 for the ``imu`` stream."""

COMMAND_TOPIC = re.compile(
    r"(^|/|_)(cmd|command|commands|setpoint|setpoints|desired|ref|reference|target)($|/|_)",
    re.IGNORECASE,
)
"""Topic names of commands: Actuators and WrenchStamped there are commands, poses are skipped."""

_MAX_ORIENTATION_NORM_ERROR = 0.1  # |q| outside 1 ± this is not an orientation (zeros, garbage)


@dataclass(frozen=True)
class StreamRule:
    """How one message type gives one stream.

    Attributes:
        stream: canonical stream name.
        priority: higher wins (see the module docstring).
        fields: selectors to decode, in the order ``build`` receives them.
        build: ``(columns, convert) -> (n, k) values`` in canonical units and frames, NaN rows
            for samples that are not valid. It may modify (and return) the columns that are
            writable: the assembler hands a rule writable columns only when no other rule
            reads them.
        usable: whether the topic's data can give the stream at all (e.g. an Imu whose
            ``orientation_covariance[0]`` is always -1 gives no attitude).
        unit: unit of the raw values (``rad/s``, ``rpm``, ``1``...), drives finalize_series.
        spatial: whether ``convert`` applies (False for speeds, currents, sensor-axes wrenches).
        columns: column names, when not the stream's canonical ones.
    """

    stream: str
    priority: int
    fields: tuple[Selector, ...]
    build: Callable[[Columns, bool], FloatArray]
    usable: Callable[[Columns], bool] = field(default=lambda cols: _nonempty(cols))
    unit: str = ""
    spatial: bool = True
    columns: tuple[str, ...] | None = None


def _f(a: NDArray[Any]) -> FloatArray:
    return np.asarray(a, dtype=np.float64)


def _nonempty(cols: Columns) -> bool:
    return all(c.shape[0] > 0 and c.shape[1] > 0 for c in cols)


def _width(cols: Columns, k: int) -> bool:
    return all(c.shape[0] > 0 and c.shape[1] == k for c in cols)


# --- conversions -----------------------------------------------------------------------------
# These run on millions of rows: each is a few whole-array operations. They are the same maps as
# wrenchid.frames (world_enu_to_ned, body_flu_to_frd, world_quat_ros_to_ned), tested against them.


def _ros_to_ned_quat_matrix() -> FloatArray:
    """The linear map q_enu_flu -> q_ned_frd = q(ENU->NED) * q * q(FLU->FRD) as a 4x4 matrix."""
    a = matrix_to_quat(ENU_TO_NED)
    b = matrix_to_quat(FLU_TO_FRD)
    return quat_multiply(quat_multiply(a, np.eye(4)), b).T


_ROS_TO_NED_QT = np.ascontiguousarray(_ros_to_ned_quat_matrix().T)


_SLAB = 65536  # rows per slab: the quaternion temporaries stay small and in cache


def _linear4(q: FloatArray, m: FloatArray) -> FloatArray:
    """``q @ m`` column by column over the nonzero entries (no BLAS threads for (n, 4) data)."""
    out = np.zeros_like(q)
    for j in range(4):
        for i in np.flatnonzero(np.abs(m[:, j]) > 1e-15):
            out[:, j] += m[i, j] * q[:, i]
    return out


def _mine(a: NDArray[Any]) -> FloatArray:
    """``a`` itself when the caller handed it over (writable float64), else a float64 copy.

    The assembler passes a rule the columns it owns as writable arrays and shared columns as
    read-only views, so a conversion may work in place exactly when nobody else reads them.
    """
    if a.dtype == np.float64 and a.flags.writeable:
        return a
    return np.array(a, dtype=np.float64)


def _quat_rows(q: NDArray[Any], convert: bool, xyzw: bool) -> FloatArray:
    """Normalised (w, x, y, z) with w >= 0, REP-103 -> NED/FRD when ``convert``; NaN rows where
    |q| is not about 1 (zeros, garbage). ``q`` is (x, y, z, w) when ``xyzw``. Works slab by
    slab, in place when ``q`` is handed over."""
    out = _mine(q)
    for a in range(0, out.shape[0], _SLAB):
        s = np.array(out[a:a + _SLAB], dtype=np.float64)
        if xyzw:
            s = s[:, [3, 0, 1, 2]]
        norm = np.sqrt(np.einsum("ij,ij->i", s, s))
        bad = ~(np.abs(norm - 1.0) <= _MAX_ORIENTATION_NORM_ERROR)
        norm[bad] = 1.0
        s /= norm[:, None]
        if convert:
            s = _linear4(s, _ROS_TO_NED_QT)
        s *= np.where(s[:, 0] < 0.0, -1.0, 1.0)[:, None]
        s[bad] = np.nan
        out[a:a + _SLAB] = s
    return out


def _orientation(q_xyzw: NDArray[Any], convert: bool) -> FloatArray:
    """ROS (x, y, z, w) -> canonical (w, x, y, z)."""
    return _quat_rows(q_xyzw, convert, xyzw=True)


def _orientation_wxyz(q_wxyz: NDArray[Any], convert: bool) -> FloatArray:
    return _quat_rows(q_wxyz, convert, xyzw=False)


def _world(v: NDArray[Any], convert: bool) -> FloatArray:
    """World vectors ENU -> NED: (e, n, u) -> (n, e, -u)."""
    out = _mine(v)
    if convert:
        east = out[:, 0].copy()
        out[:, 0] = out[:, 1]
        out[:, 1] = east
        out[:, 2] *= -1.0
    return out


def _body(v: NDArray[Any], convert: bool) -> FloatArray:
    """Body vectors FLU -> FRD: (f, l, u) -> (f, -l, -u)."""
    out = _mine(v)
    if convert:
        out[:, 1:] *= -1.0
    return out


def _joined(cols: Columns) -> FloatArray:
    """The columns side by side: the block they are views of when it is handed over (no copy),
    else a new array."""
    base = cols[0].base
    if (isinstance(base, np.ndarray) and base.dtype == np.float64 and base.ndim == 2
            and base.flags.writeable and base.flags.c_contiguous
            and all(c.base is base and c.flags.writeable for c in cols)
            and base.shape[0] == cols[0].shape[0]
            and base.shape[1] == sum(c.shape[1] for c in cols)):
        at = base.ctypes.data
        for c in cols:
            if c.ctypes.data != at:
                break
            at += c.shape[1] * base.itemsize
        else:
            return base
    return np.hstack([np.asarray(c, dtype=np.float64) for c in cols])


def _sample(a: NDArray[Any], n: int = 4096) -> NDArray[Any]:
    """At most about n rows spread over ``a`` (for cheap data checks)."""
    step = max(1, a.shape[0] // n)
    return a[::step]


def _has_orientation(q: NDArray[Any]) -> bool:
    """Whether some rows of (n, 4) ``q`` are unit quaternions (checked on a sample first)."""
    if q.shape[0] == 0 or q.shape[1] != 4:
        return False
    for part in (_sample(q), q):
        norm = np.linalg.norm(_f(part), axis=1)
        if np.any(np.abs(norm - 1.0) <= _MAX_ORIENTATION_NORM_ERROR):
            return True
    return False


_FLU_TO_FRD_2 = np.array([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])  # two body vectors side by side


def _imu(cols: Columns, convert: bool) -> FloatArray:
    out = _joined(cols)  # [linear_acceleration, angular_velocity]
    if convert:
        out *= _FLU_TO_FRD_2  # one pass over the rows
    return out


def _imu_orientation(cols: Columns, convert: bool) -> FloatArray:
    missing = _f(cols[1])[:, 0] == -1.0  # REP-145: -1 marks "no orientation"
    q = _orientation(cols[0], convert)
    q[missing] = np.nan
    return q


def _imu_has_orientation(cols: Columns) -> bool:
    if not _width(cols[:1], 4) or cols[1].shape[1] < 1:
        return False
    for q, cov in ((_sample(cols[0]), _sample(cols[1])), (cols[0], cols[1])):
        valid = _f(cov)[:, 0] != -1.0
        if valid.any() and _has_orientation(q[valid]):
            return True
    return False


def _odom_velocity(cols: Columns, convert: bool) -> FloatArray:
    # REP-147 / nav_msgs: the twist is in child_frame_id (the body); rotate it into the world.
    q = _orientation(cols[1], convert)
    return quat_rotate(q, _body(cols[0], convert))


def _px4_odom_position(cols: Columns, convert: bool) -> FloatArray:
    unknown = _f(cols[1])[:, 0] == 0  # POSE_FRAME_UNKNOWN
    p = _world(cols[0], convert)
    p[unknown] = np.nan
    return p


def _px4_odom_velocity(cols: Columns, convert: bool) -> FloatArray:
    v = _f(cols[0])
    frame = _f(cols[1])[:, 0]
    q = _orientation_wxyz(cols[2], False)
    out = np.full_like(v, np.nan)
    ned = frame == 1
    out[ned] = v[ned]
    body = frame == 3  # VELOCITY_FRAME_BODY_FRD
    if body.any():
        out[body] = quat_rotate(q[body], v[body])
    frd = frame == 2  # world frame aligned with the heading: rotate by yaw only
    if frd.any():
        w, x, y, z = q[frd].T
        yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        c, s = np.cos(yaw), np.sin(yaw)
        vf = v[frd]
        out[frd] = np.stack([c * vf[:, 0] - s * vf[:, 1], s * vf[:, 0] + c * vf[:, 1], vf[:, 2]],
                            axis=1)
    return _world(out, convert)


def _px4_local(valid_cols: int) -> Callable[[Columns, bool], FloatArray]:
    def build(cols: Columns, convert: bool) -> FloatArray:
        valid = (np.hstack([_f(c) for c in cols[3:3 + valid_cols]]) != 0).all(axis=1)
        v = np.hstack([_f(c) for c in cols[:3]])
        v[~valid] = np.nan
        return _world(v, convert)
    return build


def _wrench_sensor(cols: Columns, convert: bool) -> FloatArray:
    return _joined(cols)


def _wrench_body(cols: Columns, convert: bool) -> FloatArray:
    out = _joined(cols)  # [force, torque]
    if convert:
        out *= _FLU_TO_FRD_2
    return out


def _plain(cols: Columns, convert: bool) -> FloatArray:
    return _mine(cols[0])


def _esc(cols: Columns, convert: bool) -> FloatArray:
    return _mine(cols[0])


def _px4_esc(cols: Columns, convert: bool) -> FloatArray:
    # EscReport[8] esc: only the first esc_count reports are connected ESCs
    values = _f(cols[0])
    count = _f(cols[1])[:, 0]
    n = int(np.nanmax(count)) if count.size else 0
    out = np.array(values[:, :n], dtype=np.float64)
    out[np.arange(n)[None, :] >= count[:, None]] = np.nan
    return out


def _px4_esc_usable(cols: Columns) -> bool:
    return _nonempty(cols) and bool(np.nanmax(_f(cols[1])) > 0)


def _px4_motors(cols: Columns, convert: bool) -> FloatArray:
    v = _f(cols[0])
    used = ~np.isnan(v).all(axis=0)  # unused outputs are NaN throughout
    return v[:, used]


def _px4_motors_usable(cols: Columns) -> bool:
    return _nonempty(cols) and bool((~np.isnan(_f(cols[0]))).any())


def _px4_q(cols: Columns, convert: bool) -> FloatArray:
    return _orientation_wxyz(cols[0], convert)


def _px4_q_usable(cols: Columns) -> bool:
    return _width(cols, 4) and _has_orientation(cols[0][~np.isnan(_f(cols[0])).any(axis=1)])


def _pose_usable(cols: Columns) -> bool:
    return _width(cols, 4) and _has_orientation(cols[0])


# --- the table -------------------------------------------------------------------------------

def _pose_rules(prefix: tuple[str, ...], base: int) -> list[StreamRule]:
    return [
        StreamRule("position", base, ((*prefix, "position"),),
                   lambda c, cv: _world(c[0], cv), usable=lambda c: _width(c, 3), unit="m"),
        StreamRule("attitude", base, ((*prefix, "orientation"),),
                   lambda c, cv: _orientation(c[0], cv), usable=_pose_usable, unit="1"),
    ]


def _imu_rules() -> list[StreamRule]:
    return [
        StreamRule("imu", 50, (("linear_acceleration",), ("angular_velocity",)), _imu,
                   usable=lambda c: _width(c, 3), unit="m/s^2,rad/s"),
        StreamRule("attitude", 40, (("orientation",), ("orientation_covariance", 0)),
                   _imu_orientation, usable=_imu_has_orientation, unit="1"),
    ]


def _odometry_rules() -> list[StreamRule]:
    return [
        *_pose_rules(("pose", "pose"), 66),
        StreamRule("velocity", 66, (("twist", "twist", "linear"), ("pose", "pose", "orientation")),
                   _odom_velocity, usable=lambda c: _width(c[:1], 3) and _pose_usable(c[1:]),
                   unit="m/s"),
    ]


def _actuator_rules(speed_field: str, topic: str) -> list[StreamRule]:
    if COMMAND_TOPIC.search(topic):
        return [
            StreamRule("actuator_command", 60, ((speed_field,),), _plain, unit="rad/s",
                       spatial=False),
            StreamRule("actuator_command", 50, (("normalized",),), _plain, unit="1",
                       spatial=False),
        ]
    return [StreamRule("rotor_speed", 60, ((speed_field,),), _plain, unit="rad/s", spatial=False)]


def _wrench_rules(topic: str) -> list[StreamRule]:
    sel = (("wrench", "force"), ("wrench", "torque"))
    if COMMAND_TOPIC.search(topic):
        return [StreamRule("wrench_command", 50, sel, _wrench_body, usable=lambda c: _width(c, 3),
                           unit="N,N·m")]
    return [StreamRule("ft_wrench", 50, sel, _wrench_sensor, usable=lambda c: _width(c, 3),
                       spatial=False, unit="N,N·m")]


def _esc_rules(items: str, speed_prio: int) -> list[StreamRule]:
    return [
        StreamRule("rotor_speed", speed_prio, ((items, "rpm"),), _esc, unit="rpm", spatial=False),
        StreamRule("rotor_current", speed_prio - 5, ((items, "current"),), _esc, unit="A",
                   spatial=False),
    ]


def _px4_rules(name: str) -> list[StreamRule]:
    if name == "SensorCombined":
        return [StreamRule("imu", 70, (("accelerometer_m_s2",), ("gyro_rad",)), _imu,
                           usable=lambda c: _width(c, 3), unit="m/s^2,rad/s")]
    if name == "VehicleAttitude":
        return [StreamRule("attitude", 80, (("q",),), _px4_q, usable=_px4_q_usable, unit="1")]
    if name == "VehicleOdometry":
        return [
            StreamRule("position", 66, (("position",), ("pose_frame",)), _px4_odom_position,
                       usable=lambda c: _width(c[:1], 3), unit="m"),
            StreamRule("attitude", 66, (("q",),), _px4_q, usable=_px4_q_usable, unit="1"),
            StreamRule("velocity", 66, (("velocity",), ("velocity_frame",), ("q",)),
                       _px4_odom_velocity, usable=lambda c: _width(c[:1], 3), unit="m/s"),
        ]
    if name == "VehicleLocalPosition":
        return [
            StreamRule("position", 64, (("x",), ("y",), ("z",), ("xy_valid",), ("z_valid",)),
                       _px4_local(2), unit="m"),
            StreamRule("velocity", 64, (("vx",), ("vy",), ("vz",), ("v_xy_valid",),
                                        ("v_z_valid",)), _px4_local(2), unit="m/s"),
        ]
    if name == "EscStatus":
        return [
            StreamRule("rotor_speed", 55, (("esc", "esc_rpm"), ("esc_count",)), _px4_esc,
                       usable=_px4_esc_usable, unit="rpm", spatial=False),
            StreamRule("rotor_current", 50, (("esc", "esc_current"), ("esc_count",)), _px4_esc,
                       usable=_px4_esc_usable, unit="A", spatial=False),
        ]
    if name == "ActuatorMotors":
        return [StreamRule("actuator_command", 50, (("control",),), _px4_motors,
                           usable=_px4_motors_usable, unit="1", spatial=False)]
    return []


def rules_for(msgtype: str, topic: str) -> list[StreamRule]:
    """The stream rules of a topic, priorities adjusted for its name.

    Args:
        msgtype: the message type (``sensor_msgs/msg/Imu`` or ``sensor_msgs/Imu``).
        topic: the topic name.
    """
    t = normalize_type(msgtype)
    pkg, _, name = t.partition("/")
    rules: list[StreamRule]
    if t == "sensor_msgs/Imu":
        rules = _imu_rules()
        if RAW_TOPIC.search(topic):
            rules = [_bump(r, 5) if r.stream == "imu" else r for r in rules]
        return rules
    if pkg == "px4_msgs":
        return _px4_rules(name)
    if t in ("mav_msgs/Actuators", "actuator_msgs/Actuators"):
        return _actuator_rules("angular_velocities" if pkg == "mav_msgs" else "velocity", topic)
    if t == "geometry_msgs/WrenchStamped":
        return _wrench_rules(topic)
    if t == "wrenchid_msgs/MotorCurrents":
        return [StreamRule("rotor_current", 50, (("current",),), _plain, unit="A", spatial=False)]
    if t == "mavros_msgs/ESCStatus":
        return _esc_rules("esc_status", 55)
    if t == "mavros_msgs/ESCTelemetry":
        return _esc_rules("esc_telemetry", 54)
    if t == "geometry_msgs/PoseStamped":
        rules = _pose_rules(("pose",), 70)
    elif t == "geometry_msgs/PoseWithCovarianceStamped":
        rules = _pose_rules(("pose", "pose"), 68)
    elif t == "geometry_msgs/TransformStamped":
        rules = [
            StreamRule("position", 62, (("transform", "translation"),),
                       lambda c, cv: _world(c[0], cv), usable=lambda c: _width(c, 3)),
            StreamRule("attitude", 62, (("transform", "rotation"),),
                       lambda c, cv: _orientation(c[0], cv), usable=_pose_usable),
        ]
    elif t == "nav_msgs/Odometry":
        rules = _odometry_rules()
    elif t == "geometry_msgs/TwistStamped":
        if BODY_TOPIC.search(topic):
            return []  # body-frame twists (mavros velocity_body) are not world velocities
        rules = [StreamRule("velocity", 60, (("twist", "linear"),),
                            lambda c, cv: _world(c[0], cv), usable=lambda c: _width(c, 3),
                            unit="m/s")]
    else:
        return []
    if COMMAND_TOPIC.search(topic):
        return []  # a pose setpoint is not where the vehicle is
    if MOCAP_TOPIC.search(topic):
        rules = [_bump(r, 20) for r in rules]
    return rules


def _bump(rule: StreamRule, by: int) -> StreamRule:
    return StreamRule(rule.stream, rule.priority + by, rule.fields, rule.build, rule.usable,
                      rule.unit, rule.spatial, rule.columns)


_SPATIAL_WIDTH = {"imu": 6, "attitude": 4, "position": 3, "velocity": 3, "ft_wrench": 6,
                  "wrench_command": 6, "voltage": 1}


def elements_rule(stream: str, sels: Sequence[Selector],
                  resolved: Sequence[Resolved | None], canonical: bool) -> StreamRule:
    """The rule for a field path with an index list, ``esc[0,1,2,3].rpm``: one selector per
    listed element, their numbers side by side in the listed order, then converted as
    :func:`field_rule` converts one of them (units from the leaf name).

    Args:
        stream: the stream name.
        sels: one selector per listed element, each with a single index.
        resolved: what each selector designates (None for JSON messages).
        canonical: whether ``stream`` is a canonical stream.
    """
    base = field_rule(stream, sels[0], resolved[0], canonical)
    if len(sels) == 1:
        return base
    one = base.build

    def build(cols: Columns, convert: bool) -> FloatArray:
        return one([np.hstack([_f(c) for c in cols])], convert)

    return replace(base, fields=tuple(sels), build=build)


def field_rule(stream: str, sel: Selector, resolved: Resolved | None,
               canonical: bool) -> StreamRule:
    """The rule for a ``topics`` override ``STREAM=TOPIC:field``: the field's numbers as the
    stream.

    For canonical streams the field is converted like the message rules do: a
    ``geometry_msgs/Quaternion`` is reordered from (x, y, z, w) and, like vectors of ``position``
    and ``velocity`` (world) or ``imu`` and ``wrench_command`` (body), converted from REP-103
    when the topic converts; rotor speeds from fields named ``*erpm*`` / ``*rpm*`` are converted
    from electrical / mechanical RPM.

    Args:
        stream: the stream name.
        sel: the field selector.
        resolved: what the selector designates (None for JSON messages).
        canonical: whether ``stream`` is a canonical stream.
    """
    if not canonical:
        return StreamRule(stream, 1000, (sel,), _plain, spatial=False)
    names = [p for p in sel if isinstance(p, str)]
    leaf = names[-1].lower() if names else ""
    quat = resolved is not None and resolved.type == "geometry_msgs/Quaternion"
    if stream == "attitude":
        def attitude(cols: Columns, convert: bool) -> FloatArray:
            if quat:
                return _orientation(cols[0], convert)
            return _orientation_wxyz(cols[0], convert)
        return StreamRule(stream, 1000, (sel,), attitude, unit="1")
    if stream in ("position", "velocity"):
        return StreamRule(stream, 1000, (sel,), lambda c, cv: _world(c[0], cv),
                          unit="m" if stream == "position" else "m/s")
    if stream in ("imu", "wrench_command"):
        def body6(cols: Columns, convert: bool) -> FloatArray:
            v = _f(cols[0])
            if v.shape[1] != 6:
                return v
            return np.hstack([_body(v[:, :3], convert), _body(v[:, 3:], convert)])
        return StreamRule(stream, 1000, (sel,), body6,
                          unit="m/s^2,rad/s" if stream == "imu" else "N,N·m")
    unit = ""
    if stream == "rotor_speed":
        unit = "erpm" if "erpm" in leaf else ("rpm" if "rpm" in leaf else "rad/s")
    elif stream == "actuator_command":
        unit = "1" if "norm" in leaf or leaf == "control" else ""
    return StreamRule(stream, 1000, (sel,), _plain, unit=unit, spatial=False)


def expected_width(stream: str) -> int | None:
    """The column count a canonical stream must have, or None for per-rotor streams."""
    return _SPATIAL_WIDTH.get(stream)


def converts(msgtype: str, frame: Literal["auto", "ros", "ned"]) -> bool:
    """Whether a topic's data are REP-103 (converted to NED/FRD on reading)."""
    if frame == "ned":
        return False
    if frame == "ros":
        return True
    return not normalize_type(msgtype).startswith("px4_msgs/")


# --- stamps ----------------------------------------------------------------------------------

StampKind = Literal["header", "px4"]


def stamp_fields(msgtype: str, reg: MsgRegistry | None,
                 sample: Any = None) -> tuple[tuple[Selector, ...], StampKind] | None:
    """The selectors of a message's own stamp, or None when it has none.

    ``std_msgs/Header`` gives ``(sec, nanosec)`` (ROS 2) or ``(secs, nsecs)`` (ROS 1);
    ``px4_msgs`` give ``timestamp_sample`` (µs) when present, else ``timestamp``.

    Args:
        msgtype: the message type.
        reg: the definitions (None for JSON messages: ``sample``, one decoded message, is used).
        sample: a decoded message, for JSON.
    """
    t = normalize_type(msgtype)
    if reg is not None:
        root = reg.get(reg.root)
        if t.startswith("px4_msgs/"):
            for name in ("timestamp_sample", "timestamp"):
                f = root.field(name)
                if f is not None and not f.complex and f.array is None and not f.is_string:
                    return ((name,),), "px4"
            return None
        h = root.field("header")
        if h is None or not h.complex or h.array is not None:
            return None
        stamp = reg.get(h.type).field("stamp")
        if stamp is None or not stamp.complex:
            return None
        names = [f.name for f in reg.get(stamp.type).fields if not f.complex]
        if len(names) != 2:
            return None
        return (("header", "stamp", names[0]), ("header", "stamp", names[1])), "header"
    if isinstance(sample, dict):
        if t.startswith("px4_msgs/"):
            for name in ("timestamp_sample", "timestamp"):
                if isinstance(sample.get(name), (int, float)):
                    return ((name,),), "px4"
            return None
        stamp = sample.get("header", {}).get("stamp") if isinstance(sample.get("header"), dict) \
            else None
        if isinstance(stamp, dict):
            for a, b in (("sec", "nanosec"), ("secs", "nsecs")):
                if a in stamp and b in stamp:
                    return (("header", "stamp", a), ("header", "stamp", b)), "header"
    return None


def stamps_from_columns(cols: Columns, kind: StampKind) -> NDArray[np.int64]:
    """Stamps (ns) from the decoded stamp columns; -1 where a column is missing (NaN)."""
    if kind == "px4":
        c = cols[0][:, 0] if cols[0].shape[1] else np.full(cols[0].shape[0], -1)
        if c.dtype.kind == "f":
            bad = ~np.isfinite(c)
            return np.where(bad, -1, np.nan_to_num(c) * 1000.0).astype(np.int64)
        return c.astype(np.int64) * 1000
    sec, nsec = cols[0], cols[1]
    if sec.shape[1] == 0 or nsec.shape[1] == 0:
        return np.full(sec.shape[0], -1, dtype=np.int64)
    s, ns = sec[:, 0], nsec[:, 0]
    if s.dtype.kind == "f" or ns.dtype.kind == "f":
        bad = ~(np.isfinite(s) & np.isfinite(ns))
        t = np.nan_to_num(s).astype(np.int64) * 1_000_000_000 + np.nan_to_num(ns).astype(np.int64)
        t[bad] = -1
        return t
    return s.astype(np.int64) * 1_000_000_000 + ns.astype(np.int64)


@dataclass(frozen=True)
class StampChoice:
    """Which stamps a topic's streams use.

    Attributes:
        t_ns: (n,) the chosen stamps.
        source: ``header`` or ``log``.
        issue: why header stamps were rejected, when they were.
    """

    t_ns: NDArray[np.int64]
    source: Literal["header", "log"]
    issue: Issue | None = None


MAX_HEADER_OFFSET_S = 2.0
"""Header stamps more than this from the log time (median) are on another clock: log time."""
MAX_BACKWARDS_FRACTION = 0.01
"""More header stamps than this fraction going backwards: log time."""
MAX_BACKWARDS_JUMP_S = 1.0
"""A header stamp going back by more than this: log time."""


def choose_stamps(topic: str, header_ns: NDArray[np.int64] | None, log_ns: NDArray[np.int64],
                  kind: StampKind | None) -> StampChoice:
    """Header stamps when present and sane, else log time.

    Sane means: none zero or missing; the median difference to the log time within
    :data:`MAX_HEADER_OFFSET_S` (PX4 boot-time stamps and another machine's clock fail this);
    no more than :data:`MAX_BACKWARDS_FRACTION` going backwards and none by more than
    :data:`MAX_BACKWARDS_JUMP_S`. Rejected ROS header stamps are reported as an Issue (PX4
    boot-time stamps are expected to be rejected and are not).
    """
    log = np.asarray(log_ns, dtype=np.int64)
    if header_ns is None or log.size == 0:
        return StampChoice(log, "log")
    h = np.asarray(header_ns, dtype=np.int64)
    why = ""
    if (h <= 0).any():
        bad = int((h <= 0).sum())
        why = "all header stamps are zero" if bad == h.size else f"{bad} header stamps are zero"
    else:
        step = max(1, h.size // 100_000)  # the median offset of a spread sample is enough
        offset = float(np.median(h[::step] - log[::step])) * 1e-9
        d = np.diff(h)
        back = int((d < 0).sum())
        if abs(offset) > MAX_HEADER_OFFSET_S:
            why = f"header stamps are {offset:+.3g} s from the log time"
        elif back > MAX_BACKWARDS_FRACTION * h.size:
            why = f"{back} of {h.size} header stamps go backwards"
        elif back and float(-d.min()) * 1e-9 > MAX_BACKWARDS_JUMP_S:
            why = f"header stamps jump back by {-d.min() * 1e-9:.3g} s"
    if not why:
        return StampChoice(h, "header")
    issue = None
    if kind == "header":
        issue = Issue("stamp", topic, f"{topic}: {why}; using the log time")
    return StampChoice(log, "log", issue)
