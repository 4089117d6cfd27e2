"""External-wrench estimation, section IV of the paper: eqs. (10)-(15) and Fig. 3.

Three estimators, each a first-order low-pass reconstruction of the external wrench τ_e = [f_e; m_e]
(body FRD, N and N·m) with per-axis gains K_I,f (force) and K_I,m (torque), in 1/s:

``momentum`` (10)-(11)
    Residual of the generalised momentum. The rotational momentum is 𝓘ω; the translational one is
    taken in body coordinates, p_b = 𝓜 Rᵀṙ, whose dynamics are ṗ_b = 𝓜 g Rᵀe3 + f + f_e − ω × p_b,
    so that ρ̇ = K(f_e − ρ) is the low-pass of the *body-frame* force, the same quantity the other
    estimators return. Needs the velocity ṙ (world NED) from motion capture or odometry.
``acceleration`` (12)-(14)
    The algebraic wrench 𝓜a − f (the accelerometer measures a = Rᵀ(r̈ − g e3)) and
    𝓘ω̇ − m − m_g − (𝓘ω) × ω, passed through the filter (13). ω̇ is the backward difference of the
    gyro.
``hybrid`` (15), the default
    The accelerometer force row of (14) and the momentum-observer torque row of (10), written with
    the sign of (10): ρ = K(𝓘ω − ∫(m + m_g + (𝓘ω) × ω + ρ) dt − 𝓘ω(0)). The printed (15) has a minus
    before m̂_e inside the integral, which makes the residual diverge (see DESIGN.md, errata).

Discrete time. Every row obeys ẋ = K(u − x) for a measured input u, or the momentum form
ẋ = K(ṗ − w − x). Both are solved exactly over each sample interval h under a first-order hold
(the measured signals are taken linear between samples), which gives, with a = e^{−Kh},

    x_k = a x_{k−1} + b₁ u_k + b₀ u_{k−1},   b₁ = 1 − (1 − a)/(Kh),   b₀ = (1 − a)/(Kh) − a
    x_k = a x_{k−1} + (1 − a)(p_k − p_{k−1})/h − (b₁ w_k + b₀ w_{k−1})

and x_0 = 0: for a constant input u from t = 0, x_k = u (1 − e^{−K t_k}) exactly. The
vectorised :func:`estimate` runs these recursions with :func:`scipy.signal.lfilter`;
:class:`StreamingEstimator` runs the same arithmetic one sample at a time with Python floats
(for the simulator's reflexes, and as the reference the vectorised code is tested against).

The control wrench τ = [f; m] comes from the measured rotor speeds through B of (5), optionally
with the rotor-acceleration term I_r ω̇ of (7), or from the motor currents through (8): the three
yaw-torque models of Fig. 15 (:func:`control_wrench_from_flight`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import lfilter

from wrenchid.errors import ConfigError, DataError, StreamMissing
from wrenchid.frames import GRAVITY

if TYPE_CHECKING:
    from wrenchid.align import Flight
    from wrenchid.vehicle import Vehicle

__all__ = [
    "METHODS",
    "TORQUE_MODELS",
    "BiasReport",
    "ControlWrench",
    "EstimatorGains",
    "EstimatorInput",
    "Method",
    "StreamingEstimator",
    "TorqueModel",
    "WrenchEstimate",
    "bias_report",
    "control_wrench_from_flight",
    "estimate",
    "estimator_input",
    "fast_control_wrench",
    "first_order_coefficients",
    "first_order_lowpass",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

Method = Literal["hybrid", "momentum", "acceleration"]
TorqueModel = Literal["speed", "speed-accel", "current"]
METHODS: tuple[str, ...] = get_args(Method)
TORQUE_MODELS: tuple[str, ...] = get_args(TorqueModel)

_CHUNK = 1 << 13  # samples per block: keeps the working set in cache


def _gain_vector(value: ArrayLike, name: str) -> FloatArray:
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"gains: {name}: expected 1 or 3 positive numbers (1/s), got {value!r}"
                          ) from None
    if v.ndim == 0:
        v = np.repeat(v, 3)
    if v.shape != (3,):
        raise ConfigError(
            f"gains: {name}: expected 1 or 3 positive numbers (1/s), got {v.size} values"
        )
    if not np.all(np.isfinite(v)) or np.any(v <= 0):
        shown = ", ".join(f"{x:g}" for x in v)
        raise ConfigError(f"gains: {name}: expected positive finite gains (1/s), got {shown}")
    v = v.copy()
    v.setflags(write=False)
    return v


@dataclass(frozen=True, init=False, eq=False)
class EstimatorGains:
    """Per-axis estimator gains, the diagonals of K_I,f and K_I,m.

    Attributes:
        k_force: (3,) K_I,f (1/s): the bandwidth of the force estimate per body axis.
        k_torque: (3,) K_I,m (1/s): the bandwidth of the torque estimate per body axis.

    A scalar is accepted for either and applies to all three axes. Raises ConfigError for
    gains that are not positive and finite.
    """

    k_force: FloatArray
    k_torque: FloatArray

    def __init__(self, k_force: ArrayLike = 50.0, k_torque: ArrayLike = 30.0) -> None:
        object.__setattr__(self, "k_force", _gain_vector(k_force, "k_force"))
        object.__setattr__(self, "k_torque", _gain_vector(k_torque, "k_torque"))

    @property
    def k(self) -> FloatArray:
        """(6,) all gains, force then torque (1/s)."""
        return np.concatenate([self.k_force, self.k_torque])

    def __repr__(self) -> str:
        return (f"EstimatorGains(k_force={self.k_force.tolist()}, "
                f"k_torque={self.k_torque.tolist()})")

    def to_dict(self) -> dict[str, list[float]]:
        """JSON-ready gains."""
        return {"k_force": self.k_force.tolist(), "k_torque": self.k_torque.tolist()}


def first_order_coefficients(k: ArrayLike, dt: float) -> tuple[FloatArray, FloatArray,
                                                                  FloatArray, FloatArray]:
    """Exact discretisation of ẋ = K(u − x) under a first-order hold of u.

    Args:
        k: gains K (1/s), any shape.
        dt: sample interval h (s), positive.

    Returns:
        ``(a, c, b1, b0)`` shaped like ``k``: ``a = e^{−Kh}``, ``c = (1 − a)/h`` (the weight of
        a momentum increment), ``b1``, ``b0`` the weights of u_k and u_{k−1}.
    """
    kk = np.asarray(k, dtype=float)
    x = kk * dt
    one_minus_a = -np.expm1(-x)
    a = 1.0 - one_minus_a
    g = one_minus_a / x
    b1 = 1.0 - g
    b0 = g - a
    return a, one_minus_a / dt, b1, b0


def first_order_lowpass(u: ArrayLike, k: ArrayLike, dt: float) -> FloatArray:
    """The first-order low-pass x of eq. (11)/(13) of samples u, x_0 = 0.

    This is the reference the estimators are compared with: fed the *true* external wrench it
    gives what a perfect estimator with the same gains returns.

    Args:
        u: (n, k) samples on a uniform grid.
        k: (k,) or scalar gains (1/s).
        dt: sample interval (s).

    Returns:
        (n, k) filtered samples.
    """
    uu = np.asarray(u, dtype=float)
    single = uu.ndim == 1
    u2 = uu[:, None] if single else uu
    kk = np.broadcast_to(np.asarray(k, dtype=float), (u2.shape[1],))
    a, _, b1, b0 = first_order_coefficients(kk, dt)
    out = np.empty_like(u2)
    for j in range(u2.shape[1]):
        v = np.empty(u2.shape[0])
        v[0] = 0.0
        v[1:] = b1[j] * u2[1:, j] + b0[j] * u2[:-1, j]
        out[:, j] = lfilter([1.0], [1.0, -a[j]], v)
    return out[:, 0] if single else out


# ---- inputs ------------------------------------------------------------------------------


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
            or ``wrench_command``.
        streams: the Flight streams it was computed from.
        notes: warnings for the user (fallbacks, missing rotor inertia).
    """

    tau: FloatArray
    source: str
    streams: tuple[str, ...]
    notes: tuple[str, ...] = ()


