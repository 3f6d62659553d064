"""Open-loop execution of a palm plan in the `corner` simulator's physics core (no ROS).

The physical check of issue 4: the robot and the box are teleported to the plan's start (the box
tilted on the palm, which no guarded move from a flat box produces), then the arm and palm joints
and the base follow the plan's trajectory, linearly interpolated between its points, with no
feedback from the box. The joints are servoed on their own encoders (velocity feed-forward plus a
proportional term, as a joint trajectory controller would), the base on its wheel odometry.
Success: afterwards the box touches the palm alone, clear of floor and wall (PyBullet contacts).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p
from sim_bridge.physics import DT
from sim_bridge.worlds import CornerWorld

from .configuration import RobotConfig, RobotGeometry, Solver, State, Task
from .planner import Plan

#: the nominal speeds of the node's trajectory timing (drive m/s, arm rad/s, palm rad/s)
NOMINAL_SPEEDS = (0.02, 0.1, 0.1)


@dataclass(frozen=True)
class Outcome:
    """What the simulator shows after the plan and a hold: contact forces and clearances."""

    contacts: dict[str, float]  # normal force [N] on the box from floor, wall, palm, robot
    floor_clearance: float  # lowest box point above the floor [m]
    wall_clearance: float  # box's nearest point to the wall plane [m]
    weight: float

    @property
    def success(self) -> bool:
        """The box rests on the palm alone, lifted clear (>= 5 mm) of floor and wall."""
        c = self.contacts
        return (
            all(force == 0.0 for name, force in c.items() if name != "palm")
            and c["palm"] > 0.5 * self.weight
            and self.floor_clearance > 0.005
            and self.wall_clearance > 0.005
        )

    def describe(self) -> str:
        forces = ", ".join(f"{k} {v:.2f} N" for k, v in self.contacts.items())
        return (
            f"{'on the palm alone' if self.success else 'NOT on the palm alone'}: {forces}; "
            f"{self.floor_clearance * 1000:.0f} mm above the floor, "
            f"{self.wall_clearance * 1000:.0f} mm off the wall"
        )


def sim_parameters(task: Task, box_depth: float = 0.16, start: State | None = None) -> dict:
    """Corner simulator parameters for the planner's task (box_depth across the palm); with a
    `start` state, the robot starts at its configuration and the box at its tilt against wall
    and floor (the simulator's `start_wall_distance` option: a palm plan's start over ROS)."""
    params = {
        "box_size_x": task.width,
        "box_size_y": box_depth,
        "box_size_z": task.height,
        "box_mass": task.mass,
        "wall_friction": task.mu_wall,
        "floor_friction": task.mu_floor,
        "palm_friction": task.mu_palm,
    }
    if start is not None:
        params.update(
            {
                "box_tilt": float(start.tilt),
                "box_wall_gap": 0.0,
                "start_wall_distance": start.config.distance,
                "start_arm": start.config.arm,
                "start_palm": start.config.palm,
            }
        )
    return params


def corner_world(
    task: Task, box_depth: float = 0.16, seed: int = 0, geometry: RobotGeometry = RobotGeometry()
) -> CornerWorld:
    """A corner world whose box and frictions are the planner's task (box_depth across the palm)
    and whose robot has the geometry's palm pivot."""
    return CornerWorld(
        {**sim_parameters(task, box_depth), "seed": seed},
        palm_pivot_offset=geometry.palm_pivot_offset,
    )


def place_start(world: CornerWorld, state: State, settle: float = 0.5) -> None:
    """Teleport the robot to the state's configuration and the box to its planned pose, and let
    the box settle on the palm for `settle` seconds (joints held)."""
    wall_x = world.params["wall_x"]
    world.set_robot_pose(wall_x - state.config.distance, 0.0, 0.0)
    world.set_arm(state.config.arm, state.config.palm)
    half = 0.5 * state.tilt  # CCW in the plane = about world +y
    world.set_box_pose(
        (wall_x - float(state.com[0]), 0.0, float(state.com[1])),
        (0.0, math.sin(half), 0.0, math.cos(half)),
    )
    world.step(int(round(settle / DT)))


