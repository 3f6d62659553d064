"""Faults injected into a running platform graph over DDS (issue 17): bursts of malformed
/controller/mode and /controller/target messages at several moments of turn-drive-turn are
repaired by the policy within a cycle or two, and a /sim/reset mid-trial ends the trial as
`odom_jump`. One trial serves both, to keep the test short."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from palm_bringup.graph import start_graph
from palm_common.process import wait_until

sys.path.insert(0, str(Path(__file__).parent))
from test_policy_trials import Probe, assert_stopped  # noqa: E402

pytestmark = pytest.mark.ros
RELIABLE = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)


def target(frame: str, x: float, qw: float = 1.0) -> PoseStamped:
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.pose.position.x, msg.pose.orientation.w = x, qw
    return msg


#: the burst of the issue, ending on a refused target (the order that stuck for 54 s)
BURST = [
    String(data="dance"),
    target("map", 1.0),
    String(data=""),
    target("odom", math.nan),
    target("odom", 1.0, qw=0.0),
    target("", 1e9),
]


@pytest.fixture
def probe():
    p = Probe()
    try:
        yield p
    finally:
        p.close()


def test_malformed_commands_are_repaired_and_a_reset_ends_the_trial(tmp_path, probe):
    statuses: list[tuple[float, int, str]] = []  # (wall time, level, reason)
    node = probe.node
    node.create_subscription(
        DiagnosticStatus,
        "/controller/status",
        lambda m: statuses.append(
            (
                time.monotonic(),
                m.level[0],
                next((kv.value for kv in m.values if kv.key == "reason"), ""),
            )
        ),
        RELIABLE,
    )
    mode_pub = node.create_publisher(String, "/controller/mode", RELIABLE)
    target_pub = node.create_publisher(PoseStamped, "/controller/target", RELIABLE)
    with start_graph("platform", tmp_path, {"sim": {"seed": 3}}):
        probe.start_trial(60.0)
        assert wait_until(lambda: "approach_object" in probe.states, 150.0), probe.states
        refused_bursts = 0
        for pause in (0.0, 0.3, 1.1):  # several moments of the turn-drive-turn
            time.sleep(pause)
            sent = time.monotonic()
            for msg in BURST:
                (mode_pub if isinstance(msg, String) else target_pub).publish(msg)
            # repaired: the controller runs again (OK) and goes on without a refusal
            assert wait_until(lambda: statuses[-1][0] > sent + 0.2 and statuses[-1][1] == 0, 5.0), (
                statuses[-5:]
            )
            # The policy sends its mode every cycle and a new target whenever the goal moves, so
            # one of its cycles may land between the burst and the controller's next cycle and
            # repair the burst before any cycle refuses it; most bursts are refused first.
            refused_bursts += any(t > sent and level == 2 for t, level, _ in statuses)
            assert probe.result is None, probe.result
        assert refused_bursts >= 1, statuses[-20:]
        log = (tmp_path / "refining_policy.log").read_text()
        assert "controller error (command): " in log
        assert "sending mode and target again" in log

        ok, message = probe.call("/sim/reset")
        assert ok, message
        t = time.monotonic()
        result = probe.wait_result(30.0)
        assert (
            result["outcome"] == "odom_jump" and "the robot was reset or moved" in result["reason"]
        ), result
        assert probe.states[-1] == "odom_jump"
        assert_stopped(probe, t)