def _where(flight: Flight) -> str:
    return str(flight.path) if flight.path is not None else "log"


def control_wrench_from_flight(
    flight: Flight, vehicle: Vehicle, torque_model: str = "speed"
) -> ControlWrench:
    """The control wrench τ of (5)-(8) on the flight's grid.

    ``speed``: B ω² from the measured rotor speeds. ``speed-accel``: adds I_r ω̇ of (7), with ω̇
    the central difference of the measured speeds. ``current``: thrust from k_T ω², drag torque
    from the motor currents through (8). When no measured rotor speeds are logged the commanded
    speeds (``actuator_command`` in rad/s) are used, and failing those the logged commanded
    wrench (``wrench_command``); the fallback is named in ``notes``.

    Raises:
        ConfigError: unknown torque model.
        StreamMissing: no stream the model can use; the message says what would be needed.
        VehicleError: the vehicle file lacks the coefficients the model needs.
    """
    if torque_model not in TORQUE_MODELS:
        raise ConfigError(
            f"--torque-model: expected one of {', '.join(TORQUE_MODELS)}, got {torque_model!r}"
        )
    where = _where(flight)
    notes: list[str] = []
    speed_name: str | None = None
    if flight.has("rotor_speed"):
        speed_name = "rotor_speed"
    elif flight.has("actuator_command") and torque_model != "current":
        unit = flight.sources["actuator_command"].unit
        if unit in ("rad/s", "rpm"):
            speed_name = "actuator_command"
            notes.append(
                "no measured rotor speeds in the log: using the commanded speeds "
                f"({flight.sources['actuator_command'].topic}); the motor lag is ignored, so "
                "fast changes show up as spurious external wrench"
            )
    if speed_name is None:
        if flight.has("wrench_command") and torque_model != "current":
            notes.append(
                "no measured or commanded rotor speeds in the log: using the logged commanded "
                f"control wrench ({flight.sources['wrench_command'].topic}); motor dynamics and "
                "propulsion-model errors then appear as external wrench"
            )
            tau = np.asarray(flight.data["wrench_command"], dtype=float)
            return ControlWrench(tau, "wrench_command", ("wrench_command",), tuple(notes))
        have = ", ".join(sorted(flight.data)) or "none"
        normalised = ""
        if flight.has("actuator_command"):
            normalised = (f"; its actuator_command ({flight.sources['actuator_command'].topic})"
                          " holds normalised commands, not rotor speeds, so it cannot give the "
                          "thrust")
        raise StreamMissing(
            f"{where}: the control wrench needs measured rotor speeds (stream rotor_speed: ESC "
            "telemetry or actuator_msgs/Actuators, in rad/s, RPM or eRPM with pole_pairs), or "
            "commanded rotor speeds in rad/s (actuator_command), or a commanded control wrench "
            f"(wrench_command); the log provides none of them (streams present: {have})"
            f"{normalised}; name a topic with --topic rotor_speed=TOPIC[:field]"
        )
    speeds = np.asarray(flight.data[speed_name], dtype=float)
    if flight.sources[speed_name].unit == "rpm" and speed_name == "actuator_command":
        speeds = speeds * (2.0 * math.pi / 60.0)
    if speeds.shape[1] != vehicle.n_rotors:
        raise DataError(
            f"{where}: {speed_name}: expected {vehicle.n_rotors} rotors (vehicle "
            f"{vehicle.name}), got {speeds.shape[1]} columns"
        )
    _require_propulsion(vehicle, torque_model)
    streams: tuple[str, ...] = (speed_name,)
    if torque_model == "current":
        flight.require(["rotor_current"], "--torque-model current")
        cur = np.asarray(flight.data["rotor_current"], dtype=float)
        if cur.shape[1] != vehicle.n_rotors:
            raise DataError(
                f"{where}: rotor_current: expected {vehicle.n_rotors} motors (vehicle "
                f"{vehicle.name}), got {cur.shape[1]} columns"
            )
        tau = fast_control_wrench(vehicle, speeds, rotor_current=cur)
        return ControlWrench(tau, "rotor_current", (*streams, "rotor_current"), tuple(notes))
    if torque_model == "speed-accel":
        if not np.any(vehicle.i_r > 0):
            notes.append(
                "--torque-model speed-accel: the vehicle file gives no rotor inertia i_r, so the "
                "rotor-acceleration term is zero (same as --torque-model speed)"
            )
        accel = np.gradient(speeds, flight.dt, axis=0, edge_order=2) if len(flight) > 2 \
            else np.zeros_like(speeds)
        tau = fast_control_wrench(vehicle, speeds, rotor_accel=accel)
        src = "rotor_speed+accel" if speed_name == "rotor_speed" else "actuator_command+accel"
        return ControlWrench(tau, src, streams, tuple(notes))
    tau = fast_control_wrench(vehicle, speeds)
    return ControlWrench(tau, speed_name, streams, tuple(notes))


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
        raise ConfigError(f"--estimator: expected one of {', '.join(METHODS)}, got {method!r}")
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
            notes.append("--estimator momentum: no velocity stream; using the numerical "
                         "derivative of the position stream")
        else:
            have = ", ".join(sorted(flight.data)) or "none"
            raise StreamMissing(
                f"{_where(flight)}: --estimator momentum needs the translational velocity "
                "(stream velocity, e.g. nav_msgs/Odometry twist or motion capture) or at least "
                f"the position; the log provides neither (streams present: {have}); use "
                "--estimator hybrid, which needs only the IMU"
            )
    cw = control_wrench_from_flight(flight, vehicle, torque_model)
    if notes:
        cw = ControlWrench(cw.tau, cw.source, cw.streams, (*cw.notes, *notes))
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


