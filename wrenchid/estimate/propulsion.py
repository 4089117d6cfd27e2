"""Propulsion from motor commands: per-rotor thrust when no rotor speed is logged.

Most flight logs carry the commands the autopilot sent to its ESCs, not the rotor speeds. A
command becomes thrust in three steps, each from what the log and the vehicle file say:

1. **Normalise** the command to the *drive* r ∈ [0, 1]:

   * PX4 ``actuator_motors.control[i]`` is already normalised *thrust* t: PX4's control
     allocator works in thrust, and the output driver (``FunctionMotors::updateValues``)
     inverts the thrust model ``t = f x² + (1 − f) x`` (f = ``THR_MDL_FAC``) for the output
     signal x that goes to the ESC. The drive is that x, recovered from t with the log's
     ``THR_MDL_FAC`` (x = t when f = 0).
   * PX4 ``actuator_outputs`` in µs (PWM ESCs, logs without ``actuator_motors``):
     x = (pwm − ``PWM_MAIN_MINn``)/(``PWM_MAIN_MAXn`` − ``PWM_MAIN_MINn``) per output channel
     (PX4 ≥ 1.14; older logs ``PWM_MAIN_MIN``/``PWM_MAIN_MAX``, then ``PWM_MIN``/``PWM_MAX``).
   * ArduPilot ``RCOU`` in µs: x = (pwm − min)/(max − min) with ``MOT_PWM_MIN``/``MOT_PWM_MAX``
     when both are set (> 0, max > min), else the throttle channel's ``RC3_MIN``/``RC3_MAX``
     (``AP_MotorsMulticopter::get_pwm_output_min``); then r = (x − ``MOT_SPIN_MIN``)/
     (``MOT_SPIN_MAX`` − ``MOT_SPIN_MIN``), and with battery compensation
     (``MOT_BAT_VOLT_MAX`` > 0) r is multiplied by v = V/``MOT_BAT_VOLT_MAX`` (V clamped to
     [max(``MOT_BAT_VOLT_MIN``, 0.6 ``MOT_BAT_VOLT_MAX``), ``MOT_BAT_VOLT_MAX``], low-passed at
     0.5 Hz as ArduPilot does): the autopilot divides its output by v, so the drive the motor
     sees is r·v.
   * Any other normalised command (unit ``1``: CSV, MCAP, simulator logs) is taken as the
     drive itself.

2. **Thrust curve**: ``T_i = T_max (1 − e) r_i + T_max e r_i²``, ArduPilot's thrust
   linearisation (``AP_Motors_Thrust_Linearization``: ``MOT_THST_EXPO``) and PX4's
   ``THR_MDL_FAC`` model in one form. e is the vehicle file's ``thrust_expo`` when given (an
   identified value), else the log's own parameter: for PX4 ``actuator_motors`` that makes
   ``T_i = T_max t_i`` exactly. T_max (``thrust_max``) is the thrust of one rotor at full drive
   (at ``MOT_SPIN_MAX``; at ``MOT_BAT_VOLT_MAX`` with battery compensation).

3. **Motor lag**: the thrust follows through the first-order lag of ``motor_time_constant``.

The yaw (drag) torque of each rotor is ``torque_ratio · T_i`` (k_Q/k_T, m), or k_Q/k_T of
the group when both are given. These end in the same per-rotor thrust and torque as the
rotor-speed model, so B of eq. (5) and everything after it is shared.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy  # its submodules load on first use: readers of results never pay for them
from numpy.typing import NDArray

from wrenchid.errors import DataError, VehicleError

if TYPE_CHECKING:
    from wrenchid.align import Flight
    from wrenchid.vehicle import Vehicle

__all__ = [
    "COMMAND_MODELS",
    "CommandDrive",
    "PropulsionUsed",
    "command_drive",
    "first_order_lag",
    "has_commands_only",
    "px4_output_from_thrust",
    "rotor_thrust_from_commands",
    "thrust_curve",
    "torque_ratios",
]

FloatArray = NDArray[np.float64]

COMMAND_MODELS = ("px4_thrust", "px4_pwm", "px4_output", "ardupilot_pwm", "normalised")
"""The command normalisations, by what the log holds (see the module docstring)."""

_BATTERY_FILTER_HZ = 0.5
"""ArduPilot low-passes the compensation voltage at 0.5 Hz (AP_MOTORS_BATT_VOLT_FILT_HZ)."""


@dataclass(frozen=True)
class PropulsionUsed:
    """Which propulsion model a control wrench came from, and from which parameters.

    Attributes:
        model: ``rotor_speed``, ``commanded_speed``, ``rotor_current``, ``wrench_command`` or a
            command model of :data:`COMMAND_MODELS`.
        parameters: names and values used: the log's parameters by their autopilot names
            (``THR_MDL_FAC``, ``MOT_SPIN_MIN``...), the vehicle file's by key path
            (``propulsion.main.thrust_max``).
        description: the model in words, for printing.
    """

    model: str
    parameters: Mapping[str, float | str] = field(default_factory=dict)
    description: str = ""

    def to_dict(self) -> dict[str, Any]:
        """Plain mapping for JSON."""
        return {"model": self.model, "description": self.description,
                "parameters": dict(self.parameters)}


@dataclass(frozen=True)
class CommandDrive:
    """The normalised drive r of every rotor, before the thrust curve.

    Attributes:
        drive: (n, N) r ∈ [0, 1] on the flight's grid (NaN where the command is missing).
        model: the normalisation, one of :data:`COMMAND_MODELS`.
        expo: the thrust-curve exponent the autopilot assumes (``THR_MDL_FAC`` or
            ``MOT_THST_EXPO``), or None when the log gives none.
        parameters: the log parameters used, by name.
        stream: the Flight stream the commands came from.
    """

    drive: FloatArray
    model: str
    expo: float | None
    parameters: Mapping[str, float]
    stream: str


def thrust_curve(drive: FloatArray, expo: float | FloatArray) -> FloatArray:
    """T/T_max = (1 − e) r + e r² (ArduPilot ``MOT_THST_EXPO``, PX4 ``THR_MDL_FAC``)."""
    r = np.asarray(drive, dtype=float)
    e = np.asarray(expo, dtype=float)
    out: FloatArray = (1.0 - e) * r + e * r * r
    return out


def px4_output_from_thrust(thrust: FloatArray, factor: float) -> FloatArray:
    """The output signal x of PX4's ``FunctionMotors::updateValues`` for a thrust demand t:
    the root in [0, 1] of ``t = f x² + (1 − f) x`` (x = t for f = 0)."""
    t = np.asarray(thrust, dtype=float)
    if not factor > 1e-7:
        return t
    a, b = factor, 1.0 - factor
    out: FloatArray = -b / (2 * a) + np.sqrt(b * b / (4 * a * a) + np.clip(t, 0.0, None) / a)
    return out


def first_order_lag(values: FloatArray, dt: float, tau: float) -> FloatArray:
    """The response of ``τ ẏ = u − y`` to ``values`` (n, k) held between samples (exact
    discretisation), starting at the first value; NaN inputs are taken as zero."""
    u = np.nan_to_num(np.asarray(values, dtype=float))
    a = math.exp(-dt / tau)
    b_coef, a_coef = np.array([0.0, 1.0 - a]), np.array([1.0, -a])
    zi0 = scipy.signal.lfilter_zi(b_coef, a_coef)
    out: FloatArray = np.empty_like(u)
    for j in range(u.shape[1]):
        out[:, j] = scipy.signal.lfilter(b_coef, a_coef, u[:, j], zi=zi0 * u[0, j])[0]
    return out


def has_commands_only(flight: Flight) -> bool:
    """Whether the log's rotors are known only by normalised or PWM commands (no measured or
    commanded rotor speeds)."""
    if flight.has("rotor_speed") or not flight.has("actuator_command"):
        return False
    return flight.sources["actuator_command"].unit not in ("rad/s", "rpm")


def _where(flight: Flight) -> str:
    return str(flight.path) if flight.path is not None else "log"


def _param(flight: Flight, params: Mapping[str, Any], name: str, used: dict[str, float],
           model: str) -> float:
    """A log parameter, recorded in ``used``; DataError naming it when the log lacks it."""
    v = params.get(name)
    if v is None or not math.isfinite(float(v)):
        raise DataError(f"{_where(flight)}: parameter {name} is missing from the log: the "
                        f"{model} propulsion model needs it to turn the motor commands into "
                        "thrust")
    used[name] = float(v)
    return float(v)


def _channels(field_text: str | None, n: int) -> list[int]:
    """Output channel numbers (0-based) from a source field such as ``output[0,1,2,3]``."""
    m = re.search(r"\[([\d,]+)\]", field_text or "")
    chans = [int(c) for c in m.group(1).split(",")] if m else list(range(n))
    return chans if len(chans) == n else list(range(n))


def _px4_pwm(flight: Flight, pwm: FloatArray, params: Mapping[str, Any],
             used: dict[str, float]) -> FloatArray:
    """x of every PX4 PWM output channel from its limits in the log's parameters."""
    chans = _channels(flight.sources["esc_signal"].field, pwm.shape[1])
    x = np.empty_like(pwm)
    for j, ch in enumerate(chans):
        keys = next(((lo, hi) for lo, hi in ((f"PWM_MAIN_MIN{ch + 1}", f"PWM_MAIN_MAX{ch + 1}"),
                                             ("PWM_MAIN_MIN", "PWM_MAIN_MAX"),
                                             ("PWM_MIN", "PWM_MAX"))
                     if lo in params and hi in params), (f"PWM_MAIN_MIN{ch + 1}", ""))
        lo = _param(flight, params, keys[0], used, "px4_pwm")
        hi = _param(flight, params, keys[1] or f"PWM_MAIN_MAX{ch + 1}", used, "px4_pwm")
        if not hi > lo:
            raise DataError(f"{_where(flight)}: parameter {keys[1]} ({hi:g}) is not above "
                            f"{keys[0]} ({lo:g}): the PWM range of output {ch + 1} is empty")
        x[:, j] = (pwm[:, j] - lo) / (hi - lo)
    return x


