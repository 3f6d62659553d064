"""The refining-policy node: move-to-grasp as a refining sequence of controllers.

Thin glue: each cycle it turns sensor data into a `Situation`, asks the state table which state
the robot is in, and tells the controller node which controller to run with which reference.
The algorithms live in state_table, occupancy, nurbs_path, approach_object and estimator.
"""
from __future__ import annotations

import dataclasses
import json
import math
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, Twist, WrenchStamped
from nav_msgs.msg import OccupancyGrid as GridMsg
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import JointState, LaserScan
from std_msgs.msg import String
from std_srvs.srv import Trigger

from refining_policy.approach_object import (ApproachParams, ArrivalWatch, approach_reference,
                                             facing_frame, front_pose, wrap)
from refining_policy.base_control import MotionWindow
from refining_policy.corner_stages import box_from_touch, near_edge_target, wall_x_in_odom
from refining_policy.controllers import box_in_base, palm_references, squeeze_frame
from refining_policy.estimator import EstimatorParams, ObjectEstimator, PoseHistory, TouchContact
from refining_policy.kinematics import Kinematics
from refining_policy.messages import yaw_of
from refining_policy.nurbs_path import PathParams, approach_path
from refining_policy.occupancy import GridSpec, Scan, build_grid, to_ros_data
from palm_common.qos import COMMAND_QOS, GRID_QOS, LATCHED_QOS, PUBLISH_QOS, SENSOR_QOS, STATE_QOS
from refining_policy.state_table import TABLES, ContactSwitch, RefinementMonitor, Situation, Thresholds
from palm_common.spin import spin_node


STATES = {"platform": ("approach_region", "approach_object", "reach", "guarded_move", "comply", "lift"),
          "corner": ("approach_region", "approach_object", "guarded_move", "plan_pickup", "execute_plan")}

# name: (default, low, high, description). Floats unless the default is an int.
PARAMETERS = {
    "rate": (10.0, 1.0, 50.0, "policy cycle and replanning rate (Hz, sim time)"),
    "region_radius": (2.5, 0.5, 10.0, "Table III: approach_region runs farther than this from the object (m)"),
    "reach_radius": (0.7, 0.2, 3.0, "Table III: reach needs the base nearer than this (m)"),
    "palm_radius": (0.075, 0.02, 1.0, "Table III: guarded move needs each palm nearer than this to the centre "
                    "of the box side face it grasps (m)"),
    "pose_tolerance": (0.08, 0.005, 0.5, "base position error to the approach pose that counts as arrived (m)"),
    "heading_tolerance": (0.1, 0.005, 1.0, "base heading error to the approach pose that counts as arrived (rad)"),
    "lift_height": (0.10, 0.01, 0.5, "success: palms raised this much during lift (m)"),
    "hysteresis": (0.5, 0.0, 2.0, "a state already entered is left only when a threshold is exceeded by "
                   "this fraction (noise at a boundary is not a re-entry)"),
    "lift_margin": (0.02, 0.0, 0.2, "lift target above lift_height, so the goal is reached inside it (m)"),
    "standoff": (0.6, 0.2, 2.0, "Table II: final base distance in front of the object (m)"),
    "stopped_speed": (0.02, 0.001, 0.5, "base speed (m/s, turning counted at robot_half_width) below which "
                      "the base counts as stopped at the approach pose"),
    "stopped_time": (0.5, 0.0, 10.0, "the base speed is the largest odometry speed over this window, so a "
                     "turn reversing through zero is not a stop (s, sim)"),
    "stopped_max_gap": (0.25, 0.02, 10.0, "odometry stamps further apart than this inside the stopped_time "
                        "window (the policy stalled) leave the stop unseen: a state needing a stopped "
                        "base is not entered on it (s, sim)"),
    "via_distance": (1.5, 0.3, 5.0, "Table II: first via point distance from the object (m)"),
    "far_radius": (1.8, 0.4, 6.0, "Table II: state 1 farther than this (m)"),
    "corridor_half_width": (0.12, 0.01, 1.0, "Table II state 3: lateral half-width of the front corridor (m)"),
    "front_angle": (math.pi, -math.pi, math.pi, "object's front face normal in its own frame (rad)"),
    "grid_size": (10.0, 1.0, 40.0, "occupancy grid side, centred on the robot (m)"),
    "grid_resolution": (0.05, 0.01, 0.5, "occupancy grid cell (m)"),
    "robot_half_width": (0.35, 0.05, 1.5, "obstacles are grown by this (m)"),
    "min_turn_radius": (0.4, 0.05, 5.0, "NURBS path minimum turning radius (m)"),
    "box_size_x": (0.2032, 0.02, 1.0, "box size along its x (m)"),
    "box_size_y": (0.2032, 0.02, 1.0, "box size along its y (m)"),
    "box_size_z": (0.2794, 0.02, 1.0, "box height (m)"),
    "contact_threshold": (1.0, 0.05, 50.0, "normal force above which a sensor is in contact (N)"),
    "contact_release": (0.5, 0.0, 50.0, "normal force below which a contact is released (N)"),
    "contact_release_time": (0.3, 0.0, 5.0, "a contact is released only after its force stayed below "
                             "contact_release this long, so a dip of a few samples is not a loss (s, sim)"),
    "drift_per_metre": (0.02, 0.0, 1.0, "odometry drift std per metre travelled (m/sqrt(m))"),
    "touch_sigma": (0.005, 0.0005, 0.1, "touch measurement std along a face normal (m)"),
    "sensor_timeout": (2.0, 0.05, 30.0, "a needed sensor stream silent this long ends the trial (s, sim)"),
    "detection_timeout": (10.0, 0.1, 120.0, "no detection this long while navigating ends the trial "
                          "(the box leaves the camera's view while the base turns) (s, sim)"),
    "controller_timeout": (3.0, 0.05, 30.0, "/controller/status silent this long ends the trial (s, sim)"),
    "clock_timeout": (5.0, 0.5, 120.0, "sim time frozen this long (wall s) ends the trial"),
    "plan_timeout": (30.0, 0.5, 600.0, "wall seconds to wait for /plan_pickup"),
}
TIMEOUTS = {"approach_region": 120.0, "approach_object": 90.0, "reach": 30.0, "guarded_move": 30.0,
            "comply": 20.0, "lift": 30.0, "plan_pickup": 30.0, "execute_plan": 120.0}


