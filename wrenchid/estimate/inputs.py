"""What the estimators take: the measured signals on a grid and the control wrench τ = [f; m]
from the rotor streams through B of (5), the rotor-acceleration term of (7) or the motor
currents of (8) (the yaw-torque models of Fig. 15)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from wrenchid.errors import ConfigError, DataError, StreamMissing
from wrenchid.estimate.filters import METHODS, TORQUE_MODELS
from wrenchid.estimate.propulsion import rotor_thrust_from_commands

if TYPE_CHECKING:
    from wrenchid.align import Flight
    from wrenchid.vehicle import Vehicle


__all__ = [
    "ControlWrench",
    "EstimatorInput",
    "control_wrench_from_flight",
    "estimator_input",
    "fast_control_wrench",
    "wrench_from_rotor_thrust",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True, eq=False)
class EstimatorInput:
    """Measured signals on a uniform grid, the input of :func:`estimate`.

    Attributes:
        t: (n,) time (s), uniform.
        accel: (n, 3) specific force a (m/s², body FRD), as an accelerometer at the body origin.
        gyro: (n, 3) angular velocity ω (rad/s, body FRD).
        attitude: (n, 4) quaternions (w, x, y, z), body FRD to world NED.
        tau: (n, 6) control wrench [f; m] (N, N·m, body FRD, about the body origin).
        velocity: (n, 3) velocity ṙ (m/s, world NED), or None (needed by ``momentum`` only).
        t0_ns: absolute stamp (ns) of t = 0.
    """

    t: FloatArray
    accel: FloatArray
    gyro: FloatArray
    attitude: FloatArray
    tau: FloatArray
    velocity: FloatArray | None = None
    t0_ns: int = 0

    def __post_init__(self) -> None:
        n = self.t.shape[0]
        for name, width in (("accel", 3), ("gyro", 3), ("attitude", 4), ("tau", 6),
                            ("velocity", 3)):
            arr = getattr(self, name)
            if arr is None:
                continue
            if arr.shape != (n, width):
                raise DataError(
                    f"estimator input {name}: expected shape ({n}, {width}), got {arr.shape}"
                )

    @property
    def dt(self) -> float:
        """The grid interval (s); raises DataError when the grid is not uniform."""
        return _grid_dt(self.t)


def _grid_dt(t: FloatArray) -> float:
    n = int(t.shape[0])
    if n < 2:
        raise DataError(f"estimator input: expected at least 2 samples, got {n}")
    dt = (float(t[-1]) - float(t[0])) / (n - 1)
    d = np.diff(t)
    lo, hi = float(d.min()), float(d.max())
    if not dt > 0 or hi - dt > 1e-6 * dt + 1e-12 or dt - lo > 1e-6 * dt + 1e-12:
        raise DataError(
            "estimator input: expected a uniform time grid (align the log first), got intervals "
            f"from {lo:.6g} to {hi:.6g} s"
        )
    return dt


@dataclass(frozen=True)
class ControlWrench:
    """The control wrench τ of a flight and where it came from.

    Attributes:
        tau: (n, 6) [f; m] (N, N·m, body FRD, about the body origin).
        source: ``rotor_speed``, ``rotor_speed+accel``, ``rotor_current``, ``actuator_command``
            (commanded speeds, or motor commands through a command propulsion model) or
            ``wrench_command``.
        streams: the Flight streams it was computed from.
        notes: warnings for the user (fallbacks, missing rotor inertia).
        propulsion: the propulsion model used: ``rotor_speed`` (k_T ω², k_Q ω²),
            ``commanded_speed``, ``rotor_current`` (eq. 8), ``wrench_command``, or a command
            model of :data:`wrenchid.estimate.propulsion.COMMAND_MODELS`.
        propulsion_parameters: the parameters it used, names and values (the log's by their
            autopilot names, the vehicle file's by key path).
    """

    tau: FloatArray
    source: str
    streams: tuple[str, ...]
    notes: tuple[str, ...] = ()
    propulsion: str = ""
    propulsion_parameters: Mapping[str, float | str] = field(default_factory=dict)


def _where(flight: Flight) -> str:
    return str(flight.path) if flight.path is not None else "log"


def control_wrench_from_flight(
    flight: Flight, vehicle: Vehicle, torque_model: str = "speed"
) -> ControlWrench:
    """The control wrench τ of (5)-(8) on the flight's grid, from the best rotor stream.

    ``speed``: B ω² from the measured rotor speeds. ``speed-accel``: adds I_r ω̇ of (7), with ω̇
    the central difference of the measured speeds. ``current``: thrust from k_T ω², drag torque
    from the motor currents through (8). When no measured rotor speeds are logged: commanded
    speeds (``actuator_command`` in rad/s), else normalised or PWM motor commands through the
    command propulsion model (:mod:`wrenchid.estimate.propulsion`: ``thrust_max``, the thrust
    curve, ``torque_ratio``), else the logged commanded wrench (``wrench_command``); the
    fallback is named in ``notes`` and the model in ``propulsion``.

    Raises:
        ConfigError: unknown torque model.
        StreamMissing: no stream the model can use; the message says what would be needed.
        VehicleError: the vehicle file lacks the coefficients the model needs.
        DataError: a log parameter a PWM model needs is missing.
    """
    if torque_model not in TORQUE_MODELS:
        raise ConfigError(
            f"`torque_model`: expected one of {', '.join(TORQUE_MODELS)}, got {torque_model!r}"
        )
    if flight.has("rotor_speed"):
        return _from_speeds(flight, vehicle, "rotor_speed", torque_model, [])
    command = flight.has("actuator_command") and torque_model != "current"
    if command and flight.sources["actuator_command"].unit in ("rad/s", "rpm"):
        note = ("no measured rotor speeds in the log: using the commanded speeds "
                f"({flight.sources['actuator_command'].topic}); the motor lag is ignored, so "
                "fast changes show up as spurious external wrench")
        return _from_speeds(flight, vehicle, "actuator_command", torque_model, [note])
    if command:
        return _from_commands(flight, vehicle, torque_model)
    if flight.has("wrench_command") and torque_model != "current":
        return _from_wrench_command(flight)
    have = ", ".join(sorted(flight.data)) or "none"
    raise StreamMissing(
        f"{_where(flight)}: the control wrench needs measured rotor speeds (stream rotor_speed: "
        "ESC telemetry or actuator_msgs/Actuators, in rad/s, RPM or eRPM with pole_pairs), or "
        "motor commands (actuator_command: commanded speeds, or normalised/PWM commands with "
        "the vehicle file's thrust_max), or a commanded control wrench (wrench_command); the "
        f"log provides none of them (streams present: {have}); name a topic with `topics` "
        "rotor_speed=TOPIC[:field]"
    )


def _from_wrench_command(flight: Flight) -> ControlWrench:
    """τ as the autopilot logged it (no propulsion model at all)."""
    note = ("no measured or commanded rotor speeds in the log: using the logged commanded "
            f"control wrench ({flight.sources['wrench_command'].topic}); motor dynamics and "
            "propulsion-model errors then appear as external wrench")
    tau = np.asarray(flight.data["wrench_command"], dtype=float)
    return ControlWrench(tau, "wrench_command", ("wrench_command",), (note,),
                         "wrench_command", {})


def _speed_parameters(vehicle: Vehicle, *keys: str) -> dict[str, float | str]:
    """The vehicle-file propulsion values a speed model used, by key path."""
    out: dict[str, float | str] = {}
    for g, grp in vehicle.propulsion.items():
        for k in keys:
            v = getattr(grp, k)
            if v is not None:
                out[f"propulsion.{g}.{k}"] = float(v)
    return out


def _from_speeds(flight: Flight, vehicle: Vehicle, speed_name: str, torque_model: str,
                 notes: list[str]) -> ControlWrench:
    """τ = B ω² (+ B_r ω̇, or the current torque of (8)) from measured or commanded speeds."""
    where = _where(flight)
    speeds = np.asarray(flight.data[speed_name], dtype=float)
    if flight.sources[speed_name].unit == "rpm" and speed_name == "actuator_command":
        speeds = speeds * (2.0 * math.pi / 60.0)
    if speeds.shape[1] != vehicle.n_rotors:
        raise DataError(
            f"{where}: {speed_name}: expected {vehicle.n_rotors} rotors (vehicle "
            f"{vehicle.name}), got {speeds.shape[1]} columns"
        )
    _require_propulsion(vehicle, torque_model)
    model = "rotor_speed" if speed_name == "rotor_speed" else "commanded_speed"
    if torque_model == "current":
        flight.require(["rotor_current"], "`torque_model` current")
        cur = np.asarray(flight.data["rotor_current"], dtype=float)
        if cur.shape[1] != vehicle.n_rotors:
            raise DataError(
                f"{where}: rotor_current: expected {vehicle.n_rotors} motors (vehicle "
                f"{vehicle.name}), got {cur.shape[1]} columns"
            )
        tau = fast_control_wrench(vehicle, speeds, rotor_current=cur)
        return ControlWrench(tau, "rotor_current", (speed_name, "rotor_current"), tuple(notes),
                             "rotor_current", _speed_parameters(vehicle, "k_t", "k_q0", "k_q1"))
    params = _speed_parameters(vehicle, "k_t", "k_q")
    if torque_model == "speed-accel":
        if not np.any(vehicle.i_r > 0):
            notes.append(
                "`torque_model` speed-accel: the vehicle file gives no rotor inertia i_r, so the "
                "rotor-acceleration term is zero (same as `torque_model` speed)"
            )
        accel = np.gradient(speeds, flight.dt, axis=0, edge_order=2) if len(flight) > 2 \
            else np.zeros_like(speeds)
        tau = fast_control_wrench(vehicle, speeds, rotor_accel=accel)
        src = "rotor_speed+accel" if speed_name == "rotor_speed" else "actuator_command+accel"
        return ControlWrench(tau, src, (speed_name,), tuple(notes), model,
                             {**params, **_speed_parameters(vehicle, "i_r")})
    tau = fast_control_wrench(vehicle, speeds)
    return ControlWrench(tau, speed_name, (speed_name,), tuple(notes), model, params)


def _from_commands(flight: Flight, vehicle: Vehicle, torque_model: str) -> ControlWrench:
    """τ from normalised or PWM motor commands through the command propulsion model."""
    thrust, drag, used = rotor_thrust_from_commands(flight, vehicle)
    notes = [f"no rotor speeds in the log: thrust from the motor commands "
             f"({flight.sources['actuator_command'].topic}) through the {used.model} model"]
    if torque_model == "speed-accel":
        notes.append("`torque_model` speed-accel: motor commands give no rotor acceleration; "
                     "the rotor-acceleration term is left out")
    if vehicle.motor_time_constant is None:
        notes.append("the vehicle file gives no motor_time_constant: the thrust is taken to "
                     "follow the commands at once, so fast command changes show up as "
                     "spurious external wrench")
    tau = wrench_from_rotor_thrust(vehicle, thrust, drag)
    streams = tuple(dict.fromkeys(("actuator_command",
                                   *(("esc_signal",) if used.model == "px4_pwm" else ()),
                                   *(("voltage",) if "MOT_BAT_VOLT_MAX" in used.parameters
                                     and float(used.parameters["MOT_BAT_VOLT_MAX"]) > 0
                                     else ()))))
    return ControlWrench(tau, "actuator_command", streams, tuple(notes), used.model,
                         dict(used.parameters))


def wrench_from_rotor_thrust(vehicle: Vehicle, thrust: FloatArray, drag: FloatArray
                             ) -> FloatArray:
    """τ (n, 6) of eq. (5) from per-rotor thrust T_i and drag-torque magnitude Q_i (n, N):
    ``Σ_i [n_i; r_i × n_i] T_i + [0; δ_i n_i] Q_i``."""
    axes = vehicle.axes
    a_t = np.vstack([axes.T, np.cross(vehicle.positions, axes).T])  # (6, N)
    a_q = np.vstack([np.zeros((3, vehicle.n_rotors)), (vehicle.spins[:, None] * axes).T])
    t, q = np.asarray(thrust, dtype=float), np.asarray(drag, dtype=float)
    out: FloatArray = t @ a_t.T + q @ a_q.T
    return out


def fast_control_wrench(
    vehicle: Vehicle,
    rotor_speed: FloatArray,
    rotor_accel: FloatArray | None = None,
    rotor_current: FloatArray | None = None,
) -> FloatArray:
    """:meth:`Vehicle.control_wrench` for long logs: the same eqs. (5)-(8), column by column.

    The wrench is ``Σ_i [n_i; r_i × n_i] T_i + [0; δ_i n_i] Q_i`` with T_i = k_T,i ω_i² and Q_i
    = k_Q,i ω_i² (+ I_r,i ω̇_i), or (K_q0 + K_q1 i) i from the currents; written as sums of
    contiguous columns (skipping zero coefficients) instead of tall-skinny matrix products,
    which are slow in numpy. Equal to :meth:`Vehicle.control_wrench` to rounding (tested).

    Args:
        vehicle: rotors and propulsion coefficients.
        rotor_speed: (n, N) ω (rad/s).
        rotor_accel: optional (n, N) ω̇ (rad/s²).
        rotor_current: optional (n, N) motor currents (A).

    Returns:
        (n, 6) [f; m] (N, N·m, body FRD), column-major.
    """
    w = np.asarray(rotor_speed, dtype=float)
    n_rot = vehicle.n_rotors
    axes = vehicle.axes
    lever = np.cross(vehicle.positions, axes)
    a_t = np.vstack([axes.T, lever.T])  # (6, N): per unit thrust
    a_q = np.vstack([np.zeros((3, n_rot)), (vehicle.spins[:, None] * axes).T])  # per unit Q
    kt = vehicle.k_t
    q_model = None
    if rotor_current is None:
        kq = vehicle.k_q
        ir = vehicle.i_r
    else:
        q_model = vehicle.motor_torque(np.asarray(rotor_current, dtype=float))
    out = np.zeros((6, w.shape[0]))
    for i in range(n_rot):
        w2 = w[:, i] * w[:, i]
        thrust = kt[i] * w2
        if q_model is not None:
            q = np.ascontiguousarray(q_model[:, i])
        else:
            q = kq[i] * w2
            if rotor_accel is not None and ir[i] != 0.0:
                q += ir[i] * np.asarray(rotor_accel, dtype=float)[:, i]
        for j in range(6):
            if a_t[j, i] != 0.0:
                out[j] += a_t[j, i] * thrust
            if a_q[j, i] != 0.0:
                out[j] += a_q[j, i] * q
    return out.T


def _require_propulsion(vehicle: Vehicle, torque_model: str) -> None:
    """Raise VehicleError when the coefficients a torque model needs are absent."""
    _ = vehicle.k_t  # raises naming the group and key
    if torque_model == "current":
        vehicle.motor_torque(np.ones((1, vehicle.n_rotors)))
    else:
        _ = vehicle.k_q


def estimator_input(
    flight: Flight,
    vehicle: Vehicle,
    method: str = "hybrid",
    torque_model: str = "speed",
) -> tuple[EstimatorInput, ControlWrench]:
    """Gather the estimator's signals from a Flight.

    Raises:
        StreamMissing: no IMU or attitude; no velocity (nor position) for ``momentum``; no
            rotor speeds (see :func:`control_wrench_from_flight`).
    """
    if method not in METHODS:
        raise ConfigError(f"`method`: expected one of {', '.join(METHODS)}, got {method!r}",
                          param="method")
    flight.require(["imu"], "external-wrench estimation (accelerometer and gyro)")
    flight.require(["attitude"], "external-wrench estimation (gravity direction, CoG torque)")
    velocity = None
    notes: list[str] = []
    if method == "momentum":
        if flight.has("velocity"):
            velocity = np.asarray(flight.data["velocity"], dtype=float)
        elif flight.has("position") and len(flight) > 2:
            velocity = np.gradient(np.asarray(flight.data["position"], dtype=float),
                                   flight.dt, axis=0, edge_order=2)
            notes.append("`method` momentum: no velocity stream; using the numerical "
                         "derivative of the position stream")
        else:
            have = ", ".join(sorted(flight.data)) or "none"
            raise StreamMissing(
                f"{_where(flight)}: `method` momentum needs the translational velocity "
                "(stream velocity, e.g. nav_msgs/Odometry twist or motion capture) or at least "
                f"the position; the log provides neither (streams present: {have}); use "
                "`method` hybrid, which needs only the IMU"
            )
    cw = control_wrench_from_flight(flight, vehicle, torque_model)
    if notes:
        cw = replace(cw, notes=(*cw.notes, *notes))
    inp = EstimatorInput(
        t=np.asarray(flight.t, dtype=float),
        accel=np.asarray(flight.accel, dtype=float),
        gyro=np.asarray(flight.gyro, dtype=float),
        attitude=np.asarray(flight.attitude, dtype=float),
        tau=cw.tau,
        velocity=velocity,
        t0_ns=flight.t0_ns,
    )
    return inp, cw
