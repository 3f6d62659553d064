"""sim_bridge node: the PyBullet worlds (sim_bridge.worlds) emulated as robot hardware over ROS 2.

A thin wrapper: the main thread steps physics at the fixed 240 Hz step, paced in wall time for
`real_time_factor`, and publishes each stream at its own sim-time rate; an executor thread serves
commands, services and parameter updates. Every stamp is sim time.
"""

from __future__ import annotations

import math
import os
import signal
import threading
import time
from collections import Counter

import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, Twist, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, LaserScan
from std_msgs.msg import String
from std_srvs.srv import Trigger
from tf2_msgs.msg import TFMessage

from palm_common.params import ParamSpec, ProjectNode, exit_on_bad_parameter
from palm_common.qos import COMMAND_QOS, LATCHED_QOS, STREAM_QOS
from palm_common.process import exit_now, wait_for_start_gate
from palm_common.spin import make_executor, spin_until_shutdown
from palm_common.throttle import ReasonThrottle
from sim_bridge import world_params
from sim_bridge.pacing import Pacer
from sim_bridge.published import published_line
from palm_common.dds_profile import with_stream_profile
from palm_common.cdr import time_of
from sim_bridge.sensors import scan_angles
from sim_bridge.stream_messages import StreamMessages
from sim_bridge.transforms import RobotTf
from sim_bridge.world_params import float_param
from sim_bridge.worlds import make_world, urdf_path

NODE_PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec(
        "scenario",
        "corner",
        "World and robot: corner (palm paper) or platform (refinement paper)",
        choices=world_params.SCENARIOS,
        read_only=True,
    ),
    ParamSpec(
        "gui", False, "Open the PyBullet GUI instead of running headless (DIRECT)", read_only=True
    ),
    ParamSpec(
        "start_paused",
        False,
        "Start paused: sim time begins at /sim/resume (the bringup does so once the recorder is "
        "subscribed to every stream, so the bag holds the trial from its start)",
        read_only=True,
    ),
    float_param(
        "real_time_factor",
        8.0,
        0.0,
        100.0,
        "Sim seconds per wall second; 0 runs as fast as possible "
        "(the one default of the project: bringup, trials and tests leave it alone)",
    ),
    float_param(
        "clock_rate",
        100.0,
        1.0,
        240.0,
        "/clock rate [Hz sim time]: as high as the fastest stream, so a sim-time node's clock (the "
        "recorder's log_time) is right to the step of every message",
    ),
    float_param("joint_state_rate", 100.0, 1.0, 240.0, "/joint_states rate [Hz sim time]"),
    float_param("odom_rate", 50.0, 1.0, 240.0, "/odom rate [Hz sim time]"),
    float_param("scan_rate", 10.0, 0.5, 60.0, "/scan rate [Hz sim time]"),
    float_param("detection_rate", 5.0, 0.5, 60.0, "/object/detection rate [Hz sim time]"),
    float_param("wrench_rate", 50.0, 1.0, 240.0, "Palm wrench rate, each sensor [Hz sim time]"),
    float_param(
        "tf_rate",
        20.0,
        0.0,
        240.0,
        "/tf rate [Hz sim time]: one TFMessage of world -> odom -> base_link, every moving joint "
        "and world -> box; the refining policy places its palms from it, so with a policy keep it "
        "at or above the policy's rate (0 publishes none: the policy then refuses every start, "
        "'no recent data on: tf'; for measuring the simulator without /tf)",
    ),
    float_param(
        "ground_truth_rate",
        20.0,
        1.0,
        240.0,
        "/sim/ground_truth/* rate [Hz sim time] (evaluation only: paths and stage-end poses)",
    ),
    float_param(
        "cmd_vel_timeout",
        0.5,
        0.05,
        10.0,
        "The base stops when /cmd_vel is older than this [s sim time]",
    ),
)
PLANAR = (0, 1, 5)  # x, y, yaw in a 6x6 pose covariance
ACK_WAIT = 2.0  # s a clean stop (SIGINT) waits for the streams' reliable subscribers' acks
STREAMS = ("clock", "joint_state", "odom", "scan", "detection", "wrench", "ground_truth", "tf")


def stamp(t: float) -> Time:
    sec, nanosec = time_of(t)
    return Time(sec=sec, nanosec=nanosec)


