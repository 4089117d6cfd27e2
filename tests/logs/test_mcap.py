"""The MCAP reader on files written by mcap_ros2.writer and the mcap Writer.

Values are compared exactly with what was written, after the documented frame conversion; the
record-level parser is compared with the mcap library's reader (same messages, bytes and log
times); damaged files are read as far as they are intact.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, IndexType
from mcap.writer import Writer as McapWriter
from mcap_ros2._dynamic import serialize_dynamic
from mcap_ros2.writer import Writer as Ros2Writer

from wrenchid.cli import main
from wrenchid.errors import LogError, StreamMissing
from wrenchid.frames import transform_wrench, world_quat_ros_to_ned
from wrenchid.logs import open_log
from wrenchid.logs.ros_schemas import schema_text
from wrenchid.logs.wire.mcap import raw_messages
from wrenchid.recording import ReadOptions
from wrenchid.vehicle import FtSensor

T0 = 1_700_000_000_000_000_000
MS = 1_000_000


def stamp(t: int) -> dict[str, int]:
    return {"sec": t // 1_000_000_000, "nanosec": t % 1_000_000_000}


def imu_msg(t: int, acc, gyro, q=(0.0, 0.0, 0.0, 1.0), frame="imu", cov0=0.0) -> dict[str, Any]:
    return {"header": {"stamp": stamp(t), "frame_id": frame},
            "orientation": dict(zip("xyzw", map(float, q), strict=True)),
            "orientation_covariance": [cov0] + [0.0] * 8,
            "angular_velocity": dict(zip("xyz", map(float, gyro), strict=True)),
            "linear_acceleration": dict(zip("xyz", map(float, acc), strict=True))}


def write_ros2(path: Path, topics: list[tuple[str, str, list[tuple[int, dict]]]],
               **kw: Any) -> Path:
    """Write an MCAP with mcap_ros2's writer; messages are interleaved by log time."""
    with path.open("wb") as fh:
        w = Ros2Writer(fh, **kw)
        schemas = {}
        items = []
        for topic, typ, msgs in topics:
            if typ not in schemas:
                text = CUSTOM_SCHEMAS.get(typ) or schema_text(typ)
                schemas[typ] = w.register_msgdef(typ, text)
            items += [(t, topic, typ, m) for t, m in msgs]
        for t, topic, typ, m in sorted(items, key=lambda x: x[0]):
            w.write_message(topic, schemas[typ], m, log_time=t, publish_time=t)
        w.finish()
    return path


def write_raw(path: Path, topics: list[tuple[str, str, list[tuple[int, dict]]]],
              **kw: Any) -> Path:
    """Write an MCAP with the plain mcap Writer (for the options mcap_ros2 hides)."""
    with path.open("wb") as fh:
        w = McapWriter(fh, **kw)
        w.start(profile="ros2", library="test")
        chans, encs = {}, {}
        for topic, typ, _ in topics:
            text = CUSTOM_SCHEMAS.get(typ) or schema_text(typ)
            sid = w.register_schema(typ, "ros2msg", text.encode())
            chans[topic] = w.register_channel(topic, "cdr", sid)
            encs[topic] = serialize_dynamic(typ, text)[typ]
        items = sorted(((t, topic, m) for topic, _, msgs in topics for t, m in msgs),
                       key=lambda x: x[0])
        for i, (t, topic, m) in enumerate(items):
            w.add_message(chans[topic], log_time=t, data=encs[topic](m), publish_time=t,
                          sequence=i)
        w.finish()
    return path


CUSTOM_SCHEMAS = {
    "wrenchid_test/msg/RotorBank": (
        "std_msgs/Header header\nint16 temperature_c\nRotorState[] rotors\n"
        + "=" * 80 + "\nMSG: wrenchid_test/RotorState\nint32 erpm\nint32 rpm\nfloat32 current\n"
        + "=" * 80 + "\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
        + "=" * 80 + "\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"),
    "wrenchid_msgs/msg/MotorCurrents": (
        "std_msgs/Header header\nfloat64[] current\n"
        + "=" * 80 + "\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
        + "=" * 80 + "\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"),
}


