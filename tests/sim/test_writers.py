"""Simulated logs read back by independent readers (mcap + mcap_ros2, rosbags) and by wrenchid's
own readers, with the REP-103 conversions checked against physics."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from wrenchid.frames import GRAVITY
from wrenchid.sim.runner import SimResult, simulate
from wrenchid.sim.scenarios import build
from wrenchid.sim.truth import sensor_streams
from wrenchid.sim.writers import TOPICS, write_log

sys.path.insert(0, str(Path(__file__).parent))
from motor_closed_form import run_means


@pytest.fixture(scope="module")
def hover_run() -> SimResult:
    return simulate(build("hover", duration=0.6), seed=3)


@pytest.fixture(scope="module")
def stand_run() -> SimResult:
    return simulate(build("ft-stand", duration=4.0), seed=3)


def _mcap_messages(path: Path) -> dict[str, list]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: dict[str, list] = {}
    with path.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            out.setdefault(channel.topic, []).append((schema.name, message.log_time, decoded))
    return out


def test_mcap_read_by_the_mcap_library(tmp_path, hover_run):
    streams = sensor_streams(hover_run)
    path = write_log(tmp_path, "mcap", streams)
    msgs = _mcap_messages(path)
    assert set(msgs) == {TOPICS[k] for k in ("imu", "mocap_pose", "mocap_twist", "rotor_speed",
                                             "actuator_command", "rotor_current",
                                             "wrench_command")}
    imu = msgs["/imu"]
    assert imu[0][0] == "sensor_msgs/msg/Imu"
    assert len(imu) == len(streams["imu"])
    # a hovering vehicle's accelerometer reads +g along the FLU z axis (specific force up)
    acc = np.array([[m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z]
                    for _, _, m in imu])
    assert np.median(acc[:, 2]) == pytest.approx(GRAVITY, abs=0.1)
    np.testing.assert_allclose(acc[:, 0], streams["imu"].values[:, 0])
    np.testing.assert_allclose(acc[:, 1:], -streams["imu"].values[:, 1:3])
    # header stamp = log time = the stream's stamp
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, _, m in imu])
    np.testing.assert_array_equal(stamps, streams["imu"].t_ns)
    np.testing.assert_array_equal([t for _, t, _ in imu], streams["imu"].t_ns)
    # the vehicle is 1 m up: ENU z = +1
    pose = msgs["/mocap/pose"]
    z = np.array([m.pose.position.z for _, _, m in pose])
    assert np.all(np.abs(z - 1.0) < 0.01)
    # level, yaw 0 (facing north): in ENU the FLU body faces +y, i.e. yaw +90°
    q = pose[0][2].pose.orientation
    assert q.w == pytest.approx(np.sqrt(0.5), abs=0.01)
    assert q.z == pytest.approx(np.sqrt(0.5), abs=0.01)
    # rotor speeds in actuator_msgs/Actuators.velocity, defined inside the file
    act = msgs["/motor_speed"]
    assert act[0][0] == "actuator_msgs/msg/Actuators"
    w = np.array([list(m.velocity) for _, _, m in act])
    np.testing.assert_allclose(w, streams["rotor_speed"].values)
    cur = msgs["/motor_current"]
    assert cur[0][0] == "wrenchid_msgs/msg/MotorCurrents"
    np.testing.assert_allclose([list(m.current) for _, _, m in cur],
                               streams["rotor_current"].values)


def test_ft_wrench_is_logged_in_the_sensor_frame(tmp_path, stand_run):
    """The F/T message is in the sensor axes: moving it to the body origin with the vehicle's
    ft_sensor pose gives back the mount wrench −(τ + gravity) averaged over each sample's
    interval, computed independently (the exact first-order response of the motors over each
    period, through Vehicle.control_wrench: B mean(ω²) + B_r Δω/h)."""
    from wrenchid.frames import transform_wrench

    r = stand_run
    vehicle = r.vehicle
    streams = sensor_streams(r)
    path = write_log(tmp_path, "mcap", streams)
    msgs = _mcap_messages(path)["/ft_sensor/wrench"]
    assert msgs[0][2].header.frame_id == "ft_sensor"
    f_s = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z] for *_, m in msgs])
    m_s = np.array([[m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z] for *_, m in msgs])
    ft = vehicle.ft_sensor
    f_b, m_b = transform_wrench(f_s, m_s, ft.rotation, ft.position)
    # the true mean wrench of each sample's period (the stand logs at its loop rate)
    stride = round(r.scenario.rate_hz / r.scenario.sensors.ft.rate_hz)
    assert stride == 1
    ticks = np.arange(0, r.n, stride)[: len(msgs)]
    cf = run_means(r)
    tau = vehicle.control_wrench(np.sqrt(cf["w2"][ticks]), rotor_accel=cf["wdot"][ticks])
    weight = np.array([0.0, 0.0, vehicle.mass * GRAVITY])
    expected_f = -(tau[:, :3] + weight)
    expected_m = -(tau[:, 3:] + np.cross(vehicle.cog, weight))
    spec = r.scenario.sensors.ft
    bias = np.asarray(spec.bias)
    f_bias, m_bias = transform_wrench(bias[None, :3], bias[None, 3:], ft.rotation, ft.position)
    err_f = f_b - expected_f - f_bias
    err_m = m_b - expected_m - m_bias
    # what is left is the sensor noise (0.05 N, 0.002 N·m per sensor axis)
    assert np.abs(err_f.mean(axis=0)).max() < 0.01
    assert err_f.std(axis=0).max() == pytest.approx(0.05, rel=0.15)
    assert np.abs(err_m.mean(axis=0)).max() < 0.002
    # the rotors really spun: thrust well above the noise
    assert np.abs(expected_f[:, 2]).max() > 10.0


@pytest.mark.parametrize("fmt", ["bag1", "bag2"])
def test_bags_read_by_rosbags(tmp_path, hover_run, fmt):
    from rosbags.highlevel import AnyReader

    streams = sensor_streams(hover_run)
    path = write_log(tmp_path, fmt, streams)
    with AnyReader([path]) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert "/imu" in conns and "/motor_speed" in conns
        expected = "mav_msgs/msg/Actuators" if fmt == "bag1" else "actuator_msgs/msg/Actuators"
        assert conns["/motor_speed"].msgtype == expected
        n_imu = 0
        speeds = []
        for conn, stamp, raw in reader.messages(connections=[conns["/imu"], conns["/motor_speed"]]):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/imu":
                n_imu += 1
                assert msg.linear_acceleration.z == pytest.approx(GRAVITY, abs=0.5)
            else:
                speeds.append(msg.angular_velocities if fmt == "bag1" else msg.velocity)
                assert stamp == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
    assert n_imu == len(streams["imu"])
    np.testing.assert_allclose(np.array(speeds), streams["rotor_speed"].values)


def test_csv_round_trip_through_the_wrenchid_reader(tmp_path, hover_run):
    from wrenchid.logs import open_log

    streams = sensor_streams(hover_run)
    path = write_log(tmp_path, "csv", streams)
    rec = open_log(path)
    for name in ("imu", "rotor_speed", "position"):
        np.testing.assert_array_equal(rec.streams[name].t_ns, streams[name].t_ns)
        np.testing.assert_allclose(rec.streams[name].values, streams[name].values, rtol=1e-15)


@pytest.mark.parametrize("fmt", ["mcap", "bag1", "bag2"])
def test_logs_read_by_the_wrenchid_readers(tmp_path, hover_run, fmt):
    from wrenchid.logs import open_log
    from wrenchid.recording import ReadOptions
    from wrenchid.sim.writers import READ_TOPICS

    streams = sensor_streams(hover_run)
    path = write_log(tmp_path, fmt, streams)
    rec = open_log(path, ReadOptions.build(topic_args=[f"{k}={v}" for k, v in
                                                       READ_TOPICS.items()]))
    assert rec.format == fmt
    for name in ("velocity", "rotor_current"):
        np.testing.assert_allclose(rec.streams[name].values, streams[name].values, atol=1e-12)
    # back in NED/FRD: the same numbers the simulator produced
    np.testing.assert_allclose(rec.streams["imu"].values, streams["imu"].values, atol=1e-12)
    np.testing.assert_allclose(rec.streams["rotor_speed"].values,
                               streams["rotor_speed"].values, atol=1e-12)
    np.testing.assert_allclose(rec.streams["position"].values, streams["position"].values,
                               atol=1e-12)


def test_write_log_leaves_nothing_behind_on_failure(tmp_path, hover_run):
    from wrenchid.errors import ConfigError

    with pytest.raises(ConfigError, match="`fmt`: expected one of mcap, bag1, bag2, csv"):
        write_log(tmp_path, "hdf5", sensor_streams(hover_run))
    assert list(tmp_path.iterdir()) == []


def test_ft_stand_read_by_the_wrenchid_reader_with_the_sensor_pose(tmp_path, stand_run):
    """wrenchid's reader moves the logged F/T wrench to the body origin with the vehicle's
    ft_sensor: the result is the mount wrench −(τ + gravity) of the truth, plus the sensor bias
    (moved the same way) and the noise."""
    from wrenchid.frames import transform_wrench
    from wrenchid.logs import open_log
    from wrenchid.recording import ReadOptions

    r = stand_run
    vehicle = r.vehicle
    path = write_log(tmp_path, "mcap", sensor_streams(r))
    rec = open_log(path, ReadOptions.build(vehicle))
    ft = rec.streams["ft_wrench"]
    stride = round(r.scenario.rate_hz / r.scenario.sensors.ft.rate_hz)
    ticks = (ft.t_ns - r.t_ns[0]) // round(r.dt * 1e9)
    assert np.all(ticks % stride == 0)
    bias = np.asarray(r.scenario.sensors.ft.bias)
    f_bias, m_bias = transform_wrench(bias[None, :3], bias[None, 3:], vehicle.ft_sensor.rotation,
                                      vehicle.ft_sensor.position)
    err = ft.values - r.mount[ticks] - np.hstack([f_bias, m_bias])
    assert np.abs(err[:, :3]).max() < 6 * 0.05 + 0.01
    assert np.abs(err[:, 3:]).max() < 6 * 0.002 * 3 + 0.005


@pytest.mark.parametrize("ros1", [False, True], ids=["cdr", "ros1"])
def test_bulk_serialisation_equals_the_per_message_serialiser(stand_run, ros1):
    """The template-and-columns serialisation gives, for every message of every topic, the
    bytes of rosbags' own serialiser for that message."""
    import struct

    from wrenchid.sim import writers

    m = writers._Messages(ros1)
    streams = sensor_streams(stand_run)
    topics = writers._ros_topics(streams, m)
    assert {tp.topic for tp in topics} >= {"/imu", "/ft_sensor/wrench", "/motor_current"}
    calls = 0
    serialize = m.serialize

    def counting(msg, msgtype):
        nonlocal calls
        calls += 1
        return serialize(msg, msgtype)

    for tp in topics:
        calls = 0
        m.serialize = counting
        rows = writers._serialized(tp, m)
        m.serialize = serialize
        # the bulk path: one template and two checks, not one call per message
        assert calls == 3, tp.topic
        assert len(rows) == len(tp.stamps)
        for i in range(len(rows)):
            direct = serialize(tp.make(tp.columns[i], int(tp.stamps[i]), i + 1), tp.msgtype)
            assert rows[i] == direct, (tp.topic, i)
        assert struct.pack("<d", 1000.123456789) not in rows[0]


