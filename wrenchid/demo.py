"""``wrenchid demo``: the main job on the bundled data, from logs to one report.

The steps, each calling the library directly:

1. identify (stand): the Table IV hexacopter on a force-torque sensor → k_T, k_Q, I_r per
   coaxial group, C_T, C_Q, K_q0, K_q1 (Figs. 14, 15);
2. identify (flight): an excitation flight of the same vehicle, with the propulsion model of
   step 1 → inertia and CoG (Table IV);
3. replay: the multi-collision flight (Fig. 20) and the gusty-wind flight with a wall hit →
   external wrench, collisions, contact points and planes, checked against the simulator's
   truth stored next to each log;
4. iss: the paper's Appendix gains → P, N, Q, the SDP optimum, γ, the L2 gain;
5. report: one HTML file of all of it.

The bundled data live in the repository's ``datasets/`` folder: one directory per simulated
log, each holding the log (``log.mcap``), ``truth.parquet``, ``vehicle.yaml`` (the vehicle file
of the run, which the demo uses as the user's vehicle file) and ``scenario.json`` (which says
what the log is), plus ``datasets/gains/appendix.yaml``. :func:`find_datasets` locates the
folder from the package, so the demo runs from any working directory.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from wrenchid.errors import ConfigError, DataError
from wrenchid.fileio import Transaction
from wrenchid.identify.api import identify
from wrenchid.iss import check_iss, load_gains
from wrenchid.outputs import ReplayOutputs
from wrenchid.replay import run_replay
from wrenchid.report import write_report
from wrenchid.vehicle import load_vehicle

__all__ = [
    "DEFAULT_OUTPUT",
    "ROLES",
    "DemoInputs",
    "DemoResult",
    "DemoStep",
    "find_datasets",
    "format_summary",
    "locate_inputs",
    "run_demo",
]

DEFAULT_OUTPUT = Path("reports") / "demo"
"""Where ``wrenchid demo`` writes when no ``output`` is given (relative to the working
directory)."""

ROLES: Mapping[str, tuple[str, ...]] = {
    "stand": ("ft-stand",),
    "flight": ("excitation",),
    "collisions": ("multi-collision",),
    "wind": ("wind-wall",),
}
"""Demo role → the simulator scenarios (``scenario.json``) that can fill it."""

_LOG_NAMES = ("log.mcap", "log.bag", "log", "log.csv", "log.ulg")

REPLAYS: tuple[tuple[str, str], ...] = (("collisions", "replay_multi_collision"),
                                        ("wind", "replay_wind"))
"""The replayed roles and their output folders."""

Progress = Callable[[str, int, int], None]


def _package_root() -> Path:
    return Path(__file__).resolve().parents[1]


def find_datasets(explicit: str | os.PathLike[str] | None = None) -> Path:
    """The bundled ``datasets/`` folder (or ``explicit``), checked to exist.

    Raises:
        DataError: the folder is missing (an installed package without the repository).
    """
    if explicit is not None:
        d = Path(explicit)
        if not d.is_dir():
            raise DataError(f"{d}: no such datasets directory")
        return d
    d = _package_root() / "datasets"
    if not d.is_dir():
        raise DataError(
            f"{d}: the bundled datasets are missing; the demo needs the repository's datasets/ "
            "folder next to the wrenchid package (run it from a clone of the repository, or "
            "name the folder with `datasets`)", param="datasets")
    # inside the working directory, name the inputs relative to it, so that the provenance of
    # a report made in a clone (the committed example among them) holds no machine's paths
    try:
        return d.relative_to(Path.cwd().resolve())
    except ValueError:
        return d


@dataclass(frozen=True)
class DemoInputs:
    """The bundled inputs of the demo.

    Attributes:
        datasets: the datasets folder.
        logs: role → (log path, vehicle file) for ``stand``, ``flight``, ``collisions``,
            ``wind``.
        gains: the ISS gains file.
    """

    datasets: Path
    logs: Mapping[str, tuple[Path, Path]]
    gains: Path


def _log_in(d: Path) -> Path | None:
    for name in _LOG_NAMES:
        p = d / name
        if p.exists():
            return p
    return None


def _scenario_of(d: Path) -> str | None:
    p = d / "scenario.json"
    if not p.is_file():
        return None
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise DataError(f"{p}: unreadable scenario file ({err})") from err
    name = data.get("scenario") if isinstance(data, dict) else None
    return str(name) if name else None


def locate_inputs(datasets: Path) -> DemoInputs:
    """Find the log of each demo role in ``datasets`` by the scenario its ``scenario.json`` names.

    Raises:
        DataError: a role without a log, a log without its vehicle file, no gains file.
    """
    found: dict[str, tuple[Path, Path]] = {}
    dirs = sorted(p for p in datasets.iterdir() if p.is_dir())
    for d in dirs:
        scenario = _scenario_of(d)
        if scenario is None:
            continue
        for role, names in ROLES.items():
            if scenario in names and role not in found:
                log = _log_in(d)
                if log is None:
                    raise DataError(f"{d}: scenario {scenario} but no log file (expected one "
                                    f"of {', '.join(_LOG_NAMES)})")
                vehicle = d / "vehicle.yaml"
                if not vehicle.is_file():
                    raise DataError(f"{d}: no vehicle.yaml next to {log.name}")
                found[role] = (log, vehicle)
    missing = [r for r in ROLES if r not in found]
    if missing:
        want = "; ".join(f"{r}: scenario {' or '.join(ROLES[r])}" for r in missing)
        raise DataError(f"{datasets}: the bundled data lack {', '.join(missing)} ({want}); "
                        "each needs a directory with log.mcap, vehicle.yaml and scenario.json "
                        "as wrenchid simulate writes them")
    gains = datasets / "gains" / "appendix.yaml"
    if not gains.is_file():
        raise DataError(f"{gains}: the Appendix gains file is missing")
    return DemoInputs(datasets, found, gains)


@dataclass
class DemoStep:
    """One step of the demo: what ran, on what, how long, and its key results."""

    name: str
    inputs: str
    output: Path
    seconds: float
    lines: list[str] = field(default_factory=list)


@dataclass
class DemoResult:
    """The demo's outputs: the report and the steps."""

    report: Path
    steps: list[DemoStep]
    seconds: float


