"""The CDR readers give what rclpy's full deserialization gives, field for field."""

import math
import struct

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseWithCovarianceStamped, TransformStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState, LaserScan
from tf2_msgs.msg import TFMessage

from palm_common import cdr

RNG = np.random.default_rng(7)
FRAMES = ["", "odom", "base_link", "left_palm_link"]  # string lengths shift every later field


def stamp() -> Time:
    return Time(sec=int(RNG.integers(0, 10_000)), nanosec=int(RNG.integers(0, 1_000_000_000)))


def seconds(t: Time) -> float:
    return t.sec + t.nanosec * 1e-9


@pytest.mark.parametrize("frame", FRAMES)
def test_odometry(frame):
    m = Odometry(child_frame_id=frame + "_child")
    m.header.stamp, m.header.frame_id = stamp(), frame
    p, q = m.pose.pose.position, m.pose.pose.orientation
    p.x, p.y, p.z, q.x, q.y, q.z, q.w = RNG.normal(size=7).tolist()
    m.pose.covariance = RNG.normal(size=36).tolist()
    m.twist.twist.linear.x, m.twist.twist.angular.z = RNG.normal(size=2).tolist()
    t, pose, v, w = cdr.odometry(serialize_message(m))
    assert t == seconds(m.header.stamp)
    assert pose == (p.x, p.y, p.z, q.x, q.y, q.z, q.w)
    assert (v, w) == (m.twist.twist.linear.x, m.twist.twist.angular.z)


@pytest.mark.parametrize("frame", FRAMES)
def test_wrench_and_pose_with_covariance(frame):
    m = WrenchStamped()
    m.header.stamp, m.header.frame_id = stamp(), frame
    f, tq = m.wrench.force, m.wrench.torque
    f.x, f.y, f.z, tq.x, tq.y, tq.z = RNG.normal(size=6).tolist()
    assert cdr.wrench_stamped(serialize_message(m)) == (
        seconds(m.header.stamp),
        (f.x, f.y, f.z, tq.x, tq.y, tq.z),
    )
    d = PoseWithCovarianceStamped()
    d.header.stamp, d.header.frame_id = stamp(), frame
    d.pose.pose.position.x, d.pose.pose.orientation.w = 1.5, 0.5
    d.pose.covariance = RNG.normal(size=36).tolist()
    t, pose, cov = cdr.pose_with_covariance_stamped(serialize_message(d))
    assert t == seconds(d.header.stamp) and pose[0] == 1.5 and pose[6] == 0.5
    assert cov == tuple(d.pose.covariance)


@pytest.mark.parametrize("joints", [0, 1, 3, 24])
def test_joint_state(joints):
    names = [f"joint_{i}" * (i % 3 + 1) for i in range(joints)]
    m = JointState(
        name=names,
        position=RNG.normal(size=joints).tolist(),
        velocity=RNG.normal(size=joints).tolist(),
    )
    m.header.stamp, m.header.frame_id = stamp(), "x" * joints
    t, got_names, positions = cdr.joint_state(serialize_message(m))
    assert t == seconds(m.header.stamp) and got_names == names
    assert positions.tolist() == list(m.position)


@pytest.mark.parametrize("frame", FRAMES)
def test_laser_scan(frame):
    m = LaserScan(
        angle_min=-2.3,
        angle_max=2.3,
        angle_increment=0.025,
        scan_time=0.1,
        range_min=0.05,
        range_max=10.0,
        ranges=RNG.uniform(0, 10, 181).astype(float).tolist(),
    )
    m.ranges[3] = math.inf
    m.header.stamp, m.header.frame_id = stamp(), frame
    t, got_frame, fields, ranges = cdr.laser_scan(serialize_message(m))
    assert t == seconds(m.header.stamp) and got_frame == frame
    sent = (
        m.angle_min,
        m.angle_max,
        m.angle_increment,
        m.time_increment,
        m.scan_time,
        m.range_min,
        m.range_max,
    )
    assert fields == tuple(float(np.float32(v)) for v in sent)  # float32 on the wire
    assert ranges.tolist() == np.float32(m.ranges).tolist()


@pytest.mark.parametrize("count", [0, 1, 3, 17])
def test_transforms(count):
    m = TFMessage()
    for i in range(count):
        t = TransformStamped(child_frame_id=FRAMES[(i + 1) % len(FRAMES)] + "_x" * i)
        t.header.stamp, t.header.frame_id = stamp(), FRAMES[i % len(FRAMES)]
        v, q = t.transform.translation, t.transform.rotation
        v.x, v.y, v.z, q.x, q.y, q.z, q.w = RNG.normal(size=7).tolist()
        m.transforms.append(t)
    expected = []
    for t in m.transforms:
        v, q = t.transform.translation, t.transform.rotation
        pose = (v.x, v.y, v.z, q.x, q.y, q.z, q.w)
        expected.append((seconds(t.header.stamp), t.header.frame_id, t.child_frame_id, pose))
    assert cdr.transforms(serialize_message(m)) == expected


