"""The bundled datasets: present, readable by wrenchid, and what the documented command makes."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from wrenchid.sim.datasets import DATASETS, DATASETS_DIR, generate


@pytest.mark.parametrize("spec", DATASETS, ids=[d.name for d in DATASETS])
def test_bundled_dataset_is_complete_and_readable(spec):
    from wrenchid.align import align
    from wrenchid.logs import open_log
    from wrenchid.recording import ReadOptions
    from wrenchid.vehicle import load_vehicle

    d = DATASETS_DIR / spec.name
    assert {p.name for p in d.iterdir()} >= {"log.mcap", "truth.parquet", "vehicle.yaml",
                                             "scenario.json"}
    meta = json.loads((d / "scenario.json").read_text())
    assert meta["scenario"] == spec.scenario and meta["seed"] == spec.seed
    vehicle = load_vehicle(d / "vehicle.yaml")
    rec = open_log(d / "log.mcap", ReadOptions.build(vehicle))
    assert {"rotor_speed", "rotor_current", "actuator_command"} <= set(rec.streams)
    truth = pq.read_table(d / "truth.parquet", columns=["t_ns"]).column("t_ns").to_numpy()
    assert rec.start_ns == truth[0]
    if spec.scenario == "ft-stand":
        # a stand rig's log: F/T, ESC telemetry, commands; no IMU, no motion capture
        assert "ft_wrench" in rec.streams
        assert not {"imu", "attitude", "position", "velocity"} & set(rec.streams)
    else:
        flight = align(rec)
        assert {"imu", "attitude", "position", "velocity"} <= set(flight.data)
        # the raw IMU carries no orientation: the attitude is motion capture's
        assert rec.streams["attitude"].source.topic == "/mocap/pose"
        assert "wrench_command" not in rec.streams


def test_bundled_datasets_are_a_few_megabytes():
    """Issue #3 asks for a small committed set, a few MB in all."""
    files = [p for p in DATASETS_DIR.rglob("*") if p.is_file()]
    total = sum(p.stat().st_size for p in files)
    assert total < 6.5e6, f"datasets/ holds {total / 1e6:.2f} MB"


@pytest.mark.parametrize("name", ["multi_collision", "stand"])
def test_bundled_logs_read_alike_by_mcap_rosbags_and_wrenchid(name):
    """mcap's reader, rosbags' and wrenchid's find the same messages in a bundled log."""
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    from wrenchid.logs import open_log

    path = DATASETS_DIR / name / "log.mcap"
    stamps: dict[str, list[int]] = {}
    with path.open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        for _schema, channel, message in reader.iter_messages():
            stamps.setdefault(channel.topic, []).append(message.log_time)
    assert sum(map(len, stamps.values())) == summary.statistics.message_count
    with AnyReader([path]) as bag:
        by_rosbags: dict[str, int] = {}
        for conn, _t, _raw in bag.messages():
            by_rosbags[conn.topic] = by_rosbags.get(conn.topic, 0) + 1
    assert by_rosbags == {k: len(v) for k, v in stamps.items()}
    rec = open_log(path)
    for stream in rec.streams.values():
        topic = stream.source.topic
        np.testing.assert_array_equal(stream.t_ns, np.sort(stamps[topic]), err_msg=topic)


def test_compact_truth_keeps_what_the_issue_names():
    """The compact truth keeps the true external wrench, contacts, planes and reflex state (what
    issue #3 names) and the wind; the external force it keeps is the wind's drag in calm
    hover before the wall."""
    t = pq.read_table(DATASETS_DIR / "wind_wall" / "truth.parquet").to_pandas()
    for c in ("t", "t_ns", "x", "qw", "fe_x", "me_z", "f_contact_x", "contact",
              "contact_point_x", "contact_world_x", "plane_nx", "plane_px", "reflex", "cd",
              "wind_x"):
        assert c in t.columns, c
    for c in ("w0", "wdot_mean0", "u0", "i0", "tau_fz", "cmd_fz", "est_fe_x", "hp_x",
              "gyro_x", "specific_force_x", "f_wind_x"):
        assert c not in t.columns, c
    # in the wind, before the wall, the external force is the drag: in the world it points
    # along the wind (the vehicle holds its position, so its airspeed is minus the wind)
    from wrenchid.frames import quat_rotate

    tt = t["t"].to_numpy()
    calm = ~t["contact"].to_numpy() & (tt > 2.0) & (tt < 8.0)
    q = t[["qw", "qx", "qy", "qz"]].to_numpy(np.float64)[calm]
    f_world = quat_rotate(q, t[["fe_x", "fe_y", "fe_z"]].to_numpy(np.float64)[calm])
    wind = t[["wind_x", "wind_y", "wind_z"]].to_numpy(np.float64)[calm]
    cos = np.sum(f_world[:, :2] * wind[:, :2], axis=1) / (
        np.linalg.norm(f_world[:, :2], axis=1) * np.linalg.norm(wind[:, :2], axis=1))
    assert np.median(cos) > 0.9


