"""``wrenchid replay``: a flight log through the estimator, the detector and isolation.

:func:`run_replay` reads the log, aligns the streams on the IMU grid, computes the control wrench
from the rotor streams, estimates the external wrench (section IV), detects and classifies events
(section VI-A, VI-D), isolates collisions on the hull (section VI-B) and reports the free-flight
bias. When the log has a force-torque sensor stream and the vehicle file places the sensor, the
sensor's wrench on the vehicle is aligned on the same grid (the reference a stand replay is
compared with). The outputs (``estimate.parquet``, ``events.csv``, ``run.json``) are written by
:func:`wrenchid.outputs.write_replay`.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from wrenchid.align import Flight, align
from wrenchid.detect import (
    Detection,
    DetectorConfig,
    detect,
    with_vehicle_thresholds,
)
from wrenchid.digest import file_sha256
from wrenchid.errors import ConfigError, StreamMissing
from wrenchid.estimate import (
    METHODS,
    TORQUE_MODELS,
    BiasReport,
    ControlWrench,
    DragCompensation,
    EstimatorGains,
    WrenchEstimate,
    bias_report,
    compensate_drag,
    estimate,
    estimator_input,
)
from wrenchid.frames import GRAVITY
from wrenchid.isolate import Isolation, IsolationConfig, isolate
from wrenchid.logs import open_log
from wrenchid.recording import ReadOptions
from wrenchid.vehicle import Vehicle

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = [
    "ONSET_WINDOW",
    "STREAMS",
    "ReplayOptions",
    "ReplayResult",
    "detect_and_isolate",
    "onset_state",
    "plausibility_warnings",
    "run_replay",
]

STREAMS: tuple[str, ...] = (
    "imu", "attitude", "rotor_speed", "rotor_current", "actuator_command", "wrench_command",
    "velocity", "position",
)
"""The streams replay reads."""


@dataclass(frozen=True)
class ReplayOptions:
    """What ``wrenchid replay`` does.

    Attributes:
        method: ``hybrid`` (default), ``momentum`` or ``acceleration``.
        gains: estimator gains K_I,f, K_I,m (1/s).
        torque_model: ``speed``, ``speed-accel`` or ``current``.
        detector: detector settings.
        isolation: isolation settings.
        topics: ``STREAM=TOPIC[:field]`` overrides.
        frame: ``auto``, ``ros`` or ``ned``.
        start_s: window start (s from the log start), or None.
        end_s: window end (s), or None.
        rate_hz: grid rate (Hz); None: the IMU's rate.
        strict: reader warnings become errors.
        latency: ``{stream: seconds}``: known delays of streams (e.g. ESC telemetry stamped on
            receipt); their stamps are moved earlier by that much before alignment.
        drag: subtract the vehicle file's drag model (``drag``, ``rotor_drag``; air velocity =
            ground velocity) from f̂_e before detection and isolation.
    """

    method: str = "hybrid"
    gains: EstimatorGains = field(default_factory=EstimatorGains)
    torque_model: str = "speed"
    detector: DetectorConfig = field(default_factory=DetectorConfig)
    isolation: IsolationConfig = field(default_factory=IsolationConfig)
    topics: tuple[str, ...] = ()
    frame: str = "auto"
    start_s: float | None = None
    end_s: float | None = None
    rate_hz: float | None = None
    strict: bool = False
    latency: tuple[tuple[str, float], ...] = ()
    drag: bool = True

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ConfigError(f"`method`: expected one of {', '.join(METHODS)}, got "
                              f"{self.method!r}", param="method")
        if self.torque_model not in TORQUE_MODELS:
            raise ConfigError(f"`torque_model`: expected one of {', '.join(TORQUE_MODELS)}, "
                              f"got {self.torque_model!r}", param="torque_model")
        if self.frame not in ("auto", "ros", "ned"):
            raise ConfigError(f"`frame`: expected auto, ros or ned, got {self.frame!r}",
                              param="frame")
        for name, v in (("start_s", self.start_s), ("end_s", self.end_s)):
            if v is not None and not math.isfinite(v):
                raise ConfigError(f"`{name}`: expected a time (s from the log start), got {v}",
                                  param=name)
        if self.start_s is not None and self.end_s is not None and self.end_s <= self.start_s:
            raise ConfigError(f"`start_s`/`end_s`: expected start < end, got {self.start_s} "
                              f"and {self.end_s}", param="start_s")
        if self.rate_hz is not None and not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ConfigError(f"`rate_hz`: expected a positive rate (Hz), got {self.rate_hz}",
                              param="rate_hz")
        for name, lat in self.latency:
            if name not in STREAMS:
                raise ConfigError(f"`latency`: expected one of the streams "
                                  f"{', '.join(STREAMS)}, got {name!r}", param="latency")
            if not (math.isfinite(lat) and 0.0 <= lat <= 1.0):
                raise ConfigError(f"`latency` {name}: expected a delay from 0 to 1 s, got {lat}",
                                  param="latency")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready options."""
        return {
            "estimator": self.method, "gains": self.gains.to_dict(),
            "torque_model": self.torque_model, "detector": self.detector.to_dict(),
            "isolation": {"kinds": list(self.isolation.kinds),
                          "select_ratio": self.isolation.select_ratio,
                          "trust_ratio": self.isolation.trust_ratio,
                          "min_hit_fraction": self.isolation.min_hit_fraction},
            "topics": list(self.topics), "frame": self.frame, "start_s": self.start_s,
            "end_s": self.end_s, "rate_hz": self.rate_hz, "strict": self.strict,
            "latency_s": dict(self.latency), "drag": self.drag,
        }


