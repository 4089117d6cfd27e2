"""The ``wrenchid`` command line: thin typer commands over the library.

The library raises :class:`~wrenchid.errors.WrenchidError`; :func:`main` turns it, and an
``OSError`` of the file system (an unwritable output, a full disk), into one line on stderr and
exit status 2; Ctrl-C gives exit status 130. Each command lives in a module of its own with a
``register(app)`` function listed in :data:`COMMANDS`.
"""

from __future__ import annotations

import errno
import os
import re
import signal
import sys
import warnings
from typing import Any

from wrenchid import __version__
from wrenchid.errors import WrenchidError, one_line

__all__ = ["COMMANDS", "FLAGS", "app", "cli_text", "flag_text", "main", "printable"]

COMMANDS: tuple[str, ...] = (
    "wrenchid.cli.inspect_cmd",
    "wrenchid.cli.iss_cmd",
    "wrenchid.cli.simulate_cmd",
    "wrenchid.cli.identify_cmd",
    "wrenchid.cli.replay_cmd",
    "wrenchid.cli.report_cmd",
    "wrenchid.cli.demo_cmd",
    "wrenchid.cli.batch_cmd",
    "wrenchid.cli.export_cmd",
    "wrenchid.cli.calibrate_cmd",
)
"""Modules that each add one command to the typer application (:mod:`wrenchid.cli.app`)
through ``register(app)``."""


def __getattr__(name: str) -> Any:
    if name == "app":  # the typer application, built on first use
        from wrenchid.cli.app import app

        return app
    raise AttributeError(f"module 'wrenchid.cli' has no attribute {name!r}")


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (2 for unusable input)."""
    args = sys.argv[1:] if argv is None else list(argv)
    if args == ["--version"]:  # answered before typer and the commands are loaded
        sys.stdout.write(f"wrenchid {__version__}\n")
        return 0
    try:
        return _run(args)
    except KeyboardInterrupt:  # Ctrl-C while the commands are still being loaded
        sys.stderr.write("wrenchid: interrupted\n")
        return 130
    except SystemExit as err:  # SIGTERM while outputs were open: they are removed by now
        if err.code == 128 + signal.SIGTERM:
            sys.stderr.write("wrenchid: terminated\n")
            return 128 + signal.SIGTERM
        raise


def _run(argv: list[str]) -> int:
    import logging

    import typer

    from wrenchid.cli.app import app

    # the readers log what they work around and also record it as issues, which the commands
    # print once, prefixed; without a handler logging's last resort would print it a 2nd time
    logging.getLogger("wrenchid").addHandler(logging.NullHandler())
    shown = warnings.showwarning
    warnings.showwarning = _warning_line  # a library's warning: one line, like ours
    try:
        status = app(args=argv, prog_name="wrenchid", standalone_mode=False)
    except WrenchidError as err:
        sys.stderr.write(f"wrenchid: error: {cli_text(err)}\n")
        return 2
    except OSError as err:  # the file system refused: a read-only or full disk, a bad path
        sys.stderr.write(f"wrenchid: error: {printable(one_line(_os_error(err, argv)))}\n")
        return 2
    except typer.Exit as err:
        return int(err.exit_code or 0)
    except typer.Abort:
        sys.stderr.write("wrenchid: aborted\n")
        return 1
    except KeyboardInterrupt:
        sys.stderr.write("wrenchid: interrupted\n")
        return 130
    except Exception as err:  # click usage errors and the like
        if isinstance(err, _click_exceptions()):
            if type(err).__name__ == "NoArgsIsHelpError":  # a bare command: its help
                sys.stdout.write(err.format_message().rstrip() + "\n")  # type: ignore[attr-defined]
                return 0
            sys.stderr.write(f"wrenchid: error: {_usage_line(err)}\n")
            return int(getattr(err, "exit_code", 2) or 2)
        raise
    finally:
        warnings.showwarning = shown
    if isinstance(status, int) and status:
        # typer turns Ctrl-C into exit status 130 and returns it when not standalone
        if status == 130:
            sys.stderr.write("wrenchid: interrupted\n")
        return status
    return 0


def _warning_line(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                  file: Any = None, line: str | None = None) -> None:
    """Show a Python warning of a library as one ``wrenchid: warning:`` line."""
    sys.stderr.write(f"wrenchid: warning: {cli_text(f'{category.__name__}: {message}')}\n")


FLAGS: dict[str, str] = {
    "out_dir": "-o",
    "output": "-o",
    "topics": "--topic",
    "frame": "--frame",
    "vehicle": "--vehicle",
    "rate": "--rate",
    "mode": "--mode",
    "estimator": "--estimator",
    "method": "--estimator",
    "torque_model": "--torque-model",
    "report_data": "--report-data",
    "start": "--start",
    "end": "--end",
    "start_s": "--start",
    "end_s": "--end",
    "rate_hz": "--rate",
    "sample_rate_hz": "--rate",
    "holdout": "--holdout",
    "hover": "--hover",
    "scheduler": "--scheduler",
    "jobs": "--jobs",
    "group": "--group",
    "rotor_inertia": "--rotor-inertia",
    "latency": "--latency",
    "cutoff": "--cutoff",
    "cutoff_hz": "--cutoff",
    "reaction": "--reaction",
    "material": "--material",
    "normal": "--normal",
    "truth": "--truth",
    "format": "--format",
    "full": "--full",
    "compare_by": "--compare-by",
    "tare": "--tare",
    "inertia": "--inertia",
    "cog_torque": "--cog-torque",
    "solver": "--solver",
    "loss": "--loss",
    "speed": "--speed",
    "duration": "--duration",
    "event": "--event",
    "from_dir": "--from",
    "force_limit": "--force-limit",
    "virtual_mass": "--virtual-mass",
    "load_mass": "--load-mass",
    "fmt": "--format",
    "start_ns": "--start-time",
    "datasets": "--datasets",
    "strict": "--strict",
    "allow_prior": "--allow-prior",
    "pwm_range": "--pwm-range",
    "target": "--to",
    "theta": "--theta",
    "c1": "--c1",
    "c2": "--c2",
    "state": "--state",
    "q_form": "--q-form",
    "detector": "--detector",
    "k_sigma": "--k-sigma",
    "margin": "--margin",
    "attach": "--attach",
    "logs": "FREE_FLIGHT_LOG",
    "rotor_efficiency": "--rotor-efficiency",
    "log": "--log",
}
"""Library parameter name -> the option that sets it. Library messages name a parameter in
backquotes (```topics``` ...); :func:`cli_text` shows the option instead."""

_PARAM = re.compile(r"`([A-Za-z_][A-Za-z0-9_]*)`")


def flag_text(message: str) -> str:
    """A library message (an error's or a warning's) as the command line shows it: each
    backquoted library parameter name replaced by its option (```out_dir``` -> ``-o``)."""
    return _PARAM.sub(lambda m: FLAGS.get(m.group(1), m.group(1)), message)


def cli_text(err: BaseException | str) -> str:
    """An error's (or a warning's) message as the command line shows it: one line, with
    :func:`flag_text`, its control characters escaped (:func:`printable`)."""
    return printable(flag_text(one_line(str(err))))


_OTHER = "\\x7f-\\x9f\\u200e\\u200f\\u202a-\\u202e\\u2066-\\u2069\\ud800-\\udfff"
_UNSAFE = re.compile(f"[\\x00-\\x1f{_OTHER}]")
_UNSAFE_LINES = re.compile(f"[\\x00-\\x08\\x0b-\\x1f{_OTHER}]")


def _escape(m: re.Match[str]) -> str:
    o = ord(m.group())
    if 0xDC80 <= o <= 0xDCFF:  # a byte of a name that is not UTF-8 (surrogateescape)
        return f"\\x{o - 0xDC00:02x}"
    return f"\\x{o:02x}" if o < 0x100 else f"\\u{o:04x}"


def printable(text: str, *, lines: bool = False) -> str:
    """``text`` safe to print to a terminal: control characters (escape sequences that a
    topic name or a log message could carry), bidirectional overrides and the bytes of names
    that are not UTF-8 become visible escapes (``\\x1b``, ``\\u202e``, ``\\xff``).

    Args:
        text: anything that may come from a file.
        lines: keep newlines and tabs (for a multi-line output whose fields are escaped).
    """
    return (_UNSAFE_LINES if lines else _UNSAFE).sub(_escape, text)


def _click_exceptions() -> tuple[type[BaseException], ...]:
    """click's ClickException, and the copy of it that newer typer releases bundle."""
    classes: list[type[BaseException]] = []
    try:
        import click

        classes.append(click.ClickException)
    except ImportError:  # pragma: no cover - typer without the click package
        pass
    try:
        from typer._click.exceptions import (  # type: ignore[import-not-found,unused-ignore]
            ClickException as Bundled,
        )

        classes.append(Bundled)
    except ImportError:
        pass
    return tuple(classes)


