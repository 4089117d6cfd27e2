"""``wrenchid replay``: a flight log through the estimator, the detector and isolation.

:func:`run_replay` reads the log, aligns the streams on the IMU grid, computes the control wrench
from the rotor streams, estimates the external wrench (section IV), detects and classifies events
(section VI-A, VI-D), isolates collisions on the hull (section VI-B) and reports the free-flight
bias. :func:`write_replay` writes the output directory:

``estimate.parquet``
    one row per grid sample: ``t`` (s from the log start), ``t_ns`` (absolute, int64),
    ``fe_x fe_y fe_z`` (N, body FRD), ``me_x me_y me_z`` (N·m, body FRD, about the body origin),
    ``cd``, ``cd0``, ``contact`` (bool), ``hp_x hp_y hp_z`` (high-pass force, N, body FRD).
``events.csv``
    ``id, kind, t_start, t_end, peak_force, point_x, point_y, point_z`` (contact point on the
    hull, m, body FRD), ``plane_x, plane_y, plane_z`` (a point of the contact plane, m, world
    NED), ``normal_x, normal_y, normal_z`` (plane normal, world NED, out of the surface toward the
    vehicle); empty fields where a value does not apply or could not be found.
``run.json``
    inputs with sha256, the vehicle parameters used, the options and thresholds, stream
    sources, the control-wrench source, the free-flight bias, per-event isolation details and
    flags, package versions and warnings.

Everything is computed before anything is written; the files are written under temporary names
and renamed at the end, so bad input leaves nothing behind.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from wrenchid import __version__
from wrenchid.align import Flight, align
from wrenchid.detect import (
    EVENT_KINDS,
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

__all__ = [
    "ESTIMATE_COLUMNS",
    "EVENT_COLUMNS",
    "ReplayOptions",
    "ReplayResult",
    "plausibility_warnings",
    "replay",
    "run_replay",
    "write_replay",
]

ESTIMATE_COLUMNS: tuple[str, ...] = (
    "t", "t_ns", "fe_x", "fe_y", "fe_z", "me_x", "me_y", "me_z", "cd", "cd0", "contact",
    "hp_x", "hp_y", "hp_z",
)
"""Columns of ``estimate.parquet``, in order."""

EVENT_COLUMNS: tuple[str, ...] = (
    "id", "kind", "t_start", "t_end", "peak_force", "point_x", "point_y", "point_z",
    "plane_x", "plane_y", "plane_z", "normal_x", "normal_y", "normal_z",
)
"""Columns of ``events.csv``, in order."""

STREAMS: tuple[str, ...] = (
    "imu", "attitude", "rotor_speed", "rotor_current", "actuator_command", "wrench_command",
    "velocity", "position",
)
"""The streams replay reads."""

_PACKAGES = ("numpy", "scipy", "pandas", "pyarrow", "mcap", "mcap-ros2-support", "rosbags",
             "pyulog")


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
            raise ConfigError(f"--estimator: expected one of {', '.join(METHODS)}, got "
                              f"{self.method!r}")
        if self.torque_model not in TORQUE_MODELS:
            raise ConfigError(f"--torque-model: expected one of {', '.join(TORQUE_MODELS)}, "
                              f"got {self.torque_model!r}")
        if self.frame not in ("auto", "ros", "ned"):
            raise ConfigError(f"--frame: expected auto, ros or ned, got {self.frame!r}")
        for name, v in (("--start", self.start_s), ("--end", self.end_s)):
            if v is not None and not math.isfinite(v):
                raise ConfigError(f"{name}: expected a time (s from the log start), got {v}")
        if self.start_s is not None and self.end_s is not None and self.end_s <= self.start_s:
            raise ConfigError(f"--start/--end: expected start < end, got {self.start_s} and "
                              f"{self.end_s}")
        if self.rate_hz is not None and not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ConfigError(f"--rate: expected a positive rate (Hz), got {self.rate_hz}")
        for name, lat in self.latency:
            if name not in STREAMS:
                raise ConfigError(f"--latency: expected one of the streams {', '.join(STREAMS)}, "
                                  f"got {name!r}")
            if not (math.isfinite(lat) and 0.0 <= lat <= 1.0):
                raise ConfigError(f"--latency {name}: expected a delay from 0 to 1 s, got {lat}")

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
            f"(streams found: {present}; topics: {topics}); name one with --topic imu=TOPIC"
        )
    if not rec.has("attitude"):
        raise StreamMissing(
            f"{log}: replay needs the attitude (stream attitude: sensor_msgs/Imu orientation, "
            "geometry_msgs/PoseStamped, nav_msgs/Odometry or PX4 vehicle_attitude) for the "
            f"gravity direction, which the log does not provide (streams found: {present}; "
            f"topics: {topics}); name one with --topic attitude=TOPIC"
        )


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
    from concurrent.futures import ThreadPoolExecutor

    # hashing a large log costs about as much as decoding it; it runs beside the pipeline
    with ThreadPoolExecutor(max_workers=1) as pool:
        digest = pool.submit(file_sha256, path) if path.exists() else None
        result = _run(path, vehicle, opts)
        return replace(result, log_sha256=digest.result() if digest is not None else "")


def _run(path: Path, vehicle: Vehicle, opts: ReplayOptions) -> ReplayResult:
    frame: Literal["auto", "ros", "ned"] = "auto"
    if opts.frame in ("ros", "ned"):
        frame = "ros" if opts.frame == "ros" else "ned"
    read_opts = ReadOptions.build(vehicle, opts.topics, frame=frame, streams=STREAMS,
                                  strict=opts.strict)
    rec = open_log(path, read_opts)
    _require_streams(rec, path)
    if opts.latency:
        streams = dict(rec.streams)
        for name, lat in opts.latency:
            if name not in streams:
                raise ConfigError(f"{path}: --latency {name}: the log has no {name} stream "
                                  f"(streams: {', '.join(sorted(streams))})")
            series = streams[name]
            streams[name] = replace(series, t_ns=series.t_ns - round(lat * 1e9))
        rec = replace(rec, streams=streams)
    if opts.rate_hz is not None:
        imu_rate = rec.stream("imu").rate_hz
        if 0 < imu_rate < math.inf and opts.rate_hz > MAX_UPSAMPLING * imu_rate:
            raise ConfigError(
                f"{path}: --rate {opts.rate_hz:g} Hz: expected at most {MAX_UPSAMPLING:g} x the "
                f"IMU's {imu_rate:.4g} Hz; a finer grid only interpolates the same samples")
    flight = align(rec, rate_hz=opts.rate_hz, base="imu",
                   streams=[s for s in STREAMS if rec.has(s)],
                   start_s=opts.start_s, end_s=opts.end_s)
    log_format = rec.format
    del rec  # the raw streams are as large as the aligned ones
    flight, repaired = _repair_rotor_speeds(flight, vehicle)
    inp, control = estimator_input(flight, vehicle, opts.method, opts.torque_model)
    est = estimate(inp, vehicle, opts.gains, opts.method)
    est = WrenchEstimate(est.t, est.force, est.torque, est.method, est.gains,
                         opts.torque_model, est.t0_ns)
    used = ["imu", "attitude", *control.streams]
    if opts.method == "momentum":
        used.append("velocity" if flight.has("velocity") else "position")
    valid = flight.valid_all(used)
    velocity = flight.data.get("velocity")
    position = flight.data.get("position")
    drag = compensate_drag(est, vehicle, flight, inp.attitude) if opts.drag else None
    est_free = est if drag is None else drag.estimate  # drag removed
    if drag is not None:
        valid = valid & drag.valid
    det_cfg, given, threshold_notes = with_vehicle_thresholds(opts.detector, vehicle,
                                                              opts.gains.k_force)
    det = detect(est_free, det_cfg, mass=vehicle.mass, attitude=inp.attitude,
                 velocity=velocity, position=position, valid=valid,
                 drag_rate=None if drag is None else drag.rate)
    det = replace(det, sources={**det.sources, **given})
    iso = isolate(det, est_free, vehicle, attitude=inp.attitude, position=position,
                  config=opts.isolation)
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
    for c in iso.contacts:
        if "miss" in c.flags:
            warnings.append(f"event {c.event_id}: the line of action misses the hull (more "
                            "than one contact, or a hull that does not cover the vehicle)")
        if "weak" in c.flags:
            warnings.append(f"event {c.event_id}: the collision force is close to the "
                            "detection threshold; its contact point is uncertain")
    if bias.n_samples == 0:
        warnings.append("no free-flight samples: the bias report is empty")
    warnings.extend(plausibility_warnings(control.tau, bias, vehicle))
    return ReplayResult(path, log_format, vehicle, opts, flight, control, est, det, iso, bias,
                        tuple(warnings), drag=drag)


FloatArray = NDArray[np.float64]

MAX_UPSAMPLING = 4.0
"""Largest ``--rate`` as a multiple of the IMU's rate."""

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
            "pole_pairs) and the IMU frame (--frame)")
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