# ---- results -------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class WrenchEstimate:
    """The estimated external wrench on the flight's grid.

    Attributes:
        t: (n,) time (s) from the start of the log.
        force: (n, 3) f̂_e (N, body FRD).
        torque: (n, 3) m̂_e (N·m, body FRD, about the body origin).
        method: ``hybrid``, ``momentum`` or ``acceleration``.
        gains: the gains used.
        torque_model: how the control torque was obtained (``speed``, ``speed-accel``,
            ``current``, or ``given`` when τ was supplied directly).
        t0_ns: absolute stamp (ns) of t = 0.
    """

    t: FloatArray
    force: FloatArray
    torque: FloatArray
    method: str
    gains: EstimatorGains
    torque_model: str = "given"
    t0_ns: int = 0

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def dt(self) -> float:
        """Grid interval (s)."""
        return _grid_dt(self.t)

    @property
    def t_ns(self) -> NDArray[np.int64]:
        """(n,) absolute stamps (ns)."""
        return self.t0_ns + np.round(self.t * 1e9).astype(np.int64)

    def to_pandas(self) -> Any:
        """A DataFrame with columns ``t, t_ns, fe_x, fe_y, fe_z, me_x, me_y, me_z``."""
        import pandas as pd

        cols: dict[str, Any] = {"t": self.t, "t_ns": self.t_ns}
        for j, ax in enumerate("xyz"):
            cols[f"fe_{ax}"] = self.force[:, j]
        for j, ax in enumerate("xyz"):
            cols[f"me_{ax}"] = self.torque[:, j]
        return pd.DataFrame(cols)


