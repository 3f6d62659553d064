"""The sim_bridge node over real DDS: started as a child process, driven from this test process."""
from __future__ import annotations

import math
import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from ament_index_python.packages import get_package_share_directory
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

from palm_bringup.process import NodeProcess, isolated_environment, wait_until
from sim_bridge.worlds import make_world

FACING = {"start_bearing_spread": 0.0, "start_heading_spread": 0.0, "start_distance_spread": 0.0}
TOPICS = {"/clock": Clock, "/joint_states": JointState, "/odom": Odometry, "/scan": LaserScan,
          "/object/detection": PoseWithCovarianceStamped, "/sim/ground_truth/base": PoseStamped,
          "/palm/heel/wrench": WrenchStamped, "/palm/tips/wrench": WrenchStamped}


class SimClient:
    """Subscribes to the simulator's streams, commands it and calls its services."""

    def __init__(self):
        self.node = rclpy.create_node("sim_test_client")
        self.latest: dict[str, object] = {}
        self.history: dict[str, list] = {name: [] for name in TOPICS}
        qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        for name, kind in TOPICS.items():
            self.node.create_subscription(kind, name, self._store(name), qos)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(String, "/robot_description", self._store("/robot_description"), latched)
        self.cmd_vel = self.node.create_publisher(Twist, "/cmd_vel", 10)
        self.joint_command = self.node.create_publisher(JointState, "/joint_command", 10)
        self.params = self.node.create_client(SetParameters, "/sim_bridge/set_parameters")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        threading.Thread(target=self.executor.spin, daemon=True).start()

    def _store(self, name):
        def callback(msg):
            self.latest[name] = msg
            if name in self.history:
                self.history[name].append(msg)
        return callback

    def now(self) -> float:
        clock = self.latest.get("/clock")
        return -1.0 if clock is None else clock.clock.sec + 1e-9 * clock.clock.nanosec

    def wait_sim(self, seconds: float, drive: Twist | None = None, timeout: float = 20.0) -> None:
        """Let `seconds` of sim time pass (re-sending `drive` so the base keeps moving)."""
        end = self.now() + seconds

        def done():
            if drive is not None:
                self.cmd_vel.publish(drive)
            return self.now() >= end
        assert wait_until(done, timeout, period=0.02), f"sim time did not reach {end:.2f}"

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
        request = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        future = self.params.call_async(request)
        assert wait_until(future.done, 10.0)
        return future.result().results

    def reset(self, **values) -> None:
        """New trial with these parameters; returns once fresh messages of it arrive."""
        if values:
            assert all(r.successful for r in self.set_params(**values))
        assert self.call("/sim/reset").success
        for messages in self.history.values():
            messages.clear()
        self.wait_sim(0.2)
        assert wait_until(lambda: self.history["/sim/ground_truth/base"] and self.history["/odom"], 10.0)

    def command(self, **positions) -> None:
        self.joint_command.publish(JointState(name=list(positions), position=[float(v) for v in positions.values()]))

    def joints(self) -> dict[str, float]:
        msg = self.latest["/joint_states"]
        return dict(zip(msg.name, msg.position))

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def start_sim(scenario: str, tmp_path: Path) -> NodeProcess:
    config = Path(get_package_share_directory("sim_bridge")) / "config" / f"{scenario}.yaml"
    return NodeProcess("sim_bridge", "sim_bridge", params_files=[config],
                       parameters={"real_time_factor": 20.0},
                       env=isolated_environment(int(os.environ["ROS_DOMAIN_ID"])),
                       log_path=tmp_path / f"sim_{scenario}.log").start()


@pytest.fixture(scope="module")
def ros():
    rclpy.init()
    yield
    rclpy.try_shutdown()


def _running(scenario, ros, tmp_path_factory):
    sim = start_sim(scenario, tmp_path_factory.mktemp(scenario))
    client = SimClient()
    try:
        assert wait_until(lambda: client.now() > 0.0 or sim.poll() is not None, 40.0), "no /clock"
        assert sim.poll() is None, f"sim_bridge exited with {sim.poll()}"
        yield client
    finally:
        client.close()
        sim.stop()


@pytest.fixture(scope="module")
def corner(ros, tmp_path_factory):
    yield from _running("corner", ros, tmp_path_factory)


