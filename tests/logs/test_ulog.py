"""The PX4 ULog reader against real logs, with pyulog's own arrays as the independent reference.

pyulog has no writer, so the real files in ../shared/data are the fixtures; truncated files are
prefixes of them copied into tmp_path. Layouts the real files lack (the 12-ESC ``esc_status``,
``vehicle_odometry`` with a body-frame velocity) are written by :class:`ULogWriter`, a minimal
writer that follows the ULog file-format specification byte for byte and is read back by pyulog.
"""

from __future__ import annotations

import json
import math
import struct
from pathlib import Path

import numpy as np
import pytest
from pyulog import ULog

from wrenchid.cli import main
from wrenchid.errors import LogError
from wrenchid.frames import quat_rotate, slerp
from wrenchid.logs import open_log
from wrenchid.logs.ulog import read
from wrenchid.recording import ReadOptions, parse_topic_overrides

RPM = 2.0 * math.pi / 60.0


def _sample(shared: Path) -> Path:
    return shared / "pyulog" / "test" / "sample.ulg"


def _events(shared: Path) -> Path:
    return shared / "pyulog" / "test" / "sample_px4_events.ulg"


def _robologs(shared: Path) -> Path:
    base = shared / "robologs-px4-actions" / "actions" / "ulog_to_csv"
    return base / "test" / "input" / "test.ulg"


def _opts(*topics: str, **kw: object) -> ReadOptions:
    return ReadOptions(topics=parse_topic_overrides(topics), **kw)  # type: ignore[arg-type]


# ------------------------------------------------------------------------------------------
# sample.ulg: a real AUAV-X21, 69 s, disarmed on the ground


@pytest.mark.shared_data
def test_sample_counts_and_values_match_pyulog(shared_data: Path) -> None:
    path = _sample(shared_data)
    ref = ULog(str(path))
    rec = read(path, ReadOptions())
    assert rec.format == "ulog"
    # every message of the log is listed with pyulog's count
    want = {d.name if d.multi_id == 0 else f"{d.name}.{d.multi_id}": len(d.data["timestamp"])
            for d in ref.data_list}
    assert {t.topic: t.count for t in rec.topics} == want
    sc = ref.get_dataset("sensor_combined").data
    imu = rec.streams["imu"]
    assert len(imu) == len(sc["timestamp"]) == 17070
    np.testing.assert_array_equal(imu.t_ns, sc["timestamp"].astype(np.int64) * 1000)
    np.testing.assert_array_equal(imu.values[:, 0], sc["accelerometer_m_s2[0]"].astype(float))
    np.testing.assert_array_equal(imu.values[:, 5], sc["gyro_rad[2]"].astype(float))
    # ~248 Hz: the median interval of pyulog's own stamps
    assert imu.rate_hz == pytest.approx(1e6 / np.median(np.diff(sc["timestamp"])), rel=1e-9)
    assert 240 < imu.rate_hz < 255
    assert rec.duration_s == pytest.approx(69.0, abs=0.5)
    assert imu.source.frame == "ned"
    # dropouts are reported with pyulog's count
    assert any(i.kind == "gap" and f"{len(ref.dropouts)} logging dropouts" in i.message
               for i in rec.issues)


