"""Schema parsing and the CDR / ROS 1 decoders, against mcap_ros2 and rosbags as references.

Messages are serialised by mcap_ros2's own encoder (CDR) and by rosbags (ROS 1); the general
decoder and the bulk decoder must give exactly the values mcap_ros2's per-message decoder and
rosbags' deserialiser give for the same bytes.
"""

from __future__ import annotations

import struct
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

from wrenchid.errors import LogError
from wrenchid.logs.ros_schemas import schema_text
from wrenchid.logs.wire.cdr import BulkDecoder, MessageDecoder
from wrenchid.logs.wire.msgdef import normalize_type, parse_schema
from wrenchid.logs.wire.selectors import extract, resolve_selector

# A type no library knows, defined only by this schema text: every kind of field.
CUSTOM = "wrenchid_test/msg/RotorBank"
CUSTOM_TEXT = """\
# a bank of rotors with everything CDR can hold
uint8 MODE_IDLE = 0
string GREETING = "hi # not a comment"
std_msgs/Header header
uint8 mode
bool armed
int16 temperature_c
float32[3] supply            # voltage, current, power
RotorState[] rotors
uint32[<=4] errors
string<=16 label
int64 counter 7
Empty nothing
float64 last
================================================================================
MSG: wrenchid_test/RotorState
std_msgs/Header header
int32 rpm
float32 current
float64[2] thrust_torque
uint8[] raw
================================================================================
MSG: wrenchid_test/Empty
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""


def _plain(v: Any) -> Any:
    """mcap_ros2's decoded objects (and our dicts) as plain Python values."""
    if isinstance(v, SimpleNamespace) or (hasattr(v, "__slots__") and not isinstance(v, bytes)):
        return {k: _plain(getattr(v, k)) for k in v.__slots__}
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, np.ndarray):
        return [_plain(x) for x in v.tolist()]
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, bytes):
        return list(v)
    return v


def _custom_message(rng: np.random.Generator, i: int) -> dict[str, Any]:
    n = int(rng.integers(0, 4))
    return {
        "header": {"stamp": {"sec": 1000 + i, "nanosec": int(rng.integers(0, 10**9))},
                   "frame_id": "bank" + "x" * int(rng.integers(0, 3))},
        "mode": int(rng.integers(0, 255)),
        "armed": bool(rng.integers(0, 2)),
        "temperature_c": int(rng.integers(-40, 120)),
        "supply": rng.normal(size=3).astype(np.float32).tolist(),
        "rotors": [
            {"header": {"stamp": {"sec": i, "nanosec": k},
                        "frame_id": "r" * int(rng.integers(0, 5))},
             "rpm": int(rng.integers(-9000, 9000)),
             "current": float(np.float32(rng.normal())),
             "thrust_torque": rng.normal(size=2).tolist(),
             "raw": list(rng.integers(0, 255, size=int(rng.integers(0, 3))))}
            for k in range(n)
        ],
        "errors": list(rng.integers(0, 2**31, size=int(rng.integers(0, 5)))),
        "label": "L" * int(rng.integers(0, 7)),
        "counter": int(rng.integers(-(2**62), 2**62)),
        "nothing": {},
        "last": float(rng.normal()),
    }


def _batch(payloads: list[bytes], rng: np.random.Generator) -> tuple[bytes, np.ndarray,
                                                                       np.ndarray]:
    """Payloads laid end to end with random gaps, so message starts fall at any alignment."""
    parts, starts, sizes = [], [], []
    pos = 0
    for p in payloads:
        gap = int(rng.integers(0, 8))
        parts.append(b"\xee" * gap)
        pos += gap
        starts.append(pos + 4)
        sizes.append(len(p) - 4)
        parts.append(p)
        pos += len(p)
    return b"".join(parts), np.asarray(starts), np.asarray(sizes)


# --------------------------------------------------------------------------------------------
# schema text


