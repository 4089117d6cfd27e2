"""``wrenchid batch --scheduler`` on a Dask cluster of separate processes on loopback (a
``dask scheduler`` and two ``dask worker`` processes, as users run them; see batchutil): the same
fleet table as the local pool, a worker killed mid-batch, the batch itself killed mid-batch and
resumed, and logs that only the command can see.

Every process is stopped by the fixture whatever happens, and dies with the test process."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
from batchutil import Cluster, Fleet, bounded, child_env, copies, fleet_args, start, stop, wait_for

from wrenchid.batch.journal import JOURNAL
from wrenchid.outputs import BatchManifest
from wrenchid.outputs.replay import REPLAY_FILES

N_LOGS = 8


def _journal(out: Path) -> set[str]:
    try:
        return {p.name for p in (out / JOURNAL).iterdir() if not p.name.startswith(".")}
    except OSError:
        return set()


def _assert_complete(out: Path, n: int) -> pd.DataFrame:
    """Every log exactly once in the fleet table, every folder complete, nothing left over."""
    fleet = pd.read_parquet(out / "fleet.parquet")
    assert len(fleet) == n and fleet["name"].is_unique
    assert pd.read_csv(out / "failures.csv").empty
    for name in fleet["name"]:
        assert sorted(p.name for p in (out / name).iterdir()) == sorted(REPLAY_FILES), name
    assert not [p for p in out.rglob("*") if p.name.startswith(".wrenchid-tmp-")]
    assert not (out / JOURNAL).exists() and not (out / ".batch-running").exists()
    manifest = BatchManifest.read(out / "batch.json")
    assert len(manifest.logs) == n and all(e.ok for e in manifest.logs.values())
    return fleet


def test_cluster_and_pool_write_the_same_fleet_table(dask_cluster: Cluster, fleet: Fleet,
                                                     pool_dir: Path, tmp_path: Path,
                                                     cli: Any) -> None:
    out = tmp_path / "dask"
    res = bounded(lambda: cli("batch", *fleet_args(fleet), "--vehicle", fleet.mapping, "-o",
                              out, "--scheduler", dask_cluster.address))
    assert res.returncode == 0, res.stderr
    assert f"Dask scheduler {dask_cluster.address}, 2 workers" in res.stdout
    # fleet.parquet has no run-time column (the seconds each log took are in batch.json
    # only): the frames are equal exactly, and so are the files
    a = pd.read_parquet(out / "fleet.parquet")
    b = pd.read_parquet(pool_dir / "fleet.parquet")
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    assert (out / "fleet.parquet").read_bytes() == (pool_dir / "fleet.parquet").read_bytes()
    assert (out / "failures.csv").read_text() == (pool_dir / "failures.csv").read_text()
    for name in ("day00-log", "wall-log"):
        pd.testing.assert_frame_equal(pd.read_parquet(out / name / "estimate.parquet"),
                                      pd.read_parquet(pool_dir / name / "estimate.parquet"),
                                      check_exact=True)


def test_a_worker_killed_mid_batch_loses_nothing(dask_cluster: Cluster, fleet: Fleet,
                                                 tmp_path: Path, cli: Any) -> None:
    logs = copies(fleet.logs / "hb-01" / "day00" / "log.mcap", tmp_path / "logs", N_LOGS)
    out = tmp_path / "out"
    vehicle = fleet.root / "vehicles" / "hb-01.yaml"
    killed: dict[str, Any] = {}

    def kill_when_busy() -> None:
        """SIGKILL worker w1's process once some logs are done and it is running one."""
        with dask_cluster.client() as client:
            pids = dask_cluster.worker_pids(client)
            victim = next(a for a, info in client.scheduler_info()["workers"].items()
                          if info.get("name") == "w1")

            def busy() -> bool:
                done = len(_journal(out))
                return 0 < done < N_LOGS - 1 and bool(client.processing().get(victim))

            wait_for("a busy worker mid-batch", busy, timeout=90)
            killed["done_before"] = len(_journal(out))
            os.kill(pids[victim], signal.SIGKILL)
            killed["pid"] = pids[victim]

    watcher = threading.Thread(target=kill_when_busy, daemon=True)
    watcher.start()
    res = bounded(lambda: cli("batch", logs, "--vehicle", vehicle, "-o", out, "--scheduler",
                              dask_cluster.address), timeout=180)
    watcher.join(30)
    assert "pid" in killed, "the worker was never seen busy mid-batch"
    assert res.returncode == 0, res.stderr
    assert f"{N_LOGS} ({N_LOGS} replayed: {N_LOGS} ok, 0 failed" in res.stdout
    _assert_complete(out, N_LOGS)
    # the cluster is whole again for the next tests (the nanny restarts the worker)
    with dask_cluster.client() as client:
        client.wait_for_workers(2, timeout=90)


