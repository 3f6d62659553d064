"""The `controller` node: thin rclpy glue around `controllers_loop.ControlLoop`.

The cycle runs on the hardware's beat, as a ros2_control loop does: each `/joint_states`
message (100 Hz sim) is one cycle at its stamp. The other sensor streams it needs only the
newest of (odometry, palm wrenches) are taken from polled subscriptions at the cycle
(palm_common.inputs), so the node runs one Python callback per cycle instead of one per message.
It publishes /joint_command (position targets by name) and /cmd_vel when they change and at least
every `keepalive` seconds (the simulator holds the last command and stops the base after its
cmd_vel_timeout), and /controller/status at `status_rate`. Every time is sim time from the stamps.
"""

from __future__ import annotations

import dataclasses
import math

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Twist, WrenchStamped
from nav_msgs.msg import Odometry, Path
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from refining_policy.controllers_loop import ControlLoop, LoopSettings
from palm_common import cdr
from palm_common.angles import yaw_of
from palm_common.inputs import PolledInputs, stop_following_clock
from palm_common.params import ParamSpec, ProjectNode
from palm_common.qos import COMMAND_QOS, LATCHED_QOS, PUBLISH_QOS, SENSOR_QOS
from palm_common.spin import spin_node
from palm_common.throttle import ReasonThrottle

MAX_CYCLE_GAP = 5  # control periods one cycle may integrate over
GRAVITY = 9.81  # m/s^2, as the simulator's
STALL_GAP = 0.5  # s sim without a cycle: this process stalled (skipped ticks are shorter)

DEFAULTS = LoopSettings()


def _setting(name: str, target: str, description: str, low: float, high: float) -> ParamSpec:
    """A parameter the node copies into LoopSettings at `target` ("group.field" or "field"),
    with the LoopSettings default."""
    group, _, fld = target.rpartition(".")
    default = getattr(getattr(DEFAULTS, group) if group else DEFAULTS, fld)
    return ParamSpec(name, float(default), description, low, high, target=target)


