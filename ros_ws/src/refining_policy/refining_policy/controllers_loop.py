"""One control cycle of the `controller` node, without rclpy: mode dispatch, safety, status.

The node feeds it decoded messages and sim time and publishes what `step` returns; the
benchmark runs the same object, so the measured cost is the node's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from refining_policy.base_control import (
    BaseLimits,
    PathFollower,
    PathGains,
    TurnDriveTurn,
    TurnDriveTurnGains,
    clamp,
    limit,
)
from refining_policy.controllers import (
    ArmGains,
    Comply,
    GuardedMove,
    Lift,
    PalmForces,
    Reach,
    box_in_base,
)
from refining_policy.corner_stages import CornerGuardedMove, CornerGuardGains, is_corner_robot
from refining_policy.kinematics import Kinematics
from refining_policy.plan_execution import PlanExecutor, PlanGains, Segment, segments_from

MODES = (
    "idle",
    "hold",
    "follow_path",
    "turn_drive_turn",
    "reach",
    "guarded_move",
    "comply",
    "lift",
    "execute_plan",
)
BASE_MODES = ("follow_path", "turn_drive_turn", "execute_plan")
ARM_CONTROLLERS = ("reach", "guarded_move", "comply", "lift")
KEEP_ON_NEW_TARGET = ("idle", "hold") + ARM_CONTROLLERS
ARM_FORCE_MODES = ("guarded_move", "comply", "lift", "execute_plan")
TARGET_FRAMES = ("odom", "base_link")
#: |coordinate| of a target beyond this (m) is a malformed message, not a task of this robot
MAX_TARGET_RANGE = 1000.0
OK, ERROR = 0, 2
#: rad, rad/s: a joint that moved more than TELEPORT_JUMP + TELEPORT_SPEED * dt between two
#: /joint_states was moved by the simulator, not driven (a /sim/reset, a teleport): twice the
#: fastest arm joint's 2.5 rad/s limit
TELEPORT_JUMP, TELEPORT_SPEED = 0.1, 5.0
#: the status value `fault` of an ERROR, so the policy knows whether sending again repairs it:
#: "command" (a /controller/mode, /target or /path refused), "reference" (the mode's reference not
#: received), "input" (a sensor stream stale or unusable), "plan" (the /palm_planner/plan
#: refused), "controller" (the running controller failed or is not for this robot)
FAULTS = ("command", "reference", "input", "plan", "controller")


@dataclass(frozen=True)
class LoopSettings:
    """Everything the node exposes as parameters besides the controllers' own gains."""

    input_timeout: float = 0.5  # s sim time
    reach_standoff: float = 0.06  # m, clear of a box estimate's few-mm error, short guarded move
    box_half_width: float = 0.1016  # m
    max_joint_lead: float = 0.01  # rad, commanded position ahead of the measured one
    arm: ArmGains = field(default_factory=ArmGains)
    base: BaseLimits = field(default_factory=BaseLimits)
    path: PathGains = field(default_factory=PathGains)
    tdt: TurnDriveTurnGains = field(default_factory=TurnDriveTurnGains)
    plan: PlanGains = field(default_factory=PlanGains)
    corner: CornerGuardGains = field(default_factory=CornerGuardGains)


@dataclass(frozen=True)
class Output:
    """What one cycle commands and reports."""

    joint_names: list[str]
    joint_positions: np.ndarray
    v: float
    w: float
    level: int
    message: str
    values: dict


class Refused(Exception):
    """The cycle cannot run its controller; the robot holds and the status says why and which
    kind of fault it is (FAULTS)."""

    def __init__(self, reason: str, fault: str = "input") -> None:
        super().__init__(reason)
        self.fault = fault


