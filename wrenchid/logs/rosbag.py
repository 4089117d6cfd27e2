"""ROS 1 bags (``.bag``, format 2.0), decoded column-wise.

The records, the index and the messages of each connection are read by
:func:`~wrenchid.logs.wire.rosbag1.read_bag1_records` (the index with numpy, rosbags' reader
when that fails, a record scan when the index is unusable; chunks decompressed ahead by a worker
thread, within the limits of :mod:`wrenchid.limits`); the payloads are decoded by
:class:`~wrenchid.logs.wire.cdr.BulkDecoder` in the ROS 1 wire format. This module turns each
connection into a topic of a :class:`~wrenchid.logs.ros_topics.RosAssembler` and reports the
damage as Issues (errors in strict mode). ROS 2 bags are read by :mod:`wrenchid.logs.bag2`.
"""
from __future__ import annotations

import logging
from pathlib import Path

from wrenchid.errors import LogError
from wrenchid.logs.ros_topics import RosAssembler
from wrenchid.logs.wire.msgdef import MsgRegistry, builtin_definition, parse_schema
from wrenchid.logs.wire.rosbag1 import read_bag1_records
from wrenchid.logs.wire.sink import MessageSink
from wrenchid.recording import ReadOptions, Recording

__all__ = ["read_bag1", "registry_for"]

log = logging.getLogger(__name__)


def registry_for(msgtype: str, text: str, dialect: str, where: str
                 ) -> tuple[MsgRegistry | None, str | None]:
    """The parsed definitions of a type (the standard ones when the log stores none), or None
    and why."""
    if not text.strip():
        text = builtin_definition(msgtype, "ros1" if dialect == "ros1" else "ros2") or ""
        if not text.strip():
            return None, f"the bag holds no definition of {msgtype} and it is not a standard type"
    try:
        return parse_schema(msgtype, text, "ros1" if dialect == "ros1" else "ros2",
                            where=where), None
    except LogError as err:
        return None, str(err).removeprefix(f"{where}: ")


# --------------------------------------------------------------------------------------------
# ROS 1


class _Connections:
    """The connections of a ROS 1 bag as topics of an assembler (a
    :class:`~wrenchid.logs.wire.rosbag1.Bag1Handler`)."""

    def __init__(self, path: Path, asm: RosAssembler) -> None:
        self.path = path
        self.asm = asm

    def connection(self, cid: int, topic: str, msgtype: str, definition: str) -> MessageSink:
        reg, note = registry_for(msgtype, definition, "ros1", f"{self.path}: topic {topic}")
        return self.asm.add_topic(topic, msgtype, "ros1", reg, note)

    def report(self, kind: str, message: str) -> None:
        if self.asm.options.strict:
            raise LogError(message + " (strict mode)")
        self.asm.issue(kind, "", message)
        log.warning(message)


def read_bag1(path: Path, options: ReadOptions) -> Recording:
    """Read a ROS 1 bag (format 2.0).

    Args:
        path: the ``.bag`` file.
        options: stream overrides, frame convention, wanted streams.

    Returns:
        The Recording; ``metadata`` holds ``chunks`` and ``indexed``.

    Raises:
        LogError: not a bag, no readable chunk, bad override, (strict mode) a damaged bag.
    """
    p = Path(path)
    asm = RosAssembler(p, "bag1", options)
    contents = read_bag1_records(p, _Connections(p, asm))
    asm.metadata.update(chunks=contents.chunks, indexed=contents.indexed)
    return asm.finish()
