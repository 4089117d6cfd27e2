"""ArduPilot DataFlash logs (``.bin``), decoded by :mod:`wrenchid.logs.wire.dataflash`.

ArduPilot logs in the paper's frames already (body FRD, world NED) and mostly in SI units, so the
values are taken as they are unless ``--frame ros`` forces a REP-103 conversion. Every message is
self-described by its ``FMT`` record (and ``FMTU``/``UNIT``/``MULT`` where present); a message
with an instance field (``IMU.I``, ``ESC.Instance``, ``XKF1.C``, the ``#`` unit of FMTU) is split
into topics ``IMU[0]``, ``IMU[1]``... Stamps are ``TimeUS`` (µs since boot) × 1000 ns. When the
GPS has a 3D fix, its week and millisecond of week (``GPS.GWk``/``GMS``, UTC = GPS time − 18 s as
ArduPilot counts it) move every stamp onto UTC by the median ``UTC − TimeUS``
(``metadata["clock"] == "utc"``); otherwise stamps stay on the boot clock (``"boot"``).

Canonical streams and their messages (instance 0, or the primary EKF core ``EK3_PRIMARY``,
unless chosen with ``--topic``):

=================  ==========================================================================
imu                ``IMU`` AccX AccY AccZ (m/s², specific force), GyrX GyrY GyrZ (rad/s)
attitude           ``XKQ`` (EKF3) Q1..Q4, else ``NKQ`` (EKF2), else ``ATT`` Roll Pitch Yaw
                   (degrees, Z-Y-X) turned into a quaternion with the board trim
                   ``AHRS_TRIM_X/Y/Z`` undone (the IMU's frame); ``AHRS_EKF_TYPE`` 2 puts EKF2
                   first
position           ``XKF1`` (``NKF1``) PN PE PD (m from the EKF origin); else ``POS`` Lat Lng
                   Alt as metres north/east/down of its first fix (ArduPilot's flat earth)
velocity           ``XKF1`` (``NKF1``) VN VE VD
rotor_speed        ``ESC`` RawRPM (RPM where the log has no RawRPM), mechanical RPM as ArduPilot
                   logs it, one column per motor
rotor_current      ``ESC`` Curr (when not zero throughout), one column per motor
actuator_command   ``RCOU`` C1..C14 of the motor channels, µs (``Source.unit`` ``us``)
voltage            ``BAT`` Volt; else ``CURR`` Volt
hover_throttle     (raw) ``CTUN`` ThH, the learnt hover throttle (unit ``1``)
throttle_out       (raw) ``CTUN`` ThO, the collective throttle before the compensation gain
=================  ==========================================================================

Per-rotor columns are in ArduPilot's motor order: ``SERVOn_FUNCTION`` 33..40 (Motor1..8) and
82..85 (Motor9..12) name the output channel of each motor, and ESC instance *i* reports the ESC
on output channel *i* + 1. Without such parameters the first channels (the frame's motor count
from ``FRAME_CLASS``) are taken in channel order, with an Issue.

``--topic NAME=MSG[i][:Field]`` chooses a message instance or a field: ``imu=IMU[1]``,
``voltage=BAT[0]:Volt``, ``rotor_speed=ESC:RPM`` (every motor's ESC), or any numeric field as a
raw stream.
"""

from __future__ import annotations

import re
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wrenchid.errors import LogError
from wrenchid.logs.dataflash_streams import STAMP_LIMIT_US, DfLog, build_streams
from wrenchid.logs.wire.dataflash import Records, Scan, scan
from wrenchid.recording import (
    EPOCH_2000_NS,
    Issue,
    ReadOptions,
    Recording,
    TopicInfo,
)

__all__ = ["read"]

IntArray = NDArray[np.int64]

_GPS_EPOCH_US = 315_964_800 * 10**6
"""1980-01-06 UTC, the start of GPS week 0 (µs since the Unix epoch)."""
_GPS_LEAP_US = 18 * 10**6
"""GPS − UTC since 2017, the constant ArduPilot converts GPS time with."""
_WEEK_US = 604_800 * 10**6

