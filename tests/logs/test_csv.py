"""CSV reading: the wrenchid layout (written and read back), thrust-stand exports (real files in
../shared/data, checked against an independent plain-text parse and published fits), units, and
bad input."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wrenchid.cli import main
from wrenchid.errors import LogError
from wrenchid.frames import world_quat_ros_to_ned
from wrenchid.logs import open_log
from wrenchid.logs.csv import read, write_csv
from wrenchid.recording import ReadOptions, Recording, Series, Source, parse_topic_overrides

RPM = 2.0 * math.pi / 60.0
GF = 9.80665e-3


def _opts(*topics: str, **kw: object) -> ReadOptions:
    return ReadOptions(topics=parse_topic_overrides(topics), **kw)  # type: ignore[arg-type]


def _plain_columns(path: Path) -> tuple[list[str], list[list[str]]]:
    """An independent, dependency-free parse: decode, split lines, split cells."""
    raw = path.read_bytes()
    text = raw[3:].decode("utf-8") if raw.startswith(b"\xef\xbb\xbf") else raw.decode("latin-1")
    lines = [ln for ln in text.splitlines() if ln.strip()]
    sep = ";" if lines[0].count(";") > lines[0].count(",") else ","
    header = [c.strip() for c in lines[0].split(sep)]
    rows = [[c.strip() for c in ln.split(sep)] for ln in lines[1:]]
    return header, rows


def _column(path: Path, name: str) -> np.ndarray:
    header, rows = _plain_columns(path)
    j = header.index(name)
    return np.array([float(r[j]) if r[j] else np.nan for r in rows])


# ------------------------------------------------------------------------------------------
# Units: conversions checked against hand-computed values


def test_unit_conversions_by_hand(tmp_path: Path) -> None:
    p = tmp_path / "units.csv"
    p.write_text(
        "t[ms],thrust[gf],torque[ozf*in],voltage[mV],esc_signal[ms],rotor_speed.w0[rpm],"
        "rotor_current.i0[mA]\n"
        "0,100,1,11100,1.5,60,1500\n"
        "10,1000,16,12000,2,6000,250\n"
    )
    rec = read(p, ReadOptions())
    s = rec.streams
    np.testing.assert_array_equal(s["thrust"].t_ns, [0, 10_000_000])
    # 100 gf = 0.1 kg × 9.80665 m/s² = 0.980665 N
    np.testing.assert_allclose(s["thrust"].values[:, 0], [0.980665, 9.80665], rtol=1e-15)
    # 1 ozf·in = (4.4482216152605 N / 16) × 0.0254 m = 0.007061551814226043 N·m
    np.testing.assert_allclose(s["torque"].values[:, 0], [0.007061551814226043,
                                                          16 * 0.007061551814226043], rtol=1e-14)
    np.testing.assert_allclose(s["voltage"].values[:, 0], [11.1, 12.0])
    np.testing.assert_allclose(s["esc_signal"].values[:, 0], [1500.0, 2000.0])
    # 60 RPM is one revolution per second: 2π rad/s
    np.testing.assert_allclose(s["rotor_speed"].values[:, 0], [2 * math.pi, 200 * math.pi])
    np.testing.assert_allclose(s["rotor_current"].values[:, 0], [1.5, 0.25])
    assert s["thrust"].unit == "N" and s["torque"].unit == "N·m"
    assert s["rotor_speed"].unit == "rad/s" and s["rotor_speed"].source.unit == "rpm"
    assert rec.format == "csv" and rec.metadata["layout"] == "wrenchid"


@pytest.mark.parametrize(("header", "value", "stream", "expected"), [
    ("thrust[kgf]", "2", "thrust", 2 * 9.80665),
    ("thrust[lbf]", "1", "thrust", 4.4482216152605),
    ("thrust[ozf]", "16", "thrust", 4.4482216152605),
    ("thrust[N]", "3.5", "thrust", 3.5),
    ("torque[N·mm]", "250", "torque", 0.25),
    ("torque[N.m]", "0.5", "torque", 0.5),
    ("torque[lbf*ft]", "1", "torque", 1.3558179483314004),
    ("torque[kgf*cm]", "1", "torque", 0.0980665),
    ("esc_signal[µs]", "1100", "esc_signal", 1100.0),
])
def test_force_and_torque_units(tmp_path: Path, header: str, value: str, stream: str,
                                expected: float) -> None:
    p = tmp_path / "u.csv"
    p.write_text(f"t,{header}\n0,{value}\n", encoding="utf-8")
    assert read(p, ReadOptions()).streams[stream].values[0, 0] == pytest.approx(expected,
                                                                               rel=1e-14)


def test_imu_units_and_time_columns(tmp_path: Path) -> None:
    p = tmp_path / "imu.csv"
    p.write_text("t_us,imu.accel_x[g],imu.accel_y,imu.accel_z,imu.gyro_x[deg/s],imu.gyro_y,"
                 "imu.gyro_z\n1000,1,0,-9.81,180,0,0\n2000,0,0,-9.81,-90,0,0\n")
    imu = read(p, ReadOptions()).streams["imu"]
    np.testing.assert_array_equal(imu.t_ns, [1_000_000, 2_000_000])
    assert imu.values[0, 0] == pytest.approx(9.80665)
    np.testing.assert_allclose(imu.values[:, 3], [math.pi, -math.pi / 2])


def test_unknown_unit(tmp_path: Path) -> None:
    p = tmp_path / "u.csv"
    p.write_text("t,thrust[furlong]\n0,1\n")
    with pytest.raises(LogError, match=r"u\.csv: column 'thrust\[furlong\]': unknown unit "
                                       r"'furlong' for force; expected one of .*gf"):
        read(p, ReadOptions())


def test_erpm_needs_pole_pairs(tmp_path: Path) -> None:
    p = tmp_path / "e.csv"
    p.write_text("t,rotor_speed.w0[erpm],rotor_speed.w1[erpm]\n0,8400,-16800\n")
    with pytest.raises(LogError, match="pole_pairs"):
        read(p, ReadOptions())
    w = read(p, ReadOptions(pole_pairs=7)).streams["rotor_speed"]
    np.testing.assert_allclose(w.values[0], [1200 * RPM, 2400 * RPM])


# ------------------------------------------------------------------------------------------
# The wrenchid layout


def test_wide_file_with_streams_at_different_rates(tmp_path: Path) -> None:
    lines = ["t_ns,imu.accel_x,imu.accel_y,imu.accel_z,imu.gyro_x,imu.gyro_y,imu.gyro_z,"
             "rotor_speed.w0,rotor_speed.w1"]
    t0 = 1_700_000_000_123_456_789  # epoch nanoseconds: must stay exact
    for k in range(20):
        imu = f"{0.1 * k},0,-9.81,0,0,{0.01 * k}"
        rotor = f"{400 + k},{410 + k}" if k % 4 == 0 else ","
        lines.append(f"{t0 + k * 5_000_000},{imu},{rotor}")
    p = tmp_path / "wide.csv"
    p.write_text("\n".join(lines) + "\n")
    rec = read(p, ReadOptions())
    imu, w = rec.streams["imu"], rec.streams["rotor_speed"]
    assert len(imu) == 20 and len(w) == 5
    assert imu.t_ns[0] == t0 and w.t_ns[-1] == t0 + 16 * 5_000_000
    assert imu.rate_hz == pytest.approx(200.0) and w.rate_hz == pytest.approx(50.0)
    # empty cells of a slower stream are not bad samples
    assert not rec.issues
    assert rec.start_ns == t0


def test_partial_row_is_a_bad_sample(tmp_path: Path) -> None:
    p = tmp_path / "bad.csv"
    p.write_text("t,position.x,position.y,position.z\n0,1,2,3\n0.1,1,,3\n0.2,1,inf,3\n"
                 "0.3,1,2,3\n")
    before = p.read_bytes()
    rec = read(p, ReadOptions())
    assert len(rec.streams["position"]) == 2
    assert any(i.kind == "nonfinite" and "2 of 4 samples" in i.message for i in rec.issues)
    assert p.read_bytes() == before
    with pytest.raises(LogError, match="strict"):
        read(p, ReadOptions(strict=True))


def test_stamps_going_backwards_are_sorted(tmp_path: Path) -> None:
    p = tmp_path / "back.csv"
    p.write_text("t,voltage\n0.0,12\n0.2,11.8\n0.1,11.9\n0.3,11.7\n")
    rec = read(p, ReadOptions())
    np.testing.assert_allclose(rec.streams["voltage"].values[:, 0], [12, 11.9, 11.8, 11.7])
    assert any(i.kind == "unsorted" for i in rec.issues)


def test_frame_ros_converts_enu_flu(tmp_path: Path) -> None:
    q_enu = np.array([math.cos(0.3), 0.0, 0.0, math.sin(0.3)])  # yaw 0.6 rad about ENU up
    p = tmp_path / "ros.csv"
    p.write_text("t,imu.accel_x,imu.accel_y,imu.accel_z,imu.gyro_x,imu.gyro_y,imu.gyro_z,"
                 "position.x,position.y,position.z,attitude.qw,attitude.qx,attitude.qy,"
                 "attitude.qz\n"
                 f"0,0.5,0.2,9.81,0.1,0.2,0.3,1,2,3,{','.join(map(str, q_enu))}\n")
    ned = read(p, ReadOptions())
    ros = read(p, ReadOptions(frame="ros"))
    np.testing.assert_array_equal(ned.streams["imu"].values[0], [0.5, 0.2, 9.81, 0.1, 0.2, 0.3])
    np.testing.assert_array_equal(ros.streams["imu"].values[0],
                                  [0.5, -0.2, -9.81, 0.1, -0.2, -0.3])
    np.testing.assert_array_equal(ros.streams["position"].values[0], [2, 1, -3])
    np.testing.assert_allclose(ros.streams["attitude"].values[0], world_quat_ros_to_ned(q_enu))
    assert ros.streams["imu"].source.frame == "ros" and ned.streams["imu"].source.frame == "ned"


def test_quaternions_not_unit_are_normalised(tmp_path: Path) -> None:
    p = tmp_path / "q.csv"
    p.write_text("t,attitude.qw,attitude.qx,attitude.qy,attitude.qz\n0,2,0,0,0\n1,1,0,0,0\n")
    rec = read(p, ReadOptions())
    np.testing.assert_array_equal(rec.streams["attitude"].values, [[1, 0, 0, 0], [1, 0, 0, 0]])
    assert any("not unit" in i.message for i in rec.issues)


def test_missing_canonical_columns(tmp_path: Path) -> None:
    p = tmp_path / "imu.csv"
    p.write_text("t,imu.accel_x,imu.accel_y\n0,1,2\n")
    with pytest.raises(LogError, match=r"stream imu: expected columns accel_x.*missing column"):
        read(p, ReadOptions())


def _recording_streams(rng: np.random.Generator) -> dict[str, Series]:
    def series(name: str, n: int, k: int, dt_ns: int, cols: tuple[str, ...] | None = None,
               unit: str = "") -> Series:
        from wrenchid.recording import stream_columns

        t = 1_000_000_000 + dt_ns * np.arange(n, dtype=np.int64)
        v = rng.normal(size=(n, k))
        return Series(name, t, v, cols or stream_columns(name, k), Source(name, "sim"), unit)

    q = rng.normal(size=(40, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    att = series("attitude", 40, 4, 25_000_000)
    att = Series("attitude", att.t_ns, q, att.columns, att.source, "1")
    w = series("rotor_speed", 60, 6, 16_666_667, unit="rad/s")
    w = Series("rotor_speed", w.t_ns, np.abs(w.values) * 800, w.columns, w.source, "rad/s")
    return {
        "imu": series("imu", 200, 6, 5_000_000),
        "attitude": att,
        "rotor_speed": w,
        "ft_wrench": series("ft_wrench", 100, 6, 10_000_000, unit="N,N·m"),
        "thrust": series("thrust", 33, 1, 30_000_000),
        "battery": series("battery", 10, 2, 100_000_000, cols=("value0", "value1"), unit="V"),
    }


@pytest.mark.parametrize("wide", [True, False])
def test_write_csv_round_trip(tmp_path: Path, rng: np.random.Generator, wide: bool) -> None:
    streams = _recording_streams(rng)
    out = tmp_path / ("log.csv" if wide else "log")
    write_csv(out, streams, wide=wide)
    assert out.is_file() if wide else out.is_dir()
    assert [p.name for p in tmp_path.iterdir()] == [out.name]  # no temporary left behind
    rec = open_log(out)
    assert set(rec.streams) == set(streams)
    for name, s in streams.items():
        got = rec.streams[name]
        np.testing.assert_array_equal(got.t_ns, s.t_ns, err_msg=name)
        np.testing.assert_array_equal(got.values, s.values, err_msg=name)  # bit for bit
        assert got.columns == s.columns
    assert rec.streams["battery"].unit == "V"
    assert rec.format == "csv"


def test_write_csv_replaces_atomically(tmp_path: Path, rng: np.random.Generator) -> None:
    streams = _recording_streams(rng)
    out = tmp_path / "dir"
    write_csv(out, {"imu": streams["imu"]}, wide=False)
    write_csv(out, {"thrust": streams["thrust"]}, wide=False)
    assert sorted(p.name for p in out.iterdir()) == ["thrust.csv"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dir"]
    with pytest.raises(LogError, match="stream name"):
        write_csv(tmp_path / "x.csv", {"bad name": streams["imu"]})
    assert not (tmp_path / "x.csv").exists()


def test_directory_with_overrides(tmp_path: Path) -> None:
    d = tmp_path / "run"
    d.mkdir()
    (d / "mocap.csv").write_text("t,x,y,z\n0,1,2,3\n0.01,1,2,4\n")
    (d / "rotor_speed.csv").write_text("t,w0[rpm],w1[rpm]\n0,6000,6000\n")
    rec = read(d, _opts("position=mocap.x,mocap.y,mocap.z"))
    np.testing.assert_array_equal(rec.streams["position"].values[1], [1, 2, 4])
    assert "mocap" not in rec.streams
    np.testing.assert_allclose(rec.streams["rotor_speed"].values, [[200 * math.pi] * 2])
    with pytest.raises(LogError, match=r"`topics` position=mocap\.a,mocap\.b,mocap\.c: no such "
                                       r"column") as bad:
        read(d, _opts("position=mocap.a,mocap.b,mocap.c"))
    assert bad.value.param == "topics"


def test_text_oddities(tmp_path: Path) -> None:
    """latin-1, old-Mac line ends, ';' with decimal commas, a trailing separator."""
    p = tmp_path / "odd.csv"
    p.write_bytes("# exported by hand\rt;thrust [gf];torque[N·m];esc_signal[µs]\r"
                  "0;100,5;0,01;1100;\r0,5;200,25;0,02;1200;\r".encode("latin-1"))
    rec = read(p, ReadOptions())
    np.testing.assert_array_equal(rec.streams["esc_signal"].values[:, 0], [1100, 1200])
    np.testing.assert_allclose(rec.streams["thrust"].values[:, 0], [100.5 * GF, 200.25 * GF])
    np.testing.assert_allclose(rec.streams["torque"].values[:, 0], [0.01, 0.02])
    np.testing.assert_array_equal(rec.streams["thrust"].t_ns, [0, 500_000_000])
    assert rec.metadata["line_endings"] == "cr" and rec.metadata["decimal"] == "comma"
    assert rec.metadata["encoding"] in ("cp1252", "latin-1")


@pytest.mark.parametrize(("content", "needle"), [
    ("", "the file is empty"),
    ("t,voltage\n", "expected data rows"),
    ("time_of_day,voltage\n1,2\n", "no usable time column"),
    ("t,voltage\n0,1\n1,2,3,4\n", "line 3: expected 2 fields as in the header, got 4"),
    ("1 2 3\n4 5 6\n", "no header line"),
    ("t,t_ns,voltage\n0,0,1\n", "expected one time column"),
    ("t,voltage,voltage\n0,1,2\n", "appears twice"),
])
def test_bad_csv(tmp_path: Path, content: str, needle: str) -> None:
    p = tmp_path / "bad.csv"
    p.write_text(content)
    with pytest.raises(LogError, match=needle) as err:
        open_log(p) if content else read(p, ReadOptions())
    assert str(err.value).startswith(str(p)) and "\n" not in str(err.value)
    assert p.read_text() == content


def test_cli_bad_csv_exit_2(tmp_path: Path) -> None:
    p = tmp_path / "no_time.csv"
    p.write_text("a,b\n1,2\n")
    r = subprocess.run([sys.executable, "-m", "wrenchid", "inspect", str(p)],
                       capture_output=True, text=True, check=False)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert "no_time.csv" in r.stderr and "no usable time column" in r.stderr


# ------------------------------------------------------------------------------------------
# Thrust stands: real exports


def _stand_fit(rec: Recording) -> tuple[float, float]:
    w = rec.streams["rotor_speed"].values[:, 0]
    t = rec.streams["thrust"].values[:, 0]
    q = np.abs(rec.streams["torque"].values[:, 0])
    return float(np.sum(t * w**2) / np.sum(w**4)), float(np.sum(q * w**2) / np.sum(w**4))


@pytest.mark.shared_data
@pytest.mark.parametrize(("name", "k_t", "k_q"), [("motor_10inch_prop.txt", 9.16e-6, 1.34e-7),
                                                  ("motor_14inch_prop.txt", 3.45e-5, 5.82e-7)])
def test_multicopter_design_sweeps(shared_data: Path, name: str, k_t: float, k_q: float) -> None:
    path = shared_data / "multicopter_design" / "resources" / "measurement" / name
    ref = np.loadtxt(path)
    rec = open_log(path)
    assert rec.format == "rcbenchmark" and rec.metadata["layout"] == "stand-sweep"
    np.testing.assert_array_equal(rec.streams["esc_signal"].values[:, 0], ref[:, 0])
    np.testing.assert_array_equal(rec.streams["rotor_speed"].values[:, 0], ref[:, 3] * RPM)
    np.testing.assert_array_equal(rec.streams["rotor_current"].values[:, 0], ref[:, 4])
    # the published plain least-squares fits (T = k_T ω², |Q| = k_Q ω², ω in rad/s), to the
    # three digits they are given with
    got_t, got_q = _stand_fit(rec)
    assert got_t == pytest.approx(k_t, rel=3e-3)
    assert got_q == pytest.approx(k_q, rel=3e-3)
    assert any(i.kind == "stamp" and "nominal 10 Hz" in i.message for i in rec.issues)


def _steps(shared: Path) -> list[Path]:
    return sorted((shared / "thruststand_test" / "datasets").glob("*.csv"))


@pytest.mark.shared_data
def test_thruststand_exports(shared_data: Path) -> None:
    files = _steps(shared_data)
    assert len(files) == 17
    for f in files:
        rec = open_log(f)
        assert rec.format == "rcbenchmark"
        thrust = _column(f, "Thrust (gf)")
        t = _column(f, "Time (s)")
        keep = np.ones(t.size, dtype=bool)
        keep[np.flatnonzero(np.diff(t) == 0)] = False  # duplicate stamps: the last row stays
        order = np.argsort(t[keep], kind="stable")
        np.testing.assert_allclose(rec.streams["thrust"].values[:, 0],
                                   thrust[keep][order] * GF, rtol=1e-15, err_msg=f.name)
        rpm = _column(f, "Motor Electrical Speed (RPM)")
        if not rpm.any():  # the 2023 files
            assert "rotor_speed" not in rec.streams, f.name
            assert any("read 0 throughout" in i.message for i in rec.issues), f.name
        else:
            np.testing.assert_allclose(rec.streams["rotor_speed"].values[:, 0],
                                       np.abs(rpm[keep][order]) * RPM, err_msg=f.name)


@pytest.mark.shared_data
def test_thruststand_speed_is_mechanical(shared_data: Path) -> None:
    """The "Motor Electrical Speed (RPM)" column holds mechanical RPM: the stand software's own
    mechanical power is torque × that speed, and with it the EMAX RS1108 (5200 KV) stays below
    its no-load speed K_V·V and near its expected efficiency. Read as electrical RPM (6 pole
    pairs) the motor would turn at 750 RPM/V and convert under 12 % of its power."""
    f = shared_data / "thruststand_test" / "datasets" / "StepsTest_2020-06-16_220513.csv"
    rec = open_log(f)
    w = rec.streams["rotor_speed"].values[:, 0]
    q = rec.streams["torque"].values[:, 0]
    p_mech = rec.streams["mechanical_power"].values[:, 0]
    # to 0.2 % (the software rounds its readings); a pole-pair factor would be 500 % off
    np.testing.assert_allclose(p_mech, q * w, rtol=2e-3)
    volts = rec.streams["voltage"].values[:, 0]
    amps = rec.streams["rotor_current"].values[:, 0]
    assert np.max(w / RPM / volts) < 5200
    top = np.argmax(w)
    assert 0.4 < q[top] * w[top] / (volts[top] * amps[top]) < 0.9


@pytest.mark.shared_data
def test_motor_propeller_matrix(shared_data: Path) -> None:
    """All 13 motors × 8 props × 2 voltages, raw and modified (``\\r`` endings, latin-1)."""
    base = shared_data / "motor_propeller_testing"
    files = sorted(base.glob("*data/*.csv"))
    assert len(files) == 2 * 13 * 8 * 2
    negative = []
    for f in files:
        rec = read(f, ReadOptions())
        thrust = _column(f, "Thrust (gf)")
        rows = np.isfinite(thrust)
        got = rec.streams["thrust"].values[:, 0]
        assert got.size == rows.sum(), f.name
        np.testing.assert_allclose(np.sort(got), np.sort(thrust[rows]) * GF, rtol=1e-15,
                                   err_msg=f.name)
        assert "torque" not in rec.streams  # the 1520 stand has no torque cell
        if thrust[np.nanargmax(np.abs(thrust))] < 0:
            negative.append(f.name)
            assert any("logged negative" in i.message for i in rec.issues), f.name
    # the known anomaly: motor m with props 7 and 8 logs thrust negative
    assert {n[:2] for n in negative} >= {"m7", "m8"}


@pytest.mark.shared_data
def test_thrust_map_estimation(shared_data: Path) -> None:
    base = shared_data / "thrust_map_estimation" / "thrust_stand" / "data"
    files = sorted(base.glob("*/*.csv"))
    assert len(files) == 7
    for f in files:
        rec = read(f, ReadOptions())
        msgs = " | ".join(i.message for i in rec.issues)
        assert "thrust (Thrust (N)): logged negative" in msgs, f.name
        assert rec.streams["thrust"].values.min() < -4.0  # newtons, as logged
        if "TM-" in f.name:
            assert "no time column" in msgs
        if "-MR-" in f.name or f.name.endswith("-MR.csv"):
            assert "supply_current" in rec.streams and "rotor_current" not in rec.streams
        else:
            assert "rotor_current" in rec.streams, f.name
        if f.name == "xNova-SR-ramp.csv":
            assert "rotor_speed" not in rec.streams
    sep = read(base / "single_rotor" / "xNova-TM-SR.csv", ReadOptions())
    assert sep.metadata["separator"] == "semicolon"
    assert len(sep.streams["thrust"]) == 11826


@pytest.mark.shared_data
def test_stand_override_reads_electrical_rpm(shared_data: Path) -> None:
    f = shared_data / "thruststand_test" / "datasets" / "StepsTest_2020-06-16_220513.csv"
    plain = read(f, ReadOptions()).streams["rotor_speed"].values[:, 0]
    rec = read(f, _opts("rotor_speed=Motor Electrical Speed (RPM)[erpm]", pole_pairs=6))
    np.testing.assert_allclose(rec.streams["rotor_speed"].values[:, 0], plain / 6)
    assert rec.streams["rotor_speed"].source.unit == "erpm"


@pytest.mark.shared_data
def test_inspect_stand_csv(shared_data: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = shared_data / "thrust_map_estimation" / "thrust_stand" / "data" / "single_rotor" / \
        "xNova-SR-steps.csv"
    assert main(["inspect", str(f)]) == 0
    out = capsys.readouterr().out
    assert "format:    rcbenchmark" in out and "Thrust (N)" in out and "logged negative" in out
    assert main(["inspect", str(f), "--json"]) == 0
    js = json.loads(capsys.readouterr().out)
    assert js["streams"]["thrust"]["unit"] == "N"
    assert {"thrust", "torque", "rotor_speed", "esc_signal", "voltage"} <= set(js["streams"])


@pytest.mark.shared_data
def test_stand_with_a_vehicle_file(shared_data: Path, hummingbird_path: Path) -> None:
    """A stand file read with a four-rotor vehicle: one motor's speed, not a rotor-count error."""
    from wrenchid.vehicle import load_vehicle

    f = shared_data / "multicopter_design" / "resources" / "measurement" / "motor_10inch_prop.txt"
    rec = read(f, ReadOptions.build(load_vehicle(hummingbird_path)))
    assert rec.streams["rotor_speed"].values.shape[1] == 1


