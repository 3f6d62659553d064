"""The nodes used by hand, as issue 16's findings used them with the upstream ros2 CLI.

ros2cli is not installable from the project's files (`pip index versions ros-jazzy-ros2cli`: no
matching distribution), so this test makes the calls the CLI makes: `ros2 run` is the executable
the ament index names with `--ros-args`; `ros2 param get/set/describe` is rclpy's
AsyncParameterClient (what ros2param calls); `ros2 service call` a Trigger client; `ros2 topic
pub/echo` a publisher and a subscription. Every wait is bounded and on sim time where sim time is
meant; every process started is stopped.
"""

from __future__ import annotations

import math
import os
import subprocess
import threading

import pytest
import rclpy
from geometry_msgs.msg import PoseStamped, Twist
from rcl_interfaces.msg import ParameterType
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from palm_common.process import (
    NodeProcess,
    executable_path,
    isolated_environment,
    stop_all,
    wait_until,
)

pytestmark = pytest.mark.ros
ANSWER_TIMEOUT = 30.0  # s wall for a service or parameter answer on the loaded machine


def ros2_run(
    package: str, executable: str, *ros_args: str, timeout: float = 120.0
) -> subprocess.CompletedProcess:
    """`ros2 run PACKAGE EXECUTABLE --ros-args ROS_ARGS`, to completion."""
    return subprocess.run(
        [str(executable_path(package, executable)), "--ros-args", *ros_args],
        env=isolated_environment(int(os.environ["ROS_DOMAIN_ID"])),
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.mark.parametrize(
    "package,executable,assignment,line",
    [
        (
            "sim_bridge",
            "sim_bridge",
            "scenario:=moon",
            "sim_bridge: parameter 'scenario' must be one of corner, platform, got 'moon'",
        ),
        (
            "sim_bridge",
            "sim_bridge",
            "real_time_factor:=300",
            "sim_bridge: parameter 'real_time_factor' must be a number in [0, 100], got 300.0",
        ),
        (
            "sim_bridge",
            "sim_bridge",
            "start_wall_distance:=0.1",
            "sim_bridge: the start pose (x 2.400 y 0.000 yaw 0.000) is not free: base_link is "
            "0.050 m inside the wall",
        ),
        (
            "refining_policy",
            "refining_policy",
            "scenario:=moon",
            "refining_policy: parameter 'scenario' must be one of corner, platform, got 'moon'",
        ),
        (
            "refining_policy",
            "refining_policy",
            "contact_release:=5",
            "refining_policy: contact_release must not exceed contact_threshold",
        ),
        (
            "refining_policy",
            "controller",
            "control_rate:=0.5",
            "controller: parameter 'control_rate' must be a number in [1, 1000], got 0.5",
        ),
        (
            "palm_planner",
            "palm_planner",
            "max_states:=0",
            "palm_planner: parameter 'max_states' must be an integer in [1, 1000000], got 0",
        ),
        (
            "palm_planner",
            "palm_planner",
            "distance_min:=2",
            "palm_planner: distance_min (2.0) must be < distance_max (1.5)",
        ),
    ],
)
def test_a_bad_start_parameter_ends_with_one_line_naming_it(package, executable, assignment, line):
    out = ros2_run(package, executable, "-p", assignment)
    assert out.returncode == 2, out.stdout + out.stderr
    # pybullet prints its build time when the simulator imports it: the one line besides
    assert [
        ln
        for ln in out.stderr.splitlines()
        if ln.strip() and not ln.startswith("pybullet build time")
    ] == [line]
    assert "Traceback" not in out.stdout + out.stderr


class Cli:
    """The client side of the ros2 CLI calls, on one node spun in a background thread."""

    def __init__(self):
        self.node = rclpy.create_node("_by_hand_cli")  # hidden, as the CLI's nodes are
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.poses: list[PoseStamped] = []
        self.node.create_subscription(
            PoseStamped,
            "/sim/ground_truth/base",
            self.poses.append,
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE),
        )
        self.cmd_vel = self.node.create_publisher(Twist, "/cmd_vel", 10)
        self.params: dict[str, AsyncParameterClient] = {}
        threading.Thread(target=self.executor.spin, daemon=True).start()

    def _answer(self, future):
        assert wait_until(future.done, ANSWER_TIMEOUT), "no answer"
        return future.result()

    def _client(self, node: str) -> AsyncParameterClient:
        if node not in self.params:
            self.params[node] = AsyncParameterClient(self.node, node)
            assert self.params[node].wait_for_services(timeout_sec=ANSWER_TIMEOUT), (
                f"{node}: no parameter services"
            )
        return self.params[node]

    def param_get(self, node: str, name: str):
        """(type, value) as `ros2 param get` prints them."""
        value = self._answer(self._client(node).get_parameters([name])).values[0]
        return value.type, parameter_value_to_python(value)

    def param_set(self, node: str, name: str, value):
        return self._answer(
            self._client(node).set_parameters([Parameter(name, value=value)])
        ).results[0]

    def param_describe(self, node: str, name: str):
        return self._answer(self._client(node).describe_parameters([name])).descriptors[0]

    def call(self, service: str) -> Trigger.Response:
        client = self.node.create_client(Trigger, service)
        try:
            assert client.wait_for_service(timeout_sec=ANSWER_TIMEOUT), f"{service} not served"
            return self._answer(client.call_async(Trigger.Request()))
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture(scope="module")
def by_hand():
    """The corner simulator started by hand with an integer real-time factor, and the policy and
    the planner with no parameters at all (as `ros2 run` starts them)."""
    rclpy.init()  # first: if it fails, nothing has been started that would outlive the test
    env = isolated_environment(int(os.environ["ROS_DOMAIN_ID"]))
    nodes = [
        NodeProcess(
            "sim_bridge",
            "sim_bridge",
            parameters={"scenario": "corner", "real_time_factor": 3},
            env=env,
        ),
        NodeProcess("refining_policy", "refining_policy", env=env),
        NodeProcess("palm_planner", "palm_planner", env=env),
    ]
    cli = None
    try:
        for node in nodes:
            node.start()
        cli = Cli()
        yield cli
    finally:
        if cli is not None:
            cli.close()
        stop_all(nodes)
        rclpy.try_shutdown()