_COPTER_MODES = {
    0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL",
    7: "CIRCLE", 9: "LAND", 11: "DRIFT", 13: "SPORT", 14: "FLIP", 15: "AUTOTUNE", 16: "POSHOLD",
    17: "BRAKE", 18: "THROW", 19: "AVOID_ADSB", 20: "GUIDED_NOGPS", 21: "SMART_RTL",
    22: "FLOWHOLD", 23: "FOLLOW", 24: "ZIGZAG", 25: "SYSTEMID", 26: "AUTOROTATE", 27: "AUTO_RTL",
    28: "TURTLE",
}
"""ArduCopter flight mode numbers."""
_EVENTS = {
    10: "ARMED", 11: "DISARMED", 15: "AUTO_ARMED", 17: "LAND_COMPLETE_MAYBE",
    18: "LAND_COMPLETE", 19: "LOST_GPS", 21: "FLIP_START", 22: "FLIP_END", 25: "SET_HOME",
    26: "SET_SIMPLE_ON", 27: "SET_SIMPLE_OFF", 28: "NOT_LANDED", 29: "SET_SUPERSIMPLE_ON",
    30: "AUTOTUNE_INITIALISED", 31: "AUTOTUNE_OFF", 32: "AUTOTUNE_RESTART",
    33: "AUTOTUNE_SUCCESS", 34: "AUTOTUNE_FAILED", 35: "AUTOTUNE_REACHED_LIMIT",
    36: "AUTOTUNE_PILOT_TESTING", 37: "AUTOTUNE_SAVEDGAINS", 38: "SAVE_TRIM",
    39: "SAVEWP_ADD_WP", 41: "FENCE_ENABLE", 42: "FENCE_DISABLE", 49: "PARACHUTE_DISABLED",
    50: "PARACHUTE_ENABLED", 51: "PARACHUTE_RELEASED", 52: "LANDING_GEAR_DEPLOYED",
    53: "LANDING_GEAR_RETRACTED", 54: "MOTORS_EMERGENCY_STOPPED",
    55: "MOTORS_EMERGENCY_STOP_CLEARED", 56: "MOTORS_INTERLOCK_DISABLED",
    57: "MOTORS_INTERLOCK_ENABLED", 60: "EKF_ALT_RESET", 61: "LAND_CANCELLED_BY_PILOT",
    62: "EKF_YAW_RESET", 67: "GPS_PRIMARY_CHANGED", 73: "LAND_REPO_ACTIVE",
    74: "STANDBY_ENABLE", 75: "STANDBY_DISABLE",
}
"""ArduPilot ``LogEvent`` ids (``EV.Id``)."""
_ERROR_SUBSYSTEMS = {
    1: "MAIN", 2: "RADIO", 3: "COMPASS", 4: "OPTFLOW", 5: "FAILSAFE_RADIO", 6: "FAILSAFE_BATT",
    7: "FAILSAFE_GPS", 8: "FAILSAFE_GCS", 9: "FAILSAFE_FENCE", 10: "FLIGHT_MODE", 11: "GPS",
    12: "CRASH_CHECK", 13: "FLIP", 14: "AUTOTUNE", 15: "PARACHUTES", 16: "EKFCHECK",
    17: "FAILSAFE_EKFINAV", 18: "BARO", 19: "CPU", 20: "FAILSAFE_ADSB", 21: "TERRAIN",
    22: "NAVIGATION", 23: "FAILSAFE_TERRAIN", 24: "EKF_PRIMARY", 25: "THRUST_LOSS_CHECK",
    26: "FAILSAFE_SENSORS", 27: "FAILSAFE_LEAK", 28: "PILOT_INPUT", 29: "FAILSAFE_VIBE",
    30: "INTERNAL_ERROR", 31: "FAILSAFE_DEADRECKON",
}
"""ArduPilot ``LogErrorSubsystem`` ids (``ERR.Subsys``)."""
_FIRMWARE = re.compile(r"(Ardu\w+|APM:\w+|Blimp|AntennaTracker)\s+V?\d")


def _stamps(rec: Records) -> tuple[IntArray, int]:
    """TimeUS (µs) of every record, -1 where missing or beyond ten years, and how many were
    beyond (corrupt)."""
    col = "TimeUS" if rec.has("TimeUS") else "TimeMS" if rec.has("TimeMS") else None
    if col is None or not rec.numeric(col) or rec.mtype.char(col) in "a":
        return np.full(len(rec), -1, dtype=np.int64), 0
    raw = np.asarray(rec.values(col))
    scale = 1000 if col == "TimeMS" else 1
    limit = STAMP_LIMIT_US // scale
    if raw.dtype.kind == "u":
        ok = raw < np.uint64(limit)
    elif raw.dtype.kind == "i":
        ok = (raw >= 0) & (raw < limit)
    else:
        with np.errstate(invalid="ignore"):
            ok = np.isfinite(raw) & (raw >= 0) & (raw < limit)
    bad = int(ok.size - np.count_nonzero(ok))
    if not bad and scale == 1 and raw.dtype.kind in "iu" and raw.dtype.itemsize == 8:
        return raw.view(np.int64), 0  # every stamp below 2^63: the same bits
    t = np.where(ok, raw, 0).astype(np.int64) * scale
    t[~ok] = -1
    return t, bad