def test_integer_stamps_with_a_missing_cell_stay_exact(tmp_path: Path) -> None:
    t0 = 1_700_000_000_000_000_001
    p = tmp_path / "gap.csv"
    p.write_text(f"t_ns,voltage\n{t0},12\n,11.9\n{t0 + 3},11.8\n")
    rec = read(p, ReadOptions())
    np.testing.assert_array_equal(rec.streams["voltage"].t_ns, [t0, t0 + 3])
    assert any("1 rows have no time" in i.message for i in rec.issues)


def test_a_last_row_cut_short_is_dropped_and_reported(tmp_path: Path) -> None:
    """A file cut mid-row (copy interrupted): the partial row is not data; a complete last row
    without a line end is."""
    text = ("t_us,imu.accel_x,imu.accel_y,imu.accel_z,imu.gyro_x,imu.gyro_y,imu.gyro_z\n"
            "1000,0,0,-9.81,0,0,0\n2000,0,0,-9.81,0,0,0\n3000,0.5,0,-9.")
    cut = tmp_path / "cut.csv"
    cut.write_text(text)
    rec = read(cut, ReadOptions())
    np.testing.assert_array_equal(rec.streams["imu"].t_ns, [1_000_000, 2_000_000])
    msgs = [i.message for i in rec.issues if i.kind == "truncated"]
    assert len(msgs) == 1 and "4 of 7 fields" in msgs[0] and "cut.csv" in msgs[0]
    whole = tmp_path / "whole.csv"
    whole.write_text(text + "81,0,0,0")
    rec = read(whole, ReadOptions())
    assert rec.streams["imu"].t_ns.size == 3 and not rec.issues


