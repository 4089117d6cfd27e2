"""``wrenchid simulate SCENARIO -o DIR``: run a scenario and write its log and ground truth."""

from __future__ import annotations

import re
import sys
import time
from dataclasses import replace
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from wrenchid.cli.common import echo, parse_numbers
from wrenchid.errors import ConfigError

if TYPE_CHECKING:
    from wrenchid.sim.output import Summary
    from wrenchid.sim.runner import Scenario, SimResult
    from wrenchid.vehicle import Vehicle

__all__ = ["parse_start_time", "register", "replayed_event", "simulate_command"]

_INT64_MAX = 2**63 - 1


def parse_start_time(text: str) -> int:
    """The stamp (ns since the Unix epoch, UTC) of ``--start-time``.

    Accepts integer nanoseconds (``1772366400000000000``) or an ISO 8601 date and time,
    ``2026-03-01T12:00:00Z``, with ``Z`` or a UTC offset (``+02:00``; converted to UTC), or
    none (taken as UTC), and up to microseconds (``12:00:00.25Z``); a date alone is its
    midnight UTC.

    Raises:
        ConfigError: anything else, or a time before 1970-01-01T00:00:00Z.
    """
    raw = text.strip()
    expected = ("--start-time: expected an ISO 8601 UTC time (e.g. 2026-03-01T12:00:00Z) or "
                "integer nanoseconds since 1970-01-01T00:00:00Z")
    if re.fullmatch(r"[+-]?\d+", raw):
        ns = int(raw)
    else:
        iso = raw[:-1] + "+00:00" if raw.endswith(("Z", "z")) else raw
        try:
            when = datetime.fromisoformat(iso)
        except ValueError:
            raise ConfigError(f"{expected}, got {text!r}") from None
        if when.tzinfo is None:
            when = when.replace(tzinfo=UTC)
        delta = when - datetime(1970, 1, 1, tzinfo=UTC)
        ns = (delta.days * 86_400 + delta.seconds) * 10**9 + delta.microseconds * 1000
    if ns < 0:
        raise ConfigError(f"--start-time: expected a time at or after 1970-01-01T00:00:00Z, "
                          f"got {text!r}")
    if ns > _INT64_MAX:
        raise ConfigError(f"--start-time: expected a time before 2262-04-11 (int64 "
                          f"nanoseconds), got {text!r}")
    return ns


def _iso(ns: int) -> str:
    """``2026-03-01T12:00:00.000000000Z`` for a stamp in ns."""
    sec, frac = divmod(ns, 10**9)
    when = datetime.fromtimestamp(sec, tz=UTC).strftime("%Y-%m-%dT%H:%M:%S")
    return f"{when}.{frac:09d}Z" if frac else f"{when}Z"

_HELP = """Simulate SCENARIO and write DIR/log.* (mcap, bag, ROS 2 bag or CSV), truth.parquet,
vehicle.yaml and scenario.json.

Scenarios: hover, wall (Fig. 12; --reaction, --speed, --force-limit), block (Fig. 18: a
polystyrene block, heavily filtered estimate; --reaction, --speed, --force-limit), collision (a
collision found by wrenchid replay, re-flown with another reaction; --from REPLAY_DIR, --event ID,
--reaction, --material, --normal, --force-limit, --vehicle), multi-collision (Fig. 20), load
(Fig. 17; --virtual-mass, --load-mass), wind-wall, takeoff-landing, ft-stand (Table IV on a F/T
sensor), excitation (identification flight), bounce (bouncing off a wall and hitting it again;
--speed), payload (a payload hung in hover from 3 s to 7 s; --load-mass, --attach), fast (dashes
at 4 m/s under drag; --speed). Any scenario: --rotor-efficiency (a weak rotor the controller
does not know of), --log commands (normalised motor commands, no rotor speeds).
Stamps count from --start-time (default 2017-12-14T00:00:00Z)."""


