"""``wrenchid batch`` on simulated flights: the process pool and a Dask cluster agree, the fleet
rows match the simulation's truth, failures are recorded, unchanged logs are skipped, and the
report shows the fleet.

The fleet: airframe hb-01 hovers on days 0, 10 and 20 with its propellers giving 100 %, 95 % and
90 % of the nominal thrust (the vehicle file keeps the nominal k_T, as an operator's would);
airframe hb-02 hits a wall at 2 m/s on day 5. Beside them: an empty file, a file cut after 300
bytes, a text file named .mcap, an MCAP named .bag, and an MCAP cut in half.
"""

from __future__ import annotations

import contextlib
import csv
import io
import re
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from simlogs import DAY_NS, replay_vehicle, write_flight

from wrenchid.batch.runner import LogTask, run_batch, run_tasks
from wrenchid.cli import main
from wrenchid.errors import ConfigError
from wrenchid.estimate import EstimatorGains
from wrenchid.frames import GRAVITY
from wrenchid.replay import ReplayOptions
from wrenchid.sim.physics import OUT
from wrenchid.sim.runner import START_NS
from wrenchid.vehicle import load_vehicle

HOVER_S = 6.0
KT = {"day00": 1.00, "day10": 0.95, "day20": 0.90}


@dataclass(frozen=True)
class Fleet:
    root: Path
    logs: Path
    mapping: Path
    wall_episodes: int
    wall_first_contact_s: float
    mass: float