def test_an_integer_is_taken_where_a_double_is_declared(by_hand):
    assert by_hand.param_get("sim_bridge", "real_time_factor") == (
        ParameterType.PARAMETER_DOUBLE,
        3.0,
    )
    assert by_hand.param_set("sim_bridge", "real_time_factor", 8).successful
    assert by_hand.param_get("sim_bridge", "real_time_factor") == (
        ParameterType.PARAMETER_DOUBLE,
        8.0,
    )
    refused = by_hand.param_set("sim_bridge", "real_time_factor", 300)
    assert not refused.successful and "real_time_factor" in refused.reason


def test_scenario_is_read_only_and_names_its_choices(by_hand):
    for node in ("sim_bridge", "refining_policy"):
        descriptor = by_hand.param_describe(node, "scenario")
        assert (
            descriptor.read_only and descriptor.additional_constraints == "one of: corner, platform"
        ), node
        assert not by_hand.param_set(node, "scenario", "platform").successful


def test_nodes_started_by_hand_are_on_sim_time_and_the_simulator_is_not(by_hand):
    for node in ("refining_policy", "palm_planner"):
        assert by_hand.param_get(node, "use_sim_time") == (ParameterType.PARAMETER_BOOL, True), node
    assert by_hand.param_get("sim_bridge", "use_sim_time") == (ParameterType.PARAMETER_BOOL, False)


def test_the_platform_policy_refuses_the_corner_robot_with_the_reason(by_hand):
    refusal = (
        "/robot_description has palms palm (the corner robot), but scenario 'platform' needs "
        "left_palm, right_palm"
    )
    answers: list[str] = []
    assert wait_until(
        lambda: (
            answers.append(by_hand.call("/refining_policy/start").message)
            or answers[-1].startswith(refusal)
        ),
        timeout=60.0,
        period=1.0,
    ), answers


def test_a_reset_to_a_start_inside_the_wall_is_refused_and_the_start_kept(by_hand):
    assert by_hand.param_set("sim_bridge", "start_wall_distance", 0.1).successful
    answer = by_hand.call("/sim/reset")
    assert not answer.success
    assert answer.message.startswith(
        "refused: the start pose (x 2.400 y 0.000 yaw 0.000) is not free: "
        "base_link is 0.050 m inside the wall"
    ), answer.message
    assert by_hand.param_get("sim_bridge", "start_wall_distance") == (
        ParameterType.PARAMETER_DOUBLE,
        0.0,
    )
    assert by_hand.call("/sim/reset").success


def test_the_idle_base_does_not_move_under_zero_cmd_vel_for_60_s_of_sim_time(by_hand):
    """It crept backwards 0.2-0.55 mm/s by ground truth (0.6 mm/s, 35 mm a minute, in the core)."""
    by_hand.poses.clear()
    stamp = lambda m: m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec  # noqa: E731
    assert wait_until(lambda: bool(by_hand.poses), timeout=ANSWER_TIMEOUT)
    first = by_hand.poses[0]

    def sixty_seconds_later() -> bool:
        by_hand.cmd_vel.publish(Twist())  # `ros2 topic pub /cmd_vel geometry_msgs/Twist` at 20 Hz
        return stamp(by_hand.poses[-1]) >= stamp(first) + 60.0

    assert wait_until(sixty_seconds_later, timeout=180.0, period=0.05), (
        "60 s of sim time did not pass"
    )
    last = by_hand.poses[-1]
    moved = math.hypot(
        last.pose.position.x - first.pose.position.x, last.pose.position.y - first.pose.position.y
    )
    assert moved < 1e-4, (
        f"the base moved {moved * 1000:.3f} mm in {stamp(last) - stamp(first):.1f} s sim"
    )
