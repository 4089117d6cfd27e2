"""Write simulated sensor streams as the logs a user would have: ROS 2 MCAP, ROS 1 bag, ROS 2
bag, or CSV.

ROS logs follow REP-103 (world ENU, body FLU); the streams (NED/FRD inside wrenchid) are
converted here. Topics and message types:

=====================  =================================  =======================================
topic                  ROS 2 type (ROS 1 type)            content
=====================  =================================  =======================================
/imu                   sensor_msgs/msg/Imu                specific force, angular rate (FLU);
                                                          orientation = onboard estimate (ENU)
/mocap/pose            geometry_msgs/msg/PoseStamped      motion-capture pose (ENU, FLU body)
/mocap/twist           geometry_msgs/msg/TwistStamped     world velocity (ENU), world angular rate
/motor_speed           actuator_msgs/msg/Actuators        measured rotor speeds in ``velocity``
                       (mav_msgs/Actuators)               (``angular_velocities``), rad/s
/command/motor_speed   actuator_msgs/msg/Actuators        commanded rotor speeds, rad/s
                       (mav_msgs/Actuators)
/command/motor_thrust  actuator_msgs/msg/Actuators        command-only logs: normalised thrust
                       (mav_msgs/Actuators)               commands in ``normalized`` (0..1)
/motor_current         wrenchid_msgs/msg/MotorCurrents    motor currents ``current[]`` (A)
/command/wrench        geometry_msgs/msg/WrenchStamped    commanded control wrench (body FLU)
/ft_sensor/wrench      geometry_msgs/msg/WrenchStamped    F/T wrench in the sensor's own axes
                                                          about its origin (frame_id ft_sensor)
=====================  =================================  =======================================

Rotor arrays are in the vehicle file's rotor order. ``wrenchid_msgs/msg/MotorCurrents`` is::

    std_msgs/Header header
    float64[] current   # A, one per rotor, vehicle-file order

Types that a typestore may lack (actuator_msgs, mav_msgs, wrenchid_msgs) are defined from their
message text, and every file carries the definitions (MCAP schemas, bag connection records).
The header stamp and the log time of every message are the sample's stamp.

CSV output goes through :func:`wrenchid.logs.csv.write_csv` (the wrenchid CSV layout, NED/FRD).
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from numpy.typing import NDArray
from rosbags.rosbag1 import Writer as Bag1Writer
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Bag2Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from wrenchid.errors import ConfigError
from wrenchid.fileio import Transaction
from wrenchid.frames import body_flu_to_frd, world_enu_to_ned, world_quat_ros_to_ned
from wrenchid.logs.csv import write_csv
from wrenchid.recording import Series

__all__ = ["COMMAND_THRUST_TOPIC", "FORMATS", "READ_TOPICS", "ROS1_EXTRA_TYPES",
           "ROS2_EXTRA_TYPES", "TOPICS", "write_log"]

FloatArray = NDArray[np.float64]

FORMATS = ("mcap", "bag1", "bag2", "csv")
"""Output formats of :func:`write_log`."""

TOPICS = {
    "imu": "/imu",
    "mocap_pose": "/mocap/pose",
    "mocap_twist": "/mocap/twist",
    "rotor_speed": "/motor_speed",
    "actuator_command": "/command/motor_speed",
    "rotor_current": "/motor_current",
    "wrench_command": "/command/wrench",
    "ft_wrench": "/ft_sensor/wrench",
}
"""Stream -> ROS topic."""

COMMAND_THRUST_TOPIC = "/command/motor_thrust"
"""The topic of normalised thrust commands (``normalized`` of Actuators, 0..1) in a
command-only log (:mod:`wrenchid.sim.faults`), in place of ``/command/motor_speed``."""

READ_TOPICS = {
    "velocity": "/mocap/twist:twist.linear",
    "rotor_current": "/motor_current:current",
}
"""``topics:`` entries for streams whose message types readers may not map on their own; the
truth ``vehicle.yaml`` of a ROS log carries them."""

_CURRENTS_MSG = "std_msgs/Header header\nfloat64[] current\n"
ROS2_EXTRA_TYPES = {
    "actuator_msgs/msg/Actuators":
        "std_msgs/Header header\nfloat64[] position\nfloat64[] velocity\nfloat64[] normalized\n",
    "wrenchid_msgs/msg/MotorCurrents": _CURRENTS_MSG,
}
"""ROS 2 message definitions the writer adds to the typestore."""

ROS1_EXTRA_TYPES = {
    "mav_msgs/msg/Actuators":
        "Header header\nfloat64[] angles\nfloat64[] angular_velocities\nfloat64[] normalized\n",
    "wrenchid_msgs/msg/MotorCurrents": "Header header\nfloat64[] current\n",
}
"""ROS 1 message definitions the writer adds to the typestore."""


def _typestore(ros1: bool) -> Any:
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    extra = ROS1_EXTRA_TYPES if ros1 else ROS2_EXTRA_TYPES
    types: dict[str, Any] = {}
    for name, text in extra.items():
        types.update(get_types_from_msg(text, name))
    ts.register(types)
    return ts


class _Messages:
    """Builds typestore message objects for one ROS version."""

    def __init__(self, ros1: bool) -> None:
        self.ros1 = ros1
        self.ts = _typestore(ros1)
        t = self.ts.types
        self.Header = t["std_msgs/msg/Header"]
        self.Time = t["builtin_interfaces/msg/Time"]
        self.Vector3 = t["geometry_msgs/msg/Vector3"]
        self.Quaternion = t["geometry_msgs/msg/Quaternion"]
        self.Point = t["geometry_msgs/msg/Point"]
        self.Pose = t["geometry_msgs/msg/Pose"]
        self.Twist = t["geometry_msgs/msg/Twist"]
        self.Wrench = t["geometry_msgs/msg/Wrench"]
        self.types = t
        self.actuators = "mav_msgs/msg/Actuators" if ros1 else "actuator_msgs/msg/Actuators"

    def header(self, stamp_ns: int, frame: str, seq: int = 0) -> Any:
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        stamp = self.Time(sec=sec, nanosec=nsec)
        if self.ros1:
            return self.Header(seq=seq, stamp=stamp, frame_id=frame)
        return self.Header(stamp=stamp, frame_id=frame)

    def vec(self, v: FloatArray) -> Any:
        return self.Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def quat(self, q: FloatArray) -> Any:
        """A ROS quaternion from (w, x, y, z)."""
        return self.Quaternion(x=float(q[1]), y=float(q[2]), z=float(q[3]), w=float(q[0]))

    def serialize(self, msg: Any, msgtype: str) -> bytes:
        if self.ros1:
            return bytes(self.ts.serialize_ros1(msg, msgtype))
        return bytes(self.ts.serialize_cdr(msg, msgtype))


@dataclass
class _Topic:
    """One topic to write: per-message stamps and numeric columns (already in ROS frames), and
    the builder of one message from a row, its stamp (ns) and its sequence number."""

    topic: str
    msgtype: str
    stamps: NDArray[np.int64]
    columns: FloatArray
    make: Callable[[FloatArray, int, int], Any]


def _ros_topics(streams: Mapping[str, Series], m: _Messages) -> list[_Topic]:
    """Convert the NED/FRD streams into REP-103 ROS message columns and builders, in the
    order of :data:`TOPICS`."""
    out: list[_Topic] = []
    for make in (_imu_topic, _pose_topic, _twist_topic):
        topic = make(streams, m)
        if topic is not None:
            out.append(topic)
    out += _actuator_topics(streams, m)
    out += _wrench_topics(streams, m)
    return out


def _imu_topic(streams: Mapping[str, Series], m: _Messages) -> _Topic | None:
    """``/imu``: the IMU, with the onboard attitude as orientation when it has the IMU's
    stamps, else REP-145's unknown orientation."""
    if "imu" not in streams:
        return None
    imu = streams["imu"]
    att = streams.get("attitude")
    with_q = att is not None and np.array_equal(att.t_ns, imu.t_ns)
    q_cols = (world_quat_ros_to_ned(att.values) if with_q and att is not None
              else np.zeros((len(imu), 0)))
    cols = np.hstack([q_cols, body_flu_to_frd(imu.values[:, 3:]),
                      body_flu_to_frd(imu.values[:, :3])])
    known = np.zeros(9)
    unknown = np.zeros(9)
    unknown[0] = -1.0
    cov_a = np.diag([0.05**2] * 3).ravel()
    cov_g = np.diag([0.003**2] * 3).ravel()
    Imu = m.types["sensor_msgs/msg/Imu"]
    no_q = m.quat(np.array([1.0, 0.0, 0.0, 0.0]))

    def make_imu(row: FloatArray, st: int, seq: int) -> Any:
        if with_q:
            q, qc, rest = m.quat(row[:4]), known, row[4:]
        else:
            q, qc, rest = no_q, unknown, row
        return Imu(header=m.header(st, "base_link", seq), orientation=q,
                   orientation_covariance=qc, angular_velocity=m.vec(rest[0:3]),
                   angular_velocity_covariance=cov_g, linear_acceleration=m.vec(rest[3:6]),
                   linear_acceleration_covariance=cov_a)

    return _Topic(TOPICS["imu"], "sensor_msgs/msg/Imu", imu.t_ns, cols, make_imu)


