"""Rotor inputs shared by the modes: measured speeds, or commanded speeds through the motor lag."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from wrenchid.align import Flight
from wrenchid.errors import DataError, StreamMissing
from wrenchid.identify.signals import glitch_mask
from wrenchid.vehicle import Vehicle

__all__ = ["RotorInputs", "first_order_lag", "rotor_inputs"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_RPM = 2.0 * math.pi / 60.0


@dataclass(frozen=True)
class RotorInputs:
    """Rotor speeds on a Flight's grid.

    Attributes:
        speed: (n, N) rotor speeds ω (rad/s).
        source: ``measured`` (rotor_speed stream) or ``commanded`` (actuator_command through
            the first-order motor lag).
        stream: the Flight stream the speeds came from.
        glitch: (n,) True at isolated wild samples (e.g. ESC telemetry errors), which the modes
            exclude and bridge by interpolation.
    """

    speed: FloatArray
    source: str
    stream: str
    glitch: BoolArray


def first_order_lag(command: FloatArray, dt: float, tau: float) -> FloatArray:
    """The response of ``τ ω̇ = u − ω`` to a command held between samples (exact discretisation).

    Args:
        command: (n, N) commanded speeds u (rad/s) on a uniform grid.
        dt: grid interval (s).
        tau: motor time constant τ (s).

    Returns:
        (n, N) speeds, starting at the first command.
    """
    a = math.exp(-dt / tau)
    u = np.asarray(command, dtype=float)
    # ω[k+1] = a ω[k] + (1 − a) u[k]: the command held over each interval, starting at u[0]
    b_coef = np.array([0.0, 1.0 - a])
    a_coef = np.array([1.0, -a])
    zi0 = signal.lfilter_zi(b_coef, a_coef)
    if u.ndim == 1:
        out, _ = signal.lfilter(b_coef, a_coef, u, zi=zi0 * u[0])
        return np.asarray(out, dtype=float)
    res = np.empty_like(u)
    for j in range(u.shape[1]):
        col, _ = signal.lfilter(b_coef, a_coef, u[:, j], zi=zi0 * u[0, j])
        res[:, j] = col
    return res


def rotor_inputs(flight: Flight, vehicle: Vehicle | None, purpose: str,
                 n_rotors: int | None = None) -> RotorInputs:
    """Measured rotor speeds when the log has them, else commanded speeds through the motor lag.

    Args:
        flight: the aligned log.
        vehicle: gives ``motor_time_constant`` for the commanded fallback (may be None).
        purpose: what the speeds are for, for messages (``"stand identification"``).
        n_rotors: expected number of rotors (columns), when known.

    Raises:
        StreamMissing: neither ``rotor_speed`` nor a usable ``actuator_command`` is present.
        DataError: wrong number of rotors, or commanded values that are not speeds.
    """
    where = str(flight.path or "log")
    if flight.has("rotor_speed"):
        speed = np.abs(flight.rotor_speed)
        stream, source = "rotor_speed", "measured"
    elif flight.has("actuator_command"):
        unit = flight.sources["actuator_command"].unit if "actuator_command" in flight.sources \
            else ""
        cmd = flight.data["actuator_command"]
        if unit in ("rpm",):
            cmd = cmd * _RPM
        elif unit not in ("rad/s",):
            raise DataError(
                f"{where}: {purpose} needs rotor speeds; the log has no rotor_speed stream and its "
                f"actuator_command is in {unit or 'unknown units'!r}, expected rad/s; name the "
                "ESC speed topic with `topics` rotor_speed=TOPIC[:field]", param="topics"
            )
        tau = vehicle.motor_time_constant if vehicle is not None else None
        if tau is None:
            raise DataError(
                f"{where}: {purpose}: the log has only commanded rotor speeds; expected "
                "motor_time_constant in the vehicle file to model the motor lag, got none"
            )
        speed = first_order_lag(np.abs(cmd), flight.dt, tau)
        stream, source = "actuator_command", "commanded"
    else:
        have = ", ".join(sorted(flight.data)) or "none"
        raise StreamMissing(
            f"{where}: {purpose} needs rotor speeds (stream rotor_speed, or actuator_command in "
            f"rad/s with motor_time_constant), which the log does not provide (streams present: "
            f"{have}); name a topic with `topics` rotor_speed=TOPIC[:field]", param="topics"
        )
    if n_rotors is not None and speed.shape[1] != n_rotors:
        raise DataError(
            f"{where}: {stream}: expected {n_rotors} rotors (vehicle file), got "
            f"{speed.shape[1]} columns"
        )
    finite = np.all(np.isfinite(speed), axis=1)
    if not np.any(finite):
        raise DataError(f"{where}: {stream}: every rotor speed sample is NaN")
    filled = np.where(np.isfinite(speed), speed, 0.0)
    glitch = glitch_mask(filled) | ~finite
    return RotorInputs(speed=filled, source=source, stream=stream, glitch=glitch)