# ---- vectorised estimators -----------------------------------------------------------------


def estimate(
    data: Flight | EstimatorInput,
    vehicle: Vehicle,
    gains: EstimatorGains | None = None,
    method: str = "hybrid",
    torque_model: str = "speed",
) -> WrenchEstimate:
    """Estimate the external wrench over a whole flight, vectorised over time.

    Args:
        data: a Flight (τ is computed from it with ``torque_model``) or an
            :class:`EstimatorInput` with τ already computed (``torque_model`` is then ignored).
        vehicle: mass 𝓜, inertia 𝓘, CoG r_g and the propulsion model.
        gains: K_I,f and K_I,m (default 50 and 30 1/s).
        method: ``hybrid`` (default), ``momentum`` or ``acceleration``.
        torque_model: ``speed``, ``speed-accel`` or ``current`` (Flight input only).

    Returns:
        The estimate; equal to what :class:`StreamingEstimator` returns sample by sample.
    """
    g = gains if gains is not None else EstimatorGains()
    if method not in METHODS:
        raise ConfigError(f"--estimator: expected one of {', '.join(METHODS)}, got {method!r}")
    if isinstance(data, EstimatorInput):
        inp, tm = data, "given"
    else:
        inp, _ = estimator_input(data, vehicle, method, torque_model)
        tm = torque_model
    if method == "momentum" and inp.velocity is None:
        raise StreamMissing("estimator input: --estimator momentum needs the velocity (m/s, "
                            "world NED), got none")
    dt = inp.dt
    core = _Core(vehicle, g, dt, method)
    n = inp.t.shape[0]
    # column-major results: each axis is one contiguous row, exposed as (n, 3) views
    force = np.empty((3, n))
    torque = np.empty((3, n))
    for lo in range(0, n, _CHUNK):
        hi = min(n, lo + _CHUNK)
        vel = inp.velocity[lo:hi] if inp.velocity is not None else None
        core.block(inp.accel[lo:hi], inp.gyro[lo:hi], inp.attitude[lo:hi], inp.tau[lo:hi], vel,
                   force[:, lo:hi], torque[:, lo:hi])
    return WrenchEstimate(inp.t, force.T, torque.T, method, g, tm, inp.t0_ns)