@pytest.mark.parametrize("header", ["t", "time", "t[ms]", "t_us"])
def test_times_that_overflow_nanoseconds_are_refused(tmp_path: Path, header: str) -> None:
    """Nanosecond stamps (1.5e18) under a seconds/ms/µs header would wrap int64 (9.2e18 ns);
    the message names the file and the column and suggests the unit."""
    p = tmp_path / "w.csv"
    p.write_text(f"{header},imu.accel_x,imu.accel_y,imu.accel_z,imu.gyro_x,imu.gyro_y,"
                 "imu.gyro_z\n1513209600000000000,0,0,-9.81,0,0,0\n"
                 "1513209600001000000,0,0,-9.81,0,0,0\n")
    with pytest.raises(LogError, match=rf"w\.csv: column '{re.escape(header)}'.*do not fit "
                                       r"64-bit nanoseconds.*unit"):
        read(p, ReadOptions())


def test_a_text_cell_in_a_numeric_column_is_named(tmp_path: Path) -> None:
    p = tmp_path / "txt.csv"
    p.write_text("t_us,imu.accel_x,imu.accel_y,imu.accel_z,imu.gyro_x,imu.gyro_y,imu.gyro_z\n"
                 "1000,0,0,-9.81,0,0,0\n2000,abc,0,-9.81,0,0,0\n3000,0,0,-9.81,0,0,0\n")
    rec = read(p, ReadOptions())
    msgs = [i.message for i in rec.issues if "not numbers" in i.message]
    assert msgs == [f"{p}: column 'imu.accel_x': 1 cell(s) are not numbers (first 'abc' in data "
                    "row 2); read as missing"]
    np.testing.assert_array_equal(rec.streams["imu"].t_ns, [1_000_000, 3_000_000])
