"""Message type -> stream rules: frame conversions checked against physics, priorities, stamps.

The conversions are checked against what a vehicle physically does (a heading, gravity on a
resting IMU, a velocity), and against wrenchid.frames, which the fast paths here must equal.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from wrenchid.frames import (
    GRAVITY,
    body_flu_to_frd,
    quat_rotate,
    quat_to_euler,
    quat_to_matrix,
    world_enu_to_ned,
    world_quat_ros_to_ned,
)
from wrenchid.logs.ros_messages import (
    choose_stamps,
    converts,
    field_rule,
    rules_for,
    stamp_fields,
    stamps_from_columns,
)
from wrenchid.logs.ros_schemas import schema_text
from wrenchid.logs.wire.msgdef import parse_schema
from wrenchid.logs.wire.selectors import Resolved


def rule(msgtype: str, stream: str, topic: str = "/x"):
    found = [r for r in rules_for(msgtype, topic) if r.stream == stream]
    assert found, f"{msgtype} on {topic} gives no {stream}"
    return max(found, key=lambda r: r.priority)


def quat_z(angle: float) -> np.ndarray:
    """ROS (x, y, z, w) for a rotation by ``angle`` about +z."""
    return np.array([[0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)]])


def ro(a: np.ndarray) -> np.ndarray:
    """A read-only view: a column shared with another rule, which a build must not modify."""
    v = a.view()
    v.flags.writeable = False
    return v


def random_unit_quats(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1)[:, None]


# --------------------------------------------------------------------------------------------
# orientation


def test_heading_north_and_north_east():
    att = rule("geometry_msgs/msg/PoseStamped", "attitude")
    # ENU yaw is counter-clockwise from east: facing north is +90 deg, north-east +45 deg
    north = att.build([quat_z(math.pi / 2)], True)
    np.testing.assert_allclose(north, [[1.0, 0.0, 0.0, 0.0]], atol=1e-15)  # NED: yaw 0
    ne = att.build([quat_z(math.pi / 4)], True)
    # NED yaw is clockwise from north: north-east is +45 deg
    np.testing.assert_allclose(ne, [[math.cos(math.pi / 8), 0, 0, math.sin(math.pi / 8)]],
                               atol=1e-15)
    # physics: the body's forward axis points north-east, level
    fwd = quat_rotate(ne, [1.0, 0.0, 0.0])
    np.testing.assert_allclose(fwd, [[math.sqrt(0.5), math.sqrt(0.5), 0.0]], atol=1e-15)
    # and its right wing points south-east, its belly down
    np.testing.assert_allclose(quat_rotate(ne, [0.0, 1.0, 0.0]),
                               [[-math.sqrt(0.5), math.sqrt(0.5), 0.0]], atol=1e-15)
    np.testing.assert_allclose(quat_rotate(ne, [0.0, 0.0, 1.0]), [[0.0, 0.0, 1.0]], atol=1e-15)


def test_nose_up_is_positive_pitch_in_frd():
    att = rule("geometry_msgs/msg/PoseStamped", "attitude")
    # nose up by 10 deg in FLU is a rotation by -10 deg about the left (+y) axis
    a = math.radians(-10)
    q = np.array([[0.0, math.sin(a / 2), 0.0, math.cos(a / 2)]])
    rpy = quat_to_euler(att.build([q], True))[0]
    np.testing.assert_allclose(rpy, [0.0, math.radians(10), math.radians(90)], atol=1e-12)


def test_fast_quaternion_conversion_equals_frames(rng):
    q = random_unit_quats(rng, 150_000)  # more than one slab
    expected = world_quat_ros_to_ned(q[:, [3, 0, 1, 2]])
    att = rule("geometry_msgs/msg/PoseStamped", "attitude")
    shared = q.view()
    shared.flags.writeable = False  # a shared column: converted into a new array
    out = att.build([shared], True)
    np.testing.assert_allclose(out, expected, atol=1e-15)
    assert (out[:, 0] >= 0).all()
    # a column handed over is converted in place
    mine = q.copy()
    out = att.build([mine], True)
    assert out is mine
    np.testing.assert_allclose(out, expected, atol=1e-15)


def test_invalid_orientations_become_nan():
    att = rule("geometry_msgs/msg/PoseStamped", "attitude")
    q = np.array([[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 2.0]])
    out = att.build([q], True)
    assert np.isnan(out[0]).all() and np.isfinite(out[1]).all() and np.isnan(out[2]).all()


# --------------------------------------------------------------------------------------------
# the IMU


def test_gravity_on_an_upright_imu_is_minus_g_in_frd():
    imu = rule("sensor_msgs/msg/Imu", "imu")
    # at rest and level an IMU measures the reaction to gravity: +g up, i.e. +z in FLU
    out = imu.build([np.array([[0.0, 0.0, GRAVITY]]), np.zeros((1, 3))], True)
    np.testing.assert_array_equal(out, [[0.0, 0.0, -GRAVITY, 0.0, 0.0, 0.0]])


def test_resting_imu_in_any_attitude_measures_the_reaction_to_gravity(rng):
    n = 200
    q_enu = random_unit_quats(rng, n)
    r_enu = quat_to_matrix(q_enu[:, [3, 0, 1, 2]])
    # specific force of a body at rest: the world vector (0, 0, +g) ENU seen from the body
    f_flu = np.einsum("nji,j->ni", r_enu, [0.0, 0.0, GRAVITY])
    imu = rule("sensor_msgs/msg/Imu", "imu").build([f_flu, np.zeros((n, 3))], True)
    att = rule("sensor_msgs/msg/Imu", "attitude").build([q_enu, np.zeros((n, 1))], True)
    # in NED the same force points up, -z, whatever the attitude
    np.testing.assert_allclose(quat_rotate(att, imu[:, :3]), np.tile([0, 0, -GRAVITY], (n, 1)),
                               atol=1e-12)


def test_a_yaw_rate_to_the_left_is_negative_in_frd():
    imu = rule("sensor_msgs/msg/Imu", "imu")
    # turning left (counter-clockwise seen from above) is +z rate in FLU, -z in FRD
    out = imu.build([np.zeros((1, 3)), np.array([[0.0, 0.0, 0.5]])], True)
    np.testing.assert_array_equal(out[0, 3:], [0.0, -0.0, -0.5])


def test_imu_without_orientation_gives_no_attitude():
    att = rule("sensor_msgs/msg/Imu", "attitude")
    q = np.tile([0.0, 0.0, 0.0, 1.0], (5, 1))
    assert not att.usable([q, np.full((5, 1), -1.0)])  # REP-145: cov[0] == -1
    assert not att.usable([np.zeros((5, 4)), np.zeros((5, 1))])  # zeros: no orientation either
    assert att.usable([q, np.zeros((5, 1))])
    out = att.build([q, np.array([[0.0], [-1.0], [0.0], [0.0], [0.0]])], False)
    assert np.isnan(out[1]).all() and np.isfinite(out[[0, 2, 3, 4]]).all()


# --------------------------------------------------------------------------------------------
# positions and velocities


def test_world_vectors_enu_to_ned(rng):
    pos = rule("geometry_msgs/msg/PoseStamped", "position")
    p = rng.normal(size=(50, 3))
    np.testing.assert_array_equal(pos.build([ro(p)], True), world_enu_to_ned(p))
    np.testing.assert_array_equal(pos.build([ro(p)], False), p)
    # 3 m east, 1 m north, 2 m up is (1, 3, -2) in NED
    np.testing.assert_array_equal(pos.build([np.array([[3.0, 1.0, 2.0]])], True), [[1, 3, -2]])


def test_odometry_twist_is_in_the_body_frame(rng):
    vel = rule("nav_msgs/msg/Odometry", "velocity")
    # heading east (ENU yaw 0), moving forward: east in NED is +y
    v = vel.build([np.array([[1.0, 0.0, 0.0]]), quat_z(0.0)], True)
    np.testing.assert_allclose(v, [[0.0, 1.0, 0.0]], atol=1e-15)
    # heading west, sliding to its left (south) at 1 m/s
    v = vel.build([np.array([[0.0, 1.0, 0.0]]), quat_z(math.pi)], True)
    np.testing.assert_allclose(v, [[-1.0, 0.0, 0.0]], atol=1e-15)
    # random attitudes: the world velocity is R_enu v_flu, then ENU -> NED
    q = random_unit_quats(rng, 100)
    v_flu = rng.normal(size=(100, 3))
    expected = world_enu_to_ned(quat_rotate(q[:, [3, 0, 1, 2]], v_flu))
    np.testing.assert_allclose(vel.build([v_flu, q], True), expected, atol=1e-12)


def test_px4_odometry_velocity_frames():
    vel = rule("px4_msgs/msg/VehicleOdometry", "velocity")
    yaw = math.pi / 2  # facing east
    q = np.array([[math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]] * 3)  # (w, x, y, z)
    v = np.array([[1.0, 0.0, 0.0]] * 3)
    frame = np.array([[1], [3], [2]])  # NED, BODY_FRD, FRD (heading-aligned world)
    out = vel.build([v, frame, q], False)
    np.testing.assert_allclose(out, [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0]],
                               atol=1e-15)


def test_command_wrench_is_a_body_wrench():
    cmd = rule("geometry_msgs/msg/WrenchStamped", "wrench_command", "/command/wrench")
    f, m = np.array([[1.0, 2.0, 3.0]]), np.array([[4.0, 5.0, 6.0]])
    np.testing.assert_array_equal(cmd.build([ro(f), ro(m)], True),
                                  np.hstack([body_flu_to_frd(f), body_flu_to_frd(m)]))


# --------------------------------------------------------------------------------------------
# which topic gives which stream


def test_topic_names_adjust_priorities():
    assert rule("geometry_msgs/msg/PoseStamped", "attitude", "/vicon/quad/pose").priority > \
        rule("px4_msgs/msg/VehicleAttitude", "attitude").priority > \
        rule("geometry_msgs/msg/PoseStamped", "attitude", "/mavros/local_position/pose").priority \
        > rule("nav_msgs/msg/Odometry", "attitude", "/odom").priority \
        > rule("sensor_msgs/msg/Imu", "attitude", "/mavros/imu/data").priority
    assert rule("sensor_msgs/msg/Imu", "imu", "/mavros/imu/data_raw").priority > \
        rule("sensor_msgs/msg/Imu", "imu", "/mavros/imu/data").priority
    assert rule("px4_msgs/msg/SensorCombined", "imu").priority > \
        rule("sensor_msgs/msg/Imu", "imu", "/imu/data_raw").priority
    # a pose setpoint is not where the vehicle is
    assert rules_for("geometry_msgs/msg/PoseStamped", "/mavros/setpoint_position/local") == []
    # measured and commanded rotor speeds
    assert {r.stream for r in rules_for("mav_msgs/msg/Actuators", "/quad/motor_speed")} == \
        {"rotor_speed"}
    assert {r.stream for r in rules_for("mav_msgs/msg/Actuators", "/quad/command/motor_speed")} \
        == {"actuator_command"}
    assert {r.stream for r in rules_for("geometry_msgs/msg/WrenchStamped", "/ft/wrench")} == \
        {"ft_wrench"}
    assert rules_for("std_msgs/msg/String", "/chatter") == []


def test_frames_by_type():
    assert converts("sensor_msgs/msg/Imu", "auto")
    assert not converts("px4_msgs/msg/SensorCombined", "auto")
    assert converts("px4_msgs/msg/SensorCombined", "ros")
    assert not converts("sensor_msgs/msg/Imu", "ned")


def test_field_rules_pick_units_and_conversions():
    assert field_rule("rotor_speed", ("esc", "esc_rpm"), None, True).unit == "rpm"
    assert field_rule("rotor_speed", ("esc", "erpm"), None, True).unit == "erpm"
    assert field_rule("rotor_speed", ("velocity",), None, True).unit == "rad/s"
    quat = Resolved("geometry_msgs/Quaternion", True, False)
    att = field_rule("attitude", ("pose", "orientation"), quat, True)
    np.testing.assert_allclose(att.build([quat_z(math.pi / 2)], True), [[1, 0, 0, 0]], atol=1e-15)
    raw = field_rule("battery", ("voltage",), None, False)
    assert raw.build([np.array([[12.5]])], True).tolist() == [[12.5]]


# --------------------------------------------------------------------------------------------
# stamps


def test_stamp_fields_per_dialect():
    reg2 = parse_schema("sensor_msgs/msg/Imu", schema_text("sensor_msgs/msg/Imu"), "ros2")
    assert stamp_fields("sensor_msgs/msg/Imu", reg2) == (
        (("header", "stamp", "sec"), ("header", "stamp", "nanosec")), "header")
    ros1 = "Header header\nfloat64 x\n" + "=" * 80 + \
        "\nMSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n"
    reg1 = parse_schema("pkg/msg/T", ros1, "ros1")
    assert stamp_fields("pkg/msg/T", reg1) == (
        (("header", "stamp", "secs"), ("header", "stamp", "nsecs")), "header")
    px4 = parse_schema("px4_msgs/msg/VehicleAttitude",
                       schema_text("px4_msgs/msg/VehicleAttitude"), "ros2")
    assert stamp_fields("px4_msgs/msg/VehicleAttitude", px4) == ((("timestamp_sample",),), "px4")
    odom = parse_schema("px4_msgs/msg/SensorCombined",
                        schema_text("px4_msgs/msg/SensorCombined"), "ros2")
    assert stamp_fields("px4_msgs/msg/SensorCombined", odom) == ((("timestamp",),), "px4")
    t = stamps_from_columns([np.array([[5]], dtype=np.int32), np.array([[7]], dtype=np.uint32)],
                            "header")
    assert t.tolist() == [5_000_000_007]
    assert stamps_from_columns([np.array([[12]], dtype=np.uint64)], "px4").tolist() == [12_000]


def test_header_stamps_used_when_sane():
    log = 10**18 + np.arange(1000) * 1_000_000
    header = log - 300_000  # 0.3 ms transport delay
    c = choose_stamps("/imu", header, log, "header")
    assert c.source == "header" and c.issue is None
    np.testing.assert_array_equal(c.t_ns, header)


@pytest.mark.parametrize(("change", "why"), [
    (lambda h: h - 3 * 10**9, "header stamps are -3 s from the log time"),
    (lambda h: np.where(np.arange(h.size) == 5, 0, h), "1 header stamps are zero"),
    (lambda h: h[::-1].copy(), "999 of 1000 header stamps go backwards"),
    (lambda h: np.where(np.arange(h.size) == 500, h - 2 * 10**9, h),
     "header stamps jump back by 2 s"),
])
def test_header_stamps_rejected(change, why):
    log = 10**18 + np.arange(1000) * 1_000_000
    c = choose_stamps("/imu", change(log.copy()), log, "header")
    assert c.source == "log"
    np.testing.assert_array_equal(c.t_ns, log)
    assert c.issue is not None and c.issue.message == f"/imu: {why}; using the log time"


def test_px4_boot_time_is_expected_to_be_rejected_silently():
    log = 10**18 + np.arange(100) * 1_000_000
    c = choose_stamps("/fmu/out/sensor_combined", 5 * 10**9 + np.arange(100) * 1_000_000, log,
                      "px4")
    assert c.source == "log" and c.issue is None


def test_topic_table_rate_and_gaps_equal_the_recording_helpers(rng):
    from wrenchid.logs.ros_topics import _rate_and_gaps
    from wrenchid.recording import count_gaps, median_rate

    for t in (np.cumsum(rng.integers(0, 3, 1000)) * 1_000_000,  # duplicates and gaps
              np.cumsum(rng.exponential(1.0, 5000)).astype(np.int64) * 1000,
              np.array([5]), np.array([5, 5, 5]), np.array([1, 2]), np.arange(3) * 10):
        t = np.sort(np.asarray(t, dtype=np.int64))
        assert _rate_and_gaps(np.diff(t)) == (median_rate(t), count_gaps(t))