def _rel(path: Path, base: Path) -> str:
    try:
        return str(path.resolve().relative_to(base.resolve()))
    except ValueError:
        return str(path)


def _truth_propulsion(vehicle_file: Path) -> dict[str, dict[str, float]]:
    v = load_vehicle(vehicle_file)
    out: dict[str, dict[str, float]] = {}
    for g, p in v.propulsion.items():
        out[g] = {k: float(getattr(p, k)) for k in ("k_t", "k_q", "i_r", "k_q0", "k_q1")
                  if getattr(p, k, None) is not None}
    return out


def _pct(value: float, truth: float | None) -> str:
    if truth is None or truth == 0 or not math.isfinite(value):
        return ""
    return f" ({100 * (value - truth) / abs(truth):+.2f} %)"


def _stand_lines(result: Any, truth_file: Path) -> list[str]:
    truth = _truth_propulsion(truth_file)
    lines = []
    by_key = {p.key: p for p in result.parameters}
    groups = sorted({k.split(".")[1] for k in by_key if k.startswith("propulsion.")},
                    key=lambda g: list(truth).index(g) if g in truth else 99)
    for k, label in (("c_t", "C_t"), ("c_q", "C_q"), ("i_r", "I_r"), ("k_q0", "K_q0"),
                     ("k_q1", "K_q1")):
        parts = []
        for g in groups:
            p = by_key.get(f"propulsion.{g}.{k}")
            if p is None:
                continue
            t_val = None
            if k in ("k_t", "k_q", "i_r", "k_q0", "k_q1"):
                t_val = truth.get(g, {}).get(k)
            elif p.derived_from is not None:
                base = by_key.get(p.derived_from)
                t_base = truth.get(g, {}).get(p.derived_from.split(".")[-1])
                if base is not None and t_base is not None and base.value != 0:
                    t_val = t_base * p.value / base.value
            parts.append(f"{g} {p.value:.5g}{_pct(p.value, t_val)}")
        if parts:
            lines.append(f"{label}: " + ", ".join(parts))
    return lines