def test_full_variant_has_every_truth_column(tmp_path):
    """``--full``: the same logs and the complete truth, of which the compact one is a part."""
    from wrenchid.sim.datasets import main

    name = "takeoff_landing"
    assert main([str(tmp_path), name, "--full"]) == 0
    full = pq.read_table(tmp_path / name / "truth.parquet").to_pandas()
    compact = pq.read_table(DATASETS_DIR / name / "truth.parquet").to_pandas()
    from wrenchid.sim.truth import COMPACT_DROPPED

    assert [c for c in full.columns if not COMPACT_DROPPED.match(c)] == list(compact.columns)
    # every column of the module table: 4 rotors of each rotor family, 6 of each wrench family
    dropped = [c for c in full.columns if COMPACT_DROPPED.match(c)]
    for family in ("w", "wdot", "u", "i", "w_mean", "wdot_mean", "i_mean"):
        assert [c for c in dropped if c.rstrip("0123456789") == family] == \
            [f"{family}{k}" for k in range(4)], family
    for prefix, n in (("tau_", 6), ("cmd_", 6), ("est_", 6), ("hp_", 3),
                      ("specific_force_", 3), ("gyro_", 3), ("f_wind_", 3), ("m_wind_", 3)):
        assert sum(c.startswith(prefix) for c in dropped) == n, prefix
    assert len(dropped) == 7 * 4 + 6 * 3 + 3 * 5
    for c in ("fe_z", "z", "t"):
        np.testing.assert_allclose(full[c], compact[c], rtol=1e-5, atol=1e-6, err_msg=c)
    # the drag part left out of the compact truth is fe minus the parts kept
    rest = sum(full[f"f_{p}_z"] for p in ("contact", "load", "push", "mount"))
    np.testing.assert_allclose(full["f_wind_z"], full["fe_z"] - rest, atol=1e-5)


def test_dataset_command_refuses_unknown_names_and_options(tmp_path, capsys, monkeypatch):
    from wrenchid.sim.datasets import main

    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    assert main([str(out), "nosuch"]) == 2
    assert main([str(out), "--fast"]) == 2
    assert main(["stand"]) == 2         # a dataset name where OUT_DIR goes
    assert main(["--full"]) == 2        # the complete truth never replaces the bundled one
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 4
    assert err[0].startswith("wrenchid.sim.datasets: NAME: expected one of excitation, ")
    assert err[0].endswith("got 'nosuch'")
    assert err[1] == ("wrenchid.sim.datasets: expected [OUT_DIR] [NAME...] [--full], got "
                      "option '--fast'")
    assert "OUT_DIR: expected a directory, got the dataset name 'stand'" in err[2]
    assert err[3].startswith("wrenchid.sim.datasets: --full: expected an OUT_DIR")
    assert not any(tmp_path.iterdir())


def test_dataset_sensor_rates_are_the_documented_ones():
    """The rates docs/simulate.md gives: flights IMU 500 Hz, motion capture, ESC and commands
    100 Hz (the excitation flight's ESC 250 Hz); the stand F/T and ESC 500 Hz, commands 100 Hz."""
    from mcap.reader import make_reader

    def rates(name):
        with (DATASETS_DIR / name / "log.mcap").open("rb") as fh:
            s = make_reader(fh).get_summary()
        dur = (s.statistics.message_end_time - s.statistics.message_start_time) * 1e-9
        return {s.channels[c].topic: round(n / dur, -1)
                for c, n in s.statistics.channel_message_counts.items()}

    for name in ("multi_collision", "wind_wall", "takeoff_landing", "excitation"):
        esc = 250.0 if name == "excitation" else 100.0
        assert rates(name) == {"/imu": 500.0, "/mocap/pose": 100.0, "/mocap/twist": 100.0,
                               "/motor_speed": esc, "/motor_current": esc,
                               "/command/motor_speed": 100.0}, name
    assert rates("stand") == {"/ft_sensor/wrench": 500.0, "/motor_speed": 500.0,
                              "/motor_current": 500.0, "/command/motor_speed": 100.0}


def test_the_command_reproduces_a_bundled_dataset(tmp_path):
    """Regenerating the smallest dataset gives the committed truth (same seed)."""
    name = "takeoff_landing"
    generate(tmp_path, (name,))
    new = pq.read_table(tmp_path / name / "truth.parquet").to_pandas()
    old = pq.read_table(DATASETS_DIR / name / "truth.parquet").to_pandas()
    assert list(new.columns) == list(old.columns)
    numeric = new.select_dtypes(include=[np.number, bool]).columns
    for c in numeric:
        # float32 storage; identical on the machine that made them, rounding-close elsewhere
        np.testing.assert_allclose(new[c].to_numpy(np.float64), old[c].to_numpy(np.float64),
                                   rtol=1e-5, atol=1e-6, err_msg=c)
