"""``results.mcap``: a replay's results as ROS 2 messages, to open beside the source log.

Every message is stamped (header and MCAP log time) with the source log's own clock: the
absolute ``t_ns`` of ``estimate.parquet``, so Foxglove and PlotJuggler line the file up with
the log it came from. Frames follow REP-103: the body frame ``base_link`` is FLU and the world
frame ``map`` is ENU (REP-105's world-fixed frame), converted here from wrenchid's FRD and NED;
this module and the log readers are the only places where frames are converted.

=========================  =====================================  ==============  ==========
topic                      type                                   frame           rate
=========================  =====================================  ==============  ==========
``/wrenchid/wrench``       ``geometry_msgs/msg/WrenchStamped``    ``base_link``   grid
``/wrenchid/force_world``  ``geometry_msgs/msg/Vector3Stamped``   ``map``         grid
``/wrenchid/highpass``     ``geometry_msgs/msg/Vector3Stamped``   ``base_link``   grid
``/wrenchid/detector``     ``std_msgs/msg/UInt8MultiArray``       (none)          on change
``/tf``                    ``tf2_msgs/msg/TFMessage``             ``map`` →       ≤ 50 Hz
                                                                  ``base_link``
``/wrenchid/events``       ``visualization_msgs/msg/MarkerArray`` both            per event
=========================  =====================================  ==============  ==========

* the wrench: f̂_e (N) and m̂_e (N·m, about the body origin) in ``base_link``;
* the world force: R f̂_e in ``map``; NaN where the attitude is not valid;
* the high-pass force of the detector (N), in ``base_link``;
* the detector flags, ``data`` = [cd, cd0, contact, flying, usable] (0/1), published at the
  first and last samples and on both sides of every change, so that a plot of them steps
  where they change (the layout's one dimension is labelled with the names);
* the transform ``map`` → ``base_link`` from the log's attitude and position, at every k-th
  grid sample with k the smallest integer that keeps the rate at or below :data:`TF_MAX_HZ`,
  where the attitude (and position, if the log has one) is valid; without a position stream
  the translation is zero (the metadata record says so);
* per event one MarkerArray at its onset, every marker with the event's duration as lifetime
  (at least :data:`MIN_LIFETIME_S`, as ROS reads 0 as forever): a sphere at the contact point
  and an arrow of the peak force ending there (both ``base_link``, frame-locked), a thin square
  of the contact plane at the plane point (``map``), and a text label with kind, id and peak
  force; markers whose position the replay did not determine are left out.

A Metadata record ``wrenchid.results`` holds ``format_version`` and what the file was made from.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader
from numpy.typing import NDArray

from wrenchid import __version__
from wrenchid.errors import DataError
from wrenchid.fileio import Transaction
from wrenchid.frames import body_flu_to_frd, quat_rotate, world_enu_to_ned, world_quat_ros_to_ned
from wrenchid.outputs.common import check_version
from wrenchid.outputs.mcap_write import McapTopic, write_mcap
from wrenchid.outputs.ros2_msgs import FixedLayout, LeafPath, encode, registry, schema_text
from wrenchid.replay import ReplayResult

__all__ = [
    "BODY_FRAME",
    "FLAGS",
    "MIN_LIFETIME_S",
    "RESULTS_FORMAT_VERSION",
    "RESULTS_MCAP",
    "TF_MAX_HZ",
    "TOPICS",
    "WORLD_FRAME",
    "EventMarkers",
    "ResultsMcap",
    "ResultsMcapInfo",
    "read_results_mcap",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]
Rows = IntArray | slice
"""Rows of a topic: indices, or a slice for consecutive ones."""

RESULTS_MCAP = "results.mcap"
"""The file name in a replay output directory."""
RESULTS_FORMAT_VERSION = 1
"""The version of ``results.mcap`` this wrenchid writes and the newest it reads."""
METADATA = "wrenchid.results"
"""The name of the file's Metadata record."""

BODY_FRAME = "base_link"
"""The body frame (REP-103 FLU)."""
WORLD_FRAME = "map"
"""The world frame (ENU, REP-105's world-fixed frame)."""
TF_MAX_HZ = 50.0
"""Largest rate of ``/tf`` (Hz)."""
MIN_LIFETIME_S = 0.5
"""Shortest marker lifetime (s): takeoff and landing last no time, and ROS reads 0 as forever."""
FLAGS: tuple[str, ...] = ("cd", "cd0", "contact", "flying", "usable")
"""The detector flags, in the order of ``/wrenchid/detector``'s ``data``."""

