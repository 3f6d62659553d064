"""A* over the discretised robot configuration space to the goal surface, then post-processing
(section 4.2).

Goal: a stable SL-BR-SR state (box sliding up the wall, leaving the floor, sliding towards the
palm's heel) with the palm's face on the box's bottom face. That surface is met exactly only off
the grid, so a grid state is a goal when one action reaches the surface within less than a whole
step; that last partial step is solved exactly (root of tilt + palm angle = 0). The heuristic is
the distance, in grid steps, to the bounding box of sampled goal states (zero inside).

Post-processing: with the palm's face flush under the box, PUSH (LIFT when the tips would reach
the wall or floor) slides the palm under the box, which rises along the wall, until the box's
centre of mass is above the palm's contact segment; a final TILT-UP to a level palm turns the box
off the wall, leaving it resting on the palm alone.
"""

from __future__ import annotations

import functools
import heapq
import itertools
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from .actions import Action, apply, moved
from .configuration import PalmPose, RobotConfig, Solver, State, palm_pose
from .contact import Box, Contact, Mode, box_in_corner
from .mechanics import is_stable


@dataclass(frozen=True)
class SearchLimits:
    """Grid resolution (m, rad, rad), bounds of distance, and effort limits."""

    resolution: tuple[float, float, float] = (0.005, math.radians(2.0), math.radians(2.0))
    distance_bounds: tuple[float, float] = (0.3, 1.5)
    max_states: int = 2000
    edge_samples: int = 2
    post_steps: int = 60


@dataclass(frozen=True)
class Step:
    """One action segment of a plan, with the states at its ends."""

    action: str
    amount: float
    start: RobotConfig
    end: RobotConfig
    box: np.ndarray  # box corners at the end
    modes: tuple[str, ...]  # contact modes along the step (wall, floor, palm)
    post: bool = False


@dataclass
class SearchResult:
    steps: list[Step] = field(default_factory=list)
    explored: int = 0
    reason: str = ""

    @property
    def success(self) -> bool:
        return not self.reason


def flush_error(state: State) -> float:
    """Tilt + palm angle: zero when the palm face is parallel to the box's bottom face."""
    return state.tilt + state.config.palm


def face_contacts(solver: Solver, palm: PalmPose, corners: np.ndarray) -> list[Contact] | None:
    """The palm face on the box's bottom face as two contacts at the ends of the shared segment."""
    bl, br = corners[0], corners[1]
    u = (br - bl) / np.linalg.norm(br - bl)
    s_tip, s_heel = (palm.tip - bl) @ u, (palm.heel - bl) @ u
    lo, hi = max(0.0, min(s_tip, s_heel)), min(solver.task.width, max(s_tip, s_heel))
    if hi - lo < 1e-4:
        return None
    n = palm.normal
    return [
        Contact(bl + lo * u, n, solver.task.mu_palm, "palm_tip_end"),
        Contact(bl + hi * u, n, solver.task.mu_palm, "palm_heel_end"),
    ]


def goal_contacts(
    solver: Solver, config: RobotConfig
) -> tuple[list[Contact], np.ndarray, np.ndarray] | None:
    """Wall, floor and palm-face contacts of the flush state at `config` (box tilt = -palm)."""
    tilt = -config.palm
    if not solver.min_tilt < tilt < solver.max_tilt:
        return None
    corner = box_in_corner(
        Box(solver.task.width, solver.task.height), tilt, solver.task.mu_wall, solver.task.mu_floor
    )
    palm = palm_pose(config, solver.geometry)
    faces = face_contacts(solver, palm, corner.corners)
    if faces is None or not solver.environment_clear(config, palm, corner.corners):
        return None
    return [corner.wall, corner.floor, *faces], corner.corners, corner.com


GOAL_MODES = (Mode.SL, Mode.BR, Mode.SR, Mode.SR)


def is_goal(solver: Solver, config: RobotConfig) -> bool:
    found = goal_contacts(solver, config)
    return found is not None and is_stable(found[0], GOAL_MODES, found[2], solver.task.weight)


def config_for_heel(solver: Solver, heel: np.ndarray, palm: float) -> RobotConfig | None:
    """The configuration whose palm (absolute angle `palm`) has its heel at `heel` (inverse
    kinematics; None out of the arm's reach)."""
    g = solver.geometry
    pivot = heel + g.palm_pivot_offset * np.array([-math.cos(palm), math.sin(palm)])
    s = (pivot[1] - g.shoulder_z) / g.arm_length
    if abs(s) > 1.0:
        return None
    arm = math.asin(s)
    return RobotConfig(
        float(pivot[0] + g.palm_pivot_offset + g.shoulder_x + g.arm_length * math.cos(arm)),
        arm,
        palm,
    )


