"""The simulation loop: physics, online sensors, estimator, detector and controller.

Each tick k (t_k = k Δt, Δt = 1 / rate):

1. the true state x_k, the wrench parts at x_k and their means over the period that ended at
   t_k are recorded (the truth),
2. the sensors whose samples are stamped at tick k deliver them (rates, noise, bias, latency
   from :mod:`wrenchid.sim.sensors`; the IMU reports the mean specific force and body rate
   over its sample interval, the ESC telemetry the mean rotor speeds),
3. the online external-wrench estimator (:class:`wrenchid.estimate.StreamingEstimator`, the
   same code ``wrenchid replay`` uses) and the collision detector
   (:class:`wrenchid.detect.StreamingDetector`) take the measured IMU, attitude and the control
   wrench computed from the measured rotor speeds (τ = B ω²),
4. the controller (:class:`wrenchid.sim.interface.Controller`) returns the rotor speed commands
   (or an open-loop schedule does, for stand tests),
5. the compiled physics advances to t_{k+1} holding the commands.

The result, :class:`SimResult`, holds the truth arrays; the logged sensor streams are rebuilt from
them with the very noise the controller saw (:meth:`SimResult.streams`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np
from numba import njit
from numpy.typing import NDArray

from wrenchid.errors import ConfigError
from wrenchid.frames import GRAVITY, quat_to_matrix
from wrenchid.sim.contact import Plane
from wrenchid.sim.forces import AppliedForce
from wrenchid.sim.interface import ControlInput, Controller, Reference
from wrenchid.sim.kernel import advance
from wrenchid.sim.physics import OUT, Physics, motor_current
from wrenchid.sim.sensors import SensorSuite, noisy_quaternions, sensor_rng, window_mean
from wrenchid.sim.trajectory import Trajectory
from wrenchid.sim.wind import WindModel
from wrenchid.vehicle import Vehicle

__all__ = [
    "OnlineDetector",
    "OnlineEstimator",
    "Scenario",
    "SimResult",
    "simulate",
]

FloatArray = NDArray[np.float64]

_MEAN_SF = OUT.MEAN_SPECIFIC_FORCE.start
_OUT_LEN = OUT.LEN
"""Column of the mean specific force; the mean body rate follows it (``OUT.MEAN_OMEGA``)."""

START_NS = 1_513_209_600_000_000_000
"""Default absolute stamp (ns) of t = 0 in simulated logs: 2017-12-14T00:00:00Z (``simulate``'s
``start_ns`` moves it)."""


class OnlineEstimator(Protocol):
    """What the loop needs of an online estimator (StreamingEstimator fits)."""

    def step(self, accel: Any, gyro: Any, attitude_q: Any, tau: Any,
             velocity_world: Any = None) -> tuple[FloatArray, FloatArray]:
        """One sample: returns (f̂_e, m̂_e) in the body frame."""
        ...


class OnlineDetector(Protocol):
    """What the loop needs of an online detector (StreamingDetector fits)."""

    def step(self, f_hat: Any) -> Any:
        """One sample: returns an object with ``hp``, ``cd``, ``cd0``, ``contact``."""
        ...


@dataclass
class Scenario:
    """Everything one simulation needs.

    Attributes:
        name: scenario name (``hover``, ``wall``, ...).
        description: one line for the summary and the truth metadata.
        vehicle: the true vehicle.
        duration: simulated time (s).
        rate_hz: tick rate of the loop (Hz): physics period, control rate and the fastest sensor.
        planes: contact planes (walls, floor).
        applied: loads and pushes.
        wind: the wind model.
        fixed: True for a vehicle bolted to a force-torque sensor.
        position, velocity, yaw: initial pose (NED, m, m/s, rad).
        rotor_speed: initial rotor speeds (rad/s); None gives hover speeds in flight, 0 fixed.
        reference: the desired motion handed to the controller.
        controller: a Controller, or a factory ``(vehicle, dt) -> Controller``; None for open loop.
        commands: open-loop rotor commands ``(t (n,)) -> (n, N)`` (rad/s) when no controller.
        estimator: online estimator, or a factory ``(vehicle, dt) -> estimator``; None: no
            online estimate (zeros reach the controller).
        detector: online detector, or a factory ``dt -> detector``; None: no detection.
        sensors: sensor models.
        nominal: the vehicle the controller and estimator believe in (default: the truth).
        log: what the log holds of the rotors (:data:`wrenchid.sim.faults.LOG_KINDS`):
            ``speeds`` (measured and commanded speeds, currents) or ``commands`` (normalised
            thrust commands only, as a vehicle with PWM ESCs logs them).
        metadata: extra key-values for the truth file (reaction, parameters...).
    """

    name: str
    description: str
    vehicle: Vehicle
    duration: float
    rate_hz: float = 1000.0
    planes: tuple[Plane, ...] = ()
    applied: tuple[AppliedForce, ...] = ()
    wind: WindModel = field(default_factory=WindModel)
    fixed: bool = False
    position: tuple[float, float, float] = (0.0, 0.0, -1.0)
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw: float = 0.0
    rotor_speed: FloatArray | None = None
    reference: Trajectory | None = None
    controller: Any = None
    commands: Callable[[FloatArray], FloatArray] | None = None
    estimator: Any = None
    detector: Any = None
    sensors: SensorSuite = field(default_factory=SensorSuite)
    nominal: Vehicle | None = None
    log: str = "speeds"
    metadata: dict[str, Any] = field(default_factory=dict)


@dataclass
class SimResult:
    """The outcome of one run: the truth at every tick, plus what is needed to rebuild the logs.

    Attributes:
        scenario: the scenario that was run.
        seed: the seed.
        dt: tick (s).
        t: (n,) times (s).
        state: (n, 13 + N) true state at each tick.
        out: (n, 76 + 3N) kernel outputs at each tick (:class:`wrenchid.sim.physics.OUT`:
            wrench parts at the tick and their means over the period ending there, contact
            data, ω̇ at the tick, mean rotor speeds and mean motor currents of the period).
        command: (n, N) rotor commands applied from each tick.
        wrench_command: (n, 6) commanded control wrench.
        estimate: (n, 6) online f̂_e, m̂_e (zeros without an estimator).
        detector: (n, 3) high-pass force; ``flags`` (n, 3) bool cd, cd0, contact.
        wind: (n, 3) wind velocity (m/s, NED).
        reflex: (n,) reflex state names, ``saturated`` (n,) bool.
        noise: the pre-drawn sensor noise by sensor name (what the controller saw).
        mount: (n, 6) wrench the mount applies to a fixed vehicle (body origin), the mean over
            the period ending at each tick (what its F/T sensor integrates); zeros in flight.
        measured: the online sensor samples by measurement tick (NaN between samples):
            ``imu``, ``attitude``, ``position``, ``velocity``, ``rotor_speed``.
        start_ns: absolute stamp (ns) of t = 0.
    """

    scenario: Scenario
    seed: int
    dt: float
    t: FloatArray
    state: FloatArray
    out: FloatArray
    command: FloatArray
    wrench_command: FloatArray
    estimate: FloatArray
    detector: FloatArray
    flags: NDArray[np.bool_]
    wind: FloatArray
    reflex: NDArray[np.str_]
    saturated: NDArray[np.bool_]
    noise: dict[str, FloatArray]
    mount: FloatArray
    measured: dict[str, FloatArray] = field(default_factory=dict)
    current_saturated: int = 0
    start_ns: int = START_NS
    _current: FloatArray | None = None

    @property
    def n(self) -> int:
        """Number of ticks."""
        return int(self.t.shape[0])

    @property
    def vehicle(self) -> Vehicle:
        """The true vehicle."""
        return self.scenario.vehicle

    @property
    def t_ns(self) -> NDArray[np.int64]:
        """(n,) absolute stamps (ns)."""
        step = round(self.dt * 1e9)
        return self.start_ns + np.arange(self.n, dtype=np.int64) * step

    @property
    def external_wrench(self) -> FloatArray:
        """(n, 6) total true external wrench (body FRD, about the body origin): the impulse of
        each part over the period ending at the tick divided by the period, plus the mount
        wrench of a fixed vehicle, the same period mean (what its F/T sensor integrates)."""
        o = self.out
        f = (o[:, OUT.MEAN_F_CONTACT] + o[:, OUT.MEAN_F_WIND] + o[:, OUT.MEAN_F_LOAD]
             + o[:, OUT.MEAN_F_PUSH])
        m = (o[:, OUT.MEAN_M_CONTACT] + o[:, OUT.MEAN_M_WIND] + o[:, OUT.MEAN_M_LOAD]
             + o[:, OUT.MEAN_M_PUSH])
        return np.hstack([f, m]) + self.mount

    def _has_current_model(self) -> bool:
        v = self.vehicle
        return all(v.propulsion[r.group].k_q0 is not None for r in v.rotors)

    def rotor_current(self) -> FloatArray | None:
        """(n, N) true motor currents from eq. (8) at the ticks (the rotor torque there, with
        the rotor acceleration of the period that ended), or None when the vehicle has no
        K_q0."""
        if self._current is None:
            if not self._has_current_model():
                return None
            v = self.vehicle
            self._current, self.current_saturated = motor_current(
                v, self.state[:, 13:], self.out[:, OUT.rotor_accel(v.n_rotors)])
        return self._current

    def mean_rotor_current(self) -> FloatArray | None:
        """(n, N) motor currents of (8) averaged over the period ending at each tick (A), what
        the ESC current sense integrates; None when the vehicle has no K_q0."""
        if not self._has_current_model():
            return None
        return self.out[:, OUT.mean_current(self.vehicle.n_rotors)]

    @property
    def mean_rotor_speed(self) -> FloatArray:
        """(n, N) rotor speeds averaged over the period ending at each tick (rad/s), what the
        ESC telemetry integrates."""
        return self.out[:, OUT.mean_rotor_speed(self.vehicle.n_rotors)]

    @property
    def collisions(self) -> int:
        """Number of separate contact episodes with planes other than the floor."""
        plane = self.out[:, OUT.PLANE].astype(int)
        names = [p.name for p in self.scenario.planes]
        hit = np.array([p >= 0 and names[p] != "floor" for p in plane], dtype=bool)
        if not hit.any():
            return 0
        # episodes separated by at least 50 ms without contact
        gap = max(1, round(0.05 / self.dt))
        idx = np.flatnonzero(hit)
        return int(1 + np.count_nonzero(np.diff(idx) > gap))


def _resolve(obj: Any, *args: Any) -> Any:
    if obj is None:
        return None
    if isinstance(obj, type) or (
        callable(obj) and not hasattr(obj, "step") and not hasattr(obj, "update")
    ):
        return obj(*args)
    return obj


def simulate(
    scenario: Scenario,
    seed: int = 0,
    progress: Callable[[float], None] | None = None,
    start_ns: int = START_NS,
) -> SimResult:
    """Run a scenario.

    Args:
        scenario: what to simulate.
        seed: seeds every random draw (noise, turbulence): the same seed gives identical arrays.
        progress: called with the simulated time (s) about a hundred times during the run.
        start_ns: absolute stamp (ns since the Unix epoch, UTC) of t = 0: every log stamp and
            the truth's ``t_ns`` count from it (default 2017-12-14T00:00:00Z). It moves only
            the clock: the same seed gives the same values at any start.

    Raises:
        ConfigError: inconsistent rates, no controller and no commands, bad durations, a start
            stamp that is not a non-negative integer.
        VehicleError: a vehicle without the coefficients the simulation needs.
    """
    start = _start_stamp(start_ns)
    sc = replace(scenario, sensors=scenario.sensors.with_rate(scenario.rate_hz))
    dt, n = _ticks(sc, start)
    vehicle = sc.vehicle
    nominal = sc.nominal or vehicle
    physics = Physics.build(vehicle, sc.planes, sc.applied, fixed=sc.fixed)
    controller: Controller | None = _resolve(sc.controller, nominal, dt)
    if controller is None and sc.commands is None:
        raise ConfigError(f"scenario {sc.name}: expected a controller or open-loop commands")
    estimator: OnlineEstimator | None = _resolve(sc.estimator, nominal, dt)
    detector: OnlineDetector | None = _resolve(sc.detector, dt)
    t: FloatArray = np.arange(n, dtype=np.float64) * dt
    wind = sc.wind.sample(n, dt, sensor_rng(seed, "wind"))
    open_loop = sc.commands(t) if controller is None and sc.commands is not None else None
    if open_loop is not None and open_loop.shape != (n, vehicle.n_rotors):
        raise ConfigError(f"scenario {sc.name}: commands: expected shape "
                          f"{(n, vehicle.n_rotors)}, got {open_loop.shape}")
    noise = _draw_noise(seed, n, vehicle.n_rotors)
    x = physics.initial_state(position=sc.position, velocity=sc.velocity,
                              attitude=_yaw_quat(sc.yaw))
    if sc.rotor_speed is not None:
        x[13:] = sc.rotor_speed
    elif not sc.fixed:
        x[13:] = vehicle.hover_speeds()
    physics.evaluate(x, x[13:].copy(), 0.0, wind[0])
    if controller is not None:
        controller.reset(0.0, np.asarray(sc.position, dtype=float), sc.yaw)
    run = _Run(sc, physics, controller, estimator, detector, open_loop,
               _references(sc, t, n), wind, _Online.pack(sc.sensors, float(sc.rate_hz), noise,
                                                         n, vehicle.n_rotors),
               nominal.allocation(), dt, n, progress)
    trace = _loop(run, x)
    return SimResult(
        scenario=sc, seed=seed, dt=dt, t=t, state=trace.state, out=trace.outs,
        command=trace.commands, wrench_command=trace.wcmd, wind=wind, noise=noise,
        mount=_mount_wrench(sc, trace.state, trace.outs), start_ns=start,
        measured={"imu": trace.meas[:, 0:6], "attitude": trace.meas[:, 6:10],
                  "position": trace.meas[:, 10:13], "velocity": trace.meas[:, 13:16],
                  "rotor_speed": trace.meas[:, 16:]},
        **trace.online_arrays(n),
    )


def _start_stamp(start_ns: int) -> int:
    """``start_ns`` checked: a non-negative integer."""
    if isinstance(start_ns, bool) or not isinstance(start_ns, (int, np.integer)):
        raise ConfigError(f"`start_ns`: expected integer nanoseconds, got {start_ns!r}",
                          param="start_ns")
    start = int(start_ns)
    if start < 0:
        raise ConfigError(f"`start_ns`: expected a stamp at or after 1970-01-01T00:00:00Z, got "
                          f"{start}", param="start_ns")
    return start


def _ticks(sc: Scenario, start: int) -> tuple[float, int]:
    """The tick (s) and the number of ticks of a scenario starting at ``start`` (ns)."""
    if sc.duration <= 0 or not math.isfinite(sc.duration):
        raise ConfigError(f"`duration`: expected a positive time (s), got {sc.duration}",
                          param="duration")
    rate = float(sc.rate_hz)
    dt = 1.0 / rate
    if abs(round(dt * 1e9) - dt * 1e9) > 1e-6:
        raise ConfigError(f"`rate`: expected a rate whose period is a whole number of "
                          f"nanoseconds (e.g. 250, 500, 1000 Hz), got {rate:g} Hz", param="rate")
    n = round(sc.duration * rate)
    if start + n * round(dt * 1e9) > 2**63 - 1:
        raise ConfigError(f"`start_ns`: expected a start whose last stamp fits in int64 "
                          f"nanoseconds (before 2262-04-11), got {start}", param="start_ns")
    return dt, n


def _references(sc: Scenario, t: FloatArray,
                n: int) -> tuple[FloatArray, FloatArray, FloatArray, list[float]]:
    """The reference at every tick: position, velocity, acceleration (n, 3) and yaw (n,)."""
    if sc.reference is not None:
        ref_p, ref_v, ref_a, ref_yaw = sc.reference.sample(t)
    else:
        ref_p = np.tile(np.asarray(sc.position, dtype=float), (n, 1))
        ref_v = np.zeros((n, 3))
        ref_a = np.zeros((n, 3))
        ref_yaw = np.full(n, sc.yaw)
    return ref_p, ref_v, ref_a, ref_yaw.tolist()


def _draw_noise(seed: int, n: int, nr: int) -> dict[str, FloatArray]:
    """Standard normal noise for every tick, drawn in bulk, one generator per sensor."""
    return {
        "imu": sensor_rng(seed, "imu").standard_normal((n, 6)),
        "attitude": sensor_rng(seed, "attitude").standard_normal((n, 3)),
        "mocap": sensor_rng(seed, "mocap").standard_normal((n, 6)),
        "velocity": sensor_rng(seed, "velocity").standard_normal((n, 3)),
        "rotor_speed": sensor_rng(seed, "rotor_speed").standard_normal((n, nr)),
        "rotor_current": sensor_rng(seed, "rotor_current").standard_normal((n, nr)),
        "ft": sensor_rng(seed, "ft").standard_normal((n, 6)),
    }


@dataclass
class _Online:
    """The online sensors packed for the compiled sampler: columns imu 0:6, attitude 6:10,
    position 10:13, velocity 13:16, rotor speed 16:.

    Attributes:
        cfg: (5, 2) stride and delay (ticks) per sensor.
        scaled: (n, 16 + N) the noise scaled by each sensor's standard deviation plus its
            bias (the attitude as the noise quaternion).
        res: (16 + N,) resolution per column (0: not quantised).
    """

    cfg: NDArray[np.int64]
    scaled: FloatArray
    res: FloatArray

    @classmethod
    def pack(cls, sensors: SensorSuite, rate: float, noise: dict[str, FloatArray], n: int,
             nr: int) -> _Online:
        online = (sensors.imu, sensors.attitude, sensors.mocap, sensors.velocity,
                  sensors.rotor_speed)
        names = ("imu", "attitude", "mocap", "velocity", "rotor_speed")
        cfg = np.array([[spec.stride(rate, name), spec.delay_ticks(rate)]
                        for spec, name in zip(online, names, strict=True)], dtype=np.int64)
        scaled = np.empty((n, 16 + nr))
        scaled[:, 0:6] = noise["imu"] * sensors.imu.noise_vector(6) + sensors.imu.bias_vector(6)
        scaled[:, 6:10] = noisy_quaternions(np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)),
                                            float(sensors.attitude.noise_vector(1)[0]),
                                            noise["attitude"])
        scaled[:, 10:13] = (noise["mocap"][:, :3] * sensors.mocap.noise_vector(4)[:3]
                            + sensors.mocap.bias_vector(4)[:3])
        scaled[:, 13:16] = (noise["velocity"] * sensors.velocity.noise_vector(3)
                            + sensors.velocity.bias_vector(3))
        scaled[:, 16:] = (noise["rotor_speed"] * sensors.rotor_speed.noise_vector(nr)
                          + sensors.rotor_speed.bias_vector(nr))
        mocap_res = (sensors.mocap.resolution[:3] if len(sensors.mocap.resolution) > 1
                     else sensors.mocap.resolution)
        res = np.concatenate([
            _resolution(sensors.imu.resolution, 6), _resolution(sensors.attitude.resolution, 4),
            _resolution(mocap_res, 3), _resolution(sensors.velocity.resolution, 3),
            _resolution(sensors.rotor_speed.resolution, nr)])
        return cls(cfg, scaled, res)


@dataclass
class _Run:
    """What the loop of one run works with."""

    sc: Scenario
    physics: Physics
    controller: Controller | None
    estimator: OnlineEstimator | None
    detector: OnlineDetector | None
    open_loop: FloatArray | None
    refs: tuple[FloatArray, FloatArray, FloatArray, list[float]]
    wind: FloatArray
    online: _Online
    b_nom: FloatArray
    dt: float
    n: int
    progress: Callable[[float], None] | None


@dataclass
class _Trace:
    """What the loop recorded: the truth and the online outputs at every tick."""

    state: FloatArray
    outs: FloatArray
    commands: FloatArray
    wcmd: FloatArray
    meas: FloatArray
    est_f: list[FloatArray] = field(default_factory=list)
    est_m: list[FloatArray] = field(default_factory=list)
    hp: list[FloatArray] = field(default_factory=list)
    flags: list[tuple[bool, bool, bool]] = field(default_factory=list)
    reflex: list[str] = field(default_factory=list)
    saturated: list[bool] = field(default_factory=list)

    def online_arrays(self, n: int) -> dict[str, Any]:
        """The estimate (n, 6), high-pass force (n, 3), detector flags (n, 3), reflex states
        and saturation (n,) as SimResult fields (zeros, ``none`` where not produced)."""
        est = np.zeros((n, 6))
        hp = np.zeros((n, 3))
        flags = np.zeros((n, 3), dtype=bool)
        saturated = np.zeros(n, dtype=bool)
        if self.est_f:
            est[:, :3] = np.array(self.est_f)
            est[:, 3:] = np.array(self.est_m)
        if self.hp:
            hp[:] = np.array(self.hp)
            flags[:] = np.array(self.flags, dtype=bool)
        if self.reflex:
            reflex = np.array(self.reflex)
            saturated[:] = np.array(self.saturated, dtype=bool)
        else:
            reflex = np.full(n, "none")
        return {"estimate": est, "detector": hp, "flags": flags, "reflex": reflex,
                "saturated": saturated}


def _loop(run: _Run, x: FloatArray) -> _Trace:
    """The ticks of a run from the state ``x``: sense, estimate, detect, control, advance."""
    sc, n, dt, physics = run.sc, run.n, run.dt, run.physics
    controller, estimator, detector = run.controller, run.estimator, run.detector
    ref_p, ref_v, ref_a, ref_yaw_l = run.refs
    cfg, scaled, res = run.online.cfg, run.online.scaled, run.online.res
    tr = _Trace(np.empty((n, x.size)), np.empty((n, physics.out.size)),
                np.empty((n, x.size - 13)), np.zeros((n, 6)), np.full((n, scaled.shape[1]), np.nan))
    cur = np.zeros(scaled.shape[1])
    m = _Measured(sc, x, run.b_nom)
    down_fixed = _fixed_specific_force(x) if sc.fixed else None
    sf, sf_mean = OUT.SPECIFIC_FORCE, OUT.MEAN_SPECIFIC_FORCE
    tick_progress = max(1, n // 100)
    kernel, sense, wind, progress = advance, _sense_kernel, run.wind, run.progress
    par, B, Br, lo, hi, motor = (physics.par, physics.B, physics.Br, physics.lo, physics.hi,
                                 physics.motor)
    hull, planes, applied, work = (physics.hull, physics.plane_table, physics.applied_table,
                                   physics.work)
    state, outs, commands, wcmd, meas, out = (tr.state, tr.outs, tr.commands, tr.wcmd, tr.meas,
                                              physics.out)
    new = object.__new__
    for k in range(n):
        tk = k * dt
        if down_fixed is not None:
            out[sf] = down_fixed
            out[sf_mean] = down_fixed
        # record the truth of tick k, then take the sensor samples stamped at tick k (measured
        # at k − latency), kept in ``meas`` so that the log shows exactly what the controller
        # saw; the consumers get fresh arrays
        fresh = sense(k, x, out, state, outs, scaled, cfg, res, meas, cur)
        if fresh:
            m.take(fresh, cur)
        if estimator is not None:
            m.estimate(estimator, detector, tr)
        if controller is not None:
            # frozen dataclasses set each field through object.__setattr__; filling __dict__
            # directly builds the same objects at a fraction of the per-tick cost
            ref = new(Reference)
            ref.__dict__.update(position=ref_p[k], velocity=ref_v[k], acceleration=ref_a[k],
                                yaw=ref_yaw_l[k])
            inp = new(ControlInput)
            inp.__dict__.update(t=tk, dt=dt, position=m.pos, velocity=m.vel, attitude=m.att,
                                gyro=m.gyro, f_hat=m.f_hat, m_hat=m.m_hat, hp=m.hp, cd=m.cd,
                                cd0=m.cd0, contact=m.contact, reference=ref)
            co = controller.update(inp)
            cmd = co.rotor_speed
            wcmd[k] = co.wrench
            tr.reflex.append(co.reflex)
            tr.saturated.append(co.saturated)
        else:
            assert run.open_loop is not None
            cmd = run.open_loop[k]
        commands[k] = cmd
        kernel(x, np.ascontiguousarray(cmd, dtype=np.float64), tk, dt, par, B, Br, lo, hi, motor,
               hull, planes, applied, wind[k], out, work)
        if progress is not None and k % tick_progress == 0:
            progress(tk)
    if progress is not None:
        progress(n * dt)
    return tr


class _Measured:
    """The latest online samples and estimate, as the controller sees them."""

    def __init__(self, sc: Scenario, x: FloatArray, b_nom: FloatArray) -> None:
        zero3 = np.zeros(3)
        self.acc = np.zeros(3)
        self.gyro = np.zeros(3)
        self.att = _yaw_quat(sc.yaw)
        self.pos = np.asarray(sc.position, dtype=float).copy()
        self.vel = np.asarray(sc.velocity, dtype=float).copy()
        self.b_nom = b_nom
        w = x[13:].copy()
        self.tau = b_nom @ (w * w)
        self.f_hat = zero3
        self.m_hat = zero3
        self.hp = zero3
        self.cd = self.cd0 = self.contact = False

    def take(self, fresh: int, cur: FloatArray) -> None:
        """The samples of the sensors in the bit mask ``fresh`` (see :func:`_sense_kernel`)."""
        if fresh & 1:
            self.acc = cur[0:3].copy()
            self.gyro = cur[3:6].copy()
        if fresh & 2:
            self.att = cur[6:10].copy()
        if fresh & 4:
            self.pos = cur[10:13].copy()
        if fresh & 8:
            self.vel = cur[13:16].copy()
        if fresh & 16:
            w = cur[16:].copy()
            self.tau = self.b_nom @ (w * w)

    def estimate(self, estimator: OnlineEstimator, detector: OnlineDetector | None,
                 tr: _Trace) -> None:
        """One step of the estimator and the detector, recorded in ``tr``."""
        # the estimator and detector return new arrays each step: keep references, stack
        # them once at the end
        self.f_hat, self.m_hat = estimator.step(self.acc, self.gyro, self.att, self.tau,
                                                self.vel)
        tr.est_f.append(self.f_hat)
        tr.est_m.append(self.m_hat)
        if detector is not None:
            ds = detector.step(self.f_hat)
            self.hp = ds.hp
            self.cd = ds.cd
            self.cd0 = ds.cd0
            self.contact = ds.contact
            tr.hp.append(self.hp)
            tr.flags.append((self.cd, self.cd0, self.contact))


def _fixed_specific_force(x: FloatArray) -> FloatArray:
    """The specific force (body) of a vehicle held still at the attitude of ``x``: −g down."""
    r0 = quat_to_matrix(x[6:10])
    out: FloatArray = -GRAVITY * r0[2, :]
    return out


def _mount_wrench(sc: Scenario, state: FloatArray, outs: FloatArray) -> FloatArray:
    """(n, 6) the wrench the mount applies to a fixed vehicle, minus the control wrench and
    gravity, as period means (the pose is fixed, so gravity is constant); zeros in flight."""
    mount = np.zeros((state.shape[0], 6))
    if sc.fixed:
        vehicle = sc.vehicle
        r = quat_to_matrix(state[:, 6:10])
        down = r[:, 2, :]
        grav_f = vehicle.mass * GRAVITY * down
        grav_m = np.cross(vehicle.cog, grav_f)
        mount[:, :3] = -(outs[:, OUT.MEAN_CONTROL][:, :3] + grav_f)
        mount[:, 3:] = -(outs[:, OUT.MEAN_CONTROL][:, 3:] + grav_m)
    return mount


def _yaw_quat(yaw: float) -> FloatArray:
    return np.array([math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)])


def _resolution(resolution: tuple[float, ...], k: int) -> FloatArray:
    """(k,) per-column resolution (0: not quantised)."""
    res = np.asarray(resolution, dtype=float).ravel()
    if res.size == 1:
        return np.full(k, float(res[0]))
    if res.size != k:
        raise ConfigError(f"sensor resolution: expected 1 or {k} values, got {res.size}")
    return res


@njit(cache=True)
def _finish(cur: FloatArray, res: FloatArray, meas: FloatArray, j: int, a: int,
            b: int) -> None:  # pragma: no cover - compiled
    """Round columns a:b of ``cur`` to their resolution and record them as sample j."""
    for i in range(a, b):
        if res[i] > 0.0:
            cur[i] = np.round(cur[i] / res[i]) * res[i]
        meas[j, i] = cur[i]


@njit(cache=True)
def _sense_kernel(k: int, x: FloatArray, out: FloatArray, state: FloatArray, outs: FloatArray,
                  scaled: FloatArray, cfg: NDArray[np.int64], res: FloatArray, meas: FloatArray,
                  cur: FloatArray) -> int:  # pragma: no cover - compiled
    """Record the truth of tick k (``state[k] = x``, ``outs[k] = out``), then the online
    samples stamped at tick k, written to ``cur`` and to ``meas[j]``.

    Returns a bit mask of the sensors that delivered a sample: 1 IMU, 2 attitude, 4 position,
    8 velocity, 16 rotor speed. Each sample is the truth at its measurement tick j = k − delay
    plus the pre-scaled noise of tick j, rounded to the resolution; the attitude is
    ``q ⊗ dq`` normalised with w >= 0. The IMU and the ESC telemetry integrate: their sample
    at j is the mean over its sample interval, the mean of the period means
    (``OUT.MEAN_SPECIFIC_FORCE``, ``OUT.MEAN_OMEGA``, ``OUT.mean_rotor_speed``) of the
    ``stride`` ticks ending at j (fewer at the start of the run; tick 0 holds the values at
    t = 0).
    """
    for i in range(x.shape[0]):
        state[k, i] = x[i]
    for i in range(out.shape[0]):
        outs[k, i] = out[i]
    fresh = 0
    nr = cur.shape[0] - 16
    j = k - cfg[0, 1]
    if j >= 0 and j % cfg[0, 0] == 0:
        window_mean(outs, j, cfg[0, 0], _MEAN_SF, 6, cur, 0)
        for i in range(6):
            cur[i] += scaled[j, i]
        _finish(cur, res, meas, j, 0, 6)
        fresh |= 1
    j = k - cfg[1, 1]
    if j >= 0 and j % cfg[1, 0] == 0:
        aw = state[j, 6]
        ax = state[j, 7]
        ay = state[j, 8]
        az = state[j, 9]
        bw = scaled[j, 6]
        bx = scaled[j, 7]
        by = scaled[j, 8]
        bz = scaled[j, 9]
        w = aw * bw - ax * bx - ay * by - az * bz
        x = aw * bx + ax * bw + ay * bz - az * by
        y = aw * by - ax * bz + ay * bw + az * bx
        z = aw * bz + ax * by - ay * bx + az * bw
        s = 1.0 / np.sqrt(w * w + x * x + y * y + z * z)
        if w < 0.0:
            s = -s
        cur[6] = w * s
        cur[7] = x * s
        cur[8] = y * s
        cur[9] = z * s
        _finish(cur, res, meas, j, 6, 10)
        fresh |= 2
    j = k - cfg[2, 1]
    if j >= 0 and j % cfg[2, 0] == 0:
        for i in range(3):
            cur[10 + i] = state[j, i] + scaled[j, 10 + i]
        _finish(cur, res, meas, j, 10, 13)
        fresh |= 4
    j = k - cfg[3, 1]
    if j >= 0 and j % cfg[3, 0] == 0:
        for i in range(3):
            cur[13 + i] = state[j, 3 + i] + scaled[j, 13 + i]
        _finish(cur, res, meas, j, 13, 16)
        fresh |= 8
    j = k - cfg[4, 1]
    if j >= 0 and j % cfg[4, 0] == 0:
        # the mean rotor speeds follow the N rotor accelerations after OUT.LEN
        window_mean(outs, j, cfg[4, 0], _OUT_LEN + nr, nr, cur, 16)
        for i in range(nr):
            cur[16 + i] = abs(cur[16 + i] + scaled[j, 16 + i])
        _finish(cur, res, meas, j, 16, 16 + nr)
        fresh |= 16
    return fresh