def _parameters(log: DfLog) -> tuple[dict[str, float], list[tuple[int, str, float]]]:
    """First value of every parameter and the later changes (t_ns, name, value)."""
    parm = log.scan.messages.get("PARM")
    if parm is None or not (parm.has("Name") and parm.has("Value")) or parm.numeric("Name") \
            or not parm.numeric("Value"):
        return {}, []
    first: dict[str, float] = {}
    last: dict[str, float] = {}
    changes: list[tuple[int, str, float]] = []
    t = log.stamps["PARM"]
    for name, v, ti in zip(parm.texts("Name"), parm.floats("Value").tolist(), t.tolist(),
                           strict=True):
        if name not in first:
            first[name] = last[name] = v
        elif v != last[name] and not (v != v and last[name] != last[name]):
            changes.append((ti * 1000, name, v))
            last[name] = v
    return first, changes


def _texts(log: DfLog, msg: str, column: str) -> list[tuple[int, str]]:
    """(t_ns, text) of the records of a text field with a usable stamp."""
    rec = log.scan.messages.get(msg)
    if rec is None or not rec.has(column) or rec.numeric(column):
        return []
    rows = log.rows(msg, None)
    texts = rec.texts(column)
    return [(int(log.stamps[msg][i]) * 1000, texts[i]) for i in rows.tolist()]


def _numbers(log: DfLog, msg: str, columns: tuple[str, ...]) -> list[tuple[int, list[int]]]:
    rec = log.scan.messages.get(msg)
    if rec is None or not all(rec.has(c) and rec.numeric(c) for c in columns):
        return []
    rows = log.rows(msg, None)
    cols = [np.asarray(rec.values(c))[rows].astype(np.int64).tolist() for c in columns]
    t = (log.stamps[msg][rows] * 1000).tolist()
    return [(ti, [c[k] for c in cols]) for k, ti in enumerate(t)]


def _annotations(log: DfLog) -> list[tuple[int, str, str]]:
    """MSG, MODE, EV and ERR records as (t_ns, kind, text), in time order."""
    out = [(t, "MSG", text) for t, text in _texts(log, "MSG", "Message")]
    copter = log.firmware.startswith("ArduCopter")
    mode_cols = ("ModeNum", "Rsn") if _has(log, "MODE", "ModeNum") else ("Mode", "Rsn")
    for t, vals in _numbers(log, "MODE", mode_cols if _has(log, "MODE", "Rsn") else
                            mode_cols[:1]):
        name = _COPTER_MODES.get(vals[0], f"mode {vals[0]}") if copter else f"mode {vals[0]}"
        why = f", reason {vals[1]}" if len(vals) > 1 else ""
        out.append((t, "MODE", f"{name} (mode {vals[0]}{why})"))
    for t, vals in _numbers(log, "EV", ("Id",)):
        out.append((t, "EV", _EVENTS.get(vals[0], f"event {vals[0]}")))
    for t, (sub, code) in _numbers(log, "ERR", ("Subsys", "ECode")):
        what = _ERROR_SUBSYSTEMS.get(sub, f"subsystem {sub}")
        out.append((t, "ERR", f"{what} error code {code}" + (" (resolved)" if code == 0 else "")))
    out.sort(key=lambda a: a[0])
    return out


def _has(log: DfLog, msg: str, column: str) -> bool:
    rec = log.scan.messages.get(msg)
    return rec is not None and rec.has(column)


def _firmware(s: Scan) -> tuple[str, str]:
    """The firmware string (``VER.FWS``, else the MSG that names it) and the frame (MSG
    ``Frame: QUAD/X``)."""
    fw = ""
    ver = s.messages.get("VER")
    if ver is not None and ver.has("FWS") and not ver.numeric("FWS"):
        fw = next((x for x in ver.texts("FWS") if x.strip()), "")
    frame = ""
    msg = s.messages.get("MSG")
    if msg is not None and msg.has("Message") and not msg.numeric("Message"):
        for text in msg.texts("Message"):
            if not fw and _FIRMWARE.match(text):
                fw = text
            m = re.match(r"Frame: (\S+)", text)
            if m and not frame:
                frame = m.group(1)
    return fw.strip(), frame