# ---- output ----------------------------------------------------------------------------------


def _versions() -> dict[str, str | None]:
    from importlib.metadata import PackageNotFoundError, version

    out: dict[str, str | None] = {"wrenchid": __version__}
    for name in _PACKAGES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def _num(x: float) -> str:
    return "" if not math.isfinite(x) else repr(float(x))


def _events_csv(result: ReplayResult) -> str:
    contacts = result.isolation.by_event()
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(EVENT_COLUMNS)
    nan3 = (math.nan,) * 3
    for ev in result.detection.events:
        c = contacts.get(ev.id)
        point = tuple(c.point) if c is not None else nan3
        plane = tuple(c.plane_point) if c is not None else nan3
        normal = tuple(c.normal) if c is not None else nan3
        w.writerow([ev.id, ev.kind, _num(ev.t_start), _num(ev.t_end), _num(ev.peak_force),
                    *(_num(v) for v in (*point, *plane, *normal))])
    return buf.getvalue()


def _estimate_table(result: ReplayResult) -> Any:
    import pyarrow as pa

    est, det = result.estimate, result.detection
    cols: dict[str, Any] = {
        "t": pa.array(est.t, pa.float64()),
        "t_ns": pa.array(est.t_ns, pa.int64()),
    }
    for j, ax in enumerate("xyz"):
        cols[f"fe_{ax}"] = pa.array(np.ascontiguousarray(est.force[:, j]), pa.float64())
    for j, ax in enumerate("xyz"):
        cols[f"me_{ax}"] = pa.array(np.ascontiguousarray(est.torque[:, j]), pa.float64())
    cols["cd"] = pa.array(det.cd, pa.bool_())
    cols["cd0"] = pa.array(det.cd0, pa.bool_())
    cols["contact"] = pa.array(det.contact, pa.bool_())
    for j, ax in enumerate("xyz"):
        cols[f"hp_{ax}"] = pa.array(np.ascontiguousarray(det.hp[:, j]), pa.float64())
    meta = {
        "wrenchid.replay": json.dumps({
            "version": __version__,
            "frames": "body FRD about the body origin; t_ns absolute (ns)",
            "units": {"t": "s", "t_ns": "ns", "fe": "N", "me": "N·m", "hp": "N"},
            "estimator": est.method, "gains": est.gains.to_dict(),
            "torque_model": est.torque_model,
        }),
    }
    return pa.table(cols, metadata=meta)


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


