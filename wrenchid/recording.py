"""What the readers produce: a :class:`Recording` of raw streams in canonical frames and units.

A reader turns one log (MCAP, bag, ULog, CSV) into a Recording: each *stream* (``imu``,
``attitude``, ``rotor_speed``, ...) is a :class:`Series` at its native rate with integer
nanosecond stamps, already converted to the body FRD / world NED frames and SI units, and
carrying its :class:`Source` (topic, message type, field path). :func:`wrenchid.align.align`
then resamples the streams onto one grid as a :class:`~wrenchid.align.Flight`.

Canonical streams and their columns (all float64):

=================  ============================================  =================================
stream             columns                                       units, frame
=================  ============================================  =================================
imu                accel_x accel_y accel_z gyro_x gyro_y gyro_z  m/s² specific force, rad/s; FRD
attitude           qw qx qy qz                                   body FRD to world NED
position           x y z                                         m, world NED
velocity           vx vy vz                                      m/s, world NED
rotor_speed        w0 .. w{N-1}                                  rad/s (magnitude)
rotor_current      i0 .. i{N-1}                                  A
actuator_command   u0 .. u{N-1}                                  rad/s, or normalised (unit "1")
ft_wrench          fx fy fz mx my mz                             N, N·m on the vehicle, FRD, origin
wrench_command     fx fy fz mx my mz                             N, N·m commanded control wrench
thrust             thrust (or thrust0..)                         N, as logged by a thrust stand
torque             torque (or torque0..)                         N·m, as logged by a thrust stand
voltage            voltage                                       V, supply voltage
esc_signal         esc_signal (or esc_signal0..)                 µs, ESC command pulse width
=================  ============================================  =================================

Thrust-stand streams keep the sign the stand logged (some stands log thrust negative);
``wrenchid identify`` decides what the sign means.

Any other numeric field can be read as a raw stream by naming it in the ``topics`` overrides
(``NAME=TOPIC:field``); its columns are ``value`` (or ``value0..`` for arrays).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from wrenchid.errors import ConfigError, LogError, StreamMissing
from wrenchid.frames import transform_wrench

__all__ = [
    "CANONICAL_STREAMS",
    "EPOCH_2000_NS",
    "Issue",
    "ReadOptions",
    "Recording",
    "Series",
    "Source",
    "StampCleaner",
    "TopicInfo",
    "TopicSpec",
    "clean_stamps",
    "convert_values",
    "finalize_series",
    "parse_topic_overrides",
    "resolve_candidates",
    "rotor_speed_unit_hint",
    "stream_columns",
]

EPOCH_2000_NS = 946_684_800 * 10**9
"""2000-01-01 UTC (ns): a log whose stamps start earlier does not count from the epoch (a PX4
boot clock, a recording started at zero)."""

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

CANONICAL_STREAMS: tuple[str, ...] = (
    "imu",
    "attitude",
    "position",
    "velocity",
    "rotor_speed",
    "rotor_current",
    "actuator_command",
    "ft_wrench",
    "wrench_command",
    "thrust",
    "torque",
    "voltage",
    "esc_signal",
)

_FIXED_COLUMNS: dict[str, tuple[str, ...]] = {
    "imu": ("accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z"),
    "attitude": ("qw", "qx", "qy", "qz"),
    "position": ("x", "y", "z"),
    "velocity": ("vx", "vy", "vz"),
    "ft_wrench": ("fx", "fy", "fz", "mx", "my", "mz"),
    "wrench_command": ("fx", "fy", "fz", "mx", "my", "mz"),
    "voltage": ("voltage",),
}
_SCALAR_PREFIX = {"thrust": "thrust", "torque": "torque", "esc_signal": "esc_signal"}
_PER_ROTOR_PREFIX = {"rotor_speed": "w", "rotor_current": "i", "actuator_command": "u"}


def stream_columns(stream: str, width: int) -> tuple[str, ...]:
    """Canonical column names of a stream with ``width`` columns."""
    if stream in _FIXED_COLUMNS:
        return _FIXED_COLUMNS[stream]
    if stream in _PER_ROTOR_PREFIX:
        return tuple(f"{_PER_ROTOR_PREFIX[stream]}{i}" for i in range(width))
    if stream in _SCALAR_PREFIX:
        p = _SCALAR_PREFIX[stream]
        return (p,) if width == 1 else tuple(f"{p}{i}" for i in range(width))
    return ("value",) if width == 1 else tuple(f"value{i}" for i in range(width))


@dataclass(frozen=True)
class Source:
    """Where a stream came from.

    Attributes:
        topic: topic (ROS), message name (ULog) or file/column group (CSV).
        msgtype: message type, e.g. ``sensor_msgs/msg/Imu``; the CSV layout name for CSV.
        field: field path inside the message when one was chosen, else None.
        frame: the convention of the source data: ``ros`` (ENU/FLU, converted on reading),
            ``ned`` (already NED/FRD) or ``none`` (not a spatial quantity).
        stamp: ``header`` when header stamps were used, ``log`` for log/receive time.
        unit: the unit of the raw data before conversion, e.g. ``rpm``, ``erpm``, ``rad/s``.
    """

    topic: str
    msgtype: str
    field: str | None = None
    frame: Literal["ros", "ned", "none"] = "none"
    stamp: Literal["header", "log"] = "log"
    unit: str = ""


@dataclass(frozen=True)
class Series:
    """One stream at its native rate.

    Attributes:
        name: the stream name (a canonical name or a user-chosen raw name).
        t_ns: (n,) int64 stamps (ns, the log's clock), strictly increasing.
        values: (n, k) float64 samples in canonical units and frames.
        columns: k column names.
        source: where the samples came from.
        unit: unit of ``values`` after conversion, e.g. ``rad/s``; ``1`` for normalised.
    """

    name: str
    t_ns: IntArray
    values: FloatArray
    columns: tuple[str, ...]
    source: Source
    unit: str = ""

    def __post_init__(self) -> None:
        if self.values.ndim != 2 or self.values.shape[0] != self.t_ns.shape[0]:
            raise ValueError(
                f"stream {self.name}: values shape {self.values.shape} does not match "
                f"{self.t_ns.shape[0]} stamps"
            )
        if len(self.columns) != self.values.shape[1]:
            raise ValueError(f"stream {self.name}: {len(self.columns)} column names for "
                             f"{self.values.shape[1]} columns")

    def __len__(self) -> int:
        return int(self.t_ns.shape[0])

    @property
    def rate_hz(self) -> float:
        """Median sample rate (Hz); 0 for fewer than two samples."""
        return median_rate(self.t_ns)

    def to_pandas(self) -> Any:
        """A DataFrame with ``t_ns`` and the columns."""
        df = pd.DataFrame(self.values, columns=list(self.columns))
        df.insert(0, "t_ns", self.t_ns)
        return df


@dataclass(frozen=True)
class TopicInfo:
    """Summary of one topic / message stream of a log, for ``wrenchid inspect``.

    Attributes:
        topic: topic or message name.
        msgtype: message type name.
        count: number of messages.
        first_ns: first stamp (ns), or None when empty.
        last_ns: last stamp (ns), or None when empty.
        rate_hz: median message rate (Hz).
        gaps: number of intervals longer than 5× the median interval.
        stream: the canonical stream this topic maps to, or None.
        candidates: streams this topic could map to (when not chosen, or ambiguous).
    """

    topic: str
    msgtype: str
    count: int
    first_ns: int | None
    last_ns: int | None
    rate_hz: float
    gaps: int = 0
    stream: str | None = None
    candidates: tuple[str, ...] = ()


@dataclass(frozen=True)
class Issue:
    """Something wrong in a log that the reader worked around.

    Attributes:
        kind: ``truncated``, ``corrupt``, ``unsorted``, ``duplicate``, ``nonfinite``, ``gap``,
            ``stamp``, ``ambiguous``, ``unsupported`` or ``other``.
        where: the topic or stream concerned ('' for the file).
        message: a one-line human-readable description.
    """

    kind: str
    where: str
    message: str


@dataclass(frozen=True)
class TopicSpec:
    """A parsed ``TOPIC[:field.path[index]]`` stream override.

    An index may list several elements, ``esc[0,1,2,3].esc_rpm``: one column per element (PX4
    ULog fields, as ``wrenchid inspect`` shows the sources it chose).

    Attributes:
        topic: topic or message name.
        field: field path parts (names, integer indices, and tuples of indices for a list),
            empty for the whole message.
        text: the original text, for messages.
    """

    topic: str
    field: tuple[str | int | tuple[int, ...], ...] = ()
    text: str = ""

    _PART = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+(?:,\d+)*\])*)")

    @classmethod
    def parse(cls, text: str, where: str = "`topics`",
              param: str | None = "topics") -> TopicSpec:
        """Parse ``TOPIC[:field.path[index]]``.

        Raises:
            ConfigError: naming ``where``, for the library parameter ``param`` (None when the
                text comes from a file, which ``where`` names).
        """
        s = text.strip()
        if not s:
            raise ConfigError(f"{where}: expected TOPIC[:field.path[index]], got an empty value",
                              param=param)
        topic, sep, path = s.partition(":")
        if not topic:
            raise ConfigError(f"{where}: expected a topic before ':', got {text!r}", param=param)
        parts: list[str | int | tuple[int, ...]] = []
        if sep:
            if not path:
                raise ConfigError(f"{where}: expected a field path after ':', got {text!r}",
                                  param=param)
            for piece in path.split("."):
                m = cls._PART.fullmatch(piece)
                if m is None:
                    raise ConfigError(
                        f"{where}: expected a field path like a.b[2].c or a[0,1].c, got "
                        f"{path!r} in {text!r}", param=param
                    )
                parts.append(m.group(1))
                for group in re.findall(r"\[([\d,]+)\]", m.group(2)):
                    idx = tuple(int(x) for x in group.split(","))
                    twice = sorted({i for i in idx if idx.count(i) > 1})
                    if twice:
                        raise ConfigError(
                            f"{where}: the index list [{group}] repeats "
                            f"{', '.join(map(str, twice))}; name each element once, in {text!r}",
                            param=param)
                    parts.append(idx[0] if len(idx) == 1 else idx)
        return cls(topic=topic, field=tuple(parts), text=s)

    @property
    def field_text(self) -> str | None:
        """The field path as text (``a.b[2]``), or None for the whole message."""
        if not self.field:
            return None
        out = ""
        for p in self.field:
            if isinstance(p, tuple):
                out += "[" + ",".join(map(str, p)) + "]"
            else:
                out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
        return out

    @property
    def has_list(self) -> bool:
        """Whether an index lists several elements."""
        return any(isinstance(p, tuple) for p in self.field)

    def expanded(self) -> list[str]:
        """The concrete field paths of a listed index, in order (``esc[0].esc_rpm``, ...)."""
        paths = [""]
        for p in self.field:
            if isinstance(p, tuple):
                paths = [f"{q}[{i}]" for q in paths for i in p]
            elif isinstance(p, int):
                paths = [f"{q}[{p}]" for q in paths]
            else:
                paths = [f"{q}.{p}" if q else p for q in paths]
        return paths


def parse_topic_overrides(items: Iterable[str], where: str = "`topics`") -> dict[str, TopicSpec]:
    """Parse ``STREAM=TOPIC[:field.path[index]]`` items into ``{stream: TopicSpec}``.

    Raises:
        ConfigError: naming ``where``, for the library parameter ``topics``.
    """
    out: dict[str, TopicSpec] = {}
    for item in items:
        name, sep, spec = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ConfigError(f"{where}: expected STREAM=TOPIC[:field.path[index]], got {item!r}",
                              param="topics")
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.-]*", name):
            raise ConfigError(f"{where}: expected a stream name before '=', got {name!r}",
                              param="topics")
        out[name] = TopicSpec.parse(spec, where=f"{where} {name}")
    return out


@dataclass(frozen=True)
class ReadOptions:
    """How to read a log.

    Attributes:
        topics: stream overrides ``{stream: TopicSpec}`` (command line over vehicle file).
        frame: ``auto`` (per format: ROS is REP-103, ULog is NED), or force ``ros`` / ``ned``.
        pole_pairs: converts electrical RPM to mechanical; required for eRPM sources.
        ft_sensor: sensor pose used to move ``ft_wrench`` to the body origin (FtSensor).
        n_rotors: expected number of rotors, when known (checks rotor stream widths).
        streams: the streams wanted (None: every stream found); readers may skip the rest.
        strict: turn reader issues (sorted stamps, dropped non-finite samples) into errors.
        sample_rate_hz: the rate (Hz) of the rows of a tabular log without a time column
            (a stand export that logs one row per period); None: such logs are refused, or
            stamped at a nominal rate where time does not matter (steady-state sweeps).
    """

    topics: Mapping[str, TopicSpec] = field(default_factory=dict)
    frame: Literal["auto", "ros", "ned"] = "auto"
    pole_pairs: int | None = None
    ft_sensor: Any = None
    n_rotors: int | None = None
    streams: frozenset[str] | None = None
    strict: bool = False
    sample_rate_hz: float | None = None

    @classmethod
    def build(
        cls,
        vehicle: Any = None,
        topic_args: Sequence[str] = (),
        frame: Literal["auto", "ros", "ned"] = "auto",
        streams: Iterable[str] | None = None,
        strict: bool = False,
        sample_rate_hz: float | None = None,
    ) -> ReadOptions:
        """Options from a vehicle (topics, pole pairs, F/T pose) and ``topic_args`` overrides
        (``STREAM=TOPIC[:field]``, as on the command line).

        ``topic_args`` win over the vehicle file's ``topics:``.

        Raises:
            ConfigError: a ``sample_rate_hz`` that is not a positive finite rate.
        """
        if sample_rate_hz is not None and not (math.isfinite(sample_rate_hz)
                                               and 0 < sample_rate_hz <= 1e6):
            raise ConfigError(f"`sample_rate_hz`: expected a rate above 0 and at most 1 MHz, got "
                              f"{sample_rate_hz}", param="sample_rate_hz")
        topics: dict[str, TopicSpec] = {}
        n_rotors = pole_pairs = ft = None
        if vehicle is not None:
            where = f"{vehicle.source}: topics" if vehicle.source else "topics"
            for name, text in vehicle.topics.items():
                topics[name] = TopicSpec.parse(text, where=f"{where}.{name}", param=None)
            n_rotors = vehicle.n_rotors
            pole_pairs = vehicle.pole_pairs
            ft = vehicle.ft_sensor
        topics.update(parse_topic_overrides(topic_args))
        return cls(
            topics=topics,
            frame=frame,
            pole_pairs=pole_pairs,
            ft_sensor=ft,
            n_rotors=n_rotors,
            streams=frozenset(streams) if streams is not None else None,
            strict=strict,
            sample_rate_hz=sample_rate_hz,
        )

    def wants(self, stream: str) -> bool:
        """Whether the caller asked for ``stream`` (always true when ``streams`` is None)."""
        return self.streams is None or stream in self.streams or stream in self.topics


@dataclass(frozen=True)
class Recording:
    """All streams of one log, in canonical frames and units, at their native rates.

    Attributes:
        path: the log file or directory.
        format: ``mcap``, ``bag1``, ``bag2``, ``ulog``, ``csv`` or ``rcbenchmark``.
        start_ns: earliest stamp in the log (ns); the origin of ``t`` in a Flight.
        end_ns: latest stamp (ns).
        topics: every topic / message in the log.
        streams: the streams that were found, by name.
        issues: problems the reader worked around (shown by ``inspect`` and in reports).
        ambiguous: streams with several equally good candidate topics, and those topics.
        metadata: format-specific information (ULog parameters, MCAP profile, CSV header...).
    """

    path: Path
    format: str
    start_ns: int
    end_ns: int
    topics: tuple[TopicInfo, ...]
    streams: Mapping[str, Series]
    issues: tuple[Issue, ...] = ()
    ambiguous: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    metadata: Mapping[str, Any] = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        """Length of the log (s)."""
        return (self.end_ns - self.start_ns) * 1e-9

    def has(self, name: str) -> bool:
        """Whether stream ``name`` was found."""
        return name in self.streams

    def stream(self, name: str, purpose: str = "") -> Series:
        """The stream ``name``.

        Raises:
            StreamMissing: when absent or ambiguous; names the candidates and how to choose.
        """
        if name in self.streams:
            return self.streams[name]
        why = f" (needed for {purpose})" if purpose else ""
        if name in self.ambiguous:
            cands = ", ".join(self.ambiguous[name])
            raise StreamMissing(
                f"{self.path}: stream {name}{why}: several topics could provide it ({cands}); "
                f"choose one with `topics` {name}=TOPIC", param="topics"
            )
        present = ", ".join(f"{t.topic} [{t.msgtype}]" for t in self.topics[:12]) or "none"
        more = f" and {len(self.topics) - 12} more" if len(self.topics) > 12 else ""
        raise StreamMissing(
            f"{self.path}: stream {name}{why} not found; topics present: {present}{more}; "
            f"name one with `topics` {name}=TOPIC[:field]", param="topics"
        )


def median_rate(t_ns: NDArray[np.int64]) -> float:
    """Median sample rate (Hz) of stamps (ns); 0 when there are fewer than two."""
    if t_ns.shape[0] < 2:
        return 0.0
    d = np.diff(t_ns)
    d = d[d > 0]
    if d.size == 0:
        return 0.0
    return float(1e9 / np.median(d))


def count_gaps(t_ns: NDArray[np.int64], factor: float = 5.0) -> int:
    """Number of intervals longer than ``factor`` times the median interval."""
    if t_ns.shape[0] < 3:
        return 0
    d = np.diff(t_ns)
    med = np.median(d[d > 0]) if np.any(d > 0) else 0
    return int(np.count_nonzero(d > factor * med)) if med > 0 else 0


def _drop_nonfinite(t: NDArray[np.int64], v: FloatArray
                    ) -> tuple[NDArray[np.int64], FloatArray, int, int]:
    """The finite rows, the number of rows dropped and the index of the first (-1: none)."""
    finite = np.isfinite(v).all(axis=1)
    if finite.all():
        return t, v, 0, -1
    bad = int((~finite).sum())
    return t[finite], v[finite], bad, int(np.flatnonzero(~finite)[0])


def _dedupe(t: NDArray[np.int64], v: FloatArray) -> tuple[NDArray[np.int64], FloatArray, int]:
    """Sorted samples without duplicate stamps (the last of equal stamps kept), and how many
    were dropped."""
    dup = np.flatnonzero(np.diff(t) == 0)
    if not dup.size:
        return t, v, 0
    keep = np.ones(t.size, dtype=bool)
    keep[dup] = False  # keep the last of equal stamps
    return t[keep], v[keep], int(dup.size)


def _nonfinite_issue(where: str, bad: int, total: int, first: int) -> Issue:
    return Issue("nonfinite", where, f"{where}: {bad} of {total} samples are NaN or infinite "
                                     f"(first at sample {first}); dropped")


def _duplicate_issue(where: str, dup: int) -> Issue:
    return Issue("duplicate", where, f"{where}: {dup} duplicate stamps; kept the last sample "
                                     "of each")


def clean_stamps(
    t_ns: NDArray[np.int64],
    values: FloatArray,
    where: str,
    issues: list[Issue],
) -> tuple[NDArray[np.int64], FloatArray]:
    """Sort stamps, drop duplicate stamps and non-finite rows, recording an Issue for each.

    Args:
        t_ns: (n,) stamps (ns).
        values: (n, k) samples.
        where: stream or topic name for the issue messages.
        issues: list the issues are appended to.

    Returns:
        ``(t_ns, values)`` strictly increasing, all finite.
    """
    t = np.asarray(t_ns, dtype=np.int64)
    v = np.asarray(values, dtype=np.float64)
    if v.ndim == 1:
        v = v[:, None]
    total = t.size
    t, v, bad, first = _drop_nonfinite(t, v)
    if bad:
        issues.append(_nonfinite_issue(where, bad, total, first))
    if t.size > 1:
        backwards = int(np.count_nonzero(np.diff(t) < 0))
        if backwards:
            order = np.argsort(t, kind="stable")
            t, v = t[order], v[order]
            issues.append(Issue("unsorted", where,
                                f"{where}: {backwards} stamps go backwards; "
                                "samples sorted by stamp"))
        t, v, dup = _dedupe(t, v)
        if dup:
            issues.append(_duplicate_issue(where, dup))
    return t, v


class StampCleaner:
    """:func:`clean_stamps` of a stream given in consecutive pieces, for stamps that do not go
    backwards: the same samples and issues as cleaning the whole stream at once.

    The last sample of each piece is held back until the next piece shows whether it repeats
    the stamp (:meth:`flush` releases it at the end). Stamps going backwards are counted in
    :attr:`backwards` and not sorted: a stream that needs sorting must be cleaned whole.
    """

    def __init__(self, where: str) -> None:
        self.where = where
        self.total = 0
        self.bad = 0
        self.first_bad = -1
        self.dup = 0
        self.backwards = 0
        self._held: tuple[NDArray[np.int64], FloatArray] | None = None

    def add(self, t_ns: NDArray[np.int64], values: FloatArray
            ) -> tuple[NDArray[np.int64], FloatArray]:
        """The cleaned samples of the next piece that are final (all but the last one)."""
        t, v, bad, first = _drop_nonfinite(t_ns, values)
        if bad:
            if not self.bad:
                self.first_bad = self.total + first
            self.bad += bad
        self.total += int(t_ns.size)
        if self._held is not None:
            t = np.concatenate([self._held[0], t])
            v = np.concatenate([self._held[1], v])
        if t.size > 1:
            self.backwards += int(np.count_nonzero(np.diff(t) < 0))
            t, v, dup = _dedupe(t, v)
            self.dup += dup
        if t.size == 0:
            self._held = None
            return t, v
        self._held = (t[-1:], v[-1:])
        return t[:-1], v[:-1]

    def flush(self) -> tuple[NDArray[np.int64], FloatArray] | None:
        """The sample held back, at the end of the stream."""
        held, self._held = self._held, None
        return held

    def issues(self) -> list[Issue]:
        """The issues :func:`clean_stamps` gives for the whole stream."""
        out = []
        if self.bad:
            out.append(_nonfinite_issue(self.where, self.bad, self.total, self.first_bad))
        if self.dup:
            out.append(_duplicate_issue(self.where, self.dup))
        return out


_RPM_TO_RAD_S = 2.0 * math.pi / 60.0


def finalize_series(
    name: str,
    t_ns: NDArray[np.int64],
    values: FloatArray,
    source: Source,
    options: ReadOptions,
    issues: list[Issue],
    *,
    path: Path | str = "",
    columns: tuple[str, ...] | None = None,
) -> Series:
    """Build a canonical Series: clean the stamps, convert units, move F/T to the body origin.

    Conversions applied here so every reader shares them:

    * ``rotor_speed`` with ``source.unit`` ``rpm`` → rad/s; ``erpm`` → rad/s through
      ``options.pole_pairs`` (an error when missing); magnitudes are taken (signed RPM means
      direction, thrust depends on ω²).
    * ``ft_wrench``: sensor axes and origin → body FRD about the origin using
      ``options.ft_sensor``; ``by_vehicle`` sensors are negated so the wrench is the one applied
      *to* the vehicle.

    Args:
        name: stream name.
        t_ns: (n,) stamps (ns).
        values: (n, k) samples, already in canonical frames (readers convert REP-103 data).
        source: provenance; ``source.unit`` drives the conversions.
        options: read options.
        issues: issues are appended here.
        path: the log, for messages.
        columns: column names (default: canonical names for the stream).

    Raises:
        LogError: eRPM without pole pairs; strict mode with issues; no finite samples.
    """
    v = np.asarray(values, dtype=np.float64)
    if v.ndim == 1:
        v = v[:, None]
    where = f"{source.topic}" + (f":{source.field}" if source.field else "")
    local: list[Issue] = []
    t, v = clean_stamps(t_ns, v, f"{name} ({where})", local)
    if options.strict and local:
        raise LogError(f"{path}: {local[0].message} (strict mode)")
    issues.extend(local)
    if t.size == 0 and np.asarray(t_ns).size > 0:
        raise LogError(f"{path}: {name} ({where}): expected finite samples, got none")
    if name == "rotor_speed":  # a judgement of the whole stream, not of its rows
        hint = rotor_speed_unit_hint(v, source.unit)
        if hint is not None:
            issues.append(Issue("other", name, f"{path}: {name} ({where}): {hint}"))
    v, unit = convert_values(name, v, source, options, path)
    cols = columns if columns is not None else stream_columns(name, v.shape[1])
    return Series(name=name, t_ns=t, values=v, columns=cols, source=source, unit=unit)


def convert_values(name: str, values: FloatArray, source: Source, options: ReadOptions,
                   path: Path | str = "") -> tuple[FloatArray, str]:
    """The unit conversions of :func:`finalize_series`, row by row (so that pieces of a stream
    convert like the whole): rotor speeds to rad/s, the F/T wrench to the body origin, and the
    rotor count checked.

    Returns:
        ``(values, unit)``.

    Raises:
        LogError: eRPM without pole pairs; a rotor stream of another width than the vehicle's.
    """
    where = f"{source.topic}" + (f":{source.field}" if source.field else "")
    v = values
    unit = source.unit
    if name == "rotor_speed":
        v = _rotor_speed_rad_s(v, source.unit, options, f"{path}: {name} ({where})")
        unit = "rad/s"
    if name == "ft_wrench" and v.shape[1] == 6:
        v = _wrench_on_body(v, options.ft_sensor)
        unit = "N,N·m"
    if (
        name in _PER_ROTOR_PREFIX
        and options.n_rotors is not None
        and v.shape[1] != options.n_rotors
    ):
        raise LogError(
            f"{path}: {name} ({where}): expected {options.n_rotors} rotors (vehicle file), "
            f"got {v.shape[1]} columns"
        )
    return v, unit


def rotor_speed_unit_hint(values: FloatArray, unit: str) -> str | None:
    """What a rotor-speed stream looks like when it is not rotor speeds, or None.

    Two mix-ups are common: ESC pulse widths (PWM, µs: integers, mostly 900-2100, a floor
    near 1000 where the motors idle) and normalised motor commands (every value within 0..1,
    where a turning rotor is hundreds of rad/s or thousands of rpm).

    Args:
        values: (n, k) the samples as logged, before any unit conversion.
        unit: the unit the source gives them (``rpm``, ``erpm``, ``rad/s`` or empty).
    """
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size < 10:
        return None
    stated = f"in {unit}" if unit else "without a unit"
    if float(v.min()) >= -1e-9 and float(v.max()) <= 1.0 + 1e-9 and float(v.max()) > 0.01:
        return (f"every value lies within 0..1 (largest {float(v.max()):.3g}), which looks like "
                f"normalised motor commands (unit 1), not rotor speeds {stated}: a turning "
                "rotor is hundreds of rad/s; map the commands to actuator_command with `topics`")
    nz = v[v != 0]
    if nz.size < 10 or not np.all(np.abs(nz - np.round(nz)) < 1e-6):
        return None
    inside = float(np.mean((nz >= 900) & (nz <= 2100)))
    floor = float(np.percentile(nz, 1))
    if inside >= 0.9 and 850 <= floor <= 1150 and float(nz.max()) <= 2200:
        return (f"the values are integers, {inside:.0%} within 900-2100 with a floor near "
                f"{floor:.0f}, which looks like ESC pulse widths (PWM, µs), not rotor speeds "
                f"{stated}; map them to esc_signal (or actuator_command in µs) with `topics`")
    return None


def _rotor_speed_rad_s(v: FloatArray, unit: str, options: ReadOptions, where: str) -> FloatArray:
    """Rotor speed magnitudes (rad/s) from ``rpm``, ``erpm`` (through ``options.pole_pairs``)
    or ``rad/s`` (also for no unit)."""
    if unit == "rpm":
        return np.abs(v) * _RPM_TO_RAD_S
    if unit == "erpm":
        if not options.pole_pairs:
            raise LogError(
                f"{where}: the ESC reports electrical RPM; expected "
                "pole_pairs in the vehicle file to convert it, got none"
            )
        return np.abs(v) * _RPM_TO_RAD_S / options.pole_pairs
    if unit in ("rad/s", ""):
        return np.abs(v)
    raise LogError(f"{where}: unknown rotor speed unit {unit!r}")


def _wrench_on_body(v: FloatArray, ft: Any) -> FloatArray:
    """(n, 6) sensor wrenches moved to the body FRD origin through the sensor pose ``ft``
    (None: as they are), negated for a sensor that measures the wrench *by* the vehicle."""
    if ft is None:
        return v
    f_b, m_b = transform_wrench(v[:, :3], v[:, 3:], ft.rotation, ft.position)
    out = np.hstack([f_b, m_b])
    return -out if ft.measures == "by_vehicle" else out


def resolve_candidates(
    candidates: Mapping[str, Sequence[tuple[str, int]]],
    overrides: Mapping[str, TopicSpec],
) -> tuple[dict[str, str], dict[str, tuple[str, ...]]]:
    """Choose a topic for every stream from candidates with priorities.

    Args:
        candidates: ``{stream: [(topic, priority), ...]}``; a higher priority wins.
        overrides: explicit choices; a stream with an override is not resolved here.

    Returns:
        ``(chosen, ambiguous)``: ``{stream: topic}`` and ``{stream: tied topics}``.
    """
    chosen: dict[str, str] = {}
    ambiguous: dict[str, tuple[str, ...]] = {}
    for stream, cands in candidates.items():
        if stream in overrides or not cands:
            continue
        best = max(p for _, p in cands)
        top = sorted({t for t, p in cands if p == best})
        if len(top) == 1:
            chosen[stream] = top[0]
        else:
            ambiguous[stream] = tuple(top)
    return chosen, ambiguous
