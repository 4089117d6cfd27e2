"""ROS 1 and ROS 2 bags written by rosbags' writers, and the real ROS 1 bags in ../shared/data.

Expected values are what was written (after the documented frame conversion) or what rosbags'
own reader and deserialiser give for the same file.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.rosbag1 import Reader as Bag1Reader
from rosbags.rosbag1 import Writer as Bag1Writer
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Bag2Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from wrenchid.cli import main
from wrenchid.errors import LogError, StreamMissing
from wrenchid.frames import world_quat_ros_to_ned
from wrenchid.logs import open_log
from wrenchid.logs.wire.msgdef import builtin_definition, parse_schema
from wrenchid.logs.wire.rosbag1 import index_from_rosbags, read_index
from wrenchid.recording import ReadOptions

T0 = 1_600_000_000_000_000_000
MS = 1_000_000
ROBOT_LOCALIZATION = Path(__file__).resolve().parents[2].parent / "shared" / "data" / \
    "robot_localization" / "test"


def store_for(ros1: bool) -> Any:
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    if ros1:
        store.register(get_types_from_msg(
            "Header header\nfloat64[] angles\nfloat64[] angular_velocities\nfloat64[] normalized\n",
            "mav_msgs/msg/Actuators"))
    else:
        store.register(get_types_from_msg(
            "std_msgs/Header header\nfloat64[] position\nfloat64[] velocity\n"
            "float64[] normalized\n", "actuator_msgs/msg/Actuators"))
    return store


class Msgs:
    """Builds rosbags message objects for ROS 1 or ROS 2."""

    def __init__(self, ros1: bool) -> None:
        self.ros1 = ros1
        self.store = store_for(ros1)
        self.t = self.store.types

    def header(self, t_ns: int, frame: str = "base_link") -> Any:
        stamp = self.t["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9)
        if self.ros1:
            return self.t["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame)
        return self.t["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    def vec(self, v) -> Any:
        return self.t["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def imu(self, t_ns: int, acc, gyro, q_xyzw) -> Any:
        q = self.t["geometry_msgs/msg/Quaternion"](*map(float, q_xyzw))
        z9 = np.zeros(9)
        return self.t["sensor_msgs/msg/Imu"](
            header=self.header(t_ns, "imu"), orientation=q, orientation_covariance=z9,
            angular_velocity=self.vec(gyro), angular_velocity_covariance=z9,
            linear_acceleration=self.vec(acc), linear_acceleration_covariance=z9)

    def actuators(self, t_ns: int, w) -> tuple[str, Any]:
        e = np.zeros(0)
        if self.ros1:
            return "mav_msgs/msg/Actuators", self.t["mav_msgs/msg/Actuators"](
                header=self.header(t_ns), angles=e, angular_velocities=np.asarray(w),
                normalized=e)
        return "actuator_msgs/msg/Actuators", self.t["actuator_msgs/msg/Actuators"](
            header=self.header(t_ns), position=e, velocity=np.asarray(w), normalized=e)

    def serialize(self, msg: Any, typ: str) -> bytes:
        if self.ros1:
            return bytes(self.store.serialize_ros1(msg, typ))
        return bytes(self.store.serialize_cdr(msg, typ))


def flight(n: int, ros1: bool, rng: np.random.Generator):
    m = Msgs(ros1)
    acc = rng.normal(0, 1, (n, 3)) + np.array([0.0, 0.0, 9.81])
    gyro = rng.normal(0, 0.1, (n, 3))
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    w = 400 + rng.normal(0, 5, (n // 2, 4))
    t = T0 + np.arange(n) * MS
    msgs = [(int(t[i]) + 100_000, "/imu", "sensor_msgs/msg/Imu",
             m.imu(int(t[i]), acc[i], gyro[i], q[i])) for i in range(n)]
    for i in range(n // 2):
        typ, a = m.actuators(int(t[2 * i]), w[i])
        msgs.append((int(t[2 * i]) + 150_000, "/motor_speed", typ, a))
    msgs.sort(key=lambda x: x[0])
    return m, msgs, t, acc, gyro, q, w


def write_bag1(path: Path, m: Msgs, msgs, compression: str = "none",
               chunk: int = 4000) -> Path:
    w = Bag1Writer(path)
    if compression != "none":
        w.set_compression(getattr(Bag1Writer.CompressionFormat, compression.upper()))
    w.chunk_threshold = chunk
    w.open()
    conns: dict[str, Any] = {}
    for t, topic, typ, msg in msgs:
        if topic not in conns:
            conns[topic] = w.add_connection(topic, typ, typestore=m.store)
        w.write(conns[topic], t, m.serialize(msg, typ))
    w.close()
    return path


def write_bag2(path: Path, m: Msgs, msgs, storage: StoragePlugin) -> Path:
    w = Bag2Writer(path, version=9, storage_plugin=storage)
    w.open()
    conns: dict[str, Any] = {}
    for t, topic, typ, msg in msgs:
        if topic not in conns:
            conns[topic] = w.add_connection(topic, typ, typestore=m.store)
        w.write(conns[topic], t, m.serialize(msg, typ))
    w.close()
    return path


def check_values(rec, t, acc, gyro, q, w) -> None:
    imu = rec.stream("imu")
    np.testing.assert_array_equal(imu.values[:, :3], acc * [1, -1, -1])
    np.testing.assert_array_equal(imu.values[:, 3:], gyro * [1, -1, -1])
    np.testing.assert_array_equal(imu.t_ns, t)
    assert imu.source.stamp == "header" and imu.source.frame == "ros"
    np.testing.assert_allclose(rec.stream("attitude").values,
                               world_quat_ros_to_ned(q[:, [3, 0, 1, 2]]), atol=1e-15)
    np.testing.assert_array_equal(rec.stream("rotor_speed").values, w)


# --------------------------------------------------------------------------------------------
# ROS 1


@pytest.mark.parametrize("compression", ["none", "bz2", "lz4"])
def test_ros1_bag_round_trip(tmp_path, rng, compression):
    m, msgs, t, acc, gyro, q, w = flight(300, True, rng)
    path = write_bag1(tmp_path / "f.bag", m, msgs, compression)
    rec = open_log(path)
    assert rec.format == "bag1" and rec.metadata["indexed"] is True
    assert rec.metadata["chunks"] > 5
    check_values(rec, t, acc, gyro, q, w)
    info = {ti.topic: ti for ti in rec.topics}
    assert (info["/imu"].msgtype, info["/imu"].count) == ("sensor_msgs/msg/Imu", 300)
    assert info["/motor_speed"].msgtype == "mav_msgs/msg/Actuators"
    assert info["/imu"].first_ns == t[0] + 100_000
    assert rec.issues == ()


def test_ros1_topic_table_needs_no_chunk(tmp_path, rng):
    m, msgs, *_ = flight(200, True, rng)
    path = write_bag1(tmp_path / "f.bag", m, msgs, "bz2")
    full = open_log(path)
    table = open_log(path, ReadOptions(streams=frozenset()))
    assert table.metadata["chunks"] == 0 and table.streams == {}
    assert [(t.topic, t.count, t.first_ns, t.last_ns, t.stream) for t in table.topics] == \
        [(t.topic, t.count, t.first_ns, t.last_ns, t.stream) for t in full.topics]


def _intact_counts(path: Path, cut: int) -> int:
    """Messages in the chunks that end before byte ``cut`` (rosbags' view of the whole bag)."""
    with Bag1Reader(path) as r:
        return sum(sum(ci.connection_counts.values()) for ci in r.chunk_infos
                   if r.chunks[ci.pos].datapos + r.chunks[ci.pos].datasize <= cut)


def test_truncated_ros1_bag_reads_the_intact_chunks(tmp_path, rng):
    m, msgs, *_ = flight(400, True, rng)
    whole = write_bag1(tmp_path / "whole.bag", m, msgs, "lz4")
    data = whole.read_bytes()
    cut_at = int(len(data) * 0.5)
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[:cut_at])
    digest = hashlib.sha256(cut.read_bytes()).hexdigest()
    rec = open_log(cut)
    expected = _intact_counts(whole, cut_at)
    assert 0 < expected < 600
    assert sum(t.count for t in rec.topics) == expected
    assert rec.metadata["indexed"] is False
    assert [i.kind for i in rec.issues] == ["truncated"]
    assert "cut.bag: the bag index is unusable" in rec.issues[0].message
    assert "the file is truncated" in rec.issues[0].message
    assert hashlib.sha256(cut.read_bytes()).hexdigest() == digest
    with pytest.raises(LogError, match=r"strict mode"):
        open_log(cut, ReadOptions(strict=True))


