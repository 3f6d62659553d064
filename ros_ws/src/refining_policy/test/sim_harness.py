"""Shared DDS test harness: the simulator and the controller as child processes, and a probe.

The probe plays the policy (publishes /controller/mode, /target, /path, /palm_planner/plan) and
the evaluator (reads /controller/status, palm wrenches and /sim/ground_truth/*).
"""

from __future__ import annotations

import threading
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry, Path as PathMsg
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from scipy.spatial.transform import Rotation
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from palm_common.process import NodeProcess, isolated_environment, wait_until

RELIABLE = QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
SENSORS = QoSProfile(depth=20, reliability=ReliabilityPolicy.BEST_EFFORT)
TRUTH = ("base", "box", "left_palm", "right_palm", "palm")


class Probe(Node):
    def __init__(self, palms: tuple[str, ...], context) -> None:
        super().__init__("controller_test_probe", context=context)
        self.lock = threading.Lock()
        self.status: DiagnosticStatus | None = None
        self.statuses: list[DiagnosticStatus] = []
        self.truth: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.base_track: list[np.ndarray] = []  # every ground-truth base position received
        self.odom_track: list[tuple[float, float, float]] = []  # every odometry pose received
        self.forces: dict[str, float] = {}
        self.odom: tuple[float, float, float] | None = None
        self.on_wrench = None
        self.mode_pub = self.create_publisher(String, "/controller/mode", RELIABLE)
        self.target_pub = self.create_publisher(PoseStamped, "/controller/target", RELIABLE)
        self.path_pub = self.create_publisher(PathMsg, "/controller/path", RELIABLE)
        self.plan_pub = self.create_publisher(JointTrajectory, "/palm_planner/plan", LATCHED)
        self.create_subscription(DiagnosticStatus, "/controller/status", self._on_status, RELIABLE)
        self.create_subscription(Odometry, "/odom", self._on_odom, SENSORS)
        for name in TRUTH:
            self.create_subscription(
                PoseStamped,
                f"/sim/ground_truth/{name}",
                lambda m, n=name: self._on_truth(n, m),
                SENSORS,
            )
        for palm in palms:
            for sensor in ("heel", "tips"):
                key = f"{palm}/{sensor}"
                self.create_subscription(
                    WrenchStamped, f"/{key}/wrench", lambda m, k=key: self._on_wrench(k, m), SENSORS
                )

    def _on_status(self, msg: DiagnosticStatus) -> None:
        with self.lock:
            self.status = msg
            self.statuses.append(msg)

    def _on_odom(self, msg: Odometry) -> None:
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        self.odom = (p.x, p.y, Rotation.from_quat([q.x, q.y, q.z, q.w]).as_euler("xyz")[2])
        self.odom_track.append(self.odom)

    def _on_truth(self, name: str, msg: PoseStamped) -> None:
        p, q = msg.pose.position, msg.pose.orientation
        self.truth[name] = (
            np.array([p.x, p.y, p.z]),
            Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix(),
        )
        if name == "base":
            self.base_track.append(self.truth[name][0])

    def _on_wrench(self, key: str, msg: WrenchStamped) -> None:
        self.forces[key] = -msg.wrench.force.z
        if self.on_wrench is not None:
            self.on_wrench(key, -msg.wrench.force.z)

    # -- helpers for tests ---------------------------------------------------------------------
    def values(self) -> dict[str, str]:
        with self.lock:
            return {kv.key: kv.value for kv in self.status.values} if self.status else {}

    def send_mode(self, mode: str) -> None:
        self.mode_pub.publish(String(data=mode))

    def send_path(self, points_xy: np.ndarray) -> None:
        """A nav_msgs/Path in odom through the given (x, y) points, each pose facing the next."""
        msg = PathMsg()
        msg.header.frame_id = "odom"
        yaws = np.arctan2(*np.diff(points_xy, axis=0).T[::-1])
        for (x, y), yaw in zip(points_xy, np.append(yaws, yaws[-1])):
            pose = PoseStamped()
            pose.header.frame_id = "odom"
            pose.pose.position.x, pose.pose.position.y = float(x), float(y)
            pose.pose.orientation.z, pose.pose.orientation.w = (
                float(np.sin(yaw / 2)),
                float(np.cos(yaw / 2)),
            )
            msg.poses.append(pose)
        self.path_pub.publish(msg)

    def send_target(self, frame: str, position, rotation=np.eye(3)) -> None:
        msg = PoseStamped()
        msg.header.frame_id = frame
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in position)
        q = Rotation.from_matrix(rotation).as_quat()
        o = msg.pose.orientation
        o.x, o.y, o.z, o.w = (float(v) for v in q)
        self.target_pub.publish(msg)

    def in_base(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Ground-truth pose of `name` in the robot's base_link (for tests only)."""
        pb, rb = self.truth["base"]
        p, r = self.truth[name]
        return rb.T @ (p - pb), rb.T @ r

    def mode_status(self, mode: str, converged: bool | None = None) -> bool:
        v = self.values()
        if v.get("mode") != mode:
            return False
        return converged is None or v.get("converged") == ("true" if converged else "false")


@contextmanager
def running(
    scenario: str,
    sim_parameters: dict,
    controller_parameters: dict,
    domain_id: int,
    log_dir: Path,
    palms: tuple[str, ...],
):
    """Start sim + controller, yield a spinning Probe, always stop everything."""
    env = isolated_environment(domain_id)
    sim = NodeProcess(
        "sim_bridge",
        "sim_bridge",
        env=env,
        log_path=log_dir / "sim.log",
        parameters={"scenario": scenario, **sim_parameters},
    )
    ctl = NodeProcess(
        "refining_policy",
        "controller",
        env=env,
        log_path=log_dir / "controller.log",
        parameters={"use_sim_time": True, **controller_parameters},
    )
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    executor = SingleThreadedExecutor(context=ctx)
    procs, thread, probe = [], None, None
    try:
        procs.append(sim.start())
        procs.append(ctl.start())
        probe = Probe(palms, ctx)
        executor.add_node(probe)
        thread = threading.Thread(target=executor.spin, daemon=True)
        thread.start()
        ok = wait_until(
            lambda: (
                probe.status is not None
                and probe.status.level == b"\x00"
                and "base" in probe.truth
                and probe.odom is not None
            ),
            60.0,
        )
        if not ok:
            raise RuntimeError(f"controller not up: status {probe.status}; see {log_dir}")
        yield probe
    finally:
        for proc in reversed(procs):
            proc.stop()
        executor.shutdown(timeout_sec=2.0)
        if thread is not None:
            thread.join(timeout=5.0)
        if probe is not None:
            probe.destroy_node()
        rclpy.try_shutdown(context=ctx)
