"""`palm_planner` node: serves /plan_pickup from the newest /joint_states and /odom.

Both streams are only sampled at a call, so the node subscribes to them for the call alone
(polled subscriptions, palm_common.inputs) and takes the first message of each: between calls
no joint state or odometry is delivered to it (docs/performance.md, message budget).

The distance from the wall is `wall_along_heading - (x cos yaw + y sin yaw)`: the robot's /odom pose
projected on its heading, and `wall_along_heading` the wall plane's coordinate along that heading (a
parameter, which the corner policy sets from its laser; odom starts wherever the robot starts, so
the wall's normal is the heading, not odom +x). The robot is assumed to face the wall.
"""

from __future__ import annotations

import math
import time

from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point
from nav_msgs.msg import Odometry
from rclpy.time import Time
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from palm_common.angles import yaw_of
from palm_common.corner_box import box_problem
from palm_common.inputs import PolledInputs, stop_following_clock
from palm_common.params import ParamSpec, ProjectNode
from palm_common.qos import LATCHED_QOS
from palm_common.spin import spin_node

from .configuration import RobotConfig, RobotGeometry, Task, palm_pose
from .planner import Plan, plan_pickup
from .search import SearchLimits

STATE_POLL = 0.002  # s wall between takes while a call waits for its state

# The node's parameter table (palm_common.param_spec)
PARAMETERS: tuple[ParamSpec, ...] = (
    # the task, under the names every node of the scenario shares (palm_bringup/config/corner.yaml)
    ParamSpec(
        "box_size_x",
        Task.width,
        "box extent along the robot's heading, wall to robot (m)",
        0.02,
        0.6,
    ),
    ParamSpec("box_size_z", Task.height, "box height (m)", 0.02, 0.6),
    ParamSpec("box_mass", Task.mass, "box mass (kg)", 0.01, 20.0),
    ParamSpec("wall_friction", Task.mu_wall, "box-wall friction coefficient", 0.0, 2.0),
    ParamSpec("floor_friction", Task.mu_floor, "box-floor friction coefficient", 0.0, 2.0),
    ParamSpec("palm_friction", Task.mu_palm, "box-palm friction coefficient", 0.0, 2.0),
    ParamSpec("shoulder_x", RobotGeometry.shoulder_x, "arm_joint x in base_link (m)", -0.5, 0.5),
    ParamSpec("shoulder_z", RobotGeometry.shoulder_z, "arm_joint z in base_link (m)", 0.0, 1.0),
    ParamSpec("arm_length", RobotGeometry.arm_length, "shoulder to palm pivot (m)", 0.05, 1.0),
    ParamSpec(
        "palm_length",
        RobotGeometry.palm_length,
        "palm plate length from the heel (m)",
        0.05,
        0.6,
    ),
    ParamSpec(
        "palm_thickness",
        RobotGeometry.palm_thickness,
        "palm plate thickness (m)",
        0.001,
        0.05,
    ),
    ParamSpec(
        "palm_pivot_offset",
        RobotGeometry.palm_pivot_offset,
        "palm joint's distance from the heel along the plate (m, <= palm_length)",
        0.0,
        0.6,
    ),
    ParamSpec("base_front", RobotGeometry.base_front, "chassis front x in base_link (m)", 0.0, 1.0),
    ParamSpec(
        "wall_along_heading",
        2.5,
        "the wall plane's coordinate along the robot's heading in "
        "odom (m; the corner policy sets it from its laser)",
        -100.0,
        100.0,
    ),
    ParamSpec(
        "resolution_distance",
        0.005,
        "grid step of the distance from the wall (m)",
        0.001,
        0.05,
    ),
    ParamSpec(
        "resolution_arm",
        math.radians(2.0),
        "grid step of the arm angle (rad)",
        math.radians(0.2),
        math.radians(10.0),
    ),
    ParamSpec(
        "resolution_palm",
        math.radians(2.0),
        "grid step of the palm angle (rad)",
        math.radians(0.2),
        math.radians(10.0),
    ),
    ParamSpec("distance_min", 0.3, "smallest distance from the wall searched (m)", 0.0, 5.0),
    ParamSpec("distance_max", 1.5, "largest distance from the wall searched (m)", 0.0, 5.0),
    ParamSpec(
        "drive_speed",
        0.02,
        "nominal PUSH/PULL speed for the trajectory timing (m/s)",
        0.001,
        1.0,
    ),
    ParamSpec("arm_speed", 0.1, "nominal LIFT/LOWER speed (rad/s)", 0.001, 1.0),
    ParamSpec("palm_speed", 0.1, "nominal TILT speed (rad/s)", 0.001, 1.5),
    ParamSpec(
        "state_timeout",
        2.0,
        "wall seconds a call waits for the first /joint_states and /odom after subscribing",
        0.05,
        60.0,
    ),
    ParamSpec(
        "max_state_age",
        1.0,
        "a plan is refused when the newest /joint_states or /odom is "
        "older than this (s, on the node's clock: sim time under the simulator)",
        0.01,
        60.0,
    ),
    ParamSpec("max_states", 2000, "A* gives up after exploring this many states", 1, 1_000_000),
    ParamSpec("edge_samples", 2, "points checked along each action edge", 1, 20),
)
#: /palm_planner/plan's columns: base_link's distance from the wall plane along the heading (m, the
#: base drives it), then the two joints (rad); docs/interfaces.md
PLAN_JOINTS = ("base_wall_distance", "arm_joint", "palm_joint")