@pytest.mark.shared_data
def test_sample_specific_force_on_the_ground_is_minus_g(shared_data: Path) -> None:
    """Disarmed on the ground, the specific force in NED is (0, 0, -g): a physics check."""
    rec = read(_sample(shared_data), ReadOptions())
    imu, att = rec.streams["imu"], rec.streams["attitude"]
    q = slerp(imu.t_ns * 1e-9, att.t_ns * 1e-9, att.values)
    f_world = quat_rotate(q, imu.values[:, :3]).mean(axis=0)
    # a real MEMS accelerometer: 2 % scale/bias tolerance on g, 0.15 m/s² horizontally
    # (attitude estimate error of ~1 degree tilts g by 0.17 m/s²)
    assert f_world[2] == pytest.approx(-9.81, abs=0.2)
    assert np.hypot(f_world[0], f_world[1]) < 0.15
    # at rest the gyro reads nothing but bias
    assert np.linalg.norm(imu.values[:, 3:].mean(axis=0)) < 0.02
    # unit quaternions (w, x, y, z) whose tilt agrees with the direction of gravity the
    # accelerometer sees (the board sits about 7 degrees off level): within half a degree
    np.testing.assert_allclose(np.linalg.norm(att.values, axis=1), 1.0, atol=1e-6)
    a = imu.values[:, :3]
    tilt_acc = np.degrees(np.arccos(-a[:, 2] / np.linalg.norm(a, axis=1)))
    tilt_att = np.degrees(np.arccos(1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2)))
    assert np.median(tilt_acc) == pytest.approx(np.median(tilt_att), abs=0.5)
    assert 3 < np.median(tilt_att) < 12


@pytest.mark.shared_data
def test_sample_invalid_local_position_is_dropped_and_reported(shared_data: Path) -> None:
    ref = ULog(str(_sample(shared_data))).get_dataset("vehicle_local_position").data
    assert not ref["xy_valid"].any()  # the log's estimator never had a position
    rec = read(_sample(shared_data), ReadOptions())
    assert "position" not in rec.streams and "velocity" not in rec.streams
    assert any("flagged invalid" in i.message and i.where == "position" for i in rec.issues)


@pytest.mark.shared_data
def test_sample_actuator_outputs_normalised_with_the_logs_pwm_limits(shared_data: Path) -> None:
    ref = ULog(str(_sample(shared_data)))
    out = ref.get_dataset("actuator_outputs").data
    rec = read(_sample(shared_data), ReadOptions())
    cmd, pulse = rec.streams["actuator_command"], rec.streams["esc_signal"]
    assert cmd.values.shape[1] == 4  # MAV_TYPE 2: quadrotor, outputs 0..3
    np.testing.assert_array_equal(pulse.values[:, 0], out["output[0]"].astype(float))
    lo, hi = ref.initial_parameters["PWM_MIN"], ref.initial_parameters["PWM_MAX"]
    expect = np.clip((out["output[2]"] - lo) / (hi - lo), 0, 1)
    np.testing.assert_allclose(cmd.values[:, 2], expect)
    assert cmd.unit == "1" and pulse.unit == "µs"


# ------------------------------------------------------------------------------------------
# sample_px4_events.ulg: PX4 SITL, esc_status with 4 motors among 8 ESC slots


@pytest.mark.shared_data
def test_events_rotor_speed_from_the_motor_escs(shared_data: Path) -> None:
    path = _events(shared_data)
    ref = ULog(str(path)).get_dataset("esc_status").data
    funcs = [int(np.max(ref[f"esc[{i}].actuator_function"])) for i in range(8)]
    motors = [i for i in np.argsort(funcs) if 101 <= funcs[i] <= 112]
    assert len(motors) == 4  # 6 ESCs online, 4 of them motors
    rec = read(path, ReadOptions())
    w = rec.streams["rotor_speed"]
    assert w.columns == ("w0", "w1", "w2", "w3") and w.unit == "rad/s"
    for j, slot in enumerate(motors):
        np.testing.assert_allclose(w.values[:, j], np.abs(ref[f"esc[{slot}].esc_rpm"]) * RPM)
    cur = rec.streams["rotor_current"]
    np.testing.assert_allclose(cur.values[:, 1], ref[f"esc[{motors[1]}].esc_current"])
    assert w.source.unit == "rpm"  # PX4's esc_rpm is mechanical RPM