class _Core:
    """The block-wise vectorised recursions, in (k, 3) layout; states are carried between blocks.

    Each row is one :func:`scipy.signal.lfilter` call with the first-order-hold taps folded into
    the numerator, so a sample costs one pass per column; the DF2T state ``z`` of a column is
    ``b0 u_{k−1} + a x_{k−1}`` (low-pass rows) or the equivalent for the momentum rows.
    """

    def __init__(self, vehicle: Vehicle, gains: EstimatorGains, dt: float, method: str) -> None:
        self.mass = float(vehicle.mass)
        self.inertia_t = np.ascontiguousarray(np.asarray(vehicle.inertia, dtype=float).T)
        self.mg_cog = self.mass * GRAVITY * np.asarray(vehicle.cog, dtype=float)
        self.has_cog = bool(np.any(self.mg_cog != 0.0))
        self.dt = dt
        self.method = method
        self.force_coef = first_order_coefficients(gains.k_force, dt)
        self.torque_coef = first_order_coefficients(gains.k_torque, dt)
        self.first = True
        self.zf = np.zeros(3)  # DF2T states of the force and torque rows
        self.zm = np.zeros(3)
        self.gyro_prev = np.zeros(3)

    def block(
        self,
        accel: FloatArray,
        gyro: FloatArray,
        attitude: FloatArray,
        tau: FloatArray,
        velocity: FloatArray | None,
        force: FloatArray,
        torque: FloatArray,
    ) -> None:
        """Fill ``force`` and ``torque`` (3, k) for one block of (k, ·) samples."""
        need_q = self.has_cog or self.method == "momentum"
        if need_q:
            norm = np.sqrt(np.einsum("ij,ij->i", attitude, attitude))
            qw, qx, qy, qz = (attitude[:, i] / norm for i in range(4))
        f_ctrl = tau[:, :3]
        # torque row: p = 𝓘ω, w = m + m_g + (𝓘ω) × ω
        p_m = _times(gyro, self.inertia_t)
        w_m = _cross(p_m, gyro)
        w_m += tau[:, 3:]
        if self.has_cog:
            e3b = _gravity_in_body(qw, qx, qy, qz)
            w_m += _cross(np.broadcast_to(self.mg_cog, e3b.shape), e3b)
        if self.method == "acceleration":
            d = np.empty_like(gyro)
            d[1:] = gyro[1:] - gyro[:-1]
            d[0] = 0.0 if self.first else gyro[0] - self.gyro_prev
            u_m = _times(d, self.inertia_t) / self.dt
            u_m -= w_m
            self.zm = self._lowpass(u_m, self.torque_coef, self.zm, torque)
        else:
            self.zm = self._momentum(p_m, w_m, self.torque_coef, self.zm, torque)
        self.gyro_prev = gyro[-1].copy()
        # force row
        if self.method == "momentum":
            assert velocity is not None
            p_f = _to_body(qw, qx, qy, qz, velocity)
            p_f *= self.mass
            w_f = _gravity_in_body(qw, qx, qy, qz)
            w_f *= self.mass * GRAVITY
            w_f += f_ctrl
            w_f -= _cross(gyro, p_f)
            self.zf = self._momentum(p_f, w_f, self.force_coef, self.zf, force)
        else:
            u_f = accel * self.mass
            u_f -= f_ctrl
            self.zf = self._lowpass(u_f, self.force_coef, self.zf, force)
        self.first = False

    def _lowpass(self, u: FloatArray, coef: tuple[FloatArray, ...], z: FloatArray,
                 out: FloatArray) -> FloatArray:
        """x_k = a x_{k−1} + b1 u_k + b0 u_{k−1}; x_0 = 0 on the first block."""
        a, _, b1, b0 = coef
        zf = np.empty(3)
        for j in range(3):
            zi = -b1[j] * u[0, j] if self.first else z[j]
            out[j], zo = lfilter([b1[j], b0[j]], [1.0, -a[j]], u[:, j], zi=[zi])
            zf[j] = zo[0]
        return zf

    def _momentum(self, p: FloatArray, w: FloatArray, coef: tuple[FloatArray, ...],
                  z: FloatArray, out: FloatArray) -> FloatArray:
        """x_k = a x_{k−1} + c (p_k − p_{k−1}) − b1 w_k − b0 w_{k−1}; x_0 = 0 on the first block.

        With s = c p − b1 w and r = −c p − b0 w the input is s_k + r_{k−1}: the DF2T state
        carries r_{k−1} + a x_{k−1}, and the filter runs on s with the delayed r added once.
        """
        a, c, b1, b0 = coef
        zf = np.empty(3)
        for j in range(3):
            s = c[j] * p[:, j] - b1[j] * w[:, j]
            r = -c[j] * p[:, j] - b0[j] * w[:, j]
            v = s.copy()
            v[1:] += r[:-1]
            if self.first:
                v[0] = 0.0
            else:
                v[0] += z[j]
            out[j], zo = lfilter([1.0], [1.0, -a[j]], v, zi=[0.0])
            zf[j] = r[-1] + zo[0]
        return zf


