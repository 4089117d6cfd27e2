"""The output directory of ``wrenchid replay``: ``estimate.parquet``, ``events.csv`` and
``run.json`` and, unless turned off, ``results.mcap``, built from a
:class:`~wrenchid.replay.ReplayResult`, written together in one
:class:`~wrenchid.fileio.Transaction` (all of them or none); the three tables are read back
together (``results.mcap`` is for viewers: :func:`~wrenchid.outputs.results_mcap.read_results_mcap`
reads its summary).

>>> result = run_replay(log, vehicle)                   # doctest: +SKIP
>>> write_replay(result, "out")                         # doctest: +SKIP
>>> ReplayOutputs.read("out").run.thresholds.f_k        # doctest: +SKIP
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from wrenchid import __version__
from wrenchid.digest import file_sha256
from wrenchid.errors import ConfigError
from wrenchid.fileio import Transaction
from wrenchid.outputs.results_mcap import RESULTS_MCAP, ResultsMcap
from wrenchid.outputs.run import (
    EVENT_KINDS,
    ControlRecord,
    EventRecord,
    GridRecord,
    InputRecord,
    OnsetRecord,
    OptionsRecord,
    RunInputs,
    RunRecord,
    StreamRecord,
    ThresholdsRecord,
    VehicleRecord,
)
from wrenchid.outputs.tables import EstimateMeta, EstimateTable, EventsTable
from wrenchid.replay import ReplayResult, onset_state

__all__ = [
    "PACKAGES",
    "REPLAY_FILES",
    "RESULTS_MCAP",
    "ReplayOutputs",
    "check_out_dir",
    "estimate_table",
    "events_table",
    "package_versions",
    "run_record",
    "write_replay",
]

REPLAY_FILES: tuple[str, ...] = ("estimate.parquet", "events.csv", "run.json")
"""The tables of a replay output directory, in the order they are written (``results.mcap``,
:data:`RESULTS_MCAP`, follows them when it is written)."""

PACKAGES: tuple[str, ...] = ("numpy", "scipy", "pandas", "pyarrow", "mcap", "mcap-ros2-support",
                             "rosbags", "pyulog")
"""The packages whose versions ``run.json`` records besides wrenchid's."""

_FRAMES = "body FRD about the body origin; t_ns absolute (ns)"
_UNITS = {"t": "s", "t_ns": "ns", "fe": "N", "me": "N·m", "hp": "N"}


def package_versions() -> dict[str, str | None]:
    """wrenchid's version and those of :data:`PACKAGES` (None: not installed)."""
    out: dict[str, str | None] = {"wrenchid": __version__}
    for name in PACKAGES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def _relative(path: Path, out: Path | None) -> str | None:
    """The input from the output directory, so that a tree of results and logs moved together
    still finds its inputs; None across drives."""
    if out is None:
        return None
    try:
        return os.path.relpath(path.resolve(), out.resolve())
    except ValueError:
        return None


def _size(path: Path) -> int:
    if path.is_dir():
        return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())
    return path.stat().st_size


def run_record(result: ReplayResult, out: Path | None = None) -> RunRecord:
    """The ``run.json`` of a replay written into ``out`` (relative paths from there)."""
    fl, det, veh = result.flight, result.detection, result.vehicle
    log = InputRecord(str(result.log.resolve()), result.log_sha256 or file_sha256(result.log),
                      _relative(result.log, out), result.log_format, _size(result.log))
    vehicle_file = None
    if veh.source is not None and Path(veh.source).is_file():
        src = Path(veh.source)
        vehicle_file = InputRecord(str(src.resolve()), file_sha256(src), _relative(src, out))
    contacts = result.isolation.by_event()
    events = []
    for ev in det.events:
        onset = onset_state(fl, ev.t_start)
        events.append(EventRecord(
            ev.id, ev.kind, ev.t_start, ev.t_end, ev.t_detect, ev.peak_force,
            contacts.get(ev.id),
            OnsetRecord(*(np.asarray(onset[k], dtype=float) if k in onset else None
                          for k in ("position", "attitude", "velocity"))) if onset else None))
    cfg = det.config
    return RunRecord(
        inputs=RunInputs(log, vehicle_file),
        vehicle=VehicleRecord.from_dict(veh.to_dict()),
        options=OptionsRecord.from_options(result.options),
        grid=GridRecord(fl.rate_hz, len(fl), float(fl.t[0]), float(fl.t[-1]), fl.t0_ns),
        streams={name: StreamRecord(s.topic, s.msgtype, s.field, s.frame, s.stamp, s.unit)
                 for name, s in fl.sources.items()},
        control_wrench=ControlRecord(result.control.source, tuple(result.control.streams),
                                     result.options.torque_model, result.control.propulsion,
                                     dict(result.control.propulsion_parameters)),
        thresholds=ThresholdsRecord(det.f_c, det.f_k, det.sigma, cfg.t_k, cfg.highpass,
                                    cfg.order, cfg.cutoff_hz),
        free_flight_bias=result.bias,
        events=tuple(events),
        counts={k: sum(1 for e in det.events if e.kind == k) for k in EVENT_KINDS},
        packages=package_versions(),
        warnings=tuple(result.warnings),
    )