def _pose_topic(streams: Mapping[str, Series], m: _Messages) -> _Topic | None:
    """``/mocap/pose``: motion-capture position and attitude."""
    if "position" not in streams or "mocap_attitude" not in streams:
        return None
    pos = streams["position"]
    cols = np.hstack([world_enu_to_ned(pos.values),
                      world_quat_ros_to_ned(streams["mocap_attitude"].values)])
    PoseStamped = m.types["geometry_msgs/msg/PoseStamped"]

    def make_pose(row: FloatArray, st: int, seq: int) -> Any:
        pose = m.Pose(position=m.Point(x=float(row[0]), y=float(row[1]), z=float(row[2])),
                      orientation=m.quat(row[3:7]))
        return PoseStamped(header=m.header(st, "world", seq), pose=pose)

    return _Topic(TOPICS["mocap_pose"], "geometry_msgs/msg/PoseStamped", pos.t_ns, cols,
                  make_pose)


def _twist_topic(streams: Mapping[str, Series], m: _Messages) -> _Topic | None:
    """``/mocap/twist``: the world velocity (no angular rate)."""
    if "velocity" not in streams:
        return None
    vel = streams["velocity"]
    TwistStamped = m.types["geometry_msgs/msg/TwistStamped"]
    zero = m.vec(np.zeros(3))

    def make_twist(row: FloatArray, st: int, seq: int) -> Any:
        return TwistStamped(header=m.header(st, "world", seq),
                            twist=m.Twist(linear=m.vec(row), angular=zero))

    return _Topic(TOPICS["mocap_twist"], "geometry_msgs/msg/TwistStamped", vel.t_ns,
                  world_enu_to_ned(vel.values), make_twist)


