"""MCAP reader: ROS 2 (CDR), ROS 1 and JSON messages, decoded column-wise.

The file is read at the record level (https://mcap.dev/spec) by
:func:`~wrenchid.logs.wire.mcap.read_mcap`: the summary section drives the read when it is
intact, chunks are decompressed ahead by a worker thread, and the payloads of a channel reach
its topic in batches straight out of the decompressed buffers, where
:class:`~wrenchid.logs.wire.cdr.BulkDecoder` decodes them. This module turns each channel into a
topic of a :class:`~wrenchid.logs.ros_topics.RosAssembler` (its schema parsed into message
definitions) and builds the Recording.

Damage is reported, not fatal: a truncated file and a chunk whose CRC or decompression fails are
recorded as :class:`~wrenchid.recording.Issue` s (``truncated``, ``corrupt``) and logged as
warnings; with ``ReadOptions.strict`` they are errors, and a file with no readable chunk is one.
"""

from __future__ import annotations

import logging
from pathlib import Path

from wrenchid.errors import LogError
from wrenchid.logs.ros_topics import RosAssembler
from wrenchid.logs.wire.mcap import McapContents, read_mcap
from wrenchid.logs.wire.mcap_records import Channel, Schema
from wrenchid.logs.wire.msgdef import Dialect, MsgRegistry, builtin_definition, parse_schema
from wrenchid.logs.wire.sink import MessageSink
from wrenchid.recording import ReadOptions, Recording

__all__ = ["read", "read_into"]

log = logging.getLogger(__name__)


class _Topics:
    """The channels of MCAP files as topics of an assembler (a
    :class:`~wrenchid.logs.wire.mcap.McapHandler`)."""

    def __init__(self, path: Path, asm: RosAssembler) -> None:
        self.path = path
        self.asm = asm

    def channel(self, ch: Channel, schema: Schema | None) -> MessageSink | None:
        msgtype = schema.name if schema is not None else ""
        enc = ch.encoding
        reg: MsgRegistry | None = None
        note: str | None = None
        where = f"{self.path}: topic {ch.topic}"
        if enc in ("cdr", "ros1"):
            dialect: Dialect = "ros2" if enc == "cdr" else "ros1"
            if schema is None:
                note = f"channel {ch.id} names schema {ch.schema_id}, which the file lacks"
            elif schema.encoding not in ("ros2msg", "ros1msg"):
                note = f"schema encoding {schema.encoding or 'none'} is not supported"
            else:
                text = schema.data.decode("utf-8", errors="replace")
                if not text.strip():
                    text = builtin_definition(msgtype, dialect) or ""
                if not text.strip():
                    note = f"the schema of {msgtype} is empty and the type is not a known one"
                else:
                    try:
                        reg = parse_schema(msgtype, text, dialect, where=where)
                    except LogError as err:
                        note = str(err).removeprefix(f"{where}: ")
        elif enc != "json":
            note = f"message encoding {enc!r} is not decoded"
        return self.asm.add_topic(ch.topic, msgtype, enc, reg, note)

    def report(self, kind: str, message: str) -> None:
        if self.asm.options.strict:
            raise LogError(message + " (strict mode)")
        self.asm.issue(kind, "", message)
        log.warning(message)


def read_into(path: Path, asm: RosAssembler, scan: bool = False) -> McapContents:
    """Read one MCAP file into an assembler (used for MCAP files and ROS 2 bags).

    Args:
        path: the file.
        asm: receives the topics and messages.
        scan: walk the records from the start even when the summary is intact.

    Raises:
        LogError: not an MCAP file, unreadable, or (strict mode) damaged.
    """
    return read_mcap(path, _Topics(path, asm), scan=scan)


def read(path: Path, options: ReadOptions) -> Recording:
    """Read an MCAP file.

    Args:
        path: the ``.mcap`` file.
        options: stream overrides, frame convention, wanted streams (``frozenset()`` for the
            topic table only, which reads no message payload when the file is indexed).

    Returns:
        The Recording; ``metadata`` holds ``profile``, ``library``, ``chunks`` and
        ``indexed``.

    Raises:
        LogError: unreadable file, bad override, or (strict mode) a damaged file.
    """
    p = Path(path)
    asm = RosAssembler(p, "mcap", options)
    contents = read_into(p, asm)
    asm.metadata.update(profile=contents.profile, library=contents.library,
                        chunks=contents.chunks, indexed=contents.indexed)
    return asm.finish()
