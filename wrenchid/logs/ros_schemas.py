"""ROS 2 message definitions of the types wrenchid maps to streams, for writing logs.

Readers never need these (every MCAP and bag carries its own definitions); writers do: the
benchmark and the tests write real MCAP files with ``mcap_ros2.writer`` (a test dependency) and
ROS 2 bags with ``rosbags``, and both need the concatenated definition text that ``ros2 bag
record`` embeds (the top-level ``.msg`` text, then each nested type after a line of ``=`` and
``MSG: pkg/Type``). :func:`schema_text` builds that text from the definitions below.

The px4_msgs definitions follow PX4 v1.14/v1.15; constants are kept where they document a field.
"""

from __future__ import annotations

import re

from wrenchid.logs.wire.msgdef import normalize_type

__all__ = ["DEFINITIONS", "schema_text"]

DEFINITIONS: dict[str, str] = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    "geometry_msgs/Pose": "Point position\nQuaternion orientation\n",
    "geometry_msgs/PoseStamped": "std_msgs/Header header\nPose pose\n",
    "geometry_msgs/PoseWithCovariance": "Pose pose\nfloat64[36] covariance\n",
    "geometry_msgs/PoseWithCovarianceStamped": "std_msgs/Header header\nPoseWithCovariance pose\n",
    "geometry_msgs/Twist": "Vector3 linear\nVector3 angular\n",
    "geometry_msgs/TwistWithCovariance": "Twist twist\nfloat64[36] covariance\n",
    "geometry_msgs/TwistStamped": "std_msgs/Header header\nTwist twist\n",
    "geometry_msgs/Wrench": "Vector3 force\nVector3 torque\n",
    "geometry_msgs/WrenchStamped": "std_msgs/Header header\nWrench wrench\n",
    "geometry_msgs/Transform": "Vector3 translation\nQuaternion rotation\n",
    "geometry_msgs/TransformStamped": (
        "std_msgs/Header header\nstring child_frame_id\nTransform transform\n"
    ),
    "nav_msgs/Odometry": (
        "std_msgs/Header header\nstring child_frame_id\n"
        "geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n"
    ),
    "sensor_msgs/Imu": (
        "std_msgs/Header header\n"
        "geometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\n"
        "geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n"
        "geometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n"
    ),
    "mav_msgs/Actuators": (
        "std_msgs/Header header\n"
        "float64[] angles                # rad\n"
        "float64[] angular_velocities    # rad/s\n"
        "float64[] normalized            # [-1, 1]\n"
    ),
    "actuator_msgs/Actuators": (
        "std_msgs/Header header\n"
        "float64[] position    # rad or m\n"
        "float64[] velocity    # rad/s or m/s\n"
        "float64[] normalized  # [-1, 1]\n"
    ),
    "mavros_msgs/ESCStatusItem": (
        "std_msgs/Header header\nint32 rpm\nfloat32 voltage\nfloat32 current\n"
    ),
    "mavros_msgs/ESCStatus": "std_msgs/Header header\nmavros_msgs/ESCStatusItem[] esc_status\n",
    "mavros_msgs/ESCTelemetryItem": (
        "std_msgs/Header header\nfloat32 temperature\nfloat32 voltage\nfloat32 current\n"
        "float32 totalcurrent\nint32 rpm\nuint16 count\nuint16 connection_error_count\n"
    ),
    "mavros_msgs/ESCTelemetry": (
        "std_msgs/Header header\nmavros_msgs/ESCTelemetryItem[] esc_telemetry\n"
    ),
    "px4_msgs/SensorCombined": (
        "uint64 timestamp\n"
        "int32 RELATIVE_TIMESTAMP_INVALID = 2147483647\n"
        "float32[3] gyro_rad                     # rad/s, FRD\n"
        "uint32 gyro_integral_dt\n"
        "int32 accelerometer_timestamp_relative\n"
        "float32[3] accelerometer_m_s2           # m/s^2, FRD\n"
        "uint32 accelerometer_integral_dt\n"
        "uint8 CLIPPING_X = 1\nuint8 CLIPPING_Y = 2\nuint8 CLIPPING_Z = 4\n"
        "uint8 accelerometer_clipping\nuint8 gyro_clipping\n"
        "uint8 accel_calibration_count\nuint8 gyro_calibration_count\n"
    ),
    "px4_msgs/VehicleAttitude": (
        "uint64 timestamp\nuint64 timestamp_sample\n"
        "float32[4] q              # FRD to NED, (w, x, y, z)\n"
        "float32[4] delta_q_reset\nuint8 quat_reset_counter\n"
    ),
    "px4_msgs/VehicleOdometry": (
        "uint64 timestamp\nuint64 timestamp_sample\n"
        "uint8 POSE_FRAME_UNKNOWN = 0\nuint8 POSE_FRAME_NED = 1\nuint8 POSE_FRAME_FRD = 2\n"
        "uint8 pose_frame\nfloat32[3] position\nfloat32[4] q\n"
        "uint8 VELOCITY_FRAME_UNKNOWN = 0\nuint8 VELOCITY_FRAME_NED = 1\n"
        "uint8 VELOCITY_FRAME_FRD = 2\nuint8 VELOCITY_FRAME_BODY_FRD = 3\n"
        "uint8 velocity_frame\nfloat32[3] velocity\nfloat32[3] angular_velocity\n"
        "float32[3] position_variance\nfloat32[3] orientation_variance\n"
        "float32[3] velocity_variance\nuint8 reset_counter\nint8 quality\n"
    ),
    "px4_msgs/VehicleLocalPosition": (
        "uint64 timestamp\nuint64 timestamp_sample\n"
        "bool xy_valid\nbool z_valid\nbool v_xy_valid\nbool v_z_valid\n"
        "float32 x\nfloat32 y\nfloat32 z\n"
        "float32[2] delta_xy\nuint8 xy_reset_counter\nfloat32 delta_z\nuint8 z_reset_counter\n"
        "float32 vx\nfloat32 vy\nfloat32 vz\nfloat32 z_deriv\n"
        "float32[2] delta_vxy\nuint8 vxy_reset_counter\nfloat32 delta_vz\n"
        "uint8 vz_reset_counter\nfloat32 ax\nfloat32 ay\nfloat32 az\nfloat32 heading\n"
    ),
    "px4_msgs/EscReport": (
        "uint64 timestamp\nuint32 esc_errorcount\nint32 esc_rpm\nfloat32 esc_voltage\n"
        "float32 esc_current\nfloat32 esc_temperature\nuint8 esc_address\nuint8 esc_cmdcount\n"
        "uint8 esc_state\nuint8 actuator_function\nuint16 failures\nint8 esc_power\n"
    ),
    "px4_msgs/EscStatus": (
        "uint64 timestamp\nuint8 CONNECTED_ESC_MAX = 8\nuint16 counter\nuint8 esc_count\n"
        "uint8 esc_connectiontype\nuint8 esc_online_flags\nuint8 esc_armed_flags\n"
        "EscReport[8] esc\n"
    ),
    "px4_msgs/ActuatorMotors": (
        "uint64 timestamp\nuint64 timestamp_sample\nuint8 NUM_CONTROLS = 12\n"
        "uint16 reversible_flags\nfloat32[12] control   # [-1, 1], NaN when unused\n"
    ),
}
"""``pkg/Type`` -> the type's ``.msg`` text (ROS 2)."""