@dataclass(frozen=True, eq=False)
class ReplayResult:
    """Everything a replay computed.

    Attributes:
        log: the log file or directory.
        log_format: the reader's format name.
        vehicle: the vehicle used.
        options: the options used.
        flight: the aligned streams.
        control: the control wrench and its source.
        estimate: the external-wrench estimate.
        detection: detector signals and events.
        isolation: contact points and planes.
        bias: free-flight bias of the estimate.
        warnings: messages for the user.
        log_sha256: sha256 of the log (of every file, for a directory), hashed while the log
            was processed.
        drag: the drag model removed from the estimate before detection and isolation, or
            None (no drag coefficients, no velocity, or ``options.drag`` off); ``estimate``
            is the estimate before it was removed.
    """

    log: Path
    log_format: str
    vehicle: Vehicle
    options: ReplayOptions
    flight: Flight
    control: ControlWrench
    estimate: WrenchEstimate
    detection: Detection
    isolation: Isolation
    bias: BiasReport
    warnings: tuple[str, ...] = ()
    log_sha256: str = ""
    drag: DragCompensation | None = None


def _require_streams(rec: Any, log: Path) -> None:
    present = ", ".join(sorted(rec.streams)) or "none"
    topics = ", ".join(f"{t.topic} [{t.msgtype}]" for t in rec.topics[:10]) or "none"
    if not rec.has("imu"):
        raise StreamMissing(
            f"{log}: replay needs the IMU (stream imu: accelerometer specific force and gyro, "
            "e.g. sensor_msgs/Imu or PX4 sensor_combined), which the log does not provide "
            f"(streams found: {present}; topics: {topics}); name one with `topics` imu=TOPIC",
            param="topics")
    if not rec.has("attitude"):
        raise StreamMissing(
            f"{log}: replay needs the attitude (stream attitude: sensor_msgs/Imu orientation, "
            "geometry_msgs/PoseStamped, nav_msgs/Odometry or PX4 vehicle_attitude) for the "
            f"gravity direction, which the log does not provide (streams found: {present}; "
            f"topics: {topics}); name one with `topics` attitude=TOPIC", param="topics")


def run_replay(log: str | Path, vehicle: Vehicle, options: ReplayOptions | None = None
               ) -> ReplayResult:
    """Read a log and compute the estimate, the events and the contacts.

    Raises:
        LogError: unreadable log. StreamMissing: no IMU, attitude or rotor streams (the message
        says what would be needed). VehicleError: the vehicle lacks propulsion coefficients.
        ConfigError: bad options or a time window outside the log.
    """
    opts = options if options is not None else ReplayOptions()
    path = Path(log)
    # hashing a large log costs about as much as decoding it; it runs beside the pipeline
    with ThreadPoolExecutor(max_workers=1) as pool:
        digest = pool.submit(file_sha256, path) if path.exists() else None
        result = _run(path, vehicle, opts)
        return replace(result, log_sha256=digest.result() if digest is not None else "")


