"""The command line: version, help, and one-line errors with exit status 2 for unusable input."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Protocol

import pytest
from cliutil import CliResult, run_cli

from wrenchid import __version__

run = run_cli


class _Result(Protocol):
    returncode: int
    stderr: str


def test_version_and_help() -> None:
    r = run("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"wrenchid {__version__}"
    r = run("-h")
    assert r.returncode == 0 and "inspect" in r.stdout


def test_the_help_loads_no_numerical_library() -> None:
    """``wrenchid -h`` builds the whole application; every command must import the library
    only when it runs, or the help costs seconds (numpy, scipy, pandas, numba, cvxpy)."""
    code = ("import sys\nfrom wrenchid.cli.app import app\n"
            "heavy = {'numpy', 'scipy', 'pandas', 'numba', 'cvxpy', 'pyarrow', 'matplotlib'}\n"
            "print(sorted(heavy & {m.split('.')[0] for m in sys.modules}))")
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[1])}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, env=env)
    assert done.stdout.strip() == "[]"


@pytest.mark.parametrize(("args", "needles"), [
    (("replay", "x.mcap", "-o", "out"), ("Missing option '--vehicle'", "wrenchid replay -h")),
    (("simulate", "wall", "-o", "out", "--seed", "abc"), ("'--seed'", "wrenchid simulate -h")),
    (("simulate",), ("Missing argument", "wrenchid simulate -h")),
    (("inspect", "x.mcap", "--nope"), ("No such option: --nope",)),
    (("nosuch",), ("No such command 'nosuch'", "wrenchid -h")),
])
def test_usage_errors_are_one_line(args: tuple[str, ...], needles: tuple[str, ...]) -> None:
    """Whichever click typer runs on (its own bundled copy in newer releases), a usage error is
    one line with the command's help to look at, exit status 2."""
    _one_line_error(run(*args), *needles)


def test_a_bare_command_shows_its_help() -> None:
    r = run()
    assert r.returncode == 0 and "Usage: wrenchid" in r.stdout and "replay" in r.stdout


def _one_line_error(r: CliResult | _Result, *needles: str) -> None:
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    for n in needles:
        assert n in lines[0]


def test_missing_file(tmp_path: Path) -> None:
    _one_line_error(run("inspect", str(tmp_path / "none.mcap")), "none.mcap", "no such file")


def test_empty_file(tmp_path: Path) -> None:
    p = tmp_path / "empty.mcap"
    p.write_bytes(b"")
    _one_line_error(run("inspect", str(p)), "empty.mcap", "empty")
    assert p.read_bytes() == b""


@pytest.mark.parametrize("suffix", [".mcap", ".bag", ".ulg"])
def test_wrong_extension(tmp_path: Path, suffix: str) -> None:
    p = tmp_path / f"log{suffix}"
    p.write_text("t,imu.accel_x\n0,1\n")
    before = p.read_bytes()
    _one_line_error(run("inspect", str(p)), p.name, "magic bytes")
    assert p.read_bytes() == before


def test_unknown_binary(tmp_path: Path) -> None:
    p = tmp_path / "blob.dat"
    p.write_bytes(bytes(range(256)) * 4)
    _one_line_error(run("inspect", str(p)), "blob.dat", "unknown log format")


def test_bad_topic_override(tmp_path: Path) -> None:
    p = tmp_path / "x.csv"
    p.write_text("t,a\n0,1\n")
    _one_line_error(run("inspect", str(p), "--topic", "imu"), "--topic", "STREAM=TOPIC")


def test_bad_frame(tmp_path: Path) -> None:
    p = tmp_path / "x.csv"
    p.write_text("t,a\n0,1\n")
    _one_line_error(run("inspect", str(p), "--frame", "enu"), "--frame")


