"""The ROS 2 definitions and the CDR encoder of results.mcap, against upstream and rosbags.

Independent references: the upstream ``.msg`` texts in ``tests/data/ros2_msgs`` (each with its
source) and rosbags' ROS 2 Humble type store, for the definitions; rosbags' CDR serialiser,
byte for byte, and mcap_ros2's decoder, for the encoding.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from mcap_ros2.decoder import DecoderFactory
from rosbags.typesys import Stores, get_typestore

from wrenchid.outputs.ros2_msgs import DEFINITIONS, FixedLayout, encode, schema_text

UPSTREAM = Path(__file__).resolve().parents[1] / "data" / "ros2_msgs"
STORE = get_typestore(Stores.ROS2_HUMBLE)


def fields(name: str, text: str) -> list[tuple[str, str]]:
    """``[(type, field)]`` of one ``.msg`` section: comments, constants and defaults dropped,
    nested types fully qualified."""
    pkg = name.split("/")[0]
    out = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        typ, rest = line.split(None, 1)
        if re.match(r"^\w+\s*=", rest):
            continue
        base, array = re.match(r"^([\w/]+)(\[.*\])?$", typ).groups()  # type: ignore[union-attr]
        prim = base in {"bool", "byte", "char", "string", "wstring", "float32", "float64"} or \
            re.fullmatch(r"u?int(8|16|32|64)", base) is not None
        if not prim:
            parts = base.replace("/msg/", "/").split("/")
            base = "/".join(parts) if len(parts) == 2 else f"{pkg}/{base}"
        out.append((base + (array or ""), rest.split()[0]))
    return out


def rosbags_fields(name: str) -> list[tuple[str, str]]:
    pkg, typ = name.split("/")
    text, _ = STORE.generate_msgdef(f"{pkg}/msg/{typ}", ros_version=2)
    return fields(name, re.split(r"^=+$", text, flags=re.MULTILINE)[0])


@pytest.mark.parametrize("name", sorted(DEFINITIONS))
def test_every_definition_equals_rosbags_humble(name: str) -> None:
    assert fields(name, DEFINITIONS[name]) == rosbags_fields(name)


@pytest.mark.parametrize("path", sorted(UPSTREAM.glob("*.msg")), ids=lambda p: p.stem)
def test_definitions_equal_the_upstream_texts(path: Path) -> None:
    name = path.stem.replace("__", "/")
    text = path.read_text()
    assert text.startswith("# source: ")
    upstream = fields(name, text)
    assert upstream, path
    assert fields(name, DEFINITIONS[name]) == upstream


def test_upstream_texts_cover_the_types_named_for_results() -> None:
    have = {p.stem.replace("__", "/") for p in UPSTREAM.glob("*.msg")}
    assert {"geometry_msgs/WrenchStamped", "geometry_msgs/Vector3", "geometry_msgs/Vector3Stamped",
            "std_msgs/Header", "tf2_msgs/TFMessage", "geometry_msgs/TransformStamped",
            "visualization_msgs/Marker", "visualization_msgs/MarkerArray",
            "std_msgs/ColorRGBA", "std_msgs/UInt8MultiArray"} <= have


def test_schema_text_holds_every_nested_type_once() -> None:
    text = schema_text("visualization_msgs/msg/MarkerArray")
    names = re.findall(r"^MSG: (\S+)$", text, flags=re.MULTILINE)
    assert len(names) == len(set(names))
    assert set(names) == {"visualization_msgs/Marker", "std_msgs/Header",
                          "builtin_interfaces/Time", "geometry_msgs/Pose", "geometry_msgs/Point",
                          "geometry_msgs/Quaternion", "geometry_msgs/Vector3",
                          "std_msgs/ColorRGBA", "builtin_interfaces/Duration",
                          "sensor_msgs/CompressedImage", "visualization_msgs/UVCoordinate",
                          "visualization_msgs/MeshFile"}
    # mcap_ros2 builds a decoder from it
    decode = DecoderFactory().decoder_for("cdr", _schema("visualization_msgs/msg/MarkerArray"))
    assert decode is not None
    out = decode(encode("visualization_msgs/msg/MarkerArray", {"markers": [{"text": "a"}]}))
    assert out.markers[0].text == "a"


def _header(T: dict, sec: int, nsec: int, frame: str):  # type: ignore[no-untyped-def]
    return T["std_msgs/msg/Header"](T["builtin_interfaces/msg/Time"](sec, nsec), frame)


def test_encode_equals_rosbags_serialiser() -> None:
    T = STORE.types
    V = T["geometry_msgs/msg/Vector3"]
    P = T["geometry_msgs/msg/Point"]
    Q = T["geometry_msgs/msg/Quaternion"]
    C = T["std_msgs/msg/ColorRGBA"]
    d = {"header": {"stamp": {"sec": 1513209600, "nanosec": 2_000_000}, "frame_id": "base_link"}}
    ws = T["geometry_msgs/msg/WrenchStamped"](
        _header(T, 1513209600, 2_000_000, "base_link"),
        T["geometry_msgs/msg/Wrench"](V(1.5, -2.0, 3.25), V(0.1, 0.2, -0.3)))
    mine = encode("geometry_msgs/msg/WrenchStamped",
                  {**d, "wrench": {"force": {"x": 1.5, "y": -2.0, "z": 3.25},
                                   "torque": {"x": 0.1, "y": 0.2, "z": -0.3}}})
    assert mine == bytes(STORE.serialize_cdr(ws, "geometry_msgs/msg/WrenchStamped"))

    marker = T["visualization_msgs/msg/Marker"](
        _header(T, 7, 8, "map"), "wrenchid/force", 3, 0, 0,
        T["geometry_msgs/msg/Pose"](P(1.0, 2.0, 3.0), Q(0.0, 0.0, 0.0, 1.0)), V(0.01, 0.02, 0.03),
        C(1.0, 0.2, 0.2, 1.0), T["builtin_interfaces/msg/Duration"](0, 500_000_000), True,
        [P(0.1, 0.2, 0.3), P(0.4, 0.5, 0.6)], [], "",
        T["sensor_msgs/msg/CompressedImage"](_header(T, 0, 0, ""), "", np.zeros(0, np.uint8)),
        [], "collision 3: 34.8 N", "",
        T["visualization_msgs/msg/MeshFile"]("", np.zeros(0, np.uint8)), False)
    array = T["visualization_msgs/msg/MarkerArray"]([marker, marker])
    m = {"header": {"stamp": {"sec": 7, "nanosec": 8}, "frame_id": "map"},
         "ns": "wrenchid/force", "id": 3, "type": 0,
         "pose": {"position": {"x": 1.0, "y": 2.0, "z": 3.0}, "orientation": {"w": 1.0}},
         "scale": {"x": 0.01, "y": 0.02, "z": 0.03},
         "color": {"r": 1.0, "g": 0.2, "b": 0.2, "a": 1.0},
         "lifetime": {"nanosec": 500_000_000}, "frame_locked": True,
         "points": [{"x": 0.1, "y": 0.2, "z": 0.3}, {"x": 0.4, "y": 0.5, "z": 0.6}],
         "text": "collision 3: 34.8 N"}
    assert encode("visualization_msgs/msg/MarkerArray", {"markers": [m, m]}) == \
        bytes(STORE.serialize_cdr(array, "visualization_msgs/msg/MarkerArray"))

    flags = T["std_msgs/msg/UInt8MultiArray"](
        T["std_msgs/msg/MultiArrayLayout"]([T["std_msgs/msg/MultiArrayDimension"]("a,b", 2, 2)],
                                           0), np.array([1, 0], np.uint8))
    assert encode("std_msgs/msg/UInt8MultiArray",
                  {"layout": {"dim": [{"label": "a,b", "size": 2, "stride": 2}]},
                   "data": [1, 0]}) == bytes(STORE.serialize_cdr(flags,
                                                                 "std_msgs/msg/UInt8MultiArray"))


def test_fixed_layout_rows_equal_single_encodings(rng: np.random.Generator) -> None:
    typ = "tf2_msgs/msg/TFMessage"
    example = {"transforms": [{"header": {"frame_id": "map"}, "child_frame_id": "base_link"}]}
    layout = FixedLayout.of(typ, example)
    n = 5
    vals = rng.normal(size=(n, 7))
    sec = rng.integers(0, 2**31 - 1, n)
    head = ("transforms", 0)
    cols = {(*head, "header", "stamp", "sec"): sec,
            (*head, "header", "stamp", "nanosec"): np.arange(n) * 1000}
    leaves = [("translation", k) for k in "xyz"] + [("rotation", k) for k in "xyzw"]
    cols.update({(*head, "transform", *leaf): vals[:, j] for j, leaf in enumerate(leaves)})
    rows = layout.fill(n, cols)
    decode = DecoderFactory().decoder_for("cdr", _schema(typ))
    for i in range(n):
        msg = {"header": {"stamp": {"sec": int(sec[i]), "nanosec": i * 1000},
                          "frame_id": "map"}, "child_frame_id": "base_link",
               "transform": {"translation": dict(zip("xyz", vals[i, :3], strict=True)),
                             "rotation": dict(zip("xyzw", vals[i, 3:], strict=True))}}
        assert rows[i].tobytes() == encode(typ, {"transforms": [msg]})
        out = decode(rows[i].tobytes())  # type: ignore[misc]
        assert out.transforms[0].transform.rotation.w == vals[i, 6]


def _schema(typ: str):  # type: ignore[no-untyped-def]
    from mcap.records import Schema

    return Schema(id=1, name=typ, encoding="ros2msg", data=schema_text(typ).encode())
