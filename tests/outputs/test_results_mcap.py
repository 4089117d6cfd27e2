"""``results.mcap`` of the bundled multi-collision replay, read back by mcap + mcap_ros2,
rosbags and wrenchid; its frames against closed-form rotations.

Independent truths: the source log's own IMU stamps (decoded by mcap_ros2), the values of
``estimate.parquet`` and ``events.csv`` (written by other code) under the REP-103 maps
(FRD -> FLU negates y and z; NED -> ENU swaps x and y and negates z), scipy's rotations, and
quaternions of rotations about one axis written down by hand.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
from cliutil import run_cli
from mcap.reader import SeekingReader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from scipy.spatial.transform import Rotation

from wrenchid.cli.replay_cmd import summary
from wrenchid.errors import DataError, OutputError
from wrenchid.logs import open_log
from wrenchid.outputs import (
    REPLAY_FILES,
    RESULTS_MCAP,
    ReplayOutputs,
    ResultsMcap,
    read_results_mcap,
    write_replay,
)
from wrenchid.outputs.mcap_write import write_mcap
from wrenchid.outputs.results_mcap import BODY_FRAME, TOPICS, WORLD_FRAME, EventMarkers
from wrenchid.replay import ReplayResult, run_replay
from wrenchid.vehicle import load_vehicle

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "datasets" / "multi_collision"


@pytest.fixture(scope="module")
def replayed() -> ReplayResult:
    return run_replay(DATA / "log.mcap", load_vehicle(DATA / "vehicle.yaml"))


@pytest.fixture(scope="module")
def out_dir(replayed: ReplayResult, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("replay") / "out"
    write_replay(replayed, out)
    return out


def decoded(path: Path | io.BytesIO, topics: list[str] | None = None
            ) -> dict[str, list[tuple[int, object]]]:
    """``{topic: [(log time, message)]}``, CRCs checked, every message (of ``topics``) decoded
    by mcap_ros2."""
    out: dict[str, list[tuple[int, object]]] = {}
    fh = path if isinstance(path, io.BytesIO) else path.open("rb")
    with fh:
        reader = SeekingReader(fh, validate_crcs=True, decoder_factories=[DecoderFactory()])
        for _s, ch, msg, dec in reader.iter_decoded_messages(topics=topics):
            out.setdefault(ch.topic, []).append((msg.log_time, dec))
    return out


@pytest.fixture(scope="module")
def messages(out_dir: Path) -> dict[str, list[tuple[int, object]]]:
    return decoded(out_dir / RESULTS_MCAP)


def test_written_with_the_tables_and_every_message_decodes(
        out_dir: Path, messages: dict[str, list[tuple[int, object]]]) -> None:
    assert sorted(p.name for p in out_dir.iterdir()) == sorted([*REPLAY_FILES, RESULTS_MCAP])
    info = read_results_mcap(out_dir / RESULTS_MCAP)
    assert info.format_version == 1
    assert dict(info.topics) == {topic: (typ, len(messages.get(topic, [])))
                                 for topic, typ in TOPICS.values()}
    assert sum(len(v) for v in messages.values()) == sum(c for _t, c in info.topics.values())


def test_stamps_are_the_source_logs(out_dir: Path,
                                    messages: dict[str, list[tuple[int, object]]]) -> None:
    tables = ReplayOutputs.read(out_dir)
    t_ns = tables.estimate.t_ns
    assert t_ns is not None
    with (DATA / "log.mcap").open("rb") as fh:
        reader = SeekingReader(fh, decoder_factories=[DecoderFactory()])
        imu = np.array([d.header.stamp.sec * 10**9 + d.header.stamp.nanosec
                        for _s, _c, _m, d in reader.iter_decoded_messages(topics=["/imu"])])
    np.testing.assert_array_equal(t_ns, imu[:t_ns.size])  # the grid is the IMU's stamps
    for name in ("wrench", "force_world", "highpass"):
        got = messages[TOPICS[name][0]]
        np.testing.assert_array_equal([t for t, _ in got], t_ns)
        np.testing.assert_array_equal(
            [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in got], t_ns)
    for topic in (TOPICS["tf"][0], TOPICS["detector"][0]):
        assert np.isin([t for t, _ in messages[topic]], t_ns).all()


def test_wrench_and_highpass_are_flu(out_dir: Path, replayed: ReplayResult,
                                     messages: dict[str, list[tuple[int, object]]]) -> None:
    est = ReplayOutputs.read(out_dir).estimate
    wrench = messages[TOPICS["wrench"][0]]
    assert {m.header.frame_id for _, m in wrench} == {BODY_FRAME}
    f = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z] for _, m in wrench])
    tq = np.array([[m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z] for _, m in wrench])
    flu = np.array([1.0, -1.0, -1.0])
    np.testing.assert_array_equal(f, est.force * flu)
    np.testing.assert_array_equal(tq, est.torque * flu)
    hp = np.array([[m.vector.x, m.vector.y, m.vector.z]
                   for _, m in messages[TOPICS["highpass"][0]]])
    assert est.hp is not None
    np.testing.assert_array_equal(hp, est.hp * flu)
    # the world force: scipy's rotation of the FRD force into NED, then NED -> ENU
    world = messages[TOPICS["force_world"][0]]
    assert {m.header.frame_id for _, m in world} == {WORLD_FRAME}
    q = replayed.flight.attitude
    ned = Rotation.from_quat(q[:, [1, 2, 3, 0]]).apply(est.force)
    enu = np.array([[m.vector.x, m.vector.y, m.vector.z] for _, m in world])
    np.testing.assert_allclose(enu, ned[:, [1, 0, 2]] * [1, 1, -1], atol=1e-12)


def test_one_marker_array_per_event_at_its_onset(
        out_dir: Path, messages: dict[str, list[tuple[int, object]]]) -> None:
    tables = ReplayOutputs.read(out_dir)
    ev, t, t_ns = tables.events, tables.estimate.t, tables.estimate.t_ns
    assert t_ns is not None
    arrays = messages[TOPICS["events"][0]]
    assert len(arrays) == len(ev.id) == 9
    for k, (stamp, arr) in enumerate(arrays):
        onset = int(t_ns[np.argmin(np.abs(t - ev.t_start[k]))])
        assert stamp == onset
        label = [m for m in arr.markers if m.ns == "wrenchid/label"]
        assert len(label) == 1
        assert label[0].text == f"{ev.kind[k]} {ev.id[k]}: {ev.peak_force[k]:.3g} N"
        for m in arr.markers:
            assert m.id == ev.id[k]
            assert m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == onset
            life = m.lifetime.sec + m.lifetime.nanosec * 1e-9
            assert life >= max(ev.t_end[k] - ev.t_start[k] - 1e-6, 0.5 - 1e-9)
            assert m.pose.orientation.w != 0 or m.ns == "wrenchid/plane"
        spheres = [m for m in arr.markers if m.ns == "wrenchid/point"]
        if np.all(np.isfinite(ev.point[k])):
            (s,) = spheres
            assert s.header.frame_id == BODY_FRAME and s.type == 2 and s.frame_locked
            np.testing.assert_allclose([s.pose.position.x, s.pose.position.y, s.pose.position.z],
                                       ev.point[k] * [1, -1, -1], atol=1e-12)
            (arrow,) = [m for m in arr.markers if m.ns == "wrenchid/force"]
            head = arrow.points[1]
            np.testing.assert_allclose([head.x, head.y, head.z], ev.point[k] * [1, -1, -1])
        else:
            assert not spheres
        planes = [m for m in arr.markers if m.ns == "wrenchid/plane"]
        if np.all(np.isfinite(ev.plane[k])):
            (p,) = planes
            assert p.header.frame_id == WORLD_FRAME and p.type == 1
            np.testing.assert_allclose([p.pose.position.x, p.pose.position.y, p.pose.position.z],
                                       ev.plane[k][[1, 0, 2]] * [1, 1, -1], atol=1e-12)
            # the cube's z axis is the plane normal, in ENU
            o = p.pose.orientation
            z = Rotation.from_quat([o.x, o.y, o.z, o.w]).apply([0.0, 0.0, 1.0])
            np.testing.assert_allclose(z, ev.normal[k][[1, 0, 2]] * [1, 1, -1], atol=1e-9)
    kinds = [ev.kind[k] for k in range(len(ev.id))]
    assert kinds.count("collision") == 5


def _known(n: int = 200, rate: float = 500.0, yaw: float = 90.0, roll: float = 30.0
           ) -> ResultsMcap:
    """A vehicle facing east (NED yaw 90 deg) rolled right wing down by 30 deg, at NED
    (1, 2, 3), pushed by the body-FRD force (1, 2, 3)."""
    t_ns = 10**18 + np.round(np.arange(n) / rate * 1e9).astype(np.int64)
    half_y, half_r = math.radians(yaw) / 2, math.radians(roll) / 2
    qz = np.array([math.cos(half_y), 0, 0, math.sin(half_y)])
    qx = np.array([math.cos(half_r), math.sin(half_r), 0, 0])
    w1, x1, y1, z1 = qz
    w2, x2, y2, z2 = qx
    q = np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                  w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])
    flags = np.zeros((n, 5), dtype=bool)
    flags[n // 2:, 0] = True
    ones = np.ones(n, dtype=bool)
    force = np.tile([1.0, 2.0, 3.0], (n, 1))
    event = EventMarkers(1, "landing", int(t_ns[10]), int(t_ns[10]), 5.0)
    return ResultsMcap(t_ns, force, force * 0.1, force * 0.01, flags, np.tile(q, (n, 1)), ones,
                       np.tile([1.0, 2.0, 3.0], (n, 1)), ones, (event,))


def _write(res: ResultsMcap, *topics: str) -> dict[str, list[tuple[int, object]]]:
    buf = io.BytesIO()
    res.write_to(buf)
    buf.seek(0)
    return decoded(buf, list(topics) or None)


def test_frames_of_a_known_attitude() -> None:
    got = _write(_known(n=20))
    (_t, tf0) = got["/tf"][0]
    tr = tf0.transforms[0]
    assert (tr.header.frame_id, tr.child_frame_id) == (WORLD_FRAME, BODY_FRAME)
    # facing east is ENU yaw 0; right wing down is a +30 deg roll about FLU x (left side up)
    r = tr.transform.rotation
    s, c = math.sin(math.radians(15)), math.cos(math.radians(15))
    np.testing.assert_allclose(np.sign(r.w) * np.array([r.x, r.y, r.z, r.w]), [s, 0, 0, c],
                               atol=1e-12)
    p = tr.transform.translation
    assert (p.x, p.y, p.z) == (2.0, 1.0, -3.0)
    (_t, w0) = got["/wrenchid/wrench"][0]
    assert (w0.wrench.force.x, w0.wrench.force.y, w0.wrench.force.z) == (1.0, -2.0, -3.0)
    # body forward is east; body right (rolled 30 deg down) is south and down
    (_t, v0) = got["/wrenchid/force_world"][0]
    right = np.array([0.0, -math.cos(math.radians(30)), -math.sin(math.radians(30))])
    down = np.array([0.0, math.sin(math.radians(30)), -math.cos(math.radians(30))])
    np.testing.assert_allclose([v0.vector.x, v0.vector.y, v0.vector.z],
                               [1.0, 0.0, 0.0] + 2.0 * right + 3.0 * down, atol=1e-12)


def test_facing_north_is_enu_yaw_90() -> None:
    got = _write(_known(n=20, yaw=0.0, roll=0.0), "/tf")["/tf"]
    tf = got[0][1].transforms[0].transform.rotation
    h = math.sqrt(0.5)
    np.testing.assert_allclose(np.sign(tf.w) * np.array([tf.x, tf.y, tf.z, tf.w]), [0, 0, h, h],
                               atol=1e-12)


@pytest.mark.parametrize(("rate", "step"), [(500.0, 10), (1000.0, 20), (333.0, 7), (40.0, 1)])
def test_tf_at_most_50_hz(rate: float, step: int) -> None:
    res = _known(n=700, rate=rate)
    np.testing.assert_array_equal(res.tf_rows(), np.arange(0, 700, step))
    got = _write(res, "/tf")["/tf"]
    assert len(got) == len(range(0, 700, step))


def test_flags_step_where_they_change() -> None:
    res = _known(n=200)
    np.testing.assert_array_equal(res.flag_rows(), [0, 99, 100, 199])
    both = _write(res, "/wrenchid/detector", "/wrenchid/events")
    got = both["/wrenchid/detector"]
    assert [list(m.data) for _t, m in got] == [[0, 0, 0, 0, 0], [0, 0, 0, 0, 0],
                                               [1, 0, 0, 0, 0], [1, 0, 0, 0, 0]]
    assert got[0][1].layout.dim[0].label == "cd,cd0,contact,flying,usable"
    markers = both["/wrenchid/events"][0][1].markers
    assert [m.ns for m in markers] == ["wrenchid/label"]  # nothing located: the label alone
    assert markers[0].lifetime.sec + markers[0].lifetime.nanosec * 1e-9 == 0.5


def test_rosbags_reads_it(out_dir: Path) -> None:
    counts: dict[str, int] = {}
    with AnyReader([out_dir / RESULTS_MCAP]) as reader:
        for con, stamp, raw in reader.messages():
            msg = reader.deserialize(raw, con.msgtype)
            counts[con.topic] = counts.get(con.topic, 0) + 1
            if con.topic == TOPICS["wrench"][0]:
                assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == stamp
    info = read_results_mcap(out_dir / RESULTS_MCAP)
    assert counts == {t: c for t, (_typ, c) in info.topics.items() if c}


def test_wrenchid_reads_it(out_dir: Path, messages: dict[str, list[tuple[int, object]]]) -> None:
    rec = open_log(out_dir / RESULTS_MCAP)
    assert {t.topic for t in rec.topics} == {topic for topic, _ in TOPICS.values()}
    ft = rec.stream("ft_wrench")  # a WrenchStamped not named as a command: an F/T stream
    assert ft.source.topic == TOPICS["wrench"][0]
    want = [[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z]
            for _t, m in messages[TOPICS["wrench"][0]]]
    np.testing.assert_array_equal(ft.values[:, :3], want)


def test_inspect_lists_it(out_dir: Path) -> None:
    res = run_cli("inspect", out_dir / RESULTS_MCAP)
    assert res.returncode == 0, res.stderr
    for topic, typ in TOPICS.values():
        assert topic in res.stdout and typ in res.stdout
    doc = json.loads(run_cli("inspect", out_dir / RESULTS_MCAP, "--json").stdout)
    assert doc["streams"]["ft_wrench"]["topic"] == TOPICS["wrench"][0]


def test_no_mcap_writes_the_tables_only(tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    res = cli("replay", DATA / "log.mcap", "-v", DATA / "vehicle.yaml", "-o", tmp_path / "o",
              "--no-mcap")
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == sorted(REPLAY_FILES)
    assert RESULTS_MCAP not in res.stdout


def test_summary_names_the_mcap(replayed: ReplayResult, tmp_path: Path) -> None:
    assert summary(replayed, tmp_path, True).endswith(f"{tmp_path / RESULTS_MCAP}")
    assert RESULTS_MCAP not in summary(replayed, tmp_path, False)


def test_all_files_or_none(replayed: ReplayResult, tmp_path: Path,
                           monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(self: ResultsMcap, stream: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(ResultsMcap, "write_to", broken)
    with pytest.raises(OutputError, match=RESULTS_MCAP):
        write_replay(replayed, tmp_path / "o")
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_batch_outputs_stay_the_tables(replayed: ReplayResult) -> None:
    assert REPLAY_FILES == ("estimate.parquet", "events.csv", "run.json")
    assert ReplayOutputs.from_result(replayed).mcap is None


def test_refused_files(tmp_path: Path) -> None:
    bad = tmp_path / "results.mcap"
    bad.write_bytes(b"not an mcap file")
    with pytest.raises(DataError, match=str(bad)):
        read_results_mcap(bad)
    with bad.open("wb") as fh:
        write_mcap(fh, _known().topics(), {"wrenchid.results": {"format_version": "2"}})
    with pytest.raises(DataError, match="newer"):
        read_results_mcap(bad)
    with bad.open("wb") as fh:
        write_mcap(fh, _known().topics())
    with pytest.raises(DataError, match=r"wrenchid\.results"):
        read_results_mcap(bad)
