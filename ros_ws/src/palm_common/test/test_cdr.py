"""The CDR readers give what rclpy's full deserialization gives, field for field."""

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseWithCovarianceStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState, LaserScan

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
