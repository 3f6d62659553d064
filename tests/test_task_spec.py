"""One task spec per scenario: the box written once in the scenario's file reaches every node.

A copy of the shipped corner file with another box (size and mass) and other frictions, written
only under its shared `/**` keys, starts the whole corner graph; each node's own parameters then
hold the new values under the one name per quantity: the simulator's world, the policy's box,
the planner's task and the controller's squeeze width and plan force (the box's weight). The
simulator's box really is the new one (ground truth height above the floor).
"""

from __future__ import annotations

import math

import pytest
import rclpy
import yaml
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.srv import GetParameters
from rclpy.qos import QoSProfile, ReliabilityPolicy

from palm_bringup.graph import scenario_file, start_graph
from palm_common.process import wait_until

pytestmark = pytest.mark.ros

TASK = {
    "box_size_x": 0.18,
    "box_size_y": 0.36,
    "box_size_z": 0.14,
    "box_mass": 0.7,
    "wall_friction": 0.15,
    "floor_friction": 0.6,
    "palm_friction": 0.25,
}
READS = {  # node: the task quantities it uses
    "sim_bridge": (
        "box_size_x",
        "box_size_y",
        "box_size_z",
        "box_mass",
        "wall_friction",
        "floor_friction",
        "palm_friction",
    ),
    "refining_policy": ("box_size_x", "box_size_y", "box_size_z"),
    "palm_planner": (
        "box_size_x",
        "box_size_z",
        "box_mass",
        "wall_friction",
        "floor_friction",
        "palm_friction",
    ),
    "controller": ("box_size_y", "box_mass"),
}


@pytest.fixture
def node():
    rclpy.init()
    probe = rclpy.create_node("task_spec_probe")
    yield probe
    probe.destroy_node()
    rclpy.try_shutdown()


def parameters(node, target: str, names: tuple[str, ...]) -> dict[str, float] | None:
    client = node.create_client(GetParameters, f"/{target}/get_parameters")
    try:
        if not client.wait_for_service(timeout_sec=30.0):
            return None
        future = client.call_async(GetParameters.Request(names=list(names)))
        if not wait_until(lambda: rclpy.spin_once(node, timeout_sec=0.05) or future.done(), 30.0):
            return None
        return {name: value.double_value for name, value in zip(names, future.result().values)}
    finally:
        node.destroy_client(client)


def test_the_box_written_once_reaches_every_node(tmp_path, node):
    config = yaml.safe_load(scenario_file("corner").read_text())
    config["/**"]["ros__parameters"].update(TASK)
    edited = tmp_path / "corner.yaml"
    edited.write_text(yaml.safe_dump(config))
    box = []
    node.create_subscription(
        PoseStamped,
        "/sim/ground_truth/box",
        box.append,
        QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT),
    )
    with start_graph("corner", tmp_path, params_files=[edited]):
        for target, names in READS.items():
            values = parameters(node, target, names)
            assert values == {name: TASK[name] for name in names}, (target, values)
        assert wait_until(lambda: rclpy.spin_once(node, timeout_sec=0.05) or bool(box), 60.0)
    # the tilted box's centre height: half the diagonal's projection (it leans on the wall)
    tilt = config["/**"]["ros__parameters"]["box_tilt"]
    height = 0.5 * (TASK["box_size_z"] * math.cos(tilt) + TASK["box_size_x"] * math.sin(tilt))
    assert box[-1].pose.position.z == pytest.approx(height, abs=0.01)
