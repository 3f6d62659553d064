"""bag_render on a small bag written here: frames at the period asked, the robot's links where
its joint states put them (the arm raised shows in the side view), a refusal for a bag that
lacks the robot."""

import math
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from PIL import Image
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from palm_bags.bag_format import TopicRecord
from palm_bags.bag_writer import BagWriter
from palm_bringup.bag_render import collision_boxes, render

URDF = (
    Path(__file__).resolve().parents[2] / "sim_bridge" / "urdf" / "corner_robot.urdf"
).read_text()


def _pose(t: float, frame_xyz) -> PoseStamped:
    msg = PoseStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), int(round((t % 1) * 1e9))
    msg.header.frame_id = "world"
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = frame_xyz
    msg.pose.orientation.w = 1.0
    return msg


def _bag(folder: Path, with_robot: bool = True) -> Path:
    writer = BagWriter(folder)
    topics = {
        "/sim/ground_truth/base": "geometry_msgs/msg/PoseStamped",
        "/sim/ground_truth/box": "geometry_msgs/msg/PoseStamped",
        "/joint_states": "sensor_msgs/msg/JointState",
        "/refining_policy/state": "std_msgs/msg/String",
    }
    if with_robot:
        topics["/robot_description"] = "std_msgs/msg/String"
    for name, kind in topics.items():
        writer.add_topic(TopicRecord(name, kind))
    if with_robot:
        writer.write("/robot_description", 0, 0, serialize_message(String(data=URDF)))
    for i in range(31):  # 3 s at 10 Hz: the base drives 0.3 m, the arm rises to 0.9 rad
        t, ns = 0.1 * i, int(1e8) * i
        joints = JointState(name=["arm_joint", "palm_joint"], position=[0.3 * t, 0.0])
        joints.header.stamp = _pose(t, (0, 0, 0)).header.stamp
        writer.write("/joint_states", ns, ns, serialize_message(joints))
        writer.write(
            "/sim/ground_truth/base", ns, ns, serialize_message(_pose(t, (0.1 * t, 0.0, 0.0)))
        )
        writer.write("/sim/ground_truth/box", ns, ns, serialize_message(_pose(t, (1.5, 0.0, 0.15))))
        if i % 10 == 0:
            writer.write(
                "/refining_policy/state", ns, ns, serialize_message(String(data=f"state{i}"))
            )
    writer.close()
    return folder


def test_a_bag_becomes_one_frame_per_period(tmp_path):
    gif = tmp_path / "trial.gif"
    assert render(_bag(tmp_path / "bag"), gif, "corner", period=0.5, fps=5) == 7
    with Image.open(gif) as image:
        assert image.n_frames == 7
        image.seek(0)
        first = np.asarray(image.convert("RGB"), dtype=int)
        image.seek(6)
        last = np.asarray(image.convert("RGB"), dtype=int)
    assert np.abs(first - last).sum() > 0  # the robot moved and the arm rose


def test_every_box_collision_shape_is_found():
    boxes = collision_boxes(URDF)
    assert {"base_link", "palm_heel_link", "palm_tips_link"} <= set(boxes)
    xyz, quat, size = boxes["palm_heel_link"][0]
    assert math.isclose(float(np.linalg.norm(quat)), 1.0)
    assert size.shape == (3,)


def test_a_bag_without_the_robot_is_refused(tmp_path):
    with pytest.raises(ValueError, match="robot_description"):
        render(_bag(tmp_path / "bag", with_robot=False), tmp_path / "x.gif", "corner")
