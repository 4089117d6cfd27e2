"""The ArduPilot DataFlash reader on the real logs in ../shared/data, with pymavlink's DFReader as
the independent reference, and the physics the logs must obey (gravity at rest, the EKF and the
AHRS agreeing through the board trim, the GPS clock agreeing with ArduPilot's own RTC).

* ``good_prop_hover_1.BIN``: real ArduCopter 4.1.3, CUAVv5Nano, QUAD/X, PWM motors, a 96 s
  PosHold hover; no ESC telemetry.
* ``00000001.BIN``: ArduCopter 4.8-dev SITL, never armed; ESC and ESCX for 4 instances,
  FMTU/UNIT/MULT.
"""

from __future__ import annotations

import math
from collections import Counter
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from wrenchid.cli import main
from wrenchid.frames import quat_to_matrix
from wrenchid.logs.dataflash import read
from wrenchid.logs.wire.dataflash import scan
from wrenchid.recording import ReadOptions, Recording, parse_topic_overrides

pytestmark = pytest.mark.shared_data

HOVER = "rrc_fault_tolerant_control/good_prop_hover_1.BIN"
SITL = "drone-swarm-orchestrator/00000001.BIN"


@cache
def _reference(path: Path) -> tuple[dict[str, list[Any]], dict[str, str | None]]:
    """pymavlink's messages of a log by type, and each type's instance field."""
    from pymavlink import DFReader

    r = DFReader.DFReader_binary(str(path))
    out: dict[str, list[Any]] = {}
    while True:
        m = r.recv_msg()
        if m is None:
            break
        out.setdefault(m.get_type(), []).append(m)
    inst = {f.name: f.instance_field for f in r.formats.values()}
    return out, inst


@cache
def _record(path: Path, *topics: str) -> Recording:
    return read(path, ReadOptions(topics=parse_topic_overrides(topics)))


def _ref_column(msgs: list[Any], col: str, inst: tuple[str, int] | None = None) -> np.ndarray:
    if inst is not None:
        msgs = [m for m in msgs if getattr(m, inst[0]) == inst[1]]
    return np.array([getattr(m, col) for m in msgs], dtype=float)


@pytest.mark.slow
@pytest.mark.parametrize("name", [HOVER, SITL])
def test_every_field_of_every_message_matches_pymavlink(shared_data: Path, name: str) -> None:
    path = shared_data / name
    ref, ref_inst = _reference(path)
    s = scan(path)
    assert {k: len(v) for k, v in ref.items()} == {k: len(v) for k, v in s.messages.items()}
    for msg, msgs in ref.items():
        rec = s.messages[msg]
        assert rec.mtype.instance_field == ref_inst[msg], msg
        for col in rec.mtype.columns:
            want = [getattr(m, col) for m in msgs]
            ch = rec.mtype.char(col)
            if ch in "nNZ" and want and isinstance(want[0], bytes):  # FILE contents
                raw = rec.raw(col).tolist()
                assert raw == [w.rstrip(b"\0") for w in want], (msg, col)
            elif ch in "nNZ":
                assert rec.texts(col) == want, (msg, col)
            elif ch == "a":
                assert rec.values(col).tolist() == [list(w) for w in want], (msg, col)
            elif ch in "qQ":  # 64-bit integers compared exactly
                assert rec.values(col).tolist() == want, (msg, col)
            else:
                np.testing.assert_array_equal(np.asarray(rec.values(col), dtype=float),
                                              np.asarray(want, dtype=float),
                                              err_msg=f"{msg}.{col}")