class ControlLoop:
    def __init__(self, settings: LoopSettings) -> None:
        self.kin: Kinematics | None = None
        self.mode = "idle"
        self.mode_fault = ""
        self.target_fault = ""
        self.target: tuple[np.ndarray, np.ndarray] | None = None  # odom position, rotation
        self.target_serial = 0
        self.path: np.ndarray | None = None
        self.path_serial = 0
        self.plan: list[Segment] | None = None
        self.plan_fault = ""
        self.plan_serial = 0
        self.q: np.ndarray | None = None
        self.q_time = -np.inf
        self.q_fault = ""
        self.q_out: np.ndarray | None = None  # the last joint command sent
        self.pose: tuple[float, float, float] | None = None
        self.pose_time = -np.inf
        self.forces_z: dict[
            tuple[str, str], tuple[float, float]
        ] = {}  # (palm, sensor) -> (force.z, t)
        self.configure(settings)

    # --- configuration and inputs -------------------------------------------------------------
    def configure(self, settings: LoopSettings) -> None:
        """New gains and limits; the running controller restarts with them."""
        self.settings = settings
        self.controllers = {
            "reach": Reach(settings.arm, settings.reach_standoff),
            "guarded_move": GuardedMove(settings.arm),
            "comply": Comply(settings.arm),
            "lift": Lift(settings.arm),
        }
        self.follower = PathFollower(settings.path)
        self.tdt = TurnDriveTurn(settings.tdt)
        self.executor = PlanExecutor(settings.plan)
        self.corner_guard = CornerGuardedMove(settings.corner)
        self._restart()

    def _restart(self) -> None:
        self.active: tuple | None = None  # what the running controller was started with
        self.q_cmd: np.ndarray | None = None
        self.q_hold: np.ndarray | None = None
        self.plan_lead: np.ndarray | None = None  # arm command lead carried into execute_plan
        self.last_twist = (0.0, 0.0)

    def set_robot(self, urdf: str) -> None:
        self.kin = Kinematics(urdf)
        self.q, self.q_time = None, -np.inf
        self.q_out = None
        self._restart()

    def set_mode(self, mode: str) -> None:
        if mode not in MODES:
            self.mode_fault = f"unknown mode '{mode}' (known: {', '.join(MODES)})"
            return
        # The same mode again after a refused one only clears the refusal: the running controller
        # goes on (a refused cycle restarts nothing), and a refused target stays refused until a
        # valid target or another mode arrives.
        self.mode_fault = ""
        if mode != self.mode:
            self.mode = mode
            self.target_fault = ""
            q_cmd = self.q_cmd
            self._restart()
            if mode in ARM_CONTROLLERS + ("execute_plan",):
                self.q_cmd = (
                    q_cmd  # bumpless: the next arm controller continues from the last command
                )

    def set_target(self, frame: str, position, quaternion_xyzw) -> None:
        values = np.array([*position, *quaternion_xyzw], float)
        if frame not in TARGET_FRAMES:
            self.target_fault = f"target frame '{frame}' refused (must be odom or base_link)"
            return
        if not np.all(np.isfinite(values)) or np.linalg.norm(values[3:]) < 1e-9:
            self.target_fault = "target has NaN/inf or a zero quaternion"
            return
        if np.abs(values[:3]).max() > MAX_TARGET_RANGE:
            self.target_fault = f"target position beyond {MAX_TARGET_RANGE:.0f} m"
            return
        p, rot = values[:3], Rotation.from_quat(values[3:]).as_matrix()
        if frame == "base_link":
            if self.pose is None:
                self.target_fault = "base_link target before any /odom"
                return
            x, y, yaw = self.pose
            r_ob = Rotation.from_euler("z", yaw).as_matrix()
            p, rot = r_ob @ p + [x, y, 0.0], r_ob @ rot
        self.target, self.target_fault = (p, rot), ""
        self.target_serial += 1

    def set_path(self, points_xy: np.ndarray, frame: str) -> None:
        pts = np.asarray(points_xy, float).reshape(-1, 2)
        if frame != "odom" or len(pts) < 2 or not np.all(np.isfinite(pts)):
            self.target_fault = (
                f"path refused (frame '{frame}', {len(pts)} points; needs odom, >= 2 finite)"
            )
            return
        self.path, self.target_fault = pts, ""
        self.path_serial += 1

    def set_plan(self, joint_names: list[str], points: list[list[float]]) -> None:
        try:
            self.plan, self.plan_fault = segments_from(joint_names, points), ""
            self.plan_serial += 1
        except ValueError as exc:
            self.plan, self.plan_fault = None, f"plan refused: {exc}"

    def on_joint_state(self, names: list[str], positions: list[float], t: float) -> None:
        if self.kin is None:
            return
        if len(names) != len(positions):
            self.q_fault = "/joint_states names and positions differ in length"
            return
        try:
            q = self.kin.positions_from(names, positions)
        except KeyError as exc:
            self.q_fault = f"/joint_states lacks joint {exc}"
            return
        if not np.all(np.isfinite(q)):
            self.q_fault = "NaN in /joint_states"
            return
        if self.q is not None and np.abs(q - self.q).max() > TELEPORT_JUMP + TELEPORT_SPEED * abs(
            t - self.q_time
        ):
            # Teleported: the robot holds where the joints are now until a new mode comes. Held at
            # the old pose, the arms drove back to it after a reset; a running arm or base
            # controller would go on toward a reference of the old world (after a platform
            # trial's success: its lift, whose arms then knocked the next trial's box).
            self.mode, self.q_out = "hold", None
            self._restart()
        self.q, self.q_time, self.q_fault = q, t, ""

    def on_odom(self, x: float, y: float, yaw: float, t: float) -> None:
        if np.all(np.isfinite([x, y, yaw])):
            self.pose, self.pose_time = (x, y, yaw), t

    def on_wrench(self, palm: str, sensor: str, force_z: float, t: float) -> None:
        if np.isfinite(force_z):
            self.forces_z[(palm, sensor)] = (force_z, t)

    # --- the cycle ----------------------------------------------------------------------------
    def _palm_forces(self, t: float, required: bool) -> dict[str, PalmForces]:
        out = {}
        for palm in self.kin.palms:
            heel = self.forces_z.get((palm.name, "heel"))
            tips = self.forces_z.get((palm.name, "tips"))
            fresh = [
                s for s in (heel, tips) if s is not None and t - s[1] <= self.settings.input_timeout
            ]
            if len(fresh) < 2:
                if required:
                    raise Refused(
                        f"stale /{palm.name} wrench (none within {self.settings.input_timeout} s)"
                    )
                continue
            out[palm.name] = PalmForces.from_wrench_z(heel[0], tips[0])
        return out

    def _check_inputs(self, t: float) -> None:
        if self.mode_fault:
            raise Refused(self.mode_fault, "command")
        if self.kin is None:
            raise Refused("no /robot_description yet")
        if self.q_fault:
            raise Refused(self.q_fault)
        if self.q is None or t - self.q_time > self.settings.input_timeout:
            raise Refused(f"stale /joint_states (none within {self.settings.input_timeout} s)")
        if self.target_fault:
            raise Refused(self.target_fault, "command")
        if self.mode in BASE_MODES + ("reach", "guarded_move", "comply", "lift") and (
            self.pose is None or t - self.pose_time > self.settings.input_timeout
        ):
            raise Refused(f"stale /odom (none within {self.settings.input_timeout} s)")

    def step(self, t: float, dt: float) -> Output:
        try:
            self._check_inputs(t)
            forces = self._palm_forces(t, self.mode in ARM_FORCE_MODES)
            qdot_or_q, v, w, converged, values = self._run(forces, dt)
        except (
            Refused,
            ValueError,
        ) as exc:  # ValueError: a controller failed or not for this robot
            fault = exc.fault if isinstance(exc, Refused) else "controller"
            return self._hold_output(
                ERROR, f"{self.mode}: error: {exc}", {"reason": str(exc), "fault": fault}
            )
        v, w = limit(v, w, self.last_twist, self.settings.base, dt)
        self.last_twist = (v, w)
        for name, f in forces.items():
            values[f"{name}_heel_force"], values[f"{name}_tips_force"] = f.heel, f.tips
        values.update(mode=self.mode, converged=converged)
        self.q_hold = None
        self.q_out = np.array(qdot_or_q, dtype=float)
        return Output(
            self.kin.joint_names,
            qdot_or_q,
            v,
            w,
            OK,
            f"{self.mode}: {'converged' if converged else 'running'}",
            values,
        )

    def brake(self) -> None:
        """The node sent zero base velocity for a cycle it skipped: accelerate from rest again."""
        self.last_twist = (0.0, 0.0)

    def _hold_output(self, level: int, message: str, values: dict) -> Output:
        """Zero base velocity; joints held at the last command (before any: where they are).

        The last command, not the measured joints, so that palms pressing a box keep pressing
        (holding the measured joints relaxes a squeeze by the servos' sag). The running controller
        keeps its state and goes on once its inputs are back: a stale input under load is no new
        task (restarting sent the corner guarded move back to its first phase and a half-done
        plan back to its start: docs/controller.md).
        """
        self.last_twist = (0.0, 0.0)
        if self.q_hold is None:
            self.q_hold = self.q_out if self.q_out is not None or self.q is None else self.q.copy()
        values.update(mode=self.mode, converged=False)
        names = self.kin.joint_names if self.kin is not None and self.q_hold is not None else []
        positions = self.q_hold if names else np.zeros(0)
        return Output(names, positions, 0.0, 0.0, level, message, values)

    def _integrate(self, qdot: np.ndarray, dt: float) -> np.ndarray:
        """Position targets from joint velocities, never leading the measured joints by much."""
        qdot = self.kin.clamp_velocity(self.q, qdot, dt)
        lead = self.settings.max_joint_lead
        # np.clip twice, as np.minimum(np.maximum()) (the same values, a fraction of its overhead)
        q_cmd = np.minimum(np.maximum(self.q_cmd + qdot * dt, self.q - lead), self.q + lead)
        self.q_cmd = np.minimum(np.maximum(q_cmd, self.kin.lower), self.kin.upper)
        return self.q_cmd.copy()

    def _run(self, forces: dict[str, PalmForces], dt: float):
        mode, kin = self.mode, self.kin
        kin.update(self.q)
        # A new reference restarts the base and plan controllers; the arm controllers keep their
        # memory (touch latch, comply lines, lift start) and only track the new reference, since
        # the policy re-sends the refined box estimate every cycle.
        key = (
            (mode,)
            if mode in KEEP_ON_NEW_TARGET
            else (mode, self.target_serial, self.path_serial, self.plan_serial)
        )
        starting = self.active != key
        if starting:
            self.active = key
            # execute_plan keeps the last arm command's lead over the measured joints: it is what
            # presses the palm on the box (the servos sag under load), and dropping it at the switch
            # lets the palm fall off the corner box's edge (contact lost, guarded_move re-entered).
            self.plan_lead = np.zeros(len(self.q)) if self.q_cmd is None else self.q_cmd - self.q
            if mode not in ARM_CONTROLLERS:
                self.q_cmd = None  # the other modes hold q_entry or follow the plan
            elif self.q_cmd is None:
                # Only then from the measured joints: restarting from them would throw away the
                # commanded lead, and a palm pressing 1 mm into its pad would spring off the box.
                self.q_cmd = self.q.copy()
            self.q_entry = self.q.copy()
        if mode in ("idle", "hold"):
            return self.q_entry, 0.0, 0.0, True, {}
        if mode == "follow_path":
            if self.path is None:
                raise Refused("follow_path without a /controller/path", "reference")
            if starting:
                self.follower.reset(self.path)
            cmd = self.follower.step(self.pose, dt)
            return self._base_output(
                cmd, path_progress=self.follower.progress / max(self.follower.length, 1e-9)
            )
        if mode == "turn_drive_turn":
            if self.target is None:
                raise Refused("turn_drive_turn without a /controller/target", "reference")
            if starting:
                p, rot = self.target
                self.tdt.reset((p[0], p[1], float(np.arctan2(rot[1, 0], rot[0, 0]))))
            cmd = self.tdt.step(self.pose)
            return self._base_output(cmd, tdt_state=self.tdt.state)
        if mode == "execute_plan":
            return self._run_plan(forces, starting, dt)
        if self.target is None:
            raise Refused(f"{mode} without a /controller/target", "reference")
        if mode == "guarded_move" and is_corner_robot(kin):
            return self._run_corner_guarded(forces, starting, dt)
        controller = self.controllers[mode]
        if starting:
            controller.reset(kin)
        if mode == "lift":
            goal = box_in_base(self.target[0], self.target[1], self.pose, 0.0).position
            result = controller.step(kin, goal, forces)
        else:
            box = box_in_base(
                self.target[0], self.target[1], self.pose, self.settings.box_half_width
            )
            result = controller.step(kin, box, forces)
        return self._integrate(result.qdot, dt), 0.0, 0.0, result.converged, dict(result.errors)

    def _run_corner_guarded(self, forces: dict[str, PalmForces], starting: bool, dt: float):
        """The single-palm guarded move: the target is the box's near bottom edge (odom), its
        orientation the heading to face the wall with (corner_stages.CornerGuardedMove)."""
        if "palm" not in forces:
            raise Refused("guarded_move needs the 'palm' heel/tips sensors", "controller")
        if starting:
            self.corner_guard.reset()
        p, rot = self.target
        cmd = self.corner_guard.step(
            self.kin, self.pose, p[:2], math.atan2(rot[1, 0], rot[0, 0]), forces["palm"].total, dt
        )
        return self._integrate(cmd.qdot, dt), cmd.v, cmd.w, cmd.converged, cmd.errors

    def _base_output(self, cmd, **values) -> tuple:
        """A base controller's cycle: the arm held where the mode began, its twist, its errors."""
        return (
            self.q_entry,
            cmd.v,
            cmd.w,
            cmd.converged,
            {"distance_error": cmd.distance_error, "heading_error": cmd.heading_error, **values},
        )

    def _run_plan(self, forces: dict[str, PalmForces], starting: bool, dt: float):
        if self.plan_fault:
            raise Refused(self.plan_fault, "plan")
        if self.plan is None:
            raise Refused("execute_plan without a /palm_planner/plan", "reference")
        kin = self.kin
        for joint in ("arm_joint", "palm_joint"):
            if joint not in kin.joint_names:
                raise Refused(f"execute_plan needs joint '{joint}' (corner robot)", "controller")
        if "palm" not in forces:
            raise Refused("execute_plan needs the 'palm' heel/tips sensors", "controller")
        if starting:
            self.executor.reset(self.plan, self.pose)
        ia, ip = kin.joint_names.index("arm_joint"), kin.joint_names.index("palm_joint")
        cmd = self.executor.step(self.pose, self.q[ia], self.q[ip], forces["palm"].total, dt)
        # Plan joints track the plan's ramped references; the other joints hold.
        q = self.q_entry.copy()
        q[ia] = clamp(cmd.arm + self.plan_lead[ia], kin.lower[ia], kin.upper[ia])
        q[ip] = clamp(cmd.palm + self.plan_lead[ip], kin.lower[ip], kin.upper[ip])
        return (
            q,
            cmd.v,
            cmd.w,
            cmd.done,
            {
                "plan_segment": cmd.segment,
                "plan_segments": len(self.plan),
                "plan_segment_action": cmd.action,
                "plan_segment_progress": cmd.progress,
                "force_error": self.executor.gains.force_reference - forces["palm"].total,
            },
        )
