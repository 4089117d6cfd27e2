"""Write a finished simulation to a directory and summarise it.

A simulation directory holds

* the log: ``log.mcap`` (ROS 2 MCAP, default), ``log.bag`` (ROS 1), ``log_bag2/`` (ROS 2 bag,
  MCAP storage) or ``log_csv/`` (wrenchid CSV layout, one file per stream),
* ``truth.parquet``: the ground truth at every tick (columns in :mod:`wrenchid.sim.truth`),
* ``vehicle.yaml``: the true vehicle (the parameters the simulation used),
* ``scenario.json``: the scenario description, seed, environment and summary figures.

The four are written in one :class:`wrenchid.fileio.Transaction`: they appear together, or
(on any failure) none of them does and the directory is left as it was.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from wrenchid.errors import ConfigError
from wrenchid.fileio import Transaction, dumps
from wrenchid.sim.physics import OUT
from wrenchid.sim.runner import SimResult
from wrenchid.sim.truth import scenario_metadata, sensor_streams, write_truth
from wrenchid.sim.writers import FORMATS, READ_TOPICS, write_log

__all__ = ["Summary", "summarise", "write_outputs"]


@dataclass(frozen=True)
class Summary:
    """Headline figures of a run.

    Attributes:
        scenario: scenario name.
        vehicle: vehicle name.
        duration: simulated time (s).
        collisions: separate contact episodes with planes other than the floor.
        peak_contact_force: largest contact force (N) against those planes.
        detections: rising edges of the online CD signal.
        reflexes: the reflex states that occurred.
        landed_time: time spent touching the floor (s).
        substep_fraction: fraction of ticks integrated with contact sub-steps.
        motor_current_saturated: samples where (8) could not give the rotor torque.
    """

    scenario: str
    vehicle: str
    duration: float
    collisions: int
    peak_contact_force: float
    detections: int
    reflexes: tuple[str, ...]
    landed_time: float
    substep_fraction: float
    motor_current_saturated: int

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


def summarise(result: SimResult) -> Summary:
    """The headline figures of a run."""
    r = result
    names = [p.name for p in r.scenario.planes]
    plane = r.out[:, OUT.PLANE].astype(int)
    not_floor = np.array([p >= 0 and names[p] != "floor" for p in plane], dtype=bool)
    fc = np.linalg.norm(r.out[:, OUT.F_CONTACT], axis=1)
    peak = float(fc[not_floor].max()) if not_floor.any() else 0.0
    on_floor = np.array([p >= 0 and names[p] == "floor" for p in plane], dtype=bool)
    cd = r.flags[:, 0]
    rising = int(np.count_nonzero(cd[1:] & ~cd[:-1]) + (1 if r.n and cd[0] else 0))
    sub = r.out[:, OUT.SUBSTEPS]
    r.rotor_current()
    return Summary(
        scenario=r.scenario.name, vehicle=r.vehicle.name, duration=r.n * r.dt,
        collisions=r.collisions, peak_contact_force=peak, detections=rising,
        reflexes=tuple(sorted(set(r.reflex.tolist()))),
        landed_time=float(np.count_nonzero(on_floor) * r.dt),
        substep_fraction=float(np.count_nonzero(sub > 1) / max(1, r.n)),
        motor_current_saturated=r.current_saturated,
    )


def write_outputs(result: SimResult, directory: Path, fmt: str = "mcap", *,
                  single_precision: bool = False, compact_truth: bool = False,
                  exclude: tuple[str, ...] = ()) -> dict[str, Path]:
    """Write the log, ``truth.parquet``, ``vehicle.yaml`` and ``scenario.json`` into a directory.

    Args:
        result: a finished run.
        directory: created when missing.
        fmt: ``mcap``, ``bag1``, ``bag2`` or ``csv``.
        single_precision: store the truth's float columns as float32.
        compact_truth: leave the columns :data:`wrenchid.sim.truth.COMPACT_DROPPED` matches
            out of the truth (rotor internals, propulsion and commanded wrenches, ideal IMU
            values, online estimate and high-pass force, drag part).
        exclude: sensor streams to leave out of the log (e.g. ``wrench_command``).

    Returns:
        ``{"log": ..., "truth": ..., "vehicle": ..., "scenario": ...}`` paths.

    Raises:
        ConfigError: an unknown format, or a directory path that is an existing file.
        OutputError: a file cannot be written; none of the four is then written (files of an
            earlier run in the directory stay as they were).
    """
    if fmt not in FORMATS:
        raise ConfigError(f"`fmt`: expected one of {', '.join(FORMATS)}, got {fmt!r}",
                          param="fmt")
    if directory.exists() and not directory.is_dir():
        raise ConfigError(f"{directory}: expected an output directory, got an existing file")
    meta = scenario_metadata(result)
    meta["summary"] = summarise(result).to_dict()
    streams = {k: v for k, v in sensor_streams(result).items() if k not in exclude}
    truth_vehicle = result.vehicle
    if fmt != "csv":
        topics = {k: v for k, v in READ_TOPICS.items() if k in streams}
        truth_vehicle = replace(truth_vehicle, topics={**dict(truth_vehicle.topics), **topics},
                                source=None)
    truth = directory / "truth.parquet"
    vehicle = directory / "vehicle.yaml"
    scen = directory / "scenario.json"
    with Transaction() as tx:
        log = write_log(directory, fmt, streams, {"scenario": dumps(meta, indent=None)}, tx=tx)
        write_truth(result, truth, single_precision=single_precision, compact=compact_truth,
                    tx=tx)
        tx.write_text(vehicle, truth_vehicle.to_yaml())
        tx.write_json(scen, meta)
    return {"log": log, "truth": truth, "vehicle": vehicle, "scenario": scen}