@pytest.mark.shared_data
def test_events_commands_and_landed_state(shared_data: Path) -> None:
    path = _events(shared_data)
    ref = ULog(str(path)).get_dataset("actuator_motors").data
    rec = read(path, ReadOptions())
    u = rec.streams["actuator_command"]
    assert u.values.shape[1] == 4 and u.unit == "1"
    np.testing.assert_array_equal(u.t_ns, ref["timestamp_sample"].astype(np.int64) * 1000)
    np.testing.assert_array_equal(u.values[:, 3], ref["control[3]"].astype(float))
    landed = rec.streams["landed"]
    w = rec.streams["rotor_speed"]
    idx = np.searchsorted(landed.t_ns, w.t_ns, side="right") - 1
    ok = idx >= 0
    on_ground = landed.values[idx[ok], 0] == 1
    # in the air the propellers turn; the simulated IMU on the ground reads (0, 0, -g)
    assert w.values[ok][~on_ground].min() > 50.0
    imu, att = rec.streams["imu"], rec.streams["attitude"]
    first_takeoff = landed.t_ns[np.flatnonzero(landed.values[:, 0] == 0)[0]]
    sel = (imu.t_ns < first_takeoff - 1_000_000_000) & (imu.t_ns > att.t_ns[0])
    q = slerp(imu.t_ns[sel] * 1e-9, att.t_ns * 1e-9, att.values)
    f = quat_rotate(q, imu.values[sel, :3]).mean(axis=0)
    np.testing.assert_allclose(f, [0, 0, -9.81], atol=0.1)


@pytest.mark.shared_data
def test_events_valid_positions_only(shared_data: Path) -> None:
    path = _events(shared_data)
    ref = ULog(str(path)).get_dataset("vehicle_local_position").data
    valid = (ref["xy_valid"] != 0) & (ref["z_valid"] != 0)
    rec = read(path, ReadOptions())
    pos = rec.streams["position"]
    assert len(pos) == int(valid.sum())
    np.testing.assert_array_equal(pos.values[:, 2], ref["z"][valid].astype(float))


@pytest.mark.shared_data
def test_raw_fields_by_path(shared_data: Path) -> None:
    path = _events(shared_data)
    ref = ULog(str(path))
    rec = read(path, _opts("vbat=battery_status:voltage_v", "esc2=esc_status:esc[2].esc_rpm",
                           "gyro=sensor_combined:gyro_rad"))
    np.testing.assert_array_equal(rec.streams["vbat"].values[:, 0],
                                  ref.get_dataset("battery_status").data["voltage_v"])
    np.testing.assert_array_equal(rec.streams["esc2"].values[:, 0],
                                  ref.get_dataset("esc_status").data["esc[2].esc_rpm"])
    assert rec.streams["gyro"].columns == ("value0", "value1", "value2")
    assert rec.streams["vbat"].source.field == "voltage_v"


@pytest.mark.shared_data
def test_multi_instance_topics(shared_data: Path) -> None:
    path = _robologs(shared_data)
    ref = ULog(str(path)).get_dataset("estimator_status", 2).data
    rec = read(path, _opts("ekf2=estimator_status.2:hgt_test_ratio"))
    names = {t.topic for t in rec.topics}
    assert {"estimator_status", "estimator_status.1", "estimator_status.3"} <= names
    np.testing.assert_array_equal(rec.streams["ekf2"].values[:, 0], ref["hgt_test_ratio"])
    # a field that holds only NaN in this instance is an error when asked for by name
    assert np.isnan(ref["pos_test_ratio"]).all()
    with pytest.raises(LogError, match="expected finite samples, got none"):
        read(path, _opts("ekf2=estimator_status.2:pos_test_ratio"))


@pytest.mark.shared_data
def test_empty_esc_status(shared_data: Path) -> None:
    path = _robologs(shared_data)
    ref = ULog(str(path)).get_dataset("esc_status").data
    assert len(ref["timestamp"]) > 0 and not ref["esc_count"].any()
    rec = read(path, ReadOptions())
    assert "rotor_speed" not in rec.streams
    assert any("esc_count = 0" in i.message for i in rec.issues)
    assert "imu" in rec.streams and "landed" in rec.streams


@pytest.mark.shared_data
def test_frame_ros_forces_conversion(shared_data: Path) -> None:
    ned = read(_sample(shared_data), ReadOptions()).streams["imu"]
    ros = read(_sample(shared_data), ReadOptions(frame="ros")).streams["imu"]
    np.testing.assert_array_equal(ros.values[:, [0, 3]], ned.values[:, [0, 3]])
    np.testing.assert_array_equal(ros.values[:, [1, 2, 4, 5]], -ned.values[:, [1, 2, 4, 5]])
    assert ros.source.frame == "ros"


