"""Options and helpers shared by the commands.

The command modules import the library inside their command functions, not at their top, so
that ``wrenchid -h`` and ``wrenchid --version`` do not load numpy, scipy or pandas; this
module imports only the standard library, typer and :mod:`wrenchid.errors`.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Literal

import typer

from wrenchid.cli import cli_text, printable
from wrenchid.errors import ConfigError

if TYPE_CHECKING:
    from wrenchid.recording import Issue, ReadOptions
    from wrenchid.vehicle import Vehicle

__all__ = [
    "FrameOpt",
    "KForceOpt",
    "KTorqueOpt",
    "SampleRateOpt",
    "StrictOpt",
    "TopicOpt",
    "TorqueModelOpt",
    "VehicleOpt",
    "echo",
    "parse_numbers",
    "read_options",
    "report_issues",
    "warn",
]

TopicOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--topic",
        "-t",
        metavar="STREAM=TOPIC[:field.path[index]]",
        help="Choose the topic (and field) for a stream, e.g. imu=/mavros/imu/data or "
        "rotor_speed=esc_status:esc[0].esc_rpm. Repeatable; wins over the vehicle file's topics.",
    ),
]
FrameOpt = Annotated[
    str,
    typer.Option(
        "--frame",
        help="Frame convention of the log: auto (ROS logs are REP-103 ENU/FLU, ULog is NED/FRD), "
        "ros, or ned.",
    ),
]
StrictOpt = Annotated[
    bool,
    typer.Option(
        "--strict", help="Treat reader warnings (sorted stamps, dropped samples) as errors."
    ),
]
SampleRateOpt = Annotated[
    float | None,
    typer.Option(
        "--rate", help="Sample rate (Hz) of the rows of a tabular log without a time column "
        "(e.g. 100 for a Bitcraze system-id deck export).", show_default=False,
    ),
]
VehicleOpt = Annotated[
    Path,
    typer.Option("--vehicle", "-v", help="Vehicle file (YAML), see README: Vehicle file."),
]
KForceOpt = Annotated[str, typer.Option(
    "--k-force", help="Force estimator gain K_I,f (1/s): one value or x,y,z.")]
KTorqueOpt = Annotated[str, typer.Option(
    "--k-torque", help="Torque estimator gain K_I,m (1/s): one value or x,y,z.")]
TorqueModelOpt = Annotated[str, typer.Option(
    "--torque-model", help="speed, speed-accel or current.")]

_FRAMES = ("auto", "ros", "ned")


def parse_numbers(text: str, option: str, sizes: tuple[int, ...], *, positive: bool = False,
                  what: str = "") -> list[float]:
    """Comma-separated finite numbers (``50`` or ``40,40,60``), as many as one of ``sizes``,
    all > 0 when ``positive``; a ConfigError naming ``option`` and what was expected otherwise.

    Args:
        text: the option's value.
        option: the option's name, for the message (``--k-force``).
        sizes: the accepted counts.
        positive: require every number to be above zero.
        what: how the message describes the value, e.g. ``"(1/s)"`` or ``"X,Y,Z"``.
    """
    counts = " or ".join(str(n) for n in sizes)
    kind = "positive numbers" if positive else "numbers"
    expected = f"{option}: expected {counts} {kind}{' ' + what if what else ''}, got {text!r}"
    try:
        vals = [float(p.strip()) for p in text.split(",")]
    except ValueError:
        raise ConfigError(expected) from None
    if len(vals) not in sizes or not all(math.isfinite(v) and (v > 0 or not positive)
                                         for v in vals):
        raise ConfigError(expected)
    return vals


def echo(text: str) -> None:
    """Print a command's output on stdout, its control characters escaped (names and texts
    from files can carry terminal escape sequences; see :func:`~wrenchid.cli.printable`)."""
    typer.echo(printable(text, lines=True))


def warn(message: str) -> None:
    """One warning line on stderr, the library's parameter names shown as options."""
    sys.stderr.write(f"wrenchid: warning: {cli_text(message)}\n")


def report_issues(issues: Iterable[Issue], limit: int = 20) -> None:
    """Print reader issues as warning lines (at most ``limit``, then a count)."""
    items = list(issues)
    for issue in items[:limit]:
        warn(issue.message)
    if len(items) > limit:
        warn(f"... and {len(items) - limit} more issues")


def read_options(
    vehicle: Vehicle | None,
    topics: Sequence[str] | None,
    frame: str = "auto",
    streams: Iterable[str] | None = None,
    strict: bool = False,
    sample_rate_hz: float | None = None,
) -> ReadOptions:
    """ReadOptions from the common command-line options."""
    from wrenchid.recording import ReadOptions

    if frame not in _FRAMES:
        raise ConfigError(f"--frame: expected one of {', '.join(_FRAMES)}, got {frame!r}")
    f: Literal["auto", "ros", "ned"] = frame  # type: ignore[assignment]
    return ReadOptions.build(vehicle, topics or (), frame=f, streams=streams, strict=strict,
                             sample_rate_hz=sample_rate_hz)


def maybe_vehicle(path: Path | None) -> Vehicle | None:
    """Load a vehicle file when a path is given (the vehicle module, which needs scipy, is
    imported only then)."""
    if path is None:
        return None
    from wrenchid.vehicle import load_vehicle

    return load_vehicle(path)