def _batch_process(logs: Path, vehicle: Path, out: Path, address: str,
                   log: Path) -> subprocess.Popen[bytes]:
    return start([sys.executable, "-m", "wrenchid", "batch", str(logs), "--vehicle",
                  str(vehicle), "-o", str(out), "--scheduler", address], log, env=child_env())


def _stamps(out: Path, names: set[str]) -> dict[str, tuple[int, int]]:
    return {f"{n}/{f}": ((out / n / f).stat().st_ino, (out / n / f).stat().st_mtime_ns)
            for n in names for f in REPLAY_FILES}


def test_a_killed_batch_resumes(dask_cluster: Cluster, fleet: Fleet, tmp_path: Path,
                                cli: Any) -> None:
    logs = copies(fleet.logs / "hb-01" / "day10" / "log.mcap", tmp_path / "logs", N_LOGS)
    out = tmp_path / "out"
    vehicle = fleet.root / "vehicles" / "hb-01.yaml"
    proc = _batch_process(logs, vehicle, out, dask_cluster.address, tmp_path / "batch.log")
    try:
        wait_for("two finished logs", lambda: len(_journal(out)) >= 2 or proc.poll() is not None,
                 timeout=120)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(30)
    finally:
        stop(proc)
    finished = {n.removesuffix(".json") for n in _journal(out)}
    assert 2 <= len(finished) < N_LOGS, (finished, (tmp_path / "batch.log").read_text())
    before = _stamps(out, finished)
    # the tasks the killed command left on the cluster finish (or were dropped) first
    with dask_cluster.client() as client:
        wait_for("an idle cluster", lambda: not any(client.run(
            lambda dask_worker: len(dask_worker.state.executing)).values()), timeout=60)
    res = bounded(lambda: cli("batch", logs, "--vehicle", vehicle, "-o", out, "--scheduler",
                              dask_cluster.address), timeout=180)
    assert res.returncode == 0, res.stderr
    fleet_table = _assert_complete(out, N_LOGS)
    # the logs finished before the kill are skipped, their outputs untouched; the rest redone
    assert _stamps(out, finished) == before
    manifest = json.loads((out / "batch.json").read_text())["logs"]
    assert {e["name"] for e in manifest.values()} == set(fleet_table["name"])
    skipped = int(res.stdout.split(" skipped as unchanged")[0].rsplit("; ", 1)[1])
    replayed = int(res.stdout.split(" replayed:")[0].rsplit("(", 1)[1])
    assert skipped >= len(finished) and skipped + replayed == N_LOGS


def test_logs_only_the_command_sees_fail_one_line_each(dask_cluster: Cluster, fleet: Fleet,
                                                       tmp_path: Path, cli: Any) -> None:
    if dask_cluster.hidden is None:
        pytest.skip("no mount namespaces here (unshare -m): every path the command sees, "
                    "the workers see")
    logs = copies(fleet.logs / "hb-01" / "day20" / "log.mcap",
                  dask_cluster.hidden / tmp_path.name, 2)
    out = tmp_path / "out"
    res = bounded(lambda: cli("batch", logs, "--vehicle", fleet.root / "vehicles" / "hb-01.yaml",
                              "-o", out, "--scheduler", dask_cluster.address), timeout=120)
    assert res.returncode == 0, res.stderr
    failures = pd.read_csv(out / "failures.csv")
    assert len(failures) == 2 and set(failures["error"]) == {"NotOnWorker"}
    for _, row in failures.iterrows():
        assert row["message"].startswith(f"{row['log']}: not found on the worker (")
        assert "shared storage" in row["message"] and "\n" not in row["message"]
    assert pd.read_parquet(out / "fleet.parquet").empty
    assert not [p for p in out.iterdir() if p.is_dir() and not p.name.startswith(".")]
    assert res.stderr.count("NotOnWorker") == 2
    # tried again by the next run (the storage may be shared by then)
    assert all(e.retry for e in BatchManifest.read(out / "batch.json").logs.values())
    # a batch directory only the command sees: each log says so, and the workers write nothing
    hidden_out = dask_cluster.hidden / f"{tmp_path.name}-out"
    visible = copies(fleet.logs / "hb-01" / "day20" / "log.mcap", tmp_path / "visible", 2)
    res = bounded(lambda: cli("batch", visible, "--vehicle",
                              fleet.root / "vehicles" / "hb-01.yaml", "-o", hidden_out,
                              "--scheduler", dask_cluster.address), timeout=120)
    assert res.returncode == 0, res.stderr
    failures = pd.read_csv(hidden_out / "failures.csv")
    assert len(failures) == 2 and set(failures["error"]) == {"NotOnWorker"}
    assert all(m.startswith(f"{hidden_out}: the batch directory is not there on the worker (")
               for m in failures["message"])