def pose_stamped(t: float, frame: str, pose) -> PoseStamped:
    msg = PoseStamped()
    msg.header.stamp, msg.header.frame_id = stamp(t), frame
    (msg.pose.position.x, msg.pose.position.y, msg.pose.position.z) = (float(v) for v in pose[0])
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in pose[1])
    return msg


class SimBridge(ProjectNode):
    """Publishes the sensors of a sim_bridge world and applies /cmd_vel and /joint_command."""

    def __init__(self) -> None:
        # The simulator is the clock: it stamps with its world's time and never follows /clock
        # (a node on sim time would subscribe to its own /clock at its full rate).
        super().__init__(
            "sim_bridge",
            sim_time_default=False,
            parameter_overrides=[Parameter("use_sim_time", value=False)],
        )
        # the scenario first: the world's defaults depend on it
        scenario = self.declare_table(NODE_PARAMETERS[:1])["scenario"]
        self.settings = {
            "scenario": scenario,
            **self.declare_table(
                NODE_PARAMETERS[1:], apply=lambda changes: self.settings.update(changes)
            ),
        }
        world_values = self.declare_table(
            world_params.WORLD_PARAMETERS,
            scenario=scenario,
            check=lambda values: world_params.validate(values, scenario),
            apply=self._apply_world,
        )
        self.lock = threading.Lock()
        self.world = make_world(scenario, world_values, gui=self.settings["gui"])
        problem = self.world.start_problem()
        if problem:
            self.world.close()
            raise self.refuse_start(problem)
        self.accepted = self._start_values()
        self.paused = self.settings["start_paused"]
        self.last_cmd_vel = -math.inf
        self.next_due = dict.fromkeys(STREAMS, 0.0)
        self.published: Counter[str] = Counter()

        pub = self.create_publisher
        self.clock_pub = pub(Clock, "/clock", STREAM_QOS)
        self.joint_pub = pub(JointState, "/joint_states", STREAM_QOS)
        self.odom_pub = pub(Odometry, "/odom", STREAM_QOS)
        self.scan_pub = pub(LaserScan, "/scan", STREAM_QOS)
        self.detection_pub = pub(PoseWithCovarianceStamped, "/object/detection", STREAM_QOS)
        self.wrench_pubs = {
            name: pub(WrenchStamped, f"/{name}/wrench", STREAM_QOS)
            for name in self.world.wrench_sensors
        }
        self.truth_pubs = {
            name: pub(PoseStamped, f"/sim/ground_truth/{name}", STREAM_QOS)
            for name in self.world.ground_truth()
        }
        self.messages = StreamMessages(
            {name: name.split("/")[0] + "_link" for name in self.world.wrench_sensors}
        )
        self.stream_pubs = [
            self.clock_pub,
            self.joint_pub,
            self.odom_pub,
            self.scan_pub,
            self.detection_pub,
            *self.wrench_pubs.values(),
            *self.truth_pubs.values(),
        ]
        urdf_xml = urdf_path(self.world.urdf).read_text()
        description = pub(String, "/robot_description", LATCHED_QOS)
        description.publish(String(data=urdf_xml))
        # /tf and /tf_static as robot_state_publisher and odometry would (sim_bridge.transforms)
        self.robot_tf = RobotTf(urdf_xml)
        self.tf_pub = pub(TFMessage, "/tf", STREAM_QOS)
        self.stream_pubs.append(self.tf_pub)
        self.tf_static_pub = pub(TFMessage, "/tf_static", LATCHED_QOS)
        start = stamp(self.world.time)
        self.tf_static_pub.publish(self.robot_tf.static_message(start.sec, start.nanosec))
        self.refusals = ReasonThrottle(self.get_logger())  # per reason: none hides another
        self.create_subscription(Twist, "/cmd_vel", self._on_cmd_vel, COMMAND_QOS)
        self.create_subscription(JointState, "/joint_command", self._on_joint_command, COMMAND_QOS)
        self.create_service(Trigger, "/sim/reset", self._on_reset)
        self.create_service(Trigger, "/sim/pause", self._on_pause)
        self.create_service(Trigger, "/sim/resume", self._on_resume)
        self.get_logger().info(
            f"scenario '{scenario}', seed {world_values['seed']}, "
            f"real_time_factor {self.settings['real_time_factor']}"
        )

    # -- inputs -----------------------------------------------------------------------------
    def _apply_world(self, changes: dict) -> None:
        """World values the table's check accepted: live ones act now, the others at a reset."""
        with self.lock:
            self.world.update_params(changes)  # the same check, on the same values: accepted

    def _on_cmd_vel(self, msg: Twist) -> None:
        if not (math.isfinite(msg.linear.x) and math.isfinite(msg.angular.z)):
            self.refusals.warning("refused /cmd_vel: not finite")
            return
        with self.lock:
            self.world.command_base(msg.linear.x, msg.angular.z)
            self.last_cmd_vel = self.world.time

    def _on_joint_command(self, msg: JointState) -> None:
        with self.lock:
            reason = self.world.command_joints(msg.name, msg.position, msg.velocity, msg.effort)
        if reason:
            self.refusals.warning(f"refused /joint_command: {reason}")

    def _start_values(self) -> dict:
        """The world parameters a reset applies (geometry, friction, start pose, seed)."""
        return {n: v for n, v in self.world.params.items() if not world_params.SPECS[n].live}

    def _on_reset(self, request, response):
        with self.lock:
            try:
                self.world.reset()
            except ValueError as error:
                response.success, response.message = False, str(error)
                self.get_logger().warning(f"/sim/reset refused: {error}")
                return response
            problem = self.world.start_problem()
            refused = (
                {n: v for n, v in self._start_values().items() if v != self.accepted[n]}
                if problem
                else {}
            )
            if problem:  # never leave the robot inside a wall: back to the last accepted start
                self.world.update_params({n: self.accepted[n] for n in refused})
                self.world.reset()
            self.accepted = self._start_values()
            self.last_cmd_vel = -math.inf
            self.next_due = dict.fromkeys(STREAMS, self.world.time)
            (x, y, _), orn = self.world.ground_truth()["base"]
            yaw = 2.0 * math.atan2(orn[2], orn[3])
        if problem:
            # the parameters say what runs: the refused start values are set back too
            self.set_parameters([Parameter(n, value=self.accepted[n]) for n in refused])
            response.success = False
            response.message = (
                f"refused: {problem}; restarted from the last accepted start instead"
                + (f" ({', '.join(sorted(refused))} set back)" if refused else "")
            )
            self.get_logger().warning(f"/sim/reset {response.message}")
            return response
        response.success = True
        response.message = (
            f"trial seed {self.world.params['seed']} from t {self.world.time:.4f} s: "
            f"robot at x {x:.3f} y {y:.3f} yaw {yaw:.3f}"
        )
        self.get_logger().info(response.message)
        return response

    def _on_pause(self, request, response):
        self.paused = True
        response.success, response.message = True, f"paused at t = {self.world.time:.3f} s"
        return response

    def _on_resume(self, request, response):
        was = self.paused
        self.paused = False
        response.success, response.message = True, "resumed" if was else "was not paused"
        return response

    # -- loop -------------------------------------------------------------------------------
    def run(self, stop: threading.Event) -> None:
        """Step and publish until `stop` or shutdown, paced to real_time_factor in wall time."""
        pacer = Pacer()
        while rclpy.ok() and not stop.is_set():
            if self.paused:
                stop.wait(0.01)
                pacer.restart()
                continue
            with self.lock:
                if self.world.time - self.last_cmd_vel > self.settings["cmd_vel_timeout"]:
                    self.world.command_base(0.0, 0.0)
                self.world.step()
                self._publish_due()
                now_sim = self.world.time
            factor = self.settings["real_time_factor"]
            warning = pacer.behind(now_sim, factor)
            if warning:
                self.get_logger().warning(warning)
            delay = pacer.delay(now_sim, factor)
            if delay > 0.0:
                stop.wait(delay)

    def _due(self, stream: str, rate: float) -> bool:
        t = self.world.time
        if t + 1e-9 < self.next_due[stream]:
            return False
        self.next_due[stream] = max(self.next_due[stream] + 1.0 / rate, t)
        return True

    def _publish_due(self) -> None:
        s, t, messages = self.settings, self.world.time, self.messages
        now = time_of(t)
        if self._due("clock", s["clock_rate"]):
            self._send(self.clock_pub, messages.clock(now))
        if self._due("joint_state", s["joint_state_rate"]):
            self._send(self.joint_pub, messages.joint_state(now, *self.world.joint_states()))
        if self._due("odom", s["odom_rate"]):
            self._send(self.odom_pub, messages.odometry(now, self.world.robot.odometry))
        if self._due("scan", s["scan_rate"]):
            prm = self.world.params
            self._send(
                self.scan_pub,
                messages.scan(
                    now,
                    scan_angles(prm),
                    1.0 / s["scan_rate"],
                    (prm["scan_range_min"], prm["scan_range_max"]),
                    self.world.scan(),
                ),
            )
        if self._due("detection", s["detection_rate"]):
            detection = self.world.detect()
            if detection is not None:
                msg = PoseWithCovarianceStamped()
                msg.header.stamp, msg.header.frame_id = stamp(t), "base_link"
                msg.pose.pose = pose_stamped(
                    t, "", (detection.position, detection.orientation)
                ).pose
                msg.pose.covariance = detection.covariance.flatten().tolist()
                self._send(self.detection_pub, msg)
        if self._due("wrench", s["wrench_rate"]):
            for name, wrench in self.world.palm_wrenches().items():
                self._send(self.wrench_pubs[name], messages.wrench(now, name, wrench))
        if self._due("ground_truth", s["ground_truth_rate"]):
            for name, pose in self.world.ground_truth().items():
                self._send(self.truth_pubs[name], messages.ground_truth(now, pose))
        if s["tf_rate"] > 0.0 and self._due("tf", s["tf_rate"]):
            self._send(self.tf_pub, self._transforms(now))

    def _send(self, publisher, msg) -> None:
        publisher.publish(msg)
        self.published[publisher.topic_name] += 1

    def finish_streams(self, timeout: float) -> None:
        """Waits (bounded) until reliable subscribers (a recorder) acknowledged every stream
        message, then logs the counts published, so a bag can be checked against them."""
        start = time.monotonic()
        pending = [
            p.topic_name
            for p in self.stream_pubs
            if not p.wait_for_all_acked(
                Duration(seconds=max(0.0, start + timeout - time.monotonic()))
            )
        ]
        self.get_logger().info(
            published_line(self.published)
            + (
                f"; not acknowledged within {timeout} s: {' '.join(pending)}"
                if pending
                else f"; all acknowledged in {time.monotonic() - start:.2f} s"
            )
        )

    def _transforms(self, now: tuple[int, int]) -> bytes:
        """The /tf message (CDR bytes) of this instant."""
        odo = self.world.robot.odometry
        names, q, _, _ = self.world.joint_states()
        return self.robot_tf.message(
            *now,
            self.world.robot.base_pose(),
            (odo.x, odo.y, odo.yaw),
            names,
            q,
            [self.world.box_pose()],
        )