@pytest.fixture(scope="module")
def platform(ros, tmp_path_factory):
    yield from _running("platform", ros, tmp_path_factory)


def yaw_of(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def test_robot_description_is_latched_and_names_every_joint(corner):
    assert wait_until(lambda: "/robot_description" in corner.latest, 10.0)
    urdf = corner.latest["/robot_description"].data
    assert wait_until(lambda: "/joint_states" in corner.latest, 10.0)
    for name in corner.latest["/joint_states"].name:
        assert f'joint name="{name}"' in urdf


def test_cmd_vel_moves_odom_and_ground_truth_consistently(corner):
    corner.reset(seed=3, **FACING, start_distance=2.0)
    start = corner.history["/sim/ground_truth/base"][0].pose
    drive = Twist()
    drive.linear.x, drive.angular.z = 0.3, 0.4
    corner.wait_sim(2.5, drive=drive)
    corner.wait_sim(0.8)  # stops after cmd_vel_timeout
    end = corner.latest["/sim/ground_truth/base"].pose
    odom = corner.latest["/odom"].pose.pose
    yaw0 = yaw_of(start.orientation)
    dx, dy = end.position.x - start.position.x, end.position.y - start.position.y
    local = np.array([math.cos(yaw0) * dx + math.sin(yaw0) * dy, -math.sin(yaw0) * dx + math.cos(yaw0) * dy])
    assert np.linalg.norm(local) > 0.5
    np.testing.assert_allclose([odom.position.x, odom.position.y], local, atol=0.03 + 0.05 * np.linalg.norm(local))
    turned = yaw_of(end.orientation) - yaw0
    assert yaw_of(odom.orientation) == pytest.approx(turned, abs=0.05 + 0.05 * abs(turned))
    assert abs(corner.latest["/odom"].twist.twist.linear.x) < 0.02


def test_laser_sees_the_box_and_the_side_walls_at_their_ranges(corner):
    corner.reset(**FACING, start_distance=1.5)
    scan = corner.latest["/scan"]
    angles = scan.angle_min + scan.angle_increment * np.arange(len(scan.ranges))
    ranges = np.array(scan.ranges)
    base_x = 2.4 - 1.5
    ahead = ranges[np.argmin(abs(angles))]
    assert ahead == pytest.approx(2.3 - (base_x + 0.05), abs=0.03)  # box face at x = 2.3
    for side in (math.pi / 2, -math.pi / 2):
        assert ranges[np.argmin(abs(angles - side))] == pytest.approx(2.5, abs=0.03)  # walls at y = +-2.5


def test_laser_sees_the_platform_obstacles(platform):
    platform.reset(seed=4)
    scan = platform.latest["/scan"]
    base = platform.latest["/sim/ground_truth/base"].pose
    yaw = yaw_of(base.orientation)
    laser = np.array([base.position.x, base.position.y]) + 0.26 * np.array([math.cos(yaw), math.sin(yaw)])
    world = make_world("platform", {"seed": 4})  # the same seeded layout, to know where obstacles are
    try:
        import pybullet as p
        obstacles = [p.getAABB(b, physicsClientId=world.client) for b in world.obstacles]
    finally:
        world.close()
    angles = scan.angle_min + scan.angle_increment * np.arange(len(scan.ranges))
    seen = 0
    for lo, hi in obstacles:
        centre = 0.5 * (np.array(lo[:2]) + np.array(hi[:2]))
        half = 0.5 * (hi[0] - lo[0])
        bearing = math.atan2(centre[1] - laser[1], centre[0] - laser[0]) - yaw
        bearing = math.atan2(math.sin(bearing), math.cos(bearing))
        if abs(bearing) > 0.5 * (scan.angle_max - scan.angle_min):
            continue
        distance = float(np.linalg.norm(centre - laser))
        measured = scan.ranges[int(np.argmin(abs(angles - bearing)))]
        assert measured <= distance - half + 0.03  # never seen through
        seen += measured >= distance - math.sqrt(2) * half - 0.03
    assert seen >= 1


def test_pressing_the_palm_on_the_box_raises_its_wrench_and_releasing_drops_it(corner):
    arm = 0.3
    base_x = 2.3 - (0.12 + 0.30 * math.cos(arm)) - 0.3
    corner.reset(**FACING, start_distance=2.4 - base_x)
    corner.command(arm_joint=arm)
    corner.wait_sim(0.5)
    corner.command(palm_joint=-1.5)
    corner.wait_sim(1.5)
    assert abs(corner.latest["/palm/heel/wrench"].wrench.force.z) < 1.0
    forward, back = Twist(), Twist()
    forward.linear.x, back.linear.x = 0.15, -0.15
    corner.wait_sim(2.5, drive=forward)
    assert corner.latest["/palm/heel/wrench"].wrench.force.z < -1.0  # above the 1 N contact threshold
    assert corner.latest["/palm/heel/wrench"].header.frame_id == "palm_link"
    corner.wait_sim(1.0, drive=back)
    assert abs(corner.latest["/palm/heel/wrench"].wrench.force.z) < 1.0
    assert abs(corner.latest["/palm/tips/wrench"].wrench.force.z) < 1.0


def test_detection_spread_grows_with_distance_and_matches_its_covariance(corner):
    spreads = []
    for distance in (1.0, 3.0):
        corner.reset(**FACING, start_distance=distance, detection_rate=50.0)
        assert wait_until(lambda: len(corner.history["/object/detection"]) >= 60, 20.0)
        samples = corner.history["/object/detection"][:60]
        xyz = np.array([[m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z] for m in samples])
        truth = np.array([distance, 0.0, 0.15])
        measured = np.sqrt(((xyz - xyz.mean(axis=0)) ** 2).mean())
        modelled = math.sqrt(np.mean([np.mean(np.array(m.pose.covariance)[[0, 7, 14]]) for m in samples]))
        assert measured == pytest.approx(modelled, rel=0.25)
        np.testing.assert_allclose(xyz.mean(axis=0), truth, atol=4 * modelled)
        assert samples[0].header.frame_id == "base_link"
        spreads.append(measured)
    assert spreads[1] > 1.5 * spreads[0]
    assert all(r.successful for r in corner.set_params(detection_rate=5.0))


def test_reset_with_the_same_seed_gives_the_same_start(platform):
    def start(seed):
        platform.reset(seed=seed)
        p = platform.history["/sim/ground_truth/base"][0].pose
        return np.array([p.position.x, p.position.y, yaw_of(p.orientation)])
    first = start(11)
    drive = Twist()
    drive.linear.x = 0.3
    platform.wait_sim(1.0, drive=drive)
    np.testing.assert_allclose(start(11), first, atol=1e-4)
    assert np.linalg.norm(start(12) - first) > 1e-3


def test_invalid_commands_and_parameters_are_refused(corner):
    corner.reset()
    corner.command(arm_joint=0.2)
    corner.wait_sim(1.0)
    held = corner.joints()["arm_joint"]
    assert held == pytest.approx(0.2, abs=0.02)
    corner.command(arm_joint=2.0)  # outside the limits
    corner.command(elbow_joint=0.1)  # unknown
    corner.command(arm_joint=math.nan)
    corner.joint_command.publish(JointState(name=["arm_joint", "palm_joint"], position=[0.5]))
    corner.wait_sim(1.0)
    assert corner.joints()["arm_joint"] == pytest.approx(held, abs=0.01)
    results = {
        "range": corner.set_params(real_time_factor=-1.0),
        "consistency": corner.set_params(scan_range_min=0.9, scan_range_max=0.6),
        "read-only": corner.set_params(scenario="platform"),
        "type": corner.set_params(box_mass="heavy"),
    }
    for label, result in results.items():
        assert not any(r.successful for r in result), label
        assert all(r.reason for r in result), label
    assert "scan_range_min" in results["consistency"][0].reason
    assert corner.set_params(box_mass=0.7)[0].successful
    assert corner.now() > 0 and corner.call("/sim/reset").success  # still running


def test_pause_stops_sim_time_and_resume_restarts_it(corner):
    assert corner.call("/sim/pause").success
    time.sleep(0.3)
    paused_at = corner.now()
    time.sleep(0.5)
    assert corner.now() == paused_at
    assert corner.call("/sim/resume").success
    assert wait_until(lambda: corner.now() > paused_at + 0.5, 10.0)
