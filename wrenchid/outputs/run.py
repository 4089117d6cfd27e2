"""``run.json``, the record of one ``wrenchid replay``: :class:`RunRecord` and its parts.

The layout (docs/replay.md): ``format_version``, ``command`` (``replay``), ``inputs`` (the log's
and the vehicle file's path, absolute and relative to the output directory, SHA-256; the log's
format and size), ``vehicle`` (the parameters used, in the vehicle-file schema), ``options``
(:class:`OptionsRecord`), ``grid``, ``streams`` (the source of each stream), ``control_wrench``,
``thresholds``, ``free_flight_bias``, ``events`` (with ``t_detect``, the isolation of
collisions and contacts and the state at the onset), ``counts``, ``packages``, ``warnings``.

:meth:`RunRecord.from_dict` reads every version: a file without ``format_version`` is version 1
(the keys added later, ``relative_path``, ``latency_s`` and ``onset``, may be absent); a newer
version, or a key whose value does not fit the layout, is refused with one line naming the file
and the key.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wrenchid.detect import EVENT_KINDS as DETECTED_KINDS
from wrenchid.errors import ConfigError, DataError
from wrenchid.estimate import BiasReport, EstimatorGains
from wrenchid.fileio import Transaction, dumps
from wrenchid.isolate import Contact
from wrenchid.outputs.common import Node, check_version, read_json
from wrenchid.replay import ReplayOptions
from wrenchid.vehicle import Vehicle, vehicle_from_dict

__all__ = [
    "EVENT_KINDS",
    "RUN_FORMAT_VERSION",
    "ControlRecord",
    "EventRecord",
    "GridRecord",
    "InputRecord",
    "IsolationSettings",
    "OnsetRecord",
    "OptionsRecord",
    "RotorRecord",
    "RunInputs",
    "RunRecord",
    "StreamRecord",
    "ThresholdsRecord",
    "VehicleRecord",
]

FloatArray = NDArray[np.float64]

RUN_FORMAT_VERSION = 1
"""The version of ``run.json`` this wrenchid writes and the newest it reads."""

EVENT_KINDS: tuple[str, ...] = DETECTED_KINDS
"""Event kinds, in the order of ``counts`` (the detector's, :data:`wrenchid.detect.EVENT_KINDS`)."""

_WRENCH = ("fe_x", "fe_y", "fe_z", "me_x", "me_y", "me_z")


def _vec(x: FloatArray) -> list[float | None]:
    return [float(v) if math.isfinite(v) else None for v in np.asarray(x, dtype=float)]


@dataclass(frozen=True)
class InputRecord:
    """One input file of the replay.

    Attributes:
        path: absolute path when replayed.
        sha256: SHA-256 of the file (of every file, for a folder log); "" when not recorded.
        relative_path: the path from the output directory, or None (across drives, or files
            written before it was recorded).
        format: the reader's format name (the log only).
        size_bytes: the size (B; the log only).
    """

    path: str
    sha256: str = ""
    relative_path: str | None = None
    format: str | None = None
    size_bytes: int | None = None

    def to_dict(self) -> dict[str, Any]:
        """The JSON object."""
        out: dict[str, Any] = {"path": self.path}
        if self.relative_path is not None:
            out["relative_path"] = self.relative_path
        if self.format is not None:
            out["format"] = self.format
        out["sha256"] = self.sha256
        if self.size_bytes is not None:
            out["size_bytes"] = self.size_bytes
        return out

    @classmethod
    def from_node(cls, n: Node) -> InputRecord:
        """Read one input."""
        size = n["size_bytes"]
        return cls(n["path"].text(), n["sha256"].opt_text() or "",
                   n["relative_path"].opt_text(), n["format"].opt_text(),
                   None if size.is_null else size.integer())

    def candidates(self) -> list[str]:
        """The path and the relative path (from the output directory) to look for it at."""
        return [self.path] + ([self.relative_path] if self.relative_path else [])


@dataclass(frozen=True)
class RunInputs:
    """The log and the vehicle file of a replay (the vehicle file: when it was a file)."""

    log: InputRecord
    vehicle: InputRecord | None = None

    def to_dict(self) -> dict[str, Any]:
        """The JSON object."""
        out = {"log": self.log.to_dict()}
        if self.vehicle is not None:
            out["vehicle"] = self.vehicle.to_dict()
        return out

    @classmethod
    def from_node(cls, n: Node) -> RunInputs:
        """Read ``inputs``."""
        veh = n["vehicle"].optional()
        return cls(InputRecord.from_node(n["log"]),
                   None if veh is None else InputRecord.from_node(veh))


@dataclass(frozen=True)
class RotorRecord:
    """A rotor of the vehicle as drawn: position (3,) (m, body FRD), diameter (m) or None."""

    position: FloatArray
    diameter: float | None


@dataclass(frozen=True, eq=False)
class VehicleRecord:
    """The vehicle a replay used.

    Attributes:
        data: the parameters in the vehicle-file schema (read into a
            :class:`~wrenchid.vehicle.Vehicle` by :meth:`model`).
        name: the vehicle's name, or None.
        mass: mass (kg), or None.
        hull: (k, 3) hull vertices (m, body FRD; the eight corners of a box hull), or None.
        rotors: position and diameter of each rotor.
        has_ft_sensor: whether the vehicle file places a force-torque sensor.
    """

    data: Mapping[str, Any]
    name: str | None = None
    mass: float | None = None
    hull: FloatArray | None = None
    rotors: tuple[RotorRecord, ...] = ()
    has_ft_sensor: bool = False

    def model(self, source: str) -> Vehicle:
        """The vehicle (``source`` names it in messages).

        Raises:
            VehicleError: parameters that do not make a vehicle.
        """
        return vehicle_from_dict(dict(self.data), source=source)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "vehicle") -> VehicleRecord:
        """The record of a mapping in the vehicle-file schema (``where`` names it in
        messages)."""
        return cls.from_node(Node(data, where, "vehicle"))

    @classmethod
    def from_node(cls, n: Node) -> VehicleRecord:
        """Read ``vehicle``: the parts the report draws are checked, the rest is kept."""
        data = n.mapping()
        rotors = []
        if not n["rotors"].is_null:
            for r in n["rotors"].elements():
                if r["position"].is_null:
                    continue
                rotors.append(RotorRecord(r["position"].numbers(3), r["diameter"].opt_number()))
        hull = None
        h = n["hull"].optional()
        if h is not None:
            if not h["box"].is_null:
                e = h["box"].numbers(3) / 2.0
                hull = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1)
                                 for sz in (-1, 1)], dtype=float) * e
            elif not h["vertices"].is_null:
                rows = [v.numbers(3) for v in h["vertices"].elements()]
                hull = np.array(rows, dtype=float).reshape(-1, 3)
        name = n["name"].value if isinstance(n["name"].value, str) else None
        return cls(dict(data), name, n["mass"].opt_number(), hull, tuple(rotors),
                   not n["ft_sensor"].is_null)