def _stamp(header) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def palm_face_distance(palms_base: dict[str, np.ndarray], centre_odom: np.ndarray, yaw: float,
                       half_xy: tuple[float, float], robot: tuple[float, float, float]) -> float:
    """Table III's palm distance: the largest distance of a palm centre from the centre of the box
    side face it grasps (base_link), small only when the palms are beside the box, not merely
    near it. Faces as the controller assigns them (controllers.palm_references)."""
    box = box_in_base(centre_odom, Rotation.from_euler("z", yaw).as_matrix(), robot, 0.0)
    a, _ = squeeze_frame(box)
    half = abs(a @ box.rotation[:, 0]) * half_xy[0] + abs(a @ box.rotation[:, 1]) * half_xy[1]
    faces = palm_references(dataclasses.replace(box, half_width=float(half)), 0.0)
    gaps = [float(np.linalg.norm(p - faces[name][0])) for name, p in palms_base.items() if name in faces]
    return max(gaps, default=math.inf)


class RefiningPolicy(Node):
    """Sequences the controllers of Table III (or the corner table) from coarse to fine."""

    def __init__(self) -> None:
        super().__init__("refining_policy")
        self.declare_parameter("scenario", "platform", ParameterDescriptor(
            description="which refining table to run: platform or corner"))
        for name, (default, low, high, text) in PARAMETERS.items():
            self._declare_float(name, default, low, high, text)
        for state, default in TIMEOUTS.items():
            self._declare_float(f"timeout_{state}", default, 1.0, 3600.0, f"time limit of state {state} (s, sim)")
        self.declare_parameter("await_arrival", False, ParameterDescriptor(
            description="a state needing a stopped base is entered only once the controller has also "
                        "reported the turn-drive-turn goal reached (a base stopped by a stalled "
                        "controller is not at its goal)"))
        self.declare_parameter("max_path_iterations", 40, ParameterDescriptor(
            description="NURBS greedy repair iterations per cycle",
            integer_range=[IntegerRange(from_value=1, to_value=500, step=1)]))
        self.cfg = self._read_config({})
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.state_pub = self.create_publisher(String, "/refining_policy/state", STATE_QOS)
        self.result_pub = self.create_publisher(String, "/refining_policy/result", LATCHED_QOS)
        self.grid_pub = self.create_publisher(GridMsg, "/refining_policy/grid", GRID_QOS)
        self.path_pub = self.create_publisher(Path, "/refining_policy/path", PUBLISH_QOS)
        self.estimate_pub = self.create_publisher(PoseWithCovarianceStamped, "/object/estimate", PUBLISH_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", PUBLISH_QOS)
        self.mode_pub = self.create_publisher(String, "/controller/mode", PUBLISH_QOS)
        self.target_pub = self.create_publisher(PoseStamped, "/controller/target", PUBLISH_QOS)
        self.cpath_pub = self.create_publisher(Path, "/controller/path", PUBLISH_QOS)
        self.cmd_pub = self.create_publisher(Twist, "/cmd_vel", PUBLISH_QOS)

        self.odom: Odometry | None = None
        self.scan: LaserScan | None = None
        self.joints: JointState | None = None
        self.status: DiagnosticStatus | None = None
        self.kin: Kinematics | None = None
        self.forces: dict[str, float] = {}
        self.contacts: dict[str, bool] = {}
        self.contact_switches: dict[str, ContactSwitch] = {}
        self.seen: dict[str, float] = {}
        self.estimator = ObjectEstimator(self._estimator_params())
        self.last_odom_pose: tuple[float, float, float] | None = None
        self.odom_history = PoseHistory()  # by odometry stamp: detections use the pose they were taken at
        self.motion = MotionWindow()  # odometry speeds by stamp, for the stopped-base predicate
        self.arrival = ArrivalWatch()  # the controller's report that the turn-drive-turn goal is reached
        self.wrench_subs = []
        self.create_subscription(Odometry, "/odom", self._on_odom, SENSOR_QOS)
        self.create_subscription(LaserScan, "/scan", self._on_scan, SENSOR_QOS)
        self.create_subscription(JointState, "/joint_states", self._on_joints, SENSOR_QOS)
        self.create_subscription(PoseWithCovarianceStamped, "/object/detection", self._on_detection, SENSOR_QOS)
        self.create_subscription(String, "/robot_description", self._on_description, LATCHED_QOS)
        self.create_subscription(DiagnosticStatus, "/controller/status", self._on_status, COMMAND_QOS)
        self.create_service(Trigger, "/refining_policy/start", self._on_start)
        self.create_service(Trigger, "/refining_policy/cancel", self._on_cancel)
        self.plan_client = self.create_client(Trigger, "/plan_pickup")
        self.planner_params = AsyncParameterClient(self, "palm_planner")  # corner: the measured wall
        self.wall_future = None

        self.running = False
        self.monitor: RefinementMonitor | None = None
        self.trial_start = 0.0
        self.stale_last_cycle = False
        self.plan_future = None
        self.plan_called_at = 0.0
        self.plan_ready = False
        self.lift_start_z: float | None = None
        self.carried_from = np.zeros(3)  # palms' midpoint (odom) the carried box was last moved with
        self.last_tdt_target: tuple[float, float, float] | None = None
        self.approach_substate = 0
        self.sigma_at_exit: dict[str, float] = {}
        self.path_info = ""
        self.last_clock = (self.now(), time.monotonic())
        self._publish_state("idle")
        self.timer = self.create_timer(1.0 / self.cfg["rate"], self._tick)
        self.watchdog = self.create_timer(0.5, self._clock_watchdog, clock=rclpy.clock.Clock())
        self.diag_timer = self.create_timer(1.0, self._publish_diagnostics)

    # -- parameters ---------------------------------------------------------------------------
    def _declare_float(self, name: str, default: float, low: float, high: float, text: str) -> None:
        self.declare_parameter(name, float(default), ParameterDescriptor(
            description=text, floating_point_range=[FloatingPointRange(from_value=low, to_value=high)]))

    def _read_config(self, changes: dict) -> dict:
        """All parameters with `changes` applied; raises ValueError when they are inconsistent."""
        cfg = {name: self.get_parameter(name).value for name in
               [*PARAMETERS, *(f"timeout_{s}" for s in TIMEOUTS), "scenario", "max_path_iterations",
                 "await_arrival"]}
        cfg.update(changes)
        if cfg["scenario"] not in TABLES:
            raise ValueError(f"scenario must be one of {sorted(TABLES)}, got '{cfg['scenario']}'")
        cfg["table"] = TABLES[cfg["scenario"]](Thresholds(
            region_radius=cfg["region_radius"], reach_radius=cfg["reach_radius"],
            palm_radius=cfg["palm_radius"], pose_tolerance=cfg["pose_tolerance"],
            heading_tolerance=cfg["heading_tolerance"], lift_height=cfg["lift_height"],
            standoff=cfg["standoff"], stopped_speed=cfg["stopped_speed"])).check()
        cfg["approach"] = ApproachParams(far_radius=cfg["far_radius"], via_distance=cfg["via_distance"],
                                         standoff=cfg["standoff"], corridor_half_width=cfg["corridor_half_width"],
                                         front_angle=cfg["front_angle"])
        problems = cfg["approach"].problems()
        if cfg["contact_release"] > cfg["contact_threshold"]:
            problems.append("contact_release must not exceed contact_threshold")
        if cfg["grid_resolution"] * 4 > cfg["grid_size"]:
            problems.append("grid_resolution too coarse for grid_size")
        if problems:
            raise ValueError("; ".join(problems))
        cfg["grid"] = GridSpec(cfg["grid_size"], cfg["grid_resolution"])
        cfg["path"] = PathParams(min_turn_radius=cfg["min_turn_radius"],
                                 max_iterations=cfg["max_path_iterations"])
        return cfg

    def _on_set_parameters(self, params) -> SetParametersResult:
        changes = {p.name: p.value for p in params}
        if "rate" in changes:
            return SetParametersResult(successful=False, reason="rate is fixed at start-up")
        if self.running and "scenario" in changes:
            return SetParametersResult(successful=False, reason="scenario cannot change during a trial")
        try:
            self.cfg = self._read_config(changes)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.estimator.params = self._estimator_params()
        return SetParametersResult(successful=True)

    def _estimator_params(self) -> EstimatorParams:
        return EstimatorParams(drift_per_metre=self.cfg["drift_per_metre"], touch_sigma=self.cfg["touch_sigma"])

    # -- inputs -----------------------------------------------------------------------------------
    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_odom(self, msg: Odometry) -> None:
        pose = self._pose_of(msg)
        twist = msg.twist.twist
        self.motion.add(_stamp(msg.header),
                        max(abs(twist.linear.x), abs(twist.angular.z) * self.cfg["robot_half_width"]))
        if self.last_odom_pose is not None:
            d = math.hypot(pose[0] - self.last_odom_pose[0], pose[1] - self.last_odom_pose[1])
            self.estimator.predict_motion(d, abs(wrap(pose[2] - self.last_odom_pose[2])))
        self.odom, self.last_odom_pose = msg, pose
        self.odom_history.add(_stamp(msg.header), pose)
        self.seen["odom"] = self.now()

    @staticmethod
    def _pose_of(msg: Odometry) -> tuple[float, float, float]:
        p = msg.pose.pose
        return p.position.x, p.position.y, yaw_of(p.orientation)

    def _on_scan(self, msg: LaserScan) -> None:
        self.scan, self.seen["scan"] = msg, self.now()

    def _on_joints(self, msg: JointState) -> None:
        self.joints, self.seen["joint_states"] = msg, self.now()

    def _on_status(self, msg: DiagnosticStatus) -> None:
        self.status, self.seen["controller"] = msg, self.now()
        values = {kv.key: kv.value for kv in msg.values}
        self.arrival.report(self.now(), values.get("mode", ""), values.get("converged") == "true",
                            self.cfg["stopped_time"])

    def _on_description(self, msg: String) -> None:
        if self.kin is not None:
            return
        try:
            kin = Kinematics(msg.data)
        except Exception as exc:  # noqa: BLE001 - any URDF problem is reported, not fatal
            self.get_logger().error(f"cannot use /robot_description: {exc}")
            return
        self.kin = kin
        for palm in kin.palms:
            for part in ("heel", "tips"):
                topic = f"/{palm.name}/{part}/wrench"
                self.wrench_subs.append(self.create_subscription(
                    WrenchStamped, topic, lambda m, key=f"{palm.name}/{part}": self._on_wrench(key, m),
                    SENSOR_QOS))

    def _on_wrench(self, key: str, msg: WrenchStamped) -> None:
        force = -msg.wrench.force.z
        switch = self.contact_switches.setdefault(key, ContactSwitch())
        self.contacts[key] = switch.update(force, _stamp(msg.header), self.cfg["contact_threshold"],
                                           self.cfg["contact_release"], self.cfg["contact_release_time"])
        self.forces[key] = force
        self.seen["wrench"] = self.now()

    def _on_detection(self, msg: PoseWithCovarianceStamped) -> None:
        self.seen["detection"] = self.now()
        if self.last_odom_pose is None:
            return
        p = msg.pose.pose
        cov = np.array(msg.pose.covariance).reshape(6, 6)[np.ix_([0, 1, 2, 5], [0, 1, 2, 5])]
        self.estimator.update_vision(np.array([p.position.x, p.position.y, p.position.z, yaw_of(p.orientation)]),
                                     cov, self.odom_history.at(_stamp(msg.header)))

    # -- services ---------------------------------------------------------------------------------
    def _on_start(self, _req, response):
        missing = [name for name in ("odom", "joint_states", "detection", "controller")
                   if self.now() - self.seen.get(name, -math.inf) > self.cfg["sensor_timeout"]]
        if self.running:
            response.success, response.message = False, "a trial is already running (cancel it first)"
        elif missing:
            response.success, response.message = False, "no recent data on: " + ", ".join(missing)
        elif self.kin is None:
            response.success, response.message = False, "no /robot_description received yet"
        else:
            self.estimator = ObjectEstimator(self._estimator_params())
            self.monitor = RefinementMonitor(self.cfg["table"])
            self.running, self.trial_start, self.stale_last_cycle = True, self.now(), False
            self.plan_future, self.plan_ready, self.lift_start_z = None, False, None
            self.wall_future = None
            self.last_tdt_target, self.sigma_at_exit, self.approach_substate = None, {}, 0
            self.arrival = ArrivalWatch()
            response.success, response.message = True, f"trial started ({self.cfg['scenario']})"
        return response

    def _on_cancel(self, _req, response):
        if not self.running:
            response.success, response.message = False, "no trial is running"
        else:
            self._finish(False, "cancelled", "cancelled by /refining_policy/cancel")
            response.success, response.message = True, "trial cancelled; robot stopped"
        return response

    # -- the cycle --------------------------------------------------------------------------------
    def _tick(self) -> None:
        if not self.running:
            return
        t = self.now()
        table, monitor = self.cfg["table"], self.monitor
        current = table.states[monitor.current].name if monitor.current is not None else "starting"
        stale = self._stale(current, t)
        if stale and self.stale_last_cycle:
            self._finish(False, stale[0], stale[1])
            return
        # Silence counts only when the next cycle still finds it: after this process itself
        # stalled, the executor runs the due timer before the messages already queued for it,
        # and that one cycle would see silence that is not there (corner seeds 4 and 18, platform
        # seed 16 of session 3's final runs: "no /controller/status for 5.0 s" under load 13-19,
        # while the bags show the status stream's wall-time gaps under 1 s).
        self.stale_last_cycle = stale is not None
        if stale:
            return
        if self.estimator.mean is None:
            return  # the first detection after start is at most a sensor period away
        situation = self._situation()
        previous = monitor.current
        index = table.classify(situation, previous, self.cfg["hysteresis"])
        violation = monitor.observe(index, t)
        state = table.states[index]
        if violation is not None:
            self.get_logger().warning(f"refinement violated: {violation}")
        if index != previous:
            if previous is not None:
                self.sigma_at_exit[table.states[previous].name] = self.estimator.position_sigma
            self._enter(state.name, situation)
            self._publish_state(state.name)
        if index == len(table.states) - 1 and table.succeeded(situation, self.cfg["hysteresis"]):
            self._finish(True, "succeeded", "")
            return
        if t - monitor.entered_at > self.cfg[f"timeout_{state.name}"]:
            self._finish(False, "timeout", f"state '{state.name}' exceeded "
                         f"{self.cfg[f'timeout_{state.name}']:.1f} s")
            return
        failure = self._run(state.name, state.controller, situation)
        if failure:
            self._finish(False, "plan_failed", failure)
            return
        self._publish_estimate()

    def _stale(self, state: str, t: float) -> tuple[str, str] | None:
        """(failure name, reason) when a stream the current state needs has gone quiet."""
        if t - self.seen.get("controller", -math.inf) > self.cfg["controller_timeout"]:
            return "controller_lost", "no /controller/status for " \
                f"{t - self.seen.get('controller', -math.inf):.1f} s"
        needed = ["odom", "joint_states"]
        if state in ("starting", "approach_region"):
            needed.append("detection")  # near the box the arms may hide it from the camera
        if state == "approach_region":
            needed.append("scan")
        if state not in ("starting", "approach_region", "approach_object"):
            needed.append("wrench")
        for name in needed:
            # A stream first needed now (scan, wrench) gets its timeout from the trial's start.
            age = t - self.seen.get(name, self.trial_start)
            if age > self.cfg["detection_timeout" if name == "detection" else "sensor_timeout"]:
                return "sensor_lost", f"no {name} data for {age:.1f} s in state '{state}'"
        return None

    def _clock_watchdog(self) -> None:
        """Sim time that stops (the simulator died) would freeze the sim-time cycle: end the trial."""
        now, wall = self.now(), time.monotonic()
        if now != self.last_clock[0]:
            self.last_clock = (now, wall)
        elif self.running and wall - self.last_clock[1] > self.cfg["clock_timeout"]:
            self._finish(False, "clock_lost", f"sim time frozen for {wall - self.last_clock[1]:.1f} s (wall)")

    def _robot(self) -> tuple[float, float, float]:
        return self.last_odom_pose

    def _object(self) -> tuple[float, float, float]:
        m = self.estimator.mean
        return float(m[0]), float(m[1]), float(m[3])

    def _palms_base(self) -> list[tuple[str, np.ndarray, np.ndarray]]:
        """(name, centre, face normal) of each palm in base_link, from the joint states."""
        self.kin.update(self.kin.positions_from(list(self.joints.name), list(self.joints.position)))
        out = []
        for palm in self.kin.palms:
            p, r = self.kin.pose(palm.centre)
            out.append((palm.name, p, r[:, 2]))
        return out

    def _palms_odom(self) -> list[tuple[str, np.ndarray, np.ndarray]]:
        """(name, centre, face normal) of each palm in odom, from the joint states."""
        x, y, yaw = self._robot()
        rot = Rotation.from_euler("z", yaw).as_matrix()
        return [(name, rot @ p + np.array([x, y, 0.0]), rot @ n) for name, p, n in self._palms_base()]

    def _situation(self) -> Situation:
        robot, obj = self._robot(), self._object()
        front = front_pose(facing_frame(obj, self.cfg["approach"]), self.cfg["standoff"])
        palms = self._palms_odom()
        d_palms = palm_face_distance({n: p for n, p, _ in self._palms_base()}, self.estimator.mean[:3], obj[2],
                                     (self.cfg["box_size_x"] / 2, self.cfg["box_size_y"] / 2), robot)
        names = [n for n, _, _ in palms]
        heel = all(self.contacts.get(f"{n}/heel", False) for n in names)
        tips = all(self.contacts.get(f"{n}/tips", False) for n in names)
        touching = all(self.contacts.get(f"{n}/heel", False) or self.contacts.get(f"{n}/tips", False)
                       for n in names)
        lift = 0.0
        if self.lift_start_z is not None:
            lift = float(np.mean([p[2] for _, p, _ in palms])) - self.lift_start_z
        return Situation(
            d_base=math.hypot(robot[0] - obj[0], robot[1] - obj[1]),
            pose_error=math.hypot(robot[0] - front[0], robot[1] - front[1]),
            heading_error=abs(wrap(robot[2] - front[2])), base_speed=self._base_speed(), d_palms=d_palms,
            c_palms=touching and bool(names), c_heel=heel and bool(names), c_tips=tips and bool(names),
            lift_height=lift, plan_ready=self.plan_ready, plan_progress=self._plan_progress())

    def _base_speed(self) -> float:
        """Largest odometry speed over the last `stopped_time`, turning counted at the half width
        (m/s); a window the policy did not fully observe, or (`await_arrival`) a turn-drive-turn not
        reported at its goal, counts as moving until the current state already needs a stopped
        base (MotionWindow, ArrivalWatch)."""
        monitor = self.monitor
        entered = monitor is not None and monitor.current is not None and any(
            p.variable == "base_speed" for p in self.cfg["table"].states[monitor.current].condition)
        if not entered and self.cfg["await_arrival"] and not self.arrival.arrived:
            return math.inf  # still being driven to its goal (ArrivalWatch)
        return self.motion.speed(self.cfg["stopped_time"], self.cfg["stopped_max_gap"], entered)

    def _controller_mode(self) -> str:
        """The mode the controller last reported running ('' before any status)."""
        return next((kv.value for kv in self.status.values if kv.key == "mode"), "") if self.status else ""

    def _plan_progress(self) -> float:
        values = {kv.key: kv.value for kv in self.status.values} if self.status else {}
        if not self.plan_ready or values.get("mode") != "execute_plan":
            return 0.0
        if values.get("converged") == "true":
            return 1.0
        try:
            n = max(int(values["plan_segments"]), 1)
            return (int(values["plan_segment"]) + float(values["plan_segment_progress"])) / n
        except (KeyError, ValueError):
            return 0.0

    def _enter(self, name: str, situation: Situation) -> None:
        """One-off work on entering a state: touch refinement, the lift reference, the plan call."""
        self.get_logger().info(f"state {name} (d_base {situation.d_base:.2f} m, "
                               f"sigma {self.estimator.position_sigma * 100:.1f} cm)")
        self.last_tdt_target = None  # the other states' targets replaced it in the controller
        if name in ("comply", "lift", "plan_pickup"):
            self._touch_update(with_yaw=(name == "lift"))
        if name == "lift":
            palms = self._palms_odom()
            self.lift_start_z = float(np.mean([p[2] for _, p, _ in palms]))
            mid = np.mean([p for _, p, _ in palms], axis=0)
            self.carried_from = mid
            goal = mid + np.array([0.0, 0.0, self.cfg["lift_height"] + self.cfg["lift_margin"]])
            self._publish_target(goal, self._object()[2])

    def _touch_update(self, with_yaw: bool) -> None:
        if self.cfg["scenario"] == "corner":
            self._corner_touch_update()
            return
        obj = self._object()
        half = np.array([self.cfg["box_size_x"], self.cfg["box_size_y"]]) / 2
        c, s = math.cos(obj[2]), math.sin(obj[2])
        contacts = []
        for name, point, normal in self._palms_odom():
            if not (self.contacts.get(f"{name}/heel") or self.contacts.get(f"{name}/tips")):
                continue
            n = normal[:2] / max(np.linalg.norm(normal[:2]), 1e-9)
            extent = abs(c * n[0] + s * n[1]) * half[0] + abs(-s * n[0] + c * n[1]) * half[1]
            contacts.append(TouchContact(point, n, float(extent)))
        self.estimator.update_touch(contacts, with_yaw)

    def _corner_touch_update(self) -> None:
        """Corner: the palm touching the leaning box's near bottom edge and the wall from the laser
        give the box centre along the heading. The platform's face model does not apply here: the
        palm's face is under an edge, not on a face, and taking its normal's horizontal part for a
        face normal moved the estimate 2.4-4.3 cm off the box (session 3's 20 corner bags)."""
        wall = self._wall_ahead()
        touching = [(p, n) for name, p, n in self._palms_odom()
                    if self.contacts.get(f"{name}/heel") or self.contacts.get(f"{name}/tips")]
        if wall is None or not touching:
            return
        yaw = self._robot()[2]
        box = box_from_touch(touching[0][0], touching[0][1], wall, yaw,
                             self.cfg["box_size_x"], self.cfg["box_size_z"])
        if box is None:
            self.get_logger().warning("touch: the palm's face is not under a leaning box's edge; estimate unchanged")
            return
        self.estimator.update_along(np.array([math.cos(yaw), math.sin(yaw)]), box.centre_along,
                                    self.cfg["touch_sigma"])
        self.get_logger().info(f"touch: box tilt {math.degrees(box.tilt):.1f} deg, its centre "
                               f"{(wall - box.centre_along) * 100:.1f} cm from the wall")

    def _run(self, name: str, controller: str, situation: Situation) -> str:
        """Drive the state's controller for one cycle; returns a failure reason or ''."""
        if name == "approach_region":
            self._approach_region()
        elif name == "approach_object":
            sub, ref = approach_reference(self._robot(), self._object(), self.cfg["approach"],
                                          max(self.approach_substate, 1))
            if sub != self.approach_substate:
                self.get_logger().info(f"approach_object state {sub}: turn-drive-turn to "
                                       f"({ref[0]:.2f}, {ref[1]:.2f}, {math.degrees(ref[2]):.0f} deg)")
                self.approach_substate = sub
            last = self.last_tdt_target
            if last is None or math.hypot(ref[0] - last[0], ref[1] - last[1]) > 0.02 \
                    or abs(wrap(ref[2] - last[2])) > 0.02:
                self._publish_target(np.array([ref[0], ref[1], 0.0]), ref[2])
                self.last_tdt_target = ref
                self.arrival.target_sent(self.now())
        elif name == "guarded_move" and self.cfg["scenario"] == "corner":
            # as below: the edge target goes out once the controller has left the base modes
            if self._controller_mode() not in ("turn_drive_turn", "follow_path"):
                failure = self._corner_edge_target()
                if failure:
                    return failure
        elif name in ("reach", "guarded_move", "comply"):
            # The box pose goes out only once the controller has left the base modes: the mode
            # and the target travel on different topics, and a box pose that reached a controller
            # still in turn_drive_turn restarted that toward the box (the base drove 3-5 cm, was
            # no longer stopped at the pose, and the trial flip-flopped between approach_object
            # and reach under load).
            if self._controller_mode() not in ("turn_drive_turn", "follow_path"):
                self._publish_target(self.estimator.mean[:3], self._object()[2])
        elif name == "lift":
            mid = np.mean([p for _, p, _ in self._palms_odom()], axis=0)
            self.estimator.carry(mid - self.carried_from)  # the squeezed box rises with the palms
            self.carried_from = mid
        elif name == "plan_pickup":
            failure = self._plan_pickup()
            if failure:
                return failure
        self._publish_mode(controller)
        return ""

    def _approach_region(self) -> None:
        """Grid from this scan, a NURBS path to the region around the object, both in odom."""
        scan, kin = self.scan, self.kin
        sx, sy, syaw = 0.0, 0.0, 0.0
        if scan.header.frame_id and kin.model.existFrame(scan.header.frame_id):
            p, r = kin.pose(scan.header.frame_id)
            sx, sy, syaw = float(p[0]), float(p[1]), math.atan2(r[1, 0], r[0, 0])
        robot, obj = self._robot(), self._object()
        c, s = math.cos(robot[2]), math.sin(robot[2])
        # The laser where it was when the scan was taken, in the robot's frame now: under load a
        # scan arrives a few tenths of a second late, and placed at the current pose while the
        # base turned it rotated the obstacles in the grid by tens of degrees.
        then = self.odom_history.at(_stamp(scan.header)) or robot
        dx, dy, dyaw = then[0] - robot[0], then[1] - robot[1], wrap(then[2] - robot[2])
        bx, by = c * dx + s * dy, -s * dx + c * dy
        cd, sd = math.cos(dyaw), math.sin(dyaw)
        sx, sy, syaw = bx + cd * sx - sd * sy, by + sd * sx + cd * sy, dyaw + syaw
        grid = build_grid(Scan(np.array(scan.ranges), scan.angle_min, scan.angle_increment, scan.range_min,
                               scan.range_max, sx, sy, syaw), self.cfg["grid"], self.cfg["robot_half_width"])

        def to_robot(x: float, y: float) -> np.ndarray:
            dx, dy = x - robot[0], y - robot[1]
            return np.array([c * dx + s * dy, -s * dx + c * dy])

        via = front_pose(facing_frame(obj, self.cfg["approach"]), self.cfg["via_distance"])
        path = approach_path(grid, to_robot(via[0], via[1]), to_robot(obj[0], obj[1]), self.cfg["path"])
        self._publish_grid(grid, robot)
        if path is None or not path.collision_free:
            self.path_info = "no collision-free path: " + (path.reason if path else "no free goal")
            self._publish_mode("hold")  # wait for the next scan rather than drive blind
            return
        self.path_info = (f"{'ok' if path.ok else path.reason}: {len(path.inserted)} inserted, "
                          f"min radius {path.min_radius:.2f} m, clearance {path.min_clearance:.2f} m")
        pts = np.column_stack([robot[0] + c * path.points[:, 0] - s * path.points[:, 1],
                               robot[1] + s * path.points[:, 0] + c * path.points[:, 1]])
        msg = Path()
        msg.header.frame_id, msg.header.stamp = "odom", self.get_clock().now().to_msg()
        for (x, y), yaw in zip(pts[::2], path.yaws()[::2] + robot[2]):
            pose = PoseStamped()
            pose.header = msg.header
            pose.pose.position.x, pose.pose.position.y = float(x), float(y)
            pose.pose.orientation.z, pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
            msg.poses.append(pose)
        self.path_pub.publish(msg)
        self.cpath_pub.publish(msg)

    def _plan_pickup(self) -> str:
        if self.plan_ready:
            return ""
        if self.plan_future is None:
            if not self.plan_client.service_is_ready():
                return "" if self.now() - self.monitor.entered_at < 5.0 else "/plan_pickup is not available"
            wall = self._wall_sent() if self.cfg["scenario"] == "corner" else ""
            if wall is None or wall:
                return wall or ""
            self.plan_future = self.plan_client.call_async(Trigger.Request())
            self.plan_called_at = time.monotonic()
            return ""
        if not self.plan_future.done():
            if time.monotonic() - self.plan_called_at > self.cfg["plan_timeout"]:
                return f"/plan_pickup gave no answer in {self.cfg['plan_timeout']:.0f} s"
            return ""
        answer = self.plan_future.result()
        if not answer.success:
            return f"/plan_pickup failed: {answer.message}"
        self.get_logger().info(f"plan: {answer.message}")
        self.plan_ready = True
        return ""

    def _wall_ahead(self) -> float | None:
        """Corner: the wall plane along the heading in odom from the latest scan (None: no scan or
        no return ahead)."""
        scan = self.scan
        if scan is None:
            return None
        laser_x = float(self.kin.pose(scan.header.frame_id)[0][0]) if scan.header.frame_id else 0.0
        return wall_x_in_odom(np.array(scan.ranges), scan.angle_min, scan.angle_increment, scan.range_max,
                              laser_x, self._robot())

    def _corner_edge_target(self) -> str:
        """Corner guarded move: the target is the box's near bottom edge (from the estimate and the
        wall), facing the approach heading; '' or why it cannot be sent."""
        if self.scan is None:
            return ""
        wall = self._wall_ahead()
        if wall is None:
            return "no laser return from the wall ahead"
        yaw = front_pose(facing_frame(self._object(), self.cfg["approach"]), self.cfg["standoff"])[2]
        edge = near_edge_target(self._object()[:2], yaw, wall)
        self._publish_target(np.array([edge[0], edge[1], 0.0]), yaw)
        return ""

    def _wall_sent(self) -> str | None:
        """Corner: give the planner the wall plane measured by the laser (its `wall_x`, the plane's
        coordinate along the heading in odom) once; '' when the planner accepted it, None while
        waiting, else why it failed."""
        if self.wall_future is None:
            if self.scan is None:
                return None
            wall = self._wall_ahead()
            if wall is None:
                return "no laser return from the wall ahead"
            x, y, yaw = self._robot()
            self.get_logger().info(f"wall measured {wall - x * math.cos(yaw) - y * math.sin(yaw):.3f} m ahead "
                                   f"(along the heading {wall:.3f})")
            self.wall_future = self.planner_params.set_parameters([Parameter("wall_x", value=wall)])
        if not self.wall_future.done():
            return None
        results = self.wall_future.result().results
        return "" if all(r.successful for r in results) else f"palm_planner refused wall_x: {results[0].reason}"

    def _finish(self, success: bool, outcome: str, reason: str) -> None:
        """End the trial: stop the robot unless holding a lifted box, publish the result."""
        t = self.now()
        table, monitor = self.cfg["table"], self.monitor
        last = table.states[monitor.current].name if monitor.current is not None else "starting"
        monitor.close(t)
        self.sigma_at_exit.setdefault(last, self.estimator.position_sigma)
        self.running = False
        if not success or self.cfg["scenario"] == "corner":
            self._publish_mode("hold")
            for _ in range(3):
                self.cmd_pub.publish(Twist())
        result = {
            "success": success, "outcome": outcome, "scenario": self.cfg["scenario"],
            "failure_state": None if success else last, "reason": reason,
            "duration": t - self.trial_start, "durations": monitor.durations,
            "visited": monitor.visited, "in_table_order": monitor.in_table_order(),
            "violations": [str(v) for v in monitor.violations],
            "sigma_at_exit": self.sigma_at_exit,
        }
        self.result_pub.publish(String(data=json.dumps(result)))
        self._publish_state("succeeded" if success else outcome)
        log = self.get_logger().info if success else self.get_logger().error
        log(f"trial {outcome}" + (f" in {last}: {reason}" if reason else ""))

    # -- outputs ----------------------------------------------------------------------------------
    def _publish_state(self, name: str) -> None:
        self.state_name = name
        self.state_pub.publish(String(data=name))

    def _publish_mode(self, mode: str) -> None:
        self.mode_pub.publish(String(data=mode))

    def _publish_target(self, position: np.ndarray, yaw: float) -> None:
        msg = PoseStamped()
        msg.header.frame_id, msg.header.stamp = "odom", self.get_clock().now().to_msg()
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in position)
        msg.pose.orientation.z, msg.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        self.target_pub.publish(msg)

    def _publish_grid(self, grid, robot: tuple[float, float, float]) -> None:
        msg = GridMsg()
        msg.header.frame_id, msg.header.stamp = "odom", self.get_clock().now().to_msg()
        msg.info.resolution = float(grid.spec.resolution)
        msg.info.width = msg.info.height = grid.spec.cells
        c, s = math.cos(robot[2]), math.sin(robot[2])
        o = grid.spec.origin
        msg.info.origin.position.x = robot[0] + c * o - s * o
        msg.info.origin.position.y = robot[1] + s * o + c * o
        msg.info.origin.orientation.z, msg.info.origin.orientation.w = math.sin(robot[2] / 2), math.cos(robot[2] / 2)
        msg.data = to_ros_data(grid)
        self.grid_pub.publish(msg)

    def _publish_estimate(self) -> None:
        m, cov = self.estimator.mean, self.estimator.cov
        msg = PoseWithCovarianceStamped()
        msg.header.frame_id, msg.header.stamp = "odom", self.get_clock().now().to_msg()
        msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = (float(v) for v in m[:3])
        msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(m[3] / 2), math.cos(m[3] / 2)
        full = np.zeros((6, 6))
        idx = [0, 1, 2, 5]
        full[np.ix_(idx, idx)] = cov
        full[3, 3] = full[4, 4] = 1e6  # roll and pitch are not estimated
        msg.pose.covariance = full.ravel().tolist()
        self.estimate_pub.publish(msg)

    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus(name="refining_policy", hardware_id="policy")
        failed = self.state_name not in ("idle", "succeeded", *STATES[self.cfg["scenario"]])
        violations = self.monitor.violations if self.monitor else []
        status.level = DiagnosticStatus.ERROR if failed else (
            DiagnosticStatus.WARN if violations else DiagnosticStatus.OK)
        status.message = f"{self.state_name}" + (f"; {len(violations)} refinement violations" if violations else "")
        values = {"state": self.state_name, "running": str(self.running).lower(),
                  "estimate_sigma": f"{self.estimator.position_sigma:.4f}", "path": self.path_info}
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(msg)


def main(args=None) -> None:
    spin_node(RefiningPolicy, args)