def _usage_line(err: BaseException) -> str:
    """A usage error as one line: the message, and where to find the command's help."""
    fmt = getattr(err, "format_message", None)
    text = one_line(fmt() if callable(fmt) else str(err))
    ctx = getattr(err, "ctx", None)
    path = getattr(ctx, "command_path", None) if ctx is not None else None
    return f"{text} (see {path} -h)" if isinstance(path, str) and path else text


_WRITE_ERRNOS = {errno.ENOSPC, errno.EFBIG, errno.EDQUOT, errno.EROFS}


def _os_error(err: OSError, argv: list[str] | None = None) -> str:
    """One line for an OSError: the file(s), then the system's reason. An error of a write
    (a full disk, a file too large) that names no file names the command's output (``-o``)."""
    names = [os.fsdecode(n) if isinstance(n, bytes) else str(n)
             for n in (err.filename, err.filename2) if n is not None]
    reason = err.strerror or str(err)
    if not names and err.errno in _WRITE_ERRNOS and argv:
        out = _output_argument(argv)
        if out is not None:
            return f"{out}: cannot write ({reason})"
    if not names:
        return f"cannot read or write a file ({reason})"
    return f"{' -> '.join(names)}: {reason}"


def _output_argument(argv: list[str]) -> str | None:
    """The value of ``-o`` / ``--output`` in a command line, if any."""
    for i, a in enumerate(argv):
        if a in ("-o", "--output") and i + 1 < len(argv):
            return argv[i + 1]
        if a.startswith("--output="):
            return a.split("=", 1)[1]
    return None


def entry_point() -> None:
    """Console-script entry: exit with the status of :func:`main`.

    After Ctrl-C the process ends at once with status 130 (outputs are already cleaned up by
    then): an interrupt that the interpreter still holds would otherwise end it by the signal
    itself during shutdown (status -2) instead of the documented 130.
    """
    status = main()
    if status == 130:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(130)
    sys.exit(status)