@functools.lru_cache(maxsize=64)
def goal_bounds(
    solver: Solver, palm_samples: int = 16, slide_samples: int = 4
) -> tuple[np.ndarray, np.ndarray] | None:
    """Bounding box (lo, hi) of sampled goal configurations: palm flush under the bottom face.
    Cached per task and robot (it does not depend on the start), so replanning skips it."""
    task, g = solver.task, solver.geometry
    found = []
    for tilt in np.linspace(solver.min_tilt + 1e-3, min(solver.max_tilt, 1.4), palm_samples):
        u = np.array([math.cos(tilt), math.sin(tilt)])
        bl = np.array([task.height * math.sin(tilt), 0.0])
        for s in np.linspace(
            g.palm_length, g.palm_length + task.width, slide_samples, endpoint=False
        ):
            config = config_for_heel(solver, bl + s * u, -float(tilt))
            if config is not None and is_goal(solver, config):
                found.append(config.as_array())
    if not found:
        return None
    arr = np.array(found)
    return arr.min(axis=0), arr.max(axis=0)


def heuristic(
    config: RobotConfig, bounds: tuple[np.ndarray, np.ndarray], resolution: np.ndarray
) -> float:
    q = config.as_array()
    gap = np.maximum(0.0, np.maximum(bounds[0] - q, q - bounds[1])) / resolution
    return float(np.linalg.norm(gap))


#: sub-steps of one grid step searched for the goal surface when the whole step is invalid
GOAL_BRACKET_SAMPLES = 8


def _goal_bracket(
    solver: Solver, state: State, action: Action, step: float
) -> tuple[float, float, float] | None:
    """(lo, hi, tilt at lo): amounts of `action` within one grid step between which the flush
    error changes sign, the box followed continuously from `state`. The whole step is tried
    first; when it is invalid, the step is searched in GOAL_BRACKET_SAMPLES sub-steps: past the
    flush surface the palm's tip turns the box up fast, so the step's end can be beyond the
    contact's continuation while the surface itself lies a fraction of a millimetre in (0.4 mm
    into a 5 mm PUSH: testing only the step's end finds no goal there, "no plan")."""
    end = solver.solve(moved(state.config, action, step), near=state.tilt)
    if end is not None:
        return (0.0, step, state.tilt) if flush_error(end) >= 0.0 else None
    lo, near = 0.0, state.tilt
    for k in range(1, GOAL_BRACKET_SAMPLES):
        amount = step * k / GOAL_BRACKET_SAMPLES
        s = solver.solve(moved(state.config, action, amount), near=near)
        if s is None:
            return None
        if flush_error(s) >= 0.0:
            return lo, amount, near
        lo, near = amount, s.tilt
    return None


def partial_goal(
    solver: Solver, state: State, action: Action, step: float, samples: int
) -> tuple[float, State] | None:
    """The exact partial step (< one grid step) of `action` from `state` onto the goal surface."""
    if flush_error(state) >= 0.0:
        return None
    bracket = _goal_bracket(solver, state, action, step)
    if bracket is None:
        return None
    lo, hi, near = bracket

    def err(amount: float) -> float:
        s = solver.solve(moved(state.config, action, amount), near=near)
        return math.nan if s is None else flush_error(s)

    try:
        amount = brentq(err, lo, hi, xtol=1e-7)
    except ValueError:
        return None
    # stop just short of the surface so the contact is still the face-on-corner one
    reached = apply(solver, state, action, amount * (1.0 - 1e-6), samples)
    if reached is None or not is_goal(solver, moved(state.config, action, amount)):
        return None
    return amount, reached


def _modes_label(mode: Mode) -> tuple[str, ...]:
    return (mode.value,) * 3


def astar(
    solver: Solver, start: State, actions: tuple[Action, ...], limits: SearchLimits
) -> SearchResult:
    """Shortest action sequence (in grid steps) from `start` to the goal surface."""
    res = np.array(limits.resolution)
    bounds = goal_bounds(solver)
    if bounds is None:
        return SearchResult(reason="no stable goal state exists for this box, friction and robot")
    origin = start.config.as_array()
    counter = itertools.count()
    key0 = (0, 0, 0)
    states = {key0: start}
    parents: dict[tuple[int, int, int], tuple[tuple[int, int, int], Action] | None] = {key0: None}
    cost = {key0: 0.0}
    heap = [(heuristic(start.config, bounds, res), next(counter), key0)]
    closed = set()
    lo_d, hi_d = limits.distance_bounds
    while heap:
        _, _, key = heapq.heappop(heap)
        if key in closed:
            continue
        closed.add(key)
        state = states[key]
        if len(closed) > limits.max_states:
            return SearchResult(
                explored=len(closed),
                reason=f"no plan within {limits.max_states} states (explored {len(closed)})",
            )
        for action in actions:
            step = res[action.value.axis]
            hit = partial_goal(solver, state, action, step, limits.edge_samples)
            if hit is not None:
                path = _path(parents, states, key)
                amount, reached = hit
                path.append((action, amount, state, reached))
                return SearchResult(
                    steps=_steps(path) + post_process(solver, reached.config, limits),
                    explored=len(closed),
                )
        for action in actions:
            nkey = tuple(int(k) for k in np.array(key) + action.rate.astype(int))
            if nkey in closed:
                continue
            q = origin + np.array(nkey) * res
            if not lo_d <= q[0] <= hi_d:
                continue
            nxt = apply(solver, state, action, res[action.value.axis], limits.edge_samples)
            if nxt is None:
                continue
            g = cost[key] + 1.0
            if g < cost.get(nkey, math.inf):
                cost[nkey], states[nkey], parents[nkey] = g, nxt, (key, action)
                heapq.heappush(heap, (g + heuristic(nxt.config, bounds, res), next(counter), nkey))
    return SearchResult(
        explored=len(closed),
        reason=f"no plan: the reachable space is exhausted (explored {len(closed)} states)",
    )