APPENDIX = Path(__file__).resolve().parents[1] / "datasets" / "gains" / "appendix.yaml"


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
def test_an_unwritable_output_is_one_line() -> None:
    """/proc/self is a directory nobody, not even root, can create files in: the file
    system's refusal is one line naming the file, exit 2."""
    _one_line_error(run("iss", str(APPENDIX), "-o", "/proc/self", "--no-sweeps"), "/proc/self")


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
@pytest.mark.parametrize("cpu_s", [0.15, 0.4, 3.0])
def test_ctrl_c_exits_130_and_writes_nothing(tmp_path: Path, cpu_s: float) -> None:
    """Ctrl-C at start-up (while the modules load) and later, inside the simulation."""
    import signal

    out = tmp_path / "sim"
    proc = subprocess.Popen([sys.executable, "-m", "wrenchid", "simulate", "hover", "-o",
                             str(out), "--duration", "3600"], stderr=subprocess.PIPE,
                            stdout=subprocess.DEVNULL, text=True)
    _wait_for_cpu(proc.pid, cpu_s)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert not out.exists() or not any(out.iterdir())


def _wait_for_cpu(pid: int, seconds: float) -> None:
    """Return once process ``pid`` has used ``seconds`` of CPU time (or at once for 0): a
    point in its work that does not depend on how busy the machine is."""
    stat = Path(f"/proc/{pid}/stat")
    tick = os.sysconf("SC_CLK_TCK")
    deadline = time.monotonic() + 300
    while seconds > 0 and time.monotonic() < deadline:
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            return
        if (int(fields[11]) + int(fields[12])) / tick >= seconds:
            return
        time.sleep(0.02)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs named pipes")
def test_a_pipe_is_refused_instead_of_blocking(tmp_path: Path) -> None:
    fifo = tmp_path / "log.mcap"
    os.mkfifo(fifo)
    r = subprocess.run([sys.executable, "-m", "wrenchid", "inspect", str(fifo)],
                       capture_output=True, text=True, check=False, timeout=60)
    _one_line_error(r, "log.mcap", "not a regular file")


def test_a_misspelt_stream_override_is_said() -> None:
    """`--topic imuu=/imu` is a legal raw stream, but almost surely meant `imu`."""
    from wrenchid.logs import open_log
    from wrenchid.recording import ReadOptions, parse_topic_overrides

    log = Path(__file__).resolve().parents[1] / "datasets" / "wind_wall" / "log.mcap"
    rec = open_log(log, ReadOptions(topics=parse_topic_overrides(["imuu=/imu"])))
    msgs = [i.message for i in rec.issues if "did you mean 'imu'" in i.message]
    assert len(msgs) == 1 and "'imuu'" in msgs[0]
    ok = open_log(log, ReadOptions(topics=parse_topic_overrides(["imu2=/imu"])))
    assert not [i for i in ok.issues if "did you mean" in i.message]  # a second IMU, not a slip


def test_comma_separated_numbers_are_parsed_or_refused_by_name() -> None:
    """``--k-force 40,40,60`` and ``--normal=-1,0,0`` go through one parser: the count, the
    finiteness and (for gains) the sign are checked, and the message names the option."""
    from wrenchid.cli.common import parse_numbers
    from wrenchid.cli.replay_cmd import parse_gain
    from wrenchid.errors import ConfigError

    assert parse_gain("50", "--k-force") == 50.0
    assert parse_gain(" 40, 40 ,60", "--k-force") == (40.0, 40.0, 60.0)
    assert parse_numbers("-1,0,0", "--normal", (3,), what="X,Y,Z") == [-1.0, 0.0, 0.0]
    for text in ("40,40", "a", "nan", "0", "-5", "1,,2", ""):
        with pytest.raises(ConfigError, match=r"^--k-force: expected 1 or 3 positive numbers"):
            parse_gain(text, "--k-force")
    for text in ("1,0", "1,0,inf", "x,y,z"):
        with pytest.raises(ConfigError, match=r"^--normal: expected 3 numbers X,Y,Z, got"):
            parse_numbers(text, "--normal", (3,), what="X,Y,Z")


def test_multi_line_messages_become_one_line_for_the_cli_and_the_batch() -> None:
    """A library message over several lines (a YAML parser's context, say) is one line joined
    with '; ', on stderr and in the batch's failures.csv alike; an empty one gives its type."""
    from wrenchid.batch.workers import _one_line
    from wrenchid.errors import one_line

    text = "v.yaml: bad YAML\n  in line 3, column 7\n\n   expected ':'  \n"
    assert one_line(text) == "v.yaml: bad YAML; in line 3, column 7; expected ':'"
    assert _one_line(ValueError(text)) == one_line(text)
    assert _one_line(KeyError()) == "KeyError"