TOPICS: dict[str, tuple[str, str]] = {
    "wrench": ("/wrenchid/wrench", "geometry_msgs/msg/WrenchStamped"),
    "force_world": ("/wrenchid/force_world", "geometry_msgs/msg/Vector3Stamped"),
    "highpass": ("/wrenchid/highpass", "geometry_msgs/msg/Vector3Stamped"),
    "detector": ("/wrenchid/detector", "std_msgs/msg/UInt8MultiArray"),
    "tf": ("/tf", "tf2_msgs/msg/TFMessage"),
    "events": ("/wrenchid/events", "visualization_msgs/msg/MarkerArray"),
}
"""``{name: (topic, type)}`` of ``results.mcap``, in channel order."""

ARROW_M_PER_N = 0.01
"""Length of the force arrow per newton of peak force (m/N), within [0.05, 0.5] m."""
PLANE_SIDE_M = 0.3
"""Side of the square drawn for a contact plane (m): a display size, not a measured one."""

_COLORS = {"collision": (1.0, 0.2, 0.2), "contact": (1.0, 0.6, 0.0), "wind": (0.3, 0.6, 1.0),
           "load": (0.7, 0.47, 0.64), "takeoff": (0.3, 0.8, 0.3), "landing": (0.3, 0.8, 0.3)}
_ARROW, _CUBE, _SPHERE, _TEXT = 0, 1, 2, 9
_XYZ = ("x", "y", "z")


@dataclass(frozen=True)
class EventMarkers:
    """What the markers of one event show.

    Attributes:
        id: the event's id.
        kind: its kind.
        t_start_ns: onset stamp (ns, the log's clock).
        t_end_ns: stamp of its last sample (ns).
        peak_force: peak force (N).
        point: (3,) contact point (m, body FRD); NaN when not located.
        direction: (3,) unit direction of the force on the vehicle (body FRD); NaN when none.
        plane_point: (3,) point of the contact plane (m, world NED); NaN when not located.
        normal: (3,) plane normal (world NED); NaN when not located.
    """

    id: int
    kind: str
    t_start_ns: int
    t_end_ns: int
    peak_force: float
    point: FloatArray = field(default_factory=lambda: np.full(3, np.nan))
    direction: FloatArray = field(default_factory=lambda: np.full(3, np.nan))
    plane_point: FloatArray = field(default_factory=lambda: np.full(3, np.nan))
    normal: FloatArray = field(default_factory=lambda: np.full(3, np.nan))


