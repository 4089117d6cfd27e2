"""Interrupted and starved writes: every command's outputs appear together or not at all.

A full disk is a file-size limit (``resource.RLIMIT_FSIZE``) on a bounded worker process: a
write past 4 kB fails as on a full disk. Ctrl-C is a KeyboardInterrupt raised in the middle of
each output of a replay, or a real SIGINT during the renames of its commit (held back until
the renames are done). Each time: one line on stderr, no temporary file, the inputs unchanged.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from harness import ROOT, Worker, check_run, snapshot

from wrenchid import fileio

DS = ROOT / "datasets"
FLIGHT = DS / "takeoff_landing"
REPLAY_OUTPUTS = ["estimate.parquet", "events.csv", "results.mcap", "run.json"]


@pytest.fixture(scope="module")
def full_disk() -> Iterator[Worker]:
    """A worker whose writes fail past 4 kB (a full disk)."""
    w = Worker(fsize=4096)
    yield w
    w.close()


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A replay's output folder and an identified vehicle file, written normally."""
    from wrenchid.cli import main

    d = tmp_path_factory.mktemp("results")
    assert main(["replay", str(FLIGHT / "log.mcap"), "--vehicle", str(FLIGHT / "vehicle.yaml"),
                 "-o", str(d / "replay")]) == 0
    assert main(["identify", str(DS / "stand" / "log.mcap"), "--vehicle",
                 str(DS / "stand" / "vehicle.yaml"), "-o", str(d / "params.yaml")]) == 0
    return {"replay": d / "replay", "params": d / "params.yaml"}


COMMANDS: dict[str, Callable[[Path, dict[str, Path]], list[str]]] = {
    "identify": lambda o, r: ["identify", str(DS / "stand" / "log.mcap"), "--vehicle",
                              str(DS / "stand" / "vehicle.yaml"), "-o", str(o / "params.yaml")],
    "replay": lambda o, r: ["replay", str(FLIGHT / "log.mcap"), "--vehicle",
                            str(FLIGHT / "vehicle.yaml"), "-o", str(o / "out")],
    "iss": lambda o, r: ["iss", str(DS / "gains" / "hummingbird_impedance.yaml"), "-o",
                         str(o / "out"), "--no-sweeps"],
    "report": lambda o, r: ["report", str(r["replay"]), "-o", str(o / "report.html")],
    "export": lambda o, r: ["export", str(r["params"]), "--to", "px4", "--allow-prior", "-o",
                            str(o / "v.params")],
    "simulate": lambda o, r: ["simulate", "hover", "--duration", "0.5", "-o", str(o / "sim")],
}


@pytest.mark.parametrize("command", list(COMMANDS))
def test_a_full_disk_names_the_file_and_leaves_nothing(command: str, full_disk: Worker,
                                                      results: dict[str, Path],
                                                      tmp_path: Path) -> None:
    argv = COMMANDS[command](tmp_path, results)
    inputs = {k: snapshot(p) if p.is_dir() else p.read_bytes() for k, p in results.items()}
    run = full_disk.run(*argv)
    check_run(run, tmp_path, {}, outputs=tmp_path)
    assert run.rc == 2, run.describe()
    assert str(tmp_path) in run.stderr and "cannot write" in run.stderr, run.describe()
    assert list(tmp_path.iterdir()) == [], run.describe()  # nothing half-written
    assert inputs == {k: snapshot(p) if p.is_dir() else p.read_bytes()
                      for k, p in results.items()}


def _replay_argv(out: Path) -> list[str]:
    return ["replay", str(FLIGHT / "log.mcap"), "--vehicle", str(FLIGHT / "vehicle.yaml"),
            "-o", str(out)]


@pytest.mark.parametrize("at", [1, 4])  # while the first output and the last are written
def test_ctrl_c_while_replay_writes_leaves_no_temporary_file(
        at: int, cli: Any, monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    reserve = fileio.Transaction._reserve
    calls = []

    def interrupted(self: fileio.Transaction, t: Path) -> Path:
        tmp = reserve(self, t)
        calls.append(t)
        if len(calls) == at:  # the output is half-written when Ctrl-C comes
            tmp.write_bytes(b"half")
            raise KeyboardInterrupt
        return tmp

    monkeypatch.setattr(fileio.Transaction, "_reserve", interrupted)
    out = tmp_path / "out"
    r = cli(*_replay_argv(out))
    assert r.returncode == 130 and r.stderr == "wrenchid: interrupted\n", r.stderr
    assert len(calls) == at
    assert not out.exists()  # the folder made for the outputs is gone too


def test_ctrl_c_during_the_renames_waits_for_the_last(cli: Any,
                                                      monkeypatch: pytest.MonkeyPatch,
                                                      tmp_path: Path) -> None:
    replace = os.replace
    sent = []

    def rename(src: Any, dst: Any) -> None:
        if not sent:
            sent.append(dst)
            os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C between the first and second rename
        replace(src, dst)

    monkeypatch.setattr(fileio.os, "replace", rename)
    out = tmp_path / "out"
    r = cli(*_replay_argv(out))
    assert sent and r.returncode == 130 and r.stderr == "wrenchid: interrupted\n", r.stderr
    assert sorted(p.name for p in out.iterdir()) == REPLAY_OUTPUTS  # all four, no temporary


def test_sigterm_while_writing_leaves_no_temporary_file(cli: Any,
                                                        monkeypatch: pytest.MonkeyPatch,
                                                        tmp_path: Path) -> None:
    reserve = fileio.Transaction._reserve

    def terminated(self: fileio.Transaction, t: Path) -> Path:
        tmp = reserve(self, t)
        tmp.write_bytes(b"half")
        os.kill(os.getpid(), signal.SIGTERM)
        return tmp

    monkeypatch.setattr(fileio.Transaction, "_reserve", terminated)
    out = tmp_path / "out"
    r = cli(*_replay_argv(out))
    assert r.returncode == 143 and r.stderr == "wrenchid: terminated\n", r.stderr
    assert not out.exists()


@pytest.mark.slow
def test_a_real_ctrl_c_at_the_moment_of_writing(tmp_path: Path) -> None:
    """SIGINT to a real process as soon as its first temporary file appears."""
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "wrenchid", *_replay_argv(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    seen = False
    deadline = time.monotonic() + 120
    while proc.poll() is None and time.monotonic() < deadline:
        if out.is_dir() and any(p.name.startswith(".wrenchid-tmp-") for p in out.iterdir()):
            proc.send_signal(signal.SIGINT)
            seen = True
            break
        time.sleep(0.0005)
    _, err = proc.communicate(timeout=120)
    left = [p.name for p in out.iterdir()] if out.exists() else []
    assert not [n for n in left if n.startswith(".wrenchid-tmp-")], left
    if seen and proc.returncode == 130:
        assert err == "wrenchid: interrupted\n" and left in ([], REPLAY_OUTPUTS), (err, left)
    else:  # the write was done before the signal: all of it is there
        assert proc.returncode == 0 and sorted(left) == REPLAY_OUTPUTS, (proc.returncode, err)


def test_check_run_sees_a_leftover(tmp_path: Path) -> None:
    """The harness's own check can fail: a temporary file left is reported."""
    from harness import Run

    (tmp_path / ".wrenchid-tmp-1-00000000.x").write_bytes(b"")
    with pytest.raises(AssertionError, match="temporary files left"):
        check_run(Run(("inspect",), 0, "", "", "", 0.1, 100.0), tmp_path, {})
