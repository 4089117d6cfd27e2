"""ROS 2 messages of ``results.mcap``: their definitions and a CDR encoder.

The definitions are the upstream ``.msg`` texts of ROS 2 Humble (``ros2/common_interfaces``,
``ros2/geometry2``, ``ros2/rcl_interfaces``) without their comments; those that the log readers
already carry are taken from :data:`wrenchid.logs.ros_schemas.DEFINITIONS`. The tests compare
every one field by field with the upstream texts and with rosbags' Humble type store.

:func:`schema_text` gives the concatenated definition an MCAP ``ros2msg`` schema holds (the
top-level text, then each nested type after a line of ``=`` and ``MSG: pkg/Type``), and
:func:`encode` serialises a message given as nested dicts into CDR (XCDR1, little-endian, the
encoding ROS 2 writes; see :mod:`wrenchid.logs.wire.cdr` for the wire rules). Messages whose strings
and sequence lengths do not change from one message to the next (a WrenchStamped with a fixed
``frame_id``) have one byte layout: :class:`FixedLayout` encodes one of them and then writes whole
columns of values into copies of it with numpy, which is what makes a 1-hour topic at 500 Hz
cheap to serialise.
"""

from __future__ import annotations

import functools
import re
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wrenchid.logs.ros_schemas import DEFINITIONS as _LOG_DEFINITIONS
from wrenchid.logs.wire.msgdef import PRIMITIVE_SIZES, FieldDef, MsgRegistry, normalize_type
from wrenchid.logs.wire.msgdef import parse_schema as _parse_schema

__all__ = [
    "CDR_LE",
    "DEFINITIONS",
    "FixedLayout",
    "LeafPath",
    "encode",
    "registry",
    "schema_text",
]

CDR_LE = b"\x00\x01\x00\x00"
"""The encapsulation header of a little-endian plain-CDR message."""

LeafPath = tuple[str | int, ...]
"""A leaf of a message: field names and sequence indices, e.g. ``("wrench", "force", "x")``."""

_SHARED = ("builtin_interfaces/Time", "std_msgs/Header", "geometry_msgs/Vector3",
           "geometry_msgs/Point", "geometry_msgs/Quaternion", "geometry_msgs/Pose",
           "geometry_msgs/Wrench", "geometry_msgs/WrenchStamped", "geometry_msgs/Transform",
           "geometry_msgs/TransformStamped")

_MARKER = (
    "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\n"
    "int32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\n"
    "int32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\n"
    "int32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n"
    "std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\n"
    "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\n"
    "builtin_interfaces/Duration lifetime\nbool frame_locked\n"
    "geometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\n"
    "string texture_resource\nsensor_msgs/CompressedImage texture\n"
    "UVCoordinate[] uv_coordinates\nstring text\nstring mesh_resource\n"
    "MeshFile mesh_file\nbool mesh_use_embedded_materials\n"
)

DEFINITIONS: dict[str, str] = {
    **{name: _LOG_DEFINITIONS[name] for name in _SHARED},
    "builtin_interfaces/Duration": "int32 sec\nuint32 nanosec\n",
    "geometry_msgs/Vector3Stamped": "std_msgs/Header header\nVector3 vector\n",
    "std_msgs/ColorRGBA": "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
    "std_msgs/MultiArrayDimension": "string label\nuint32 size\nuint32 stride\n",
    "std_msgs/MultiArrayLayout": "MultiArrayDimension[] dim\nuint32 data_offset\n",
    "std_msgs/UInt8MultiArray": "MultiArrayLayout layout\nuint8[] data\n",
    "tf2_msgs/TFMessage": "geometry_msgs/TransformStamped[] transforms\n",
    "sensor_msgs/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data\n",
    "visualization_msgs/UVCoordinate": "float32 u\nfloat32 v\n",
    "visualization_msgs/MeshFile": "string filename\nuint8[] data\n",
    "visualization_msgs/Marker": _MARKER,
    "visualization_msgs/MarkerArray": "Marker[] markers\n",
}
"""``pkg/Type`` -> the type's ``.msg`` text (ROS 2 Humble, comments removed)."""

_PRIMS = {*PRIMITIVE_SIZES, "string", "wstring"}
_CODES = {"bool": "?", "byte": "B", "char": "B", "int8": "b", "uint8": "B", "int16": "h",
          "uint16": "H", "int32": "i", "uint32": "I", "int64": "q", "uint64": "Q",
          "float32": "f", "float64": "d"}
_NUMPY = {"bool": "u1", "byte": "u1", "char": "u1", "int8": "i1", "uint8": "u1", "int16": "<i2",
          "uint16": "<u2", "int32": "<i4", "uint32": "<u4", "int64": "<i8", "uint64": "<u8",
          "float32": "<f4", "float64": "<f8"}


def _nested(name: str) -> list[str]:
    """The message types the definition of ``name`` refers to, in field order."""
    pkg = name.split("/")[0]
    out = []
    for raw in DEFINITIONS[name].splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        typ, rest = line.split(None, 1)
        if re.match(r"^\w+\s*=", rest):
            continue  # a constant
        base = re.sub(r"(<=\d+)?(\[.*\])?$", "", typ)
        if base not in _PRIMS:
            out.append(normalize_type(base) if "/" in base else f"{pkg}/{base}")
    return out


