"""The state objects: one per row of a refining table, with what the policy does in that row.

A row's domain and goal stay in state_table (the one place the conditions are written and
checked); a state object adds the behaviour: `enter` (one-off work: a touch fused into the
estimate, the lift's start), `step` (each cycle: the controller's mode and reference; returns a
failure reason or ''), `exit`, the streams it needs (`needs`) and its time limit (`timeout`).
The navigation rows, the same in both tables, are here; platform.py and corner.py hold the rest.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from refining_policy.approach_object import approach_reference, facing_frame, front_pose
from refining_policy.nurbs_path import approach_path
from refining_policy.occupancy import build_grid, to_ros_data
from refining_policy.policy.config import Config
from refining_policy.policy.data import (
    Answer,
    Commands,
    GridCommand,
    OdomSample,
    PathCommand,
    Target,
)
from refining_policy.policy.world import World
from refining_policy.state_table import Predicate, RefinementMonitor, Situation, State
from palm_common.angles import wrap

#: streams needed before the first state is known (the first detection places the box)
STARTING_NEEDS = ("odom", "tf", "detection")


@dataclass
class Trial:
    """What one trial remembers across its states."""

    monitor: RefinementMonitor
    started: float
    states: list["StateBehaviour"]
    lift_start_z: float | None = None  # palms' mean height when the lift began (odom)
    plan_ready: bool = False  # /plan_pickup answered with a plan
    # the newest sensor stamp when a silence was first found (None: none found): the silence
    # ends the trial only once newer data of the other streams has come in (core._cycle)
    silent_at: float | None = None
    sent_target: Target | None = None  # the last /controller/target and /controller/path sent,
    sent_path: PathCommand | None = None  # sent again to repair a refusal
    fault_logged: str = ""  # the controller error last logged (once per run of it)
    sigma_at_exit: dict[str, float] = field(default_factory=dict)
    answers: dict[int, Answer] = field(default_factory=dict)
    # the last odometry sample taken before the start: a jump from it (a reset just before the
    # start) is where the trial starts from, not a fault of it
    odom_before: OdomSample | None = None


@dataclass
class Cycle:
    """One call of the core as a state object sees it: the time, what is known, what to send."""

    t: float
    wall: float
    cfg: Config
    world: World
    trial: Trial
    out: Commands
    next_request: Callable[[], int]
    plan_service_ready: bool = False
    path_info: str | None = None

    def log(self, text: str, level: str = "info") -> None:
        self.out.logs.append((level, text))

    def send_target(self, position, yaw: float) -> None:
        self.out.target = Target(np.asarray(position, float), float(yaw))

    def call_plan(self) -> int:
        """Ask the node to call /plan_pickup; the answer comes back under the returned number."""
        self.out.call_plan = self.next_request()
        return self.out.call_plan

    def set_planner_wall(self, wall: float) -> int:
        """Ask the node to set the planner's `wall_along_heading`; the answer comes back under the
        number."""
        request = self.next_request()
        self.out.set_planner_wall = (request, float(wall))
        return request

    def answer(self, request: int | None) -> Answer | None:
        return self.trial.answers.get(request) if request is not None else None


class StateBehaviour:
    """A row of the table at run time; by default it runs the row's controller, nothing else."""

    #: streams whose silence ends the trial in this state
    needs: tuple[str, ...] = ("odom", "tf", "wrench")

    def __init__(self, row: State) -> None:
        self.row = row

    @property
    def name(self) -> str:
        return self.row.name

    @property
    def refines(self) -> tuple[Predicate, ...]:
        """The row's domain: the previous row's domain and what this row adds to it."""
        return self.row.condition

    @property
    def prepares(self) -> tuple[Predicate, ...]:
        """The row's goal: what its controller delivers, inside the next row's domain."""
        return self.row.goal

    def reached(self, situation: Situation, slack: float) -> bool:
        """The goal reached inside the domain, loosened by `slack` once entered (hysteresis)."""
        return self.row.goal_reached(situation, slack)

    def timeout(self, cfg: Config) -> float:
        return cfg[f"timeout_{self.name}"]

    def enter(self, ctx: Cycle, situation: Situation) -> None:
        """One-off work on entering the state (after the previous state's `exit`)."""

    def step(self, ctx: Cycle, situation: Situation) -> str:
        """One cycle in the state; a failure reason ends the trial ('' goes on)."""
        ctx.out.mode = self.row.controller
        return ""

    def exit(self, ctx: Cycle) -> None:
        """One-off work on leaving the state for another one."""


