"""Propulsion faults and command-only logging for the simulator.

* **Rotor efficiency** ``η_i``: the thrust of rotor i at a given speed over that of the vehicle
  file's rotor, as a chipped propeller or a tired motor gives. The true vehicle flies with
  ``k_T,i = η_i k_T`` and ``k_Q,i = η_i k_Q`` (the drag torque of a smaller effective disc
  falls with its thrust), each changed rotor in a propulsion group of its own named
  ``<group>_rotor<i>`` (1-based), so that the truth ``vehicle.yaml`` states it. The controller
  and the online estimator keep the vehicle file (``Scenario.nominal``): they do not know.
* **Command-only logging** (``Scenario.log`` = ``"commands"``): the log holds what a vehicle
  with PWM ESCs logs, the motor commands as normalised thrust, PX4's ``actuator_motors``
  convention ``u_i = k_T ω_cmd,i² / T_max`` with ``T_max = k_T ω_max²`` of the vehicle file
  (so ``T_i = η_i T_max u_i`` at steady state, curve exponent e = 0), and no rotor speeds or
  currents.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from wrenchid.errors import ConfigError, VehicleError
from wrenchid.vehicle import PropulsionGroup, Vehicle

__all__ = [
    "LOG_KINDS",
    "nominal_thrust_max",
    "normalised_thrust_commands",
    "with_rotor_efficiency",
]

FloatArray = NDArray[np.float64]

LOG_KINDS = ("speeds", "commands")
"""What the simulated log holds of the rotors: measured and commanded speeds and currents
(``speeds``), or normalised thrust commands only (``commands``)."""


def with_rotor_efficiency(vehicle: Vehicle, efficiency: Sequence[float]) -> Vehicle:
    """The vehicle with rotor i's k_T and k_Q (and thrust_max) scaled by ``efficiency[i]``.

    Args:
        vehicle: the vehicle file's vehicle.
        efficiency: (N,) η_i, each in (0, 2]; 1 leaves the rotor as it is.

    Raises:
        ConfigError: the wrong number of values, or one out of range.
    """
    eta = np.asarray(efficiency, dtype=float).ravel()
    if eta.size != vehicle.n_rotors:
        raise ConfigError(f"`rotor_efficiency`: expected {vehicle.n_rotors} values (one per "
                          f"rotor of {vehicle.name}), got {eta.size}", param="rotor_efficiency")
    if not np.all(np.isfinite(eta) & (eta > 0.0) & (eta <= 2.0)):
        raise ConfigError(f"`rotor_efficiency`: expected factors above 0 and at most 2, got "
                          f"{', '.join(f'{e:g}' for e in eta)}", param="rotor_efficiency")
    groups = dict(vehicle.propulsion)
    rotors = list(vehicle.rotors)
    for i, (rotor, e) in enumerate(zip(vehicle.rotors, eta, strict=True)):
        if e == 1.0:
            continue
        g = vehicle.propulsion[rotor.group]
        name = f"{rotor.group}_rotor{i + 1}"
        groups[name] = _scaled(g, float(e))
        rotors[i] = replace(rotor, group=name)
    return replace(vehicle, rotors=tuple(rotors), propulsion=groups, source=None)


def _scaled(g: PropulsionGroup, e: float) -> PropulsionGroup:
    return replace(g, k_t=None if g.k_t is None else g.k_t * e,
                   k_q=None if g.k_q is None else g.k_q * e,
                   thrust_max=None if g.thrust_max is None else g.thrust_max * e)


def nominal_thrust_max(vehicle: Vehicle) -> FloatArray:
    """(N,) T_max = k_T ω_max² of every rotor (N), the full-scale of the normalised commands.

    Raises:
        VehicleError: a group without k_t or speed_max.
    """
    out = np.empty(vehicle.n_rotors)
    for i, rotor in enumerate(vehicle.rotors):
        g = vehicle.propulsion[rotor.group]
        if g.k_t is None or g.speed_max is None:
            raise VehicleError(f"propulsion.{rotor.group}: command-only logging needs k_t and "
                               "speed_max (the normalised command is k_T ω² / (k_T "
                               "speed_max²)), got "
                               + ("no k_t" if g.k_t is None else "no speed_max"))
        out[i] = g.k_t * g.speed_max**2
    return out


def normalised_thrust_commands(vehicle: Vehicle, speed_commands: FloatArray) -> FloatArray:
    """(n, N) u = k_T ω_cmd² / T_max in [0, 1] from the commanded rotor speeds (rad/s) of the
    controller's (nominal) vehicle; a switched-off motor (ω_cmd <= 0) logs 0."""
    w = np.maximum(np.asarray(speed_commands, dtype=float), 0.0)
    k_t = np.array([vehicle.propulsion[r.group].k_t or 0.0 for r in vehicle.rotors])
    out: FloatArray = np.clip(k_t * w * w / nominal_thrust_max(vehicle), 0.0, 1.0)
    return out
