"""The paper's six decoupled palm actions and the validity of one action edge (sections 3-4.1).

Each action changes one robot coordinate and must keep one contact mode (wall, floor, palm):
SR-SR-SR for PUSH, LIFT and TILT-DOWN, SL-SL-SL for TILT-UP (the paper's choice); PULL and LOWER,
which the paper leaves out, get SL-SL-SL (the box follows the retreating palm back down) and are
used only when the mechanics accept them. An edge is valid when, at its start and at
`samples` points along it, the box pose exists, the mode is in quasistatic equilibrium and the
palm velocity lies in the mode's allowed cone (mechanics.allowed_palm_velocities), and the
box's tilt moves the way the mode says (SR-SR turns it up, SL-SL down).

Between the checked points we rely on the paper's near-convexity argument (section 3.2): the
configuration-space paths of these simple actions are close to straight and the stable regions
close to convex in this regime, so checking sampled points stands in for the whole segment.
"""

from __future__ import annotations

import enum
import functools
from dataclasses import dataclass

import numpy as np

from .configuration import RobotConfig, Solver, State, palm_pose
from .contact import Mode
from .mechanics import allowed_palm_velocities


@dataclass(frozen=True)
class ActionSpec:
    label: str
    axis: int  # 0 distance, 1 arm, 2 palm
    sign: int  # direction of the coordinate change
    mode: Mode  # the same mode at wall, floor and palm


class Action(enum.Enum):
    PUSH = ActionSpec("PUSH", 0, -1, Mode.SR)
    PULL = ActionSpec("PULL", 0, +1, Mode.SL)
    LIFT = ActionSpec("LIFT", 1, +1, Mode.SR)
    LOWER = ActionSpec("LOWER", 1, -1, Mode.SL)
    TILT_UP = ActionSpec("TILT-UP", 2, +1, Mode.SL)
    TILT_DOWN = ActionSpec("TILT-DOWN", 2, -1, Mode.SR)

    @property
    def label(self) -> str:
        return self.value.label

    @property
    def rate(self) -> np.ndarray:
        """Unit rate of (distance, arm, palm) for this action."""
        r = np.zeros(3)
        r[self.value.axis] = self.value.sign
        return r

    @classmethod
    def from_label(cls, label: str) -> "Action":
        for a in cls:
            if a.label == label:
                return a
        raise ValueError(f"unknown action {label!r}; known: {[a.label for a in cls]}")


#: the paper's action set for the corner task (section 4.1)
PAPER_ACTIONS = (Action.TILT_UP, Action.PUSH, Action.LIFT, Action.TILT_DOWN)


def moved(config: RobotConfig, action: Action, amount: float) -> RobotConfig:
    """`config` after `amount` (m or rad, >= 0) of `action`."""
    q = config.as_array() + amount * action.rate
    return RobotConfig(float(q[0]), float(q[1]), float(q[2]))


def mode_holds(solver: Solver, state: State, action: Action) -> bool:
    """The action's mode is stable at `state` and the palm velocity keeps it (section 3.1)."""
    return _mode_holds(solver, state.config, state.tilt, action)


@functools.lru_cache(maxsize=16384)
def _mode_holds(solver: Solver, config: RobotConfig, tilt: float, action: Action) -> bool:
    """Cached by (task, robot, configuration, tilt, action): A* meets each state as the end of one
    edge and the start of the next, and the mechanics test is most of the planning time."""
    state = solver.state_at(config, palm_pose(config, solver.geometry), tilt)
    if state is None or len(state.palm_indices) != 1:
        return False
    palm = state.palm_indices[0]
    modes = (action.value.mode,) * len(state.contacts)
    cone = allowed_palm_velocities(list(state.contacts), modes, state.com, palm, solver.task.weight)
    if not cone.stable:
        return False
    v = state.palm.velocity_at(
        state.contacts[palm].point, action.rate, solver.geometry, state.config.arm
    )
    return cone.contains(v)


def apply(
    solver: Solver, state: State, action: Action, amount: float, samples: int
) -> State | None:
    """The state after `amount` of `action`, or None if the edge is not valid all along."""
    if not mode_holds(solver, state, action):
        return None
    up = action.value.mode is Mode.SR
    current = state
    for k in range(1, samples + 1):
        nxt = solver.solve(moved(state.config, action, amount * k / samples), near=current.tilt)
        if nxt is None or (nxt.tilt > current.tilt) != up or not mode_holds(solver, nxt, action):
            return None
        current = nxt
    return current