def _ardupilot_range(flight: Flight, params: Mapping[str, Any],
                     used: dict[str, float]) -> tuple[float, float]:
    """ArduPilot's motor PWM range: MOT_PWM_MIN/MAX when both are set, else RC3_MIN/MAX."""
    lo = float(params.get("MOT_PWM_MIN", 0.0) or 0.0)
    hi = float(params.get("MOT_PWM_MAX", 0.0) or 0.0)
    if lo > 0 and hi > lo:
        used.update(MOT_PWM_MIN=lo, MOT_PWM_MAX=hi)
        return lo, hi
    if "MOT_PWM_MIN" in params:
        used.update(MOT_PWM_MIN=lo, MOT_PWM_MAX=hi)
    lo = _param(flight, params, "RC3_MIN", used, "ardupilot_pwm")
    hi = _param(flight, params, "RC3_MAX", used, "ardupilot_pwm")
    if not hi > lo:
        raise DataError(f"{_where(flight)}: parameter RC3_MAX ({hi:g}) is not above RC3_MIN "
                        f"({lo:g}) and MOT_PWM_MIN/MAX are not set: the motors' PWM range is "
                        "unknown")
    return lo, hi


def _battery_scale(flight: Flight, params: Mapping[str, Any], used: dict[str, float]
                   ) -> FloatArray | None:
    """ArduPilot's battery compensation v (n, 1), or None when it is off."""
    vmax = float(params.get("MOT_BAT_VOLT_MAX", 0.0) or 0.0)
    vmin = float(params.get("MOT_BAT_VOLT_MIN", 0.0) or 0.0)
    used.update(MOT_BAT_VOLT_MAX=vmax, MOT_BAT_VOLT_MIN=vmin)
    if vmax <= 0 or vmin >= vmax:
        return None
    if not flight.has("voltage"):
        raise DataError(f"{_where(flight)}: MOT_BAT_VOLT_MAX = {vmax:g} V turns on ArduPilot's "
                        "battery compensation, but the log has no battery voltage (stream "
                        "voltage, BAT)")
    volt = np.asarray(flight.data["voltage"], dtype=float)[:, :1]
    volt = np.where(np.isfinite(volt), volt, vmax)
    clamped = np.clip(volt, max(vmin, 0.6 * vmax), vmax) / vmax
    tau = 1.0 / (2.0 * math.pi * _BATTERY_FILTER_HZ)
    return first_order_lag(clamped, flight.dt, tau)