def test_unindexed_ros1_bag_is_scanned(tmp_path, rng):
    m, msgs, t, acc, gyro, q, w = flight(200, True, rng)
    path = write_bag1(tmp_path / "f.bag", m, msgs)
    data = bytearray(path.read_bytes())
    at = data.index(b"index_pos=") + len(b"index_pos=")
    data[at:at + 8] = b"\x00" * 8  # what a recorder killed before closing leaves
    path.write_bytes(bytes(data))
    rec = open_log(path)
    check_values(rec, t, acc, gyro, q, w)
    assert [i.kind for i in rec.issues] == ["other"]
    assert "not indexed" in rec.issues[0].message


def test_corrupt_ros1_chunk_is_skipped(tmp_path, rng):
    m, msgs, *_ = flight(400, True, rng)
    path = write_bag1(tmp_path / "f.bag", m, msgs, "bz2")
    with Bag1Reader(path) as r:
        ci = r.chunk_infos[2]
        ch = r.chunks[ci.pos]
        lost = sum(ci.connection_counts.values())
    data = bytearray(path.read_bytes())
    for k in range(ch.datapos + 20, ch.datapos + 40):
        data[k] ^= 0xA5
    path.write_bytes(bytes(data))
    rec = open_log(path)
    assert [i.kind for i in rec.issues] == ["corrupt"]
    assert f"chunk at byte {ci.pos}" in rec.issues[0].message
    assert len(rec.stream("imu")) + len(rec.stream("rotor_speed")) == 600 - lost


