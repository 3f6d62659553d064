"""A bag of the simulator's sensor topics, replayed in its place, drives the rest of the graph.

Record the platform simulator's sensors for a few seconds, stop it, then play the bag into the
controller and the refining policy: the policy starts a trial on the replayed data, builds its
occupancy grid from the replayed /scan, fuses the replayed detections, and the controller answers
with /cmd_vel. Nothing of the simulator runs in the second half.
"""

from __future__ import annotations

import os
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseWithCovarianceStamped, Twist
from nav_msgs.msg import OccupancyGrid
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile
from std_srvs.srv import Trigger

from palm_bringup.graph import scenario_file
from palm_common.process import NodeProcess, isolated_environment, wait_until
from palm_bags.bag_reader import BagReader

pytestmark = pytest.mark.ros

SENSOR_TOPICS = [
    "/clock",
    "/robot_description",
    "/joint_states",
    "/tf",
    "/tf_static",
    "/odom",
    "/scan",
    "/object/detection",
    "/left_palm/heel/wrench",
    "/left_palm/tips/wrench",
    "/right_palm/heel/wrench",
    "/right_palm/tips/wrench",
]


def test_replayed_sensor_bag_drives_policy_and_controller(tmp_path):
    env = isolated_environment(int(os.environ["ROS_DOMAIN_ID"]))
    bag = tmp_path / "sensors"
    sim = NodeProcess(
        "sim_bridge",
        "sim_bridge",
        name="sim_bridge",
        env=env,
        log_path=tmp_path / "sim.log",
        parameters={"scenario": "platform", "seed": 2},
    )
    recorder = NodeProcess(
        "palm_bags",
        "bag_record",
        name="bag_recorder",
        env=env,
        log_path=tmp_path / "record.log",
        arguments=["-o", str(bag), *SENSOR_TOPICS],
    )
    try:
        recorder.start()
        sim.start()
        # Record until the slowest sensor (detection, 5 Hz sim) has a few messages.
        assert wait_until(
            lambda: (
                (tmp_path / "record.log").exists()
                and "recording /object/detection" in (tmp_path / "record.log").read_text()
            ),
            60,
        )
        time.sleep(8.0)
    finally:
        recorder.stop()
        sim.stop()
    counts = {name: t.message_count for name, t in BagReader(bag).summary().topics.items()}
    assert counts.get("/scan", 0) > 10 and counts.get("/object/detection", 0) > 5, counts

    if not rclpy.ok():
        rclpy.init()
    probe = rclpy.create_node("replay_probe")
    executor = SingleThreadedExecutor()
    executor.add_node(probe)
    seen: dict[str, list] = {"grid": [], "estimate": [], "cmd_vel": [], "status": []}
    qos = QoSProfile(depth=50)
    probe.create_subscription(OccupancyGrid, "/refining_policy/grid", seen["grid"].append, qos)
    probe.create_subscription(
        PoseWithCovarianceStamped, "/object/estimate", seen["estimate"].append, qos
    )
    probe.create_subscription(Twist, "/cmd_vel", seen["cmd_vel"].append, qos)
    probe.create_subscription(DiagnosticStatus, "/controller/status", seen["status"].append, qos)
    start = probe.create_client(Trigger, "/refining_policy/start")

    graph = [
        NodeProcess(
            "refining_policy",
            "controller",
            name="controller",
            env=env,
            log_path=tmp_path / "controller.log",
            parameters={"use_sim_time": True},
        ),
        NodeProcess(
            "refining_policy",
            "refining_policy",
            name="refining_policy",
            env=env,
            log_path=tmp_path / "policy.log",
            parameters={"use_sim_time": True},
            params_files=[scenario_file("platform")],
        ),
        NodeProcess(
            "palm_bags",
            "bag_play",
            name="bag_player",
            env=env,
            log_path=tmp_path / "play.log",
            arguments=[str(bag), "--delay", "2"],
        ),
    ]
    try:
        for node in graph:
            node.start()
        assert start.wait_for_service(timeout_sec=30.0)

        def started() -> bool:
            future = start.call_async(Trigger.Request())
            executor.spin_until_future_complete(future, timeout_sec=5.0)
            return future.done() and future.result().success

        assert wait_until(started, 40.0, period=0.5), (tmp_path / "policy.log").read_text()[-2000:]

        def graph_answers() -> bool:
            executor.spin_once(timeout_sec=0.1)
            return (
                any(sum(1 for cell in g.data if cell > 50) > 0 for g in seen["grid"])
                and seen["estimate"]
                and seen["status"]
                and any(abs(t.linear.x) + abs(t.angular.z) > 1e-3 for t in seen["cmd_vel"])
            )

        assert wait_until(graph_answers, 40.0, period=0.0), {k: len(v) for k, v in seen.items()}
    finally:
        for node in reversed(graph):
            node.stop()
        probe.destroy_node()
        rclpy.try_shutdown()
