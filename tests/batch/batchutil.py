"""What the batch tests share: the simulated fleet, a Dask cluster of separate processes on
loopback, processes that cannot outlive the tests, and waiting with a deadline.

The cluster is what users run where a fleet outgrows one machine: a ``dask scheduler`` process
and ``dask worker`` processes (each a nanny and its worker process), started from the tests,
on a port the system chooses (``--port 0``, the address read from the scheduler file). The
workers run in a working directory of their own and, where the system allows a mount namespace
(``unshare -m``), with an empty file system mounted over one folder of the tests: a folder that
only the command sees, as a machine's local disk is not seen by the others.
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import yaml
from simlogs import DAY_NS, replay_vehicle, write_flight

from wrenchid.sim.physics import OUT
from wrenchid.sim.runner import START_NS
from wrenchid.vehicle import load_vehicle

ROOT = Path(__file__).resolve().parents[2]
HOVER_S = 6.0
KT = {"day00": 1.00, "day10": 0.95, "day20": 0.90}
T = TypeVar("T")


@dataclass(frozen=True)
class Fleet:
    root: Path
    logs: Path
    mapping: Path
    wall_episodes: int
    wall_first_contact_s: float
    mass: float


@dataclass(frozen=True)
class CommandRun:
    out: Path
    code: int
    stdout: str
    stderr: str


def make_fleet(root: Path) -> Fleet:
    """hb-01 hovers on days 0, 10 and 20 with 100, 95 and 90 % of the nominal thrust, hb-02
    hits a wall on day 5; beside them an empty file, a cut file, a text file named .mcap, an
    MCAP named .bag and an MCAP cut in half."""
    logs = root / "logs"
    veh = root / "vehicles"
    base = ROOT / "datasets" / "vehicles" / "hummingbird.yaml"
    for name in ("hb-01", "hb-02"):
        path = replay_vehicle(veh / f"{name}.yaml", base)
        text = yaml.safe_load(path.read_text())
        text["name"] = name
        path.write_text(yaml.safe_dump(text, sort_keys=False))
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


def fleet_args(f: Fleet) -> list[str]:
    """A folder, a recursive glob and a folder of bad files (with the .bag picked up by the
    default patterns)."""
    return [str(f.logs / "hb-01"), str(f.logs / "hb-02" / "**" / "*.mcap"), str(f.logs / "bad")]


def copies(source: Path, folder: Path, n: int) -> Path:
    """``n`` logs ``folder/fNN/log.mcap``, hard links to ``source`` (each a log of its own)."""
    for i in range(n):
        dst = folder / f"f{i:02d}" / "log.mcap"
        dst.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.link(source, dst)
        except OSError:
            shutil.copy2(source, dst)
    return folder


# ---- waiting, bounded -----------------------------------------------------------------------


def wait_for(what: str, check: Callable[[], T | None], timeout: float = 60.0,
             every: float = 0.02) -> T:
    """Poll ``check`` until it returns something, at most ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while True:
        got = check()
        if got is not None and got is not False:
            return got
        if time.monotonic() > deadline:
            raise AssertionError(f"gave up after {timeout:g} s waiting for {what}")
        time.sleep(every)


def bounded(call: Callable[[], T], timeout: float = 120.0) -> T:
    """Run ``call`` in a daemon thread and fail if it takes longer than ``timeout`` (s): a
    hang fails the test instead of stopping the suite."""
    box: dict[str, Any] = {}

    def run() -> None:
        try:
            box["value"] = call()
        except BaseException as err:  # handed to the test thread
            box["error"] = err

    th = threading.Thread(target=run, daemon=True)
    th.start()
    th.join(timeout)
    if th.is_alive():
        raise AssertionError(f"still running after {timeout:g} s: a hang")
    if "error" in box:
        raise box["error"]
    return box["value"]  # type: ignore[no-any-return]


# ---- processes that cannot outlive the tests -----------------------------------------------


def _die_with_parent() -> None:
    """In the child before exec: SIGKILL when the test process dies (Linux), whatever kills
    it; a process group of its own, so that its children are stopped with it; and Ctrl-C
    handled as in a terminal (pytest-xdist's workers ignore SIGINT, and an ignored signal stays
    ignored across exec: Python would then leave it so)."""
    os.setsid()
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def start(cmd: list[str], log: Path, *, cwd: Path | None = None,
          env: dict[str, str] | None = None) -> subprocess.Popen[bytes]:
    """A process of the tests: output to ``log``, its own process group, dead with us."""
    fh = log.open("wb")
    try:
        return subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                cwd=cwd, env=env, preexec_fn=_die_with_parent)
    finally:
        fh.close()


