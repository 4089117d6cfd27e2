"""``wrenchid batch`` on the local pool against hostile and broken fleets: the command killed
(SIGTERM, SIGKILL) must take its workers with it, Ctrl-C must leave no temporary file, a FIFO
named .mcap must not hang the batch, a file name that is not UTF-8 must not break every run, and
a ``wrenchid/`` folder in the working directory must not be what the workers import.

The kills and Ctrl-C need a separate process (that is the point); the rest runs in-process."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
from batchutil import (
    Fleet,
    alive,
    bounded,
    child_env,
    copies,
    descendants,
    start,
    stop,
    venv_script,
    wait_for,
)

from wrenchid.batch.journal import JOURNAL
from wrenchid.outputs import BatchManifest
from wrenchid.outputs.replay import REPLAY_FILES

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="POSIX signals, /proc and FIFOs")

N_LOGS = 6


def _finished(out: Path) -> int:
    try:
        return sum(1 for p in (out / JOURNAL).iterdir() if not p.name.startswith("."))
    except OSError:
        return 0


def _temp_files(out: Path) -> list[Path]:
    return [p for p in out.rglob("*") if p.name.startswith(".wrenchid-tmp-")]


def _batch(logs: Path, vehicle: Path, out: Path, log: Path) -> subprocess.Popen[bytes]:
    return start([sys.executable, "-m", "wrenchid", "batch", str(logs), "--vehicle",
                  str(vehicle), "-o", str(out), "--jobs", "2"], log, env=child_env())


def _workers_busy(proc: subprocess.Popen[bytes], out: Path) -> set[int]:
    """The command's descendants (forkserver and workers) once a log is done and two more
    are running."""
    def ready() -> set[int] | None:
        if proc.poll() is not None:
            raise AssertionError(f"the batch ended early ({proc.returncode})")
        procs = descendants(proc.pid)
        running = out / ".batch-running"
        n_running = len(list(running.iterdir())) if running.is_dir() else 0
        return procs if _finished(out) >= 1 and n_running >= 1 and len(procs) >= 3 else None

    return wait_for("workers busy mid-batch", ready, timeout=120)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_a_killed_command_takes_its_workers_along(fleet: Fleet, tmp_path: Path, cli: Any,
                                                  sig: signal.Signals) -> None:
    logs = copies(fleet.logs / "hb-01" / "day00" / "log.mcap", tmp_path / "logs", N_LOGS)
    vehicle = fleet.root / "vehicles" / "hb-01.yaml"
    out = tmp_path / "out"
    proc = _batch(logs, vehicle, out, tmp_path / "batch.log")
    try:
        procs = _workers_busy(proc, out)
        os.kill(proc.pid, sig)
        code = proc.wait(60)
        wait_for("the workers to end", lambda: not any(alive(p) for p in procs), timeout=20)
    finally:
        stop(proc)
    if sig == signal.SIGTERM:  # stopped in order: workers killed, their temporary files gone
        assert code == 128 + sig, (tmp_path / "batch.log").read_text()
        assert not _temp_files(out)
        assert BatchManifest.read(out / "batch.json").logs
    # the next run finishes the batch and leaves nothing behind
    res = bounded(lambda: cli("batch", logs, "--vehicle", vehicle, "-o", out, "--jobs", "2"))
    assert res.returncode == 0, res.stderr
    assert len(pd.read_parquet(out / "fleet.parquet")) == N_LOGS
    assert not _temp_files(out) and not (out / JOURNAL).exists()


def test_ctrl_c_leaves_no_temporary_file(fleet: Fleet, tmp_path: Path) -> None:
    logs = copies(fleet.logs / "hb-01" / "day10" / "log.mcap", tmp_path / "logs", N_LOGS)
    vehicle = fleet.root / "vehicles" / "hb-01.yaml"
    out = tmp_path / "out"
    proc = _batch(logs, vehicle, out, tmp_path / "batch.log")
    try:
        procs = _workers_busy(proc, out)
        os.killpg(proc.pid, signal.SIGINT)  # what the terminal sends: to the whole group
        code = proc.wait(60)
        wait_for("the workers to end", lambda: not any(alive(p) for p in procs), timeout=20)
    finally:
        stop(proc)
    text = (tmp_path / "batch.log").read_text()
    assert code == 130 and "interrupted" in text and "Traceback" not in text, text
    assert not _temp_files(out)
    assert not (out / ".batch-running").exists() and not (out / JOURNAL).exists()
    manifest = BatchManifest.read(out / "batch.json")
    done = [e.name for e in manifest.logs.values() if e.ok]
    assert 1 <= len(done) < N_LOGS
    for name in done:
        assert sorted(p.name for p in (out / name).iterdir()) == sorted(REPLAY_FILES)


def test_a_fifo_is_refused_not_waited_for(fleet: Fleet, tmp_path: Path, cli: Any) -> None:
    logs = copies(fleet.logs / "hb-01" / "day20" / "log.mcap", tmp_path / "logs", 1)
    fifo = logs / "stream.mcap"
    os.mkfifo(fifo)
    out = tmp_path / "out"
    res = bounded(lambda: cli("batch", logs, "--vehicle", fleet.root / "vehicles" / "hb-01.yaml",
                              "-o", out), timeout=120)
    assert res.returncode == 0, res.stderr
    failures = pd.read_csv(out / "failures.csv")
    assert failures[["name", "error"]].values.tolist() == [["stream", "LogError"]]
    assert failures["message"][0] == (f"{fifo}: not a regular file (a FIFO); only regular "
                                      "files and log folders are read")
    assert len(pd.read_parquet(out / "fleet.parquet")) == 1
    again = bounded(lambda: cli("batch", logs, "--vehicle",
                                fleet.root / "vehicles" / "hb-01.yaml", "-o", out), timeout=60)
    assert "1 failed" in again.stdout or "failed: 1" in again.stdout


def test_a_file_name_that_is_not_utf8(fleet: Fleet, tmp_path: Path, cli: Any) -> None:
    logs = tmp_path / "logs"
    logs.mkdir()
    raw = os.fsencode(logs) + b"/x\xff.mcap"
    shutil.copy(fleet.logs / "hb-01" / "day00" / "log.mcap", raw)
    bad = os.fsencode(logs) + b"/notes\xfe.mcap"
    with open(bad, "wb") as fh:
        fh.write(b"not a log\n")
    out = tmp_path / "out"
    vehicle = fleet.root / "vehicles" / "hb-01.yaml"
    for attempt in range(2):
        res = bounded(lambda: cli("batch", logs, "--vehicle", vehicle, "-o", out))
        assert res.returncode == 0, res.stderr
        assert not _temp_files(out) and not (out / JOURNAL).exists()
        fleet_table = pd.read_parquet(out / "fleet.parquet")
        assert fleet_table["name"].tolist() == ["x%ff"]
        assert fleet_table["log"].tolist() == [f"{logs}/x\\xff.mcap"]
        failures = pd.read_csv(out / "failures.csv")
        assert failures["log"].tolist() == [f"{logs}/notes\\xfe.mcap"]
        assert failures["message"][0].startswith(f"{logs}/notes\\xfe.mcap: ")
        assert sorted(p.name for p in (out / "x%ff").iterdir()) == sorted(REPLAY_FILES)
        if attempt:
            assert "2 skipped as unchanged" in res.stdout


def test_a_wrenchid_folder_in_the_working_directory(fleet: Fleet, tmp_path: Path) -> None:
    """The command (the console script, as users run it) started where a folder named
    wrenchid lies (another project's package, an old checkout): the workers import the
    command's package, not that folder (Python 3.11's forkserver imports its preload modules
    with the working directory first on the path, and every worker inherits them)."""
    cwd = tmp_path / "project"
    (cwd / "wrenchid").mkdir(parents=True)
    (cwd / "wrenchid" / "__init__.py").write_text("")  # a package, but not this one
    logs = copies(fleet.logs / "hb-01" / "day00" / "log.mcap", tmp_path / "logs", 2)
    out = tmp_path / "out"
    cmd = [venv_script("wrenchid"), "batch", str(logs), "--vehicle",
           str(fleet.root / "vehicles" / "hb-01.yaml"), "-o", str(out), "--jobs", "2"]
    done = bounded(lambda: subprocess.run(cmd, cwd=cwd, env=child_env(), capture_output=True,
                                          text=True, check=False), timeout=180)
    assert done.returncode == 0, done.stderr
    assert "2 replayed: 2 ok, 0 failed" in done.stdout, done.stdout + done.stderr
    assert pd.read_csv(out / "failures.csv").empty