def test_parse_schema_sections_constants_defaults_and_arrays():
    reg = parse_schema(CUSTOM, CUSTOM_TEXT, "ros2")
    assert reg.root == "wrenchid_test/RotorBank"
    root = reg.get(reg.root)
    names = [f.name for f in root.fields]
    # constants are not fields; a '#' inside a quoted constant is not a comment
    assert names == ["header", "mode", "armed", "temperature_c", "supply", "rotors", "errors",
                     "label", "counter", "nothing", "last"]
    f = {x.name: x for x in root.fields}
    assert (f["supply"].type, f["supply"].array) == ("float32", 3)
    assert (f["rotors"].type, f["rotors"].array, f["rotors"].complex) == (
        "wrenchid_test/RotorState", -1, True)  # bare name resolves in the package
    assert (f["errors"].array, f["errors"].bound) == (-1, 4)
    assert (f["label"].type, f["label"].bound) == ("string", 16)
    assert f["counter"].type == "int64"  # the default value 7 is not part of the type
    assert reg.get("wrenchid_test/Empty").fields == ()


def test_type_names_normalise():
    assert normalize_type("sensor_msgs/msg/Imu") == "sensor_msgs/Imu"
    assert normalize_type("sensor_msgs/Imu") == "sensor_msgs/Imu"


def test_missing_nested_definition_is_a_log_error():
    with pytest.raises(LogError, match=r"f\.mcap: topic /x: .*does not define the nested type "
                                       r"wrenchid_test/Missing"):
        parse_schema("wrenchid_test/msg/X", "int32 a\nMissing m\n", "ros2",
                     where="f.mcap: topic /x")


def test_bad_schema_line_names_the_place():
    with pytest.raises(LogError, match=r"f\.mcap: topic /x: wrenchid_test/Bad line 2"):
        parse_schema("wrenchid_test/msg/Bad", "int32 a\nfloat64\n", "ros2",
                     where="f.mcap: topic /x")


def test_ros1_dialect_header_and_time():
    text = "Header header\ntime t\nduration d\nbyte b\nchar c\n" + "=" * 80 + \
        "\nMSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n"
    reg = parse_schema("pkg/msg/T", text, "ros1")
    root = reg.get(reg.root)
    assert root.fields[0].type == "std_msgs/Header"
    assert [f.name for f in reg.get(root.fields[1].type).fields] == ["secs", "nsecs"]
    assert reg.numpy_code("byte") == "i1" and reg.numpy_code("char") == "u1"


# --------------------------------------------------------------------------------------------
# the general decoder against mcap_ros2


TYPES = ["sensor_msgs/msg/Imu", "nav_msgs/msg/Odometry", "mavros_msgs/msg/ESCStatus",
         "px4_msgs/msg/EscStatus", "actuator_msgs/msg/Actuators"]


def _random_message(name: str, rng: np.random.Generator, i: int) -> dict[str, Any]:
    stamp = {"sec": 1_700_000_000 + i, "nanosec": int(rng.integers(0, 10**9))}
    frame = "f" * int(rng.integers(0, 12))  # strings of varying length in one topic
    if name == "sensor_msgs/msg/Imu":
        return {"header": {"stamp": stamp, "frame_id": frame},
                "orientation": dict(zip("xyzw", rng.normal(size=4).tolist(), strict=True)),
                "orientation_covariance": rng.normal(size=9).tolist(),
                "angular_velocity": dict(zip("xyz", rng.normal(size=3).tolist(), strict=True)),
                "angular_velocity_covariance": rng.normal(size=9).tolist(),
                "linear_acceleration": dict(zip("xyz", rng.normal(size=3).tolist(), strict=True)),
                "linear_acceleration_covariance": rng.normal(size=9).tolist()}
    if name == "nav_msgs/msg/Odometry":
        pose = {"position": dict(zip("xyz", rng.normal(size=3).tolist(), strict=True)),
                "orientation": dict(zip("xyzw", rng.normal(size=4).tolist(), strict=True))}
        twist = {"linear": dict(zip("xyz", rng.normal(size=3).tolist(), strict=True)),
                 "angular": dict(zip("xyz", rng.normal(size=3).tolist(), strict=True))}
        return {"header": {"stamp": stamp, "frame_id": frame},
                "child_frame_id": "c" * int(rng.integers(0, 9)),
                "pose": {"pose": pose, "covariance": rng.normal(size=36).tolist()},
                "twist": {"twist": twist, "covariance": rng.normal(size=36).tolist()}}
    if name == "mavros_msgs/msg/ESCStatus":
        return {"header": {"stamp": stamp, "frame_id": frame},
                "esc_status": [{"header": {"stamp": stamp,
                                           "frame_id": "e" * int(rng.integers(0, 3))},
                                "rpm": int(rng.integers(0, 20000)),
                                "voltage": float(np.float32(rng.normal())),
                                "current": float(np.float32(rng.normal()))}
                               for _ in range(int(rng.integers(0, 5)))]}
    if name == "px4_msgs/msg/EscStatus":
        return {"timestamp": int(rng.integers(0, 2**40)), "counter": i % 60000,
                "esc_count": 4, "esc": [{"timestamp": i, "esc_rpm": int(rng.integers(0, 9999)),
                                         "esc_voltage": float(np.float32(rng.normal())),
                                         "esc_current": float(np.float32(rng.normal())),
                                         "failures": int(rng.integers(0, 100))}
                                        for _ in range(8)]}
    return {"header": {"stamp": stamp, "frame_id": frame},
            "position": rng.normal(size=int(rng.integers(0, 3))).tolist(),
            "velocity": rng.normal(size=int(rng.integers(0, 7))).tolist(),
            "normalized": rng.normal(size=int(rng.integers(0, 2))).tolist()}