# The node's parameter table (palm_common.param_spec): the node's own values, then LoopSettings'.
PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec(
        "control_rate",
        100.0,
        "most control cycles per second of sim time; a cycle runs on a /joint_states message (Hz)",
        1.0,
        1000.0,
    ),
    ParamSpec(
        "status_rate", 20.0, "/controller/status messages per second of sim time (Hz)", 0.1, 200.0
    ),
    ParamSpec(
        "keepalive",
        0.1,
        "an unchanged /cmd_vel or /joint_command is sent again after this "
        "long (s, sim; under the simulator's cmd_vel_timeout)",
        0.01,
        5.0,
    ),
    _setting(
        "input_timeout",
        "input_timeout",
        "joint_states / wrench / odom older than this stop the robot (s)",
        0.01,
        10.0,
    ),
    _setting(
        "reach_standoff",
        "reach_standoff",
        "reach: palm face distance outside the box side (m)",
        0.0,
        0.5,
    ),
    # the task's name (palm_bringup/config/<scenario>.yaml): the palms squeeze the box across its y
    # (the policy approaches its x face, front_angle pi), so half of it is the squeeze's half width
    ParamSpec(
        "box_size_y",
        2.0 * DEFAULTS.box_half_width,
        "box size along its y, across the squeeze (m)",
        0.02,
        2.0,
    ),
    _setting(
        "max_joint_lead",
        "max_joint_lead",
        "max lead of commanded over measured joint position (rad)",
        0.001,
        1.0,
    ),
    _setting("position_gain", "arm.position_gain", "pi_p gain (1/s)", 0.0, 20.0),
    _setting("max_speed", "arm.max_speed", "pi_p speed limit per control point (m/s)", 0.001, 1.0),
    _setting("orientation_gain", "arm.orientation_gain", "pi_r gain (1/s)", 0.0, 20.0),
    _setting("max_rate", "arm.max_rate", "pi_r rate limit (rad/s)", 0.001, 5.0),
    _setting("force_gain", "arm.force_gain", "pi_f admittance (m/s per N)", 0.0, 0.1),
    _setting("max_force_speed", "arm.max_force_speed", "pi_f speed limit (m/s)", 0.001, 0.5),
    _setting(
        "comply_rotation_gain",
        "arm.comply_rotation_gain",
        "comply: palm turn rate per N of heel/tips imbalance (rad/s/N)",
        0.0,
        1.0,
    ),
    _setting("damping", "arm.damping", "damped least-squares factor", 1e-6, 1.0),
    _setting(
        "contact_threshold",
        "arm.contact_threshold",
        "normal force above which a sensor is in contact (N)",
        0.01,
        50.0,
    ),
    _setting(
        "guarded_force",
        "arm.guarded_force",
        "guarded move: force reference once touching (N)",
        0.01,
        50.0,
    ),
    _setting(
        "guarded_speed", "arm.guarded_speed", "guarded move: approach speed (m/s)", 0.001, 0.5
    ),
    _setting(
        "guarded_overshoot",
        "arm.guarded_overshoot",
        "guarded move: pi_p goal depth inside the box face (m)",
        0.0,
        0.2,
    ),
    _setting("comply_force", "arm.comply_force", "comply: pressing force per palm (N)", 0.1, 200.0),
    _setting(
        "lift_force", "arm.lift_force", "lift: inward squeezing force per palm (N)", 0.1, 300.0
    ),
    _setting("lift_speed", "arm.lift_speed", "lift: palms' rise speed limit (m/s)", 0.001, 0.5),
    _setting(
        "lift_grip",
        "arm.lift_grip",
        "lift: fraction of lift_force every palm reaches before rising",
        0.0,
        1.0,
    ),
    _setting(
        "lift_tolerance",
        "arm.lift_tolerance",
        "lift: converged within this of the goal (m)",
        0.001,
        0.2,
    ),
    _setting(
        "reach_position_tolerance",
        "arm.reach_position_tolerance",
        "reach: converged within (m)",
        0.001,
        0.2,
    ),
    _setting(
        "reach_angle_tolerance",
        "arm.reach_angle_tolerance",
        "reach: converged within (rad)",
        0.001,
        0.5,
    ),
    _setting("max_linear", "base.max_linear", "base speed limit (m/s)", 0.01, 3.0),
    _setting("max_angular", "base.max_angular", "base turn-rate limit (rad/s)", 0.01, 6.0),
    _setting(
        "max_linear_acc", "base.max_linear_acc", "base acceleration limit (m/s^2)", 0.01, 20.0
    ),
    _setting(
        "max_angular_acc",
        "base.max_angular_acc",
        "base angular acceleration limit (rad/s^2)",
        0.01,
        50.0,
    ),
    _setting(
        "lookahead",
        "path.lookahead",
        "follow_path: via point distance ahead on the path (m)",
        0.05,
        5.0,
    ),
    _setting(
        "path_linear_gain",
        "path.linear_gain",
        "follow_path: P gain on via-point distance (1/s)",
        0.0,
        20.0,
    ),
    _setting(
        "path_heading_gain", "path.heading_gain", "follow_path: P gain on heading (1/s)", 0.0, 20.0
    ),
    _setting(
        "path_heading_d_gain", "path.heading_d_gain", "follow_path: D gain on heading (s)", 0.0, 5.0
    ),
    _setting(
        "path_goal_tolerance",
        "path.goal_tolerance",
        "follow_path: converged within (m)",
        0.005,
        2.0,
    ),
    _setting("tdt_linear_gain", "tdt.linear_gain", "turn_drive_turn: drive gain (1/s)", 0.0, 20.0),
    _setting("tdt_angular_gain", "tdt.angular_gain", "turn_drive_turn: turn gain (1/s)", 0.0, 20.0),
    _setting(
        "tdt_position_tolerance",
        "tdt.position_tolerance",
        "turn_drive_turn: converged within (m)",
        0.002,
        1.0,
    ),
    _setting(
        "tdt_angle_tolerance",
        "tdt.angle_tolerance",
        "turn_drive_turn: converged within (rad)",
        0.002,
        1.0,
    ),
    _setting(
        "tdt_drive_heading_tolerance",
        "tdt.drive_heading_tolerance",
        "turn_drive_turn: turn first if the goal bearing exceeds (rad)",
        0.01,
        1.5,
    ),
    _setting(
        "plan_base_speed", "plan.base_speed", "execute_plan: PUSH/PULL speed (m/s)", 0.001, 0.5
    ),
    _setting(
        "plan_joint_speed",
        "plan.joint_speed",
        "execute_plan: LIFT/LOWER/TILT speed (rad/s)",
        0.001,
        2.0,
    ),
    ParamSpec(
        "plan_force",
        0.0,
        "execute_plan: palm normal force to keep (N); 0: the box's weight (box_mass g), which the "
        "palm carries alone at the plan's end",
        0.0,
        100.0,
    ),
    # the task's name: at the plan's end the palm carries the box alone, so the palm force the plan
    # keeps is its weight; a force above it drives the base on until the box presses the wall, one
    # below it lets the base back off before the final TILT-UP breaks the wall contact
    ParamSpec("box_mass", 0.5, "box mass (kg): the plan's palm force (plan_force)", 0.01, 20.0),
    _setting(
        "plan_force_gain", "plan.force_gain", "execute_plan: base admittance (m/s per N)", 0.0, 0.1
    ),
    _setting(
        "plan_max_force_offset",
        "plan.max_force_offset",
        "execute_plan: max base offset for force (m)",
        0.0,
        0.2,
    ),
    _setting(
        "plan_max_start_offset",
        "plan.max_start_offset",
        "execute_plan: refuse a plan whose arm/palm start is farther than this from the measured "
        "joints (rad)",
        0.001,
        0.5,
    ),
    _setting(
        "corner_palm_angle",
        "corner.palm_angle",
        "corner guarded_move: palm pitch for the contact (rad, tips down < 0)",
        -1.5,
        1.5,
    ),
    _setting(
        "corner_contact_offset",
        "corner.contact_offset",
        "corner guarded_move: contact point from the palm centre towards the tips (m)",
        -0.12,
        0.12,
    ),
    _setting(
        "corner_approach_height",
        "corner.approach_height",
        "corner guarded_move: contact point height before the lift (m)",
        0.0,
        0.3,
    ),
    _setting(
        "corner_approach_speed",
        "corner.approach_speed",
        "corner guarded_move: base speed to the edge (m/s)",
        0.001,
        0.3,
    ),
    _setting(
        "corner_lift_rate",
        "corner.lift_rate",
        "corner guarded_move: arm rate until touch (rad/s)",
        0.001,
        0.5,
    ),
    _setting(
        "corner_force_gain",
        "corner.force_gain",
        "corner guarded_move: arm admittance after touch (rad/s per N)",
        0.0,
        0.5,
    ),
    _setting(
        "corner_force_reference",
        "corner.force_reference",
        "corner guarded_move: palm force kept after touch (N)",
        0.01,
        20.0,
    ),
    _setting(
        "corner_contact_threshold",
        "corner.contact_threshold",
        "corner guarded_move: palm force that is the touch (N)",
        0.01,
        20.0,
    ),
    _setting(
        "corner_max_lift",
        "corner.max_lift",
        "corner guarded_move: arm rise without a touch that fails the move (rad)",
        0.01,
        1.5,
    ),
    _setting(
        "corner_redrive_tolerance",
        "corner.redrive_tolerance",
        "corner guarded_move: before the touch the arm waits while the contact point is this far "
        "off the refined edge (m)",
        0.001,
        0.1,
    ),
)