def _servo(
    world: CornerWorld,
    reference: np.ndarray,
    rate: np.ndarray,
    odom_at_start: float,
    start_distance: float,
    gain: float,
) -> None:
    """One step of joint and base tracking of the reference (distance, arm, palm) and its rate."""
    names, q, _, _ = world.joint_states()
    position = dict(zip(names, q))
    speeds = []
    for name, ref, ff in (
        ("arm_joint", reference[1], rate[1]),
        ("palm_joint", reference[2], rate[2]),
    ):
        limit = 0.95 * world.robot.joints[name].velocity
        speeds.append(float(np.clip(ff + gain * (ref - position[name]), -limit, limit)))
    reason = world.command_joints(["arm_joint", "palm_joint"], velocities=speeds)
    if reason:
        raise RuntimeError(f"joint command refused: {reason}")
    x_ref = odom_at_start + (start_distance - reference[0])  # the robot faces the wall
    world.command_base(-rate[0] + 0.2 * gain * (x_ref - world.robot.odometry.x), 0.0)


def execute(
    world: CornerWorld,
    trajectory: list[tuple[float, RobotConfig]],
    hold: float = 1.0,
    gain: float = 20.0,
) -> None:
    """Follow the trajectory open loop, then hold its last point for `hold` seconds."""
    odom0 = world.robot.odometry.x
    d0 = trajectory[0][1].distance
    for (t0, a), (t1, b) in zip(trajectory[:-1], trajectory[1:]):
        qa, qb = a.as_array(), b.as_array()
        n = max(1, int(round((t1 - t0) / DT)))
        rate = (qb - qa) / (n * DT)
        for k in range(1, n + 1):
            _servo(world, qa + (k / n) * (qb - qa), rate, odom0, d0, gain)
            world.step(1)
    last = trajectory[-1][1].as_array()
    for _ in range(int(round(hold / DT))):
        _servo(world, last, np.zeros(3), odom0, d0, gain)
        world.step(1)
    world.command_base(0.0, 0.0)


def lift_until_touch(
    world: CornerWorld, rate: float = 0.03, threshold: float = 1.0, limit: float = 10.0
) -> float:
    """Raise the arm at `rate` (rad/s), palm angle held, until the palm's normal force exceeds
    `threshold` (N), then hold the joints there; returns that force (0 if none within `limit` s)."""
    names, q, _, _ = world.joint_states()
    palm = dict(zip(names, q))["palm_joint"]
    for _ in range(int(round(limit / DT))):
        world.command_joints(["arm_joint", "palm_joint"], velocities=[rate, 0.0])
        world.step(1)
        force = -sum(w[2] for w in world.palm_wrenches().values())
        if force > threshold:
            arm = dict(zip(*world.joint_states()[:2]))["arm_joint"]
            world.command_joints(["arm_joint", "palm_joint"], positions=[arm, palm])
            return force
    return 0.0


def measured_config(world: CornerWorld) -> RobotConfig:
    """The robot's configuration now (ground-truth base distance from the wall, joint encoders)."""
    joints = dict(zip(*world.joint_states()[:2]))
    distance = world.params["wall_x"] - world.robot.base_pose()[0][0]
    return RobotConfig(distance, joints["arm_joint"], joints["palm_joint"])


def outcome(world: CornerWorld, task: Task) -> Outcome:
    """Contacts and clearances of the box now."""
    pos, quat = world.box_pose()
    rot = np.array(p.getMatrixFromQuaternion(quat)).reshape(3, 3)
    half = 0.5 * np.array(
        [world.params["box_size_x"], world.params["box_size_y"], world.params["box_size_z"]]
    )
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    corners = np.asarray(pos) + (signs * half) @ rot.T
    return Outcome(
        world.box_contacts(),
        float(corners[:, 2].min()),
        float(world.params["wall_x"] - corners[:, 0].max()),
        task.weight,
    )


def run_plan(
    task: Task,
    plan: Plan,
    speeds: tuple[float, float, float] = NOMINAL_SPEEDS,
    box_depth: float = 0.16,
    seed: int = 0,
    geometry: RobotGeometry = RobotGeometry(),
) -> Outcome:
    """Place the plan's start in a fresh corner world, execute the plan open loop, judge it."""
    state = Solver(task, geometry).solve(plan.start)
    if state is None:
        raise ValueError("the plan's start configuration does not hold the box")
    world = corner_world(task, box_depth, seed, geometry)
    try:
        place_start(world, state)
        execute(world, plan.trajectory(*speeds))
        return outcome(world, task)
    finally:
        world.close()