def _flight_lines(result: Any, truth_file: Path) -> list[str]:
    v = load_vehicle(truth_file)
    idx = {"xx": (0, 0), "yy": (1, 1), "zz": (2, 2), "xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}
    inertia, cog = [], []
    for p in result.parameters:
        head, _, tail = p.key.partition(".")
        if head == "inertia" and tail in idx:
            a, b = idx[tail]
            inertia.append(f"{tail} {p.value:.4g}{_pct(p.value, float(v.inertia[a, b]))}")
        elif head == "cog" and tail in "xyz":
            t = float(v.cog["xyz".index(tail)])
            cog.append(f"{tail} {1e3 * p.value:+.3f} mm (truth {1e3 * t:+.3f})")
    out = []
    if inertia:
        out.append("inertia (kg·m²): " + ", ".join(inertia))
    if cog:
        out.append("CoG: " + ", ".join(cog))
    return out


def _replay_lines(result: Any) -> list[str]:
    det = result.detection
    kinds: dict[str, int] = {}
    for e in det.events:
        kinds[e.kind] = kinds.get(e.kind, 0) + 1
    peak = max((e.peak_force for e in det.events if e.kind in ("collision", "contact")),
               default=float("nan"))
    lines = [", ".join(f"{n} {k}" for k, n in sorted(kinds.items())) or "no events"]
    if math.isfinite(peak):
        lines[0] += f"; largest collision/contact force {peak:.3g} N"
    b = result.bias
    if b.n_samples:
        lines.append("free-flight bias |mean f̂_e| "
                     f"{float((b.mean[:3] ** 2).sum() ** 0.5):.3g} N over {b.duration_s:.1f} s")
    return lines


def _iss_lines(result: Any) -> list[str]:
    verdict = "locally ISS" if result.feasible else "not provably ISS"
    hand = result.hand_picked
    lines = [verdict]
    if hand is not None:
        eig = ", ".join(f"{x:.4g}" for x in sorted(hand.eig_q.tolist(), reverse=True))
        lines.append(f"eig(Q) at c1 = {hand.c1:g}, c2 = {hand.c2:g}: {eig}")
    lines.append(f"SDP max λmin(Q) {float(result.lmi.point.eig_q[0]):.4g}; min γ "
                 f"{result.gamma_optimum.gamma:.4g}; L2 gain {result.linear.l2_gain.gain:.4g}")
    return lines


def _say(progress: Callable[[str], None] | None, name: str, what: str) -> float:
    """Announce a step; its start time."""
    if progress is not None:
        progress(f"{name}: {what}")
    return time.perf_counter()


def _identify_steps(tx: Transaction, out: Path, inputs: DemoInputs, base: Path,
                    progress: Callable[[str], None] | None) -> list[DemoStep]:
    """Steps 1 and 2: the stand, then the flight with the stand's propulsion model."""
    stand_log, stand_vehicle = inputs.logs["stand"]
    t0 = _say(progress, "identify (stand)", _rel(stand_log, base))
    res_stand = identify([stand_log], load_vehicle(stand_vehicle))
    d_stand = tx.reserve_dir(out / "identify_stand")
    res_stand.write_report_data(d_stand)
    res_stand.save(d_stand / "params.yaml")
    steps = [DemoStep("identify (stand)", _rel(stand_log, base), out / "identify_stand",
                      time.perf_counter() - t0, _stand_lines(res_stand, stand_vehicle))]

    flight_log, flight_vehicle = inputs.logs["flight"]
    t0 = _say(progress, "identify (flight)", _rel(flight_log, base))
    prior = load_vehicle(flight_vehicle)
    stand_v = res_stand.vehicle
    for g in prior.propulsion:
        if g in stand_v.propulsion:
            p = stand_v.propulsion[g]
            prior = prior.with_propulsion(g, k_t=p.k_t, k_q=p.k_q, i_r=p.i_r)
    res_flight = identify([flight_log], prior)
    d_flight = tx.reserve_dir(out / "identify_flight")
    res_flight.write_report_data(d_flight)
    res_flight.save(d_flight / "params.yaml")
    steps.append(DemoStep("identify (flight)", _rel(flight_log, base), out / "identify_flight",
                          time.perf_counter() - t0, _flight_lines(res_flight, flight_vehicle)))
    return steps


def _replay_steps(tx: Transaction, out: Path, inputs: DemoInputs, base: Path,
                  progress: Callable[[str], None] | None) -> list[DemoStep]:
    """Step 3: the multi-collision and the wind flights."""
    steps = []
    for role, dirname in REPLAYS:
        log, vfile = inputs.logs[role]
        t0 = _say(progress, "replay", _rel(log, base))
        result = run_replay(log, load_vehicle(vfile))
        # the inputs are recorded relative to where the folder ends up
        outputs = ReplayOutputs.from_result(result, out / dirname)
        with Transaction() as inner:
            outputs.write(inner, tx.reserve_dir(out / dirname))
        steps.append(DemoStep("replay", _rel(log, base), out / dirname,
                              time.perf_counter() - t0, _replay_lines(result)))
    return steps


def _iss_step(tx: Transaction, out: Path, inputs: DemoInputs, base: Path,
              progress: Callable[[str], None] | None) -> DemoStep:
    """Step 4: the ISS check of the Appendix gains."""
    t0 = _say(progress, "iss", _rel(inputs.gains, base))
    iss = check_iss(load_gains(inputs.gains), None, None, 0.5, None, sweeps=True)
    iss.write(tx.reserve_dir(out / "iss"))
    return DemoStep("iss", _rel(inputs.gains, base), out / "iss", time.perf_counter() - t0,
                    _iss_lines(iss))


def run_demo(
    output: str | os.PathLike[str] = DEFAULT_OUTPUT,
    datasets: str | os.PathLike[str] | None = None,
    progress: Callable[[str], None] | None = None,
    report_progress: Progress | None = None,
) -> DemoResult:
    """Run every step on the bundled data and write the report into ``output``.

    Steps 1-4 write into temporary folders that replace their old outputs in one transaction
    once every step has succeeded, so a failure never leaves old and new results mixed; the
    report of step 5 is drawn from the published folders.

    Args:
        output: directory for the step outputs and ``report.html`` (created).
        datasets: the datasets folder (default: the repository's ``datasets/``).
        progress: called with a short message when a step starts.
        report_progress: progress callback of the report step (figures drawn).

    Raises:
        DataError: bundled data missing or unusable. ConfigError: ``output`` is a file.
    """
    out = Path(output)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"`output` {out}: expected a directory, got an existing file",
                          param="output")
    inputs = locate_inputs(find_datasets(datasets))
    base = inputs.datasets.parent
    t_all = time.perf_counter()
    with Transaction() as tx:
        steps = _identify_steps(tx, out, inputs, base, progress)
        steps += _replay_steps(tx, out, inputs, base, progress)
        steps.append(_iss_step(tx, out, inputs, base, progress))

    # 5. the report
    t0 = _say(progress, "report", str(out / "report.html"))
    report = write_report([s.output for s in steps], out / "report.html",
                          title="wrenchid demo: the bundled datasets", progress=report_progress)
    size = report.stat().st_size
    steps.append(DemoStep("report", "the five results above", report,
                          time.perf_counter() - t0, [f"{size / 1e6:.2f} MB, self-contained"]))
    return DemoResult(report, steps, time.perf_counter() - t_all)


def format_summary(result: DemoResult) -> str:
    """The one-screen summary printed by ``wrenchid demo``."""
    lines = []
    for s in result.steps:
        lines.append(f"{s.name:<18} {s.inputs:<34} {s.seconds:6.1f} s")
        lines.extend(f"{'':<21}{x}" for x in s.lines)
    lines.append(f"{'total':<18} {'':<34} {result.seconds:6.1f} s")
    lines.append(f"report: {result.report}")
    return "\n".join(lines)
