"""The refining state table (refinement paper, Table III) as data, its structural checks and a
run-time monitor.

A state is a condition over the robot's situation (the domain of the controller it runs) and the
goal region that controller delivers the robot to. The table is a *refining sequence* when
(1) domains are nested, D(pi_k+1) subset of D(pi_k), and (2) each controller prepares the next,
g(pi_k) subset of D(pi_k+1). Both are checked on the data, so a table (or a parameter update that
rebuilds one) that breaks them is refused with the reason. At run time the robot's state is the
deepest state whose condition holds (the smallest domain containing the configuration, section IV)
and the monitor reports every return to a state already left: the refinement property says that
never happens, so a violation is reported, not ignored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Iterable


@dataclass(frozen=True)
class Situation:
    """What the policy knows of the robot relative to the object, each cycle.

    Distances in metres, angles in radians; booleans are contact states with hysteresis applied
    by the caller. `pose_error`/`heading_error` measure the base against the approach-object goal
    pose (directly in front of the object), `base_speed` is how fast it still moves (m/s, turning
    counted at the robot's half width); `lift_height` is how far the palms rose since the lift
    began; `plan_ready`/`plan_progress` are the corner scenario's palm plan (0..1 executed).
    """

    d_base: float = math.inf
    pose_error: float = math.inf
    heading_error: float = math.inf
    base_speed: float = math.inf
    d_palms: float = math.inf
    c_palms: bool = False
    c_heel: bool = False
    c_tips: bool = False
    lift_height: float = 0.0
    plan_ready: bool = False
    plan_progress: float = 0.0


_VARIABLES = {f.name for f in fields(Situation)}


@dataclass
class ContactSwitch:
    """One contact sensor's "in contact" state from its normal force (the c_* of a Situation).

    Made above `threshold`; released only once the force has stayed at or below `release` for
    `release_time` (s, by the wrench stamps, i.e. sim time). The hysteresis keeps noise at the
    threshold from flickering; the release time keeps a dip of a few samples (the corner palm's
    touch at the first PUSH can dip to one 50 Hz sample at 0.06 N between 0.3-0.5 N) from being
    read as the palm leaving the box, which a real loss, lasting seconds, still is. 0 releases at
    once.
    """

    on: bool = False
    below_since: float | None = None

    def update(
        self, force: float, stamp: float, threshold: float, release: float, release_time: float
    ) -> bool:
        """The contact state after a sample of `force` (N) at `stamp` (s)."""
        if not self.on:
            self.on, self.below_since = force > threshold, None
        elif force > release:
            self.below_since = None
        else:
            if self.below_since is None:
                self.below_since = stamp
            self.on = stamp - self.below_since < release_time
            if not self.on:
                self.below_since = None
        return self.on


@dataclass(frozen=True)
class Predicate:
    """`variable op value` with op one of '<', '>', '=='; booleans use '=='."""

    variable: str
    op: str
    value: float | bool

    def __post_init__(self) -> None:
        if self.variable not in _VARIABLES:
            raise ValueError(f"unknown situation variable '{self.variable}'")
        if self.op not in ("<", ">", "=="):
            raise ValueError(f"unknown comparison '{self.op}'")

    def holds(self, situation: Situation, slack: float = 0.0) -> bool:
        """Whether the situation satisfies it; `slack` loosens thresholds by that fraction."""
        x = getattr(situation, self.variable)
        if self.op == "<":
            return x < self.value * (1.0 + slack)
        if self.op == ">":
            return x > self.value * (1.0 - slack)
        return x == self.value

    def implies(self, other: "Predicate") -> bool:
        """True when every situation satisfying self satisfies other (same variable, tighter)."""
        if self.variable != other.variable or self.op != other.op:
            return False
        if self.op == "<":
            return self.value <= other.value
        if self.op == ">":
            return self.value >= other.value
        return self.value == other.value

    def __str__(self) -> str:
        return f"{self.variable} {self.op} {self.value}"


def _implies_all(
    premises: Iterable[Predicate], conclusions: Iterable[Predicate]
) -> list[Predicate]:
    """The conclusions not implied by any single premise (empty: the conjunction implies them)."""
    premises = list(premises)
    return [c for c in conclusions if not any(p.implies(c) for p in premises)]


@dataclass(frozen=True)
class State:
    """One row of the table: its domain (condition), controller, and the controller's goal."""

    name: str
    controller: str
    condition: tuple[Predicate, ...]
    goal: tuple[Predicate, ...]
    description: str = ""

    def holds(self, situation: Situation, slack: float = 0.0) -> bool:
        return all(p.holds(situation, slack) for p in self.condition)

    def goal_reached(self, situation: Situation, slack: float = 0.0) -> bool:
        """Goal met inside the domain; `slack` loosens the domain as for a state already entered."""
        return self.holds(situation, slack) and all(p.holds(situation) for p in self.goal)


@dataclass(frozen=True)
class RefiningTable:
    """An ordered refining sequence of states, coarse to fine."""

    name: str
    states: tuple[State, ...]

    def problems(self) -> list[str]:
        """Every way the table fails to be a refining sequence; empty when it is one."""
        out: list[str] = []
        if not self.states:
            return ["the table has no states"]
        names = [s.name for s in self.states]
        if len(set(names)) != len(names):
            out.append(f"state names are not unique: {names}")
        for a, b in zip(self.states, self.states[1:]):
            for c in _implies_all(b.condition, a.condition):
                out.append(
                    f"domains not nested: '{b.name}' does not imply '{a.name}' condition {c}"
                )
            for c in _implies_all(a.goal + a.condition, b.condition):
                out.append(f"'{a.name}' does not prepare '{b.name}': its goal does not imply {c}")
        if not self.states[-1].goal:
            out.append(
                f"the last state '{self.states[-1].name}' has no goal (no success condition)"
            )
        return out

    def check(self) -> "RefiningTable":
        """Raise ValueError naming every structural problem; returns self for chaining."""
        problems = self.problems()
        if problems:
            raise ValueError(
                f"table '{self.name}' is not a refining sequence: " + "; ".join(problems)
            )
        return self

    def classify(self, situation: Situation, current: int | None = None, slack: float = 0.0) -> int:
        """Index of the deepest state whose domain contains the situation (0 is the whole space).

        Hysteresis: the domains of the current state and those before it are loosened by `slack`
        (a fraction of each threshold), so sensor noise at a boundary just crossed is not read as
        leaving the state. A deeper state is entered on the exact thresholds of the predicates it
        adds; those it inherits from the current state keep their loosened thresholds, so that
        drift the current state tolerates does not block the next one.
        """
        entered = set(self.states[current].condition) if current is not None else set()
        index = 0
        for i, state in enumerate(self.states):
            if all(
                p.holds(
                    situation,
                    slack if (current is not None and i <= current) or p in entered else 0.0,
                )
                for p in state.condition
            ):
                index = i
        return index

    def succeeded(self, situation: Situation, slack: float = 0.0) -> bool:
        """The last state's goal reached, its domain loosened by `slack` (hysteresis) once
        entered."""
        return self.states[-1].goal_reached(situation, slack)

    def index(self, name: str) -> int:
        return [s.name for s in self.states].index(name)


def _cumulative(
    rows: list[tuple[str, str, list[Predicate], list[Predicate], str]],
) -> tuple[State, ...]:
    """Build states whose conditions add to the previous state's (Table III's column two)."""
    states, condition = [], []
    for name, controller, added, goal, description in rows:
        condition = condition + added
        states.append(State(name, controller, tuple(condition), tuple(goal), description))
    return tuple(states)


@dataclass(frozen=True)
class Thresholds:
    """Table III's numbers, as ROS parameters set them (metres, radians)."""

    region_radius: float = 2.5
    reach_radius: float = 0.7
    palm_radius: float = 0.2
    pose_tolerance: float = 0.08
    heading_tolerance: float = 0.1
    lift_height: float = 0.10
    standoff: float = 0.6
    stopped_speed: float = 0.02


def _at_pose(t: Thresholds) -> list[Predicate]:
    """The base stopped at the approach-object goal pose (directly in front of the object)."""
    return [
        Predicate("pose_error", "<", t.pose_tolerance),
        Predicate("heading_error", "<", t.heading_tolerance),
        Predicate("base_speed", "<", t.stopped_speed),
    ]


def platform_table(t: Thresholds = Thresholds()) -> RefiningTable:
    """Table III for the two-palm robot: approach region ... lift.

    State 3 adds to the paper's r < 0.7 m that the base is at the approach-object goal pose and has
    stopped there, so the reach does not start while the base is still turning or driving through
    0.7 m (stopping from a turn would carry it out of the pose again).
    """
    at_pose = _at_pose(t)
    rows = [
        (
            "approach_region",
            "follow_path",
            [],
            [Predicate("d_base", "<", t.region_radius)],
            "NURBS path through the grown occupancy grid to the region around the object",
        ),
        (
            "approach_object",
            "turn_drive_turn",
            [Predicate("d_base", "<", t.region_radius)],
            [Predicate("d_base", "<", t.standoff + t.pose_tolerance)] + at_pose,
            "Table II: three turn-drive-turns to the pose directly in front of the object",
        ),
        (
            "reach",
            "reach",
            [Predicate("d_base", "<", t.reach_radius)] + at_pose,
            [Predicate("d_palms", "<", t.palm_radius)],
            "palms to poses beside the box (eq. 2)",
        ),
        (
            "guarded_move",
            "guarded_move",
            [Predicate("d_palms", "<", t.palm_radius)],
            [Predicate("c_palms", "==", True)],
            "palms onto the box sides, stop at contact (eq. 3)",
        ),
        (
            "comply",
            "comply",
            [Predicate("c_palms", "==", True)],
            [Predicate("c_heel", "==", True), Predicate("c_tips", "==", True)],
            "press palms flat: heel and tips in contact (eq. 4)",
        ),
        (
            "lift",
            "lift",
            [Predicate("c_heel", "==", True), Predicate("c_tips", "==", True)],
            [Predicate("lift_height", ">", t.lift_height)],
            "lift with an inward squeeze (eq. 5)",
        ),
    ]
    return RefiningTable("platform", _cumulative(rows))


#: m/s: the corner's guarded move drives at <= 0.03 m/s and the plan's PUSH at 0.03 m/s plus
#: <= 0.01 m/s of force offset (turning counted at the half width, as for base_speed)
CORNER_CREEP_SPEED = 0.05


def corner_table(t: Thresholds = Thresholds()) -> RefiningTable:
    """The corner task's refining sequence: the fine stages are the palm planner's plan.

    guarded_move brings the palm onto the box; `plan_pickup` (a service call, the robot held)
    plans from that contact; `execute_plan` runs the plan until its last segment is done.
    From guarded_move on the base drives itself (the guarded move to the box's edge, the plan's
    PUSHes), so these domains keep of the approach pose only the heading (held by both), the
    base's distance and a creeping base (below CORNER_CREEP_SPEED, which those drives stay under;
    without it guarded_move began inside the final turn of the approach, whose overshoot then left
    its heading domain): approach_object's goal (stopped at the pose) prepares them, but they do
    not inherit its position and stopped predicates.
    """
    at_pose = _at_pose(t)
    facing = [
        Predicate("heading_error", "<", t.heading_tolerance),
        Predicate("base_speed", "<", max(t.stopped_speed, CORNER_CREEP_SPEED)),
    ]
    rows = [
        (
            "approach_region",
            "follow_path",
            [],
            [Predicate("d_base", "<", t.region_radius)],
            "NURBS path through the grown occupancy grid to the region around the box",
        ),
        (
            "approach_object",
            "turn_drive_turn",
            [Predicate("d_base", "<", t.region_radius)],
            [Predicate("d_base", "<", t.standoff + t.pose_tolerance)] + at_pose,
            "Table II: three turn-drive-turns to the pose directly in front of the box",
        ),
        (
            "guarded_move",
            "guarded_move",
            [Predicate("d_base", "<", t.reach_radius)] + facing,
            [Predicate("c_palms", "==", True)],
            "palm face under the box's raised near edge, stop at touch",
        ),
        (
            "plan_pickup",
            "guarded_move",
            [Predicate("c_palms", "==", True)],
            [Predicate("plan_ready", "==", True)],
            "call /plan_pickup while the guarded move keeps the palm's touch (holding the joints "
            "where they were measured dropped the touch: the servos sag under the load)",
        ),
        (
            "execute_plan",
            "execute_plan",
            [Predicate("plan_ready", "==", True)],
            [Predicate("plan_progress", ">", 0.999)],
            "track the palm plan keeping palm contact",
        ),
    ]
    return RefiningTable("corner", _cumulative(rows))


TABLES = {"platform": platform_table, "corner": corner_table}


@dataclass(frozen=True)
class Violation:
    """A return to a state already left: the refinement property broken at time `time`."""

    time: float
    state: str
    left: str

    def __str__(self) -> str:
        return f"re-entered '{self.state}' from '{self.left}' at t={self.time:.2f} s"


@dataclass
class RefinementMonitor:
    """Follows the sequence of states at run time: order, durations, re-entries."""

    table: RefiningTable
    current: int | None = None
    entered_at: float = 0.0
    visited: list[str] = field(default_factory=list)
    durations: dict[str, float] = field(default_factory=dict)
    violations: list[Violation] = field(default_factory=list)

    def observe(self, index: int, time: float) -> Violation | None:
        """Record that the robot is in state `index` at `time`; returns a violation if
        re-entered."""
        if index == self.current:
            return None
        violation = None
        name = self.table.states[index].name
        if self.current is not None:
            left = self.table.states[self.current].name
            self.durations[left] = self.durations.get(left, 0.0) + time - self.entered_at
            if name in self.visited:
                violation = Violation(time, name, left)
                self.violations.append(violation)
        self.visited.append(name)
        self.current, self.entered_at = index, time
        return violation

    def close(self, time: float) -> None:
        """Account the time spent in the current state up to the end of the trial."""
        if self.current is not None:
            name = self.table.states[self.current].name
            self.durations[name] = self.durations.get(name, 0.0) + time - self.entered_at
            self.entered_at = time

    def in_table_order(self) -> bool:
        """True when the states visited appear in table order (skipping allowed, no going back)."""
        order = [self.table.index(n) for n in self.visited]
        return all(a < b for a, b in zip(order, order[1:]))