@pytest.mark.parametrize("name", [HOVER, SITL])
def test_inspect_counts_every_instance_as_pymavlink(shared_data: Path, name: str,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    path = shared_data / name
    ref, ref_inst = _reference(path)
    want: Counter[str] = Counter()
    for msg, msgs in ref.items():
        f = ref_inst[msg]
        for m in msgs:
            want[msg if f is None else f"{msg}[{getattr(m, f)}]"] += 1
    rec = _record(path)
    assert {t.topic: t.count for t in rec.topics} == dict(want)
    assert main(["inspect", str(path)]) == 0
    out = capsys.readouterr().out
    for topic, n in want.items():
        assert f"\n{topic} " in out and f" {n} " in out
    params = {m.Name for m in ref["PARM"]}
    assert f"parameters: {len(params)}" in out
    n_notes = sum(len(ref.get(k, [])) for k in ("MSG", "MODE", "EV", "ERR"))
    assert f"annotations: {n_notes}" in out


def test_hover_streams_are_pymavlinks_fields(shared_data: Path) -> None:
    path = shared_data / HOVER
    ref, _ = _reference(path)
    rec = _record(path)
    off = rec.metadata["utc_offset_ns"]
    imu = rec.streams["imu"]
    assert imu.source.topic == "IMU[0]"
    cols = ("AccX", "AccY", "AccZ", "GyrX", "GyrY", "GyrZ")
    want = np.column_stack([_ref_column(ref["IMU"], c, ("I", 0)) for c in cols])
    np.testing.assert_array_equal(imu.values, want)
    np.testing.assert_array_equal(imu.t_ns - off,
                                  _ref_column(ref["IMU"], "TimeUS", ("I", 0)).astype(int) * 1000)
    cmd = rec.streams["actuator_command"]  # SERVO1..4_FUNCTION = 33..36: motor m on channel m
    assert cmd.source.field == "C1,C2,C3,C4"
    np.testing.assert_array_equal(cmd.values, np.column_stack(
        [_ref_column(ref["RCOU"], f"C{c}") for c in (1, 2, 3, 4)]))
    np.testing.assert_array_equal(rec.streams["voltage"].values[:, 0],
                                  _ref_column(ref["BAT"], "Volt", ("Instance", 0)))
    np.testing.assert_array_equal(rec.streams["hover_throttle"].values[:, 0],
                                  _ref_column(ref["CTUN"], "ThH"))
    q = np.column_stack([_ref_column(ref["XKQ"], f"Q{k}", ("C", 0)) for k in (1, 2, 3, 4)])
    np.testing.assert_allclose(rec.streams["attitude"].values,
                               q / np.linalg.norm(q, axis=1, keepdims=True), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(rec.streams["position"].values[:, 2],
                                  _ref_column(ref["XKF1"], "PD", ("C", 0)))
    assert "rotor_speed" not in rec.streams  # no ESC telemetry in this log
    cut = [i.message for i in rec.issues if i.kind == "truncated"]
    assert len(cut) == 1 and "cut at byte 1896448" in cut[0]


def _nearest(t: np.ndarray, tq: np.ndarray) -> np.ndarray:
    i = np.searchsorted(t, tq).clip(1, len(t) - 1)
    return np.where(np.abs(t[i - 1] - tq) < np.abs(t[i] - tq), i - 1, i)


def test_hover_att_is_the_ekf_attitude_through_the_board_trim(shared_data: Path) -> None:
    """ATT (vehicle frame) and XKQ (the autopilot frame the IMU logs in) differ by AHRS_TRIM,
    1.0 degree here; with the trim undone the two agree to the ATT's centidegree steps and the
    1 ms between their stamps."""
    path = shared_data / HOVER
    ekf = _record(path).streams["attitude"]
    att = _record(path, "attitude=ATT").streams["attitude"]
    i = _nearest(ekf.t_ns, att.t_ns)
    assert np.median(np.abs(ekf.t_ns[i] - att.t_ns)) < 2e6
    ang = 2 * np.degrees(np.arccos(np.clip(np.abs(np.sum(ekf.values[i] * att.values, 1)), 0, 1)))
    assert np.percentile(ang, 99) < 0.1
    # without the trim undone, 1 degree: the ATT Euler angles straight from pymavlink
    ref, _ = _reference(path)
    trim = [_record(path).metadata["parameters"][f"AHRS_TRIM_{a}"] for a in "XY"]
    assert math.degrees(math.hypot(*trim)) == pytest.approx(1.0, abs=0.01)
    roll = np.radians(_ref_column(ref["ATT"], "Roll"))
    r_ekf = quat_to_matrix(ekf.values[i])
    assert np.median(np.abs(np.arctan2(r_ekf[:, 2, 1], r_ekf[:, 2, 2]) - roll)) > \
        math.radians(0.5)


def test_hover_pos_is_the_ekf_position_about_another_origin(shared_data: Path) -> None:
    """POS (AHRS latitude, longitude, altitude) as NED about its first fix differs from XKF1's
    NED about the EKF origin by a constant, to the 1 ms between the stamps."""
    path = shared_data / HOVER
    ekf = _record(path).streams["position"]
    pos = _record(path, "position=POS").streams["position"]
    i = _nearest(ekf.t_ns, pos.t_ns)
    d = ekf.values[i] - pos.values
    assert np.all(np.std(d, axis=0) < 0.02)
    assert np.ptp(pos.values[:, 2]) > 4.0  # the climb to the hover: a real test of D's sign


def test_hover_gravity_at_rest_and_the_commands_aloft(shared_data: Path) -> None:
    rec = _record(shared_data / HOVER)
    imu = rec.streams["imu"]
    notes = rec.metadata["annotations"]
    armed = next(t for t, k, m in notes if m == "AUTO_ARMED")
    rest = imu.t_ns < armed
    acc = imu.values[rest, :3]
    assert np.linalg.norm(acc.mean(0)) == pytest.approx(9.80665, rel=0.01)
    assert acc[:, 2].mean() < -9.6  # specific force points up: -g along body z (down)
    up = next(t for t, k, m in notes if m == "NOT_LANDED")
    down = next(t for t, k, m in notes if m == "LAND_COMPLETE_MAYBE")
    cmd = rec.streams["actuator_command"]
    aloft = (cmd.t_ns > up + 5e9) & (cmd.t_ns < down - 5e9)
    np.testing.assert_allclose(cmd.values[aloft].mean(0), [1563, 1585, 1586, 1566], atol=6)


def test_sitl_esc_rotor_streams_and_the_rtc_clock(shared_data: Path) -> None:
    path = shared_data / SITL
    ref, _ = _reference(path)
    rec = _record(path)
    rs = rec.streams["rotor_speed"]
    assert rs.source.field == "RawRPM" and rs.values.shape[1] == 4
    np.testing.assert_array_equal(rs.values, 0.0)  # never armed
    assert [t.stream for t in rec.topics if t.msgtype == "ESC"] == ["rotor_speed"] * 4
    cur = rec.streams["rotor_current"]
    np.testing.assert_array_equal(cur.values[:, 2], _ref_column(ref["ESC"], "Curr",
                                                                ("Instance", 2)))
    assert any("no SERVOn_FUNCTION" in i.message for i in rec.issues)  # frame UNSUPPORTED
    # ArduPilot's RTC (UTC µs at TimeUS) against the GPS week/ms conversion
    rtc = [(m.Epoch - m.TimeUS) * 1000 for m in ref["RTC"]]
    assert rec.metadata["utc_offset_ns"] == pytest.approx(np.median(rtc), abs=0.2e9)
    assert rec.metadata["firmware"].startswith("ArduCopter V4.8.0-dev")


def test_real_log_cut_or_damaged_anywhere(shared_data: Path, tmp_path: Path) -> None:
    data = (shared_data / HOVER).read_bytes()
    full = sum(t.count for t in _record(shared_data / HOVER).topics)
    rng = np.random.default_rng(5)
    p = tmp_path / "cut.bin"
    for cut in rng.integers(20_000, len(data), 8):
        p.write_bytes(data[:cut])
        rec = read(p, ReadOptions())
        assert rec.issues and "imu" in rec.streams
    where = np.sort(rng.integers(20_000, len(data), 4))
    chunks = [data[a:b] for a, b in zip([0, *where], [*where, len(data)], strict=True)]
    junk = b"\x00" * 50
    p.write_bytes(junk.join(chunks))
    rec = read(p, ReadOptions())
    bad = [i.message for i in rec.issues if i.kind == "corrupt"]
    assert len(bad) == 1 and " 4 ranges " in bad[0]
    # each insertion costs the record it landed in and the one before it, at most
    assert full - 8 <= sum(t.count for t in rec.topics) < full