ScenarioArg = Annotated[str, typer.Argument(help="Scenario name (see above).")]
OutputOpt = Annotated[Path, typer.Option("--output", "-o", help="Output directory.")]
SimVehicleOpt = Annotated[
    Path | None,
    typer.Option("--vehicle", "-v", help="Vehicle file (default: the scenario's bundled "
                 "vehicle, Table III Hummingbird or Table IV hexacopter; for collision the "
                 "replay's)."),
]
SeedOpt = Annotated[int, typer.Option("--seed", help="Seed of every random draw.")]
FormatOpt = Annotated[
    str, typer.Option("--format", "-f", help="Log format: mcap, bag1, bag2 or csv.")
]
ReactionOpt = Annotated[
    str | None,
    typer.Option("--reaction", help="wall, block, collision: none (default), stop, bounce, "
                 "admittance or impedance."),
]
SpeedOpt = Annotated[
    float | None, typer.Option("--speed", help="wall, block: impact speed (m/s), default 1; "
                               "bounce: approach speed, 0.8; fast: dash speed, 4.")
]
ForceLimitOpt = Annotated[
    float | None,
    typer.Option("--force-limit", help="wall, block, collision: saturate the amplified force "
                 "of the admittance and impedance reflexes at this many N (default: none, "
                 "eqs. (43) and (44) as printed)."),
]
VirtualMassOpt = Annotated[
    float | None, typer.Option("--virtual-mass", help="load: M_v (kg), default 0.25.")
]
LoadMassOpt = Annotated[
    float | None, typer.Option("--load-mass", help="load: attached mass (kg), 0.1; "
                               "payload: 0.102 (1 N).")
]
AttachOpt = Annotated[
    str | None,
    typer.Option("--attach", help="payload: where it hangs, X,Y,Z (m, body FRD; default under "
                 "the body origin on the hull's bottom face), e.g. --attach=0.08,0.05,0.03."),
]
DurationOpt = Annotated[float | None, typer.Option("--duration", help="Simulated time (s).")]
RateOpt = Annotated[
    float | None,
    typer.Option("--rate", help="Loop, control and IMU rate (Hz); the other sensors' rates "
                 "must divide it. Default 1000 (500 for ft-stand, excitation)."),
]
FromOpt = Annotated[
    Path | None,
    typer.Option("--from", help="collision: a replay output directory (its run.json).",
                 show_default=False),
]
EventOpt = Annotated[
    int | None,
    typer.Option("--event", help="collision: the id of the replayed collision to re-fly "
                 "(default: the only one)."),
]
MaterialOpt = Annotated[
    str | None,
    typer.Option("--material", help="collision: polycarbonate (default) or polystyrene."),
]
NormalOpt = Annotated[
    str | None,
    typer.Option("--normal", help="collision: the obstacle's normal NX,NY,NZ (world NED, out "
                 "of the obstacle) instead of the isolated one, e.g. --normal=-1,0,0 for a "
                 "wall known to face -x."),
]
StartTimeOpt = Annotated[
    str | None,
    typer.Option("--start-time", help="Stamp of t = 0: ISO 8601 UTC (2026-03-01T12:00:00Z) "
                 "or integer nanoseconds since the epoch; default 2017-12-14T00:00:00Z."),
]
EfficiencyOpt = Annotated[
    str | None,
    typer.Option("--rotor-efficiency", help="Thrust factor of every true rotor, E1,...,EN "
                 "(e.g. 1,0.9,1,1: rotor 2 gives 10 % less thrust at the same speed, as a "
                 "chipped propeller); the controller keeps the vehicle file's. Any scenario."),
]
LogOpt = Annotated[
    str, typer.Option("--log", help="What the log holds of the rotors: speeds (measured and "
                      "commanded speeds, currents) or commands (normalised thrust commands "
                      "only, as a vehicle with PWM ESCs logs them).")
]
TruthOpt = Annotated[
    str,
    typer.Option("--truth", help="truth.parquet columns: full (default) or compact (state, "
                 "external wrench and its parts, contacts, planes, wind, reflex and detector "
                 "flags, float32: about an eighth of the size)."),
]

_SCENARIO_OPTIONS = (("reaction", "wall block collision"), ("speed", "wall block bounce fast"),
                     ("force_limit", "wall block collision"), ("virtual_mass", "load"),
                     ("load_mass", "load payload"), ("from", "collision"),
                     ("event", "collision"), ("material", "collision"), ("normal", "collision"),
                     ("attach", "payload"))
"""The scenario options and the scenarios they apply to."""


def register(app: typer.Typer) -> None:
    """Add the ``simulate`` command to the app."""
    app.command("simulate", help=_HELP)(simulate_command)