def schema_text(msgtype: str) -> str:
    """The concatenated ``ros2msg`` definition of ``msgtype`` (``pkg/msg/Type`` or ``pkg/Type``).

    Raises:
        KeyError: a type not in :data:`DEFINITIONS`.
    """
    root = normalize_type(msgtype)
    order: list[str] = []
    todo = _nested(root)
    while todo:
        name = todo.pop(0)
        if name != root and name not in order:
            order.append(name)
            todo.extend(_nested(name))
    return DEFINITIONS[root] + "".join(
        "=" * 80 + f"\nMSG: {name}\n" + DEFINITIONS[name] for name in order)


@functools.lru_cache(maxsize=64)
def registry(msgtype: str) -> MsgRegistry:
    """The parsed definition of ``msgtype`` and its nested types (parsed once)."""
    return _parse_schema(msgtype, schema_text(msgtype), "ros2", where=f"definition of {msgtype}")


class _Encoder:
    """Appends one message to a CDR buffer, optionally noting where each numeric leaf went."""

    def __init__(self, reg: MsgRegistry, offsets: dict[LeafPath, tuple[int, str]] | None) -> None:
        self.reg = reg
        self.buf = bytearray(CDR_LE)
        self.offsets = offsets

    def _align(self, k: int) -> None:
        pad = -(len(self.buf) - len(CDR_LE)) % k
        if pad:
            self.buf.extend(bytes(pad))

    def _count(self, n: int) -> None:
        self._align(4)
        self.buf += struct.pack("<I", n)

    def primitive(self, typ: str, value: Any, path: LeafPath) -> None:
        self._align(min(PRIMITIVE_SIZES[typ], 8))
        if self.offsets is not None:
            self.offsets[path] = (len(self.buf), typ)
        self.buf += struct.pack("<" + _CODES[typ], value)

    def message(self, name: str, value: Mapping[str, Any], path: LeafPath) -> None:
        md = self.reg.get(name)
        if not md.fields:  # an empty struct holds one octet
            self.primitive("uint8", 0, path)
        for f in md.fields:
            self.field(f, value.get(f.name), (*path, f.name))

    def field(self, f: FieldDef, value: Any, path: LeafPath) -> None:
        if f.array is None:
            self.element(f, value, path)
            return
        items: Sequence[Any] = [] if value is None else value
        if f.array == -1:
            self._count(len(items))
        elif not len(items):
            items = [None] * f.array
        elif len(items) != f.array:
            raise ValueError(f"{'.'.join(map(str, path))}: expected {f.array} elements, "
                             f"got {len(items)}")
        if f.type in ("uint8", "byte", "char") and isinstance(items, bytes | bytearray):
            self.buf += items
            return
        for i, item in enumerate(items):
            self.element(f, item, (*path, i))

    def element(self, f: FieldDef, value: Any, path: LeafPath) -> None:
        if f.complex:
            self.message(f.type, value or {}, path)
        elif f.is_string:
            data = ("" if value is None else str(value)).encode()
            self._count(len(data) + 1)
            self.buf += data + b"\0"
        else:
            self.primitive(f.type, 0 if value is None else value, path)


def encode(msgtype: str, value: Mapping[str, Any], reg: MsgRegistry | None = None) -> bytes:
    """``value`` (nested dicts and lists; absent fields are zero, empty or default) as CDR.

    Args:
        msgtype: ``pkg/msg/Type``.
        value: the message.
        reg: the parsed definition (:func:`registry`), to spare parsing it per message.
    """
    enc = _Encoder(reg if reg is not None else registry(msgtype), None)
    enc.message(normalize_type(msgtype), value, ())
    return bytes(enc.buf)


@dataclass(frozen=True)
class FixedLayout:
    """The byte layout shared by messages whose strings and sequence lengths are fixed.

    Attributes:
        template: (k,) the CDR bytes of the example message.
        offsets: ``{leaf path: (byte offset, primitive type)}`` of every numeric leaf.
    """

    template: NDArray[np.uint8]
    offsets: Mapping[LeafPath, tuple[int, str]]

    @classmethod
    def of(cls, msgtype: str, example: Mapping[str, Any]) -> FixedLayout:
        """The layout of messages shaped like ``example`` (its strings and sequences)."""
        offsets: dict[LeafPath, tuple[int, str]] = {}
        enc = _Encoder(registry(msgtype), offsets)
        enc.message(normalize_type(msgtype), example, ())
        return cls(np.frombuffer(bytes(enc.buf), dtype=np.uint8), offsets)

    @property
    def size(self) -> int:
        """Bytes per message."""
        return int(self.template.size)

    def fill(self, n: int, columns: Mapping[LeafPath, ArrayLike]) -> NDArray[np.uint8]:
        """``n`` messages, each leaf of ``columns`` set from its (n,) values (the others as
        in the example), as an (n, k) array of bytes.

        Raises:
            KeyError: a path that is not a numeric leaf of the layout.
        """
        out = np.tile(self.template, (n, 1))
        for path, values in columns.items():
            off, typ = self.offsets[path]
            col = np.ascontiguousarray(np.broadcast_to(np.asarray(values), (n,)),
                                       dtype=_NUMPY[typ])
            out[:, off:off + col.itemsize] = col.view(np.uint8).reshape(n, col.itemsize)
        return out