def _aligned(path: Path, vehicle: Vehicle, opts: ReplayOptions) -> tuple[Flight, str]:
    """The log's streams on the IMU grid (with the F/T sensor's when the vehicle places one),
    and the reader's format name."""
    frame: Literal["auto", "ros", "ned"] = "auto"
    if opts.frame in ("ros", "ned"):
        frame = "ros" if opts.frame == "ros" else "ned"
    wanted = (*STREAMS, "ft_wrench") if vehicle.ft_sensor is not None else STREAMS
    read_opts = ReadOptions.build(vehicle, opts.topics, frame=frame, streams=wanted,
                                  strict=opts.strict)
    rec = open_log(path, read_opts)
    _require_streams(rec, path)
    if opts.latency:
        streams = dict(rec.streams)
        for name, lat in opts.latency:
            if name not in streams:
                raise ConfigError(f"{path}: `latency` {name}: the log has no {name} stream "
                                  f"(streams: {', '.join(sorted(streams))})", param="latency")
            series = streams[name]
            streams[name] = replace(series, t_ns=series.t_ns - round(lat * 1e9))
        rec = replace(rec, streams=streams)
    if opts.rate_hz is not None:
        imu_rate = rec.stream("imu").rate_hz
        if 0 < imu_rate < math.inf and opts.rate_hz > MAX_UPSAMPLING * imu_rate:
            raise ConfigError(
                f"{path}: `rate_hz` {opts.rate_hz:g} Hz: expected at most {MAX_UPSAMPLING:g} x "
                f"the IMU's {imu_rate:.4g} Hz; a finer grid only interpolates the same samples",
                param="rate_hz")
    flight = align(rec, rate_hz=opts.rate_hz, base="imu",
                   streams=[s for s in wanted if rec.has(s)],
                   start_s=opts.start_s, end_s=opts.end_s)
    return flight, rec.format


def _run(path: Path, vehicle: Vehicle, opts: ReplayOptions) -> ReplayResult:
    flight, log_format = _aligned(path, vehicle, opts)
    flight, repaired = _repair_rotor_speeds(flight, vehicle)
    inp, control = estimator_input(flight, vehicle, opts.method, opts.torque_model)
    est = estimate(inp, vehicle, opts.gains, opts.method)
    est = WrenchEstimate(est.t, est.force, est.torque, est.method, est.gains,
                         opts.torque_model, est.t0_ns)
    used = ["imu", "attitude", *control.streams]
    if opts.method == "momentum":
        used.append("velocity" if flight.has("velocity") else "position")
    valid = flight.valid_all(used)
    position = flight.data.get("position")
    drag, det, iso, threshold_notes = detect_and_isolate(est, flight, vehicle, opts,
                                                         inp.attitude, valid)
    if drag is not None:
        valid = valid & drag.valid
    bias = bias_report(est, det.free_flight())

    warnings: list[str] = [i.message for i in flight.issues]
    warnings.extend(repaired)
    warnings.extend(control.notes)
    warnings.extend(threshold_notes)
    bad = int(np.count_nonzero(~valid))
    if bad:
        warnings.append(f"{bad} samples ({bad / len(flight):.1%}) fall in gaps of "
                        f"{', '.join(used)}: no events are detected there")
    if vehicle.hull is None and iso.contacts:
        warnings.append("the vehicle file has no hull: contact points and planes are not "
                        "located (add hull: {box: [...]} or vertices)")
    if position is None and iso.contacts:
        warnings.append("the log has no position stream: contact planes are not located")
    miss = [c.event_id for c in iso.contacts if "miss" in c.flags]
    weak = [c.event_id for c in iso.contacts if "weak" in c.flags]
    if miss:
        warnings.append(f"{_events_text(miss)}: the line of action misses the hull (more "
                        "than one contact, or a hull that does not cover the vehicle)")
    if weak:
        warnings.append(f"{_events_text(weak)}: the collision force is close to the "
                        "detection threshold; "
                        + ("its contact point is" if len(weak) == 1 else "their contact points are")
                        + " uncertain")
    if bias.n_samples == 0:
        warnings.append("no free-flight samples: the bias report is empty")
    warnings.extend(plausibility_warnings(control.tau, bias, vehicle))
    return ReplayResult(path, log_format, vehicle, opts, flight, control, est, det, iso, bias,
                        tuple(warnings), drag=drag)


def _events_text(ids: list[int]) -> str:
    """``event 3`` or ``events 2-5, 8`` (runs of consecutive ids joined): one warning line for
    many events."""
    if len(ids) == 1:
        return f"event {ids[0]}"
    runs: list[list[int]] = []
    for i in sorted(ids):
        if runs and i == runs[-1][-1] + 1:
            runs[-1].append(i)
        else:
            runs.append([i])
    return "events " + ", ".join(f"{r[0]}-{r[-1]}" if len(r) > 2 else
                                 ", ".join(map(str, r)) for r in runs)


