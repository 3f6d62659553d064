"""Refining-policy system tests over DDS: sim_bridge + controller + refining_policy as processes.

test_platform_trial is THE fast end-to-end test of the suite. Ground truth is read for evaluation
only (box lift, zero base velocity after a failure).
"""

from __future__ import annotations

import json
import math
import threading
import time

import pytest
import rclpy
from geometry_msgs.msg import PoseStamped, Twist
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from std_srvs.srv import Trigger

from palm_bringup.graph import start_graph
from palm_common.angles import yaw_of
from palm_common.process import wait_until

LATCHED = QoSProfile(
    depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
STREAM = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)


class Probe:
    """A test-side node: trial services, state/result recording, ground truth and /cmd_vel."""

    def __init__(self) -> None:
        if not rclpy.ok():
            rclpy.init()
        self.node = rclpy.create_node("policy_test_probe")
        self.states: list[str] = []
        self.result: dict | None = None
        self.truth: dict[str, list[tuple[float, float, float, float]]] = {}  # x, y, z, yaw
        self.cmd_vel: list[tuple[float, float, float]] = []  # (wall time, linear, angular)
        n = self.node
        n.create_subscription(String, "/refining_policy/state", self._on_state, LATCHED)
        n.create_subscription(String, "/refining_policy/result", self._on_result, LATCHED)
        for name in ("base", "box"):
            n.create_subscription(
                PoseStamped,
                f"/sim/ground_truth/{name}",
                lambda m, k=name: self._on_truth(k, m),
                STREAM,
            )
        n.create_subscription(Twist, "/cmd_vel", self._on_cmd, STREAM)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(n)
        self._spin = threading.Thread(target=self.executor.spin, daemon=True)
        self._spin.start()

    def _on_state(self, msg: String) -> None:
        if not self.states or self.states[-1] != msg.data:
            self.states.append(msg.data)

    def _on_result(self, msg: String) -> None:
        self.result = json.loads(msg.data)

    def _on_truth(self, key: str, msg: PoseStamped) -> None:
        p, q = msg.pose.position, msg.pose.orientation
        yaw = yaw_of(q.x, q.y, q.z, q.w)
        self.truth.setdefault(key, []).append((p.x, p.y, p.z, yaw))

    def _on_cmd(self, msg: Twist) -> None:
        self.cmd_vel.append((time.monotonic(), msg.linear.x, msg.angular.z))

    def call(self, service: str, timeout: float = 10.0) -> tuple[bool, str]:
        client = self.node.create_client(Trigger, service)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                return False, f"{service} not available"
            future = client.call_async(Trigger.Request())
            if not wait_until(future.done, timeout):
                return False, f"{service} did not answer"
            return future.result().success, future.result().message
        finally:
            self.node.destroy_client(client)

    def start_trial(self, timeout: float = 60.0) -> str:
        """Call start until the policy accepts (it refuses until sensors and controller flow)."""
        deadline = time.monotonic() + timeout
        message = ""
        while time.monotonic() < deadline:
            ok, message = self.call("/refining_policy/start")
            if ok:
                return message
            time.sleep(0.5)
        raise AssertionError(f"policy never accepted start: {message}")

    def wait_result(self, timeout: float) -> dict:
        assert wait_until(lambda: self.result is not None, timeout, 0.2), (
            f"no trial result within {timeout} s; states {self.states}"
        )
        return self.result

    def base_speed_after(self, t0: float) -> float:
        """Largest |cmd_vel| commanded after wall time t0 (both linear and angular)."""
        after = [max(abs(v), abs(w)) for t, v, w in self.cmd_vel if t > t0]
        return max(after, default=0.0)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown()  # leave no context behind for the next test module to trip on


def box_lift(truth: dict) -> float:
    """Rise of the box's ground-truth centre from its first to its last sample."""
    box = truth.get("box", [])
    return box[-1][2] - box[0][2] if box else -math.inf


pytestmark = pytest.mark.ros
TABLE_III = ["approach_region", "approach_object", "reach", "guarded_move", "comply", "lift"]


@pytest.fixture
def probe():
    p = Probe()
    try:
        yield p
    finally:
        p.close()


def assert_stopped(probe: Probe, since: float) -> None:
    """After a failure the last base command is zero and the base's ground truth stops moving."""
    assert wait_until(lambda: any(t > since for t, _, _ in probe.cmd_vel), 10.0)
    assert wait_until(lambda: probe.cmd_vel[-1][1:] == (0.0, 0.0), 10.0), probe.cmd_vel[-3:]
    time.sleep(1.0)
    n = len(probe.truth["base"])
    time.sleep(1.0)
    recent = probe.truth["base"][n - 1 :]
    assert max(abs(a[0] - recent[0][0]) + abs(a[1] - recent[0][1]) for a in recent) < 0.01


def test_platform_trial(tmp_path, probe):
    with start_graph("platform", tmp_path, {"sim": {"seed": 3}}):
        probe.start_trial(60.0)
        result = probe.wait_result(400.0)
        assert result["success"], result
        assert result["violations"] == [] and result["in_table_order"], result["visited"]
        assert result["visited"] == [s for s in TABLE_III if s in result["visited"]]
        assert result["visited"][-1] == "lift"
        # Ground truth (50 Hz, through DDS) may trail the result by a few samples; the robot keeps
        # holding the box in lift after success, so a short bounded wait reads where it ends.
        assert wait_until(lambda: box_lift(probe.truth) > 0.08, 10.0), box_lift(probe.truth)
        sigma = result["sigma_at_exit"]
        assert sigma["approach_object"] > sigma["lift"]


def test_cancel_mid_trial_stops_the_robot(tmp_path, probe):
    with start_graph("platform", tmp_path, {"sim": {"seed": 4}}):
        probe.start_trial(60.0)
        assert wait_until(lambda: "approach_object" in probe.states, 60.0), probe.states
        t = time.monotonic()
        ok, message = probe.call("/refining_policy/cancel")
        assert ok, message
        result = probe.wait_result(20.0)
        assert not result["success"] and result["outcome"] == "cancelled"
        # the trial ends in the state it was in (at 8x the cancel may land a state later)
        assert result["failure_state"] == probe.states[-2]
        assert result["failure_state"] in ("approach_object", "reach", "guarded_move")
        assert probe.states[-1] == "cancelled"
        assert_stopped(probe, t)


def test_state_timeout_ends_in_named_failure(tmp_path, probe):
    # approach_object cannot finish in 2 s of sim time from ~1.6 m away.
    with start_graph(
        "platform", tmp_path, {"sim": {"seed": 5}, "policy": {"timeout_approach_object": 2.0}}
    ):
        probe.start_trial(60.0)
        result = probe.wait_result(180.0)
        assert result["outcome"] == "timeout" and result["failure_state"] == "approach_object", (
            result
        )
        assert "exceeded 2.0 s" in result["reason"]
        assert probe.states[-1] == "timeout"
        assert_stopped(probe, time.monotonic() - 5.0)


def test_killed_controller_ends_in_named_failure(tmp_path, probe):
    with start_graph("platform", tmp_path, {"sim": {"seed": 6}}) as graph:
        probe.start_trial(60.0)
        assert wait_until(lambda: "approach_object" in probe.states, 120.0), probe.states
        t = time.monotonic()
        graph.nodes["controller"].process.kill()
        result = probe.wait_result(60.0)
        assert (
            result["outcome"] == "controller_lost" and "no /controller/status" in result["reason"]
        )
        assert probe.states[-1] == "controller_lost"
        assert_stopped(probe, t)