@pytest.mark.parametrize("name", [*TYPES, CUSTOM])
def test_general_decoder_matches_mcap_ros2(name, rng):
    text = CUSTOM_TEXT if name == CUSTOM else schema_text(name)
    enc = serialize_dynamic(name, text)[name]
    ref = generate_dynamic(name, text)[name]
    dec = MessageDecoder(parse_schema(name, text, "ros2"), "cdr")
    for i in range(40):
        msg = _custom_message(rng, i) if name == CUSTOM else _random_message(name, rng, i)
        data = enc(msg)
        ours = _plain(dec.decode(data, 4))
        theirs = _plain(ref(data))
        if name == CUSTOM:
            theirs.pop("nothing")  # mcap_ros2 returns an empty object; we return {}
            ours.pop("nothing")
        assert ours == theirs


def test_general_decoder_reports_a_short_message():
    name = "sensor_msgs/msg/Imu"
    text = schema_text(name)
    data = serialize_dynamic(name, text)[name]({"header": {"frame_id": "imu"}})
    dec = MessageDecoder(parse_schema(name, text, "ros2"), "cdr")
    with pytest.raises(LogError, match="shorter than its type needs"):
        dec.decode(data[:-9], 4)


# --------------------------------------------------------------------------------------------
# the bulk decoder against mcap_ros2, selector by selector

SELECTORS = {
    "sensor_msgs/msg/Imu": [("header", "stamp", "sec"), ("header", "stamp", "nanosec"),
                            ("orientation",), ("orientation_covariance", 0),
                            ("angular_velocity",), ("linear_acceleration", "z"),
                            ("linear_acceleration_covariance",)],
    "nav_msgs/msg/Odometry": [("pose", "pose", "position"), ("pose", "pose", "orientation"),
                              ("twist", "twist", "linear"), ("twist", "covariance", 35)],
    "mavros_msgs/msg/ESCStatus": [("esc_status", "rpm"), ("esc_status", "current"),
                                  ("esc_status", 1, "voltage"), ("header", "stamp")],
    "px4_msgs/msg/EscStatus": [("esc", "esc_rpm"), ("esc", 3, "esc_current"), ("esc_count",),
                               ("timestamp",)],
    "actuator_msgs/msg/Actuators": [("velocity",), ("velocity", 2), ("position",),
                                    ("normalized",)],
    CUSTOM: [("header", "stamp", "sec"), ("mode",), ("armed",), ("temperature_c",), ("supply",),
             ("rotors", "rpm"), ("rotors", "thrust_torque"), ("rotors", "raw"), ("errors",),
             ("counter",), ("last",), ("rotors", 0, "current")],
}