@pytest.mark.parametrize("fmt", ["mcap", "bag1", "bag2", "csv"])
def test_a_log_never_appears_without_its_truth(tmp_path, hover_run, monkeypatch, fmt):
    """write_outputs writes the log, truth, vehicle and scenario files in one transaction: when
    the truth cannot be written, no log appears either (in a new directory nothing at all, in
    one holding an earlier run that run's files unchanged), and no temporary file remains."""
    from wrenchid.sim import truth as truth_module
    from wrenchid.sim.output import write_outputs

    earlier = tmp_path / "earlier"
    write_outputs(hover_run, earlier, "mcap" if fmt != "mcap" else "csv")
    before = {p.relative_to(earlier): p.read_bytes() for p in earlier.rglob("*") if p.is_file()}

    def full_disk(*args: object, **kwargs: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(truth_module.pq, "write_table", full_disk)
    for target in (tmp_path / "fresh", earlier):
        with pytest.raises(OSError, match="No space left"):
            write_outputs(hover_run, target, fmt)
    assert not (tmp_path / "fresh").exists()
    after = {p.relative_to(earlier): p.read_bytes() for p in earlier.rglob("*") if p.is_file()}
    assert after == before
    assert sorted(p.name for p in earlier.iterdir()) == sorted({p.parts[0] for p in before})
    monkeypatch.undo()
    paths = write_outputs(hover_run, earlier, fmt)
    assert all(p.exists() for p in paths.values())
    assert not [p for p in earlier.iterdir() if p.name.startswith(".")]