@dataclass(frozen=True, eq=False)
class ResultsMcap:
    """The content of ``results.mcap``, in wrenchid's frames (converted when written).

    Attributes:
        t_ns: (n,) grid stamps (ns, the source log's clock).
        force: (n, 3) f̂_e (N, body FRD).
        torque: (n, 3) m̂_e (N·m, body FRD, about the body origin).
        hp: (n, 3) high-pass force (N, body FRD).
        flags: (n, 5) the detector flags :data:`FLAGS`.
        attitude: (n, 4) body FRD to world NED, (w, x, y, z).
        attitude_valid: (n,) where the attitude is valid.
        position: (n, 3) position (m, world NED), or None when the log has none.
        position_valid: (n,) where the position is valid (ignored without a position).
        events: the events' markers.
        metadata: extra ``key: value`` text for the Metadata record.
    """

    t_ns: IntArray
    force: FloatArray
    torque: FloatArray
    hp: FloatArray
    flags: BoolArray
    attitude: FloatArray
    attitude_valid: BoolArray
    position: FloatArray | None = None
    position_valid: BoolArray | None = None
    events: tuple[EventMarkers, ...] = ()
    metadata: Mapping[str, str] = field(default_factory=dict)

    @classmethod
    def from_result(cls, result: ReplayResult) -> ResultsMcap:
        """The results of a replay."""
        est, det, fl = result.estimate, result.detection, result.flight
        t_ns = est.t_ns
        contacts = result.isolation.by_event()
        events = []
        for ev in det.events:
            c = contacts.get(ev.id)
            located = {} if c is None else {"point": c.point, "direction": c.normal_body,
                                             "plane_point": c.plane_point, "normal": c.normal}
            events.append(EventMarkers(ev.id, ev.kind, int(t_ns[ev.i_start]),
                                       int(t_ns[ev.i_end]), float(ev.peak_force),
                                       **{k: np.asarray(v, dtype=float)
                                          for k, v in located.items()}))
        flags = np.stack([det.cd, det.cd0, det.contact, det.flying, det.usable], axis=1)
        pos = fl.data.get("position")
        meta = {"source_log": str(result.log), "source_sha256": result.log_sha256,
                "source_format": result.log_format, "estimator": est.method}
        return cls(t_ns, est.force, est.torque, det.hp, flags.astype(bool), fl.attitude,
                   np.asarray(fl.valid["attitude"], dtype=bool), pos,
                   None if pos is None else np.asarray(fl.valid["position"], dtype=bool),
                   tuple(events), meta)

    def __len__(self) -> int:
        return int(self.t_ns.shape[0])

    def tf_rows(self) -> IntArray:
        """The grid samples ``/tf`` is published at."""
        n = len(self)
        if n == 0:
            return np.zeros(0, np.int64)
        dt = float(np.median(np.diff(self.t_ns))) if n > 1 else 1e9 / TF_MAX_HZ
        step = max(1, math.ceil(1e9 / (dt * TF_MAX_HZ) - 1e-6))
        rows = np.arange(0, n, step, dtype=np.int64)
        ok = self.attitude_valid[rows]
        if self.position is not None and self.position_valid is not None:
            ok &= self.position_valid[rows]
        return rows[ok]

    def flag_rows(self) -> IntArray:
        """The grid samples ``/wrenchid/detector`` is published at."""
        n = len(self)
        if n == 0:
            return np.zeros(0, np.int64)
        change = np.flatnonzero(np.any(self.flags[1:] != self.flags[:-1], axis=1)) + 1
        return np.unique(np.concatenate([[0, n - 1], change - 1, change])).astype(np.int64)

    def topics(self) -> list[McapTopic]:
        """The channels of the file, in :data:`TOPICS` order.

        The messages of the grid topics are computed chunk by chunk as the file is written
        (row-wise operations: the same numbers as on the whole arrays)."""
        body = {"header": {"frame_id": BODY_FRAME}}

        def stamp(r: Rows) -> dict[LeafPath, Any]:
            sec, nsec = np.divmod(self.t_ns[r], 1_000_000_000)
            return {("header", "stamp", "sec"): sec, ("header", "stamp", "nanosec"): nsec}

        def wrench(r: Rows) -> dict[LeafPath, Any]:
            return {**stamp(r), **_vec(("wrench", "force"), body_flu_to_frd(self.force[r])),
                    **_vec(("wrench", "torque"), body_flu_to_frd(self.torque[r]))}

        def force_world(r: Rows) -> dict[LeafPath, Any]:
            world = world_enu_to_ned(quat_rotate(self.attitude[r], self.force[r]))
            world[~self.attitude_valid[r]] = np.nan
            return {**stamp(r), **_vec(("vector",), world)}

        def highpass(r: Rows) -> dict[LeafPath, Any]:
            return {**stamp(r), **_vec(("vector",), body_flu_to_frd(self.hp[r]))}

        sec, nsec = np.divmod(self.t_ns, 1_000_000_000)
        out = [
            _grid("wrench", {"header": body["header"], "wrench": {}}, self.t_ns, wrench),
            _grid("force_world", {"header": {"frame_id": WORLD_FRAME}}, self.t_ns, force_world),
            _grid("highpass", body, self.t_ns, highpass),
            self._flags_topic(),
            self._tf_topic(sec, nsec),
        ]
        name, typ = TOPICS["events"]
        reg = registry(typ)
        out.append(McapTopic.of_messages(
            name, typ, schema_text(typ), [e.t_start_ns for e in self.events],
            [encode(typ, {"markers": event_markers(e)}, reg) for e in self.events]))
        return out

    def _flags_topic(self) -> McapTopic:
        name, typ = TOPICS["detector"]
        rows = self.flag_rows()
        example = {"layout": {"dim": [{"label": ",".join(FLAGS), "size": len(FLAGS),
                                       "stride": len(FLAGS)}]},
                   "data": [0] * len(FLAGS)}
        layout = FixedLayout.of(typ, example)
        flags = self.flags[rows].astype(np.uint8)

        def columns(r: Rows) -> dict[LeafPath, Any]:
            return {("data", j): flags[r, j] for j in range(len(FLAGS))}

        return _fixed(name, typ, layout, self.t_ns[rows], columns)

    def _tf_topic(self, sec: IntArray, nsec: IntArray) -> McapTopic:
        name, typ = TOPICS["tf"]
        rows = self.tf_rows()
        q = world_quat_ros_to_ned(self.attitude[rows])  # the map is its own inverse
        p = (np.zeros((rows.size, 3)) if self.position is None
             else world_enu_to_ned(self.position[rows]))
        head = ("transforms", 0)
        layout = FixedLayout.of(typ, {"transforms": [{"header": {"frame_id": WORLD_FRAME},
                                                      "child_frame_id": BODY_FRAME}]})
        cols: dict[LeafPath, Any] = {(*head, "header", "stamp", "sec"): sec[rows],
                                     (*head, "header", "stamp", "nanosec"): nsec[rows]}
        cols.update(_vec((*head, "transform", "translation"), p))
        for j, k in enumerate(("w", "x", "y", "z")):
            cols[(*head, "transform", "rotation", k)] = q[:, j]

        def columns(r: Rows) -> dict[LeafPath, Any]:
            return {k: np.asarray(v)[r] for k, v in cols.items()}

        return _fixed(name, typ, layout, self.t_ns[rows], columns)

    def file_metadata(self) -> dict[str, str]:
        """The ``wrenchid.results`` Metadata record."""
        return {"format_version": str(RESULTS_FORMAT_VERSION), "wrenchid": __version__,
                "body_frame": f"{BODY_FRAME} (REP-103 FLU)",
                "world_frame": f"{WORLD_FRAME} (ENU)",
                "stamps": "the source log's clock (estimate.parquet t_ns)",
                "tf_max_hz": f"{TF_MAX_HZ:g}",
                "tf_translation": "log position" if self.position is not None
                else "zero: the log has no position stream",
                **{k: str(v) for k, v in self.metadata.items()}}

    def write_to(self, stream: IO[bytes]) -> None:
        """Write the file's bytes to a binary stream."""
        write_mcap(stream, self.topics(), {METADATA: self.file_metadata()},
                   library=f"wrenchid {__version__}")

    def write(self, tx: Transaction, path: str | Path) -> Path:
        """Write ``results.mcap`` at ``path`` in the transaction ``tx``."""
        with tx.open(path, "wb") as fh:
            self.write_to(fh)
        return Path(path)