# ------------------------------------------------------------------------------------------
# Bad input


def _message_cut_point(data: bytes, near: int) -> int:
    """A byte offset inside the ULog message that spans ``near`` (not on a boundary)."""
    pos = 16
    while pos < len(data):
        size = struct.unpack_from("<H", data, pos)[0]
        end = pos + 3 + size
        if end > near:
            return pos + 3 + size // 2 if size > 1 else pos + 1
        pos = end
    raise AssertionError("past the end")


@pytest.mark.shared_data
def test_truncated_ulog_reads_the_intact_part(shared_data: Path, tmp_path: Path) -> None:
    data = _sample(shared_data).read_bytes()
    cut = _message_cut_point(data, len(data) // 2)
    p = tmp_path / "cut.ulg"
    p.write_bytes(data[:cut])
    ref = ULog(str(p)).get_dataset("sensor_combined").data
    rec = read(p, ReadOptions())
    assert any(i.kind == "truncated" for i in rec.issues)
    assert len(rec.streams["imu"]) == len(ref["timestamp"])
    assert 0 < len(rec.streams["imu"]) < 17070
    assert p.read_bytes() == data[:cut]
    # the intact file is not reported as truncated
    assert not any(i.kind == "truncated" for i in read(_sample(shared_data), ReadOptions()).issues)


@pytest.mark.shared_data
def test_ulog_cut_before_any_data(shared_data: Path, tmp_path: Path) -> None:
    p = tmp_path / "head.ulg"
    p.write_bytes(_sample(shared_data).read_bytes()[:2000])
    with pytest.raises(LogError, match=r"head\.ulg: expected logged messages, got none"):
        read(p, ReadOptions())


@pytest.mark.parametrize("content", [b"", b"ULog\x01\x12"])
def test_empty_or_garbled_ulog(tmp_path: Path, content: bytes) -> None:
    p = tmp_path / "bad.ulg"
    p.write_bytes(content)
    with pytest.raises(LogError, match=r"bad\.ulg: "):
        read(p, ReadOptions())


@pytest.mark.shared_data
def test_unknown_field_lists_the_fields(shared_data: Path) -> None:
    with pytest.raises(LogError, match=r"battery_status has no field 'volts'; fields: .*voltage_v"):
        read(_events(shared_data), _opts("v=battery_status:volts"))
    with pytest.raises(LogError, match=r"esc\[i\]\.esc_rpm"):
        read(_events(shared_data), _opts("v=esc_status:esc[2].rpm"))


@pytest.mark.shared_data
def test_unknown_topic_lists_the_topics(shared_data: Path) -> None:
    with pytest.raises(LogError, match=r"`topics` v=battery: no message 'battery' in the log; "
                                       r"messages: .*battery_status") as bad:
        read(_events(shared_data), _opts("v=battery:voltage_v"))
    assert bad.value.param == "topics"


@pytest.mark.shared_data
def test_inspect_cli_text_and_json(shared_data: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["inspect", str(_sample(shared_data))]) == 0
    out = capsys.readouterr().out
    assert "format:    ulog" in out and "sensor_combined" in out and "imu" in out
    assert main(["inspect", str(_events(shared_data)), "--json"]) == 0
    js = json.loads(capsys.readouterr().out)
    assert js["streams"]["rotor_speed"]["columns"] == ["w0", "w1", "w2", "w3"]
    esc = next(t for t in js["topics"] if t["topic"] == "esc_status")
    assert esc["count"] == 126 and esc["stream"] == "rotor_speed"


@pytest.mark.shared_data
def test_inspect_cli_bad_field_is_one_line(shared_data: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["inspect", str(_events(shared_data)), "--topic", "v=battery_status:volts"])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "volts" in err and "voltage_v" in err


# ------------------------------------------------------------------------------------------
# Layouts written to the ULog specification: the 12-ESC esc_status, vehicle_odometry


class ULogWriter:
    """Writes a minimal ULog (file format version 1): header, formats, parameters, data."""

    def __init__(self, t0_us: int = 1_000_000) -> None:
        self.buf = bytearray(b"ULog\x01\x12\x35\x01" + struct.pack("<Q", t0_us))

    def _msg(self, kind: str, payload: bytes) -> None:
        self.buf += struct.pack("<HB", len(payload), ord(kind)) + payload

    def format(self, text: str) -> None:
        self._msg("F", text.encode())

    def param(self, name: str, value: int) -> None:
        key = f"int32_t {name}".encode()
        self._msg("P", bytes([len(key)]) + key + struct.pack("<i", value))

    def subscribe(self, name: str, msg_id: int, multi_id: int = 0) -> None:
        self._msg("A", struct.pack("<BH", multi_id, msg_id) + name.encode())

    def data(self, msg_id: int, payload: bytes) -> None:
        self._msg("D", struct.pack("<H", msg_id) + payload)

    def save(self, path: Path) -> Path:
        path.write_bytes(bytes(self.buf))
        return path


def _esc12_log(path: Path, rpm: np.ndarray, funcs: list[int], pole_count: int) -> Path:
    w = ULogWriter()
    w.format("esc_report:uint64_t timestamp;int32_t esc_rpm;float esc_current;"
             "uint8_t actuator_function;uint8_t[3] _padding0;")
    w.format("esc_status:uint64_t timestamp;uint8_t esc_count;uint8_t esc_connectiontype;"
             "uint8_t[6] _padding0;esc_report[12] esc;")
    w.param("MOT_POLE_COUNT", pole_count)
    w.subscribe("esc_status", 0)
    for k in range(rpm.shape[0]):
        t = 2_000_000 + 10_000 * k
        body = struct.pack("<QBB6x", t, 12, 5)  # 12 ESCs, DShot
        for i in range(12):
            body += struct.pack("<QifB3x", t, int(rpm[k, i]), 0.5 * i, funcs[i])
        w.data(0, body)
    return w.save(path)


def test_esc_status_with_twelve_slots(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    rpm = rng.integers(1000, 9000, size=(50, 12))
    funcs = [45, 0, 0, 0, 0, 0, 0, 0, 104, 103, 102, 101]  # motors 1-4 on the last slots
    p = _esc12_log(tmp_path / "esc12.ulg", rpm, funcs, pole_count=14)
    rec = read(p, ReadOptions(pole_pairs=7))
    w = rec.streams["rotor_speed"]
    assert w.columns == ("w0", "w1", "w2", "w3")
    # motor k (function 101 + k) sits in slot 11 - k
    np.testing.assert_allclose(w.values, rpm[:, [11, 10, 9, 8]] * RPM)
    np.testing.assert_allclose(rec.streams["rotor_current"].values[0], [5.5, 5.0, 4.5, 4.0])
    assert not any("MOT_POLE_COUNT" in i.message for i in rec.issues)


def test_esc_pole_count_disagreeing_with_the_vehicle_is_rescaled(tmp_path: Path) -> None:
    rpm = np.full((10, 12), 6000)
    funcs = [101, 102, 103, 104, 0, 0, 0, 0, 0, 0, 0, 0]
    p = _esc12_log(tmp_path / "esc12.ulg", rpm, funcs, pole_count=14)
    rec = read(p, ReadOptions(pole_pairs=6))
    # PX4 divided eRPM by 7; with 6 pole pairs the mechanical speed is 7/6 of what it logged
    np.testing.assert_allclose(rec.streams["rotor_speed"].values, 6000 * 7 / 6 * RPM)
    assert any("MOT_POLE_COUNT = 14" in i.message for i in rec.issues)


def test_odometry_body_velocity_rotated_into_ned(tmp_path: Path) -> None:
    w = ULogWriter()
    w.format("vehicle_odometry:uint64_t timestamp;uint64_t timestamp_sample;uint8_t pose_frame;"
             "float[3] position;float[4] q;uint8_t velocity_frame;float[3] velocity;")
    w.subscribe("vehicle_odometry", 3)
    yaw = math.pi / 2  # facing east
    q = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    for k in range(20):
        t = 5_000_000 + 20_000 * k
        w.data(3, struct.pack("<QQB3f4fB3f", t + 7, t, 1, 1.0 * k, 2.0, -3.0, *q, 3,
                              1.5, 0.0, -0.5))
    rec = read(w.save(tmp_path / "odom.ulg"), ReadOptions())
    pos, vel, att = rec.streams["position"], rec.streams["velocity"], rec.streams["attitude"]
    assert pos.source.topic == "vehicle_odometry" and pos.source.stamp == "header"
    np.testing.assert_array_equal(pos.t_ns, 5_000_000_000 + 20_000_000 * np.arange(20))
    np.testing.assert_allclose(pos.values[5], [5.0, 2.0, -3.0])
    # body forward 1.5 m/s while facing east is 1.5 m/s east; body down stays down
    np.testing.assert_allclose(vel.values, np.tile([0.0, 1.5, -0.5], (20, 1)), atol=1e-6)
    np.testing.assert_allclose(att.values[0], q, atol=1e-7)


@pytest.mark.shared_data
def test_open_log_dispatches_ulog(shared_data: Path) -> None:
    rec = open_log(_robologs(shared_data))
    assert rec.format == "ulog" and rec.metadata["info"]["ver_hw"] == "PX4_FMU_V5"
    assert rec.metadata["parameters"]["MAV_TYPE"] == 2


def test_backward_stamps_and_nan_samples(tmp_path: Path) -> None:
    w = ULogWriter()
    w.format("battery_status:uint64_t timestamp;float voltage_v;float current_a;")
    w.subscribe("battery_status", 1)
    stamps = [1_000_000, 1_100_000, 1_050_000, 1_200_000, 1_300_000]
    volts = [12.0, 11.9, 11.95, float("nan"), float("inf")]
    for t, v in zip(stamps, volts, strict=True):
        w.data(1, struct.pack("<Qff", t, v, 1.0))
    rec = read(w.save(tmp_path / "bat.ulg"), ReadOptions())
    v = rec.streams["voltage"]
    np.testing.assert_array_equal(v.t_ns, [1_000_000_000, 1_050_000_000, 1_100_000_000])
    np.testing.assert_allclose(v.values[:, 0], [12.0, 11.95, 11.9], rtol=1e-6)
    kinds = {i.kind for i in rec.issues}
    assert "nonfinite" in kinds and "unsorted" in kinds
    with pytest.raises(LogError, match="strict"):
        read(tmp_path / "bat.ulg", ReadOptions(strict=True))


@pytest.mark.shared_data
def test_imu_from_angular_velocity_and_acceleration(shared_data: Path) -> None:
    path = _events(shared_data)
    ref = ULog(str(path)).get_dataset("vehicle_angular_velocity").data
    rec = read(path, _opts("imu=vehicle_angular_velocity"))
    imu = rec.streams["imu"]
    assert imu.source.topic == "vehicle_angular_velocity"
    t_ref = ref["timestamp_sample"].astype(np.int64) * 1000
    idx = np.searchsorted(t_ref, imu.t_ns)
    np.testing.assert_array_equal(t_ref[idx], imu.t_ns)
    np.testing.assert_array_equal(imu.values[:, 3], ref["xyz[0]"][idx].astype(float))
    # vehicle_acceleration is the bias-corrected specific force: on the ground, (0, 0, -g)
    first = rec.streams["landed"].values[:, 0]
    airborne = rec.streams["landed"].t_ns[np.flatnonzero(first == 0)[0]]
    np.testing.assert_allclose(imu.values[imu.t_ns < airborne - 10**9, 2].mean(), -9.81,
                               atol=0.1)


@pytest.mark.shared_data
def test_magic_bytes_decide_over_a_text_suffix(shared_data: Path, tmp_path: Path) -> None:
    """A ULog saved as .csv is read as the ULog it is (docs/formats-ulog-csv.md)."""
    from wrenchid.logs import detect_format

    copy = tmp_path / "sample.csv"
    copy.write_bytes(_sample(shared_data).read_bytes())
    assert detect_format(copy) == "ulog"


@pytest.mark.shared_data
def test_replay_names_normalised_commands_as_the_reason(shared_data: Path, tmp_path: Path) -> None:
    """sample.ulg logs only actuator outputs: replay turns them into thrust through the
    vehicle's thrust model (the Hummingbird's k_t speed_max², and without it names the key it
    needs) and the log's THR_MDL_FAC, which this old log lacks: one error naming it."""
    from wrenchid.errors import DataError, VehicleError
    from wrenchid.replay import run_replay
    from wrenchid.vehicle import load_vehicle

    hb = load_vehicle(Path(__file__).resolve().parents[2] / "datasets" / "vehicles" /
                      "hummingbird.yaml")
    with pytest.raises(DataError, match=r"sample\.ulg: parameter THR_MDL_FAC is missing"):
        run_replay(_sample(shared_data), hb)
    no_model = hb.with_propulsion("main", speed_max=None)
    with pytest.raises(VehicleError, match=r"motor commands only \(actuator_outputs.*no "
                                           r"propulsion\.main\.thrust_max"):
        run_replay(_sample(shared_data), no_model)


@pytest.mark.shared_data
def test_the_source_inspect_shows_can_be_typed_back(shared_data: Path) -> None:
    """sample_px4_events.ulg: its ESC speeds come from esc_status:esc[0,1,2,3].esc_rpm; naming
    that source with --topic gives the very same stream."""
    from wrenchid.recording import parse_topic_overrides

    path = shared_data / "pyulog" / "test" / "sample_px4_events.ulg"
    auto = read(path, ReadOptions()).streams["rotor_speed"]
    assert auto.source.field == "esc[0,1,2,3].esc_rpm"
    named = read(path, ReadOptions(topics=parse_topic_overrides(
        [f"rotor_speed=esc_status:{auto.source.field}"]))).streams["rotor_speed"]
    np.testing.assert_array_equal(named.t_ns, auto.t_ns)
    np.testing.assert_array_equal(named.values, auto.values)
    with pytest.raises(LogError, match=r"no field 'esc\[9\]\.esc_rpm'"):
        read(path, ReadOptions(topics=parse_topic_overrides(
            ["rotor_speed=esc_status:esc[0,1,2,9].esc_rpm"])))


@pytest.mark.shared_data
def test_a_whole_message_with_never_filled_fields(shared_data: Path) -> None:
    """battery_status of sample_px4_events.ulg has two fields that are NaN in every sample
    (time_remaining_s, temperature): `--topic battery=battery_status` keeps the other fields
    and says which were left out, instead of dropping every sample."""
    from pyulog import ULog

    from wrenchid.recording import parse_topic_overrides

    path = shared_data / "pyulog" / "test" / "sample_px4_events.ulg"
    rec = read(path, ReadOptions(topics=parse_topic_overrides(["battery=battery_status"])))
    s = rec.streams["battery"]
    ref = ULog(str(path), ["battery_status"]).data_list[0].data
    assert len(s) == ref["timestamp"].size
    col = s.columns.index("voltage_v")
    np.testing.assert_allclose(s.values[:, col], ref["voltage_v"].astype(float))
    assert "time_remaining_s" not in s.columns and "temperature" not in s.columns
    assert any("time_remaining_s, temperature hold no finite value" in i.message
               for i in rec.issues)


def test_gps_utc_time_moves_every_stamp_onto_utc(tmp_path: Path) -> None:
    """A boot-clock log with GPS fixes that carry a UTC time: every stamp moves by the median
    ``time_utc_usec - timestamp`` (one fix 120 ms later than the others, one without a UTC time
    and two corrupt ones, from the future, change nothing); the same log without UTC times
    stays on the boot clock."""
    def log(path: Path, with_utc: bool, future: bool = False) -> Path:
        w = ULogWriter()
        w.format("vehicle_local_position:uint64_t timestamp;float x;float y;float z;"
                 "float vx;float vy;float vz;")
        w.format("vehicle_gps_position:uint64_t timestamp;uint64_t time_utc_usec;")
        w.subscribe("vehicle_local_position", 1)
        w.subscribe("vehicle_gps_position", 2)
        utc0 = 1_700_000_000_000_000  # 2023-11-14T22:13:20Z
        for k in range(50):
            t = 2_000_000 + 20_000 * k
            w.data(1, struct.pack("<Q6f", t, 0.1 * k, 0.0, -1.0, 5.0, 0.0, 0.0))
            if k % 5 == 0:
                late = 120_000 if k == 10 else 0
                utc = 0 if (k == 0 or not with_utc) else utc0 + t + late
                if with_utc and k in (20, 25):  # corrupt fixes: the year 5138, and all ones
                    utc = 10**17 if k == 20 else 2**64 - 1
                if future:  # nothing but the year 5138
                    utc = 10**17
                w.data(2, struct.pack("<QQ", t, utc))
        return w.save(path)

    rec = read(log(tmp_path / "gps.ulg", True), ReadOptions())
    off = 1_700_000_000_000_000_000
    assert rec.metadata["clock"] == "utc" and rec.metadata["utc_offset_ns"] == off
    assert rec.metadata["utc_source"] == "vehicle_gps_position.time_utc_usec"
    pos = rec.streams["position"]
    np.testing.assert_array_equal(pos.t_ns, off + 2_000_000_000 + 20_000_000 * np.arange(50))
    assert rec.start_ns == off + 1_000_000_000  # the header's timestamp, moved as well
    info = {t.topic: t for t in rec.topics}
    assert info["vehicle_local_position"].first_ns == pos.t_ns[0]
    boot = read(log(tmp_path / "boot.ulg", False), ReadOptions())
    assert boot.metadata["clock"] == "boot" and "utc_offset_ns" not in boot.metadata
    # fixes from the future only (a stamp past int64 ns): not a UTC time, the boot clock stays
    future = read(log(tmp_path / "future.ulg", False, future=True), ReadOptions())
    assert future.metadata["clock"] == "boot"
    np.testing.assert_array_equal(future.streams["position"].t_ns, boot.streams["position"].t_ns)
    np.testing.assert_array_equal(boot.streams["position"].t_ns + off, pos.t_ns)


@pytest.mark.shared_data
def test_real_log_gets_its_gps_utc_time(shared_data: Path) -> None:
    """robologs test.ulg counts from boot (first stamp 3 s); its GPS fixes put it on
    2023-10-31 (UTC), the offset being pyulog's median time_utc_usec - timestamp."""
    import datetime as dt

    path = _robologs(shared_data)
    gps = ULog(str(path)).get_dataset("vehicle_gps_position").data
    ok = gps["time_utc_usec"] > 0
    ref_off = int(np.median(gps["time_utc_usec"][ok].astype(np.int64)
                            - gps["timestamp"][ok].astype(np.int64))) * 1000
    rec = read(path, ReadOptions())
    assert rec.metadata["utc_offset_ns"] == ref_off
    sc = ULog(str(path)).get_dataset("sensor_combined").data
    np.testing.assert_array_equal(rec.streams["imu"].t_ns,
                                  sc["timestamp"].astype(np.int64) * 1000 + ref_off)
    start = dt.datetime.fromtimestamp(rec.start_ns / 1e9, tz=dt.UTC)
    assert start.date() == dt.date(2023, 10, 31)
    from wrenchid.cli.inspect_cmd import format_summary, inspect_summary

    line = next(ln for ln in format_summary(rec).splitlines() if ln.startswith("start:"))
    assert "(2023-10-31T" in line and "UTC from vehicle_gps_position.time_utc_usec" in line
    assert inspect_summary(rec)["clock"] == "utc"