def test_bag_without_imu(tmp_path, rng):
    m, msgs, *_ = flight(20, True, rng)
    path = write_bag1(tmp_path / "f.bag", m, [x for x in msgs if x[1] != "/imu"])
    rec = open_log(path)
    with pytest.raises(StreamMissing, match=r"f\.bag: stream imu \(needed for replay\) not "
                                            r"found; topics present: /motor_speed"):
        rec.stream("imu", purpose="replay")


# --------------------------------------------------------------------------------------------
# ROS 2


@pytest.mark.parametrize("storage", [StoragePlugin.SQLITE3, StoragePlugin.MCAP])
def test_ros2_bag_round_trip(tmp_path, rng, storage):
    m, msgs, t, acc, gyro, q, w = flight(300, False, rng)
    path = write_bag2(tmp_path / "bag", m, msgs, storage)
    rec = open_log(path)
    assert rec.format == "bag2"
    assert rec.metadata["storage"] == ("sqlite3" if storage == StoragePlugin.SQLITE3 else "mcap")
    check_values(rec, t, acc, gyro, q, w)
    assert {ti.topic: ti.count for ti in rec.topics} == {"/imu": 300, "/motor_speed": 150}
    assert rec.issues == ()
    # the topic table alone
    table = open_log(path, ReadOptions(streams=frozenset()))
    assert [(x.topic, x.count, x.first_ns, x.last_ns) for x in table.topics] == \
        [(x.topic, x.count, x.first_ns, x.last_ns) for x in rec.topics]


def test_ros2_bag_from_its_db3_file(tmp_path, rng):
    m, msgs, t, acc, gyro, q, w = flight(40, False, rng)
    path = write_bag2(tmp_path / "bag", m, msgs, StoragePlugin.SQLITE3)
    db3 = next(path.glob("*.db3"))
    check_values(open_log(db3), t, acc, gyro, q, w)


def test_ros2_bag_with_a_missing_file(tmp_path, rng):
    m, msgs, *_ = flight(10, False, rng)
    path = write_bag2(tmp_path / "bag", m, msgs, StoragePlugin.SQLITE3)
    next(path.glob("*.db3")).unlink()
    with pytest.raises(LogError, match=r"metadata\.yaml lists files that are missing"):
        open_log(path)


