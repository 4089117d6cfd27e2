"""``wrenchid batch LOGS... --vehicle V.yaml -o DIR``: replay many logs, skip unchanged ones,
and write the fleet table."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from wrenchid.cli.common import (
    FrameOpt,
    KForceOpt,
    KTorqueOpt,
    StrictOpt,
    TopicOpt,
    TorqueModelOpt,
    echo,
    warn,
)
from wrenchid.cli.replay_cmd import estimator_gains, parse_detector, parse_latency

if TYPE_CHECKING:
    import pandas as pd

    from wrenchid.batch.runner import BatchResult
    from wrenchid.outputs import FleetViews

__all__ = ["fleet_lines", "register", "summary"]

_HELP = """Replay many flight logs: every log of LOGS (files, directories searched recursively,
or glob patterns such as 'flights/**/*.mcap') goes through the estimator, the collision
detector and isolation like `wrenchid replay`, into DIR/<log name>/. DIR/fleet.parquet gets one
row per log (vehicle, start time, duration, collisions, contacts, peak force, free-flight bias,
the thrust coefficient from hover), DIR/failures.csv the logs that could not be replayed.
Re-running skips the logs whose content, vehicle file and options are unchanged.

--vehicle is a vehicle file, or a mapping file of 'pattern: vehicle.yaml' entries (first match
wins; see docs/batch.md). Runs on a local process pool (--jobs, default: the core count) or,
with --scheduler tcp://HOST:PORT, on a Dask distributed cluster."""


def _fmt(x: Any, spec: str) -> str:
    """``x`` formatted with ``spec`` (e.g. ``8.2f``); a dash of the same width when missing."""
    width = int(spec.split(".")[0] or 0)
    try:
        v = float(x)
    except (TypeError, ValueError):
        v = math.nan
    return format(v, spec) if math.isfinite(v) else "–".rjust(width)


def fleet_lines(fleet: pd.DataFrame, views: FleetViews | None = None) -> list[str]:
    """The per-vehicle summary, trends and outliers as text lines (``views``: those written
    with the fleet table; computed from ``fleet`` when not given)."""
    from wrenchid.batch.fleet import OUTLIER_METRICS, fleet_views

    if not len(fleet):
        return ["fleet:      no log was replayed"]
    fv = views if views is not None else fleet_views(fleet)
    per = fv.vehicles
    width = max(7, *(len(v) for v in per["vehicle"]))
    head = (f"  {'vehicle':<{width}} {'logs':>5} {'flight h':>9} {'coll.':>6} {'cont.':>6} "
            f"{'coll./h':>8} {'peak N':>8} {'bias N':>7} {'k_T ratio':>9} {'last':>7}")
    lines = ["fleet:", head]
    for _, r in per.iterrows():
        lines.append(
            f"  {r['vehicle']:<{width}} {r['logs']:>5d} {_fmt(r['flight_hours'], '9.3f')} "
            f"{r['collisions']:>6d} {r['contacts']:>6d} {_fmt(r['collisions_per_h'], '8.2f')} "
            f"{_fmt(r['peak_force_n'], '8.2f')} {_fmt(r['bias_force_n'], '7.3f')} "
            f"{_fmt(r['kt_ratio'], '9.4f')} {_fmt(r['kt_ratio_last'], '7.4f')}")
    tr = fv.trends
    drifts = tr[tr["t"].abs() > 3.0]
    for _, r in drifts.iterrows():
        label = OUTLIER_METRICS.get(str(r["metric"]), str(r["metric"]))
        lines.append(f"trend:      {r['vehicle']}: {label} {r['slope_per_day']:+.4g}/day "
                     f"(± {r['slope_se']:.2g}, {r['change']:+.4g} over "
                     f"{r['span_days']:.1f} days, {r['logs']} logs)")
    rates = fv.rates
    for _, r in rates[rates["p"] < 0.01].iterrows():
        lines.append(f"collisions: {r['vehicle']} collides {r['ratio']:.1f}x as often as the "
                     f"rest of the fleet ({r['rate_per_h']:.2f}/h, p = {r['p']:.2g})")
    out = fv.outliers
    for _, r in out.head(10).iterrows():
        label = OUTLIER_METRICS.get(str(r["metric"]), str(r["metric"]))
        lines.append(f"outlier:    {r['vehicle']} {r['name']}: {label} {r['value']:.4g} "
                     f"(vehicle median {r['median']:.4g}, z = {r['z']:+.1f})")
    if len(out) > 10:
        lines.append(f"outlier:    ... and {len(out) - 10} more (see the report)")
    return lines


