"""``wrenchid simulate`` end to end: files written, summary printed, bad input refused cleanly."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from wrenchid.vehicle import load_vehicle


def test_simulate_wall_writes_log_truth_vehicle_and_summary(tmp_path: Path, run) -> None:
    out = tmp_path / "run"
    r = run("simulate", "wall", "-o", str(out), "--reaction", "stop", "--speed", "0.6",
            "--duration", "11", "--seed", "3", "--format", "bag1")
    assert r.returncode == 0, r.stderr
    assert "collisions:  1" in r.stdout
    assert "log.bag" in r.stdout
    assert {p.name for p in out.iterdir()} == {"log.bag", "truth.parquet", "vehicle.yaml",
                                               "scenario.json"}
    truth = pq.read_table(out / "truth.parquet")
    assert truth.num_rows == 11000
    meta = json.loads(truth.schema.metadata[b"wrenchid.scenario"])
    assert meta["reaction"] == "stop" and meta["seed"] == 3 and meta["speed"] == 0.6
    vehicle = load_vehicle(out / "vehicle.yaml")
    assert vehicle.name == "hummingbird"
    assert vehicle.topics["rotor_current"] == "/motor_current:current"
    scen = json.loads((out / "scenario.json").read_text())
    assert scen["summary"]["collisions"] == 1


def test_simulate_block_uses_the_fig18_setting(tmp_path: Path, run) -> None:
    """``block``: the polystyrene block, the K_I = 3 s⁻¹ force estimate and the d_v = 0.5 N·s/m
    impedance reflex of Fig. 18, recorded in the scenario and visible in the run."""
    from wrenchid.sim.contact import POLYSTYRENE

    out = tmp_path / "block"
    r = run("simulate", "block", "-o", str(out), "--reaction", "impedance", "--seed", "1")
    assert r.returncode == 0, r.stderr
    assert "polystyrene block" in r.stdout and "collisions:  1" in r.stdout
    scen = json.loads((out / "scenario.json").read_text())
    block = next(p for p in scen["planes"] if p["name"] == "wall")
    assert block["stiffness"] == POLYSTYRENE.stiffness and block["friction"] == 0.5
    truth = pq.read_table(out / "truth.parquet").to_pandas()
    # the 3 s⁻¹ estimate is slow: far below the 83-186 N impact, it peaks at a few newtons
    est = np.linalg.norm(truth[["est_fe_x", "est_fe_y", "est_fe_z"]].to_numpy(), axis=1)
    fc = np.linalg.norm(truth[["f_contact_x", "f_contact_y", "f_contact_z"]].to_numpy(), axis=1)
    assert fc.max() > 50.0 and 0.5 < est.max() < 5.0
    assert "impedance" in set(truth["reflex"])


def test_simulate_stand_as_csv(tmp_path: Path, run) -> None:
    out = tmp_path / "stand"
    r = run("simulate", "ft-stand", "-o", str(out), "--duration", "3", "--format", "csv")
    assert r.returncode == 0, r.stderr
    names = {p.name for p in (out / "log_csv").iterdir()}
    assert {"ft_wrench.csv", "rotor_speed.csv", "rotor_current.csv"} <= names


def test_compact_truth_is_the_full_truth_less_the_dropped_columns(tmp_path: Path, run) -> None:
    """``--truth compact``: the same run (same seed), the kept columns equal to float32 and the
    file a fraction of the full one."""
    from wrenchid.sim.truth import COMPACT_DROPPED

    runs = {}
    for kind in ("full", "compact"):
        out = tmp_path / kind
        r = run("simulate", "wall", "-o", str(out), "--duration", "5", "--seed", "2",
                "--truth", kind)
        assert r.returncode == 0, r.stderr
        runs[kind] = out / "truth.parquet"
    full = pq.read_table(runs["full"]).to_pandas()
    compact = pq.read_table(runs["compact"]).to_pandas()
    assert list(compact.columns) == [c for c in full.columns if not COMPACT_DROPPED.match(c)]
    assert {"w0", "est_fe_x", "cmd_fz", "f_wind_x"} <= set(full) - set(compact)
    for c in ("x", "qw", "fe_x", "f_contact_x", "plane_nx"):
        assert compact[c].dtype == np.float32
        np.testing.assert_array_equal(compact[c].to_numpy(), full[c].to_numpy(np.float32), c)
    assert compact["t_ns"].equals(full["t_ns"]) and compact["t"].equals(full["t"])
    assert runs["compact"].stat().st_size < 0.25 * runs["full"].stat().st_size


def test_bad_input_is_one_line_and_writes_nothing(tmp_path: Path, capsys) -> None:
    from wrenchid.cli import main

    def fails(*args: str) -> str:
        capsys.readouterr()
        assert main(list(args)) == 2
        err = capsys.readouterr().err
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert len(lines) == 1 and "Traceback" not in err, err
        return lines[0]

    out = tmp_path / "never"
    line = fails("simulate", "hover", "-o", str(out), "--vehicle", str(tmp_path / "missing.yaml"))
    assert "missing.yaml" in line and "no such file" in line
    line = fails("simulate", "hover", "-o", str(out), "--reaction", "stop")
    assert "wall, block and collision scenarios, not hover" in line
    assert "--format" in fails("simulate", "hover", "-o", str(out), "--format", "hdf5")
    assert "scenario" in fails("simulate", "orbit", "-o", str(out))
    assert "--truth: expected full or compact" in fails("simulate", "hover", "-o", str(out),
                                                         "--truth", "lean")
    assert not out.exists()
    blocker = tmp_path / "file"
    blocker.write_text("x")
    line = fails("simulate", "hover", "-o", str(blocker), "--duration", "0.5")
    assert "expected an output directory" in line
    assert blocker.read_text() == "x"
    # a vehicle file that is not valid fails before anything is written
    bad = tmp_path / "bad.yaml"
    bad.write_text("mass: -1\ninertia: [1, 1, 1]\nrotors: []\n")
    assert "bad.yaml" in fails("simulate", "hover", "-o", str(out), "--vehicle", str(bad))
    # numbers that are not numbers, or a run longer than a day
    for value in ("nan", "inf", "-1", "1e9"):
        assert "--duration" in fails("simulate", "hover", "-o", str(out), "--duration", value)
    assert "--load-mass: expected a finite number" in fails(
        "simulate", "load", "-o", str(out), "--load-mass", "nan", "--duration", "1")
    assert not out.exists()


# 2026-03-01T12:00:00Z: 56 years of 365 days, 14 leap days (1972..2024), 59 days of 2026 and
# 12 hours after the epoch
MARCH_2026_NS = ((56 * 365 + 14 + 59) * 86_400 + 12 * 3600) * 10**9


@pytest.mark.parametrize(("fmt", "log"), [("mcap", "log.mcap"), ("bag1", "log.bag")])
def test_start_time_moves_every_stamp_by_the_offset(tmp_path: Path, capsys, fmt: str,
                                                   log: str) -> None:
    """--start-time: the log's stamps (every stream, header and log time as the reader sees
    them), truth.parquet's t_ns and the Recording's start_ns move by exactly the offset from the
    default start; the values do not change (same seed)."""
    from wrenchid.cli import main
    from wrenchid.logs import open_log
    from wrenchid.recording import ReadOptions
    from wrenchid.sim.runner import START_NS

    runs = {}
    for name, extra in (("default", ()), ("iso", ("--start-time", "2026-03-01T12:00:00Z")),
                        ("ns", ("--start-time", str(MARCH_2026_NS + 1)))):
        out = tmp_path / name
        capsys.readouterr()
        code = main(["simulate", "ft-stand", "-o", str(out), "--duration", "2.5", "--seed", "5",
                     "--format", fmt, *extra])
        captured = capsys.readouterr()
        assert code == 0, captured.err
        runs[name] = (out, captured.out)
    assert "start:       2026-03-01T12:00:00Z (1772366400000000000 ns)" in runs["iso"][1]
    base_dir = runs["default"][0]
    base_rec = open_log(base_dir / log, ReadOptions.build(load_vehicle(base_dir / "vehicle.yaml")))
    base_truth = pq.read_table(base_dir / "truth.parquet").to_pandas()
    assert base_rec.start_ns == START_NS
    for name, offset in (("iso", MARCH_2026_NS - START_NS), ("ns", MARCH_2026_NS + 1 - START_NS)):
        out = runs[name][0]
        rec = open_log(out / log, ReadOptions.build(load_vehicle(out / "vehicle.yaml")))
        assert rec.start_ns - base_rec.start_ns == offset
        assert set(rec.streams) == set(base_rec.streams)
        for k, st in rec.streams.items():
            np.testing.assert_array_equal(st.t_ns - base_rec.streams[k].t_ns, offset)
            np.testing.assert_array_equal(st.values, base_rec.streams[k].values)
        truth = pq.read_table(out / "truth.parquet").to_pandas()
        np.testing.assert_array_equal(truth["t_ns"].to_numpy() - base_truth["t_ns"].to_numpy(),
                                      offset)
        np.testing.assert_array_equal(truth["f_mount_z"], base_truth["f_mount_z"])
        scen = json.loads((out / "scenario.json").read_text())
        assert scen["start_ns"] == START_NS + offset


def test_start_time_in_the_python_api() -> None:
    from wrenchid.errors import ConfigError
    from wrenchid.sim.runner import simulate
    from wrenchid.sim.scenarios import build

    sc = build("hover", duration=0.2)
    a = simulate(sc, seed=1)
    b = simulate(sc, seed=1, start_ns=MARCH_2026_NS)
    np.testing.assert_array_equal(b.t_ns - a.t_ns, MARCH_2026_NS - a.t_ns[0])
    assert b.t_ns[0] == MARCH_2026_NS
    np.testing.assert_array_equal(a.state, b.state)
    with pytest.raises(ConfigError, match="`start_ns`: expected integer nanoseconds"):
        simulate(sc, start_ns=1.5e18)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="`start_ns`: expected a stamp at or after 1970"):
        simulate(sc, start_ns=-1)


def test_bad_start_times_are_one_line(tmp_path: Path, capsys) -> None:
    from wrenchid.cli import main

    out = tmp_path / "never"
    for value, needle in (("yesterday", "expected an ISO 8601 UTC time"),
                          ("2026-13-01T00:00:00Z", "expected an ISO 8601 UTC time"),
                          ("1969-12-31T23:59:59Z", "at or after 1970-01-01T00:00:00Z"),
                          ("-5", "at or after 1970"),
                          ("9223372036854775000", "fits in int64")):
        capsys.readouterr()
        assert main(["simulate", "hover", "-o", str(out), "--duration", "0.5", "--start-time",
                     value]) == 2
        err = capsys.readouterr().err
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert len(lines) == 1 and "Traceback" not in err, err
        assert "--start-time" in lines[0] and needle in lines[0], lines[0]
    assert not out.exists()
