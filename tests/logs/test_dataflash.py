"""The ArduPilot DataFlash reader on logs written by the tests (tests/logs/_dataflash_writer.py,
from the format's description, sharing no code with the reader), checked value by value, and
with pymavlink's DFReader as the independent reference where it reads the same file.

The real logs are in test_dataflash_real.py.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _dataflash_writer import DataFlashWriter

from wrenchid.cli import main
from wrenchid.errors import LogError
from wrenchid.logs import detect_format, open_log
from wrenchid.logs.dataflash import read
from wrenchid.logs.wire.dataflash import scan
from wrenchid.recording import ReadOptions, Recording, parse_topic_overrides

RPM = 2.0 * math.pi / 60.0
T0 = 1_000_000
DT = 10_000
N = 200
CHANNEL_FUNCTION = {1: 35, 2: 33, 3: 36, 4: 34}
"""SERVOn_FUNCTION per channel: channel 1 drives Motor3, 2 Motor1, 3 Motor4, 4 Motor2."""
MOTOR_CHANNEL = {1: 2, 2: 4, 3: 1, 4: 3}
RPY_DEG = (10.0, -5.0, 30.0)
TRIM = (0.02, -0.01, 0.0)
GPS_WEEK, GPS_MS0 = 2200, 296_256_400


def _opts(*topics: str, **kw: Any) -> ReadOptions:
    return ReadOptions(topics=parse_topic_overrides(topics), **kw)


def _rot(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rz(yaw) Ry(pitch) Rx(roll), written out here."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def _quat(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """(w, x, y, z) of the Z-Y-X rotation, from the half-angle products."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


def _att_with_trim() -> tuple[float, float, float]:
    """ATT's Euler angles (degrees) when the EKF attitude is RPY_DEG: R_att = R_ekf R_trimᵀ."""
    r = _rot(*np.radians(RPY_DEG)) @ _rot(*TRIM).T
    return (math.degrees(math.atan2(r[2, 1], r[2, 2])), math.degrees(-math.asin(r[2, 0])),
            math.degrees(math.atan2(r[1, 0], r[0, 0])) % 360.0)