def _actuator_topics(streams: Mapping[str, Series], m: _Messages) -> list[_Topic]:
    """The measured and commanded rotor speeds and the motor currents."""
    out: list[_Topic] = []
    Act = m.types[m.actuators]
    empty = np.zeros(0)

    def make_actuators(row: FloatArray, st: int, seq: int) -> Any:
        w = np.ascontiguousarray(row, dtype=np.float64)
        if m.ros1:
            return Act(header=m.header(st, "base_link", seq), angles=empty,
                       angular_velocities=w, normalized=empty)
        return Act(header=m.header(st, "base_link", seq), position=empty, velocity=w,
                   normalized=empty)

    def make_normalised(row: FloatArray, st: int, seq: int) -> Any:
        u = np.ascontiguousarray(row, dtype=np.float64)
        if m.ros1:
            return Act(header=m.header(st, "base_link", seq), angles=empty,
                       angular_velocities=empty, normalized=u)
        return Act(header=m.header(st, "base_link", seq), position=empty, velocity=empty,
                   normalized=u)

    for name in ("rotor_speed", "actuator_command"):
        if name not in streams:
            continue
        s = streams[name]
        if name == "actuator_command" and s.unit == "1":
            out.append(_Topic(COMMAND_THRUST_TOPIC, m.actuators, s.t_ns, s.values,
                              make_normalised))
        else:
            out.append(_Topic(TOPICS[name], m.actuators, s.t_ns, s.values, make_actuators))
    if "rotor_current" in streams:
        Cur = m.types["wrenchid_msgs/msg/MotorCurrents"]

        def make_current(row: FloatArray, st: int, seq: int) -> Any:
            return Cur(header=m.header(st, "base_link", seq),
                       current=np.ascontiguousarray(row, dtype=np.float64))

        out.append(_Topic(TOPICS["rotor_current"], "wrenchid_msgs/msg/MotorCurrents",
                          streams["rotor_current"].t_ns, streams["rotor_current"].values,
                          make_current))
    return out