def main(args=None) -> None:
    # SIGINT and SIGTERM end the stepping loop between two steps, so every stream message is
    # both published and counted (set explicitly: a background shell start would otherwise
    # leave SIGINT ignored). Before the loop runs, they still interrupt the start-up. SIGINT
    # then waits (bounded) for the subscribers' acknowledgements; SIGTERM, the bringup's stop of
    # a graph that lost a node, does not: the dead node may be the recorder, whose
    # acknowledgements never come (docs/bringup.md, "When a node is killed").
    stop = threading.Event()
    hurry = threading.Event()
    node = None

    def request_stop(signum, _frame) -> None:
        if signum == signal.SIGTERM:
            hurry.set()
        if node is None:
            raise KeyboardInterrupt
        stop.set()

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    with_stream_profile(os.environ)
    if not wait_for_start_gate():
        exit_now()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    executor = make_executor()
    spinner = threading.Thread(target=spin_until_shutdown, args=(executor,), daemon=True)
    try:
        with exit_on_bad_parameter():  # the finally below shuts rclpy down
            node = SimBridge()
        executor.add_node(node)
        spinner.start()
        node.run(stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None and rclpy.ok():
            node.finish_streams(timeout=0.0 if hurry.is_set() else ACK_WAIT)
        executor.shutdown(timeout_sec=2.0)
        rclpy.try_shutdown()  # wakes the spinning thread so it can be joined
        if spinner.is_alive():
            spinner.join(timeout=2.0)
        if node is not None:
            node.world.close()
    exit_now()  # counts logged, streams acknowledged, world closed: skip the finalization
