"""The result files of wrenchid, each owned by one type with its writer and its reader.

* ``run.json`` (``replay``): :class:`~wrenchid.outputs.run.RunRecord`;
* ``estimate.parquet`` (``replay``): :class:`~wrenchid.outputs.tables.EstimateTable`;
* ``events.csv`` (``replay``): :class:`~wrenchid.outputs.tables.EventsTable`;
* ``results.mcap`` (``replay``, for Foxglove and PlotJuggler):
  :class:`~wrenchid.outputs.results_mcap.ResultsMcap` (its summary is read with
  :func:`~wrenchid.outputs.results_mcap.read_results_mcap`);
* ``fleet.parquet`` (``batch``): :class:`~wrenchid.outputs.fleet.FleetTable`;
* ``failures.csv`` (``batch``): :class:`~wrenchid.outputs.fleet.FailuresTable`;
* ``batch.json`` (``batch``): :class:`~wrenchid.outputs.manifest.BatchManifest`.

Every type has ``format_version``: a file written before the key existed is version 1, a file
of a newer version is refused, and a file that does not fit its layout is refused with one line
naming the file and the key (or the column and line). Writers take a
:class:`~wrenchid.fileio.Transaction`, so the files of one command appear together or not at
all; JSON goes through :func:`wrenchid.fileio.dumps`.
"""

from __future__ import annotations

from wrenchid.outputs.common import read_json
from wrenchid.outputs.fleet import (
    FAILURE_COLUMNS,
    FLEET_COLUMNS,
    FLEET_FORMAT_VERSION,
    Column,
    FailuresTable,
    FleetTable,
    FleetViews,
)
from wrenchid.outputs.manifest import MANIFEST_FORMAT_VERSION, BatchManifest, ManifestEntry
from wrenchid.outputs.replay import REPLAY_FILES, ReplayOutputs, check_out_dir, write_replay
from wrenchid.outputs.results_mcap import (
    RESULTS_FORMAT_VERSION,
    RESULTS_MCAP,
    ResultsMcap,
    ResultsMcapInfo,
    read_results_mcap,
)
from wrenchid.outputs.run import (
    RUN_FORMAT_VERSION,
    ControlRecord,
    EventRecord,
    GridRecord,
    InputRecord,
    IsolationSettings,
    OnsetRecord,
    OptionsRecord,
    RunInputs,
    RunRecord,
    StreamRecord,
    ThresholdsRecord,
    VehicleRecord,
)
from wrenchid.outputs.tables import (
    ESTIMATE_COLUMNS,
    ESTIMATE_FORMAT_VERSION,
    EVENT_COLUMNS,
    EVENTS_FORMAT_VERSION,
    FT_COLUMNS,
    EstimateTable,
    EventsTable,
)

__all__ = [
    "ESTIMATE_COLUMNS",
    "ESTIMATE_FORMAT_VERSION",
    "EVENTS_FORMAT_VERSION",
    "EVENT_COLUMNS",
    "FAILURE_COLUMNS",
    "FLEET_COLUMNS",
    "FLEET_FORMAT_VERSION",
    "FT_COLUMNS",
    "MANIFEST_FORMAT_VERSION",
    "REPLAY_FILES",
    "RESULTS_FORMAT_VERSION",
    "RESULTS_MCAP",
    "RUN_FORMAT_VERSION",
    "BatchManifest",
    "Column",
    "ControlRecord",
    "EstimateTable",
    "EventRecord",
    "EventsTable",
    "FailuresTable",
    "FleetTable",
    "FleetViews",
    "GridRecord",
    "InputRecord",
    "IsolationSettings",
    "ManifestEntry",
    "OnsetRecord",
    "OptionsRecord",
    "ReplayOutputs",
    "ResultsMcap",
    "ResultsMcapInfo",
    "RunInputs",
    "RunRecord",
    "StreamRecord",
    "ThresholdsRecord",
    "VehicleRecord",
    "check_out_dir",
    "read_json",
    "read_results_mcap",
    "write_replay",
]