def flight(n: int = 400, rng: np.random.Generator | None = None):
    """Imu at 1 kHz and rotor speeds at 500 Hz with random values (ENU/FLU)."""
    rng = rng or np.random.default_rng(3)
    acc = rng.normal(0, 1, (n, 3)) + np.array([0.0, 0.0, 9.81])
    gyro = rng.normal(0, 0.1, (n, 3))
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    t = T0 + np.arange(n) * MS
    imu = [(int(t[i]) + 200_000, imu_msg(int(t[i]), acc[i], gyro[i], q[i],
                                          frame="imu" if i < n // 2 else "imu_link"))
           for i in range(n)]
    w = 500 + rng.normal(0, 10, (n // 2, 4))
    rot = [(int(t[2 * i]) + 300_000, {"header": {"stamp": stamp(int(t[2 * i])), "frame_id": ""},
                                       "velocity": w[i].tolist()}) for i in range(n // 2)]
    return t, acc, gyro, q, w, [("/imu", "sensor_msgs/msg/Imu", imu),
                                ("/motor_speed", "actuator_msgs/msg/Actuators", rot)]


# --------------------------------------------------------------------------------------------
# values


def test_imu_and_rotor_speeds_round_trip_exactly(tmp_path):
    t, acc, gyro, q, w, topics = flight()
    rec = open_log(write_ros2(tmp_path / "f.mcap", topics, chunk_size=4096))
    assert rec.format == "mcap" and rec.metadata["indexed"] is True
    imu = rec.stream("imu")
    # FLU -> FRD: (x, y, z) -> (x, -y, -z), exactly
    np.testing.assert_array_equal(imu.values[:, :3], acc * [1, -1, -1])
    np.testing.assert_array_equal(imu.values[:, 3:], gyro * [1, -1, -1])
    np.testing.assert_array_equal(imu.t_ns, t)  # header stamps, not the later log times
    assert (imu.source.frame, imu.source.stamp, imu.source.topic) == ("ros", "header", "/imu")
    att = rec.stream("attitude")
    np.testing.assert_allclose(att.values, world_quat_ros_to_ned(q[:, [3, 0, 1, 2]]),
                               atol=1e-15)
    rs = rec.stream("rotor_speed")
    np.testing.assert_array_equal(rs.values, w)
    assert rs.columns == ("w0", "w1", "w2", "w3") and rs.unit == "rad/s"
    assert rec.start_ns == t[0]
    info = {ti.topic: ti for ti in rec.topics}
    assert info["/imu"].count == 400 and info["/motor_speed"].count == 200
    assert info["/imu"].first_ns == t[0] + 200_000  # topic table: log times
    assert info["/imu"].rate_hz == pytest.approx(1000.0)
    assert info["/imu"].stream == "imu,attitude" and info["/motor_speed"].stream == "rotor_speed"
    assert rec.issues == ()


@pytest.mark.parametrize("compression", [CompressionType.ZSTD, CompressionType.LZ4,
                                         CompressionType.NONE])
@pytest.mark.parametrize("layout", ["indexed", "scan", "unchunked", "no_index"])
def test_record_parser_matches_the_mcap_library(tmp_path, compression, layout):
    *_, topics = flight(300)
    kw: dict[str, Any] = {"compression": compression, "chunk_size": 3000}
    if layout == "unchunked":
        kw["use_chunking"] = False
    if layout == "no_index":
        kw["index_types"] = IndexType.NONE
    path = write_raw(tmp_path / "f.mcap", topics, **kw)
    ours = raw_messages(path, scan=layout == "scan")
    ref: dict[str, list[tuple[int, bytes]]] = {}
    with path.open("rb") as fh:
        for _, ch, m in make_reader(fh).iter_messages(log_time_order=False):
            ref.setdefault(ch.topic, []).append((m.log_time, m.data))
    assert set(ours) == set(ref)
    for topic, msgs in ref.items():
        assert ours[topic].log_ns.tolist() == [t for t, _ in msgs]
        assert ours[topic].data == [d for _, d in msgs]
        assert ours[topic].encoding == "cdr"


def test_json_messages(tmp_path):
    path = tmp_path / "j.mcap"
    acc = [[0.1, 0.2, 9.7], [0.0, -0.3, 9.9]]
    with path.open("wb") as fh:
        w = McapWriter(fh)
        w.start(profile="", library="test")
        sid = w.register_schema("sensor_msgs/msg/Imu", "jsonschema", b"{}")
        cid = w.register_channel("/imu", "json", sid)
        for i, a in enumerate(acc):
            m = imu_msg(T0 + i * MS, a, [0.0, 0.0, 0.5], cov0=-1.0)
            w.add_message(cid, log_time=T0 + i * MS, data=json.dumps(m).encode(),
                          publish_time=T0 + i * MS)
        w.finish()
    rec = open_log(path)
    np.testing.assert_array_equal(rec.stream("imu").values,
                                  [[a[0], -a[1], -a[2], 0.0, -0.0, -0.5] for a in acc])
    assert rec.stream("imu").source.stamp == "header"
    assert not rec.has("attitude")  # orientation_covariance[0] == -1: no orientation


def test_custom_type_through_field_paths(tmp_path):
    msgs = [(T0 + i * MS, {"header": {"stamp": stamp(T0 + i * MS), "frame_id": "b"},
                           "temperature_c": 20 + i,
                           "rotors": [{"erpm": 7 * 1000 * (k + 1), "rpm": 1000 * (k + 1) + i,
                                       "current": 1.5 * k} for k in range(4)]})
            for i in range(10)]
    path = write_ros2(tmp_path / "c.mcap", [("/bank", "wrenchid_test/msg/RotorBank", msgs)])
    opts = ReadOptions.build(topic_args=["rotor_speed=/bank:rotors.rpm",
                                         "rotor_current=/bank:rotors.current",
                                         "temperature=/bank:temperature_c"])
    rec = open_log(path, opts)
    rpm = np.array([[1000 * (k + 1) + i for k in range(4)] for i in range(10)], dtype=float)
    np.testing.assert_allclose(rec.stream("rotor_speed").values, rpm * 2 * math.pi / 60,
                               rtol=1e-15)  # RPM by the field's name
    np.testing.assert_array_equal(rec.stream("rotor_current").values,
                                  [[0.0, 1.5, 3.0, 4.5]] * 10)
    temp = rec.stream("temperature")
    assert temp.columns == ("value",) and temp.source.field == "temperature_c"
    np.testing.assert_array_equal(temp.values[:, 0], 20 + np.arange(10))
    # electrical RPM needs the pole pairs
    with pytest.raises(LogError, match="pole_pairs"):
        open_log(path, ReadOptions.build(topic_args=["rotor_speed=/bank:rotors.erpm"]))
    opts = ReadOptions.build(topic_args=["rotor_speed=/bank:rotors.erpm"])
    rec = open_log(path, ReadOptions(topics=opts.topics, pole_pairs=7))
    np.testing.assert_allclose(rec.stream("rotor_speed").values[0],
                               [1000 * (k + 1) * 2 * math.pi / 60 for k in range(4)], rtol=1e-15)


def test_an_index_list_picks_elements_in_the_listed_order(tmp_path):
    """``rotors[3,0].rpm`` and ``velocity[2,0]``: one column per listed element, in the listed
    order, converted like the whole field (RPM by the leaf name), as in PX4 ULog fields."""
    msgs = [(T0 + i * MS, {"header": {"stamp": stamp(T0 + i * MS), "frame_id": "b"},
                           "temperature_c": 20,
                           "rotors": [{"erpm": 0, "rpm": 1000 * (k + 1) + i,
                                       "current": 1.5 * k + i} for k in range(4)]})
            for i in range(10)]
    _t, _acc, _gyro, _q, w, topics = flight(20)
    path = write_ros2(tmp_path / "c.mcap",
                      [("/bank", "wrenchid_test/msg/RotorBank", msgs), topics[1]])
    rec = open_log(path, ReadOptions.build(topic_args=["rotor_speed=/bank:rotors[3,0].rpm",
                                                       "rotor_current=/bank:rotors[1,2].current"]))
    rpm = np.array([[4000 + i, 1000 + i] for i in range(10)], dtype=float)
    np.testing.assert_allclose(rec.stream("rotor_speed").values, rpm * 2 * math.pi / 60,
                               rtol=1e-15)
    np.testing.assert_array_equal(rec.stream("rotor_current").values,
                                  [[1.5 + i, 3.0 + i] for i in range(10)])
    assert rec.stream("rotor_speed").source.field == "rotors[3,0].rpm"
    rec = open_log(path, ReadOptions.build(topic_args=["rotor_speed=/motor_speed:velocity[2,0]"]))
    np.testing.assert_array_equal(rec.stream("rotor_speed").values, w[:, [2, 0]])


def test_px4_messages_are_ned_already(tmp_path):
    n = 20
    t = T0 + np.arange(n) * 4 * MS
    boot_us = 5_000_000 + np.arange(n) * 4000  # PX4 boot time: not the log clock
    q = np.array([0.9, 0.1, -0.2, 0.3])
    q /= np.linalg.norm(q)
    topics = [
        ("/fmu/out/sensor_combined", "px4_msgs/msg/SensorCombined",
         [(int(t[i]), {"timestamp": int(boot_us[i]), "gyro_rad": [0.5, -0.25, 0.125],
                       "accelerometer_m_s2": [0.0, 1.0, -9.75]}) for i in range(n)]),
        ("/fmu/out/vehicle_attitude", "px4_msgs/msg/VehicleAttitude",
         [(int(t[i]), {"timestamp": int(boot_us[i]), "timestamp_sample": int(boot_us[i]),
                       "q": q.tolist()}) for i in range(n)]),
        ("/fmu/out/esc_status", "px4_msgs/msg/EscStatus",
         [(int(t[i]), {"timestamp": int(boot_us[i]), "esc_count": 4,
                       "esc": [{"esc_rpm": 6000 + k, "esc_current": 2.0 + k} for k in range(8)]})
          for i in range(n)]),
        ("/fmu/out/actuator_motors", "px4_msgs/msg/ActuatorMotors",
         [(int(t[i]), {"timestamp": int(boot_us[i]),
                       "control": [0.5, 0.6, 0.7, 0.8] + [float("nan")] * 8}) for i in range(n)]),
    ]
    rec = open_log(write_ros2(tmp_path / "px4.mcap", topics))
    imu = rec.stream("imu")
    np.testing.assert_array_equal(imu.values, [[0.0, 1.0, -9.75, 0.5, -0.25, 0.125]] * n)
    assert imu.source.frame == "ned" and imu.source.stamp == "log"
    np.testing.assert_array_equal(imu.t_ns, t)
    np.testing.assert_allclose(rec.stream("attitude").values,
                               np.tile(q.astype(np.float32).astype(float), (n, 1)), rtol=1e-6)
    np.testing.assert_allclose(rec.stream("rotor_speed").values[0],
                               [(6000 + k) * 2 * math.pi / 60 for k in range(4)], rtol=1e-15)
    np.testing.assert_array_equal(rec.stream("rotor_current").values[0], [2, 3, 4, 5])
    np.testing.assert_allclose(rec.stream("actuator_command").values[0], [0.5, 0.6, 0.7, 0.8],
                               rtol=1e-7)  # the unused (NaN) outputs are dropped
    assert not [i for i in rec.issues if i.kind == "stamp"]  # boot-time stamps are expected
    # --frame ros forces the REP-103 conversion even on px4 topics
    rec = open_log(tmp_path / "px4.mcap", ReadOptions(frame="ros"))
    np.testing.assert_array_equal(rec.stream("imu").values[0], [0.0, -1.0, 9.75, 0.5, 0.25,
                                                                -0.125])


def test_mavros_esc_status_and_mocap_priority(tmp_path):
    n = 10
    t = T0 + np.arange(n) * 10 * MS
    esc = [(int(t[i]), {"header": {"stamp": stamp(int(t[i])), "frame_id": ""},
                        "esc_status": [{"header": {"stamp": stamp(int(t[i])), "frame_id": ""},
                                        "rpm": 3000 + 100 * k, "voltage": 12.0, "current": 1.0 + k}
                                       for k in range(4)]}) for i in range(n)]
    pose = [(int(t[i]), {"header": {"stamp": stamp(int(t[i])), "frame_id": "map"},
                         "pose": {"position": {"x": 1.0, "y": 2.0, "z": 3.0},
                                  "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}})
            for i in range(n)]
    imu = [(int(t[i]), imu_msg(int(t[i]), [0, 0, 9.81], [0, 0, 0],
                               q=(0.0, 0.0, math.sin(0.3), math.cos(0.3)))) for i in range(n)]
    raw = [(int(t[i]), imu_msg(int(t[i]), [0, 0, 9.8], [0, 0, 0], cov0=-1.0)) for i in range(n)]
    rec = open_log(write_ros2(tmp_path / "m.mcap", [
        ("/mavros/esc_status", "mavros_msgs/msg/ESCStatus", esc),
        ("/mavros/local_position/pose", "geometry_msgs/msg/PoseStamped", pose),
        ("/vicon/drone/pose", "geometry_msgs/msg/PoseStamped", pose),
        ("/mavros/imu/data", "sensor_msgs/msg/Imu", imu),
        ("/mavros/imu/data_raw", "sensor_msgs/msg/Imu", raw),
    ]))
    np.testing.assert_allclose(rec.stream("rotor_speed").values[0],
                               [(3000 + 100 * k) * 2 * math.pi / 60 for k in range(4)],
                               rtol=1e-15)
    np.testing.assert_array_equal(rec.stream("rotor_current").values[0], [1, 2, 3, 4])
    # motion capture over the autopilot's estimate and over the IMU's orientation
    assert rec.stream("attitude").source.topic == "/vicon/drone/pose"
    assert rec.stream("position").source.topic == "/vicon/drone/pose"
    np.testing.assert_array_equal(rec.stream("position").values[0], [2.0, 1.0, -3.0])  # ENU->NED
    # raw IMU data over the filtered topic for the imu stream
    assert rec.stream("imu").source.topic == "/mavros/imu/data_raw"
    assert not rec.ambiguous


def test_wrenches_force_torque_sensor_and_command(tmp_path):
    n = 5
    t = T0 + np.arange(n) * MS
    f = np.array([[1.0, 2.0, -3.0]] * n)
    m = np.array([[0.1, -0.2, 0.3]] * n)

    def wrench(i):
        return {"header": {"stamp": stamp(int(t[i])), "frame_id": "ft"},
                "wrench": {"force": dict(zip("xyz", f[i], strict=True)),
                           "torque": dict(zip("xyz", m[i], strict=True))}}

    path = write_ros2(tmp_path / "w.mcap", [
        ("/ft_sensor/wrench", "geometry_msgs/msg/WrenchStamped", [(int(t[i]), wrench(i))
                                                                  for i in range(n)]),
        ("/command/wrench", "geometry_msgs/msg/WrenchStamped", [(int(t[i]), wrench(i))
                                                                for i in range(n)]),
    ])
    rec = open_log(path)
    # without a sensor pose the wrench stays in the sensor's axes
    np.testing.assert_array_equal(rec.stream("ft_wrench").values, np.hstack([f, m]))
    # a command is a body wrench: FLU -> FRD
    np.testing.assert_array_equal(rec.stream("wrench_command").values,
                                  np.hstack([f * [1, -1, -1], m * [1, -1, -1]]))
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    sensor = FtSensor(position=np.array([0.0, 0.0, 0.05]), rotation=rot)
    rec = open_log(path, ReadOptions(ft_sensor=sensor))
    fb, mb = transform_wrench(f, m, rot, [0.0, 0.0, 0.05])
    np.testing.assert_allclose(rec.stream("ft_wrench").values, np.hstack([fb, mb]), atol=1e-15)


def test_odometry_velocity_is_rotated_into_the_world(tmp_path):
    # heading north (ENU yaw +90 deg), moving forward at 2 m/s and climbing at 0.5 m/s
    yaw = math.pi / 2
    odo = [(T0 + i * MS, {
        "header": {"stamp": stamp(T0 + i * MS), "frame_id": "odom"}, "child_frame_id": "base",
        "pose": {"pose": {"position": {"x": 10.0, "y": 20.0, "z": 5.0},
                          "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2),
                                          "w": math.cos(yaw / 2)}}},
        "twist": {"twist": {"linear": {"x": 2.0, "y": 0.0, "z": 0.5}}}}) for i in range(4)]
    rec = open_log(write_ros2(tmp_path / "o.mcap", [("/odom", "nav_msgs/msg/Odometry", odo)]))
    np.testing.assert_allclose(rec.stream("velocity").values, [[2.0, 0.0, -0.5]] * 4, atol=1e-15)
    np.testing.assert_allclose(rec.stream("position").values, [[20.0, 10.0, -5.0]] * 4)
    np.testing.assert_allclose(rec.stream("attitude").values, [[1.0, 0.0, 0.0, 0.0]] * 4,
                               atol=1e-15)  # facing north, level: the NED identity
    # --frame ned: nothing converted, the twist still rotated from the body
    rec = open_log(tmp_path / "o.mcap", ReadOptions(frame="ned"))
    np.testing.assert_allclose(rec.stream("velocity").values, [[0.0, 2.0, 0.5]] * 4, atol=1e-15)
    assert rec.stream("velocity").source.frame == "ned"


def test_world_twist_and_motor_currents(tmp_path):
    # a world-frame TwistStamped (ENU: 1 m/s east, 0.5 m/s up) is the velocity stream; a body
    # twist (mavros velocity_body) is not; the simulator's MotorCurrents message is rotor_current
    def twist(t: int, frame: str) -> dict[str, Any]:
        return {"header": {"stamp": stamp(t), "frame_id": frame},
                "twist": {"linear": {"x": 1.0, "y": 0.0, "z": 0.5},
                          "angular": {"x": 0.0, "y": 0.0, "z": 0.0}}}

    cur = [(T0 + i * MS, {"header": {"stamp": stamp(T0 + i * MS), "frame_id": ""},
                          "current": [1.0, 2.0, 3.0, 4.5]}) for i in range(4)]
    path = write_ros2(tmp_path / "v.mcap", [
        ("/mavros/local_position/velocity_local", "geometry_msgs/msg/TwistStamped",
         [(T0 + i * MS, twist(T0 + i * MS, "map")) for i in range(4)]),
        ("/mavros/local_position/velocity_body", "geometry_msgs/msg/TwistStamped",
         [(T0 + i * MS, twist(T0 + i * MS, "base_link")) for i in range(4)]),
        ("/motor_current", "wrenchid_msgs/msg/MotorCurrents", cur),
    ])
    rec = open_log(path)
    v = rec.stream("velocity")
    assert v.source.topic == "/mavros/local_position/velocity_local"
    np.testing.assert_allclose(v.values, [[0.0, 1.0, -0.5]] * 4)  # NED: east is +y, up is -z
    np.testing.assert_allclose(rec.stream("rotor_current").values, [[1.0, 2.0, 3.0, 4.5]] * 4)


# --------------------------------------------------------------------------------------------
# stream choice and bad data


def test_two_imus_are_ambiguous_not_fatal(tmp_path):
    msgs = [(T0 + i * MS, imu_msg(T0 + i * MS, [0, 0, 9.8], [0, 0, 0], cov0=-1.0))
            for i in range(5)]
    path = write_ros2(tmp_path / "a.mcap", [("/imu0", "sensor_msgs/msg/Imu", msgs),
                                            ("/imu1", "sensor_msgs/msg/Imu", msgs)])
    rec = open_log(path)
    assert rec.ambiguous == {"imu": ("/imu0", "/imu1")}
    assert {t.topic: t.candidates for t in rec.topics} == {"/imu0": ("imu",), "/imu1": ("imu",)}
    with pytest.raises(StreamMissing, match=r"several topics could provide it \(/imu0, /imu1\); "
                                            r"choose one with `topics` imu=TOPIC"):
        rec.stream("imu")
    assert [i.kind for i in rec.issues] == ["ambiguous"]
    rec = open_log(path, ReadOptions.build(topic_args=["imu=/imu1"]))
    assert rec.stream("imu").source.topic == "/imu1" and not rec.ambiguous


def test_no_imu_lists_the_topics(tmp_path):
    *_, topics = flight(20)
    rec = open_log(write_ros2(tmp_path / "n.mcap", topics[1:]))
    with pytest.raises(StreamMissing, match=r"stream imu not found; topics present: "
                                            r"/motor_speed \[actuator_msgs/msg/Actuators\]"):
        rec.stream("imu")


def test_nonfinite_samples_are_dropped_and_reported(tmp_path):
    msgs = [(T0 + i * MS, imu_msg(T0 + i * MS, [float("nan") if i in (3, 7) else 0.0, 0, 9.8],
                                  [0, 0, float("inf") if i == 5 else 0.0], cov0=-1.0))
            for i in range(10)]
    rec = open_log(write_ros2(tmp_path / "nan.mcap", [("/imu", "sensor_msgs/msg/Imu", msgs)]))
    imu = rec.stream("imu")
    assert len(imu) == 7 and np.isfinite(imu.values).all()
    assert [i.kind for i in rec.issues] == ["nonfinite"]
    assert "3 of 10 samples" in rec.issues[0].message
    with pytest.raises(LogError, match="strict"):
        open_log(tmp_path / "nan.mcap", ReadOptions(strict=True))


def test_stamps_going_backwards_are_sorted_and_reported(tmp_path):
    stamps = T0 + np.arange(200) * MS
    stamps[[50, 51]] = stamps[[51, 50]]  # one swap: 1 of 200 stamps goes backwards
    msgs = [(T0 + i * MS, imu_msg(int(stamps[i]), [i, 0, 0], [0, 0, 0], cov0=-1.0))
            for i in range(200)]
    rec = open_log(write_ros2(tmp_path / "b.mcap", [("/imu", "sensor_msgs/msg/Imu", msgs)]))
    imu = rec.stream("imu")
    assert imu.source.stamp == "header"
    assert np.all(np.diff(imu.t_ns) > 0)
    np.testing.assert_array_equal(imu.values[50:52, 0], [51, 50])  # each sample keeps its stamp
    assert [i.kind for i in rec.issues] == ["unsorted"]


def test_zero_header_stamps_fall_back_to_log_time(tmp_path):
    msgs = [(T0 + i * MS, imu_msg(0, [0, 0, 9.8], [0, 0, 0], cov0=-1.0)) for i in range(10)]
    rec = open_log(write_ros2(tmp_path / "z.mcap", [("/imu", "sensor_msgs/msg/Imu", msgs)]))
    imu = rec.stream("imu")
    assert imu.source.stamp == "log"
    np.testing.assert_array_equal(imu.t_ns, T0 + np.arange(10) * MS)
    assert [(i.kind, i.message) for i in rec.issues] == [
        ("stamp", "/imu: all header stamps are zero; using the log time")]


def test_override_errors_name_the_topic_and_the_fields(tmp_path):
    *_, topics = flight(20)
    path = write_ros2(tmp_path / "o.mcap", topics)
    with pytest.raises(LogError, match=r"o\.mcap: topic override imu=/nope: no topic /nope in "
                                       r"the log; topics present: /imu, /motor_speed"):
        open_log(path, ReadOptions.build(topic_args=["imu=/nope"]))
    with pytest.raises(LogError, match=r"field path velocityy does not exist: "
                                       r"actuator_msgs/Actuators has fields header"):
        open_log(path, ReadOptions.build(topic_args=["rotor_speed=/motor_speed:velocityy"]))
    with pytest.raises(LogError, match="does not give the position stream by itself"):
        open_log(path, ReadOptions.build(topic_args=["position=/motor_speed"]))
    for arg in ("rotor_speed=/motor_speed:velocity[0,9]", "rotor_speed=/motor_speed:velocity[9]"):
        with pytest.raises(LogError, match=r"an index past the end of a sequence reads nothing"):
            open_log(path, ReadOptions.build(topic_args=[arg]))
    with pytest.raises(LogError, match=r"at most one index listing several elements"):
        open_log(path, ReadOptions.build(
            topic_args=["rotor_speed=/motor_speed:velocity[0,1][2,3]"]))


# --------------------------------------------------------------------------------------------
# damaged files


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _chunk_offsets(path: Path) -> list[tuple[int, int]]:
    with path.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    return [(ci.chunk_start_offset, ci.chunk_length) for ci in summary.chunk_indexes]


def _messages_before_eof(path: Path) -> tuple[dict[str, int], bool]:
    """The reference: messages per topic in the mcap library's record stream, up to where the
    file ends (and whether it ended early)."""
    n: dict[str, int] = {}
    topic_of: dict[int, str] = {}
    with path.open("rb") as fh:
        try:
            for r in StreamReader(fh).records:
                if isinstance(r, Channel):
                    topic_of[r.id] = r.topic
                elif isinstance(r, Message):
                    n[topic_of[r.channel_id]] = n.get(topic_of[r.channel_id], 0) + 1
        except EndOfFile:
            return n, True
    return n, False


def test_truncated_file_reads_the_intact_part(tmp_path, caplog):
    *_, topics = flight(600)
    whole = write_ros2(tmp_path / "whole.mcap", topics, chunk_size=8000)
    data = whole.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    digest = _sha(cut)
    n_ref, ended = _messages_before_eof(cut)
    assert ended
    with caplog.at_level(logging.WARNING, logger="wrenchid.logs.mcap"):
        rec = open_log(cut)
    assert {t.topic: t.count for t in rec.topics} == n_ref
    assert 0 < len(rec.stream("imu")) < 600
    assert [i.kind for i in rec.issues] == ["truncated"]
    assert "cut.mcap: the file is truncated" in rec.issues[0].message
    assert any("truncated" in r.getMessage() for r in caplog.records)
    assert _sha(cut) == digest  # input untouched
    with pytest.raises(LogError, match=r"truncated.*\(strict mode\)"):
        open_log(cut, ReadOptions(strict=True))


@pytest.mark.parametrize("compression", [CompressionType.ZSTD, CompressionType.NONE])
def test_corrupt_chunk_is_skipped(tmp_path, compression):
    *_, topics = flight(600)
    path = write_raw(tmp_path / "c.mcap", topics, compression=compression, chunk_size=8000)
    chunks = _chunk_offsets(path)
    assert len(chunks) >= 4
    with path.open("rb") as fh:
        summary = make_reader(fh).get_summary()
        ci = summary.chunk_indexes[1]
        in_chunk = sum(1 for _, _, m in make_reader(fh).iter_messages(log_time_order=False)
                       if ci.message_start_time <= m.log_time <= ci.message_end_time)
    data = bytearray(path.read_bytes())
    off, length = chunks[1]
    for k in range(off + length // 2, off + length // 2 + 16):
        data[k] ^= 0x5A
    path.write_bytes(bytes(data))
    digest = _sha(path)
    rec = open_log(path)
    assert [i.kind for i in rec.issues] == ["corrupt"]
    assert f"chunk at byte {off}" in rec.issues[0].message
    assert sum(t.count for t in rec.topics) == 900 - in_chunk
    assert _sha(path) == digest
    with pytest.raises(LogError, match="strict mode"):
        open_log(path, ReadOptions(strict=True))


def test_topic_table_reads_no_payload_and_nothing_readable_is_an_error(tmp_path):
    *_, topics = flight(600)
    path = write_raw(tmp_path / "t.mcap", topics, chunk_size=8000)
    full = open_log(path)
    data = bytearray(path.read_bytes())
    for off, length in _chunk_offsets(path):  # damage every chunk, keep the indexes
        for k in range(off + length // 2, off + length // 2 + 8):
            data[k] ^= 0xFF
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    table = open_log(bad, ReadOptions(streams=frozenset()))
    assert table.issues == () and table.streams == {}  # no chunk was decompressed
    assert [(t.topic, t.count, t.first_ns, t.last_ns, t.rate_hz, t.stream) for t in table.topics] \
        == [(t.topic, t.count, t.first_ns, t.last_ns, t.rate_hz, t.stream) for t in full.topics]
    with pytest.raises(LogError, match=r"bad\.mcap: no readable chunk"):
        open_log(bad)


def test_empty_and_mislabelled_files(tmp_path):
    empty = tmp_path / "e.mcap"
    empty.write_bytes(b"")
    with pytest.raises(LogError, match="empty"):
        open_log(empty)
    notmcap = tmp_path / "n.mcap"
    notmcap.write_bytes(b"PK\x03\x04" + b"\x00" * 100)
    with pytest.raises(LogError, match="suffix says MCAP"):
        open_log(notmcap)


# --------------------------------------------------------------------------------------------
# the command line


def test_inspect_cli_text_and_json(tmp_path, capsys):
    *_, topics = flight(100)
    path = write_ros2(tmp_path / "i.mcap", topics)
    assert main(["inspect", str(path)]) == 0
    out = capsys.readouterr().out
    assert "/imu" in out and "sensor_msgs/msg/Imu" in out and "imu,attitude" in out
    assert main(["inspect", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["format"] == "mcap"
    assert {t["topic"]: t["count"] for t in doc["topics"]} == {"/imu": 100, "/motor_speed": 50}
    assert doc["streams"]["imu"]["frame"] == "ros" and doc["streams"]["imu"]["stamp"] == "header"


def test_inspect_cli_bad_topic_is_one_line_and_exit_2(tmp_path, capsys):
    *_, topics = flight(20)
    path = write_ros2(tmp_path / "i.mcap", topics)
    assert main(["inspect", str(path), "--topic", "imu=/missing"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("wrenchid: error: ") and "no topic /missing" in err


def test_inspect_cli_on_a_file_cut_after_its_magic(tmp_path, capsys):
    path = tmp_path / "x.mcap"
    path.write_bytes(b"\x89MCAP0\r\n" + b"\x06" + b"\xff" * 8)  # a Chunk record cut short
    assert main(["inspect", str(path)]) == 0  # what is there is read (nothing), and said
    out = capsys.readouterr().out
    assert "topics:    0" in out and "the file is truncated: it ends inside a Chunk record" in out


def test_bad_message_index_skips_only_its_chunk(tmp_path):
    *_, topics = flight(600)
    path = write_raw(tmp_path / "i.mcap", topics, chunk_size=8000)
    with path.open("rb") as fh:
        summary = make_reader(fh).get_summary()
        ci = summary.chunk_indexes[2]
        in_chunk = sum(1 for _, _, m in make_reader(fh).iter_messages(log_time_order=False)
                       if ci.message_start_time <= m.log_time <= ci.message_end_time)
    data = bytearray(path.read_bytes())
    at = min(ci.message_index_offsets.values())  # a Message Index record of that chunk
    assert data[at] == 0x07
    data[at + 15 + 8:at + 15 + 16] = (10**9).to_bytes(8, "little")  # first entry's offset
    path.write_bytes(bytes(data))
    rec = open_log(path)
    assert [i.kind for i in rec.issues] == ["corrupt"]
    assert f"chunk at byte {ci.chunk_start_offset}" in rec.issues[0].message
    assert "points outside the chunk" in rec.issues[0].message
    assert len(rec.stream("imu")) + len(rec.stream("rotor_speed")) == 900 - in_chunk


def test_messages_that_do_not_fit_their_type_are_skipped(tmp_path):
    text = schema_text("sensor_msgs/msg/Imu")
    enc = serialize_dynamic("sensor_msgs/msg/Imu", text)["sensor_msgs/msg/Imu"]
    path = tmp_path / "m.mcap"
    with path.open("wb") as fh:
        w = McapWriter(fh)
        w.start(profile="ros2", library="test")
        cid = w.register_channel("/imu", "cdr", w.register_schema("sensor_msgs/msg/Imu",
                                                                  "ros2msg", text.encode()))
        for i in range(20):
            data = enc(imu_msg(T0 + i * MS, [0, 0, 9.8], [0, 0, float(i)], cov0=-1.0))
            if i in (4, 9):
                data = data[:50]  # cut inside the orientation covariance
            w.add_message(cid, log_time=T0 + i * MS, data=data, publish_time=T0 + i * MS)
        w.finish()
    rec = open_log(path)
    imu = rec.stream("imu")
    assert len(imu) == 18
    assert 4.0 not in -imu.values[:, 5] and 9.0 not in -imu.values[:, 5]
    assert {t.topic: t.count for t in rec.topics} == {"/imu": 20}  # they are still in the log
    assert [i.kind for i in rec.issues] == ["corrupt"]
    assert rec.issues[0].message.startswith("/imu: 2 messages could not be decoded")
    with pytest.raises(LogError, match=r"m\.mcap: /imu: 2 messages could not be decoded"):
        open_log(path, ReadOptions(strict=True))


def test_a_damaged_message_index_does_not_lose_its_chunk(tmp_path):
    """One flipped byte in a Message Index record (the chunk and its CRC intact): every
    message is still read, in order, from the chunk itself, and the damage is reported."""
    from mcap.reader import make_reader

    *_, topics = flight(600)
    whole = write_ros2(tmp_path / "whole.mcap", topics, chunk_size=8000)
    with whole.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None and len(summary.chunk_indexes) > 3
    ci = summary.chunk_indexes[2]
    first = min(ci.message_index_offsets.values())
    data = bytearray(whole.read_bytes())
    data[first] ^= 0xFF  # the opcode of the chunk's first Message Index record
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    ref = open_log(whole)
    rec = open_log(bad)
    assert {t.topic: t.count for t in rec.topics} == {t.topic: t.count for t in ref.topics}
    np.testing.assert_array_equal(rec.stream("imu").t_ns, ref.stream("imu").t_ns)
    assert [i.kind for i in rec.issues] == ["corrupt"]
    assert f"chunk at byte {ci.chunk_start_offset}: message index unreadable" in \
        rec.issues[0].message


def test_a_file_cut_inside_its_footer_is_reported(tmp_path):
    """The data section is whole, only the last bytes are missing: every message is read (by
    scanning) and the missing footer is said once."""
    *_, topics = flight(300)
    whole = write_ros2(tmp_path / "whole.mcap", topics, chunk_size=8000)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(whole.read_bytes()[:-10])
    ref, rec = open_log(whole), open_log(cut)
    assert {t.topic: t.count for t in rec.topics} == {t.topic: t.count for t in ref.topics}
    assert [i.kind for i in rec.issues] == ["truncated"]
    assert "does not end with an MCAP footer" in rec.issues[0].message
    assert not ref.issues


def test_an_empty_log_is_said_to_be_empty_not_missing_a_topic(tmp_path):
    from mcap.writer import Writer

    path = tmp_path / "empty.mcap"
    with path.open("wb") as fh:
        w = Writer(fh)
        w.start(profile="ros2", library="test")
        w.finish()
    with pytest.raises(LogError, match=r"empty\.mcap: the log holds no topics"):
        open_log(path, ReadOptions.build(topic_args=["imu=/imu"]))