def _times(x: FloatArray, m_t: FloatArray) -> FloatArray:
    """x @ m_t for (k, 3) rows and a 3x3 matrix, as column sums (skipping zeros)."""
    out = np.zeros((x.shape[0], 3))
    for j in range(3):
        for i in range(3):
            c = m_t[i, j]
            if c != 0.0:
                out[:, j] += c * x[:, i]
    return out


def _gravity_in_body(w: FloatArray, x: FloatArray, y: FloatArray, z: FloatArray) -> FloatArray:
    """(k, 3) Rᵀe3, the third row of R, from unit quaternion components (k,)."""
    out = np.empty((w.shape[0], 3))
    out[:, 0] = 2.0 * (x * z - w * y)
    out[:, 1] = 2.0 * (y * z + w * x)
    out[:, 2] = 1.0 - 2.0 * (x * x + y * y)
    return out


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise cross product of (k, 3) arrays."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _to_body(w: FloatArray, x: FloatArray, y: FloatArray, z: FloatArray,
             v: FloatArray) -> FloatArray:
    """(k, 3) Rᵀ v for world vectors v (k, 3) and unit quaternion components (k,)."""
    # rotate by the conjugate quaternion: t = 2 q̄v × v, v' = v + w t + q̄v × t
    qx, qy, qz = -x, -y, -z
    v0, v1, v2 = v[:, 0], v[:, 1], v[:, 2]
    tx = 2.0 * (qy * v2 - qz * v1)
    ty = 2.0 * (qz * v0 - qx * v2)
    tz = 2.0 * (qx * v1 - qy * v0)
    out = np.empty((w.shape[0], 3))
    out[:, 0] = v0 + w * tx + (qy * tz - qz * ty)
    out[:, 1] = v1 + w * ty + (qz * tx - qx * tz)
    out[:, 2] = v2 + w * tz + (qx * ty - qy * tx)
    return out


# ---- streaming estimator -------------------------------------------------------------------


def _floats(v: Any, n: int, name: str) -> list[float]:
    out = v.tolist() if isinstance(v, np.ndarray) else [float(x) for x in v]
    if len(out) != n:
        raise DataError(f"StreamingEstimator.step: {name}: expected {n} values, got {len(out)}")
    return [float(x) for x in out]