def simulate_command(
    scenario: ScenarioArg, output: OutputOpt, vehicle: SimVehicleOpt = None, seed: SeedOpt = 0,
    fmt: FormatOpt = "mcap", reaction: ReactionOpt = None, speed: SpeedOpt = None,
    force_limit: ForceLimitOpt = None, virtual_mass: VirtualMassOpt = None,
    load_mass: LoadMassOpt = None, duration: DurationOpt = None, rate: RateOpt = None,
    source: FromOpt = None, event: EventOpt = None, material: MaterialOpt = None,
    normal: NormalOpt = None, start_time: StartTimeOpt = None, truth: TruthOpt = "full",
    attach: AttachOpt = None,
    rotor_efficiency: EfficiencyOpt = None, log: LogOpt = "speeds",
) -> None:
    from wrenchid.sim.output import summarise, write_outputs
    from wrenchid.sim.runner import START_NS

    _check_choices(scenario, fmt, truth, output)
    start_ns = START_NS if start_time is None else parse_start_time(start_time)
    options = _scenario_options(scenario, {
        "reaction": reaction, "speed": speed, "force_limit": force_limit,
        "virtual_mass": virtual_mass, "load_mass": load_mass, "from": source, "event": event,
        "material": material, "normal": normal, "attach": attach})
    if rotor_efficiency is not None:
        options["rotor_efficiency"] = _factors(rotor_efficiency)
    options["log"] = log
    sc = _scenario(scenario, vehicle, source, event, duration, rate, options)
    if start_ns + round(sc.duration * 1e9) > _INT64_MAX:
        raise ConfigError(f"--start-time: expected a start whose last stamp fits in int64 "
                          f"nanoseconds (before 2262-04-11), got {start_time!r}")
    t0 = time.perf_counter()
    result = _run_with_progress(sc, seed, start_ns)
    elapsed = time.perf_counter() - t0
    compact = truth == "compact"
    paths = write_outputs(result, output, fmt, single_precision=compact, compact_truth=compact)
    echo("\n".join(_summary(sc, summarise(result), elapsed, seed, start_ns, paths)))


def _factors(text: str) -> list[float]:
    """``E1,...,EN`` as numbers; their count and range are the library's to check."""
    try:
        return [float(p.strip()) for p in text.split(",")]
    except ValueError:
        raise ConfigError(f"--rotor-efficiency: expected comma-separated numbers E1,...,EN "
                          f"(one per rotor), got {text!r}") from None


def _check_choices(scenario: str, fmt: str, truth: str, output: Path) -> None:
    """The scenario name, log format, truth kind and output directory, before any work."""
    from wrenchid.sim.scenarios import SCENARIOS
    from wrenchid.sim.writers import FORMATS

    if scenario not in SCENARIOS:
        raise ConfigError(f"scenario: expected one of {', '.join(SCENARIOS)}, "
                          f"got {scenario!r}")
    if fmt not in FORMATS:
        raise ConfigError(f"--format: expected one of {', '.join(FORMATS)}, got {fmt!r}")
    if truth not in ("full", "compact"):
        raise ConfigError(f"--truth: expected full or compact, got {truth!r}")
    if output.exists() and not output.is_dir():
        raise ConfigError(f"{output}: expected an output directory, got an existing file")


def _scenario_options(scenario: str, given: dict[str, Any]) -> dict[str, Any]:
    """The given scenario options as keywords of ``build`` (``from`` and ``event`` are read
    separately), refusing those that do not apply to the scenario."""
    options: dict[str, Any] = {}
    for name, allowed in _SCENARIO_OPTIONS:
        value = given[name]
        if value is None:
            continue
        if scenario not in allowed.split():
            flag = "--" + name.replace("_", "-")
            names = allowed.split()
            which = ", ".join(names[:-1]) + " and " + names[-1] if len(names) > 1 \
                else names[0]
            noun = "scenarios" if len(names) > 1 else "scenario"
            raise ConfigError(f"{flag}: applies to the {which} {noun}, not {scenario}")
        if name in ("normal", "attach"):
            options[name] = tuple(parse_numbers(str(value), f"--{name}", (3,), what="X,Y,Z"))
        elif name not in ("from", "event"):
            options[name] = value
    return options


def _scenario(scenario: str, vehicle: Path | None, source: Path | None, event: int | None,
              duration: float | None, rate: float | None, options: dict[str, Any]) -> Scenario:
    """The scenario to run: its vehicle (the given file, for a collision the replay's), the
    replayed event of a collision, and the rate."""
    from wrenchid.sim.scenarios import build
    from wrenchid.vehicle import load_vehicle

    v = load_vehicle(vehicle) if vehicle is not None else None
    if scenario == "collision":
        if source is None:
            raise ConfigError("collision: expected --from REPLAY_DIR, the output of "
                              "wrenchid replay whose collision is to be re-flown")
        where, ev, logged = replayed_event(source, event, with_vehicle=v is None)
        options["event"] = ev
        options["where"] = where
        if v is None:
            v = logged
    sc = build(scenario, v, duration=duration, **options)
    if rate is not None:
        if not 10.0 <= rate <= 20000.0:
            raise ConfigError(f"--rate: expected a rate from 10 to 20000 Hz, got {rate:g}")
        sc = replace(sc, rate_hz=float(rate))
    return sc


