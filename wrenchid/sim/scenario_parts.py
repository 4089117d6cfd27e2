"""The building blocks the scenarios share: online estimator and detector, the controllers,
and where the hull's faces are."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from wrenchid.detect import DetectorConfig, StreamingDetector
from wrenchid.estimate import EstimatorGains, StreamingEstimator
from wrenchid.frames import GRAVITY
from wrenchid.sim.contact import FLOOR, ContactMaterial
from wrenchid.sim.control import CascadedController
from wrenchid.sim.interface import Controller
from wrenchid.sim.reflex import reflex_controller
from wrenchid.vehicle import Vehicle

__all__ = ["cascade", "common", "front", "half_height", "landed_z", "online_detector",
           "online_estimator", "reflex"]


def online_estimator(k_force: float = 50.0, k_torque: float = 30.0
                     ) -> Callable[[Vehicle, float], Any]:
    """A factory of the hybrid StreamingEstimator with these gains (1/s)."""

    def make(vehicle: Vehicle, dt: float) -> Any:
        return StreamingEstimator(vehicle, EstimatorGains(k_force, k_torque), dt, "hybrid")

    return make


def online_detector(vehicle: Vehicle, **kw: Any) -> Callable[[float], Any]:
    """A factory of the StreamingDetector with thresholds from the weight (for_vehicle)."""

    def make(dt: float) -> Any:
        return StreamingDetector(DetectorConfig.for_vehicle(vehicle, **kw), dt)

    return make


def cascade(vehicle: Vehicle, dt: float) -> Controller:
    """The cascaded position/attitude controller."""
    return CascadedController(vehicle)


def reflex(reaction: str, **settings: Any) -> Callable[[Vehicle, float], Controller]:
    """A factory of the reflex controller ``reaction``."""

    def make(vehicle: Vehicle, dt: float) -> Controller:
        return reflex_controller(vehicle, reaction, **settings)

    return make


def half_height(vehicle: Vehicle) -> float:
    """Distance from the body origin to the lowest hull point (m)."""
    if vehicle.hull is None:
        return 0.0
    return float(np.max(vehicle.hull.vertices[:, 2]))


def front(vehicle: Vehicle) -> float:
    """Distance from the body origin to the foremost hull point (m)."""
    if vehicle.hull is None:
        return float(np.max(vehicle.positions[:, 0]))
    return float(np.max(vehicle.hull.vertices[:, 0]))


def landed_z(vehicle: Vehicle, material: ContactMaterial = FLOOR) -> float:
    """Body-origin height (NED z) of the vehicle resting on the floor at z = 0."""
    h = half_height(vehicle)
    n_feet = 4
    if vehicle.hull is not None:
        zmax = vehicle.hull.vertices[:, 2].max()
        n_feet = max(1, int(np.count_nonzero(np.isclose(vehicle.hull.vertices[:, 2], zmax))))
    sink = (vehicle.mass * GRAVITY / (n_feet * material.stiffness)) ** (1.0 / material.exponent)
    return float(-h + sink)


def common(vehicle: Vehicle, k_force: float = 50.0, k_torque: float = 30.0,
           **detector: Any) -> dict[str, Any]:
    """The online estimator and detector of a flight scenario, as Scenario keywords."""
    return {"estimator": online_estimator(k_force, k_torque),
            "detector": online_detector(vehicle, **detector)}