class StreamingEstimator:
    """The estimator run one sample at a time, for online use (the simulator's reflexes).

    Same recursions and coefficients as :func:`estimate`; the two agree to rounding. A step
    costs a few microseconds (plain Python floats).

    Args:
        vehicle: mass, inertia and CoG.
        gains: K_I,f and K_I,m.
        dt: sample interval (s).
        method: ``hybrid`` (default), ``momentum`` or ``acceleration``.
    """

    def __init__(self, vehicle: Vehicle, gains: EstimatorGains, dt: float,
                 method: str = "hybrid") -> None:
        if method not in METHODS:
            raise ConfigError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
        if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
            raise ConfigError(f"dt: expected a positive sample interval (s), got {dt!r}")
        self.vehicle = vehicle
        self.gains = gains
        self.dt = float(dt)
        self.method = method
        self._mass = float(vehicle.mass)
        self._inertia = [[float(x) for x in row] for row in np.asarray(vehicle.inertia)]
        mgc = self._mass * GRAVITY * np.asarray(vehicle.cog, dtype=float)
        self._mg_cog = [float(x) for x in mgc]
        af, cf, b1f, b0f = first_order_coefficients(gains.k_force, self.dt)
        am, cm, b1m, b0m = first_order_coefficients(gains.k_torque, self.dt)
        self._cf = [af.tolist(), cf.tolist(), b1f.tolist(), b0f.tolist()]
        self._cm = [am.tolist(), cm.tolist(), b1m.tolist(), b0m.tolist()]
        self.reset()

    def reset(self) -> None:
        """Restart from rest: zero estimate, no previous sample."""
        self._k = 0
        self._xf = [0.0, 0.0, 0.0]
        self._xm = [0.0, 0.0, 0.0]
        self._uf = [0.0, 0.0, 0.0]
        self._um = [0.0, 0.0, 0.0]
        self._pf = [0.0, 0.0, 0.0]
        self._pm = [0.0, 0.0, 0.0]
        self._gyro = [0.0, 0.0, 0.0]

    @property
    def force(self) -> FloatArray:
        """(3,) the latest f̂_e (N, body FRD)."""
        return np.array(self._xf)

    @property
    def torque(self) -> FloatArray:
        """(3,) the latest m̂_e (N·m, body FRD)."""
        return np.array(self._xm)

    def step(
        self,
        accel: ArrayLike,
        gyro: ArrayLike,
        attitude_q: ArrayLike,
        tau: ArrayLike,
        velocity_world: ArrayLike | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """Advance by one sample.

        Args:
            accel: (3,) specific force a (m/s², body FRD).
            gyro: (3,) angular velocity ω (rad/s, body FRD).
            attitude_q: (4,) quaternion (w, x, y, z), body FRD to world NED.
            tau: (6,) control wrench [f; m] (N, N·m, body FRD) from the caller's torque model.
            velocity_world: (3,) ṙ (m/s, world NED); required by ``momentum``.

        Returns:
            ``(f_e_hat (3,), m_e_hat (3,))`` (N, N·m, body FRD).
        """
        ax, ay, az = _floats(accel, 3, "accel")
        ox, oy, oz = _floats(gyro, 3, "gyro")
        qw, qx, qy, qz = _floats(attitude_q, 4, "attitude_q")
        fx, fy, fz, mx, my, mz = _floats(tau, 6, "tau")
        nq = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        qw, qx, qy, qz = qw / nq, qx / nq, qy / nq, qz / nq
        gx = 2.0 * (qx * qz - qw * qy)
        gy = 2.0 * (qy * qz + qw * qx)
        gz = 1.0 - 2.0 * (qx * qx + qy * qy)
        i_ = self._inertia
        px = i_[0][0] * ox + i_[0][1] * oy + i_[0][2] * oz
        py = i_[1][0] * ox + i_[1][1] * oy + i_[1][2] * oz
        pz = i_[2][0] * ox + i_[2][1] * oy + i_[2][2] * oz
        wm = [mx + (py * oz - pz * oy), my + (pz * ox - px * oz), mz + (px * oy - py * ox)]
        cx, cy, cz = self._mg_cog
        if cx != 0.0 or cy != 0.0 or cz != 0.0:
            wm[0] += cy * gz - cz * gy
            wm[1] += cz * gx - cx * gz
            wm[2] += cx * gy - cy * gx
        first = self._k == 0
        a_m, c_m, b1m, b0m = self._cm
        if self.method == "acceleration":
            if first:
                dx = dy = dz = 0.0
            else:
                dx = (ox - self._gyro[0]) / self.dt
                dy = (oy - self._gyro[1]) / self.dt
                dz = (oz - self._gyro[2]) / self.dt
            um = [i_[0][0] * dx + i_[0][1] * dy + i_[0][2] * dz - wm[0],
                  i_[1][0] * dx + i_[1][1] * dy + i_[1][2] * dz - wm[1],
                  i_[2][0] * dx + i_[2][1] * dy + i_[2][2] * dz - wm[2]]
            if not first:
                self._xm = [a_m[j] * self._xm[j] + (b1m[j] * um[j] + b0m[j] * self._um[j])
                            for j in range(3)]
            self._um = um
        else:
            pm = [px, py, pz]
            if not first:
                self._xm = [a_m[j] * self._xm[j] + (c_m[j] * (pm[j] - self._pm[j])
                                                    - (b1m[j] * wm[j] + b0m[j] * self._um[j]))
                            for j in range(3)]
            self._um = wm
            self._pm = pm
        self._gyro = [ox, oy, oz]

        a_f, c_f, b1f, b0f = self._cf
        mass = self._mass
        if self.method == "momentum":
            if velocity_world is None:
                raise ConfigError("StreamingEstimator(method='momentum').step: expected "
                                  "velocity_world (m/s, world NED), got None")
            vx, vy, vz = _floats(velocity_world, 3, "velocity_world")
            # Rᵀ v with the conjugate quaternion
            sx, sy, sz = -qx, -qy, -qz
            tx = 2.0 * (sy * vz - sz * vy)
            ty = 2.0 * (sz * vx - sx * vz)
            tz = 2.0 * (sx * vy - sy * vx)
            bx = vx + qw * tx + (sy * tz - sz * ty)
            by = vy + qw * ty + (sz * tx - sx * tz)
            bz = vz + qw * tz + (sx * ty - sy * tx)
            pf = [mass * bx, mass * by, mass * bz]
            mg = mass * GRAVITY
            wf = [mg * gx + fx - (oy * pf[2] - oz * pf[1]),
                  mg * gy + fy - (oz * pf[0] - ox * pf[2]),
                  mg * gz + fz - (ox * pf[1] - oy * pf[0])]
            if not first:
                self._xf = [a_f[j] * self._xf[j] + (c_f[j] * (pf[j] - self._pf[j])
                                                    - (b1f[j] * wf[j] + b0f[j] * self._uf[j]))
                            for j in range(3)]
            self._uf = wf
            self._pf = pf
        else:
            uf = [mass * ax - fx, mass * ay - fy, mass * az - fz]
            if not first:
                self._xf = [a_f[j] * self._xf[j] + (b1f[j] * uf[j] + b0f[j] * self._uf[j])
                            for j in range(3)]
            self._uf = uf
        self._k += 1
        return np.array(self._xf), np.array(self._xm)


# ---- free-flight bias ----------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class BiasReport:
    """Mean and spread of the estimate where nothing touches the vehicle.

    Attributes:
        mean: (6,) mean of [f̂_e; m̂_e] (N, N·m, body FRD).
        std: (6,) standard deviation of the same.
        p95: (6,) 95th percentile of |f̂_e|, |m̂_e| per axis (from at most 2e5 evenly spaced
            samples).
        n_samples: samples used.
        duration_s: time covered by the samples used (s).
    """

    mean: FloatArray
    std: FloatArray
    p95: FloatArray
    n_samples: int
    duration_s: float
    columns: tuple[str, ...] = field(
        default=("fe_x", "fe_y", "fe_z", "me_x", "me_y", "me_z"))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready report."""
        def vals(a: FloatArray) -> dict[str, float | None]:
            return {c: (float(v) if np.isfinite(v) else None)
                    for c, v in zip(self.columns, a, strict=True)}
        return {"mean": vals(self.mean), "std": vals(self.std), "p95_abs": vals(self.p95),
                "n_samples": self.n_samples, "duration_s": self.duration_s}


def bias_report(est: WrenchEstimate, free: BoolArray | None = None,
                settle_s: float | None = None) -> BiasReport:
    """Free-flight bias: statistics of the estimate over the samples marked ``free``.

    Args:
        est: the estimate.
        free: (n,) True where the vehicle flies without contact (default: every sample).
        settle_s: samples before this time are skipped (default 5 time constants of the
            slowest gain, the estimator's start-up transient).
    """
    n = len(est)
    mask = np.ones(n, dtype=bool) if free is None else np.asarray(free, dtype=bool).copy()
    if settle_s is None:
        settle_s = 5.0 / float(min(est.gains.k_force.min(), est.gains.k_torque.min()))
    mask &= est.t >= est.t[0] + settle_s
    count = int(np.count_nonzero(mask))
    if count == 0:
        nan = np.full(6, np.nan)
        return BiasReport(nan, nan, nan, 0, 0.0)
    dt = est.dt if n > 1 else 0.0
    idx = np.flatnonzero(mask)
    sub = idx[:: max(1, -(-idx.size // 200_000))]  # the percentile from at most 2e5 samples
    cols = [est.force[:, j] for j in range(3)] + [est.torque[:, j] for j in range(3)]
    mean = np.array([float(np.mean(c, where=mask)) for c in cols])
    std = np.array([float(np.std(c, where=mask)) for c in cols])
    p95 = np.array([float(np.percentile(np.abs(c[sub]), 95)) for c in cols])
    return BiasReport(mean, std, p95, count, float(count * dt))

