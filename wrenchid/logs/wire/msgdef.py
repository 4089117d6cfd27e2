"""ROS message definitions parsed from the schema text embedded in a log.

MCAP files (``ros2msg`` schemas), ROS 2 bags and ROS 1 bags carry the full definition of every
message type they contain: the top-level ``.msg`` text followed by one section per nested type,
each introduced by a line of ``=`` signs and ``MSG: pkg/Type``. :func:`parse_schema` turns that
text into a :class:`MsgRegistry`, from which :mod:`wrenchid.logs.wire.cdr` decodes messages of types
that no library knows (``actuator_msgs/msg/Actuators``, ``px4_msgs/msg/...``).

Type names are normalised to ``pkg/Type`` (``sensor_msgs/msg/Imu`` and ``sensor_msgs/Imu`` are
the same type). The two dialects differ in their built-in types:

* ``ros2``: ``byte`` is an unsigned octet, ``char`` is ``uint8``; ``builtin_interfaces/Time`` and
  ``Duration`` are ``{int32 sec, uint32 nanosec}`` when the schema does not define them.
* ``ros1``: ``byte`` is ``int8``, ``char`` is ``uint8``; ``time`` is ``{uint32 secs, uint32
  nsecs}``, ``duration`` is ``{int32 secs, int32 nsecs}``; a bare ``Header`` is
  ``std_msgs/Header``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

from rosbags.typesys import Stores, get_typestore

from wrenchid.errors import LogError

__all__ = [
    "PRIMITIVE_SIZES",
    "Dialect",
    "FieldDef",
    "MsgDef",
    "MsgRegistry",
    "builtin_definition",
    "normalize_type",
    "parse_schema",
]

Dialect = Literal["ros1", "ros2"]

PRIMITIVE_SIZES: dict[str, int] = {
    "bool": 1,
    "byte": 1,
    "char": 1,
    "int8": 1,
    "uint8": 1,
    "int16": 2,
    "uint16": 2,
    "int32": 4,
    "uint32": 4,
    "int64": 8,
    "uint64": 8,
    "float32": 4,
    "float64": 8,
}
"""Wire size (bytes) of each primitive numeric type."""

_NUMPY_CODES: dict[str, str] = {
    "bool": "u1",
    "char": "u1",
    "int8": "i1",
    "uint8": "u1",
    "int16": "i2",
    "uint16": "u2",
    "int32": "i4",
    "uint32": "u4",
    "int64": "i8",
    "uint64": "u8",
    "float32": "f4",
    "float64": "f8",
}

_STRINGS = ("string", "wstring")
_TIME_ROS1 = "builtin/time"
_DURATION_ROS1 = "builtin/duration"


def normalize_type(name: str) -> str:
    """``pkg/msg/Type`` or ``pkg/Type`` -> ``pkg/Type``."""
    parts = [p for p in name.strip().split("/") if p]
    if len(parts) == 3 and parts[1] in ("msg", "srv", "action"):
        return f"{parts[0]}/{parts[2]}"
    return "/".join(parts)


@dataclass(frozen=True)
class FieldDef:
    """One field of a message definition.

    Attributes:
        name: field name.
        type: a primitive name (``float64``, ``string``, ...) or a normalised complex type name.
        array: None for a single value, ``n >= 0`` for a fixed-length array, -1 for a sequence
            (length-prefixed on the wire, bounded or not).
        bound: the upper bound of a bounded sequence or string, else None.
        complex: whether ``type`` is a message type.
    """

    name: str
    type: str
    array: int | None = None
    bound: int | None = None
    complex: bool = False

    @property
    def is_string(self) -> bool:
        """Whether the element type is a string."""
        return not self.complex and self.type in _STRINGS

    def element(self) -> FieldDef:
        """The same field without its array part (an element of the array)."""
        return FieldDef(self.name, self.type, None, None, self.complex)

    def type_text(self) -> str:
        """The type as written in a ``.msg`` file, e.g. ``float64[9]``."""
        if self.array is None:
            return self.type
        return f"{self.type}[{self.array}]" if self.array >= 0 else f"{self.type}[]"


@dataclass(frozen=True)
class MsgDef:
    """A message type: its normalised name and its fields in wire order."""

    name: str
    fields: tuple[FieldDef, ...]

    def field(self, name: str) -> FieldDef | None:
        """The field called ``name``, or None."""
        return next((f for f in self.fields if f.name == name), None)


class MsgRegistry:
    """The message types defined by one schema text, with the built-in types of its dialect.

    Attributes:
        root: the normalised name of the top-level type.
        dialect: ``ros1`` or ``ros2``.
        types: every type by normalised name.
    """

    def __init__(self, root: str, dialect: Dialect, types: dict[str, MsgDef]) -> None:
        self.root = root
        self.dialect: Dialect = dialect
        self.types = types

    def get(self, name: str) -> MsgDef:
        """The definition of ``name``.

        Raises:
            LogError: when the schema does not define it.
        """
        try:
            return self.types[name]
        except KeyError:
            raise LogError(
                f"the message definition of {self.root} does not define the nested type {name}"
            ) from None

    def numpy_code(self, prim: str) -> str:
        """The little-endian numpy type code (``f8``, ``u4``...) of a primitive."""
        if prim == "byte":
            return "i1" if self.dialect == "ros1" else "u1"
        return _NUMPY_CODES[prim]

    def describe(self, name: str) -> str:
        """``a, b[9], c`` : the fields of a type, for error messages."""
        return ", ".join(f"{f.name} ({f.type_text()})" for f in self.get(name).fields) or "none"

    def check(self) -> None:
        """Verify that every nested type is defined.

        Raises:
            LogError: naming the first missing type.
        """
        for md in self.types.values():
            for f in md.fields:
                if f.complex:
                    self.get(f.type)

    def min_size(self, field: FieldDef) -> int:
        """A lower bound of the wire size (bytes) of one element of ``field``, at least 1."""
        return max(1, self._min_size(field.element(), depth=0))

    def _min_size(self, field: FieldDef, depth: int) -> int:
        if depth > 64:
            raise LogError(f"the message definition of {self.root} nests types too deeply")
        if field.array == -1 or field.is_string:
            return 4
        count = 1 if field.array is None else field.array
        if not field.complex:
            return PRIMITIVE_SIZES[field.type] * count
        md = self.get(field.type)
        own = sum(self._min_size(f, depth + 1) for f in md.fields)
        if not md.fields and self.dialect == "ros2":
            own = 1
        return own * count


_SEPARATOR = re.compile(r"^={3,}\s*$", re.MULTILINE)
_MSG_LINE = re.compile(r"^\s*MSG:\s*(\S+)\s*$", re.MULTILINE)
_TYPE = re.compile(
    r"^(?P<base>[A-Za-z][A-Za-z0-9_/]*)(?:<=(?P<sbound>\d+))?"
    r"(?:\[(?P<arr>(?:<=)?\d*)\])?$"
)
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def _builtin_types(dialect: Dialect) -> dict[str, MsgDef]:
    if dialect == "ros1":
        return {
            _TIME_ROS1: MsgDef(
                _TIME_ROS1, (FieldDef("secs", "uint32"), FieldDef("nsecs", "uint32"))
            ),
            _DURATION_ROS1: MsgDef(
                _DURATION_ROS1, (FieldDef("secs", "int32"), FieldDef("nsecs", "int32"))
            ),
        }
    stamp = (FieldDef("sec", "int32"), FieldDef("nanosec", "uint32"))
    return {
        "builtin_interfaces/Time": MsgDef("builtin_interfaces/Time", stamp),
        "builtin_interfaces/Duration": MsgDef("builtin_interfaces/Duration", stamp),
    }


def _strip_comment(line: str) -> str:
    # a '#' inside a quoted default or constant value is not a comment
    out = []
    quote = ""
    for ch in line:
        if quote:
            if ch == quote:
                quote = ""
        elif ch in "\"'":
            quote = ch
        elif ch == "#":
            break
        out.append(ch)
    return "".join(out).strip()


def _resolve(base: str, package: str, dialect: Dialect) -> tuple[str, bool]:
    """The normalised type name of ``base`` and whether it is a message type."""
    if base in PRIMITIVE_SIZES or base in _STRINGS:
        return base, False
    if dialect == "ros1":
        if base == "time":
            return _TIME_ROS1, True
        if base == "duration":
            return _DURATION_ROS1, True
        if base == "Header":
            return "std_msgs/Header", True
    if "/" in base:
        return normalize_type(base), True
    return f"{package}/{base}", True


def _parse_section(name: str, text: str, dialect: Dialect, where: str) -> MsgDef:
    package = name.split("/")[0]
    fields: list[FieldDef] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = _strip_comment(raw)
        if not line:
            continue
        parts = line.split(None, 1)
        if len(parts) < 2:
            raise LogError(
                f"{where}: {name} line {lineno}: expected 'TYPE NAME', got {raw.strip()!r}")
        type_text, rest = parts
        # constants: "int8 FOO=1" or "int8 FOO = 1"
        if re.match(r"^[A-Za-z][A-Za-z0-9_]*\s*=", rest):
            continue
        field_name = rest.split(None, 1)[0]
        if not _NAME.match(field_name):
            raise LogError(
                f"{where}: {name} line {lineno}: expected a field name, got {field_name!r}")
        m = _TYPE.match(type_text)
        if m is None:
            raise LogError(f"{where}: {name} line {lineno}: expected a type, got {type_text!r}")
        base, is_complex = _resolve(m.group("base"), package, dialect)
        array: int | None = None
        bound: int | None = int(m.group("sbound")) if m.group("sbound") else None
        arr = m.group("arr")
        if arr is not None:
            if arr == "":
                array = -1
            elif arr.startswith("<="):
                array, bound = -1, int(arr[2:])
            else:
                array = int(arr)
        fields.append(FieldDef(field_name, base, array, bound, is_complex))
    return MsgDef(name, tuple(fields))


def parse_schema(name: str, text: str, dialect: Dialect, where: str = "schema") -> MsgRegistry:
    """Parse a concatenated message definition (``.msg`` text with ``MSG:`` sections).

    Args:
        name: the top-level type, e.g. ``sensor_msgs/msg/Imu``.
        text: the schema text.
        dialect: ``ros2`` for MCAP / ROS 2 bags, ``ros1`` for ROS 1 bags.
        where: the file and topic, for error messages.

    Returns:
        The registry; its ``root`` is the normalised top-level name.

    Raises:
        LogError: a line that is not a field or constant, or a nested type that is not defined.
    """
    root = normalize_type(name)
    types = _builtin_types(dialect)
    sections = _SEPARATOR.split(text)
    for i, section in enumerate(sections):
        m = _MSG_LINE.search(section)
        if m is not None:
            sec_name = normalize_type(m.group(1))
            body = section[: m.start()] + section[m.end():]
        elif i == 0:
            sec_name, body = root, section
        else:
            if not section.strip():
                continue
            raise LogError(f"{where}: schema section {i} of {root} has no 'MSG: pkg/Type' line")
        types[sec_name] = _parse_section(sec_name, body, dialect, where)
    if root not in types:  # pragma: no cover - section 0 always defines the root
        raise LogError(f"{where}: the schema does not define {root}")
    reg = MsgRegistry(root, dialect, types)
    try:
        reg.check()
    except LogError as err:
        raise LogError(f"{where}: {err}") from None
    return reg


def builtin_definition(msgtype: str, dialect: Dialect) -> str | None:
    """The definition text of a standard ROS type, for logs that do not embed it.

    Some ROS 2 bags (older rosbag2 versions) store no message definitions; the standard types
    (``sensor_msgs``, ``geometry_msgs``, ``nav_msgs``...) are then taken from rosbags' type store
    of the latest distribution (ROS 1 Noetic for ``ros1``). Returns None for unknown types.
    """
    store = get_typestore(Stores.ROS1_NOETIC if dialect == "ros1" else Stores.LATEST)
    name = normalize_type(msgtype)
    pkg, _, typ = name.partition("/")
    full = f"{pkg}/msg/{typ}"
    if full not in store.fielddefs:
        return None
    text, _ = store.generate_msgdef(full, ros_version=1 if dialect == "ros1" else 2)
    return str(text)