def stop(proc: subprocess.Popen[bytes], grace: float = 10.0) -> None:
    """SIGTERM to the process group, SIGKILL after ``grace`` seconds; reaped."""
    for sig, wait in ((signal.SIGTERM, grace), (signal.SIGKILL, 10.0)):
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, sig)
        try:
            proc.wait(wait)
            break
        except subprocess.TimeoutExpired:
            continue
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)  # what is left of the group


def alive(pid: int) -> bool:
    """Whether a process exists and is not a zombie."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def descendants(pid: int) -> set[int]:
    """The processes below ``pid`` (from /proc)."""
    children: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            with contextlib.suppress(OSError, IndexError, ValueError):
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
                children.setdefault(ppid, []).append(int(d.name))
    out: set[int] = set()
    todo = [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            if c not in out:
                out.add(c)
                todo.append(c)
    return out


def child_env() -> dict[str, str]:
    """The environment for processes that must import this tree's wrenchid."""
    path = os.environ.get("PYTHONPATH", "")
    return {**os.environ, "PYTHONPATH": os.pathsep.join(x for x in (str(ROOT), path) if x)}


def venv_script(name: str) -> str:
    """A console script of this interpreter's environment."""
    here = Path(sys.executable).with_name(name)
    return str(here) if here.exists() else (shutil.which(name) or name)


# ---- the cluster ------------------------------------------------------------------------------


@dataclass
class Cluster:
    """A scheduler and its workers, separate processes on loopback."""

    address: str
    folder: Path
    hidden: Path | None
    procs: list[subprocess.Popen[bytes]]

    def client(self) -> Any:
        from distributed import Client

        return Client(self.address, timeout="20s", set_as_default=False)

    def worker_pids(self, client: Any) -> dict[str, int]:
        """Worker address -> the pid of its worker process."""
        return dict(client.run(os.getpid))


def mount_namespaces() -> bool:
    """Whether this system lets the tests start a process in a mount namespace of its own."""
    if not sys.platform.startswith("linux") or shutil.which("unshare") is None:
        return False
    done = subprocess.run(["unshare", "-m", "true"], capture_output=True, check=False)
    return done.returncode == 0


@contextlib.contextmanager
def cluster(folder: Path, n_workers: int = 2) -> Iterator[Cluster]:
    """Start ``dask scheduler`` and ``n_workers`` ``dask worker`` processes; stop them all on
    leaving, whatever happened."""
    folder.mkdir(parents=True, exist_ok=True)
    hidden = folder / "client-only" if mount_namespaces() else None
    sched_file = folder / "scheduler.json"
    procs: list[subprocess.Popen[bytes]] = []
    dask = venv_script("dask")
    env = child_env()
    try:
        procs.append(start([dask, "scheduler", "--host", "127.0.0.1", "--port", "0",
                            "--no-dashboard", "--scheduler-file", str(sched_file)],
                           folder / "scheduler.log", env=env))
        address = wait_for("the scheduler file", lambda: _address(sched_file, procs[0]))
        for i in range(n_workers):
            cwd = folder / f"worker{i}"
            cwd.mkdir(exist_ok=True)
            cmd = [dask, "worker", address, "--nworkers", "1", "--nthreads", "1",
                   "--no-dashboard", "--name", f"w{i}", "--local-directory", str(cwd)]
            if hidden is not None:
                hidden.mkdir(exist_ok=True)
                cmd = ["unshare", "-m", "sh", "-c", 'mount -t tmpfs none "$0" && exec "$@"',
                       str(hidden), *cmd]
            procs.append(start(cmd, folder / f"worker{i}.log", cwd=cwd, env=env))
        c = Cluster(address, folder, hidden, procs)
        with c.client() as client:
            client.wait_for_workers(n_workers, timeout=90)
        yield c
    finally:
        for p in reversed(procs):
            stop(p)


def _address(sched_file: Path, proc: subprocess.Popen[bytes]) -> str | None:
    if proc.poll() is not None:
        raise AssertionError(f"dask scheduler exited with status {proc.returncode}")
    try:
        return str(json.loads(sched_file.read_text())["address"])
    except (OSError, ValueError, KeyError):
        return None