class ApproachRegion(StateBehaviour):
    """Grid from this cycle's scan, a NURBS path to the region around the object, both in odom."""

    needs = ("odom", "tf", "detection", "scan")

    def step(self, ctx: Cycle, situation: Situation) -> str:
        world, cfg = ctx.world, ctx.cfg
        if world.scan is None:
            return super().step(ctx, situation)  # the first scan is at most a laser period away
        robot, obj = world.robot, world.object()
        grid = build_grid(world.scan_in_robot_frame(), cfg.grid, cfg["robot_half_width"])
        c, s = math.cos(robot[2]), math.sin(robot[2])

        def to_robot(x: float, y: float) -> np.ndarray:
            dx, dy = x - robot[0], y - robot[1]
            return np.array([c * dx + s * dy, -s * dx + c * dy])

        via = front_pose(facing_frame(obj, cfg.approach), cfg["via_distance"])
        path = approach_path(grid, to_robot(via[0], via[1]), to_robot(obj[0], obj[1]), cfg.path)
        o = grid.spec.origin
        ctx.out.grid = GridCommand(
            (robot[0] + c * o - s * o, robot[1] + s * o + c * o, robot[2]),
            float(grid.spec.resolution),
            grid.spec.cells,
            to_ros_data(grid),
        )
        if path is None or not path.ok:
            # No new path that is collision-free and keeps the turning radius (the library already
            # fell back to lines and arcs): the controller keeps following the last one until the
            # next scan.
            ctx.path_info = "no usable path: " + (path.reason if path else "no free goal")
            return super().step(ctx, situation)
        ctx.path_info = (
            f"ok: {len(path.inserted)} inserted, "
            f"min radius {path.min_radius:.2f} m, clearance {path.min_clearance:.2f} m"
        )
        pts = np.column_stack(
            [
                robot[0] + c * path.points[:, 0] - s * path.points[:, 1],
                robot[1] + s * path.points[:, 0] + c * path.points[:, 1],
            ]
        )
        # every other sample: the controller's follower needs no more, and the message halves
        ctx.out.path = PathCommand(pts[::2], path.yaws()[::2] + robot[2])
        return super().step(ctx, situation)


class ApproachObject(StateBehaviour):
    """Table II: a turn-drive-turn to each via pose in turn; never back to an earlier one."""

    needs = ("odom", "tf")

    def __init__(self, row: State) -> None:
        super().__init__(row)
        self.substate = 0  # highest Table II state reached in this trial
        self.sent: tuple[float, float, float] | None = None  # the goal the controller has

    def step(self, ctx: Cycle, situation: Situation) -> str:
        world = ctx.world
        sub, ref = approach_reference(
            world.robot, world.object(), ctx.cfg.approach, max(self.substate, 1)
        )
        if sub != self.substate:
            ctx.log(
                f"approach_object state {sub}: turn-drive-turn to "
                f"({ref[0]:.2f}, {ref[1]:.2f}, {math.degrees(ref[2]):.0f} deg)"
            )
            self.substate = sub
        last = self.sent
        if (
            last is None
            or math.hypot(ref[0] - last[0], ref[1] - last[1]) > 0.02
            or abs(wrap(ref[2] - last[2])) > 0.02
        ):
            ctx.send_target([ref[0], ref[1], 0.0], ref[2])
            self.sent = ref
            world.arrival.target_sent(ctx.t)
        return super().step(ctx, situation)

    def exit(self, ctx: Cycle) -> None:
        # The next states' targets replace the goal in the controller: re-send it on coming back
        # (not re-sent, the controller would drive the base on towards reach's box pose, into the
        # platform).
        self.sent = None