def summary(result: BatchResult) -> str:
    """The text printed after a batch."""
    n = len(result.logs)
    replayed = len(result.replayed)
    ok_now = sum(1 for o in result.replayed if o.ok)
    lines = [
        f"logs:       {n} ({replayed} replayed: {ok_now} ok, {replayed - ok_now} failed; "
        f"{len(result.skipped)} skipped as unchanged)",
        f"workers:    {result.workers}",
    ]
    secs = result.seconds
    if replayed:
        lines.append(f"time:       {secs:.1f} s, {replayed / secs * 60.0:.1f} logs/min, "
                     f"{result.bytes_replayed / 1e6 / secs:.1f} MB/s of logs")
    else:
        lines.append(f"time:       {secs:.2f} s (nothing to replay)")
    lines.append(f"in fleet:   {result.n_ok} logs; failed: {result.n_failed}")
    lines.extend(fleet_lines(result.fleet, result.views))
    lines.append("wrote:      " + ", ".join(str(p) for p in result.written))
    return "\n".join(lines)


def _with_progress(run: Any) -> BatchResult:
    """Run the batch with a progress bar on an interactive terminal."""
    if not sys.stderr.isatty():
        result: BatchResult = run(None)
        return result
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeRemainingColumn,
    )

    with Progress(TextColumn("replaying"), BarColumn(), MofNCompleteColumn(),
                  TextColumn("{task.description}"), TimeRemainingColumn(),
                  console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task("", total=None)

        def progress(done: int, total: int, outcome: Any) -> None:
            bar.update(task, completed=done, total=total,
                       description=("" if outcome.ok else "failed: ") + outcome.name)

        done: BatchResult = run(progress)
    return done


def register(app: typer.Typer) -> None:
    """Add the ``batch`` command."""

    @app.command("batch", help=_HELP)
    def batch(
        logs: Annotated[list[str], typer.Argument(
            help="Logs, directories (searched recursively) or glob patterns.",
            show_default=False)],
        vehicle: Annotated[Path, typer.Option(
            "--vehicle", "-v", help="Vehicle file, or a mapping file of 'pattern: "
            "vehicle.yaml' entries.")],
        output: Annotated[Path, typer.Option(
            "--output", "-o", help="Batch directory (created if needed).")],
        jobs: Annotated[int | None, typer.Option(
            "--jobs", "-j", help="Local worker processes (default: the core count).")] = None,
        scheduler: Annotated[str | None, typer.Option(
            "--scheduler", metavar="tcp://HOST:PORT",
            help="Run on this Dask distributed scheduler instead of the local pool.")] = None,
        include: Annotated[list[str] | None, typer.Option(
            "--include", metavar="PATTERN",
            help="File-name pattern picked up when searching directories, repeatable "
            "(default: *.mcap *.bag *.ulg *.ulog; ROS 2 bag and CSV folders always).")] = None,
        force: Annotated[bool, typer.Option(
            "--force", help="Replay every log, even the unchanged ones.")] = False,
        estimator: Annotated[str, typer.Option(
            "--estimator", help="hybrid (default), momentum or acceleration.")] = "hybrid",
        k_force: KForceOpt = "50",
        k_torque: KTorqueOpt = "30",
        torque_model: TorqueModelOpt = "speed",
        detector: Annotated[list[str] | None, typer.Option(
            "--detector", metavar="KEY=VALUE",
            help="Detector setting, repeatable (the keys of `wrenchid replay`).")] = None,
        topic: TopicOpt = None,
        frame: FrameOpt = "auto",
        rate: Annotated[float | None, typer.Option(
            "--rate", help="Grid rate (Hz); default: each log's IMU rate.")] = None,
        latency: Annotated[list[str] | None, typer.Option(
            "--latency", metavar="STREAM=SECONDS",
            help="Known delay of a stream's stamps, repeatable (as for `wrenchid replay`).")
        ] = None,
        strict: StrictOpt = False,
    ) -> None:
        from wrenchid.batch.inputs import DEFAULT_INCLUDE
        from wrenchid.batch.runner import run_batch
        from wrenchid.replay import ReplayOptions

        gains = estimator_gains(k_force, k_torque)
        opts = ReplayOptions(method=estimator, gains=gains, torque_model=torque_model,
                             detector=parse_detector(detector), topics=tuple(topic or ()),
                             frame=frame, rate_hz=rate, strict=strict,
                             latency=parse_latency(latency))
        patterns = tuple(include) if include else DEFAULT_INCLUDE
        result = _with_progress(lambda progress: run_batch(
            logs, vehicle, output, opts, jobs=jobs, scheduler=scheduler, force=force,
            include=patterns, progress=progress))
        for w in result.warnings:
            warn(w)
        failed = [o for o in result.replayed if not o.ok]
        for o in failed[:10]:
            warn(f"{o.name}: {o.error}: {o.message}")
        if len(failed) > 10:
            warn(f"... and {len(failed) - 10} more failures in {output / 'failures.csv'}")
        echo(summary(result))