def _ardupilot_drive(flight: Flight, pwm: FloatArray, params: Mapping[str, Any],
                     used: dict[str, float]) -> FloatArray:
    lo, hi = _ardupilot_range(flight, params, used)
    spin_min = _param(flight, params, "MOT_SPIN_MIN", used, "ardupilot_pwm")
    spin_max = _param(flight, params, "MOT_SPIN_MAX", used, "ardupilot_pwm")
    if not spin_max > spin_min:
        raise DataError(f"{_where(flight)}: parameter MOT_SPIN_MAX ({spin_max:g}) is not above "
                        f"MOT_SPIN_MIN ({spin_min:g})")
    r = ((pwm - lo) / (hi - lo) - spin_min) / (spin_max - spin_min)
    scale = _battery_scale(flight, params, used)
    return r if scale is None else r * scale


def _kind(flight: Flight) -> str:
    """The command normalisation the log's actuator_command calls for."""
    src = flight.sources["actuator_command"]
    topic = src.topic.split(".")[0]
    fmt = str(flight.metadata.get("layout", "")) if flight.metadata else ""
    if src.unit in ("us", "µs"):
        return "ardupilot_pwm" if src.msgtype == "RCOU" or fmt == "dataflash" else "px4_pwm"
    if topic == "actuator_motors":
        return "px4_thrust"
    if topic == "actuator_outputs":
        return "px4_pwm" if flight.has("esc_signal") else "px4_output"
    return "normalised"