def detect_and_isolate(est: WrenchEstimate, flight: Flight, vehicle: Vehicle,
                       opts: ReplayOptions, attitude: FloatArray, valid: BoolArray
                       ) -> tuple[DragCompensation | None, Detection, Isolation, list[str]]:
    """The stages after the estimate: the drag model removed, detection, isolation.

    Args:
        est: the external-wrench estimate on the flight's grid (n samples), drag included.
        flight: the aligned streams (velocity or position for the drag's air velocity and the
            detector's wind test, position for the contact planes, rotor speeds for the rotor
            drag).
        vehicle: mass, hull, drag coefficients and the ``detector:`` thresholds.
        opts: ``drag`` (remove the drag model), ``detector`` (explicit settings win over the
            vehicle file's thresholds), ``isolation``, ``gains`` (the thresholds are used only
            with the K_I,f they were measured with).
        attitude: (n, 4) quaternions, body to world NED.
        valid: (n,) samples where the estimate's inputs are valid (no events elsewhere).

    Returns:
        ``(drag, detection, isolation, notes)``: the drag removed (None without coefficients,
        velocity or ``opts.drag``), the detection on the drag-free estimate with each
        threshold's source, the contacts, and the threshold notes for the user.
    """
    drag = compensate_drag(est, vehicle, flight, attitude) if opts.drag else None
    est_free = est if drag is None else drag.estimate  # drag removed
    if drag is not None:
        valid = valid & drag.valid
    position = flight.data.get("position")
    det_cfg, given, notes = with_vehicle_thresholds(opts.detector, vehicle, opts.gains.k_force)
    det = detect(est_free, det_cfg, mass=vehicle.mass, attitude=attitude,
                 velocity=flight.data.get("velocity"), position=position, valid=valid,
                 drag_rate=None if drag is None else drag.rate)
    det = replace(det, sources={**det.sources, **given})
    iso = isolate(det, est_free, vehicle, attitude=attitude, position=position,
                  config=opts.isolation)
    return drag, det, iso, notes


MAX_UPSAMPLING = 4.0
"""Largest ``rate_hz`` as a multiple of the IMU's rate."""

THRUST_WEIGHT_RANGE = (0.5, 2.0)
"""Median thrust over weight while the rotors carry the vehicle, outside which the vehicle
file and the log cannot both be right."""
BIAS_WEIGHT_FRACTION = 0.3
"""Free-flight force bias, as a fraction of the weight, above which the set-up is suspect."""


def plausibility_warnings(tau: FloatArray, bias: BiasReport, vehicle: Vehicle) -> list[str]:
    """Warnings for a vehicle file and log that cannot both be right.

    In any flight the rotors carry the weight on average: a median thrust (over the samples
    with more than a tenth of the largest thrust) outside :data:`THRUST_WEIGHT_RANGE` times 𝓜g
    means a wrong mass (grams for kilograms), k_T or rotor-speed unit. A free-flight force bias
    above :data:`BIAS_WEIGHT_FRACTION` of the weight means the same, or a wrong IMU frame.

    Args:
        tau: (n, 6) control wrench (N, N·m, body FRD).
        bias: the free-flight bias report.
        vehicle: the vehicle file used.
    """
    out = []
    weight = vehicle.mass * GRAVITY
    thrust = np.abs(tau[:, 2])
    thrust = thrust[np.isfinite(thrust)]
    hint = ("check the mass (kg), k_T, the rotor-speed unit (rad/s; electrical RPM needs "
            "pole_pairs) and the IMU frame (`frame`)")
    if thrust.size and float(thrust.max()) > 0:
        median = float(np.median(thrust[thrust > 0.1 * float(thrust.max())]))
        ratio = median / weight
        if not THRUST_WEIGHT_RANGE[0] <= ratio <= THRUST_WEIGHT_RANGE[1]:
            out.append(f"the rotors' median thrust in flight is {median:.4g} N, {ratio:.3g} x "
                       f"the weight 𝓜g = {weight:.4g} N: the vehicle file and the log disagree; "
                       + hint)
    if bias.n_samples:
        f_bias = float(np.linalg.norm(bias.mean[:3]))
        if f_bias > BIAS_WEIGHT_FRACTION * weight:
            out.append(f"the free-flight force bias is {f_bias:.4g} N, {f_bias / weight:.0%} of "
                       f"the weight: estimates this far off are not trustworthy; " + hint)
    return out