def _define(w: DataFlashWriter) -> None:
    w.fmt(128, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns")
    w.fmt(150, "PARM", "QNf", "TimeUS,Name,Value")
    w.fmt(151, "MSG", "QZ", "TimeUS,Message")
    w.fmt(152, "MODE", "QMBB", "TimeUS,Mode,ModeNum,Rsn")
    w.fmt(153, "EV", "QB", "TimeUS,Id")
    w.fmt(154, "ERR", "QBB", "TimeUS,Subsys,ECode")
    w.fmt(160, "IMU", "QBffffffIIfBBHH",
          "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,EG,EA,T,GH,AH,GHz,AHz")
    w.fmt(161, "ATT", "QccccCCCCB",
          "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw,AEKF")
    w.fmt(162, "XKQ", "QBffff", "TimeUS,C,Q1,Q2,Q3,Q4")
    w.fmt(163, "XKF1", "QBccCfffffffccce",
          "TimeUS,C,Roll,Pitch,Yaw,VN,VE,VD,dPD,PN,PE,PD,GX,GY,GZ,OH")
    w.fmt(164, "POS", "QLLfff", "TimeUS,Lat,Lng,Alt,RelHomeAlt,RelOriginAlt")
    w.fmt(165, "ESC", "QBeffcfcf", "TimeUS,Instance,RPM,Volt,Curr,Temp,CTot,MotTemp,Err")
    w.fmt(166, "RCOU", "Q" + "H" * 14, "TimeUS," + ",".join(f"C{i}" for i in range(1, 15)))
    w.fmt(167, "BAT", "QBfffffcfB",
          "TimeUS,Instance,Volt,VoltR,Curr,CurrTot,EnrgTot,Temp,Res,RemPct")
    w.fmt(168, "CTUN", "Qffffffefffhh",
          "TimeUS,ThI,ABst,ThO,ThH,DAlt,Alt,BAlt,DSAlt,SAlt,TAlt,DCRt,CRt")
    w.fmt(169, "GPS", "QBBIHBcLLeffffB",
          "TimeUS,I,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,Yaw,U")
    # BAT has no FMTU: its instance field is known by its name
    w.units_block(
        [("s", "s"), ("#", "instance"), ("E", "rad/s"), ("o", "m/s/s"), ("d", "deg"),
         ("q", "rpm"), ("A", "A"), ("v", "V")],
        [("F", 1e-6), ("-", 0.0), ("0", 1.0), ("B", 0.01)],
        [("IMU", "s#EEEooo--O--zz", "F-000000-----00"), ("XKQ", "s#????", "F-????"),
         ("XKF1", "s#ddhnnnnmmmkkkm", "F-BBB0000000BBBB"), ("ESC", "s#qvAOaO%", "F-B00BCB-"),
         ("GPS", "s#-s-S-DUmnhnh-", "F--C-0BGGB000--")], t_us=T0)


def _params(w: DataFlashWriter, servo: bool) -> None:
    params = {"FRAME_CLASS": 1.0, "AHRS_EKF_TYPE": 3.0, "EK3_PRIMARY": 0.0,
              "AHRS_TRIM_X": TRIM[0], "AHRS_TRIM_Y": TRIM[1], "AHRS_TRIM_Z": TRIM[2],
              "MOT_THST_HOVER": 0.35, "SERVO_BLH_POLES": 14.0}
    if servo:
        params.update({f"SERVO{c}_FUNCTION": float(f) for c, f in CHANNEL_FUNCTION.items()})
        params.update({f"SERVO{c}_FUNCTION": 0.0 for c in range(5, 9)})
    for k, v in params.items():
        w.write("PARM", T0, k, v)
    w.write("MSG", T0, "ArduCopter V4.1.3 (2fb939a1)")
    w.write("MSG", T0, "Frame: QUAD/X")
    w.write("MODE", T0, 5, 5, 1)


def _ten_hz(w: DataFlashWriter, k: int, t: int, ekf: bool) -> None:
    att = _att_with_trim()
    w.write("ATT", t, 0, round(att[0] * 100), 0, round(att[1] * 100), 0, round(att[2] * 100),
            0, 0, 0)
    if ekf:
        w.write("XKQ", t, 0, *_quat(*np.radians(RPY_DEG)))
        w.write("XKQ", t, 1, 1.0, 0.0, 0.0, 0.0)
        for c in (0, 1):
            w.write("XKF1", t, c, 0, 0, 0, 1.0 + c, -2.0, 0.5, 0.0, 0.01 * k, -0.02 * k,
                    -1.5 - c, 0, 0, 0, 0)
    w.write("POS", t, 470_000_000 + 10 * k, 80_000_000 - 20 * k, 400.0 + 0.01 * k, 0.0, 0.0)
    w.write("RCOU", t, *[1100 + 100 * (c - 1) if c <= 4 else 0 for c in range(1, 15)])
    w.write("BAT", t, 0, 16.2 - 0.001 * k, 16.2, 10.0, 0.0, 0.0, 2500, 0.0, 90)
    w.write("CTUN", t, 0.3, 0.0, 0.4, 0.35, 0, 0, 0, 0, 0, 0, 0, 0)
    w.write("GPS", t, 0, 3, GPS_MS0 + (t - T0) // 1000, GPS_WEEK, 12, 80,
            470_000_000, 80_000_000, 40000, 0.0, 0.0, 0.0, 0.0, 1)


def vehicle_log(path: Path, *, servo: bool = True, ekf: bool = True,
                hook: Callable[[DataFlashWriter, int], None] | None = None) -> Path:
    """A 2 s quadrotor log: IMU (2 instances) and ESC (4) at 100 Hz, the rest at 10 Hz."""
    w = DataFlashWriter()
    _define(w)
    _params(w, servo)
    for k in range(N):
        t = T0 + k * DT
        for i in (0, 1):
            w.write("IMU", t, i, 0.1 * (i + 1), -0.2, 0.3, 0.5 * (i + 1), -0.25, -9.75,
                    0, 0, 40.0, 1, 1, 1000, 1000)
        for j in range(4):
            w.write("ESC", t + j, j, (j + 1) * 100_000, 16.0, 2.0 + j, 3000, 0.0, 0, 0.0)
        if k % 10 == 0:
            _ten_hz(w, k, t, ekf)
        if k == 20:
            w.write("EV", t, 10)
        if k == 100:
            w.write("PARM", t, "MOT_THST_HOVER", 0.36)
        if k == 150:
            w.write("ERR", t, 6, 1)
        if hook is not None:
            hook(w, k)
    path.write_bytes(w.data())
    return path


@pytest.fixture(scope="module")
def vlog(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return vehicle_log(tmp_path_factory.mktemp("df") / "vehicle.bin")


@pytest.fixture(scope="module")
def vrec(vlog: Path) -> Recording:
    return read(vlog, ReadOptions())


# ------------------------------------------------------------------------------------------
# Every format character


def test_every_format_character_and_its_scaling(tmp_path: Path) -> None:
    w = DataFlashWriter()
    w.fmt(128, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns")
    w.fmt(200, "TYPA", "QbBhHiIfdnNZcCeE", "TimeUS,b,B,h,H,i,I,f,d,n,N,Z,c,C,e,E")
    w.fmt(201, "TYPB", "QLMqQag", "TimeUS,L,M,q,Q,a,g")
    w.write("TYPA", 5, -128, 255, -32768, 65535, -2**31, 2**32 - 1, 3.25, 1.0 / 3.0,
            b"ABCD", b"sixteen-chars-xx", "hello\0garbage", -12345, 54321, -123456789,
            3_000_000_000)
    arr = list(range(-16, 16))
    w.write("TYPB", 6, -353_632_610, 7, -2**62, 2**63 + 5, arr, 1.5)
    path = tmp_path / "types.bin"
    path.write_bytes(w.data())
    s = scan(path)
    a, b = s.messages["TYPA"], s.messages["TYPB"]
    want_a = {"b": -128, "B": 255, "h": -32768, "H": 65535, "i": -2**31, "I": 2**32 - 1,
              "f": 3.25, "d": 1.0 / 3.0}
    for k, v in want_a.items():
        assert a.values(k)[0] == v, k
    assert a.texts("n") == ["ABCD"] and a.texts("N") == ["sixteen-chars-xx"]
    assert a.texts("Z") == ["hello"]  # cut at the first NUL
    assert a.values("c")[0] == pytest.approx(-123.45, abs=1e-12)
    assert a.values("C")[0] == pytest.approx(543.21, abs=1e-12)
    assert a.values("e")[0] == pytest.approx(-1234567.89, abs=1e-9)
    assert a.values("E")[0] == pytest.approx(30_000_000.0, abs=1e-9)
    assert b.values("L")[0] == pytest.approx(-35.363261, abs=1e-12)
    assert b.values("M")[0] == 7
    assert int(b.values("q")[0]) == -2**62 and int(b.values("Q")[0]) == 2**63 + 5
    assert b.values("a")[0].tolist() == arr
    assert b.values("g")[0] == 1.5
    assert b.values("TimeUS")[0] == 6
    # pymavlink reads the same values
    ref = _pymavlink(path)
    assert ref["TYPA"][0].e == pytest.approx(a.values("e")[0], abs=0)
    assert b.values("L")[0] == ref["TYPB"][0].L
    # a scaled field read as a raw stream keeps its scale
    rec = read(path, _opts("lat=TYPB:L", "centi=TYPA:c"))
    assert rec.streams["lat"].values[0, 0] == pytest.approx(-35.363261, abs=1e-12)
    assert rec.streams["centi"].values[0, 0] == pytest.approx(-123.45, abs=1e-12)


def _pymavlink(path: Path) -> dict[str, list[Any]]:
    from pymavlink import DFReader

    r = DFReader.DFReader_binary(str(path))
    out: dict[str, list[Any]] = {}
    while True:
        m = r.recv_msg()
        if m is None:
            return out
        out.setdefault(m.get_type(), []).append(m)


def test_synthetic_log_matches_pymavlink_field_by_field(vlog: Path) -> None:
    ref = _pymavlink(vlog)
    s = scan(vlog)
    assert {k: len(v) for k, v in ref.items()} == {k: len(v) for k, v in s.messages.items()}
    for name, msgs in ref.items():
        rec = s.messages[name]
        for col in rec.mtype.columns:
            want = [getattr(m, col) for m in msgs]
            if rec.numeric(col):
                np.testing.assert_array_equal(np.asarray(rec.values(col), dtype=float),
                                              np.asarray(want, dtype=float), err_msg=col)
            else:
                assert rec.texts(col) == want, (name, col)


# ------------------------------------------------------------------------------------------
# Streams


def test_detected_by_magic_and_suffix(vlog: Path, tmp_path: Path) -> None:
    assert detect_format(vlog) == "dataflash"
    other = tmp_path / "log.dat"
    other.write_bytes(vlog.read_bytes())
    assert detect_format(other) == "dataflash"  # the magic bytes A3 95 80
    assert open_log(vlog).format == "dataflash"


def test_imu_attitude_position_velocity(vrec: Recording) -> None:
    imu = vrec.streams["imu"]
    assert imu.source.topic == "IMU[0]" and imu.source.frame == "ned"
    assert len(imu) == N and imu.unit == "m/s^2,rad/s"
    np.testing.assert_allclose(imu.values, np.tile([0.5, -0.25, -9.75, 0.1, -0.2, 0.3], (N, 1)),
                               atol=1e-6)  # float32 in the log
    # stamps: TimeUS × 1000, moved by the GPS's UTC offset
    off = vrec.metadata["utc_offset_ns"]
    np.testing.assert_array_equal(imu.t_ns - off, (T0 + DT * np.arange(N)) * 1000)
    att = vrec.streams["attitude"]
    assert att.source.topic == "XKQ[0]" and len(att) == N // 10
    np.testing.assert_allclose(att.values, np.tile(_quat(*np.radians(RPY_DEG)), (N // 10, 1)),
                               atol=1e-6)
    pos, vel = vrec.streams["position"], vrec.streams["velocity"]
    assert pos.source.topic == "XKF1[0]" and vel.source.topic == "XKF1[0]"
    k = np.arange(0, N, 10)
    np.testing.assert_allclose(pos.values, np.column_stack([0.01 * k, -0.02 * k,
                                                            np.full(k.size, -1.5)]), atol=1e-5)
    np.testing.assert_allclose(vel.values, np.tile([1.0, -2.0, 0.5], (k.size, 1)), atol=1e-6)


def test_per_rotor_streams_in_motor_order(vrec: Recording) -> None:
    """Motor m is on channel MOTOR_CHANNEL[m]; ESC instance i reports channel i + 1."""
    rs = vrec.streams["rotor_speed"]
    assert rs.columns == ("w0", "w1", "w2", "w3") and rs.unit == "rad/s"
    assert rs.source.topic == "ESC" and rs.source.field == "RPM"  # no RawRPM in this layout
    want_rpm = [1000.0 * MOTOR_CHANNEL[m] for m in (1, 2, 3, 4)]  # ESC[i] logs (i + 1)·1000
    np.testing.assert_allclose(rs.values, np.tile(want_rpm, (N, 1)) * RPM, rtol=1e-12)
    cur = vrec.streams["rotor_current"]
    np.testing.assert_allclose(cur.values[0], [2.0 + MOTOR_CHANNEL[m] - 1 for m in (1, 2, 3, 4)])
    cmd = vrec.streams["actuator_command"]
    assert cmd.source.field == "C2,C4,C1,C3"
    assert cmd.source.unit == "us" and cmd.unit == "µs"
    np.testing.assert_array_equal(cmd.values[0], [1100 + 100 * (MOTOR_CHANNEL[m] - 1)
                                                  for m in (1, 2, 3, 4)])
    assert not [i for i in vrec.issues if "SERVOn_FUNCTION" in i.message]
    topics = {t.topic: t for t in vrec.topics}
    assert [topics[f"ESC[{i}]"].stream for i in range(4)] == ["rotor_speed"] * 4


def test_voltage_and_hover_throttle(vrec: Recording) -> None:
    v = vrec.streams["voltage"]
    assert v.source.topic == "BAT[0]" and v.unit == "V"  # BAT's instance field by its name
    np.testing.assert_allclose(v.values[:, 0], 16.2 - 0.001 * np.arange(0, N, 10), atol=1e-5)
    h = vrec.streams["hover_throttle"]
    assert h.unit == "1" and h.columns == ("value",) and h.source.field == "ThH"
    np.testing.assert_allclose(h.values[:, 0], 0.35, atol=1e-7)


def test_without_servo_functions_the_first_channels_and_an_issue(tmp_path: Path) -> None:
    rec = read(vehicle_log(tmp_path / "noservo.bin", servo=False), ReadOptions())
    cmd = rec.streams["actuator_command"]
    assert cmd.source.field == "C1,C2,C3,C4"
    np.testing.assert_array_equal(cmd.values[0], [1100, 1200, 1300, 1400])
    msgs = [i.message for i in rec.issues if i.where == "actuator_command"]
    assert msgs and "no SERVOn_FUNCTION" in msgs[0] and "C1" not in msgs[0]
    np.testing.assert_allclose(rec.streams["rotor_speed"].values[0],
                               np.array([1000.0, 2000.0, 3000.0, 4000.0]) * RPM)


def test_without_the_ekf_att_and_pos(tmp_path: Path) -> None:
    rec = read(vehicle_log(tmp_path / "noekf.bin", ekf=False), ReadOptions())
    att = rec.streams["attitude"]
    assert att.source.topic == "ATT"
    # ATT is the trimmed vehicle frame: undone, it is the EKF's (IMU) frame again, up to the
    # centidegree quantisation of ATT
    want = _quat(*np.radians(RPY_DEG))
    ang = 2 * np.degrees(np.arccos(np.clip(np.abs(att.values @ want), 0, 1)))
    assert ang.max() < 0.02
    assert any("AHRS_TRIM" in i.message for i in rec.issues)
    pos = rec.streams["position"]
    assert pos.source.topic == "POS"
    k = np.arange(0, N, 10)
    lat = np.radians(47.0 + 1e-6 * k)
    north = (lat - lat[0]) * 6378100.0
    east = np.radians(-2e-6 * k) * 6378100.0 * np.cos(0.5 * (lat + lat[0]))
    np.testing.assert_allclose(pos.values, np.column_stack([north, east, -0.01 * k]), atol=2e-4)
    assert "velocity" not in rec.streams


def test_topic_overrides_with_instances_and_fields(vlog: Path) -> None:
    rec = read(vlog, _opts("imu=IMU[1]", "voltage=BAT[0]:Volt", "attitude=XKQ[1]",
                           "position=XKF1[1]", "rotor_speed=ESC[2]:RPM", "gyr=IMU[1]:GyrZ",
                           "esc=ESC[3]"))
    assert rec.streams["imu"].source.topic == "IMU[1]"
    np.testing.assert_allclose(rec.streams["imu"].values[0, :3], [1.0, -0.25, -9.75], atol=1e-6)
    assert rec.streams["voltage"].source.field == "Volt"
    np.testing.assert_allclose(rec.streams["attitude"].values[0], [1, 0, 0, 0])
    np.testing.assert_allclose(rec.streams["position"].values[0], [0.0, 0.0, -2.5])
    np.testing.assert_allclose(rec.streams["rotor_speed"].values[:, 0], 3000.0 * RPM)
    np.testing.assert_allclose(rec.streams["gyr"].values[:, 0], 0.3, atol=1e-6)
    assert rec.streams["esc"].columns[:2] == ("RPM", "Volt")
    whole = read(vlog, _opts("rotor_speed=ESC:RPM"))
    assert whole.streams["rotor_speed"].values.shape == (N, 4)


@pytest.mark.parametrize(("topic", "words"), [
    ("imu=NOPE", ("no message 'NOPE'", "messages:")),
    ("imu=IMU[7]", ("no instance 7", "instances: 0,1")),
    ("imu=ATT[0]", ("no instance field",)),
    ("voltage=BAT[0]:Nope", ("no field 'Nope'", "Volt")),
    ("imu=IMU[0]:AccX", ("needs 6 columns",)),
    ("attitude=CTUN", ("name a field",)),
    ("note=MSG:Message", ("is text",)),
])
def test_bad_overrides_are_one_line_errors(vlog: Path, topic: str, words: tuple[str, ...]
                                           ) -> None:
    with pytest.raises(LogError) as err:
        read(vlog, _opts(topic))
    msg = str(err.value)
    assert "\n" not in msg and str(vlog) in msg
    for w in words:
        assert w in msg


def test_parameters_annotations_firmware_and_utc(vrec: Recording) -> None:
    md = vrec.metadata
    assert md["parameters"]["SERVO1_FUNCTION"] == 35.0
    assert md["parameters"]["MOT_THST_HOVER"] == pytest.approx(0.35)  # the first value
    assert md["changed_parameters"] == 1
    assert md["firmware"] == "ArduCopter V4.1.3 (2fb939a1)" and md["vehicle"] == "ArduCopter"
    assert md["frame"] == "QUAD/X"
    kinds = [(k, text) for _, k, text in md["annotations"]]
    assert ("MODE", "LOITER (mode 5, reason 1)") in kinds
    assert ("EV", "ARMED") in kinds and ("ERR", "FAILSAFE_BATT error code 1") in kinds
    assert ("MSG", "Frame: QUAD/X") in kinds
    assert [m for _, _, m in md["logged_messages"]][:1] == ["ArduCopter V4.1.3 (2fb939a1)"]
    # GPS week 2200, ms GPS_MS0 at TimeUS T0; UTC = GPS − 18 s
    utc = datetime(1980, 1, 6, tzinfo=UTC) + timedelta(weeks=GPS_WEEK, milliseconds=GPS_MS0,
                                                        seconds=-18)
    assert md["clock"] == "utc"
    assert md["utc_offset_ns"] == round(utc.timestamp() * 1e6 - T0) * 1000
    ev_t = next(t for t, k, _ in md["annotations"] if k == "EV")
    assert ev_t == (T0 + 20 * DT) * 1000 + md["utc_offset_ns"]
    assert vrec.start_ns == T0 * 1000 + md["utc_offset_ns"]


def test_without_gps_the_boot_clock(tmp_path: Path) -> None:
    w = DataFlashWriter()
    w.fmt(128, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns")
    w.fmt(160, "IMU", "QBffffff", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ")
    for k in range(5):
        w.write("IMU", 1000 * k, 0, 0.0, 0.0, 0.0, 0.0, 0.0, -9.8)
    p = tmp_path / "boot.bin"
    p.write_bytes(w.data())
    rec = read(p, ReadOptions())
    assert rec.metadata["clock"] == "boot" and rec.start_ns == 0 and rec.end_ns == 4_000_000
    assert rec.streams["imu"].source.topic == "IMU[0]"  # "I" after TimeUS, no FMTU


# ------------------------------------------------------------------------------------------
# Damaged files


def _counts(rec: Recording) -> dict[str, int]:
    return {t.topic: t.count for t in rec.topics}


def _garbage(n: int, seed: int = 7) -> bytes:
    g = np.random.default_rng(seed).integers(0, 256, n, dtype=np.uint8)
    g[g == 0xA3] = 0x11  # no header byte: the range is skipped as a whole
    return g.tobytes()


def test_garbage_between_records_is_skipped_and_located(tmp_path: Path, vrec: Recording
                                                        ) -> None:
    where: list[int] = []

    def hook(w: DataFlashWriter, k: int) -> None:
        if k == 50:
            where.append(len(w.data()))
            w.raw(_garbage(37))

    rec = read(vehicle_log(tmp_path / "garbage.bin", hook=hook), ReadOptions())
    bad = [i for i in rec.issues if i.kind == "corrupt"]
    assert len(bad) == 1
    assert "37 bytes in 1 range " in bad[0].message
    assert f"bytes {where[0]}-{where[0] + 37}" in bad[0].message
    assert "1 record(s) just before them are left out" in bad[0].message
    # one record is lost, the one before the garbage: the last of step 50, a GPS
    clean, got = _counts(vrec), _counts(rec)
    assert {k: clean[k] - got[k] for k in clean if clean[k] != got[k]} == {"GPS[0]": 1}
    np.testing.assert_allclose(rec.streams["imu"].values, vrec.streams["imu"].values)


def test_overwritten_block_resynchronises(tmp_path: Path, vlog: Path, vrec: Recording) -> None:
    data = bytearray(vlog.read_bytes())
    a = len(data) // 2 + 5  # inside some record
    data[a:a + 300] = _garbage(300, seed=3)
    p = tmp_path / "block.bin"
    p.write_bytes(bytes(data))
    rec = read(p, ReadOptions())
    bad = [i for i in rec.issues if i.kind == "corrupt"]
    assert len(bad) == 1 and "in 1 range " in bad[0].message
    start, end = (int(x) for x in bad[0].message.split("(bytes ")[1].split(")")[0].split("-"))
    # the record the damage starts in is read whole (and left out); the skip starts after it
    # and ends at the first intact record after the damage
    assert a < start < a + 60 and a + 300 <= end < a + 300 + 60
    lost = sum(_counts(vrec).values()) - sum(_counts(rec).values())
    assert 0 < lost <= 300 // 30 + 3  # the overwritten records, the one before, no more
    # what survives is what was written: no garbage record got through
    np.testing.assert_allclose(rec.streams["imu"].values[:, 2], -9.75, atol=1e-6)
    np.testing.assert_allclose(rec.streams["rotor_speed"].values[0], vrec.streams[
        "rotor_speed"].values[0])


def test_resync_onto_a_late_fmt_and_its_first_record(tmp_path: Path) -> None:
    w = DataFlashWriter()
    w.fmt(128, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns")
    w.fmt(160, "IMU", "QBffffff", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ")
    w.write("IMU", 1, 0, 0.0, 0.0, 0.0, 0.0, 0.0, -9.8)
    w.raw(_garbage(20))
    w.fmt(161, "CTUN", "Qf", "TimeUS,ThH")  # defined on demand, right after the damage
    w.write("CTUN", 2, 0.4)
    w.write("IMU", 3, 0, 0.0, 0.0, 0.0, 0.0, 0.0, -9.8)
    p = tmp_path / "late.bin"
    p.write_bytes(w.data())
    rec = read(p, ReadOptions())
    assert _counts(rec)["CTUN"] == 1 and _counts(rec)["IMU[0]"] == 1  # the first IMU dropped
    assert rec.streams["hover_throttle"].values[0, 0] == pytest.approx(0.4)


def _boundaries(w: DataFlashWriter) -> set[int]:
    return set(np.cumsum([0] + [len(x) for x in w.parts]).tolist())


def test_cut_at_any_byte_gives_a_recording_or_one_line_error(tmp_path: Path) -> None:
    w = DataFlashWriter()
    _define(w)
    _params(w, True)
    for k in range(30):
        w.write("IMU", T0 + k * DT, 0, 0.1, -0.2, 0.3, 0.5, -0.25, -9.75, 0, 0, 40.0, 1, 1, 1, 1)
        w.write("ESC", T0 + k * DT, k % 4, 100_000, 16.0, 2.0, 3000, 0.0, 0, 0.0)
        if k % 10 == 0:
            _ten_hz(w, k, T0 + k * DT, True)
    data = w.data()
    ends = _boundaries(w)
    first_stamped = data.index(b"\xa3\x95\xb1")  # the first UNIT record
    cuts = sorted(set(range(1, 300, 2)) | set(range(300, len(data), 41)) | {len(data) - 1})
    for cut in cuts:
        p = tmp_path / "cut.bin"
        p.write_bytes(data[:cut])
        if cut < first_stamped + 76:  # before the first stamped record (a UNIT) ends
            with pytest.raises(LogError) as err:
                read(p, ReadOptions())
            assert "\n" not in str(err.value) and str(p) in str(err.value)
            continue
        rec = read(p, ReadOptions())
        cut_issue = [i for i in rec.issues if i.kind == "truncated"]
        assert bool(cut_issue) == (cut not in ends), cut
        assert not [i for i in rec.issues if i.kind == "corrupt"], cut


def test_no_fmt_empty_and_foreign_files(tmp_path: Path, vlog: Path) -> None:
    data = vlog.read_bytes()
    first_data = data.index(b"\xa3\x95\x96")  # the first PARM record, after the FMT records
    cases = {"nofmt.bin": data[first_data:], "empty.bin": b"",
             "random.bin": np.random.default_rng(1).integers(0, 256, 5000,
                                                            dtype=np.uint8).tobytes()}
    for name, content in cases.items():
        p = tmp_path / name
        p.write_bytes(content)
        with pytest.raises(LogError) as err:
            open_log(p)
        msg = str(err.value)
        assert "\n" not in msg and name in msg
        assert ("empty" in msg) if name == "empty.bin" else ("FMT" in msg)


def test_padding_bad_definitions_and_implausible_stamps(tmp_path: Path) -> None:
    w = DataFlashWriter()
    w.fmt(128, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns")
    w.fmt(160, "IMU", "QBffffff", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ")
    # a format character this reader does not know (length 3 + 8 + 4)
    w.raw(b"\xa3\x95\x80" + bytes([161, 15]) + b"ODD\0" + b"QX".ljust(16, b"\0") +
          b"TimeUS,Odd".ljust(64, b"\0"))
    w.raw(b"\xa3\x95\xa1" + bytes(12))
    # a definition whose length contradicts its format
    w.raw(b"\xa3\x95\x80" + bytes([162, 20]) + b"BAD\0" + b"Qf".ljust(16, b"\0") +
          b"TimeUS,X".ljust(64, b"\0"))
    for k in range(5):
        w.write("IMU", 2**63 if k == 2 else 1000 * k, 0, 0.0, 0.0, 0.0, 0.0, 0.0, -9.8)
    w.raw(b"\xff" * 300)
    p = tmp_path / "odd.bin"
    p.write_bytes(w.data())
    rec = read(p, ReadOptions())
    by_kind = {i.kind: i.message for i in rec.issues}
    assert "0xFF padding" in by_kind["other"] and "corrupt" in by_kind
    msgs = " ".join(i.message for i in rec.issues)
    assert "contradicts" in msgs and "does not know ('X')" in msgs
    assert "1 of 5 IMU records have a TimeUS beyond ten years" in msgs
    assert len(rec.streams["imu"]) == 4 and rec.end_ns == 4_000_000


# ------------------------------------------------------------------------------------------
# inspect


def test_inspect_lists_instances_parameters_and_annotations(vlog: Path,
                                                            capsys: pytest.CaptureFixture[str]
                                                            ) -> None:
    assert main(["inspect", str(vlog)]) == 0
    out = capsys.readouterr().out
    import re

    for topic, count, rate in [("IMU[0]", 200, 100.0), ("IMU[1]", 200, 100.0),
                               ("ESC[3]", 200, 100.0), ("XKQ[1]", 20, 10.0),
                               ("BAT[0]", 20, 10.0), ("RCOU", 20, 10.0)]:
        msg = topic.split("[")[0]
        assert re.search(rf"^{re.escape(topic)}\s+{msg}\s+{count}\s+{rate:.1f}\s", out, re.M), \
            topic
    assert re.search(r"^PARM\s+PARM\s+17\s", out, re.M)
    assert "format:    dataflash" in out
    assert "parameters: 16" in out and "annotations: 5" in out
    for text in ("LOITER (mode 5, reason 1)", "EV    ARMED", "FAILSAFE_BATT error code 1",
                 "MSG   Frame: QUAD/X"):
        assert text in out
    assert main(["inspect", str(vlog), "--json"]) == 0
    js = json.loads(capsys.readouterr().out)
    assert js["format"] == "dataflash" and js["parameters"] == 16
    assert [a["kind"] for a in js["annotations"]].count("MSG") == 2


def test_inspect_bad_instance_is_one_line(vlog: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["inspect", str(vlog), "--topic", "imu=IMU[9]"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "no instance 9" in err
