"""The whole palm pickup pipeline: start configuration -> box pose -> A* -> post-processing ->
Plan."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .actions import PAPER_ACTIONS, Action, mode_holds
from .configuration import RobotConfig, RobotGeometry, Solver, State, Task, box_polygon
from .search import SearchLimits, Step, astar, config_for_heel


@dataclass
class Plan:
    """Actions with their sizes, the configurations between them, and what the search cost."""

    start: RobotConfig
    steps: list[Step] = field(default_factory=list)
    explored: int = 0
    reason: str = ""
    start_tilt: float | None = None

    @property
    def success(self) -> bool:
        return not self.reason

    def configs(self) -> list[RobotConfig]:
        """Configuration at every action boundary, the start first."""
        return [self.start] + [s.end for s in self.steps]

    def summary(self) -> str:
        """One line in words: 'TILT-UP 14 deg, PUSH 3.1 cm, LIFT 6.0 cm, ...'."""
        if not self.success:
            return self.reason
        return ", ".join(describe(s) for s in self.steps)

    def durations(self, drive_speed: float, arm_speed: float, palm_speed: float) -> list[float]:
        """Nominal time of each step from the nominal speeds (m/s, rad/s, rad/s)."""
        speed = (drive_speed, arm_speed, palm_speed)
        return [float(max(abs(s.end.as_array() - s.start.as_array()) / speed)) for s in self.steps]

    def trajectory(
        self, drive_speed: float, arm_speed: float, palm_speed: float
    ) -> list[tuple[float, RobotConfig]]:
        """(time from start, configuration) at every action boundary: what /palm_planner/plan
        carries and what an executor interpolates linearly in between."""
        times = np.cumsum([0.0] + self.durations(drive_speed, arm_speed, palm_speed))
        return [(float(t), c) for t, c in zip(times, self.configs())]


def describe(step: Step) -> str:
    if step.action in ("PUSH", "PULL"):
        return f"{step.action} {step.amount * 100:.1f} cm"
    return f"{step.action} {math.degrees(step.amount):.0f} deg"


def plan_pickup(
    task: Task,
    start: RobotConfig,
    geometry: RobotGeometry = RobotGeometry(),
    limits: SearchLimits = SearchLimits(),
    actions: tuple[Action, ...] = PAPER_ACTIONS,
) -> Plan:
    """Plan from `start`; on failure the Plan's reason says why."""
    solver = Solver(task, geometry)
    state = solver.solve(start)
    if state is None:
        return Plan(
            start,
            reason="start configuration is invalid: the palm does not hold the box "
            f"against wall and floor there (or something penetrates); {describe_start(start)}",
        )
    if not any(mode_holds(solver, state, a) for a in actions):
        return Plan(
            start,
            start_tilt=state.tilt,
            reason="start configuration is not statically stable under any action's mode; "
            + describe_start(start, state),
        )
    result = astar(solver, state, actions, limits)
    reason = f"{result.reason}; {describe_start(start, state)}" if result.reason else ""
    return Plan(start, merged(result.steps), result.explored, reason, state.tilt)


def merged(steps: list[Step]) -> list[Step]:
    """Consecutive steps of one action as one step: the search and its post-processing each merge
    their own, but the search's last PUSH and the post-processing's first read 'PUSH 0.3 cm, PUSH
    4.0 cm' in a summary and put a needless boundary in the trajectory. A merged step keeps the
    contact modes it starts in, and counts as post-processing only if all its parts are."""
    out: list[Step] = []
    for step in steps:
        if out and out[-1].action == step.action:
            last = out[-1]
            out[-1] = Step(
                last.action,
                last.amount + step.amount,
                last.start,
                step.end,
                step.box,
                last.modes,
                last.post and step.post,
            )
        else:
            out.append(step)
    return out


def describe_start(start: RobotConfig, state: State | None = None) -> str:
    """The start in words, for failure reasons: a user sees whether the touch was where a plan
    can begin (e.g. the contact too near the palm's tips, docs/planner.md)."""
    text = (
        f"start {start.distance * 100:.1f} cm from the wall, "
        f"arm {math.degrees(start.arm):.1f} deg, palm {math.degrees(start.palm):.1f} deg"
    )
    if state is None:
        return text
    palm = state.palm
    from_tips = min(
        float((palm.tip - state.contacts[i].point) @ palm.direction) for i in state.palm_indices
    )
    return (
        f"{text}: box tilt {math.degrees(state.tilt):.1f} deg, {state.palm_type.value} contact "
        f"{from_tips * 100:.1f} cm from the palm's tips"
    )


def start_holding(
    task: Task, tilt: float, palm: float, from_tip: float, geometry: RobotGeometry = RobotGeometry()
) -> RobotConfig | None:
    """The configuration whose palm (absolute angle `palm`) holds the box, tilted `tilt` in the
    corner, with its face under the box's raised bottom-right edge `from_tip` from the tips (None
    if the arm cannot reach it). Gives starts for other boxes than the reference one."""
    edge = box_polygon(task, tilt)[1]
    direction = np.array([-math.cos(palm), math.sin(palm)])  # heel -> tips
    return config_for_heel(
        Solver(task, geometry), edge - (geometry.palm_length - from_tip) * direction, palm
    )


#: the reference corner task's start: box tilted 15 deg, held by the palm's face under its raised
#: bottom-right edge 4 cm from the tips (docs/planner.md)
REFERENCE_START = RobotConfig(0.772, -0.319, -0.436)


#: the palm paper's plan shape (TILT-UP, PUSH, LIFT, then post-processing PUSH and TILT-UP) needs
#: the palm pivot between heel and tips (tipping up lowers a contact behind it, so the box can
#: turn back down SL-SL-SL) and a slippery floor (SL-SL-SL needs the palm to push the box's foot
#: towards the wall against floor friction): docs/planner.md "The paper's plan shape"
PAPER_TASK = Task(width=0.20, height=0.10, mass=0.5, mu_wall=0.1, mu_floor=0.1, mu_palm=0.2)
PAPER_GEOMETRY = RobotGeometry(palm_pivot_offset=0.12)
#: box tilted 33 deg, palm 43 deg tips-down under its raised edge, 1 cm behind the mid pivot
PAPER_START = RobotConfig(0.7307, -0.4039, -0.7505)