_PRIMS = {
    "bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
    "uint64", "float32", "float64", "string", "wstring",
}


def _deps(name: str) -> list[str]:
    pkg = name.split("/")[0]
    out = []
    for line in DEFINITIONS[name].splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        typ, rest = line.split(None, 1)
        if "=" in rest.split(None, 1)[0] or re.match(r"^\w+\s*=", rest):
            continue
        base = re.sub(r"(<=\d+)?(\[.*\])?$", "", typ)
        if base in _PRIMS:
            continue
        out.append(normalize_type(base) if "/" in base else f"{pkg}/{base}")
    return out


def schema_text(msgtype: str) -> str:
    """The concatenated ROS 2 definition of ``msgtype`` (``pkg/msg/Type`` or ``pkg/Type``).

    Raises:
        KeyError: a type not in :data:`DEFINITIONS`.
    """
    root = normalize_type(msgtype)
    order: list[str] = []
    todo = list(_deps(root))
    while todo:
        t = todo.pop(0)
        if t in order or t == root:
            continue
        order.append(t)
        todo.extend(_deps(t))
    parts = [DEFINITIONS[root]]
    for t in order:
        pkg, name = t.split("/")
        parts.append("=" * 80 + f"\nMSG: {pkg}/{name}\n" + DEFINITIONS[t])
    return "".join(parts)
