"""Names and places from strangers, on the command line (in-process): terminal escape
sequences in topic names and log messages are printed escaped, a name that is not UTF-8 is
refused or shown escaped, an output that is or holds the input is refused, a write error that
names no file names the output, a library's warning is one line."""

from __future__ import annotations

import errno
import json
import sys
import warnings
from pathlib import Path
from typing import Any

import pytest

sys.path[:0] = [str(Path(__file__).parent / "fuzz"), str(Path(__file__).parent / "logs")]

from _dataflash_writer import DataFlashWriter  # noqa: E402
from seeds import GAINS, VEHICLE, csv_bytes, dataflash_bytes, mcap_bytes  # noqa: E402

from wrenchid.cli import _os_error, _warning_line, printable  # noqa: E402

ESC = "\x1b]0;owned\x07\x1b[2J\x1b[31m"
"""A window title, a screen clear and a colour: what a hostile topic name would send."""


def test_printable_escapes_what_a_terminal_would_act_on() -> None:
    assert printable("/imu" + ESC) == "/imu\\x1b]0;owned\\x07\\x1b[2J\\x1b[31m"
    assert printable("a\u202eb\udcffc\x9bd") == "a\\u202eb\\xffc\\x9bd"
    assert printable("tab\tnew\nline") == "tab\\x09new\\x0aline"
    assert printable("tab\tnew\nline", lines=True) == "tab\tnew\nline"
    assert printable("µs, N·m, ü") == "µs, N·m, ü"  # ordinary text is untouched


def test_inspect_escapes_topic_names(cli: Any, tmp_path: Path) -> None:
    p = tmp_path / "f.mcap"
    p.write_bytes(mcap_bytes(20, topic="/imu" + ESC))
    r = cli("inspect", p)
    assert r.returncode == 0 and "\x1b" not in r.stdout and "\x07" not in r.stdout
    assert "/imu\\x1b]0;owned\\x07" in r.stdout
    js = cli("inspect", p, "--json")
    assert "\x1b" not in js.stdout
    assert json.loads(js.stdout)["topics"][0]["topic"] == "/imu" + ESC  # exact for machines


def test_errors_escape_names_from_the_file(cli: Any, tmp_path: Path) -> None:
    p = tmp_path / "f.mcap"
    p.write_bytes(mcap_bytes(20, topic="/imu" + ESC))
    r = cli("inspect", p, "--topic", "voltage=/nowhere")
    assert r.returncode == 2 and r.stderr.count("\n") == 1
    assert "\x1b" not in r.stderr and "\\x1b" in r.stderr


def test_dataflash_messages_are_escaped(cli: Any, tmp_path: Path) -> None:
    w = DataFlashWriter()
    w.raw(dataflash_bytes())
    w.defs["MSG"] = (151, "QZ")
    w.write("MSG", 5000, "GPS glitch" + ESC)
    p = tmp_path / "f.bin"
    p.write_bytes(w.data())
    r = cli("inspect", p)
    assert r.returncode == 0, r.stderr
    assert "GPS glitch\\x1b]0;owned" in r.stdout and "\x1b" not in r.stdout


def test_an_output_name_that_is_not_utf8_is_refused(cli: Any, tmp_path: Path) -> None:
    out = str(tmp_path / "out") + "\udcff"  # the bytes b"out\xff" as Python sees them
    r = cli("iss", GAINS, "-o", out)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "not UTF-8" in r.stderr and "out\\xff" in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_replay_refuses_to_write_into_its_csv_folder(cli: Any, tmp_path: Path) -> None:
    log = tmp_path / "log"
    log.mkdir()
    (log / "imu.csv").write_bytes(csv_bytes())
    before = {p.name: p.read_bytes() for p in log.iterdir()}
    for out in (log, log / "results", tmp_path):
        r = cli("replay", log, "--vehicle", VEHICLE, "-o", out)
        assert r.returncode == 2 and r.stderr.startswith("wrenchid: error: -o "), r.stderr
        assert "writing there would change the input" in r.stderr
    assert {p.name: p.read_bytes() for p in log.iterdir()} == before


def test_a_write_error_without_a_file_names_the_output() -> None:
    full = OSError(errno.ENOSPC, "No space left on device")
    assert _os_error(full, ["replay", "f.mcap", "-o", "out"]) == \
        "out: cannot write (No space left on device)"
    assert _os_error(full, ["iss", "g.yaml", "--output=o"]) == "o: cannot write (No space " \
        "left on device)"
    assert _os_error(full, ["inspect", "f.mcap"]) == \
        "cannot read or write a file (No space left on device)"
    named = FileNotFoundError(errno.ENOENT, "No such file or directory", "x.yaml")
    assert _os_error(named, ["replay", "-o", "out"]) == "x.yaml: No such file or directory"


def test_a_library_warning_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        _warning_line(RuntimeWarning("invalid value\nencountered in divide" + ESC),
                      RuntimeWarning, "x.py", 1)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "\x1b" not in err
    assert err.startswith("wrenchid: warning: RuntimeWarning: invalid value; encountered")
