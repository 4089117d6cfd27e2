"""A minimal ArduPilot DataFlash writer for the tests, written from the format's description
(AP_Logger's LogStructure.h): records ``A3 95 id payload``, packed little-endian; ``FMT`` (id 128,
89 bytes: Type B, Length B, Name char[4], Format char[16], Columns char[64]) defines each message.
It shares no code with the reader.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

HEAD = b"\xa3\x95"
FMT_ID = 128

STRUCT = {
    "b": "b", "B": "B", "h": "h", "H": "H", "i": "i", "I": "I", "f": "f", "d": "d",
    "n": "4s", "N": "16s", "Z": "64s", "c": "h", "C": "H", "e": "i", "E": "I", "L": "i",
    "M": "B", "q": "q", "Q": "Q", "a": "32h", "g": "e",
}
"""Format character -> struct code (the scaled characters are stored as raw integers)."""


class DataFlashWriter:
    """Builds a DataFlash log in memory: ``fmt`` defines a message, ``write`` appends one."""

    def __init__(self) -> None:
        self.parts: list[bytes] = []
        self.defs: dict[str, tuple[int, str]] = {}
        self.units: dict[str, tuple[str, str]] = {}

    def fmt(self, type_id: int, name: str, fmt: str, columns: str) -> None:
        """Define message ``name`` with id ``type_id``."""
        length = 3 + struct.calcsize("<" + "".join(STRUCT[c] for c in fmt))
        self.parts.append(HEAD + bytes([FMT_ID]) + struct.pack(
            "<BB4s16s64s", type_id, length, name.encode(), fmt.encode(), columns.encode()))
        self.defs[name] = (type_id, fmt)

    def write(self, name: str, *values: object) -> None:
        """Append a record of ``name``; ``a`` fields take a sequence of 32 ints, texts bytes or
        str, scaled fields their raw integers."""
        type_id, fmt = self.defs[name]
        flat: list[object] = []
        for c, v in zip(fmt, values, strict=True):
            if c == "a":
                flat.extend(v)  # type: ignore[call-overload]
            elif c in "nNZ" and isinstance(v, str):
                flat.append(v.encode())
            else:
                flat.append(v)
        self.parts.append(HEAD + bytes([type_id]) + struct.pack(
            "<" + "".join(STRUCT[c] for c in fmt), *flat))

    def raw(self, data: bytes) -> None:
        """Append bytes as they are (garbage, padding)."""
        self.parts.append(data)

    def units_block(self, units: Sequence[tuple[str, str]], mults: Sequence[tuple[str, float]],
                    fmtu: Sequence[tuple[str, str, str]], t_us: int = 0) -> None:
        """Define and write UNIT, MULT and FMTU records: (id, label), (id, multiplier) and
        (message, unit ids, multiplier ids)."""
        self.fmt(177, "UNIT", "QbZ", "TimeUS,Id,Label")
        self.fmt(178, "MULT", "Qbd", "TimeUS,Id,Mult")
        self.fmt(179, "FMTU", "QBNN", "TimeUS,FmtType,UnitIds,MultIds")
        for uid, label in units:
            self.write("UNIT", t_us, ord(uid) - 256 if ord(uid) > 127 else ord(uid), label)
        for mid, mult in mults:
            self.write("MULT", t_us, ord(mid), mult)
        for name, uids, mids in fmtu:
            self.write("FMTU", t_us, self.defs[name][0], uids, mids)

    def data(self) -> bytes:
        """The log so far."""
        return b"".join(self.parts)