def test_diagnostic_status():
    m = DiagnosticStatus(
        level=bytes([2]),
        name="controller",
        message="target frame '' refused",
        hardware_id="palm_pickup",
        values=[
            KeyValue(key="mode", value="reach"),
            KeyValue(key="converged", value="false"),
            KeyValue(key="", value=""),
        ],
    )
    assert cdr.diagnostic_status(serialize_message(m)) == (
        2,
        "controller",
        "target frame '' refused",
        {"mode": "reach", "converged": "false", "": ""},
    )


# --- writing: a template's bytes read back as the same message ------------------------------------


def same(packed: bytes, message) -> bool:
    """Whether rclpy reads `packed` back as `message` (its own serialized bytes cannot be
    compared: their alignment padding and tail are uninitialised memory)."""
    return deserialize_message(packed, type(message)) == message


def test_time_of_matches_a_time_message():
    for t in (0.0, 1.5, 12.004166666666666, 1e-10, 3.9999999999):
        sec, nanosec = cdr.time_of(t)
        assert 0 <= nanosec < 1_000_000_000 and abs(sec + nanosec * 1e-9 - t) <= 1e-9


def test_clock_template():
    from rosgraph_msgs.msg import Clock

    t = stamp()
    assert same(cdr.clock_template().pack((t.sec, t.nanosec)), Clock(clock=t))


@pytest.mark.parametrize("joints", [0, 1, 14, 24])
def test_joint_state_template(joints):
    names = [f"joint_{i}_{'x' * (i % 3)}" for i in range(joints)]  # lengths shift alignment
    q, qd, effort = (RNG.normal(size=joints) for _ in range(3))
    m = JointState(name=names, position=q.tolist(), velocity=qd.tolist(), effort=effort.tolist())
    m.header.stamp = stamp()
    template = cdr.joint_state_template(names)
    t = (m.header.stamp.sec, m.header.stamp.nanosec)
    assert same(template.pack(t, q, qd, effort), m)  # numpy arrays
    assert same(template.pack(t, q.tolist(), qd.tolist(), effort.tolist()), m)
    command = JointState(name=names, position=q.tolist())  # a position command
    command.header.stamp = m.header.stamp
    assert same(cdr.joint_state_template(names, velocity=False, effort=False).pack(t, q), command)


@pytest.mark.parametrize("frame", FRAMES)
def test_odometry_wrench_and_pose_templates(frame):
    from geometry_msgs.msg import PoseStamped

    m = Odometry(child_frame_id=frame + "_child")
    m.header.stamp, m.header.frame_id = stamp(), frame
    pose, twist = RNG.normal(size=7), RNG.normal(size=6)
    p, q = m.pose.pose.position, m.pose.pose.orientation
    p.x, p.y, p.z, q.x, q.y, q.z, q.w = pose.tolist()
    lin, ang = m.twist.twist.linear, m.twist.twist.angular
    lin.x, lin.y, lin.z, ang.x, ang.y, ang.z = twist.tolist()
    m.pose.covariance, m.twist.covariance = RNG.normal(size=36), RNG.normal(size=36)
    t = (m.header.stamp.sec, m.header.stamp.nanosec)
    packed = cdr.odometry_template(frame, frame + "_child").pack(
        t, pose, m.pose.covariance, twist, m.twist.covariance
    )
    assert same(packed, m)

    w = WrenchStamped()
    w.header.stamp, w.header.frame_id = m.header.stamp, frame
    f, tq = w.wrench.force, w.wrench.torque
    f.x, f.y, f.z, tq.x, tq.y, tq.z = twist.tolist()
    assert same(cdr.wrench_stamped_template(frame).pack(t, twist.tolist()), w)

    ps = PoseStamped()
    ps.header.stamp, ps.header.frame_id = m.header.stamp, frame
    ps.pose = m.pose.pose
    assert same(cdr.pose_stamped_template(frame).pack(t, pose), ps)


@pytest.mark.parametrize("frame", FRAMES)
def test_laser_scan_template(frame):
    m = LaserScan(angle_min=-3.0, angle_max=3.0, angle_increment=0.015625, scan_time=0.125)
    m.header.stamp, m.header.frame_id = stamp(), frame
    m.range_min, m.range_max = 0.0625, 10.0
    ranges = RNG.uniform(0.1, 10.0, size=360).astype(np.float32)
    m.ranges = ranges.tolist()
    fields = (m.angle_min, m.angle_max, m.angle_increment, 0.0, m.scan_time, 0.0625, 10.0)
    packed = cdr.laser_scan_template(frame, 360).pack(
        (m.header.stamp.sec, m.header.stamp.nanosec), fields, ranges
    )
    assert same(packed, m)


def test_a_slot_refuses_the_wrong_count():
    template = cdr.joint_state_template(["a", "b"])
    with pytest.raises(ValueError, match="3 values"):
        template.pack((0, 0), np.zeros(3), np.zeros(2), np.zeros(2))
    with pytest.raises(struct.error):
        template.pack((0, 0), [0.0] * 3, [0.0] * 2, [0.0] * 2)
