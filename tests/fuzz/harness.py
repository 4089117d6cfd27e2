"""The parent side of the fuzz tests: a bounded wrenchid worker process, and the checks every
run of hostile input must pass.

:class:`Worker` keeps one :mod:`worker` process (address space :data:`MEMORY_LIMIT`) and sends
it command lines; a run that exceeds its time limit by :data:`GRACE` seconds (a hang the
worker's own alarm cannot interrupt) is killed, reported, and the worker restarted.
:func:`check_run` asserts the promise of the README for unusable input: exit status 0 or 2, no
traceback, warnings and errors one line each, an error naming the input, no temporary file left,
the inputs byte for byte as they were.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import selectors
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

__all__ = ["GRACE", "MEMORY_LIMIT", "TIME_LIMIT", "Run", "Worker", "check_run", "examples",
           "snapshot"]

ROOT = Path(__file__).resolve().parents[2]
MEMORY_LIMIT = int(1.5 * (1 << 30))
"""Address-space limit of the worker (bytes): every run must fit in it."""
TIME_LIMIT = 60.0
"""Seconds one run may take."""
GRACE = 30.0
"""Seconds after the time limit before a run that did not come back is killed."""


@dataclass(frozen=True)
class Run:
    """One command line's outcome in the worker."""

    argv: tuple[str, ...]
    rc: int | None
    stdout: str
    stderr: str
    crash: str
    seconds: float
    peak_mb: float

    def describe(self) -> str:
        """All of it, for an assertion message."""
        return (f"argv {list(self.argv)}\nrc {self.rc}, {self.seconds:.1f} s, peak "
                f"{self.peak_mb:.0f} MB\nstderr:\n{self.stderr[-3000:]}\ncrash:\n"
                f"{self.crash[-4000:]}")


class Worker:
    """One bounded wrenchid process that runs command lines in turn."""

    def __init__(self, limit: int = MEMORY_LIMIT, fsize: int | None = None) -> None:
        self.limit = limit
        self.fsize = fsize
        self.proc: subprocess.Popen[str] | None = None

    def _start(self) -> subprocess.Popen[str]:
        env = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONDONTWRITEBYTECODE="1")
        extra = [] if self.fsize is None else [str(self.fsize)]
        return subprocess.Popen([sys.executable, str(Path(__file__).with_name("worker.py")),
                                 str(self.limit), *extra], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, text=True, env=env, cwd=ROOT)

    def run(self, *argv: str | os.PathLike[str], timeout: float = TIME_LIMIT) -> Run:
        """Run ``wrenchid ARGV...`` in the worker (restarted when it died or hung)."""
        args = tuple(os.fspath(a) for a in argv)
        if self.proc is None or self.proc.poll() is not None:
            self.proc = self._start()
        proc = self.proc
        assert proc.stdin is not None and proc.stdout is not None
        proc.stdin.write(json.dumps({"argv": list(args), "timeout": timeout}) + "\n")
        proc.stdin.flush()
        answer = _read_line(proc, timeout + GRACE)
        if answer is None:
            self.close()
            return Run(args, None, "", "", f"no answer within {timeout + GRACE} s (killed)",
                       timeout + GRACE, 0.0)
        d = json.loads(answer)
        return Run(args, d["rc"], d["stdout"], d["stderr"], d["crash"], d["seconds"],
                   d["peak_mb"])

    def close(self) -> None:
        """Stop the worker process."""
        if self.proc is not None:
            with contextlib.suppress(OSError):
                self.proc.kill()
            self.proc.wait()
            self.proc = None


def _read_line(proc: subprocess.Popen[str], timeout: float) -> str | None:
    """The worker's next answer, or None when it sends none in time or dies."""
    assert proc.stdout is not None
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    try:
        if not sel.select(timeout):
            return None
    finally:
        sel.close()
    line = proc.stdout.readline()
    return line or None


def examples(default: int) -> int:
    """Examples per seed: ``default``, or ``WRENCHID_FUZZ_EXAMPLES`` when set."""
    raw = os.environ.get("WRENCHID_FUZZ_EXAMPLES", "")
    return int(raw) if raw.isdigit() and int(raw) > 0 else default


def snapshot(folder: Path) -> dict[str, str]:
    """Relative path -> sha256 of every file under ``folder`` (the inputs, before a run); for
    files over 64 MiB, of their size, modification time and first and last MiB."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if not p.is_file() or p.is_symlink():
            continue
        st = p.stat()
        h = hashlib.sha256()
        if st.st_size <= 64 << 20:
            h.update(p.read_bytes())
        else:
            with p.open("rb") as fh:
                h.update(f"{st.st_size} {st.st_mtime_ns}".encode() + fh.read(1 << 20))
                fh.seek(-(1 << 20), 2)
                h.update(fh.read())
        out[str(p.relative_to(folder))] = h.hexdigest()
    return out


def check_run(run: Run, inputs: Path, before: dict[str, str], *, name: str | None = None,
              outputs: Path | None = None) -> None:
    """Assert the promise for unusable input on one run.

    Args:
        run: the outcome.
        inputs: the folder holding the inputs (none may change; no temporary file may remain).
        before: :func:`snapshot` of ``inputs`` before the run.
        name: a text every error line must contain (the input's name), when given.
        outputs: the output folder, when there is one (no temporary file may remain there).
    """
    info = run.describe()
    assert not run.crash, info
    assert run.rc in (0, 2), info
    assert "Traceback" not in run.stderr, info
    lines = [ln for ln in run.stderr.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("wrenchid: error: ")]
    others = [ln for ln in lines if not ln.startswith(("wrenchid: error: ",
                                                         "wrenchid: warning: "))]
    assert not others, info
    if run.rc == 2:
        assert len(errors) == 1, info
        if name is not None:
            assert name in errors[0], info
    else:
        assert not errors, info
    for folder in (inputs, outputs):
        if folder is not None and folder.exists():
            left = [p for p in folder.rglob("*") if p.name.startswith(".wrenchid-tmp-")]
            assert not left, f"temporary files left: {left}\n{info}"
    after = {k: v for k, v in snapshot(inputs).items() if k in before}
    assert after == before, f"inputs changed or removed\n{info}"
    assert run.seconds < TIME_LIMIT, info
    assert run.peak_mb * (1 << 20) < MEMORY_LIMIT, info
