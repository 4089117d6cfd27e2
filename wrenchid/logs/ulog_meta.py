"""What a PX4 ULog says about itself besides its streams: the UTC offset from its GPS fixes,
the damage pyulog found, and the parameters, info and logged messages (the reader's
``metadata``)."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np

from wrenchid.recording import EPOCH_2000_NS, Issue

if TYPE_CHECKING:
    from wrenchid.logs.ulog import _Log

__all__ = ["file_issues", "metadata", "utc_offset_ns"]

_GPS_TOPICS = ("vehicle_gps_position", "sensor_gps")
"""PX4 messages whose ``time_utc_usec`` ties the boot clock to UTC, in order of preference."""


def utc_offset_ns(log: _Log) -> tuple[int, str] | None:
    """UTC minus the boot clock (ns) from the GPS messages, and the field it came from.

    ``time_utc_usec`` is the UTC time of a fix and ``timestamp`` the boot time it was
    published at; their median difference over the fixes that have a plausible UTC time (after
    2000, not after tomorrow) moves every stamp onto UTC, as a ROS log's are. The
    fix-to-publication latency (tens to a few hundred ms) stays in it. None when no GPS message
    has a UTC time.
    """
    latest = np.uint64(int((time.time() + 86400.0) * 1e6))  # no log is from the future
    for name in _GPS_TOPICS:
        for key in sorted(k for k in log.topics if k == name or k.startswith(name + ".")):
            d = log.topics[key]
            data = d.data
            if "time_utc_usec" not in data or "timestamp" not in data:
                continue
            # compared as unsigned first: a corrupt fix may hold any 64-bit value
            tu = np.asarray(data["time_utc_usec"]).astype(np.uint64)
            ts = np.asarray(data["timestamp"]).astype(np.uint64)
            ok = (tu > np.uint64(EPOCH_2000_NS // 1000)) & (tu < latest) & (ts < latest)
            if not ok.any():
                continue
            off_us = int(np.median(tu[ok].astype(np.int64) - ts[ok].astype(np.int64)))
            return off_us * 1000, f"{key}.time_utc_usec"
    return None


def file_issues(log: _Log, issues: list[Issue]) -> None:
    u = log.ulog
    if log.truncated_at is not None:
        issues.append(Issue("truncated", "", f"{log.path}: the file is cut at byte "
                            f"{log.truncated_at} of {log.size} (the last message is incomplete); "
                            "read the intact part"))
    if u.file_corruption:
        issues.append(Issue("corrupt", "", f"{log.path}: pyulog found corrupt data; messages "
                            "in the damaged parts are skipped"))
    for line in dict.fromkeys(log.printed):
        issues.append(Issue("corrupt", "", f"{log.path}: pyulog: {line}"))
    drops = list(u.dropouts)
    if drops:
        total = sum(int(x.duration) for x in drops)
        longest = max(int(x.duration) for x in drops)
        issues.append(Issue("gap", "", f"{log.path}: {len(drops)} logging dropouts, "
                            f"{total} ms in all (longest {longest} ms)"))



def metadata(log: _Log) -> dict[str, Any]:
    u = log.ulog
    info = {k: (v if isinstance(v, int | float | str) else str(v))
            for k, v in u.msg_info_dict.items()}
    messages = [(int(m.timestamp) * 1000, m.log_level_str(), m.message)
                for m in u.logged_messages]
    return {
        "layout": "ulog",
        "parameters": dict(u.initial_parameters),
        "changed_parameters": len(u.changed_parameters),
        "info": info,
        "logged_messages": messages,
        "dropouts": [(int(x.timestamp) * 1000, int(x.duration)) for x in u.dropouts],
    }
