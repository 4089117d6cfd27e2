"""``wrenchid identify LOG... --vehicle V.yaml -o params.yaml``: propulsion and rigid-body
parameters from stand, rotor-stand and flight logs (see docs/identify.md).

The identification package is imported when the command runs, so that the command line starts
without it.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from wrenchid.cli.common import (
    FrameOpt,
    SampleRateOpt,
    StrictOpt,
    TopicOpt,
    VehicleOpt,
    warn,
)
from wrenchid.errors import ConfigError

if TYPE_CHECKING:
    from wrenchid.identify.api import IdentifyOptions
    from wrenchid.identify.result import IdentificationResult, ModeResult

__all__ = ["format_table", "register"]

LogsArg = Annotated[list[Path], typer.Argument(
    help="Stand, rotor-stand or flight logs (.mcap, .bag, ROS 2 bag dir, .ulg, .csv, "
         ".parquet); several at once.")]
OutputOpt = Annotated[Path, typer.Option(
    "--output", "-o", help="Vehicle file to write, with the identified values and an "
                           "identification section.")]
ModeOpt = Annotated[str, typer.Option(
    "--mode", help="stand (vehicle on a six-axis F/T sensor), rotor-stand (one motor on a thrust "
                   "stand), flight, or auto (per log, from its streams).")]
GroupOpt = Annotated[str | None, typer.Option(
    "--group", help="rotor-stand: the propulsion group that receives the coefficients; stand: "
                    "fit only this group.")]
HoldoutOpt = Annotated[float, typer.Option(
    "--holdout", help="Fraction of each log's usable time, at its end, kept out of the fit for "
                      "validation (0 to use everything).")]
ReportDataOpt = Annotated[Path | None, typer.Option(
    "--report-data", help="Directory for identify.json and the fit tables that wrenchid report "
                          "draws.")]
LossOpt = Annotated[str, typer.Option(
    "--loss", help="linear (least squares), or a robust loss against outliers: huber, cauchy, "
                   "tukey.")]
CutoffOpt = Annotated[float | None, typer.Option(
    "--cutoff", help="Zero-phase low-pass cut-off (Hz) applied to both sides of every equation; "
                     "default 15 Hz (stand), 10 Hz (flight), 5 Hz (rotor-stand time series), at "
                     "most 0.2 x rate.")]
RotorInertiaOpt = Annotated[str, typer.Option(
    "--rotor-inertia", help="Fit I_r: auto (when the rotor speeds change fast enough), on, "
                            "off.")]
TareOpt = Annotated[str, typer.Option(
    "--tare", help="stand: sensor bias from motors-off segments (segments), a fitted constant "
                   "(fit), or auto.")]
InertiaOpt = Annotated[str, typer.Option(
    "--inertia", help="flight: diagonal or full (symmetric) inertia.")]
HoverOpt = Annotated[str, typer.Option(
    "--hover", help="flight: from the thrust balance fit k_t (auto: when the vehicle has none), "
                    "the mass, or none.")]
NoCogOpt = Annotated[bool, typer.Option(
    "--no-cog", help="flight: keep the CoG of the vehicle file.")]
CogTorqueOpt = Annotated[str, typer.Option(
    "--cog-torque", help="flight: CoG torque model, gravity (eq. 2, M g r_g x R^T e3) or "
                         "accelerometer (-M r_g x a).")]
CompareByOpt = Annotated[str | None, typer.Option(
    "--compare-by", help="rotor-stand, many files: regular expression on the file name; files "
                         "with the same match are peers for the outlier test.")]


def format_table(result: IdentificationResult) -> str:
    """The parameter table printed by the command."""
    header = ["parameter", "value", "std error", "95 % interval", "unit", "prior"]
    rows = result.summary_rows()
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    lines = ["  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True)).rstrip()]
    for r in rows:
        lines.append("  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
    for res in result.results:
        for f in res.fits:
            r2 = ", ".join(f"{k} {v:.5f}" for k, v in f.fit.r2.items())
            hold = ""
            if f.holdout is not None and f.holdout.r2:
                hold = "; held out: " + ", ".join(f"{k} {v:.5f}" for k, v in f.holdout.r2.items())
            lines.append(f"{f.name}: R² {r2}{hold}")
        delay = _delay_line(res)
        if delay:
            lines.append(delay)
        if res.table is not None:
            n_out = int(res.table["outlier"].sum()) if "outlier" in res.table else 0
            lines.append(f"{res.mode}: {len(res.table)} files, {n_out} flagged as outliers")
        lines.extend(command_lines(res))
    return "\n".join(lines)


def command_lines(res: ModeResult) -> list[str]:
    """The propulsion model, rotor effectiveness and hover check of a command-only flight."""
    lines: list[str] = []
    model = res.findings.get("propulsion_model")
    if isinstance(model, dict):
        params = ", ".join(f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}"
                           for k, v in dict(model.get("parameters", {})).items())
        lines.append(f"{res.mode}: propulsion model {', '.join(model.get('models', []))}"
                     + (f" ({params})" if params else ""))
    if res.rotors:
        lines.append("rotor  eta     95 % interval     weaker than the others  fault")
        for r in res.rotors:
            lines.append(f"{r.rotor + 1:<5}  {r.eta:.4f}  [{r.ci95[0]:.4f}, {r.ci95[1]:.4f}]  "
                         f"{r.weakness:+7.1%}                 "
                         f"{'LIKELY PROPULSION FAULT' if r.flagged else '-'}")
    for h in res.hover:
        auto = "none in the log" if h.autopilot is None else (
            f"{h.autopilot:.4f} ({h.source}), difference {h.difference:+.1%}")
        param = f"; {h.parameter[0]} {h.parameter[1]:.4g}" if h.parameter else ""
        lines.append(f"{res.mode}: implied hover command {h.implied:.4f} ({h.units}); "
                     f"autopilot {auto}{param}")
    return lines


def _delay_line(res: ModeResult) -> str:
    """The rotor-speed (and motor-current) telemetry delays a mode applied, as one line."""
    method = next((f.method for f in res.fits if "speed_delay_s" in f.method), None)
    if method is None:
        return ""
    speed = method["speed_delay_s"]
    how = method.get("delays", "")
    values = speed if isinstance(speed, list) else [speed]
    notes = how if isinstance(how, list) else [how] * len(values)
    parts = [f"{v * 1e3:.2f} ms ({n})" for v, n in zip(values, notes, strict=True)]
    sensor = "F/T sensor" if res.mode == "stand" else "IMU"
    text = f"{res.mode}: rotor-speed delay behind the {sensor}: {', '.join(parts)}"
    current = next((f.method.get("current_delay_s") for f in res.fits
                    if "current_delay_s" in f.method), None)
    if current is not None:
        text += f"; motor currents {current * 1e3:.2f} ms"
    return text


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve()
    except OSError:
        return False


def _check_outputs(output: Path, report_data: Path | None, inputs: list[Path]) -> None:
    """Refuse outputs that would overwrite an input or cannot be files or folders."""
    for p in inputs:
        if _same_file(output, p):
            raise ConfigError(f"--output: {output} is an input file; choose another name "
                              "(inputs are never overwritten)")
    if report_data is not None and report_data.exists() and not report_data.is_dir():
        raise ConfigError(f"--report-data: {report_data} exists and is not a directory")
    if output.is_dir():
        raise ConfigError(f"--output: {output} is a directory; name the vehicle file to "
                          "write (e.g. params.yaml)")
    for parent in output.parents:
        if parent.exists():
            if not parent.is_dir():
                raise ConfigError(f"--output: {parent} is a file, not a directory")
            break


def register(app: typer.Typer) -> None:
    """Add the ``identify`` command."""

    @app.command("identify")
    def identify_command(
        logs: LogsArg, vehicle: VehicleOpt, output: OutputOpt, mode: ModeOpt = "auto",
        group: GroupOpt = None, topic: TopicOpt = None, frame: FrameOpt = "auto",
        holdout: HoldoutOpt = 0.3, report_data: ReportDataOpt = None, loss: LossOpt = "linear",
        cutoff: CutoffOpt = None, rotor_inertia: RotorInertiaOpt = "auto",
        tare: TareOpt = "auto", inertia: InertiaOpt = "diagonal", hover: HoverOpt = "auto",
        no_cog: NoCogOpt = False, cog_torque: CogTorqueOpt = "gravity",
        compare_by: CompareByOpt = None, strict: StrictOpt = False,
        rate: SampleRateOpt = None,
    ) -> None:
        """Identify k_T/C_T, k_Q/C_Q, K_q0/K_q1, I_r, inertia and CoG with error bars."""
        from wrenchid.cli import flag_text
        from wrenchid.identify.api import IdentifyOptions, identify
        from wrenchid.vehicle import load_vehicle

        veh = load_vehicle(vehicle)
        _check_outputs(output, report_data, [vehicle, *logs])
        opts: IdentifyOptions = IdentifyOptions(
            mode=mode, holdout=holdout, loss=loss, cutoff_hz=cutoff, group=group,
            rotor_inertia=rotor_inertia,  # type: ignore[arg-type]
            tare=tare,  # type: ignore[arg-type]
            inertia=inertia,  # type: ignore[arg-type]
            cog=not no_cog,
            hover=hover,  # type: ignore[arg-type]
            cog_torque=cog_torque,  # type: ignore[arg-type]
            compare_by=compare_by, topics=tuple(topic or ()),
            frame=frame,  # type: ignore[arg-type]
            strict=strict, sample_rate_hz=rate,
        )
        opts.check()
        result = identify(logs, veh, opts)
        for w in result.warnings:
            warn(flag_text(w))
        # the vehicle file and the report data: all of them or, on a failure, none
        result.write(output, report_data)
        typer.echo(format_table(result))
        typer.echo(f"wrote {output}" + (f" and {report_data}/identify.json" if report_data
                                        else ""))