def _reference_columns(ref_msgs: list[Any], sels: list[tuple]) -> list[list[list[float]]]:
    return [[extract(_plain(m), sel) for m in ref_msgs] for sel in sels]


@pytest.mark.parametrize("name", [*TYPES, CUSTOM])
def test_bulk_decoder_matches_mcap_ros2(name, rng):
    text = CUSTOM_TEXT if name == CUSTOM else schema_text(name)
    enc = serialize_dynamic(name, text)[name]
    ref = generate_dynamic(name, text)[name]
    payloads = [enc(_custom_message(rng, i) if name == CUSTOM else _random_message(name, rng, i))
                for i in range(300)]
    buf, starts, sizes = _batch(payloads, rng)
    sels = SELECTORS[name]
    batch = BulkDecoder(parse_schema(name, text, "ros2"), "cdr", sels).decode(buf, starts, sizes)
    assert batch.failed == 0 and batch.fallback == 0
    np.testing.assert_array_equal(batch.rows, np.arange(len(payloads)))
    expected = _reference_columns([ref(p) for p in payloads], sels)
    for col, exp in zip(batch.columns, expected, strict=True):
        width = max(len(e) for e in exp)
        assert col.shape == (len(payloads), width)
        for row, e in zip(col.astype(np.float64), exp, strict=True):
            np.testing.assert_array_equal(row[:len(e)], e)  # exact: same bits
            assert np.isnan(row[len(e):]).all()  # fewer elements: NaN


def test_bulk_decoder_one_layout_per_frame_id_length_and_native_dtypes(rng):
    name = "sensor_msgs/msg/Imu"
    text = schema_text(name)
    enc = serialize_dynamic(name, text)[name]
    payloads = [enc(_random_message(name, rng, i) | {"header": {"frame_id": "imu_link"}})
                for i in range(50)]
    buf, starts, sizes = _batch(payloads, rng)
    batch = BulkDecoder(parse_schema(name, text, "ros2"), "cdr",
                        [("header", "stamp", "nanosec"), ("angular_velocity",)]).decode(
        buf, starts, sizes)
    assert batch.columns[0].dtype == np.uint32 and batch.columns[1].dtype == np.float64


def test_bulk_decoder_accepts_trailing_cdr_padding_and_falls_back_on_odd_sizes(rng):
    name = "sensor_msgs/msg/Imu"
    text = schema_text(name)
    enc = serialize_dynamic(name, text)[name]
    payloads = [enc(_random_message(name, rng, i)) for i in range(20)]
    # DDS pads serialised messages to 4 bytes; a 3-byte pad is still the same layout
    payloads[3] = payloads[3] + b"\x00\x00\x00"
    # 12 extra bytes do not fit the layout: decoded one by one, with the same values
    payloads[7] = payloads[7] + b"\x00" * 12
    # cut short: cannot be decoded at all
    payloads[11] = payloads[11][:60]
    buf, starts, sizes = _batch(payloads, rng)
    sels = [("linear_acceleration",)]
    batch = BulkDecoder(parse_schema(name, text, "ros2"), "cdr", sels).decode(buf, starts, sizes)
    assert batch.failed == 1 and batch.fallback == 1
    keep = [i for i in range(20) if i != 11]
    np.testing.assert_array_equal(batch.rows, keep)
    ref = generate_dynamic(name, text)[name]
    for row, i in zip(batch.columns[0], keep, strict=True):
        la = ref(payloads[i]).linear_acceleration
        np.testing.assert_array_equal(row, [la.x, la.y, la.z])


