"""The refining-policy node: move-to-grasp as a refining sequence of controllers.

Thin glue around `refining_policy.policy.PolicyCore` (no rclpy): at each cycle (`rate`, sim time)
it takes its inputs from polled subscriptions (palm_common.inputs: no Python runs per received
message, which at the simulator's rates would be most of this node's CPU), decodes them into plain
data, steps the core and publishes its commands; the /plan_pickup call and the planner's
`wall_along_heading` are sent when the core asks and their answers go into the next cycle's inputs.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, Twist, WrenchStamped
from nav_msgs.msg import OccupancyGrid as GridMsg
from nav_msgs.msg import Odometry, Path
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.task import Future
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String
from std_srvs.srv import Trigger
from tf2_msgs.msg import TFMessage

from palm_common import cdr
from palm_common.inputs import Polled, PolledInputs
from palm_common.params import ProjectNode
from palm_common.qos import GRID_QOS, LATCHED_QOS, PUBLISH_QOS, STATE_QOS
from palm_common.spin import spin_node
from refining_policy.policy import (
    Answer,
    Commands,
    Inputs,
    PolicyCore,
    make_config,
)
from refining_policy.policy.config import PARAMETERS
from refining_policy.policy_messages import (
    detection_sample,
    diagnostics_message,
    parameters_answer,
    path_message,
    estimate_message,
    grid_message,
    odom_sample,
    pose_message,
    scan_sample,
    tf_sample,
    wrench_sample,
)


class RefiningPolicy(ProjectNode):
    """Sequences the controllers of Table III (or the corner table) from coarse to fine."""

    def __init__(self) -> None:
        super().__init__("refining_policy")
        self.core: PolicyCore | None = None  # until the start values are checked
        values = self.declare_table(PARAMETERS, check=self._config_problem, apply=self._configure)
        self.core = PolicyCore(make_config(values))
        publish = self.create_publisher
        self.state_pub = publish(String, "/refining_policy/state", STATE_QOS)
        self.result_pub = publish(String, "/refining_policy/result", LATCHED_QOS)
        self.grid_pub = publish(GridMsg, "/refining_policy/grid", GRID_QOS)
        self.path_pub = publish(Path, "/refining_policy/path", PUBLISH_QOS)
        self.estimate_pub = publish(PoseWithCovarianceStamped, "/object/estimate", PUBLISH_QOS)
        self.diag_pub = publish(DiagnosticArray, "/diagnostics", PUBLISH_QOS)
        self.mode_pub = publish(String, "/controller/mode", PUBLISH_QOS)
        self.target_pub = publish(PoseStamped, "/controller/target", PUBLISH_QOS)
        self.cpath_pub = publish(Path, "/controller/path", PUBLISH_QOS)
        self.cmd_pub = publish(Twist, "/cmd_vel", PUBLISH_QOS)

        # Depths: every odometry sample counts (speeds, drift, the pose history), so does every
        # wrench sample (the contact switches' release time); /tf and scan are only sampled.
        # The palms come from /tf (20 Hz) and /tf_static, not from the 100 Hz /joint_states: DDS
        # would deliver all 100 a second to a node that takes one of ten (docs/performance.md).
        self.inputs = PolledInputs(self)
        subscribe = self.inputs.subscribe
        self.odom = subscribe(Odometry, "/odom", 50, raw=True)
        self.tf = subscribe(TFMessage, "/tf", 1, raw=True)
        self.scan = subscribe(LaserScan, "/scan", 1, raw=True)
        self.detections = subscribe(PoseWithCovarianceStamped, "/object/detection", 10, raw=True)
        self.status = subscribe(DiagnosticStatus, "/controller/status", 20, reliable=True, raw=True)
        self.wrenches: dict[str, Polled] = {}  # after /robot_description names the palms
        self.create_subscription(String, "/robot_description", self._on_description, LATCHED_QOS)
        self.create_subscription(
            TFMessage,
            "/tf_static",
            lambda data: self.core.set_static_transforms(tf_sample(data)),
            LATCHED_QOS,
            raw=True,
        )
        self.create_service(Trigger, "/refining_policy/start", self._on_start)
        self.create_service(Trigger, "/refining_policy/cancel", self._on_cancel)
        self.plan_client = self.create_client(Trigger, "/plan_pickup")
        self.planner_params = AsyncParameterClient(self, "palm_planner")  # corner: the wall
        self.pending: list[tuple[int, Future, Callable]] = []  # requests of the core in flight

        self.state_pub.publish(String(data="idle"))
        self.timer = self.create_timer(1.0 / self.core.cfg["rate"], self._tick)
        self.watchdog = self.create_timer(
            0.5,
            lambda: self._publish(self.core.watch_clock(self.now(), time.monotonic())),
            clock=rclpy.clock.Clock(),
        )  # wall time: sim time may stop
        self.diag_timer = self.create_timer(1.0, self._publish_diagnostics)

    # -- parameters ---------------------------------------------------------------------------
    def _config_problem(self, values: dict) -> str | None:
        """Why the table's values cannot run (the core's whole check), or None."""
        if self.core is not None and values["rate"] != self.core.cfg["rate"]:
            return "rate is fixed at start-up"  # the cycle timer's period
        try:
            make_config(values)
        except ValueError as exc:
            return str(exc)
        return None

    def _configure(self, _changes: dict) -> None:
        self.core.configure(
            make_config({s.name: self.get_parameter(s.name).value for s in PARAMETERS})
        )

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_description(self, msg: String) -> None:
        refused = self.core.set_robot(msg.data)
        if refused:
            self.get_logger().warning(refused)
        for sensor in self.core.world.sensors:
            if sensor not in self.wrenches:
                self.wrenches[sensor] = self.inputs.subscribe(
                    WrenchStamped, f"/{sensor}/wrench", 20, raw=True
                )

    def _tick(self) -> None:
        done = [p for p in self.pending if p[1].done()]
        self.pending = [p for p in self.pending if p not in done]
        answers = [Answer(request, *decode(future.result())) for request, future, decode in done]
        self._publish(self.core.step(self.now(), self._take_inputs(answers)))

    def _take_inputs(self, answers: list[Answer]) -> Inputs:
        """Everything polled since the last take, as the core's Inputs."""
        return Inputs(
            wall_time=time.monotonic(),
            odom=[odom_sample(m) for m in self.odom.take_all()],
            tf=tf_sample(self.tf.take_latest()),
            wrenches=[
                wrench_sample(sensor, m)
                for sensor, polled in self.wrenches.items()
                for m in polled.take_all()
            ],
            scan=scan_sample(self.scan.take_latest()),
            detections=[detection_sample(m) for m in self.detections.take_all()],
            status=[cdr.diagnostic_status(m)[3] for m in self.status.take_all()],
            plan_service_ready=self.plan_client.service_is_ready(),
            answers=answers,
        )

    def _on_start(self, _req, response):
        response.success, response.message = self.core.start(self.now(), self._take_inputs([]))
        if response.success:
            self.get_logger().info(response.message)
        else:
            self.get_logger().warning(f"start refused: {response.message}")
        return response

    def _on_cancel(self, _req, response):
        response.success, response.message, out = self.core.cancel(self.now())
        if not response.success:
            self.get_logger().warning(f"cancel refused: {response.message}")
        self._publish(out)
        return response

    def _publish(self, out: Commands) -> None:
        log = self.get_logger()
        for level, text in out.logs:  # one call per severity: rclpy refuses two at one call site
            if level == "error":
                log.error(text)
            elif level == "warning":
                log.warning(text)
            else:
                log.info(text)
        for name in out.states:
            self.state_pub.publish(String(data=name))
        stamp = self.get_clock().now().to_msg()
        if out.target is not None:
            self.target_pub.publish(pose_message(out.target.position, out.target.yaw, stamp))
        if out.path is not None:
            msg = path_message(out.path, stamp)
            self.path_pub.publish(msg)
            self.cpath_pub.publish(msg)
        if out.grid is not None:
            self.grid_pub.publish(grid_message(out.grid, stamp))
        if out.mode is not None:
            self.mode_pub.publish(String(data=out.mode))
        if out.estimate is not None:
            self.estimate_pub.publish(estimate_message(out.estimate, stamp))
        for _ in range(3 if out.stop_base else 0):  # belt and braces next to mode hold
            self.cmd_pub.publish(Twist())
        if out.result is not None:
            self.result_pub.publish(String(data=json.dumps(out.result)))
        if out.call_plan is not None:
            future = self.plan_client.call_async(Trigger.Request())
            self.pending.append((out.call_plan, future, lambda r: (r.success, r.message)))
        if out.set_planner_wall is not None:
            request, wall = out.set_planner_wall
            future = self.planner_params.set_parameters(
                [Parameter("wall_along_heading", value=wall)]
            )
            self.pending.append((request, future, parameters_answer))

    def _publish_diagnostics(self) -> None:
        stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(diagnostics_message(*self.core.diagnostics(), stamp))

    def destroy_node(self) -> None:
        self.inputs.destroy()
        super().destroy_node()


def main(args=None) -> None:
    spin_node(RefiningPolicy, args)