def estimate_table(result: ReplayResult) -> EstimateTable:
    """The ``estimate.parquet`` of a replay; with the F/T sensor's wrench on the same grid when
    the replay aligned one (NaN where the sensor has no samples)."""
    est, det, fl = result.estimate, result.detection, result.flight
    ft = None
    frames, units = _FRAMES, dict(_UNITS)
    if "ft_wrench" in fl.data:
        ft = np.array(fl.data["ft_wrench"], dtype=float)
        ft[~fl.valid["ft_wrench"]] = np.nan
        frames += "; ft_* the F/T sensor's wrench on the vehicle, NaN where it has no samples"
        units.update(ft_f="N", ft_m="N·m")
    meta = EstimateMeta(__version__, est.method, est.gains.to_dict(), est.torque_model, frames,
                        units)
    return EstimateTable(est.t, est.force, est.torque, est.t_ns, det.cd, det.cd0, det.contact,
                         det.hp, ft, meta)


def events_table(result: ReplayResult) -> EventsTable:
    """The ``events.csv`` of a replay: each event with its contact point and plane, NaN where
    the event has none."""
    contacts = result.isolation.by_event()
    events = result.detection.events
    n = len(events)
    located = {k: np.full((n, 3), np.nan) for k in ("point", "plane", "normal")}
    for i, ev in enumerate(events):
        c = contacts.get(ev.id)
        if c is not None:
            located["point"][i] = c.point
            located["plane"][i] = c.plane_point
            located["normal"][i] = c.normal
    return EventsTable(np.array([e.id for e in events], dtype=np.int64),
                       tuple(e.kind for e in events),
                       np.array([e.t_start for e in events], dtype=float),
                       np.array([e.t_end for e in events], dtype=float),
                       np.array([e.peak_force for e in events], dtype=float),
                       located["point"], located["plane"], located["normal"])


@dataclass(frozen=True, eq=False)
class ReplayOutputs:
    """The files of a replay output directory.

    Attributes:
        estimate: ``estimate.parquet``.
        events: ``events.csv``.
        run: ``run.json``.
        mcap: ``results.mcap``, or None when it is not written (and after :meth:`read`).
    """

    estimate: EstimateTable
    events: EventsTable
    run: RunRecord
    mcap: ResultsMcap | None = None

    @classmethod
    def from_result(cls, result: ReplayResult, out_dir: str | Path | None = None,
                    mcap: bool = False) -> ReplayOutputs:
        """The outputs of ``result`` as they are written into ``out_dir``; with ``mcap``,
        ``results.mcap`` too."""
        out = None if out_dir is None else Path(out_dir)
        return cls(estimate_table(result), events_table(result), run_record(result, out),
                   ResultsMcap.from_result(result) if mcap else None)

    def write(self, tx: Transaction, out_dir: str | Path) -> list[Path]:
        """Write the files into ``out_dir`` in the transaction ``tx``."""
        out = Path(out_dir)
        written = [self.estimate.write(tx, out / REPLAY_FILES[0]),
                   self.events.write(tx, out / REPLAY_FILES[1]),
                   self.run.write(tx, out / REPLAY_FILES[2])]
        if self.mcap is not None:
            written.append(self.mcap.write(tx, out / RESULTS_MCAP))
        return written

    @classmethod
    def read(cls, out_dir: str | Path) -> ReplayOutputs:
        """Read a replay output directory (every file must be there).

        Raises:
            DataError: a missing, damaged or newer file (named, with the key or column).
        """
        out = Path(out_dir)
        run = RunRecord.read(out / REPLAY_FILES[2])
        return cls(EstimateTable.read(out / REPLAY_FILES[0]),
                   EventsTable.read(out / REPLAY_FILES[1], run.format_version), run)


def check_out_dir(out_dir: str | Path) -> Path:
    """``out_dir`` as a Path, refused when it names an existing file.

    Raises:
        ConfigError: ``out_dir`` is an existing file.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"`out_dir` {out}: expected a directory, got an existing file",
                          param="out_dir")
    return out


def write_replay(result: ReplayResult, out_dir: str | Path, mcap: bool = True) -> list[Path]:
    """Write ``estimate.parquet``, ``events.csv``, ``run.json`` and (with ``mcap``, the default)
    ``results.mcap`` into ``out_dir`` (created if needed), all of them or none.

    Everything is built in memory before anything is written.

    Returns:
        The files written.

    Raises:
        ConfigError: ``out_dir`` is an existing file. OutputError: it cannot be written.
    """
    out = check_out_dir(out_dir)
    outputs = ReplayOutputs.from_result(result, out, mcap=mcap)
    with Transaction() as tx:
        return outputs.write(tx, out)