@dataclass(frozen=True)
class IsolationSettings:
    """Isolation settings of a replay (:class:`wrenchid.isolate.IsolationConfig`)."""

    kinds: tuple[str, ...]
    select_ratio: float
    trust_ratio: float
    min_hit_fraction: float

    def to_dict(self) -> dict[str, Any]:
        """The JSON object."""
        return {"kinds": list(self.kinds), "select_ratio": self.select_ratio,
                "trust_ratio": self.trust_ratio, "min_hit_fraction": self.min_hit_fraction}

    @classmethod
    def from_node(cls, n: Node) -> IsolationSettings:
        """Read ``options.isolation``."""
        return cls(n["kinds"].texts(), n["select_ratio"].number(), n["trust_ratio"].number(),
                   n["min_hit_fraction"].number())


@dataclass(frozen=True, eq=False)
class OptionsRecord:
    """The options of a replay (:class:`wrenchid.replay.ReplayOptions`).

    Attributes:
        estimator: ``hybrid``, ``momentum`` or ``acceleration``.
        gains: estimator gains K_I,f, K_I,m (1/s).
        torque_model: ``speed``, ``speed-accel`` or ``current``.
        detector: the detector settings (the fields of
            :class:`wrenchid.detect.DetectorConfig`; null: chosen from the data).
        isolation: the isolation settings.
        topics: ``STREAM=TOPIC[:field]`` overrides.
        frame: ``auto``, ``ros`` or ``ned``.
        start_s, end_s: the time window (s from the log start), or None.
        rate_hz: the grid rate asked for (Hz), or None (the IMU's).
        strict: reader warnings were errors.
        latency_s: known stream delays (s) by stream.
    """

    estimator: str
    gains: EstimatorGains
    torque_model: str
    detector: Mapping[str, Any]
    isolation: IsolationSettings
    topics: tuple[str, ...] = ()
    frame: str = "auto"
    start_s: float | None = None
    end_s: float | None = None
    rate_hz: float | None = None
    strict: bool = False
    latency_s: Mapping[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The JSON object."""
        return {
            "estimator": self.estimator, "gains": self.gains.to_dict(),
            "torque_model": self.torque_model, "detector": dict(self.detector),
            "isolation": self.isolation.to_dict(), "topics": list(self.topics),
            "frame": self.frame, "start_s": self.start_s, "end_s": self.end_s,
            "rate_hz": self.rate_hz, "strict": self.strict, "latency_s": dict(self.latency_s),
        }

    @classmethod
    def from_options(cls, options: ReplayOptions) -> OptionsRecord:
        """The record of replay options."""
        return cls.from_node(Node(options.to_dict(), "options", "options"))

    @classmethod
    def from_node(cls, n: Node) -> OptionsRecord:
        """Read ``options``."""
        g = n["gains"]
        try:
            gains = EstimatorGains(g["k_force"].numbers(3, scalar_ok=True),
                                   g["k_torque"].numbers(3, scalar_ok=True))
        except ConfigError as err:
            raise DataError(f"{n.where}: {g.key}: {err}") from None
        lat = n["latency_s"]
        latency = {} if lat.is_null else {k: v.number() for k, v in lat.items()}
        return cls(n["estimator"].text(), gains, n["torque_model"].text(),
                   n["detector"].settings(), IsolationSettings.from_node(n["isolation"]),
                   n["topics"].texts(), n["frame"].text(), n["start_s"].opt_number(),
                   n["end_s"].opt_number(), n["rate_hz"].opt_number(), n["strict"].boolean(),
                   latency)


@dataclass(frozen=True)
class GridRecord:
    """The time grid: rate (Hz), samples, first and last time (s from the log start), and
    the absolute stamp of t = 0 (ns)."""

    rate_hz: float
    n_samples: int
    t_start: float
    t_end: float
    t0_ns: int

    def to_dict(self) -> dict[str, Any]:
        """The JSON object."""
        return {"rate_hz": self.rate_hz, "n_samples": self.n_samples, "t_start": self.t_start,
                "t_end": self.t_end, "t0_ns": self.t0_ns}

    @classmethod
    def from_node(cls, n: Node) -> GridRecord:
        """Read ``grid``."""
        return cls(n["rate_hz"].number(), n["n_samples"].integer(), n["t_start"].number(),
                   n["t_end"].number(), n["t0_ns"].integer())


@dataclass(frozen=True)
class StreamRecord:
    """Where one stream came from: topic, message type, field path, frame convention, stamp
    source and unit (each None when the reader had none)."""

    topic: str | None
    type: str | None
    field: str | None
    frame: str | None
    stamp: str | None
    unit: str | None

    def to_dict(self) -> dict[str, Any]:
        """The JSON object."""
        return {"topic": self.topic, "type": self.type, "field": self.field,
                "frame": self.frame, "stamp": self.stamp, "unit": self.unit}

    @classmethod
    def from_node(cls, n: Node) -> StreamRecord:
        """Read one entry of ``streams``."""
        return cls(*(n[k].opt_text() for k in ("topic", "type", "field", "frame", "stamp",
                                               "unit")))


@dataclass(frozen=True)
class ControlRecord:
    """The control wrench: its source, the streams it came from and the torque model.

    Attributes:
        source: ``rotor_speed``, ``rotor_current``, ``actuator_command``, ``wrench_command``...
        streams: the Flight streams it was computed from.
        torque_model: ``speed``, ``speed-accel`` or ``current``.
        propulsion: the propulsion model that turned the streams into rotor thrust and torque
            (``rotor_speed``, or a command model such as ``px4_normalised``, ``px4_pwm``,
            ``ardupilot_pwm``); empty in files written before it was recorded.
        propulsion_parameters: the parameters that model used, by name (the log's parameters
            by the autopilot's names, the vehicle file's by key path).
    """

    source: str
    streams: tuple[str, ...]
    torque_model: str
    propulsion: str = ""
    propulsion_parameters: Mapping[str, float | str] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The JSON object."""
        out: dict[str, Any] = {"source": self.source, "streams": list(self.streams),
                               "torque_model": self.torque_model}
        if self.propulsion:
            out["propulsion"] = self.propulsion
            out["propulsion_parameters"] = dict(self.propulsion_parameters)
        return out

    @classmethod
    def from_node(cls, n: Node) -> ControlRecord:
        """Read ``control_wrench``."""
        model = n["propulsion"].opt_text() if n["propulsion"].present else None
        params: dict[str, float | str] = {}
        if n["propulsion_parameters"].present:
            for key, v in n["propulsion_parameters"].items():
                params[key] = v.text() if isinstance(v.value, str) else v.number()
        return cls(n["source"].text(), n["streams"].texts(), n["torque_model"].text(),
                   model or "", params)


@dataclass(frozen=True, eq=False)
class ThresholdsRecord:
    """The detector's thresholds as used.

    Attributes:
        f_c: (3,) CD thresholds of (40) (N).
        f_k: CD0 threshold of (41) (N).
        noise_sigma_hp: (3,) noise spread of the high-pass force (N).
        t_k: contact time T_k (s).
        highpass: filter type; order: its order; cutoff_hz: its cut-off (Hz).
    """

    f_c: FloatArray
    f_k: float
    noise_sigma_hp: FloatArray
    t_k: float
    highpass: str
    order: int
    cutoff_hz: float

    def to_dict(self) -> dict[str, Any]:
        """The JSON object."""
        return {"f_c": _vec(self.f_c), "f_k": self.f_k,
                "noise_sigma_hp": _vec(self.noise_sigma_hp), "t_k": self.t_k,
                "highpass": self.highpass, "order": self.order, "cutoff_hz": self.cutoff_hz}

    @classmethod
    def from_node(cls, n: Node) -> ThresholdsRecord:
        """Read ``thresholds``."""
        return cls(n["f_c"].numbers(3, scalar_ok=True), n["f_k"].number(),
                   n["noise_sigma_hp"].numbers(3), n["t_k"].number(), n["highpass"].text(),
                   n["order"].integer(), n["cutoff_hz"].number())


def _bias(n: Node) -> BiasReport:
    def six(key: str) -> FloatArray:
        part = n[key]
        return np.array([part[c].number() for c in _WRENCH], dtype=float)

    return BiasReport(six("mean"), six("std"), six("p95_abs"), n["n_samples"].integer(),
                      n["duration_s"].number())


def _contact(n: Node) -> Contact:
    nan3 = np.full(3, np.nan)
    body, world = n["force_body"].opt_numbers(3), n["force_world"].opt_numbers(3)
    return Contact(n["event_id"].integer(), n["point"].numbers(3), n["alpha"].number(),
                   n["plane_point"].numbers(3), n["normal"].numbers(3),
                   n["normal_body"].numbers(3), n["force"].number(), n["n_samples"].integer(),
                   n["hit_fraction"].number(), n["spread"].number(), n["flags"].texts(),
                   nan3 if body is None else body, nan3 if world is None else world)


@dataclass(frozen=True, eq=False)
class OnsetRecord:
    """The vehicle's state as an event began (see :func:`wrenchid.replay.onset_state`).

    Attributes:
        position: (3,) position (m, world NED), or None.
        attitude: (4,) attitude quaternion (w, x, y, z), or None.
        velocity: (3,) approach velocity (m/s, world NED), or None.
    """

    position: FloatArray | None = None
    attitude: FloatArray | None = None
    velocity: FloatArray | None = None

    def to_dict(self) -> dict[str, Any]:
        """The JSON object (only the parts that were found)."""
        out: dict[str, Any] = {}
        for k in ("position", "attitude", "velocity"):
            v = getattr(self, k)
            if v is not None:
                out[k] = [float(x) for x in v]
        return out

    @classmethod
    def from_node(cls, n: Node) -> OnsetRecord:
        """Read an event's ``onset``."""
        n.mapping()
        return cls(n["position"].opt_numbers(3), n["attitude"].opt_numbers(4),
                   n["velocity"].opt_numbers(3))


@dataclass(frozen=True, eq=False)
class EventRecord:
    """One detected event.

    Attributes:
        id: 1, 2, ... in time order.
        kind: one of :data:`EVENT_KINDS`.
        t_start, t_end: onset and end (s from the log start).
        t_detect: first sample above the threshold (s), NaN when not recorded.
        peak_force: largest ‖f̂_e‖ (N).
        isolation: the contact point and plane (collisions and contacts), or None.
        onset: the state at the onset, or None (a log without position or attitude, or a
            file written before it was recorded).
    """

    id: int
    kind: str
    t_start: float
    t_end: float
    t_detect: float
    peak_force: float
    isolation: Contact | None = None
    onset: OnsetRecord | None = None

    def to_dict(self) -> dict[str, Any]:
        """The JSON object, in the form ``wrenchid simulate collision`` reads."""
        out: dict[str, Any] = {"id": self.id, "kind": self.kind, "t_start": self.t_start,
                               "t_end": self.t_end, "t_detect": self.t_detect,
                               "peak_force": self.peak_force}
        if self.isolation is not None:
            out["isolation"] = self.isolation.to_dict()
        if self.onset is not None:
            out["onset"] = self.onset.to_dict()
        return out

    @classmethod
    def from_node(cls, n: Node) -> EventRecord:
        """Read one entry of ``events``."""
        iso = n["isolation"].optional()
        onset = n["onset"].optional()
        return cls(n["id"].integer(), n["kind"].text(), n["t_start"].number(),
                   n["t_end"].number(), n["t_detect"].number(), n["peak_force"].number(),
                   None if iso is None else _contact(iso),
                   None if onset is None else OnsetRecord.from_node(onset))


@dataclass(frozen=True, eq=False)
class RunRecord:
    """The content of ``run.json`` (see the module docstring).

    Attributes:
        inputs: the log and the vehicle file.
        vehicle: the vehicle used, or None (a file edited by hand).
        options: the replay options.
        grid: the time grid.
        streams: the source of each aligned stream, by stream name.
        control_wrench: where the control wrench came from.
        thresholds: the detector thresholds.
        free_flight_bias: the estimate's statistics in free flight.
        events: the events in time order.
        counts: events per kind.
        packages: versions of wrenchid and its readers (None: not installed).
        warnings: the messages of the replay.
        command: ``replay``.
        format_version: the version of the file's layout.
    """

    inputs: RunInputs
    vehicle: VehicleRecord | None
    options: OptionsRecord
    grid: GridRecord
    streams: Mapping[str, StreamRecord]
    control_wrench: ControlRecord
    thresholds: ThresholdsRecord
    free_flight_bias: BiasReport
    events: tuple[EventRecord, ...]
    counts: Mapping[str, int]
    packages: Mapping[str, str | None]
    warnings: tuple[str, ...] = ()
    command: str = "replay"
    format_version: int = RUN_FORMAT_VERSION

    def event(self, event_id: int) -> EventRecord | None:
        """The event of id ``event_id``, or None."""
        return next((e for e in self.events if e.id == event_id), None)

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``run.json``."""
        out: dict[str, Any] = {"format_version": RUN_FORMAT_VERSION, "command": self.command,
                               "inputs": self.inputs.to_dict()}
        if self.vehicle is not None:
            out["vehicle"] = dict(self.vehicle.data)
        out.update({
            "options": self.options.to_dict(),
            "grid": self.grid.to_dict(),
            "streams": {k: s.to_dict() for k, s in self.streams.items()},
            "control_wrench": self.control_wrench.to_dict(),
            "thresholds": self.thresholds.to_dict(),
            "free_flight_bias": self.free_flight_bias.to_dict(),
            "events": [e.to_dict() for e in self.events],
            "counts": dict(self.counts),
            "packages": dict(self.packages),
            "warnings": list(self.warnings),
        })
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "run.json") -> RunRecord:
        """Read a ``run.json`` document of any version up to :data:`RUN_FORMAT_VERSION`.

        Args:
            data: the parsed JSON object.
            where: the file, for messages.

        Raises:
            DataError: a newer version, or a key missing or of the wrong kind (the message
                names ``where`` and the key).
        """
        n = Node(data, where)
        version = check_version(n.mapping().get("format_version"), RUN_FORMAT_VERSION, where)
        veh = n["vehicle"].optional()
        return cls(
            inputs=RunInputs.from_node(n["inputs"]),
            vehicle=None if veh is None else VehicleRecord.from_node(veh),
            options=OptionsRecord.from_node(n["options"]),
            grid=GridRecord.from_node(n["grid"]),
            streams={k: StreamRecord.from_node(s) for k, s in n["streams"].items()},
            control_wrench=ControlRecord.from_node(n["control_wrench"]),
            thresholds=ThresholdsRecord.from_node(n["thresholds"]),
            free_flight_bias=_bias(n["free_flight_bias"]),
            events=tuple(EventRecord.from_node(e) for e in n["events"].elements()),
            counts={k: c.integer() for k, c in n["counts"].items()},
            packages={k: p.opt_text() for k, p in n["packages"].items()},
            warnings=n["warnings"].texts(),
            command=n["command"].text(),
            format_version=version,
        )

    @classmethod
    def read(cls, path: str | Path) -> RunRecord:
        """Read ``run.json`` at ``path``.

        Raises:
            DataError: an unreadable file, a newer version or a malformed key (one line
                naming the file and the key).
        """
        p = Path(path)
        return cls.from_dict(read_json(p), str(p))

    def text(self) -> str:
        """The file's text (:func:`wrenchid.fileio.dumps`, indented by 2)."""
        return dumps(self.to_dict(), indent=2) + "\n"

    def write(self, tx: Transaction, path: str | Path) -> Path:
        """Write ``run.json`` at ``path`` in the transaction ``tx``."""
        return tx.write_text(path, self.text())