def _wrench_topics(streams: Mapping[str, Series], m: _Messages) -> list[_Topic]:
    """The commanded wrench (body FLU) and the F/T sensor's wrench (its own axes)."""
    out: list[_Topic] = []
    WrenchStamped = m.types["geometry_msgs/msg/WrenchStamped"]

    def wrench_maker(frame: str) -> Callable[[FloatArray, int, int], Any]:
        def make(row: FloatArray, st: int, seq: int) -> Any:
            return WrenchStamped(header=m.header(st, frame, seq),
                                 wrench=m.Wrench(force=m.vec(row[:3]), torque=m.vec(row[3:])))

        return make

    if "wrench_command" in streams:
        wc = streams["wrench_command"]
        cols = np.hstack([body_flu_to_frd(wc.values[:, :3]), body_flu_to_frd(wc.values[:, 3:])])
        out.append(_Topic(TOPICS["wrench_command"], "geometry_msgs/msg/WrenchStamped", wc.t_ns,
                          cols, wrench_maker("base_link")))
    if "ft_wrench" in streams:
        # already in the sensor's own axes: no REP-103 conversion
        ft = streams["ft_wrench"]
        out.append(_Topic(TOPICS["ft_wrench"], "geometry_msgs/msg/WrenchStamped", ft.t_ns,
                          ft.values, wrench_maker("ft_sensor")))
    return out


_SENTINEL_SEC = 0x1234_5678
_SENTINEL_NSEC = 0x0ABC_DEF1  # < 1e9
_SENTINEL_SEQ = 0x0135_7913


def _serialized(topic: _Topic, m: _Messages) -> list[bytes]:
    """Every message of a topic serialised (CDR or ROS 1).

    Messages of one topic share their layout (constant frame ids and array lengths), so one
    message serialised with sentinel values gives the byte offset of every column and of the
    stamp; the others are that template with the columns written in bulk. The template is
    checked against the per-message serialiser on the first and last message, and the topic
    falls back to per-message serialisation if it differs.
    """
    n, k = topic.columns.shape
    if n == 0:
        return []
    sentinels: FloatArray = 1000.123456789 + np.arange(k, dtype=np.float64) * 1.0009765625
    stamp = _SENTINEL_SEC * 1_000_000_000 + _SENTINEL_NSEC
    template = m.serialize(topic.make(sentinels, stamp, _SENTINEL_SEQ), topic.msgtype)
    offsets = []
    ok = True
    for value in sentinels:
        packed = struct.pack("<d", float(value))
        ok &= template.count(packed) == 1
        offsets.append(template.find(packed))
    stamp_fields = [("<i", _SENTINEL_SEC), ("<I", _SENTINEL_NSEC)]
    if m.ros1:
        stamp_fields.append(("<I", _SENTINEL_SEQ))
    stamp_offsets = []
    for fmt, value in stamp_fields:
        packed = struct.pack(fmt, value)
        ok &= template.count(packed) == 1
        stamp_offsets.append(template.find(packed))
    seq = np.arange(1, n + 1, dtype=np.int64)
    if ok:
        buf = np.tile(np.frombuffer(template, dtype=np.uint8), (n, 1))
        cols = np.ascontiguousarray(topic.columns, dtype="<f8")
        for j, off in enumerate(offsets):
            buf[:, off:off + 8] = cols[:, j:j + 1].view(np.uint8)
        sec, nsec = np.divmod(topic.stamps, 1_000_000_000)
        ints = [sec.astype("<i4"), nsec.astype("<u4")] + ([seq.astype("<u4")] if m.ros1 else [])
        for off, col in zip(stamp_offsets, ints, strict=True):
            buf[:, off:off + 4] = np.ascontiguousarray(col).reshape(n, 1).view(np.uint8)
        rows = [row.tobytes() for row in buf]
        for i in (0, n - 1):
            direct = m.serialize(topic.make(topic.columns[i], int(topic.stamps[i]),
                                            int(seq[i])), topic.msgtype)
            ok &= direct == rows[i]
        if ok:
            return rows
    return [m.serialize(topic.make(topic.columns[i], int(topic.stamps[i]), int(seq[i])),
                        topic.msgtype) for i in range(n)]


def _order(topics: list[_Topic]) -> tuple[NDArray[np.int64], NDArray[np.int64],
                                          NDArray[np.int64]]:
    """All messages in stamp order (ties in topic order): (stamps, topic index, row index)."""
    stamps = np.concatenate([tp.stamps for tp in topics]) if topics else np.zeros(0, np.int64)
    which = np.concatenate([np.full(len(tp.stamps), i) for i, tp in enumerate(topics)]) \
        if topics else np.zeros(0, np.int64)
    rows = np.concatenate([np.arange(len(tp.stamps)) for tp in topics]) \
        if topics else np.zeros(0, np.int64)
    order = np.lexsort((which, stamps))
    return stamps[order], which[order], rows[order]


