"""``wrenchid replay LOG --vehicle V.yaml -o DIR``: external wrench, collisions and contacts."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from wrenchid.cli.common import (
    FrameOpt,
    KForceOpt,
    KTorqueOpt,
    StrictOpt,
    TopicOpt,
    VehicleOpt,
    echo,
    parse_numbers,
    warn,
)
from wrenchid.errors import ConfigError

if TYPE_CHECKING:
    from wrenchid.detect import DetectorConfig
    from wrenchid.estimate import EstimatorGains
    from wrenchid.replay import ReplayResult

__all__ = ["DETECTOR_KEYS", "estimator_gains", "parse_detector", "parse_gain", "parse_latency",
           "register", "summary"]

DETECTOR_KEYS: dict[str, str] = {
    "type": "highpass",
    "order": "order",
    "cutoff": "cutoff_hz",
    "f_c": "f_c",
    "f_k": "f_k",
    "t_k": "t_k",
    "k_sigma": "k_sigma",
    "floor": "floor_fraction",
    "noise_window": "noise_window",
    "release": "release_ratio",
    "separation": "min_separation",
    "load_ratio": "load_ratio",
    "load_lean": "load_max_lean",
    "landed_fraction": "landed_fraction",
    "landed_time": "landed_min_time",
    "landed_speed": "landed_max_speed",
    "landed_lean": "landed_max_lean",
    "ground_onset": "ground_onset_fraction",
    "aero_speed": "aero_speed",
    "max_wind": "max_wind",
    "touchdown_lookback": "touchdown_lookback",
    "touchdown_height": "touchdown_height",
    "settle": "settle_s",
}
"""``--detector KEY=VALUE`` keys and the DetectorConfig fields they set."""


def parse_gain(text: str, option: str) -> float | tuple[float, float, float]:
    """``50`` or ``40,40,60`` as gains (1/s); ConfigError naming ``option`` otherwise."""
    vals = parse_numbers(text, option, (1, 3), positive=True, what="(1/s)")
    return vals[0] if len(vals) == 1 else (vals[0], vals[1], vals[2])


def estimator_gains(k_force: str, k_torque: str) -> EstimatorGains:
    """The estimator gains of the ``--k-force`` and ``--k-torque`` options."""
    from wrenchid.estimate import EstimatorGains

    return EstimatorGains(parse_gain(k_force, "--k-force"), parse_gain(k_torque, "--k-torque"))


def parse_latency(items: list[str] | None) -> tuple[tuple[str, float], ...]:
    """``--latency STREAM=SECONDS`` items."""
    out: list[tuple[str, float]] = []
    for item in items or ():
        name, sep, value = item.partition("=")
        try:
            lat = float(value)
        except ValueError:
            lat = math.nan
        if not sep or not name.strip() or not math.isfinite(lat):
            raise ConfigError(f"--latency: expected STREAM=SECONDS, got {item!r}")
        out.append((name.strip(), lat))
    return tuple(out)


def parse_detector(items: list[str] | None) -> DetectorConfig:
    """``--detector KEY=VALUE`` items as a DetectorConfig."""
    from wrenchid.detect import DetectorConfig

    kw: dict[str, Any] = {}
    for item in items or ():
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or key not in DETECTOR_KEYS:
            raise ConfigError(
                f"--detector: expected KEY=VALUE with KEY one of {', '.join(DETECTOR_KEYS)}, "
                f"got {item!r}"
            )
        field = DETECTOR_KEYS[key]
        value = value.strip()
        try:
            if field == "highpass":
                kw[field] = value
            elif field == "order":
                kw[field] = int(value)
            elif field == "f_c":
                vals = tuple(float(v) for v in value.split(","))
                kw[field] = vals[0] if len(vals) == 1 else vals
            else:
                kw[field] = float(value)
        except ValueError:
            raise ConfigError(f"--detector {key}: expected a number, got {value!r}") from None
    return DetectorConfig(**kw)


def _drag_line(result: ReplayResult) -> str:
    if result.drag is not None:
        return result.drag.describe()
    if not result.options.drag:
        return "off (--no-drag)"
    veh = result.vehicle
    if veh.drag is None and veh.rotor_drag is None:
        return "none (the vehicle file has no drag or rotor_drag; wrenchid calibrate fits them)"
    return "not applied: the log has no velocity or position for the air velocity"


def summary(result: ReplayResult, out: Path, mcap: bool = False) -> str:
    """The text printed after a replay (``mcap``: ``results.mcap`` was written too)."""
    est, det, fl = result.estimate, result.detection, result.flight
    lines = [
        f"log:        {result.log} ({result.log_format}), {len(fl)} samples at "
        f"{fl.rate_hz:.1f} Hz, {fl.t[0]:.3f} to {fl.t[-1]:.3f} s",
        f"estimator:  {est.method}, K_I,f {est.gains.k_force.tolist()} 1/s, K_I,m "
        f"{est.gains.k_torque.tolist()} 1/s, control wrench from {result.control.source}",
        f"thresholds: f_c {[round(x, 4) for x in det.f_c.tolist()]} N "
        f"({det.sources.get('f_c', '?')}), f_k {det.f_k:.4g} N ({det.sources.get('f_k', '?')}), "
        f"T_k {det.config.t_k:g} s, high-pass {det.config.highpass} order "
        f"{det.config.order} at {det.config.cutoff_hz:g} Hz",
        "drag model: " + _drag_line(result),
    ]
    cw = result.control
    if cw.propulsion:
        params = ", ".join(f"{k} {v:.6g}" if isinstance(v, float) else f"{k} {v}"
                           for k, v in cw.propulsion_parameters.items())
        lines.append(f"propulsion: {cw.propulsion}" + (f" ({params})" if params else ""))
    b = result.bias
    if b.n_samples:
        lines.append(
            "free flight: bias f̂_e [" + ", ".join(f"{x:+.3f}" for x in b.mean[:3]) + "] N ± ["
            + ", ".join(f"{x:.3f}" for x in b.std[:3]) + "], m̂_e ["
            + ", ".join(f"{x:+.4f}" for x in b.mean[3:]) + "] N·m ± ["
            + ", ".join(f"{x:.4f}" for x in b.std[3:]) + f"] over {b.duration_s:.1f} s"
        )
    contacts = result.isolation.by_event()
    lines.append(f"events:     {len(det.events)}")
    for ev in det.events:
        text = (f"  {ev.id:3d} {ev.kind:9s} {ev.t_start:9.3f} to {ev.t_end:9.3f} s  "
                f"peak {ev.peak_force:7.3f} N")
        c = contacts.get(ev.id)
        if c is not None and all(math.isfinite(x) for x in c.point):
            text += " at [" + ", ".join(f"{x:+.3f}" for x in c.point) + "] m"
        if c is not None and all(math.isfinite(x) for x in c.normal):
            text += " normal [" + ", ".join(f"{x:+.2f}" for x in c.normal) + "]"
        if c is not None and c.flags:
            text += f" ({', '.join(c.flags)})"
        lines.append(text)
    lines.append(f"wrote:      {out / 'estimate.parquet'}, {out / 'events.csv'}, "
                 f"{out / 'run.json'}" + (f", {out / 'results.mcap'}" if mcap else ""))
    return "\n".join(lines)


def register(app: typer.Typer) -> None:
    """Add the ``replay`` command."""

    @app.command("replay")
    def replay(
        log: Annotated[Path, typer.Argument(help="Flight log (.mcap, .bag, .ulg, .csv, "
                                                 ".parquet) or ROS 2 bag directory.")],
        vehicle: VehicleOpt,
        output: Annotated[Path, typer.Option("--output", "-o",
                                             help="Output directory (created if needed).")],
        estimator: Annotated[str, typer.Option(
            "--estimator", help="hybrid (accelerometer force, momentum torque; default), "
            "momentum (needs velocity) or acceleration.")] = "hybrid",
        k_force: KForceOpt = "50",
        k_torque: KTorqueOpt = "30",
        torque_model: Annotated[str, typer.Option(
            "--torque-model", help="Control torque from rotor speeds (speed), speeds and "
            "rotor acceleration (speed-accel), or motor currents (current).")] = "speed",
        detector: Annotated[list[str] | None, typer.Option(
            "--detector", metavar="KEY=VALUE",
            help="Detector setting, repeatable: type (butter|bessel), order, cutoff (Hz), "
            "f_c (N, one or x,y,z), f_k (N), t_k (s), k_sigma, floor, noise_window (s), release, "
            "separation (s), load_ratio, load_lean (deg), landed_fraction, landed_time (s), "
            "landed_speed (m/s), landed_lean (deg), ground_onset, aero_speed (m/s), "
            "max_wind (m/s), touchdown_lookback (s), touchdown_height (m), settle (s). "
            "Thresholds not given come from the vehicle file's detector: section (wrenchid "
            "calibrate), else from this flight's noise.")] = None,
        topic: TopicOpt = None,
        frame: FrameOpt = "auto",
        start: Annotated[float | None, typer.Option(
            "--start", help="Window start (s from the log start).")] = None,
        end: Annotated[float | None, typer.Option(
            "--end", help="Window end (s from the log start).")] = None,
        rate: Annotated[float | None, typer.Option(
            "--rate", help="Grid rate (Hz); default: the IMU rate.")] = None,
        latency: Annotated[list[str] | None, typer.Option(
            "--latency", metavar="STREAM=SECONDS",
            help="Known delay of a stream's stamps (e.g. rotor_speed=0.002 for ESC telemetry "
            "stamped on receipt); repeatable.")] = None,
        strict: StrictOpt = False,
        no_drag: Annotated[bool, typer.Option(
            "--no-drag", help="Do not subtract the vehicle file's drag model (drag, "
            "rotor_drag) from the estimate before detection.")] = False,
        mcap: Annotated[bool, typer.Option(
            "--mcap/--no-mcap", help="Also write results.mcap (ROS 2 messages stamped with the "
            "log's clock, REP-103 frames) to open beside the log in Foxglove or PlotJuggler "
            "(default: on).")] = True,
    ) -> None:
        """Estimate the external wrench, detect collisions, loads, contacts, takeoff and
        landing, and locate the contacts on the hull and in the world."""
        from wrenchid.fileio import check_apart
        from wrenchid.outputs import write_replay
        from wrenchid.replay import ReplayOptions, run_replay
        from wrenchid.vehicle import load_vehicle

        check_apart(output, [log, vehicle], "out_dir")
        gains = estimator_gains(k_force, k_torque)
        opts = ReplayOptions(
            method=estimator, gains=gains, torque_model=torque_model,
            detector=parse_detector(detector), topics=tuple(topic or ()), frame=frame,
            start_s=start, end_s=end, rate_hz=rate, strict=strict,
            latency=parse_latency(latency), drag=not no_drag,
        )
        veh = load_vehicle(vehicle)
        result = run_replay(log, veh, opts)
        write_replay(result, output, mcap=mcap)
        for w in result.warnings:
            warn(w)
        echo(summary(result, output, mcap))