def _vec(prefix: LeafPath, v: FloatArray) -> dict[LeafPath, FloatArray]:
    return {(*prefix, k): v[:, j] for j, k in enumerate(_XYZ)}


def _grid(name: str, example: Mapping[str, Any], t_ns: IntArray,
          columns: Callable[[Rows], Mapping[LeafPath, Any]]) -> McapTopic:
    """A topic with one message per grid sample, ``columns(rows)`` its leaves' values."""
    topic, typ = TOPICS[name]
    return _fixed(topic, typ, FixedLayout.of(typ, example), t_ns, columns)


def _fixed(topic: str, typ: str, layout: FixedLayout, t_ns: IntArray,
           columns: Callable[[Rows], Mapping[LeafPath, Any]]) -> McapTopic:
    """A topic of messages of one layout, with ``columns(rows)`` the values of their leaves."""

    def payload(r: IntArray) -> NDArray[np.uint8]:
        return layout.fill(r.size, columns(r))

    def fill(r: IntArray, out: NDArray[np.uint8]) -> None:
        # consecutive rows (the grid topics' in a chunk) as a slice: views, not copies
        run = r.size > 0 and int(r[-1]) - int(r[0]) + 1 == r.size
        layout.fill_into(out, columns(slice(int(r[0]), int(r[-1]) + 1) if run else r))

    return McapTopic(topic, typ, schema_text(typ), t_ns, payload, layout.size, fill=fill)


def _time(ns: int) -> dict[str, int]:
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return {"sec": sec, "nanosec": nsec}


def _point(v: FloatArray) -> dict[str, float]:
    return {k: float(x) for k, x in zip(_XYZ, v, strict=True)}


def _z_to(n: FloatArray) -> dict[str, float]:
    """The quaternion (ROS field names) turning +z onto the unit vector ``n``."""
    u = n / np.linalg.norm(n)
    if u[2] < -1.0 + 1e-12:
        return {"x": 1.0, "y": 0.0, "z": 0.0, "w": 0.0}
    q = np.array([-u[1], u[0], 0.0, 1.0 + u[2]])
    q /= np.linalg.norm(q)
    return {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]), "w": float(q[3])}