def _load(path: Path, options: ReadOptions, issues: list[Issue]) -> DfLog:
    s = scan(path)
    stamps: dict[str, IntArray] = {}
    instances: dict[str, NDArray[np.integer[Any]]] = {}
    for name, rec in s.messages.items():
        stamps[name], bad = _stamps(rec)
        if bad:
            issues.append(Issue("corrupt", name, f"{path}: {bad} of {len(rec)} {name} records "
                                "have a TimeUS beyond ten years after boot (corrupt); left out"))
        inst = rec.mtype.instance_field
        if inst is not None:
            instances[name] = np.asarray(rec.values(inst))
    fw, _ = _firmware(s)
    log = DfLog(path, s, {}, stamps, instances, firmware=fw, n_rotors=options.n_rotors)
    log.params, _ = _parameters(log)
    return log


def _file_issues(s: Scan) -> list[Issue]:
    out = []
    if s.skipped:
        total = sum(b - a for a, b in s.skipped)
        where = ", ".join(f"{a}-{b}" for a, b in s.skipped[:5])
        more = f" and {len(s.skipped) - 5} more" if len(s.skipped) > 5 else ""
        dropped = f"; the {s.dropped} record(s) just before them are left out too (their " \
            "ends may be damaged)" if s.dropped else ""
        ranges = "1 range" if len(s.skipped) == 1 else f"{len(s.skipped)} ranges"
        out.append(Issue("corrupt", "", f"{s.path}: {total} bytes in {ranges} "
                         f"are not records and were skipped (bytes {where}{more}); reading "
                         f"resumed at the next record header (A3 95, a known message id)"
                         f"{dropped}"))
    if s.padding is not None:
        start, value = s.padding
        out.append(Issue("other", "", f"{s.path}: the last {s.size - start} bytes (from byte "
                         f"{start}) are 0x{value:02X} padding after the last record; ignored"))
    if s.truncated_at is not None:
        what = f"the last record ({s.truncated_name}" if s.truncated_name else \
            "the last record header ("
        out.append(Issue("truncated", "", f"{s.path}: the file is cut at byte {s.size}: {what}"
                         f" from byte {s.truncated_at}) is incomplete and dropped"))
    out.extend(Issue(kind, "", f"{s.path}: {msg}") for kind, msg in s.notes)
    return out