@pytest.fixture(scope="module")
def fleet(tmp_path_factory: pytest.TempPathFactory) -> Fleet:
    root = tmp_path_factory.mktemp("fleet")
    logs = root / "logs"
    veh = root / "vehicles"
    base = Path(__file__).resolve().parents[2] / "datasets" / "vehicles" / "hummingbird.yaml"
    hb1 = replay_vehicle(veh / "hb-01.yaml", base)
    hb2 = replay_vehicle(veh / "hb-02.yaml", base)
    text = yaml.safe_load(hb2.read_text())
    text["name"] = "hb-02"
    hb2.write_text(yaml.safe_dump(text, sort_keys=False))
    text = yaml.safe_load(hb1.read_text())
    text["name"] = "hb-01"
    hb1.write_text(yaml.safe_dump(text, sort_keys=False))
    nominal = load_vehicle(base)
    for i, (day, factor) in enumerate(KT.items()):
        write_flight(logs / "hb-01" / day, "hover", nominal, duration=HOVER_S, seed=i,
                     start_ns=START_NS + int(day[3:]) * DAY_NS, kt_factor=factor)
    _, wall = write_flight(logs / "hb-02" / "wall", "wall", nominal, seed=7, speed=2.0,
                           start_ns=START_NS + 5 * DAY_NS)
    bad = logs / "bad"
    bad.mkdir()
    good = (logs / "hb-01" / "day00" / "log.mcap").read_bytes()
    (bad / "empty.mcap").write_bytes(b"")
    (bad / "cut.mcap").write_bytes(good[:300])
    (bad / "notes.mcap").write_text("flight notes: gusty, prop 3 chipped\n")
    (bad / "named.bag").write_bytes(good)
    (bad / "half.mcap").write_bytes(good[: len(good) // 2])
    mapping = root / "fleet.yaml"
    mapping.write_text('"logs/hb-02": vehicles/hb-02.yaml\n"**": vehicles/hb-01.yaml\n')
    plane = wall.out[:, OUT.PLANE].astype(int)
    names = [p.name for p in wall.scenario.planes]
    touching = np.array([i >= 0 and names[i] != "floor" for i in plane])
    first = float(wall.t[np.flatnonzero(touching)[0]])
    return Fleet(root, logs, mapping, wall.collisions, first, nominal.mass)


def _args(f: Fleet) -> list[str]:
    # a folder, a recursive glob and a folder of bad files (with the .bag picked up by the
    # default patterns)
    return [str(f.logs / "hb-01"), str(f.logs / "hb-02" / "**" / "*.mcap"), str(f.logs / "bad")]


@dataclass(frozen=True)
class CommandRun:
    out: Path
    code: int
    stdout: str
    stderr: str


@pytest.fixture(scope="module")
def pool_run(fleet: Fleet, tmp_path_factory: pytest.TempPathFactory) -> CommandRun:
    """The fleet batch on the local pool, run once through the command line (in-process)."""
    out = tmp_path_factory.mktemp("pool") / "batch"
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main(["batch", *_args(fleet), "--vehicle", str(fleet.mapping), "-o", str(out),
                     "--jobs", "2"])
    return CommandRun(out, code, stdout.getvalue(), stderr.getvalue())


@pytest.fixture(scope="module")
def pool_dir(pool_run: CommandRun) -> Path:
    assert pool_run.code == 0, pool_run.stderr
    return pool_run.out


def test_pool_and_dask_write_identical_fleet_tables(fleet: Fleet, pool_dir: Path,
                                                    tmp_path: Path) -> None:
    from distributed import LocalCluster

    out = tmp_path / "dask"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster:
        res = run_batch(_args(fleet), fleet.mapping, out, scheduler=cluster.scheduler_address)
    assert res.workers.startswith("Dask scheduler") and res.workers.endswith("2 workers")
    assert (out / "fleet.parquet").read_bytes() == (pool_dir / "fleet.parquet").read_bytes()
    assert (out / "failures.csv").read_text() == (pool_dir / "failures.csv").read_text()
    for name in ("day00-log", "wall-log"):
        a = pd.read_parquet(out / name / "estimate.parquet")
        b = pd.read_parquet(pool_dir / name / "estimate.parquet")
        pd.testing.assert_frame_equal(a, b)


def test_fleet_rows_against_the_simulation(fleet: Fleet, pool_dir: Path) -> None:
    f = pd.read_parquet(pool_dir / "fleet.parquet").set_index("name")
    assert sorted(f.index) == ["day00-log", "day10-log", "day20-log", "half", "named",
                               "wall-log"]
    # the mapping: hb-02's folder, everything else hb-01; names from the vehicle files
    assert f.loc["wall-log", "vehicle"] == "hb-02"
    assert set(f.drop(index="wall-log")["vehicle"]) == {"hb-01"}
    # start times are the logs' own first stamps (set when the logs were written; the IMU
    # starts at the first tick)
    for day in KT:
        assert f.loc[f"{day}-log", "start_ns"] == START_NS + int(day[3:]) * DAY_NS
        assert f.loc[f"{day}-log", "start_time"] == pd.Timestamp(
            START_NS + int(day[3:]) * DAY_NS, unit="ns", tz="UTC")
        assert f.loc[f"{day}-log", "duration_s"] == pytest.approx(HOVER_S, abs=2e-3)
    weight = fleet.mass * GRAVITY
    base_bias = float(f.loc["day00-log", "bias_fz"])
    for day, factor in KT.items():
        r = f.loc[f"{day}-log"]
        # the thrust coefficient from hover: the simulated IMU has a z bias of 0.03 m/s²
        # (0.3 % of g) and the fit is otherwise unbiased: within 0.6 %
        assert r["kt_ratio"] == pytest.approx(factor, rel=6e-3)
        assert r["kt_hover"] == pytest.approx(factor * 5.3e-6, rel=6e-3)
        assert r["kt_s"] > 4.0
        # with the nominal k_T the estimator attributes the missing thrust to an external
        # force: f̂_e,z = T (k_nominal / k_true - 1) with T = m g (FRD: + is down); the log
        # of day 0 gives the bias the sensors add; within 5 % and 0.01 N
        expected = weight * (1.0 / factor - 1.0)
        assert r["bias_fz"] - base_bias == pytest.approx(expected, rel=0.05, abs=0.01)
        assert r["collisions"] == 0 and r["contacts"] == 0
    # the wall: the bounces of one impact (the simulator counts contact episodes 50 ms apart)
    # make at least one and at most that many collision events, the first within 50 ms of the
    # first true contact, each located on the hull
    w = f.loc["wall-log"]
    assert 1 <= w["collisions"] <= fleet.wall_episodes
    events = pd.read_csv(pool_dir / "wall-log" / "events.csv")
    first = events[events["kind"] == "collision"]["t_start"].min()
    assert first == pytest.approx(fleet.wall_first_contact_s, abs=0.05)
    assert w["located"] == w["collisions"] + w["contacts"]
    assert w["peak_force_n"] == pytest.approx(
        events[events["kind"].isin(["collision", "contact"])]["peak_force"].max(), rel=1e-12)
    # content wins over the suffix: the MCAP named .bag is the day-0 flight
    assert f.loc["named", "format"] == "mcap"
    assert f.loc["named", "kt_ratio"] == pytest.approx(f.loc["day00-log", "kt_ratio"], rel=1e-12)
    # the MCAP cut in half is read up to the cut, with a warning
    assert 1.0 < f.loc["half", "duration_s"] < 0.75 * HOVER_S
    assert f.loc["half", "warnings"] > f.loc["day00-log", "warnings"]
    # sha256 and size of what was read
    assert f.loc["named", "sha256"] == f.loc["day00-log", "sha256"]
    assert f.loc["named", "size_bytes"] == (fleet.logs / "bad" / "named.bag").stat().st_size


def test_failures_are_recorded_and_leave_nothing_behind(fleet: Fleet, pool_dir: Path) -> None:
    with (pool_dir / "failures.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["log", "name", "vehicle_file", "error", "message"]
    by = {r["name"]: r for r in rows}
    assert sorted(by) == ["cut", "empty", "notes"]
    bad = fleet.logs / "bad"
    assert by["empty"]["error"] == "LogError"
    assert by["empty"]["message"] == f"{bad / 'empty.mcap'}: the file is empty"
    assert by["notes"]["message"].startswith(f"{bad / 'notes.mcap'}: the suffix says MCAP")
    assert by["cut"]["log"] == str(bad / "cut.mcap") and by["cut"]["error"] == "LogError"
    assert all(r["vehicle_file"].endswith("hb-01.yaml") for r in rows)
    for name in by:
        assert not (pool_dir / name).exists()
    for name in ("day00-log", "wall-log", "half"):
        assert sorted(p.name for p in (pool_dir / name).iterdir()) == [
            "estimate.parquet", "events.csv", "run.json"]
    assert not list(pool_dir.glob(".*tmp*"))


def test_rerun_skips_unchanged_and_replays_what_changed(fleet: Fleet, tmp_path: Path) -> None:
    logs = tmp_path / "logs"
    shutil.copytree(fleet.logs, logs)
    shutil.copytree(fleet.root / "vehicles", tmp_path / "vehicles")
    mapping = tmp_path / "fleet.yaml"
    shutil.copy(fleet.mapping, mapping)
    out = tmp_path / "batch"
    first = run_batch([logs], mapping, out, jobs=2)
    assert len(first.replayed) == 9 and not first.skipped
    fleet_bytes = (out / "fleet.parquet").read_bytes()
    stamp = (out / "wall-log" / "estimate.parquet").stat().st_mtime_ns

    again = run_batch([logs], mapping, out, jobs=2)
    assert again.replayed == () and len(again.skipped) == 9  # failed inputs too
    assert (out / "fleet.parquet").read_bytes() == fleet_bytes
    assert (out / "wall-log" / "estimate.parquet").stat().st_mtime_ns == stamp

    # touched but not changed: the signature differs, the SHA-256 does not
    (logs / "hb-02" / "wall" / "log.mcap").touch()
    assert run_batch([logs], mapping, out).replayed == ()

    # a changed file: only that log
    shutil.copy(logs / "hb-01" / "day10" / "log.mcap", logs / "bad" / "named.bag")
    changed = run_batch([logs], mapping, out, jobs=2)
    assert [o.name for o in changed.replayed] == ["named"]
    f = pd.read_parquet(out / "fleet.parquet").set_index("name")
    assert f.loc["named", "kt_ratio"] == pytest.approx(f.loc["day10-log", "kt_ratio"], rel=1e-12)

    # a fixed file that failed before: replayed, and it leaves failures.csv
    shutil.copy(logs / "hb-01" / "day00" / "log.mcap", logs / "bad" / "empty.mcap")
    fixed = run_batch([logs], mapping, out, jobs=2)
    assert [(o.name, o.ok) for o in fixed.replayed] == [("empty", True)]
    assert "empty" not in pd.read_csv(out / "failures.csv")["name"].tolist()

    # the vehicle file of one airframe changes: its logs only
    (tmp_path / "vehicles" / "hb-02.yaml").write_text(
        (tmp_path / "vehicles" / "hb-02.yaml").read_text().replace("mass: 0.55", "mass: 0.56"))
    veh = run_batch([logs], mapping, out, jobs=2)
    assert [o.name for o in veh.replayed] == ["wall-log"]

    # a different option: everything
    opts = ReplayOptions(gains=EstimatorGains(40.0, 30.0))
    every = run_batch([logs], mapping, out, opts, jobs=2)
    assert len(every.replayed) == 9
    run = (out / "wall-log" / "run.json").read_text()
    assert '"k_force": [\n' in run or "40.0" in run

    # --force replays everything again although nothing changed
    assert len(run_batch([logs], mapping, out, opts, jobs=2, force=True).replayed) == 9


def test_renamed_outputs_move_instead_of_replaying(fleet: Fleet, tmp_path: Path) -> None:
    logs = tmp_path / "logs"
    for day in ("day00", "day10"):
        shutil.copytree(fleet.logs / "hb-01" / day, logs / "hb-01" / day)
    vehicle = fleet.root / "vehicles" / "hb-01.yaml"
    out = tmp_path / "batch"
    run_batch([logs / "hb-01" / "day00"], vehicle, out, jobs=1)
    assert (out / "log" / "run.json").is_file()
    # with a second log of the same stem, the first one's folder becomes day00-log
    res = run_batch([logs / "hb-01" / "day00", logs / "hb-01" / "day10"], vehicle, out,
                    jobs=1)
    assert [o.name for o in res.replayed] == ["day10-log"]
    assert len(res.skipped) == 1
    assert (out / "day00-log" / "run.json").is_file() and not (out / "log").exists()
    f = pd.read_parquet(out / "fleet.parquet")
    assert sorted(f["name"]) == ["day00-log", "day10-log"]
    # a batch of a subset keeps the other log's record: the full batch again replays nothing
    sub = run_batch([logs / "hb-01" / "day10"], vehicle, out, jobs=1)
    assert sub.replayed == () and (out / "log" / "run.json").is_file()
    assert any("not in this batch" in w for w in sub.warnings)
    full = run_batch([logs / "hb-01"], vehicle, out, jobs=1)
    assert full.replayed == () and len(full.skipped) == 2
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "batch.json", "day00-log", "day10-log", "failures.csv", "fleet.parquet"]


def test_a_dying_worker_fails_only_its_log(hummingbird_path: Path, tmp_path: Path) -> None:
    from crashy import crash_or_succeed

    v = load_vehicle(hummingbird_path)
    names = ["a", "b", "crash", "c", "d", "e"]
    tasks = [LogTask(str(tmp_path / f"{n}.mcap"), n, str(tmp_path), v, "v.yaml",
                     ReplayOptions(), running_dir=str(tmp_path / ".running")) for n in names]
    outcomes = []
    run_tasks(tasks, outcomes.append, jobs=2, function=crash_or_succeed)
    by = {o.name: o for o in outcomes}
    assert sorted(by) == sorted(names)
    assert not by["crash"].ok and by["crash"].error == "WorkerCrash" and by["crash"].retry
    assert all(by[n].ok for n in names if n != "crash")


def test_command_line(fleet: Fleet, pool_run: CommandRun, tmp_path: Path,
                      capsys: pytest.CaptureFixture[str]) -> None:
    assert pool_run.code == 0
    out, err = pool_run.stdout, pool_run.stderr
    assert "9 (9 replayed: 6 ok, 3 failed; 0 skipped as unchanged)" in out
    assert "process pool, 2 workers" in out
    lines = {ln.split()[0]: ln.split() for ln in out.splitlines() if ln.startswith("  hb-")}
    assert lines["hb-01"][1] == "5" and lines["hb-02"][1] == "1"
    # hb-01's thrust falls by 0.5 % a day: reported as a trend
    trend = [ln for ln in out.splitlines() if ln.startswith("trend:") and "k_T" in ln]
    assert trend and "hb-01" in trend[0]
    slope = float(trend[0].split("k_T ratio ")[1].split("/day")[0])
    assert slope == pytest.approx(-0.005, rel=0.05)
    assert err.count("wrenchid: warning:") == 3 and "empty: LogError:" in err

    assert main(["batch", str(fleet.logs / "missing"), "--vehicle", str(fleet.mapping),
                 "-o", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.strip() == f"wrenchid: error: {fleet.logs / 'missing'}: no such file or directory"
    assert not (tmp_path / "x").exists()
    assert main(["batch", str(fleet.logs), "--vehicle", str(fleet.mapping), "-o",
                 str(tmp_path / "y"), "--jobs", "0"]) == 2
    assert "--jobs: expected a positive number" in capsys.readouterr().err


def test_missing_dask_names_the_extra(fleet: Fleet, tmp_path: Path,
                                      monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(ConfigError, match=r'pip install "wrenchid\[dask\]"'):
        run_batch([fleet.logs / "hb-02"], fleet.mapping, tmp_path / "d",
                  scheduler="tcp://127.0.0.1:8786")


def test_report_shows_the_fleet(pool_dir: Path) -> None:
    import re

    from wrenchid.report import build_report

    page = build_report([pool_dir])
    assert "Fleet: trends, collision rates and outliers" in page
    start = page.index('<section class="top" id="fleet">')
    end = page.find('<section class="top"', start + 1)
    sec = page[start:end if end > 0 else len(page)]

    def table_rows(table_id: str) -> list[list[str]]:
        """Each body row's cells: the exact data-value of a number, else the text."""
        m = re.search(f'<table id="{table_id}"[^>]*>(.*?)</table>', sec, re.S)
        assert m is not None, table_id
        body = m.group(1).split("<tbody>")[1]
        rows = []
        for tr in body.split("<tr>")[1:]:
            cells = re.findall(r"<t[hd]([^>]*)>(.*?)</t[hd]>", tr)
            rows.append([(re.search(r'data-value="([^"]+)"', a) or re.search("(.*)", t, re.S))
                         .group(1) for a, t in cells])  # type: ignore[union-attr]
        return rows

    fleet = pd.read_parquet(pool_dir / "fleet.parquet")
    vehicles = {r[0]: r for r in table_rows("fleet-vehicles-batch")}
    assert sorted(vehicles) == ["hb-01", "hb-02"]
    hb2 = fleet[fleet["vehicle"] == "hb-02"]
    assert int(vehicles["hb-02"][3]) == int(hb2["collisions"].sum())
    assert float(vehicles["hb-02"][6]) == float(hb2["peak_force_n"].max())
    trends = table_rows("fleet-trends-batch")
    kt = [r for r in trends if r[0] == "hb-01" and r[1] == "k_T ratio"]
    assert float(kt[0][4]) == pytest.approx(-0.005, rel=0.05)  # (0.90 - 1.00) / 20 days
    assert float(kt[0][2]) == 5  # three days, the copy named .bag and the half log
    fails = table_rows("fleet-failures-batch")
    assert sorted(r[0] for r in fails) == ["cut", "empty", "notes"]
    assert sec.count("<figure") == 2


def test_a_log_without_a_vehicle_is_a_failure(fleet: Fleet, tmp_path: Path) -> None:
    mapping = tmp_path / "map.yaml"
    mapping.write_text(f'"hb-02": {fleet.root / "vehicles" / "hb-02.yaml"}\n')
    res = run_batch([fleet.logs / "bad" / "empty.mcap"], mapping, tmp_path / "out")
    assert res.n_ok == 0 and res.replayed == ()
    row = res.failures.iloc[0]
    assert row["error"] == "ConfigError" and row["vehicle_file"] == ""
    assert row["message"].startswith(f"{mapping} (1 entry): no entry matches this log")
    # retried on the next run: the mapping may have been completed
    mapping.write_text(f'"**": {fleet.root / "vehicles" / "hb-01.yaml"}\n')
    again = run_batch([fleet.logs / "bad" / "empty.mcap"], mapping, tmp_path / "out")
    assert [(o.name, o.error) for o in again.replayed] == [("empty", "LogError")]


@pytest.mark.parametrize(("address", "needle"), [
    ("foo", "expected a scheduler address tcp://HOST:PORT"),
    ("tcp://127.0.0.1:1", "cannot connect to the Dask scheduler"),  # nothing listens on port 1
])
def test_a_bad_scheduler_address_fails_fast(fleet: Fleet, tmp_path: Path, address: str,
                                            needle: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(needle)):
        run_batch([fleet.logs / "hb-02"], fleet.mapping, tmp_path / "d", scheduler=address)
    assert not (tmp_path / "d").exists()


def test_logs_no_mapping_entry_matches_are_said(fleet: Fleet, tmp_path: Path) -> None:
    mapping = fleet.root / "only-hb-02.yaml"
    mapping.write_text('"logs/hb-02": vehicles/hb-02.yaml\n')
    res = run_batch([fleet.logs], mapping, tmp_path / "b", jobs=1)
    failures = pd.read_csv(tmp_path / "b" / "failures.csv")
    n = int(failures["message"].str.contains("no entry matches this log").sum())
    msg = [w for w in res.warnings if "match no entry of the vehicle mapping" in w]
    assert len(msg) == 1 and n > 0 and msg[0].startswith(f"{n} log(s)")
