"""``wrenchid batch``: replay many logs on a process pool or a Dask cluster, skip the unchanged
ones, and condense the fleet into one table.

* :mod:`wrenchid.batch.inputs`: the logs behind files, folders and patterns, their output
  names, the ``pattern: vehicle.yaml`` mapping;
* :mod:`wrenchid.batch.runner`: the plan and the batch directory (``DIR/<name>/``,
  ``fleet.parquet``, ``failures.csv``, ``batch.json``);
* :mod:`wrenchid.batch.workers`: the task of one log and the workers that run it (a local
  process pool or a Dask cluster);
* :mod:`wrenchid.batch.fleet`: the fleet row of one replay (events, peak force, free-flight
  bias, the thrust coefficient from hover) and the per-vehicle views (summary, trends,
  outliers, collision rates), written into ``fleet.parquet`` with the rows.
"""

from __future__ import annotations

from wrenchid.batch.fleet import (
    FLEET_COLUMNS,
    HoverThrust,
    collision_rates,
    fleet_row,
    fleet_table,
    fleet_views,
    hover_thrust,
    outliers,
    trends,
    vehicle_summary,
)
from wrenchid.batch.inputs import (
    DEFAULT_INCLUDE,
    VehicleMap,
    expand_logs,
    load_vehicle_map,
    output_names,
)
from wrenchid.batch.runner import (
    FAILURE_COLUMNS,
    BatchResult,
    LogOutcome,
    LogTask,
    replay_task,
    run_batch,
    run_tasks,
)

__all__ = [
    "DEFAULT_INCLUDE",
    "FAILURE_COLUMNS",
    "FLEET_COLUMNS",
    "BatchResult",
    "HoverThrust",
    "LogOutcome",
    "LogTask",
    "VehicleMap",
    "collision_rates",
    "expand_logs",
    "fleet_row",
    "fleet_table",
    "fleet_views",
    "hover_thrust",
    "load_vehicle_map",
    "outliers",
    "output_names",
    "replay_task",
    "run_batch",
    "run_tasks",
    "trends",
    "vehicle_summary",
]