def _summary(sc: Scenario, s: Summary, elapsed: float, seed: int, start_ns: int,
             paths: dict[str, Path]) -> list[str]:
    """The lines the command prints: what was simulated, how fast, what happened, the files."""
    lines = [
        f"scenario:    {s.scenario} ({sc.description})",
        f"vehicle:     {s.vehicle}",
        f"simulated:   {s.duration:.2f} s in {elapsed:.2f} s "
        f"({s.duration / max(elapsed, 1e-9):.1f}x real time), seed {seed}",
        f"start:       {_iso(start_ns)} ({start_ns} ns)",
        f"collisions:  {s.collisions} (peak contact force {s.peak_contact_force:.1f} N), "
        f"online CD triggers: {s.detections}",
        f"reflexes:    {', '.join(s.reflexes)}",
        f"on floor:    {s.landed_time:.2f} s",
    ]
    flipped = sc.metadata.get("k_q1_sign_flipped") or []
    if flipped:
        lines.append(f"note:        motor model (8) of {', '.join(flipped)}: K_q1 used with "
                     "the opposite sign (the given one cannot turn the propellers at "
                     "speed_max); see vehicle.yaml")
    if s.motor_current_saturated:
        lines.append(f"warning:     motor model (8) saturated in "
                     f"{s.motor_current_saturated} samples")
    lines.append("files:")
    for key in ("log", "truth", "vehicle", "scenario"):
        p = paths[key]
        lines.append(f"  {key:9s} {p}  ({_size(p) / 1e6:.2f} MB)")
    return lines


def replayed_event(directory: Path, event_id: int | None, with_vehicle: bool = True,
                   ) -> tuple[str, dict[str, Any], Vehicle | None]:
    """A collision of a replay output directory, to re-fly: (label, event, vehicle).

    Reads ``run.json``; the event is ``event_id``, or the only collision. The vehicle is the
    one the replay used (None when ``with_vehicle`` is False: another is given).

    Raises:
        ConfigError: no run.json, an unknown event id, an event that is not a collision or
            lacks what a re-flight needs, several collisions and no ``event_id``, or (with
            ``with_vehicle``) a run.json without a usable vehicle.
    """
    from wrenchid.errors import VehicleError
    from wrenchid.outputs import RunRecord

    run_path = directory / "run.json"
    if not run_path.is_file():
        raise ConfigError(f"--from {directory}: expected a replay output directory with a "
                          "run.json (wrenchid replay LOG -o DIR)")
    run = RunRecord.read(run_path)
    events = run.events
    if event_id is None:
        cands = [e for e in events if e.kind == "collision"]
        if not cands:
            kinds = sorted({e.kind for e in events})
            raise ConfigError(f"{run_path}: the replay found no collision to re-fly (its "
                              f"events: {', '.join(kinds) or 'none'})")
        if len(cands) > 1:
            ids = ", ".join(str(e.id) for e in cands)
            raise ConfigError(f"{run_path}: expected one collision to re-fly, found "
                              f"{len(cands)} (ids: {ids}); choose one with --event ID")
        ev = cands[0]
        label = f"event {ev.id}"
    else:
        found = run.event(event_id)
        if found is None:
            ids = ", ".join(str(e.id) for e in events)
            raise ConfigError(f"{run_path}: --event {event_id}: no such event (ids: "
                              f"{ids or 'none'})")
        ev = found
        label = f"--event {event_id}"
        if ev.kind != "collision":
            raise ConfigError(f"{run_path}: {label}: expected a collision, got a "
                              f"{ev.kind} event")
    if ev.onset is None or ev.isolation is None:
        raise ConfigError(f"{run_path}: {label}: the replay has no onset state or no isolated "
                          "plane for it (a log without position, or a replay by an older "
                          "wrenchid)")
    vehicle = None
    if with_vehicle:
        if run.vehicle is None:
            raise ConfigError(f"{run_path}: vehicle: missing; give the vehicle with --vehicle")
        try:
            vehicle = run.vehicle.model(f"{run_path}: vehicle")
        except VehicleError as err:
            raise ConfigError(f"{err} (or give the vehicle with --vehicle)") from None
    return f"{run_path} event {ev.id}", ev.to_dict(), vehicle


def _run_with_progress(sc: Scenario, seed: int, start_ns: int) -> SimResult:
    """Run the scenario, with a progress bar on an interactive terminal."""
    from wrenchid.sim.runner import simulate

    if not sys.stderr.isatty():
        return simulate(sc, seed=seed, start_ns=start_ns)
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    with Progress(TextColumn("simulating {task.description}"), BarColumn(),
                  TextColumn("{task.completed:.1f}/{task.total:.1f} s"), TimeRemainingColumn(),
                  transient=True) as bar:
        task = bar.add_task(sc.name, total=sc.duration)
        return simulate(sc, seed=seed, start_ns=start_ns,
                        progress=lambda t: bar.update(task, completed=t))


def _size(p: Path) -> int:
    if p.is_dir():
        return sum(f.stat().st_size for f in p.rglob("*") if f.is_file())
    return p.stat().st_size
