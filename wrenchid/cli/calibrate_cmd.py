"""``wrenchid calibrate FREE_FLIGHT_LOG... --vehicle V.yaml -o V.yaml``: drag coefficients and
detector thresholds from flights known to be free of contact (see docs/replay.md)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from wrenchid.cli.common import (
    FrameOpt,
    KForceOpt,
    KTorqueOpt,
    StrictOpt,
    TopicOpt,
    TorqueModelOpt,
    VehicleOpt,
    warn,
)
from wrenchid.cli.replay_cmd import estimator_gains, parse_detector, parse_latency
from wrenchid.errors import ConfigError

if TYPE_CHECKING:
    from wrenchid.calibrate import Calibration

__all__ = ["register", "summary"]


def _axes(values: list[float], unit: str = "N", scale: float = 1000.0) -> str:
    prefix = "m" if scale == 1000.0 else ""
    return "[" + ", ".join(f"{v * scale:.2f}" for v in values) + f"] {prefix}{unit}"


def summary(result: Calibration, output: Path) -> list[str]:
    """The lines the command prints: coefficients, residual spread, thresholds, logs."""
    from wrenchid.calibrate import UNITS

    lines = ["drag model (air velocity = ground velocity; a force bias per log):"]
    for c in result.coefficients:
        state = (f"written {c.written:.4g}" if c.written is not None
                 else f"NOT WRITTEN: {c.reason}")
        lines.append(f"  {c.name:<10} {c.value:+.4g} ± {c.se:.2g} {UNITS[c.name]}, 95 % "
                     f"[{c.ci95[0]:.4g}, {c.ci95[1]:.4g}]  {state}")
    for part, label in (("fit", "fitted data"), ("holdout", "held-out data")):
        s = result.spread.get(part)
        if s is None:
            continue
        removed = result.removed_fraction(part)
        lines.append(f"residual std ({label}): {_axes(s['before'])} without drag model, "
                     f"{_axes(s['after'])} with it; variance removed "
                     + ", ".join(f"{x:.0%}" for x in removed))
    det = result.vehicle.detector
    th = result.thresholds
    if det is not None and det.f_c is not None and det.f_k is not None:
        lines.append(f"thresholds (k_sigma {th['k_sigma']:g}, margin {th['margin']:g} x the "
                     "largest excursion in the logs, drag model removed):")
        lines.append(f"  f_c {_axes([float(x) for x in det.f_c])} from "
                     + "; ".join(th["f_c_from"]) + f"; noise σ_hp {_axes(th['sigma_hp'])}")
        lines.append(f"  f_k {det.f_k * 1000:.2f} mN from {th['f_k_from']}; level "
                     f"{th['level_norm'] * 1000:.2f} mN, σ {th['sigma_force'] * 1000:.2f} mN")
        gains = [] if det.k_force is None else [float(x) for x in det.k_force]
        lines.append(f"  measured with high-pass {det.highpass} order {det.order} at "
                     f"{det.cutoff_hz:g} Hz and K_I,f {gains} 1/s")
    for log in result.logs:
        events = ", ".join(f"{n} {k}" for k, n in log["events_after"].items()) or "no events"
        lines.append(f"log {log['path']}: {log['free_s']:.1f} s of free flight "
                     f"({log['holdout_s']:.1f} s held out); replayed with the new file: "
                     f"{events}")
    lines.append(f"wrote {output}")
    return lines


def register(app: typer.Typer) -> None:
    """Add the ``calibrate`` command."""

    @app.command("calibrate")
    def calibrate_command(
        logs: Annotated[list[Path], typer.Argument(
            metavar="FREE_FLIGHT_LOG...", help="Flight logs known to be free of contact "
            "(takeoff and landing are left out).")],
        vehicle: VehicleOpt,
        output: Annotated[Path, typer.Option(
            "--output", "-o", help="The vehicle file to write (may be the --vehicle file "
            "itself: it is replaced as a whole, every other key kept).")],
        k_sigma: Annotated[float, typer.Option(
            "--k-sigma", help="Thresholds at this multiple of the noise spread.")] = 6.0,
        margin: Annotated[float, typer.Option(
            "--margin", help="Thresholds at least this multiple of the largest excursion "
            "in the logs.")] = 1.25,
        holdout: Annotated[float, typer.Option(
            "--holdout", help="Fraction (the end) of each log held out to validate the "
            "drag fit.")] = 0.25,
        no_rotor_drag: Annotated[bool, typer.Option(
            "--no-rotor-drag", help="Fit the body drag only.")] = False,
        estimator: Annotated[str, typer.Option(
            "--estimator", help="hybrid, momentum or acceleration.")] = "hybrid",
        k_force: KForceOpt = "50",
        k_torque: KTorqueOpt = "30",
        torque_model: TorqueModelOpt = "speed",
        detector: Annotated[list[str] | None, typer.Option(
            "--detector", metavar="KEY=VALUE", help="Detector setting the thresholds are "
            "measured with, as for replay (type, order, cutoff, noise_window, floor, ...); "
            "f_c and f_k are what is calibrated.")] = None,
        topic: TopicOpt = None,
        frame: FrameOpt = "auto",
        latency: Annotated[list[str] | None, typer.Option(
            "--latency", metavar="STREAM=SECONDS", help="Known delay of a stream's stamps, "
            "as for replay; repeatable.")] = None,
        strict: StrictOpt = False,
    ) -> None:
        """Fit the drag coefficients and set the detector thresholds from contact-free
        flights, and write them into the vehicle file (drag, rotor_drag, detector:,
        calibration:)."""
        from wrenchid.calibrate import CalibrateOptions, calibrate, write_calibration
        from wrenchid.replay import ReplayOptions
        from wrenchid.vehicle import load_vehicle

        if output.is_dir():
            raise ConfigError(f"-o: {output} is a directory; name the vehicle file to write")
        cfg = parse_detector(detector)
        if cfg.f_c is not None or cfg.f_k is not None:
            raise ConfigError("--detector: f_c and f_k are what calibrate sets; leave them out")
        ropts = ReplayOptions(
            method=estimator, torque_model=torque_model, detector=cfg,
            gains=estimator_gains(k_force, k_torque),
            topics=tuple(topic or ()), frame=frame, strict=strict,
            latency=parse_latency(latency))
        opts = CalibrateOptions(replay=ropts, k_sigma=k_sigma, margin=margin, holdout=holdout,
                                rotor_drag=not no_rotor_drag)
        result = calibrate(logs, load_vehicle(vehicle), opts)
        write_calibration(result, output)
        for w in result.warnings:
            warn(w)
        for line in summary(result, output):
            typer.echo(line)
