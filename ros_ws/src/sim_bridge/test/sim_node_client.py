"""Test helper: a sim_bridge child process and a client that talks to it over real DDS."""

from __future__ import annotations

import os
import re
import threading
from pathlib import Path

import rclpy
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, Twist, WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.srv import SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, LaserScan
from std_msgs.msg import String
from std_srvs.srv import Trigger

from palm_common.angles import yaw_of as quaternion_yaw
from palm_common.process import NodeProcess, isolated_environment, wait_until

TOPICS = {
    "/clock": Clock,
    "/joint_states": JointState,
    "/odom": Odometry,
    "/scan": LaserScan,
    "/object/detection": PoseWithCovarianceStamped,
    "/sim/ground_truth/base": PoseStamped,
    "/palm/heel/wrench": WrenchStamped,
    "/palm/tips/wrench": WrenchStamped,
}


CAUGHT_UP_STREAMS = ("/joint_states", "/palm/heel/wrench", "/palm/tips/wrench")
# The reset's answer gives its time to 0.1 ms ("from t 373.2208 s"). The last step before the
# reset published at that instant (373.220833), the first after it one step (4.2 ms) later: a
# message stamped within the rounding of the answer's time is of the old world (a detection
# 2 m off, 1 time in 40-80 of test_detection_spread_grows_with_distance_...).
RESET_TIME_ROUNDING = 5e-5  # s
STREAM_LAG = 0.05  # s of sim time: one period of the slowest of those streams (25 Hz) and a margin


class SimClient:
    """Subscribes to the simulator's streams, commands it and calls its services."""

    def __init__(self):
        self.node = rclpy.create_node("sim_test_client")
        self.latest: dict[str, object] = {}
        self.reset_time = -1.0
        self.seen: set[str] = set()  # streams this simulator publishes (kept across resets)
        self.history: dict[str, list] = {name: [] for name in TOPICS}
        qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        for name, kind in TOPICS.items():
            self.node.create_subscription(kind, name, self._store(name), qos)
        latched = QoSProfile(
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        self.node.create_subscription(
            String, "/robot_description", self._store("/robot_description"), latched
        )
        self.cmd_vel = self.node.create_publisher(Twist, "/cmd_vel", 10)
        self.joint_command = self.node.create_publisher(JointState, "/joint_command", 10)
        self.params = self.node.create_client(SetParameters, "/sim_bridge/set_parameters")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        threading.Thread(target=self.executor.spin, daemon=True).start()

    def _store(self, name):
        def callback(msg):
            header = getattr(msg, "header", None)
            if (
                header is not None
                and header.stamp.sec + 1e-9 * header.stamp.nanosec
                <= self.reset_time + RESET_TIME_ROUNDING
            ):
                return  # in flight from before the last reset, or of the step it came after
            self.latest[name] = msg
            self.seen.add(name)
            if name in self.history:
                self.history[name].append(msg)

        return callback

    def now(self) -> float:
        clock = self.latest.get("/clock")
        return -1.0 if clock is None else clock.clock.sec + 1e-9 * clock.clock.nanosec

    def stamp_of(self, name: str) -> float:
        msg = self.latest.get(name)
        return -1.0 if msg is None else msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec

    def wait_sim(self, seconds: float, drive: Twist | None = None, timeout: float = 20.0) -> None:
        """Let `seconds` of sim time pass (re-sending `drive` so the base keeps moving).

        Returns once the joint and wrench streams have caught up with the clock too: under load
        this process may take /clock messages before a backlog of the slower streams.
        """
        end = self.now() + seconds
        streams = [n for n in CAUGHT_UP_STREAMS if n in self.seen]

        def done():
            if drive is not None:
                self.cmd_vel.publish(drive)
            return self.now() >= end and all(self.stamp_of(n) >= end - STREAM_LAG for n in streams)

        assert wait_until(done, timeout, period=0.005), (
            f"sim time or streams did not reach {end:.2f}"
        )

    def drive_until(self, drive: Twist, condition, within: float, timeout: float = 30.0) -> bool:
        """Re-send `drive` until `condition()` holds or `within` s of sim time pass; then stop the
        base."""
        end = self.now() + within

        def done():
            self.cmd_vel.publish(drive)
            return condition() or self.now() >= end

        try:
            assert wait_until(done, timeout, period=0.005), f"sim time did not reach {end:.2f}"
            return bool(condition())
        finally:
            self.wait_sim(0.2, drive=Twist())

    def call(self, service: str) -> Trigger.Response:
        client = self.node.create_client(Trigger, service)
        try:
            assert client.wait_for_service(timeout_sec=10.0)
            future = client.call_async(Trigger.Request())
            assert wait_until(future.done, 20.0)
            return future.result()
        finally:
            self.node.destroy_client(client)

    def set_params(self, **values) -> list:
        assert self.params.wait_for_service(timeout_sec=10.0)
        request = SetParameters.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        )
        future = self.params.call_async(request)
        assert wait_until(future.done, 10.0)
        return future.result().results

    def reset(self, **values) -> str:
        """New trial with these parameters; returns the reset's answer once fresh messages
        arrive."""
        if values:
            assert all(r.successful for r in self.set_params(**values))
        answer = self.call("/sim/reset")
        assert answer.success
        self.reset_time = float(re.search(r"from t ([0-9.]+) s", answer.message).group(1))
        for messages in self.history.values():
            messages.clear()
        for name in ("/sim/ground_truth/base", "/odom", "/scan", "/joint_states"):
            self.latest.pop(name, None)
        assert wait_until(
            lambda: all(self.history[n] for n in ("/sim/ground_truth/base", "/odom", "/scan")), 10.0
        )
        return answer.message

    def command(self, **positions) -> None:
        self.joint_command.publish(
            JointState(name=list(positions), position=[float(v) for v in positions.values()])
        )

    def joints(self) -> dict[str, float]:
        msg = self.latest["/joint_states"]
        return dict(zip(msg.name, msg.position))

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def start_sim(scenario: str, tmp_path: Path, **overrides) -> NodeProcess:
    # the code's world of the scenario: the tests pin the geometry they are written for
    return NodeProcess(
        "sim_bridge",
        "sim_bridge",
        # modest rates: one Python subscriber keeps up with some 8k messages/s
        parameters={
            "scenario": scenario,
            "real_time_factor": 10.0,
            "joint_state_rate": 50.0,
            "wrench_rate": 25.0,
            "ground_truth_rate": 25.0,
            # at 10x, 0.5 s of sim time is 50 ms of wall time: a busy test
            # process can miss that while it re-sends a drive command
            "cmd_vel_timeout": 3.0,
            **overrides,
        },
        env=isolated_environment(int(os.environ["ROS_DOMAIN_ID"])),
        log_path=tmp_path / f"sim_{scenario}.log",
    ).start()


def running_sim(scenario: str, tmp_path: Path, **overrides):
    """Generator for a module fixture: one simulator and its client, always stopped.

    One simulator at a time per test process: two would share this run's ROS_DOMAIN_ID.
    """
    rclpy.init()
    sim = start_sim(scenario, tmp_path, **overrides)
    client = SimClient()
    try:
        assert wait_until(lambda: client.now() > 0.0 or sim.poll() is not None, 40.0), "no /clock"
        assert sim.poll() is None, f"sim_bridge exited with {sim.poll()}"
        yield client
    finally:
        client.close()
        sim.stop()
        rclpy.try_shutdown()


def yaw_of(q) -> float:
    return quaternion_yaw(q.x, q.y, q.z, q.w)
