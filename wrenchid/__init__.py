"""wrenchid: external-wrench estimation, collision detection and model identification for
multirotor logs, after Tomić, Ott and Haddadin (IEEE T-RO 2017).

The public API is listed in ``__all__``; see README.md for the commands. Names are loaded on
first use (PEP 562), so that ``import wrenchid`` and the command line start without loading
numpy, scipy or cvxpy until a computation needs them.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

_EXPORTS: dict[str, str] = {
    "ConfigError": "wrenchid.errors",
    "DataError": "wrenchid.errors",
    "IdentificationError": "wrenchid.errors",
    "LogError": "wrenchid.errors",
    "OutputError": "wrenchid.errors",
    "SolverError": "wrenchid.errors",
    "StreamMissing": "wrenchid.errors",
    "VehicleError": "wrenchid.errors",
    "WrenchidError": "wrenchid.errors",
    "Flight": "wrenchid.align",
    "Detection": "wrenchid.detect",
    "DetectorConfig": "wrenchid.detect",
    "EstimatorGains": "wrenchid.estimate",
    "WrenchEstimate": "wrenchid.estimate",
    "Isolation": "wrenchid.isolate",
    "IdentificationResult": "wrenchid.identify",
    "IdentifyOptions": "wrenchid.identify",
    "open_log": "wrenchid.logs",
    "ReadOptions": "wrenchid.recording",
    "Recording": "wrenchid.recording",
    "Series": "wrenchid.recording",
    "ReplayOptions": "wrenchid.replay",
    "ReplayResult": "wrenchid.replay",
    "run_replay": "wrenchid.replay",
    "Gains": "wrenchid.iss",
    "IssResult": "wrenchid.iss",
    "check_iss": "wrenchid.iss",
    "load_gains": "wrenchid.iss",
    "Vehicle": "wrenchid.vehicle",
    "load_vehicle": "wrenchid.vehicle",
}
"""Public name -> the module that defines it."""

_MODULES: tuple[str, ...] = ("align", "detect", "estimate", "identify", "isolate", "iss",
                             "logs", "model", "replay", "vehicle")
"""Pipeline stages reached as modules: ``wrenchid.estimate.estimate(...)``,
``wrenchid.detect.detect(...)``; no function is exported over its module's name."""

__all__ = [
    "ConfigError",
    "DataError",
    "Detection",
    "DetectorConfig",
    "EstimatorGains",
    "Flight",
    "Gains",
    "IdentificationError",
    "IdentificationResult",
    "IdentifyOptions",
    "Isolation",
    "IssResult",
    "LogError",
    "OutputError",
    "ReadOptions",
    "Recording",
    "ReplayOptions",
    "ReplayResult",
    "Series",
    "SolverError",
    "StreamMissing",
    "Vehicle",
    "VehicleError",
    "WrenchEstimate",
    "WrenchidError",
    "__version__",
    "align",
    "check_iss",
    "detect",
    "estimate",
    "identify",
    "isolate",
    "iss",
    "load_gains",
    "load_vehicle",
    "logs",
    "model",
    "open_log",
    "replay",
    "run_replay",
    "vehicle",
]


def __getattr__(name: str) -> Any:
    if name in _MODULES:
        return importlib.import_module(f"wrenchid.{name}")
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'wrenchid' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS, *_MODULES})


if TYPE_CHECKING:  # what the names are, for type checkers and editors
    from wrenchid import (
        align,
        detect,
        estimate,
        identify,
        isolate,
        iss,
        logs,
        model,
        replay,
        vehicle,
    )
    from wrenchid.align import Flight
    from wrenchid.detect import Detection, DetectorConfig
    from wrenchid.errors import (
        ConfigError,
        DataError,
        IdentificationError,
        LogError,
        OutputError,
        SolverError,
        StreamMissing,
        VehicleError,
        WrenchidError,
    )
    from wrenchid.estimate import EstimatorGains, WrenchEstimate
    from wrenchid.identify import IdentificationResult, IdentifyOptions
    from wrenchid.isolate import Isolation
    from wrenchid.iss import Gains, IssResult, check_iss, load_gains
    from wrenchid.logs import open_log
    from wrenchid.recording import ReadOptions, Recording, Series
    from wrenchid.replay import ReplayOptions, ReplayResult, run_replay
    from wrenchid.vehicle import Vehicle, load_vehicle