def _write_mcap(fh: IO[bytes], streams: Mapping[str, Series],
                metadata: Mapping[str, str]) -> None:
    m = _Messages(ros1=False)
    topics = _ros_topics(streams, m)
    data = [_serialized(tp, m) for tp in topics]
    w = McapWriter(fh, compression=CompressionType.ZSTD, chunk_size=1024 * 1024)
    w.start(profile="ros2", library="wrenchid-sim")
    channels = []
    for tp in topics:
        text, _md5 = m.ts.generate_msgdef(tp.msgtype, ros_version=2)
        schema = w.register_schema(name=tp.msgtype, encoding="ros2msg", data=text.encode())
        channels.append(w.register_channel(topic=tp.topic, message_encoding="cdr",
                                           schema_id=schema))
    add = w.add_message
    for st, i, j in zip(*(a.tolist() for a in _order(topics)), strict=True):
        add(channel_id=channels[i], log_time=st, publish_time=st, sequence=j + 1,
            data=data[i][j])
    if metadata:
        w.add_metadata("wrenchid.simulation", dict(metadata))
    w.finish()  # type: ignore[no-untyped-call]


def _write_bag1(path: Path, streams: Mapping[str, Series]) -> None:
    m = _Messages(ros1=True)
    topics = _ros_topics(streams, m)
    data = [_serialized(tp, m) for tp in topics]
    with Bag1Writer(path) as w:
        conns = [w.add_connection(tp.topic, tp.msgtype, typestore=m.ts) for tp in topics]
        for st, i, j in zip(*(a.tolist() for a in _order(topics)), strict=True):
            w.write(conns[i], st, data[i][j])


def _write_bag2(path: Path, streams: Mapping[str, Series]) -> None:
    m = _Messages(ros1=False)
    topics = _ros_topics(streams, m)
    data = [_serialized(tp, m) for tp in topics]
    w = Bag2Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    w.open()
    try:
        conns = [w.add_connection(tp.topic, tp.msgtype, typestore=m.ts) for tp in topics]
        for st, i, j in zip(*(a.tolist() for a in _order(topics)), strict=True):
            w.write(conns[i], st, data[i][j])
    finally:
        w.close()


def _write_csv(path: Path, streams: Mapping[str, Series]) -> None:
    canonical = {k: v for k, v in streams.items() if k != "mocap_attitude"}
    if "mocap_attitude" in streams and "attitude" not in streams:
        canonical["attitude"] = streams["mocap_attitude"]
    write_csv(path, canonical, wide=False)


LOG_NAMES = {"mcap": "log.mcap", "bag1": "log.bag", "bag2": "log_bag2", "csv": "log_csv"}
"""File (or directory) name of the log inside the output directory, per format."""


def write_log(directory: Path, fmt: str, streams: Mapping[str, Series],
              metadata: Mapping[str, str] | None = None, *,
              tx: Transaction | None = None) -> Path:
    """Write the streams as a log of format ``fmt`` into ``directory``, atomically.

    Args:
        directory: output directory (created when missing).
        fmt: ``mcap``, ``bag1``, ``bag2`` or ``csv``.
        streams: canonical streams from :func:`wrenchid.sim.truth.sensor_streams`.
        metadata: string key-values stored in the MCAP file (ignored by other formats).
        tx: the transaction the log belongs to (it appears when that commits); None writes it
            in a transaction of its own.

    Returns:
        The path of the log (a file for mcap/bag1, a directory for bag2/csv).

    Raises:
        ConfigError: an unknown format.
        OutputError: the log cannot be written (nothing of it remains).
    """
    if fmt not in LOG_NAMES:
        raise ConfigError(f"`fmt`: expected one of {', '.join(FORMATS)}, got {fmt!r}",
                          param="fmt")
    if tx is None:
        with Transaction() as own:
            return write_log(directory, fmt, streams, metadata, tx=own)
    final = directory / LOG_NAMES[fmt]
    if fmt == "mcap":
        with tx.open(final, "wb") as fh:
            _write_mcap(fh, streams, metadata or {})
    elif fmt == "bag1":
        _write_bag1(tx.reserve(final), streams)
    elif fmt == "bag2":
        # the bag's storage file and metadata.yaml take the bag folder's name: write it under
        # the final name inside the temporary folder, then lift its files out
        tmp = tx.reserve_dir(final)
        _write_bag2(tmp / final.name, streams)
        for part in sorted((tmp / final.name).iterdir()):
            part.replace(tmp / part.name)
        (tmp / final.name).rmdir()
    else:
        _write_csv(tx.reserve_dir(final), streams)
    return final