def test_standard_definitions_for_bags_that_store_none():
    text = builtin_definition("sensor_msgs/msg/Imu", "ros2")
    assert text is not None
    reg = parse_schema("sensor_msgs/msg/Imu", text, "ros2")
    assert [f.name for f in reg.get(reg.root).fields][:2] == ["header", "orientation"]
    assert builtin_definition("nobody_msgs/msg/Nothing", "ros2") is None


# --------------------------------------------------------------------------------------------
# the real bags


def _rosbags_imu(path: Path, topic: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Header stamps, specific force and rate of an Imu topic, decoded by rosbags."""
    store = get_typestore(Stores.ROS1_NOETIC)
    t, acc, gyro = [], [], []
    with Bag1Reader(path) as r:
        conns = [c for c in r.connections if c.topic == topic]
        for c, _, raw in r.messages(connections=conns):
            msg = store.deserialize_ros1(raw, c.msgtype)
            t.append(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)
            a, g = msg.linear_acceleration, msg.angular_velocity
            acc.append([a.x, a.y, a.z])
            gyro.append([g.x, g.y, g.z])
    return np.array(t), np.array(acc), np.array(gyro)


@pytest.mark.shared_data
def test_real_ardrone_bag():
    path = ROBOT_LOCALIZATION / "test3_groovy-devel_ardrone.bag"
    with Bag1Reader(path) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
        duration_s = r.duration * 1e-9
    rec = open_log(path)
    assert {t.topic: t.count for t in rec.topics} == counts  # 25217 each
    assert rec.duration_s == pytest.approx(duration_s, abs=0.01)  # 137.8 s
    imu = rec.stream("imu")
    info = {t.topic: t for t in rec.topics}["/ardrone/imu"]
    # the README's 183 Hz is the mean rate; the median interval is shorter (bursty delivery)
    assert len(imu) / ((imu.t_ns[-1] - imu.t_ns[0]) * 1e-9) == pytest.approx(183, abs=2)
    assert info.rate_hz > 150
    t, acc, gyro = _rosbags_imu(path, "/ardrone/imu")
    order = np.argsort(t, kind="stable")
    keep = np.concatenate([np.diff(t[order]) != 0, [True]])  # last of equal stamps
    np.testing.assert_array_equal(imu.t_ns, t[order][keep])
    np.testing.assert_array_equal(imu.values[:, :3], (acc * [1, -1, -1])[order][keep])
    np.testing.assert_array_equal(imu.values[:, 3:], (gyro * [1, -1, -1])[order][keep])
    # a hovering / resting quadrotor: specific force about g, pointing up (-z in FRD)
    assert np.median(np.linalg.norm(imu.values[:, :3], axis=1)) == pytest.approx(9.81, abs=0.6)
    assert np.median(imu.values[:, 2]) < -8.5
    assert rec.stream("attitude").source.topic == "/ardrone/imu"
    assert rec.stream("position").source.topic == "/ardrone/odometry/raw"


@pytest.mark.shared_data
def test_real_jackal_bag():
    path = ROBOT_LOCALIZATION / "test2.bag"
    rec = open_log(path)
    info = {t.topic: t for t in rec.topics}
    assert info["/imu/data"].count == 3061
    assert info["/imu/data"].rate_hz == pytest.approx(50.0, rel=0.01)
    imu = rec.stream("imu")
    assert len(imu) == 3061
    _, acc, _ = _rosbags_imu(path, "/imu/data")
    np.testing.assert_array_equal(imu.values[:, :3], acc * [1, -1, -1])
    assert np.median(imu.values[:, 2]) == pytest.approx(-9.8, abs=0.3)  # a ground robot
    # wheel odometry gives attitude (over the IMU's orientation), position and velocity
    assert {rec.stream(s).source.topic for s in ("attitude", "position", "velocity")} == \
        {"/jackal_velocity_controller/odom"}
    assert np.abs(rec.stream("velocity").values[:, 2]).max() < 1e-9  # it drives on the ground


@pytest.mark.shared_data
def test_inspect_cli_on_the_ardrone_bag(capsys):
    path = ROBOT_LOCALIZATION / "test3_groovy-devel_ardrone.bag"
    assert main(["inspect", str(path)]) == 0
    out = capsys.readouterr().out
    assert "format:    bag1" in out and "/ardrone/imu" in out and "25217" in out
    assert main(["inspect", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert {t["topic"]: t["count"] for t in doc["topics"]} == {"/ardrone/imu": 25217,
                                                               "/ardrone/odometry/raw": 25217}
    assert doc["streams"]["imu"]["topic"] == "/ardrone/imu"
    assert math.isclose(doc["duration_s"], 137.8, abs_tol=0.1)


def _assert_same_index(path: Path) -> None:
    ours = read_index(path)
    with Bag1Reader(path) as r:
        ref = index_from_rosbags(r)
    assert [c[:3] for c in ours.connections] == [c[:3] for c in ref.connections]
    assert [c[3] for c in ours.connections] == [c[3] for c in ref.connections]
    assert {k: v[:2] for k, v in ours.chunks.items()} == {k: v[:2] for k, v in ref.chunks.items()}
    assert set(ours.entries) == set(ref.entries)
    for cid, arr in ref.entries.items():
        np.testing.assert_array_equal(ours.entries[cid], arr)


def test_vectorised_index_reader_matches_rosbags(tmp_path, rng):
    m, msgs, *_ = flight(300, True, rng)
    _assert_same_index(write_bag1(tmp_path / "f.bag", m, msgs, "lz4", chunk=2000))


@pytest.mark.shared_data
@pytest.mark.parametrize("name", ["test3_groovy-devel_ardrone.bag", "test2.bag"])
def test_vectorised_index_reader_matches_rosbags_on_real_bags(name):
    _assert_same_index(ROBOT_LOCALIZATION / name)


def test_empty_and_mislabelled_bags(tmp_path):
    empty = tmp_path / "e.bag"
    empty.write_bytes(b"")
    with pytest.raises(LogError, match="empty"):
        open_log(empty)
    wrong = tmp_path / "w.bag"
    wrong.write_bytes(b"PK\x03\x04" + b"\x00" * 100)
    with pytest.raises(LogError, match="suffix says ROS 1 bag"):
        open_log(wrong)


def test_ros1_messages_in_an_mcap_file(tmp_path, rng):
    from mcap.writer import Writer as McapWriter

    m, msgs, t, acc, gyro, q, w = flight(60, True, rng)
    path = tmp_path / "ros1.mcap"
    with path.open("wb") as fh:
        mw = McapWriter(fh)
        mw.start(profile="ros1", library="test")
        chans = {}
        for _, topic, typ, _ in msgs:
            if topic not in chans:
                text, _ = m.store.generate_msgdef(typ, ros_version=1)
                sid = mw.register_schema(typ.replace("/msg/", "/"), "ros1msg", text.encode())
                chans[topic] = mw.register_channel(topic, "ros1", sid)
        for tt, topic, typ, msg in msgs:
            mw.add_message(chans[topic], log_time=tt, data=m.serialize(msg, typ), publish_time=tt)
        mw.finish()
    rec = open_log(path)
    check_values(rec, t, acc, gyro, q, w)


@pytest.mark.parametrize("fmt", ["bag1", "bag2-sqlite3"])
def test_an_index_list_in_a_bag(tmp_path, rng, fmt):
    """The listed elements of a rotor-speed array, in the listed order, from a ROS 1 bag and a
    ROS 2 sqlite3 bag (the same field paths as in MCAP)."""
    ros1 = fmt == "bag1"
    m, msgs, _t, _acc, _gyro, _q, w = flight(100, ros1, rng)
    path = (write_bag1(tmp_path / "f.bag", m, msgs) if ros1
            else write_bag2(tmp_path / "bag", m, msgs, StoragePlugin.SQLITE3))
    name = "angular_velocities" if ros1 else "velocity"
    rec = open_log(path, ReadOptions.build(topic_args=[f"rotor_speed=/motor_speed:{name}[3,1]"]))
    np.testing.assert_array_equal(rec.stream("rotor_speed").values, w[:, [3, 1]])
