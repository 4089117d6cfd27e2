"""``wrenchid export PARAMS.yaml --to px4|ardupilot|gazebo -o FILE``: identified values into the
files of the autopilots and simulators (see docs/export.md)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from wrenchid.cli.common import echo, parse_numbers, warn
from wrenchid.errors import ConfigError

if TYPE_CHECKING:
    from wrenchid.export import ExportResult

__all__ = ["register", "summary"]

_TARGETS = ("px4", "ardupilot", "gazebo")


def _pwm_range(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    lo, hi = parse_numbers(text, "--pwm-range", (2,), positive=True, what="MIN,MAX (µs)")
    if not lo < hi:
        raise ConfigError(f"--pwm-range: expected MIN below MAX (µs), got {text!r}")
    return lo, hi


def _check_output(output: Path, params: Path) -> None:
    try:
        same = output.resolve() == params.resolve()
    except OSError:
        same = False
    if same:
        raise ConfigError(f"-o: {output} is the input file; choose another name (inputs are "
                          "never overwritten)")
    if output.is_dir():
        raise ConfigError(f"-o: {output} is a directory; name the file to write")


def summary(result: ExportResult) -> list[str]:
    """The lines the command prints: one per exported value with its interval."""
    lines = []
    width = max((len(v.name) for v in result.values), default=0)
    for v in result.values:
        value = str(int(v.value)) if v.integer else f"{v.value:.6g}"
        ci = f"[{v.ci95[0]:.6g}, {v.ci95[1]:.6g}]" if v.ci95 is not None else ""
        prior = f"  PRIOR: {', '.join(v.priors)}" if v.priors else ""
        lines.append(f"{v.name.ljust(width)}  {value:>12} {v.unit:<11} {ci}{prior}".rstrip())
    return lines


def register(app: typer.Typer) -> None:
    """Add the ``export`` command."""

    @app.command("export")
    def export_command(
        params: Annotated[Path, typer.Argument(
            metavar="PARAMS.yaml", help="A vehicle file written by wrenchid identify.")],
        to: Annotated[str, typer.Option(
            "--to", help="px4 (QGroundControl .params), ardupilot (.parm) or gazebo (SDF "
                         "snippet for the multicopter motor-model plugins).")],
        output: Annotated[Path, typer.Option("--output", "-o", help="The file to write.")],
        allow_prior: Annotated[bool, typer.Option(
            "--allow-prior", help="Export the vehicle file's value where a value was not "
                                  "identified, marked as a prior in the file, instead of "
                                  "refusing.")] = False,
        pwm_range: Annotated[str | None, typer.Option(
            "--pwm-range", metavar="MIN,MAX", help="Output range (µs) of the stand logs' ESC "
                                                   "pulse widths, to fit the thrust curve.")
        ] = None,
    ) -> None:
        """Write PX4, ArduPilot or Gazebo parameters from an identified vehicle, with the
        provenance and the 95 % interval of every value in the file's comments."""
        from wrenchid.cli import cli_text
        from wrenchid.digest import file_sha256
        from wrenchid.export import ExportOptions, export, stand_curves
        from wrenchid.fileio import write_text
        from wrenchid.vehicle import load_vehicle

        if to not in _TARGETS:
            raise ConfigError(f"--to: expected one of {', '.join(_TARGETS)}, got {to!r}")
        _check_output(output, params)
        pwm = _pwm_range(pwm_range)
        vehicle = load_vehicle(params)
        evidence = stand_curves(vehicle, base=params.parent, pwm_range=pwm)
        result = export(vehicle, to, ExportOptions(
            allow_prior=allow_prior, vehicle_sha256=file_sha256(params),
            curve=evidence.data, curve_note=evidence.reason))
        write_text(output, result.text)
        for line in summary(result):
            echo(line)
        for name, why in result.skipped:
            warn(cli_text(Exception(f"{name} not written: {why}")))
        priors = sorted({k for v in result.values for k in v.priors})
        if priors:
            warn(f"exported from priors that were not identified: {', '.join(priors)}")
        n = len(result.values)
        echo(f"wrote {output} ({n} value{'' if n == 1 else 's'})")