def command_drive(flight: Flight, n_rotors: int | None = None) -> CommandDrive:
    """The normalised drive r of every rotor from the log's motor commands.

    Raises:
        StreamMissing: no actuator_command stream.
        DataError: a parameter the normalisation needs is missing from the log, or the
            command has the wrong number of rotors.
    """
    flight.require(["actuator_command"], "the command propulsion model (motor commands)")
    kind = _kind(flight)
    params: Mapping[str, Any] = (flight.metadata or {}).get("parameters") or {}
    used: dict[str, float] = {}
    cmd = np.asarray(flight.data["actuator_command"], dtype=float)
    stream = "actuator_command"
    expo: float | None = None
    if kind == "px4_thrust":
        expo = float(params["THR_MDL_FAC"]) if "THR_MDL_FAC" in params else None
        if expo is not None:
            used["THR_MDL_FAC"] = expo
        drive = px4_output_from_thrust(cmd, expo or 0.0)
    elif kind in ("px4_pwm", "px4_output"):
        expo = _param(flight, params, "THR_MDL_FAC", used, kind)
        if kind == "px4_pwm":
            stream = "esc_signal" if flight.has("esc_signal") else stream
            cmd = np.asarray(flight.data[stream], dtype=float)
            drive = _px4_pwm(flight, cmd, params, used)
        else:
            drive = cmd
    elif kind == "ardupilot_pwm":
        expo = _param(flight, params, "MOT_THST_EXPO", used, kind)
        drive = _ardupilot_drive(flight, cmd, params, used)
    else:
        drive = cmd
    if n_rotors is not None and drive.shape[1] != n_rotors:
        raise DataError(f"{_where(flight)}: {stream}: expected {n_rotors} rotors (vehicle "
                        f"file), got {drive.shape[1]} command columns")
    drive = np.where(np.isfinite(drive), np.clip(drive, 0.0, 1.0), np.nan)
    return CommandDrive(drive, kind, expo, used, stream)


