"""A wrenchid process for the fuzz tests: it runs command lines one after the other, each under
a time limit, inside an address-space limit set once at start-up (``resource.RLIMIT_AS``).

Started by :class:`~harness.Worker` as ``python worker.py LIMIT_BYTES [FILE_SIZE_LIMIT]`` (the
second limit, ``resource.RLIMIT_FSIZE``, stands for a full disk: a write past it fails). Each
line on stdin is a JSON object ``{"argv": [...], "timeout": seconds}``; each answer on stdout
is one JSON line with the exit status, what the command printed, a traceback when it raised,
the seconds it took and its peak resident memory (MB; the kernel's high-water mark is reset
before each run). The command runs in-process through :func:`wrenchid.cli.main`, so one
interpreter start serves many runs; a run that does not come back (a hang in C code) is killed
by the harness.
"""

from __future__ import annotations

import contextlib
import ctypes
import gc
import io
import json
import os
import resource
import signal
import sys
import time
import traceback
from types import FrameType


class RunTimeout(BaseException):
    """The run took longer than its time limit (raised by SIGALRM inside the run)."""


def _alarm(signum: int, frame: FrameType | None) -> None:
    raise RunTimeout


def _reset_peak() -> None:
    """Give freed memory back (so the last run's does not count) and reset the high-water
    mark of the resident memory."""
    gc.collect()
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    with contextlib.suppress(OSError), open("/proc/self/clear_refs", "w") as fh:
        fh.write("5")


def _peak_mb() -> float:
    with contextlib.suppress(OSError), open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def run(argv: list[str], timeout: float) -> dict[str, object]:
    """One command line; what it returned, printed and raised."""
    from wrenchid.cli import main

    out, err = io.StringIO(), io.StringIO()
    crash = ""
    rc: int | None = None
    _reset_peak()
    t0 = time.monotonic()
    signal.setitimer(signal.ITIMER_REAL, timeout)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = main(argv)
    except RunTimeout:
        crash = f"timeout after {timeout} s"
    except BaseException:  # a traceback is exactly what the tests look for
        crash = traceback.format_exc()
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
    return {"rc": rc, "stdout": out.getvalue()[-20000:], "stderr": err.getvalue()[-20000:],
            "crash": crash, "seconds": time.monotonic() - t0, "peak_mb": _peak_mb()}


def serve(limit: int, fsize: int | None = None) -> None:
    """Answer command lines from stdin until it closes."""
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    if fsize is not None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))
    signal.signal(signal.SIGALRM, _alarm)
    # Load the commands and the libraries they run on once, before the first run: a shared
    # library mapped late, after earlier runs have spread the heap, can fail to find room
    # under the address-space limit ("failed to map segment"), which is not the input's doing.
    import scipy.linalg
    import scipy.signal  # noqa: F401

    import wrenchid.cli.app
    import wrenchid.identify.api
    import wrenchid.iss
    import wrenchid.replay
    import wrenchid.report  # noqa: F401

    answers = os.fdopen(os.dup(1), "w")
    sys.stdout = sys.stderr
    for line in sys.stdin:
        req = json.loads(line)
        answers.write(json.dumps(run(req["argv"], float(req["timeout"]))) + "\n")
        answers.flush()


if __name__ == "__main__":
    serve(int(sys.argv[1]), int(sys.argv[2]) if len(sys.argv) > 2 else None)