def settings_from(values: dict[str, float]) -> LoopSettings:
    """LoopSettings from a full set of parameter values."""
    top: dict[str, float] = {"box_half_width": values["box_size_y"] / 2.0}
    force = values["plan_force"] or values["box_mass"] * GRAVITY
    groups: dict[str, dict[str, float]] = {"plan": {"force_reference": force}}
    for spec in PARAMETERS:
        group, _, fld = spec.target.rpartition(".")
        if fld:
            (groups.setdefault(group, {}) if group else top)[fld] = values[spec.name]
    return dataclasses.replace(
        DEFAULTS,
        **top,
        **{g: dataclasses.replace(getattr(DEFAULTS, g), **kw) for g, kw in groups.items()},
    )


class ControllerNode(ProjectNode):
    def __init__(self) -> None:
        super().__init__("controller")
        # Its time is the joint states' stamps (the cycle's beat, below), never its node clock:
        # rclpy's /clock subscription would only cost a Python callback per message (100 Hz sim).
        stop_following_clock(self)
        self.values = self.declare_table(
            PARAMETERS, check=self._settings_problem, apply=self._apply_parameters
        )
        self.loop = ControlLoop(settings_from(self.values))

        self.joint_pub = self.create_publisher(JointState, "/joint_command", PUBLISH_QOS)
        self.cmd_pub = self.create_publisher(Twist, "/cmd_vel", PUBLISH_QOS)
        self.status_pub = self.create_publisher(DiagnosticStatus, "/controller/status", PUBLISH_QOS)
        self.create_subscription(
            String, "/controller/mode", lambda m: self.loop.set_mode(m.data), COMMAND_QOS
        )
        self.create_subscription(PoseStamped, "/controller/target", self._on_target, COMMAND_QOS)
        self.create_subscription(Path, "/controller/path", self._on_path, COMMAND_QOS)
        self.create_subscription(JointTrajectory, "/palm_planner/plan", self._on_plan, LATCHED_QOS)
        self.create_subscription(String, "/robot_description", self._on_description, LATCHED_QOS)
        # raw: the cycle reads stamp, names and positions straight from the bytes (palm_common.cdr)
        self.create_subscription(JointState, "/joint_states", self._on_joints, SENSOR_QOS, raw=True)
        self.inputs = PolledInputs(self)
        self.odom = self.inputs.subscribe(Odometry, "/odom", depth=1, raw=True)
        self.wrenches: dict[tuple[str, str], object] = {}
        self.last_status = -math.inf
        self.last_report: tuple = ()  # (level, reason) of the last status published
        self.refusals = ReasonThrottle(self.get_logger())  # per reason: none hides another
        self.last_tick: float | None = None
        self.sent: dict[str, tuple[float, tuple]] = {}  # topic: (sim time, what was sent)
        self.braked = False  # the last cycle only stopped the base after a stall
        self.command_template: tuple[tuple[str, ...], cdr.CdrTemplate | None] = ((), None)

    # --- parameters ----------------------------------------------------------------------------
    @staticmethod
    def _settings_problem(values: dict[str, float]) -> str | None:
        """The rules across the table's values (ranges are the specs')."""
        if values["status_rate"] > values["control_rate"]:
            return "status_rate must not exceed control_rate"
        if values["guarded_force"] <= values["contact_threshold"]:
            return "guarded_force must exceed contact_threshold"
        if values["corner_force_reference"] <= values["corner_contact_threshold"]:
            return "corner_force_reference must exceed corner_contact_threshold"
        return None

    def _apply_parameters(self, changes: dict[str, float]) -> None:
        self.values.update(changes)
        self.loop.configure(settings_from(self.values))

    # --- inputs --------------------------------------------------------------------------------
    def _on_target(self, msg: PoseStamped) -> None:
        p, q = msg.pose.position, msg.pose.orientation
        self.loop.set_target(msg.header.frame_id, (p.x, p.y, p.z), (q.x, q.y, q.z, q.w))

    def _on_path(self, msg: Path) -> None:
        self.loop.set_path(
            [(ps.pose.position.x, ps.pose.position.y) for ps in msg.poses], msg.header.frame_id
        )

    def _on_plan(self, msg: JointTrajectory) -> None:
        self.loop.set_plan(list(msg.joint_names), [list(pt.positions) for pt in msg.points])

    def _on_description(self, msg: String) -> None:
        try:
            self.loop.set_robot(msg.data)
        except (ValueError, RuntimeError) as exc:
            self.get_logger().warning(f"robot_description refused: {exc}")  # a refusal: WARN
            return
        for palm in self.loop.kin.palms:
            for sensor in ("heel", "tips"):
                if (palm.name, sensor) not in self.wrenches:
                    self.wrenches[(palm.name, sensor)] = self.inputs.subscribe(
                        WrenchStamped, f"/{palm.name}/{sensor}/wrench", depth=1, raw=True
                    )
        self.get_logger().info(
            f"robot: {self.loop.kin.dof} arm joints, palms "
            f"{', '.join(p.name for p in self.loop.kin.palms) or 'none'}"
        )

    def _on_joints(self, data: bytes) -> None:
        """One control cycle at the joint states' stamp, with the newest odometry and wrenches."""
        now, names, positions = cdr.joint_state(data)
        if self.last_tick is not None and now < self.last_tick:
            self.last_tick = None  # sim time started again (a new simulator)
        period = 1.0 / self.values["control_rate"]
        gap = period if self.last_tick is None else now - self.last_tick
        if gap < period - 1e-6:
            return  # faster than control_rate: this message waits for the next cycle
        self.loop.on_joint_state(names, positions.tolist(), now)
        odom = self.odom.take_latest()
        if odom is not None:
            stamp, (x, y, _, qx, qy, qz, qw), _, _ = cdr.odometry(odom)
            self.loop.on_odom(x, y, yaw_of(qx, qy, qz, qw), stamp)
        for (palm, sensor), polled in self.wrenches.items():
            wrench = polled.take_latest()
            if wrench is not None:
                stamp, values = cdr.wrench_stamped(wrench)
                self.loop.on_wrench(palm, sensor, values[2], stamp)
        self.last_tick = now
        if gap > STALL_GAP and not self.braked:
            # Joint states went missing for a while (this process or the simulator stalled): the
            # commands queued meanwhile (a new mode or target) may not have been taken yet, so
            # this cycle would act on stale inputs (a superseded turn-drive-turn would drive on
            # after the policy has switched to reach). Stop the base for this cycle; the next one
            # has the queued inputs.
            self.loop.brake()
            self._send(self.cmd_pub, now, Twist(), force=True)
            self.braked = True  # the next cycle runs, however late it comes
            return
        self.braked = False
        out = self.loop.step(now, min(gap, MAX_CYCLE_GAP * period))
        if out.joint_names:
            names, positions = tuple(out.joint_names), tuple(map(float, out.joint_positions))
            if self.command_template[0] != names:  # packed bytes: one template per robot
                self.command_template = (
                    names,
                    cdr.joint_state_template(names, velocity=False, effort=False),
                )
            self._send(
                self.joint_pub,
                now,
                self.command_template[1].pack(cdr.time_of(now), positions),
                key=(names, positions),
            )
        tw = Twist()
        tw.linear.x, tw.angular.z = out.v, out.w
        self._send(self.cmd_pub, now, tw, key=(out.v, out.w))
        # A refusal, or its end, goes out at once, not at the next status_rate beat: the policy
        # learns of it within its cycle, also of a refusal that a command ends a cycle later.
        report = (out.level, out.values.get("reason"))
        if report[1] is not None:
            self.refusals.warning(f"{out.message} ({out.values['fault']})")
        if (
            now - self.last_status >= 1.0 / self.values["status_rate"] - 1e-9
            or now < self.last_status
            or report != self.last_report
        ):
            self.last_status, self.last_report = now, report
            st = DiagnosticStatus(
                level=bytes([out.level]),
                name="controller",
                message=out.message,
                hardware_id="palm_pickup",
            )
            st.values = [KeyValue(key=k, value=_text(v)) for k, v in out.values.items()]
            self.status_pub.publish(st)

    def _send(self, publisher, now: float, msg, key: tuple = (), force: bool = False) -> None:
        """Publishes `msg` unless the same was sent less than `keepalive` ago."""
        last = self.sent.get(publisher.topic_name)
        if (
            force
            or last is None
            or last[1] != key
            or now - last[0] >= self.values["keepalive"] - 1e-9
            or now < last[0]
        ):
            publisher.publish(msg)
            self.sent[publisher.topic_name] = (now, key)


def _text(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def main(args=None) -> None:
    spin_node(ControllerNode, args)
