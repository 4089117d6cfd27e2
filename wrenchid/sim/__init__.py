"""The wrenchid simulator: physics, sensors, controllers, reflexes, scenarios and log writers.

``wrenchid simulate`` runs the named scenarios of :mod:`wrenchid.sim.scenarios`; the same from
Python::

    from wrenchid.sim import build, simulate, write_outputs
    result = simulate(build("wall", reaction="bounce"), seed=0)
    write_outputs(result, Path("out"), "mcap")

Modules: :mod:`~wrenchid.sim.physics` (the compiled rigid-body, rotor and contact kernel),
:mod:`~wrenchid.sim.contact` (Hunt–Crossley planes), :mod:`~wrenchid.sim.wind`,
:mod:`~wrenchid.sim.forces` (loads, pushes), :mod:`~wrenchid.sim.sensors`,
:mod:`~wrenchid.sim.trajectory`, :mod:`~wrenchid.sim.runner` (the loop),
:mod:`~wrenchid.sim.truth` (``truth.parquet`` and the sensor streams),
:mod:`~wrenchid.sim.writers` (MCAP, bags, CSV), :mod:`~wrenchid.sim.output`,
:mod:`~wrenchid.sim.datasets`, and the controllers in :mod:`~wrenchid.sim.control` and
:mod:`~wrenchid.sim.reflex` behind the contract of :mod:`~wrenchid.sim.interface`.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "SCENARIOS",
    "AppliedForce",
    "ContactMaterial",
    "Gust",
    "Plane",
    "Scenario",
    "SensorSpec",
    "SensorSuite",
    "SimResult",
    "Trajectory",
    "Waypoint",
    "WindModel",
    "build",
    "sensor_streams",
    "simulate",
    "truth_table",
    "write_outputs",
]

_WHERE = {
    "SCENARIOS": "wrenchid.sim.scenarios",
    "AppliedForce": "wrenchid.sim.forces",
    "ContactMaterial": "wrenchid.sim.contact",
    "Gust": "wrenchid.sim.wind",
    "Plane": "wrenchid.sim.contact",
    "Scenario": "wrenchid.sim.runner",
    "SensorSpec": "wrenchid.sim.sensors",
    "SensorSuite": "wrenchid.sim.sensors",
    "SimResult": "wrenchid.sim.runner",
    "Trajectory": "wrenchid.sim.trajectory",
    "Waypoint": "wrenchid.sim.trajectory",
    "WindModel": "wrenchid.sim.wind",
    "build": "wrenchid.sim.scenarios",
    "sensor_streams": "wrenchid.sim.truth",
    "simulate": "wrenchid.sim.runner",
    "truth_table": "wrenchid.sim.truth",
    "write_outputs": "wrenchid.sim.output",
}


def __getattr__(name: str) -> Any:
    # imported on first use: ``import wrenchid.sim.interface`` stays free of numba and scipy
    if name in _WHERE:
        return getattr(importlib.import_module(_WHERE[name]), name)
    raise AttributeError(f"module 'wrenchid.sim' has no attribute {name!r}")