def _cross_problem(values: dict) -> str | None:
    """Why the parameter values break a rule across parameters (ranges are the specs'), or
    None."""
    lo, hi = values["distance_min"], values["distance_max"]
    if lo >= hi:
        return f"distance_min ({lo}) must be < distance_max ({hi})"
    offset, length = values["palm_pivot_offset"], values["palm_length"]
    if offset > length:
        return f"palm_pivot_offset ({offset}) must be <= palm_length ({length})"
    # the corner pickup's supported boxes, as the simulator and the policy check them
    return box_problem({n: values[n] for n in ("box_size_x", "box_size_z", "box_mass")}) or None


class PalmPlannerNode(ProjectNode):
    """Thin ROS glue around planner.plan_pickup."""

    def __init__(self) -> None:
        super().__init__("palm_planner")
        self.declare_table(PARAMETERS, check=_cross_problem)
        self.inputs = PolledInputs(self)
        # Under sim time the clock is taken at a call with the state, not followed between
        # calls: /clock (100 Hz sim) was all the planner received between them, and each message
        # woke the process (about 0.2 ms of CPU; 0.025 CPU-s per sim s, docs/performance.md).
        stop_following_clock(self)
        self._joints: JointState | None = None
        self._odom: Odometry | None = None
        self._plan_pub = self.create_publisher(JointTrajectory, "/palm_planner/plan", LATCHED_QOS)
        self._marker_pub = self.create_publisher(MarkerArray, "/palm_planner/markers", LATCHED_QOS)
        self.create_service(Trigger, "/plan_pickup", self._on_plan)
        # what a plan will be searched with, for a user comparing it with the scenario's task
        self.get_logger().info(
            "parameters: " + ", ".join(f"{spec.name} {self._p(spec.name):g}" for spec in PARAMETERS)
        )

    def _p(self, name: str):
        return self.get_parameter(name).value

    def _take_state(self) -> bool:
        """The newest /joint_states and /odom (and, under sim time, /clock) once each has come
        after subscribing, waiting at most `state_timeout` wall seconds (the new readers are
        matched by the publisher first); None where none came. The /clock taken sets the node's
        clock: the call's sim time, for the state's age and the plan's stamps. False when the
        node is on sim time and no /clock came."""
        streams = {
            "joints": self.inputs.subscribe(JointState, "/joint_states", depth=1),
            "odom": self.inputs.subscribe(Odometry, "/odom", depth=1),
        }
        sim_time = self.get_parameter("use_sim_time").value
        if sim_time:
            streams["clock"] = self.inputs.subscribe(Clock, "/clock", depth=1)
        got: dict[str, object] = {}
        deadline = time.monotonic() + self._p("state_timeout")
        try:
            # Each stream's newest until every one has come: the readers are matched one by one,
            # so a first message kept while another stream's reader was still being matched
            # would be older than the clock taken last (1.9 s of sim time once, at load 12).
            while len(got) < len(streams) and time.monotonic() < deadline:
                for key, polled in streams.items():
                    message = polled.take_latest()
                    if message is not None:
                        got[key] = message
                time.sleep(STATE_POLL)
        finally:
            for polled in streams.values():
                polled.close()
        self._joints, self._odom = got.get("joints"), got.get("odom")
        if "clock" in got:
            self.get_clock().set_ros_time_override(Time.from_msg(got["clock"].clock))
        return not sim_time or "clock" in got

    def _state_problem(self) -> str:
        """Why the state cannot be planned from ('' when it can); takes it first."""
        has_clock = self._take_state()
        if (
            self._odom is None
            or self._joints is None
            or not {"arm_joint", "palm_joint"} <= set(self._joints.name)
        ):
            return (
                f"no state received within state_timeout {self._p('state_timeout')} s "
                "(need /joint_states with arm_joint and palm_joint, and /odom)"
            )
        if not has_clock:
            return (
                f"no /clock received within state_timeout {self._p('state_timeout')} s "
                "(use_sim_time is true: the state's age is taken in sim time)"
            )
        now = self.get_clock().now().nanoseconds * 1e-9
        for topic, msg in (("/joint_states", self._joints), ("/odom", self._odom)):
            age = now - (msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
            if age > self._p("max_state_age"):
                return (
                    f"the newest {topic} is {age:.1f} s old (max_state_age "
                    f"{self._p('max_state_age')} s): is the simulator running?"
                )
        return ""

    def _on_plan(self, _request, response: Trigger.Response) -> Trigger.Response:
        problem = self._state_problem()
        if problem:
            response.success, response.message = False, problem
            self.get_logger().warning(f"plan_pickup refused: {problem}")
            return response
        joints = dict(zip(self._joints.name, self._joints.position))
        p, q = self._odom.pose.pose.position, self._odom.pose.pose.orientation
        yaw = yaw_of(q.x, q.y, q.z, q.w)
        start = RobotConfig(
            self._p("wall_along_heading") - (p.x * math.cos(yaw) + p.y * math.sin(yaw)),
            joints["arm_joint"],
            joints["palm_joint"],
        )
        task = Task(
            self._p("box_size_x"),
            self._p("box_size_z"),
            self._p("box_mass"),
            self._p("wall_friction"),
            self._p("floor_friction"),
            self._p("palm_friction"),
        )
        geometry = RobotGeometry(
            **{
                name: self._p(name)
                for name in (
                    "shoulder_x",
                    "shoulder_z",
                    "arm_length",
                    "palm_length",
                    "palm_thickness",
                    "palm_pivot_offset",
                    "base_front",
                )
            }
        )
        limits = SearchLimits(
            (self._p("resolution_distance"), self._p("resolution_arm"), self._p("resolution_palm")),
            (self._p("distance_min"), self._p("distance_max")),
            self._p("max_states"),
            self._p("edge_samples"),
        )
        plan = plan_pickup(task, start, geometry, limits)
        response.success, response.message = plan.success, plan.summary()
        line = f"plan_pickup: {response.message} ({plan.explored} states explored)"
        if plan.success:
            self._publish(plan, task, geometry)
            self.get_logger().info(line)
        else:
            self.get_logger().error(line)
        return response

    def _publish(self, plan: Plan, task: Task, geometry: RobotGeometry) -> None:
        traj = JointTrajectory()
        traj.header.stamp = self.get_clock().now().to_msg()
        traj.header.frame_id = "odom"
        traj.joint_names = list(PLAN_JOINTS)
        for t, config in plan.trajectory(
            self._p("drive_speed"), self._p("arm_speed"), self._p("palm_speed")
        ):
            point = JointTrajectoryPoint(positions=[config.distance, config.arm, config.palm])
            point.time_from_start = Duration(sec=int(t), nanosec=int((t % 1.0) * 1e9))
            traj.points.append(point)
        self._plan_pub.publish(traj)
        self._marker_pub.publish(self._markers(plan, geometry))

    def _markers(self, plan: Plan, geometry: RobotGeometry) -> MarkerArray:
        wall_x = self._p("wall_along_heading")
        out = MarkerArray()
        out.markers.append(Marker(action=Marker.DELETEALL))
        stamp = self.get_clock().now().to_msg()
        for i, step in enumerate(plan.steps):
            for ns, pts, colour in (
                ("box", step.box, (0.9, 0.5, 0.1)),
                ("palm", palm_pose(step.end, geometry).polygon(), (0.2, 0.4, 0.9)),
            ):
                m = Marker(ns=ns, id=i, type=Marker.LINE_STRIP, action=Marker.ADD)
                m.header.frame_id, m.header.stamp = "odom", stamp
                m.scale.x = 0.004
                m.color.r, m.color.g, m.color.b, m.color.a = (*colour, 1.0)
                m.pose.orientation.w = 1.0
                m.points = [
                    Point(x=wall_x - float(p[0]), y=0.0, z=float(p[1]))
                    for p in list(pts) + [pts[0]]
                ]
                out.markers.append(m)
        return out


def main(args=None) -> None:
    spin_node(PalmPlannerNode, args)
