"""The simulator's packed stream bytes read back, in rclpy, as the messages they stand for."""

import math
from types import SimpleNamespace

import numpy as np
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, LaserScan

from sim_bridge.stream_messages import StreamMessages

STAMP = (12, 4_166_667)


def test_every_stream_reads_back_with_its_frames_and_numbers():
    messages = StreamMessages({"left_palm/heel": "left_palm_link"})
    clock = deserialize_message(messages.clock(STAMP), Clock)
    assert (clock.clock.sec, clock.clock.nanosec) == STAMP

    names = ["wheel_left", "arm_1", "palm"]
    q, qd, effort = np.array([0.5, -1.0, 2.0]), np.array([0.1, 0.2, 0.3]), np.zeros(3)
    js = deserialize_message(messages.joint_state(STAMP, names, q, qd, effort), JointState)
    assert js.name == names and list(js.position) == q.tolist()
    assert list(js.velocity) == qd.tolist() and list(js.effort) == [0.0] * 3
    assert (js.header.stamp.sec, js.header.stamp.nanosec) == STAMP

    w = deserialize_message(
        messages.wrench(STAMP, "left_palm/heel", np.array([1.0, 2, 3, 4, 5, 6])), WrenchStamped
    )
    assert w.header.frame_id == "left_palm_link" and w.wrench.force.z == 3.0
    assert w.wrench.torque.z == 6.0

    truth = deserialize_message(
        messages.ground_truth(STAMP, ((1.0, 2.0, 0.1), (0.0, 0.0, 0.6, 0.8))), PoseStamped
    )
    assert truth.header.frame_id == "world" and truth.pose.position.y == 2.0
    assert truth.pose.orientation.w == 0.8

    angles = np.linspace(-math.pi, math.pi, 8, endpoint=False)
    ranges = np.linspace(0.5, 4.0, 8)
    scan = deserialize_message(messages.scan(STAMP, angles, 0.1, (0.1, 10.0), ranges), LaserScan)
    assert scan.header.frame_id == "laser_link" and len(scan.ranges) == 8
    assert np.allclose(scan.ranges, ranges) and math.isclose(scan.angle_min, -math.pi, rel_tol=1e-6)
    assert math.isclose(scan.angle_increment, angles[1] - angles[0], rel_tol=1e-6)
    assert list(scan.intensities) == []


def test_odometry_carries_the_planar_pose_twist_and_variances():
    odo = SimpleNamespace(  # the fields of a physics.WheelOdometry a message reads
        x=1.0,
        y=-2.0,
        yaw=math.pi / 2,
        linear=0.3,
        angular=-0.1,
        covariance=np.arange(9.0).reshape(3, 3),
        twist_variance=(0.01, 0.02),
    )
    msg = deserialize_message(StreamMessages({}).odometry(STAMP, odo), Odometry)
    assert (msg.header.frame_id, msg.child_frame_id) == ("odom", "base_link")
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    assert (p.x, p.y, p.z) == (1.0, -2.0, 0.0)
    assert math.isclose(o.z, math.sqrt(0.5)) and math.isclose(o.w, math.sqrt(0.5))
    cov = np.array(msg.pose.covariance).reshape(6, 6)
    assert cov[np.ix_((0, 1, 5), (0, 1, 5))].tolist() == odo.covariance.tolist()
    assert cov[2:5].sum() == 0.0
    assert (msg.twist.twist.linear.x, msg.twist.twist.angular.z) == (0.3, -0.1)
    assert (msg.twist.covariance[0], msg.twist.covariance[35]) == (0.01, 0.02)