def _repair_rotor_speeds(flight: Flight, vehicle: Vehicle) -> tuple[Flight, list[str]]:
    """Replace implausible rotor-speed samples (ESC telemetry glitches) by interpolation.

    A sample is implausible above 1.5 times the vehicle's largest ``speed_max``, or, without
    speed limits in the vehicle file, above 5 times the flight's median rotor speed. The samples
    are marked invalid, so they cannot trigger events.
    """
    notes: list[str] = []
    data = dict(flight.data)
    valid = dict(flight.valid)
    maxima = [g.speed_max for g in vehicle.propulsion.values()]
    for name in ("rotor_speed", "actuator_command"):
        arr = data.get(name)
        if arr is None or (name == "actuator_command"
                           and flight.sources[name].unit not in ("rad/s", "rpm")):
            continue
        spinning = arr[np.isfinite(arr) & (arr > 0)]
        # readers convert measured speeds to rad/s; commanded speeds logged in RPM stay in RPM
        rpm = name == "actuator_command" and flight.sources[name].unit == "rpm"
        unit = "rpm" if rpm else "rad/s"
        if all(m is not None for m in maxima) and maxima:
            limit = 1.5 * max(float(m) for m in maxima if m is not None)  # rad/s
            if unit == "rpm":
                limit *= 60.0 / (2.0 * math.pi)
            why = f"1.5 x speed_max of the vehicle file, {limit:.0f} {unit}"
        elif spinning.size:
            limit = 5.0 * float(np.median(spinning))  # in the stream's own unit
            why = f"5 x the median rotor speed, {limit:.0f} {unit}"
        else:
            continue
        bad = ~np.isfinite(arr) | (arr > limit)
        rows = np.flatnonzero(bad.any(axis=1))
        if rows.size == 0:
            continue
        fixed = np.array(arr, dtype=float)
        idx = np.arange(arr.shape[0])
        for j in range(arr.shape[1]):
            good = ~bad[:, j]
            if good.any() and not good.all():
                fixed[~good, j] = np.interp(idx[~good], idx[good], arr[good, j])
        data[name] = fixed
        ok = np.array(valid.get(name, np.ones(arr.shape[0], dtype=bool)))
        ok[rows] = False
        valid[name] = ok
        times = ", ".join(f"{flight.t[r]:.3f}" for r in rows[:5])
        more = f" and {rows.size - 5} more" if rows.size > 5 else ""
        notes.append(
            f"{name}: {rows.size} samples above {why} (telemetry glitches) at t = {times}{more} "
            "s; replaced by interpolation and excluded from detection"
        )
    if not notes:
        return flight, notes
    return replace(flight, data=data, valid=valid), notes


# ---- the state at an event's onset ------------------------------------------------------


ONSET_WINDOW = 0.05
"""The velocity before an event is the mean over this long before its onset (s)."""


def onset_state(fl: Flight, t_start: float) -> dict[str, list[float]]:
    """The vehicle's state as an event began, from the log (world NED, body FRD).

    Returns ``position`` (m) and ``attitude`` (w, x, y, z) at the onset sample, and
    ``velocity`` (m/s), the mean over the :data:`ONSET_WINDOW` before it (the approach
    velocity, before the contact changes it; from the positions at the window's ends when the
    log has no velocity); each only where its stream is valid there.
    ``wrenchid simulate collision`` re-flies the event from these.
    """
    out: dict[str, list[float]] = {}
    t = fl.t
    if not len(t):
        return out
    i = min(int(np.searchsorted(t, t_start)), len(t) - 1)
    for name in ("position", "attitude"):
        if name in fl.data and fl.valid[name][i]:
            out[name] = [float(x) for x in fl.data[name][i]]
    window = (t >= t_start - ONSET_WINDOW) & (t < t_start)
    if "velocity" in fl.data:
        sel = window & fl.valid["velocity"]
        if not sel.any() and fl.valid["velocity"][i]:
            sel = np.zeros(len(t), dtype=bool)
            sel[i] = True
        if sel.any():
            out["velocity"] = [float(x) for x in fl.data["velocity"][sel].mean(axis=0)]
    if "velocity" not in out and "position" in fl.data:
        # no velocity stream: the mean velocity over the window from the positions at its ends
        idx = np.flatnonzero(window & fl.valid["position"])
        if idx.size >= 2 and t[idx[-1]] - t[idx[0]] >= 0.5 * ONSET_WINDOW:
            a, b = int(idx[0]), int(idx[-1])
            dv = (fl.data["position"][b] - fl.data["position"][a]) / (t[b] - t[a])
            out["velocity"] = [float(x) for x in dv]
    return out