def test_big_endian_cdr():
    # geometry_msgs/Vector3Stamped written by hand in big-endian CDR (encapsulation 00 00)
    text = "std_msgs/Header header\ngeometry_msgs/Vector3 vector\n" + "=" * 80 + \
        "\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n" + \
        "=" * 80 + "\nMSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
    reg = parse_schema("geometry_msgs/msg/Vector3Stamped", text, "ros2")
    body = struct.pack(">iI", -5, 7) + struct.pack(">I", 3) + b"ab\x00"
    body += b"\x00" * (-len(body) % 8) + struct.pack(">ddd", 1.5, -2.25, 1e300)
    data = b"\x00\x00\x00\x00" + body
    msg = MessageDecoder(reg, "cdr", big_endian=True).decode(data, 4)
    assert msg["header"] == {"stamp": {"sec": -5, "nanosec": 7}, "frame_id": "ab"}
    assert msg["vector"] == {"x": 1.5, "y": -2.25, "z": 1e300}
    buf = b"\x01" * 3 + data * 2
    batch = BulkDecoder(reg, "cdr", [("vector",), ("header", "stamp", "sec")],
                        big_endian=True).decode(buf, np.array([7, 7 + len(data)]),
                                                np.array([len(body)] * 2))
    np.testing.assert_array_equal(batch.columns[0], [[1.5, -2.25, 1e300]] * 2)
    np.testing.assert_array_equal(batch.columns[1], [[-5], [-5]])


# --------------------------------------------------------------------------------------------
# ROS 1 wire format against rosbags


def test_ros1_decoders_match_rosbags(rng):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    store.register(get_types_from_msg(
        "Header header\nfloat64[] angles\nfloat64[] angular_velocities\nfloat64[] normalized\n",
        "mav_msgs/msg/Actuators"))
    name = "mav_msgs/msg/Actuators"
    text, _ = store.generate_msgdef(name, ros_version=1)
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    Act = store.types[name]
    payloads, refs = [], []
    for i in range(200):
        w = rng.normal(size=int(rng.integers(0, 6)))
        m = Act(header=Header(seq=i, stamp=Time(sec=100 + i, nanosec=i * 1000),
                              frame_id="m" * int(rng.integers(0, 4))),
                angles=np.empty(0), angular_velocities=w, normalized=rng.normal(size=1))
        payloads.append(bytes(store.serialize_ros1(m, name)))
        refs.append(m)
    reg = parse_schema(name, text, "ros1")
    gen = MessageDecoder(reg, "ros1")
    sizes = np.array([len(p) for p in payloads])
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    sels = [("header", "seq"), ("header", "stamp", "secs"), ("header", "stamp", "nsecs"),
            ("angular_velocities",), ("normalized", 0)]
    batch = BulkDecoder(reg, "ros1", sels).decode(b"".join(payloads), starts, sizes)
    assert batch.failed == 0 and batch.fallback == 0
    for i, m in enumerate(refs):
        d = gen.decode(payloads[i])
        assert d["header"]["frame_id"] == m.header.frame_id
        np.testing.assert_array_equal(d["angular_velocities"], m.angular_velocities)
        assert batch.columns[0][i, 0] == m.header.seq
        assert batch.columns[1][i, 0] == m.header.stamp.sec
        assert batch.columns[2][i, 0] == m.header.stamp.nanosec
        w = batch.columns[3][i]
        np.testing.assert_array_equal(w[:len(m.angular_velocities)], m.angular_velocities)
        assert np.isnan(w[len(m.angular_velocities):]).all()
        assert batch.columns[4][i, 0] == m.normalized[0]


# --------------------------------------------------------------------------------------------
# selectors


def test_selectors_are_checked_against_the_type():
    reg = parse_schema("sensor_msgs/msg/Imu", schema_text("sensor_msgs/msg/Imu"), "ros2")
    assert resolve_selector(reg, ("orientation",)).type == "geometry_msgs/Quaternion"
    assert resolve_selector(reg, ("orientation_covariance", 8)).array is False
    with pytest.raises(LogError, match=r"angular_velocity\.w does not exist: geometry_msgs/"
                                       r"Vector3 has fields x \(float64\), y"):
        resolve_selector(reg, ("angular_velocity", "w"), where="f.mcap: /imu")
    with pytest.raises(LogError, match="does not exist: sensor_msgs/Imu has fields header"):
        resolve_selector(reg, ("accel",))
    with pytest.raises(LogError, match="index 9 is out of range"):
        resolve_selector(reg, ("orientation_covariance", 9))
    with pytest.raises(LogError, match="is a string"):
        resolve_selector(reg, ("header", "frame_id"))