def _path(parents, states, key) -> list[tuple[Action, float, State, State]]:
    out = []
    while parents[key] is not None:
        prev, action = parents[key]
        out.append((action, 0.0, states[prev], states[key]))
        key = prev
    return out[::-1]


def _steps(path: list[tuple[Action, float, State, State]]) -> list[Step]:
    """Merge consecutive grid moves of one action into one step."""
    steps: list[Step] = []
    for action, _, a, b in path:
        amount = abs(b.config.as_array() - a.config.as_array())[action.value.axis]
        if steps and steps[-1].action == action.label and not steps[-1].post:
            last = steps[-1]
            steps[-1] = Step(
                last.action, last.amount + amount, last.start, b.config, b.box, last.modes
            )
        else:
            steps.append(
                Step(
                    action.label, amount, a.config, b.config, b.box, _modes_label(action.value.mode)
                )
            )
    return steps


def _on_palm_box(
    solver: Solver, palm: PalmPose
) -> tuple[list[Contact], np.ndarray, np.ndarray] | None:
    """Box flush on the palm with its top-left corner on the wall (floor contact broken)."""
    task = solver.task
    tilt = -palm.angle
    d = palm.direction
    bl_x = task.height * math.sin(tilt)
    lam = (bl_x - palm.pivot[0]) / d[0]
    bl = palm.pivot + lam * d
    corners = Box(task.width, task.height).corners(bl, tilt)
    if corners[:, 1].min() < -1e-9:
        return None
    faces = face_contacts(solver, palm, corners)
    if faces is None:
        return None
    wall = Contact(corners[3], np.array([1.0, 0.0]), task.mu_wall, "wall")
    return [wall, *faces], corners, corners.mean(axis=0)


def post_process(solver: Solver, config: RobotConfig, limits: SearchLimits) -> list[Step]:
    """Slide the palm under the box (PUSH, LIFT) until under its COM, then TILT-UP off the wall."""
    res = limits.resolution
    steps: list[Step] = []
    weight = solver.task.weight
    for _ in range(limits.post_steps):
        found = _on_palm_box(solver, palm_pose(config, solver.geometry))
        if found is not None:
            contacts, corners, com = found
            xs = sorted(c.point[0] for c in contacts[1:])
            if xs[0] + 0.1 * (xs[1] - xs[0]) < com[0] < xs[1] - 0.1 * (xs[1] - xs[0]):
                break
        for action in (Action.PUSH, Action.LIFT):
            nxt = moved(config, action, res[action.value.axis])
            palm = palm_pose(nxt, solver.geometry)
            box = _on_palm_box(solver, palm)
            if box is None or palm.polygon()[:, 0].min() < 0.0 or palm.polygon()[:, 1].min() < 0.0:
                continue
            if not is_stable(box[0], (Mode.SL, Mode.SR, Mode.SR), box[2], weight):
                continue
            _append(steps, action, config, nxt, box[1], ("SL", "BR", "SR"))
            config = nxt
            break
        else:
            return steps
    final = RobotConfig(config.distance, config.arm, 0.0)
    found = _on_palm_box(solver, palm_pose(config, solver.geometry))
    if found is not None:
        corners = _rotate_about(
            found[1], palm_pose(config, solver.geometry).pivot, -(final.palm - config.palm)
        )
        _append(steps, Action.TILT_UP, config, final, corners, ("BR", "BR", "ST"))
    return steps


def _rotate_about(points: np.ndarray, centre: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    rot = np.array([[c, -s], [s, c]])
    return (points - centre) @ rot.T + centre


def _append(
    steps: list[Step],
    action: Action,
    start: RobotConfig,
    end: RobotConfig,
    box: np.ndarray,
    modes: tuple[str, ...],
) -> None:
    amount = abs(end.as_array() - start.as_array())[action.value.axis]
    if steps and steps[-1].action == action.label:
        last = steps[-1]
        steps[-1] = Step(last.action, last.amount + amount, last.start, end, box, modes, True)
    else:
        steps.append(Step(action.label, amount, start, end, box, modes, True))