def _relative(path: Path, out: Path | None) -> dict[str, str]:
    """``{"relative_path": ...}``: the input from the output directory, so that a tree of
    results and logs moved together still finds its inputs; empty across drives."""
    if out is None:
        return {}
    try:
        return {"relative_path": os.path.relpath(path.resolve(), out.resolve())}
    except ValueError:
        return {}


def _run_json(result: ReplayResult, out: Path | None = None) -> dict[str, Any]:
    fl, det = result.flight, result.detection
    veh = result.vehicle
    inputs: dict[str, Any] = {
        "log": {"path": str(result.log.resolve()), **_relative(result.log, out),
                "format": result.log_format,
                "sha256": result.log_sha256 or file_sha256(result.log),
                "size_bytes": (sum(p.stat().st_size for p in result.log.rglob("*") if p.is_file())
                               if result.log.is_dir() else result.log.stat().st_size)},
    }
    if veh.source is not None and Path(veh.source).is_file():
        inputs["vehicle"] = {"path": str(Path(veh.source).resolve()),
                             **_relative(Path(veh.source), out),
                             "sha256": file_sha256(Path(veh.source))}
    contacts = result.isolation.by_event()
    events = []
    for ev in det.events:
        rec: dict[str, Any] = {"id": ev.id, "kind": ev.kind, "t_start": ev.t_start,
                               "t_end": ev.t_end, "t_detect": ev.t_detect,
                               "peak_force": ev.peak_force}
        if ev.id in contacts:
            rec["isolation"] = contacts[ev.id].to_dict()
        onset = onset_state(fl, ev.t_start)
        if onset:
            rec["onset"] = onset
        events.append(rec)
    return {
        "command": "replay",
        "inputs": inputs,
        "vehicle": veh.to_dict(),
        "options": result.options.to_dict(),
        "grid": {"rate_hz": fl.rate_hz, "n_samples": len(fl), "t_start": float(fl.t[0]),
                 "t_end": float(fl.t[-1]), "t0_ns": fl.t0_ns},
        "streams": {name: {"topic": src.topic, "type": src.msgtype, "field": src.field,
                           "frame": src.frame, "stamp": src.stamp, "unit": src.unit}
                    for name, src in fl.sources.items()},
        "control_wrench": {"source": result.control.source,
                           "streams": list(result.control.streams),
                           "torque_model": result.options.torque_model},
        "thresholds": {"f_c": det.f_c.tolist(), "f_k": det.f_k,
                       "sources": dict(det.sources), "noise": dict(det.noise),
                       "drag_model": None if result.drag is None else result.drag.describe(),
                       "noise_sigma_hp": det.sigma.tolist(),
                       "t_k": det.config.t_k, "highpass": det.config.highpass,
                       "order": det.config.order, "cutoff_hz": det.config.cutoff_hz},
        "free_flight_bias": result.bias.to_dict(),
        "events": events,
        "counts": {k: sum(1 for e in det.events if e.kind == k) for k in EVENT_KINDS},
        "packages": _versions(),
        "warnings": list(result.warnings),
    }