def _group_values(vehicle: Vehicle, drive: CommandDrive, where: str
                  ) -> tuple[FloatArray, FloatArray, dict[str, float | str]]:
    """(N,) T_max and e per rotor from the vehicle file (or the log's e), and the keys used."""
    used: dict[str, float | str] = {}
    tmax, expo = [], []
    for rotor in vehicle.rotors:
        g = vehicle.propulsion[rotor.group]
        key = f"propulsion.{rotor.group}"
        t_max = g.thrust_max
        if t_max is None and g.k_t is not None and g.speed_max is not None:
            t_max = g.k_t * g.speed_max**2
            used[f"{key}.thrust_max"] = f"{t_max:.6g} (k_t speed_max²)"
        elif t_max is not None:
            used[f"{key}.thrust_max"] = t_max
        if t_max is None:
            raise VehicleError(
                f"{where}: the log has motor commands only ({drive.stream}, "
                f"{drive.model}), no rotor speeds; the vehicle file "
                f"{vehicle.source or vehicle.name} gives no {key}.thrust_max (thrust of one "
                "rotor at full command, N) to turn them into thrust: identify it from this "
                "flight with `wrenchid identify` (mode flight) or give it in the vehicle file")
        e = g.thrust_expo if g.thrust_expo is not None else drive.expo
        if g.thrust_expo is not None:
            used[f"{key}.thrust_expo"] = g.thrust_expo
        tmax.append(float(t_max))
        expo.append(0.0 if e is None else float(e))
    return np.array(tmax), np.array(expo), used


def torque_ratios(vehicle: Vehicle, where: str) -> tuple[FloatArray, dict[str, float]]:
    """(N,) yaw torque over thrust k_Q/k_T (m) per rotor: ``torque_ratio``, else k_q/k_t."""
    used: dict[str, float] = {}
    out = []
    for rotor in vehicle.rotors:
        g = vehicle.propulsion[rotor.group]
        key = f"propulsion.{rotor.group}"
        if g.torque_ratio is not None:
            ratio = g.torque_ratio
            used[f"{key}.torque_ratio"] = ratio
        elif g.k_q is not None and g.k_t is not None:
            ratio = g.k_q / g.k_t
            used[f"{key}.k_q/k_t"] = ratio
        else:
            raise VehicleError(f"{where}: {key}.torque_ratio: needed for the yaw torque of "
                               "motor commands (k_Q/k_T, m; typically 0.01-0.06), got none "
                               "(nor k_q and k_t)")
        out.append(float(ratio))
    return np.array(out), used


def rotor_thrust_from_commands(flight: Flight, vehicle: Vehicle
                               ) -> tuple[FloatArray, FloatArray, PropulsionUsed]:
    """Per-rotor thrust and drag torque (n, N) (N, N·m) from the motor commands.

    Returns:
        (thrust, torque, what was used). The drag torque is ``torque_ratio · T``.

    Raises:
        VehicleError: no ``thrust_max`` (or ``torque_ratio``) in the vehicle file.
        DataError: a log parameter the normalisation needs is missing.
    """
    where = _where(flight)
    flight.require(["actuator_command"], "the command propulsion model (motor commands)")
    # the vehicle file's missing thrust model first: it is what the user can supply
    src = flight.sources["actuator_command"]
    _group_values(vehicle, CommandDrive(np.zeros((0, 0)), f"unit {src.unit or '1'}", None, {},
                                        src.topic), where)
    drive = command_drive(flight, vehicle.n_rotors)
    tmax, expo, used = _group_values(vehicle, drive, where)
    ratio, ratio_used = torque_ratios(vehicle, where)
    thrust = tmax * thrust_curve(np.nan_to_num(drive.drive), expo)
    tau = vehicle.motor_time_constant
    if tau is not None:
        thrust = first_order_lag(thrust, flight.dt, tau)
        used["motor_time_constant"] = tau
    params: dict[str, float | str] = {**drive.parameters, **used, **ratio_used}
    desc = (f"{drive.model}: T_i = thrust_max ((1 − e) r_i + e r_i²), e = "
            + ", ".join(sorted({f'{e:g}' for e in expo})) + ", r the normalised drive of "
            f"{flight.sources[drive.stream].topic}"
            + (f", first-order motor lag {tau:g} s" if tau is not None else ", no motor lag")
            + "; yaw torque torque_ratio · T_i")
    return thrust, thrust * ratio, PropulsionUsed(drive.model, params, desc)
