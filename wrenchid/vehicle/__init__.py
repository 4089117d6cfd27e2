"""The vehicle description: geometry, mass properties and propulsion model.

A vehicle file is YAML with the keys documented in README.md ("Vehicle file"). It is read by
:func:`load_vehicle` into an immutable :class:`Vehicle`. Every mistake in a file produces one
:class:`~wrenchid.errors.VehicleError` naming the file, the key path, what was expected and what
was found, e.g. ``v.yaml: rotors[2].position: expected 3 numbers (m), got 2``.

Propulsion coefficients are stored as ``k_t = T / ω²`` (N/(rad/s)²) and ``k_q = |Q| / ω²``
(N·m/(rad/s)²). A file may give the nondimensional ``c_t``, ``c_q`` instead, in the standard
rev/s convention ``T = ρ C_T n² D⁴``, ``Q = ρ C_Q n² D⁵`` (n = ω / 2π), which is the convention
of the paper's Table IV.

Modules: :mod:`~wrenchid.vehicle.parts` (rotors, propulsion groups, hull, F/T sensor, detector
thresholds), :mod:`~wrenchid.vehicle.core` (:class:`Vehicle`), :mod:`~wrenchid.vehicle.schema`
(reading and validation).
"""

from __future__ import annotations

from wrenchid.vehicle.core import Vehicle
from wrenchid.vehicle.parts import (
    DetectorSection,
    FtSensor,
    Hull,
    PropulsionGroup,
    Rotor,
    c_q_to_k_q,
    c_t_to_k_t,
    k_q_to_c_q,
    k_t_to_c_t,
)
from wrenchid.vehicle.schema import load_vehicle, vehicle_from_dict

__all__ = [
    "DetectorSection",
    "FtSensor",
    "Hull",
    "PropulsionGroup",
    "Rotor",
    "Vehicle",
    "c_q_to_k_q",
    "c_t_to_k_t",
    "k_q_to_c_q",
    "k_t_to_c_t",
    "load_vehicle",
    "vehicle_from_dict",
]