def _utc_offset_ns(log: DfLog) -> tuple[int, str] | None:
    """UTC minus the boot clock (ns) from the GPS fixes, and where it came from; None without
    a 3D fix with a plausible time.

    GPS week and millisecond of week give the fix's GPS time; UTC is 18 s behind it (the
    leap-second count ArduPilot uses). The median of UTC − TimeUS over the fixes moves the boot
    clock onto UTC; the fix-to-log latency stays in it, as with the ULog reader.
    """
    g = log.scan.messages.get("GPS")
    if g is None or not all(g.has(c) and g.numeric(c) for c in ("GWk", "GMS")):
        return None
    inst = log.default_instance("GPS")
    rows = log.rows("GPS", inst)
    wk = np.asarray(g.values("GWk"))[rows].astype(np.int64)
    ms = np.asarray(g.values("GMS"))[rows].astype(np.int64)
    ok = wk > 0
    if g.has("Status") and g.numeric("Status"):
        ok &= np.asarray(g.values("Status"))[rows].astype(np.int64) >= 3
    utc = _GPS_EPOCH_US + wk * _WEEK_US + ms * 1000 - _GPS_LEAP_US
    latest = int((time.time() + 86400.0) * 1e6)
    ok &= (utc > EPOCH_2000_NS // 1000) & (utc < latest)
    if not ok.any():
        return None
    off_us = int(np.median(utc[ok] - log.stamps["GPS"][rows][ok]))
    return off_us * 1000, f"{log.topic('GPS', inst)}.GWk/GMS"


def _rate_and_gaps(t_ns: IntArray) -> tuple[float, int]:
    """:func:`~wrenchid.recording.median_rate` and :func:`~wrenchid.recording.count_gaps` of
    sorted stamps from one median (a one-hour log has a million IMU stamps)."""
    if t_ns.shape[0] < 2:
        return 0.0, 0
    d = np.diff(t_ns)
    pos = d[d > 0]
    if pos.size == 0:
        return 0.0, 0
    med = float(np.median(pos))
    gaps = int(np.count_nonzero(d > 5.0 * med)) if t_ns.shape[0] >= 3 else 0
    return 1e9 / med, gaps


def _topics(log: DfLog, stream_of_topic: dict[str, str], ambiguous: dict[str, tuple[str, ...]]
            ) -> list[TopicInfo]:
    out = []
    for msg in sorted(log.scan.messages):
        rec = log.rec(msg)
        insts: list[int | None] = [*log.instance_values(msg)] or [None]
        for inst in insts:
            topic = log.topic(msg, inst)
            count = len(rec) if inst is None else int(np.count_nonzero(
                log.instances[msg] == inst))
            t = log.stamps[msg][log.rows(msg, inst)] * 1000
            if t.size > 1 and bool(np.any(t[1:] < t[:-1])):
                t = np.sort(t)
            rate, gaps = _rate_and_gaps(t)
            out.append(TopicInfo(
                topic=topic, msgtype=msg, count=count,
                first_ns=int(t[0]) if t.size else None, last_ns=int(t[-1]) if t.size else None,
                rate_hz=rate, gaps=gaps, stream=stream_of_topic.get(topic),
                candidates=tuple(s for s, ms in ambiguous.items() if msg in ms),
            ))
    return out


def _metadata(log: DfLog) -> dict[str, Any]:
    params, changes = _parameters(log)
    fw, frame = _firmware(log.scan)
    notes = _annotations(log)
    return {
        "layout": "dataflash",
        "firmware": fw,
        "vehicle": fw.split()[0] if fw else "",
        "frame": frame,
        "parameters": params,
        "changed_parameters": len(changes),
        "parameter_changes": changes,
        "logged_messages": [(t, "", text) for t, kind, text in notes if kind == "MSG"],
        "annotations": notes,
        "records": log.scan.n_records,
        "bytes": log.scan.size,
    }


def _shift(metadata: dict[str, Any], off: int) -> None:
    metadata["parameter_changes"] = [(t + off, n, v) for t, n, v in
                                     metadata["parameter_changes"]]
    metadata["logged_messages"] = [(t + off, lvl, m) for t, lvl, m in
                                   metadata["logged_messages"]]
    metadata["annotations"] = [(t + off, k, m) for t, k, m in metadata["annotations"]]


def read(path: Path, options: ReadOptions) -> Recording:
    """Read an ArduPilot DataFlash log.

    Args:
        path: the ``.bin`` file.
        options: read options; ``--topic NAME=MSG[i][:Field]`` chooses a message instance or a
            field, e.g. ``imu=IMU[1]``, ``voltage=BAT[0]:Volt``, ``rotor_speed=ESC:RPM``.

    Returns:
        The Recording (format ``dataflash``); skipped bytes, a cut last record, bad definitions
        and implausible stamps are Issues; ``metadata`` holds the parameters, the firmware and
        the annotations (MSG, MODE, EV, ERR).

    Raises:
        LogError: an empty or unreadable file, a file without FMT records or without a
            timestamped record, a message, instance or field named in ``--topic`` that the log
            does not have.
    """
    p = Path(path)
    issues: list[Issue] = []
    log = _load(p, options, issues)
    issues[:0] = _file_issues(log.scan)
    stamped = [t[t >= 0] for t in log.stamps.values()]
    stamped = [t for t in stamped if t.size]
    if not stamped:
        why = f"; the file is cut at byte {log.scan.size}" if log.scan.truncated_at is not None \
            else ""
        raise LogError(f"{p}: expected timestamped DataFlash records, got only format "
                       f"definitions{why}")
    streams, stream_of_topic, ambiguous = build_streams(log, options, issues)
    topics = _topics(log, stream_of_topic, ambiguous)
    start = min(int(t.min()) for t in stamped) * 1000
    end = max(int(t.max()) for t in stamped) * 1000
    metadata = _metadata(log)
    utc = _utc_offset_ns(log)
    metadata["clock"] = "boot"
    if utc is not None:
        off, source = utc
        streams = {k: replace(s, t_ns=s.t_ns + off) for k, s in streams.items()}
        topics = [replace(ti, first_ns=None if ti.first_ns is None else ti.first_ns + off,
                          last_ns=None if ti.last_ns is None else ti.last_ns + off)
                  for ti in topics]
        start, end = start + off, end + off
        _shift(metadata, off)
        metadata.update(clock="utc", utc_offset_ns=off, utc_source=source)
    return Recording(path=p, format="dataflash", start_ns=start, end_ns=end,
                     topics=tuple(topics), streams=streams, issues=tuple(issues),
                     ambiguous=ambiguous, metadata=metadata)