def write_replay(result: ReplayResult, out_dir: str | Path) -> list[Path]:
    """Write estimate.parquet, events.csv and run.json into ``out_dir`` (created if needed).

    Every file is written to a temporary name in ``out_dir`` and renamed once all are written.

    Raises:
        ConfigError: ``out_dir`` exists and is not a directory, or cannot be written.
    """
    import pyarrow.parquet as pq

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"-o {out}: expected a directory, got an existing file")
    # build everything in memory before touching the disk
    table = _estimate_table(result)
    events = _events_csv(result)
    run = json.dumps(_clean(_run_json(result, out)), indent=2, allow_nan=False,
                     default=_json_default)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ConfigError(f"-o {out}: cannot create the directory ({err.strerror})") from None
    targets = [out / "estimate.parquet", out / "events.csv", out / "run.json"]
    tmps = [t.with_name(f".{t.name}.tmp-{os.getpid()}") for t in targets]
    try:
        # dictionary encoding only costs time on float columns
        pq.write_table(table, tmps[0], use_dictionary=False)
        tmps[1].write_text(events, encoding="utf-8")
        tmps[2].write_text(run + "\n", encoding="utf-8")
        for tmp, target in zip(tmps, targets, strict=True):
            tmp.replace(target)
    except OSError as err:
        for tmp in tmps:
            tmp.unlink(missing_ok=True)
        raise ConfigError(f"-o {out}: cannot write the outputs ({err.strerror})") from None
    return targets


def _json_default(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def replay(log: str | Path, vehicle: Vehicle, out_dir: str | Path,
           options: ReplayOptions | None = None) -> ReplayResult:
    """:func:`run_replay` then :func:`write_replay`."""
    result = run_replay(log, vehicle, options)
    write_replay(result, out_dir)
    return result


def _clean(x: Any) -> Any:
    """NaN and infinities as None, numpy scalars and arrays as Python values, recursively."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    if isinstance(x, np.generic):
        return _clean(x.item())
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