def event_markers(e: EventMarkers) -> list[dict[str, Any]]:
    """The markers of one event (ROS frames), as message dicts of ``visualization_msgs/Marker``.

    Namespaces ``wrenchid/point``, ``wrenchid/force``, ``wrenchid/plane`` and
    ``wrenchid/label`` (so that a viewer can show each kind on its own), id the event's id.
    """
    rgb = _COLORS.get(e.kind, (0.8, 0.8, 0.8))
    life = max(e.t_end_ns - e.t_start_ns, round(MIN_LIFETIME_S * 1e9))

    def marker(part: str, mtype: int, frame: str, **kw: Any) -> dict[str, Any]:
        alpha = kw.pop("alpha", 1.0)
        return {"header": {"stamp": _time(e.t_start_ns), "frame_id": frame},
                "ns": f"wrenchid/{part}", "id": e.id, "type": mtype, "action": 0,
                "pose": {"position": kw.pop("position", {}),
                         "orientation": kw.pop("orientation", {"w": 1.0})},
                "color": {"r": rgb[0], "g": rgb[1], "b": rgb[2], "a": alpha},
                "lifetime": _time(life), "frame_locked": frame == BODY_FRAME, **kw}

    out = []
    point = body_flu_to_frd(e.point)
    direction = body_flu_to_frd(e.direction)
    located = bool(np.all(np.isfinite(point)))
    if located:
        out.append(marker("point", _SPHERE, BODY_FRAME, position=_point(point),
                          scale={"x": 0.03, "y": 0.03, "z": 0.03}))
    if located and np.all(np.isfinite(direction)) and np.linalg.norm(direction) > 0:
        length = min(max(ARROW_M_PER_N * e.peak_force, 0.05), 0.5)
        tail = point - length * direction / np.linalg.norm(direction)
        out.append(marker("force", _ARROW, BODY_FRAME, points=[_point(tail), _point(point)],
                          scale={"x": 0.01, "y": 0.02, "z": 0.03}))
    plane, normal = world_enu_to_ned(e.plane_point), world_enu_to_ned(e.normal)
    if np.all(np.isfinite(plane)) and np.all(np.isfinite(normal)) and np.linalg.norm(normal):
        out.append(marker("plane", _CUBE, WORLD_FRAME, position=_point(plane),
                          orientation=_z_to(normal), alpha=0.4,
                          scale={"x": PLANE_SIDE_M, "y": PLANE_SIDE_M, "z": 0.002}))
    label = point + np.array([0.0, 0.0, 0.08]) if located else np.array([0.0, 0.0, 0.15])
    out.append(marker("label", _TEXT, BODY_FRAME, position=_point(label),
                      scale={"z": 0.05}, text=f"{e.kind} {e.id}: {e.peak_force:.3g} N"))
    return out


@dataclass(frozen=True)
class ResultsMcapInfo:
    """What a ``results.mcap`` holds, from its summary.

    Attributes:
        format_version: the file's version.
        topics: ``{topic: (type, message count)}``.
        start_ns: first stamp (ns).
        end_ns: last stamp (ns).
        metadata: the ``wrenchid.results`` record.
    """

    format_version: int
    topics: Mapping[str, tuple[str, int]]
    start_ns: int
    end_ns: int
    metadata: Mapping[str, str]


def read_results_mcap(path: str | Path) -> ResultsMcapInfo:
    """Read the summary of a ``results.mcap`` (any MCAP reader reads its messages).

    Raises:
        DataError: not an MCAP file, no summary or no ``wrenchid.results`` record, or a newer
            ``format_version``.
    """
    p = Path(path)
    try:
        with p.open("rb") as fh:
            reader = make_reader(fh)
            summary = reader.get_summary()
            records = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    except (OSError, McapError, ValueError, EOFError) as err:
        raise DataError(f"{p}: expected an MCAP file, got one that cannot be read ({err})"
                        ) from None
    if summary is None or summary.statistics is None:
        raise DataError(f"{p}: expected an MCAP file with a summary, got one without")
    if METADATA not in records:
        raise DataError(f"{p}: expected a {METADATA} metadata record, got "
                        f"{', '.join(records) or 'none'}")
    meta = records[METADATA]
    raw = meta.get("format_version")
    found: Any = int(raw) if raw is not None and raw.isdigit() else raw
    version = check_version(found, RESULTS_FORMAT_VERSION, str(p), f"{METADATA}.format_version")
    stats = summary.statistics
    topics = {ch.topic: (summary.schemas[ch.schema_id].name,
                         stats.channel_message_counts.get(ch.id, 0))
              for ch in summary.channels.values()}
    return ResultsMcapInfo(version, topics, stats.message_start_time, stats.message_end_time,
                           meta)
