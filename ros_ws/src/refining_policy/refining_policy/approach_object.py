"""The APPROACH OBJECT policy (refinement paper, II.B, Table II).

Three discrete states partition the robot-object poses; each runs one turn-drive-turn (Table I,
executed by the controller's `turn_drive_turn` mode) to a via point:
  1. farther than `far_radius` (1.8 m): to the point between robot and object `via_distance`
     (1.5 m) from the object;
  2. nearer: to the pose `via_distance` directly in front of the object, facing it;
  3. in the corridor in front of the object (laterally within `corridor_half_width` of its front
     axis, no farther than the via pose, facing it): to the pose `standoff` (0.6 m) in front.
The paper's state 3 is "a small radius around the pose 1.5 m in front"; it is extended here along
the front axis so that the final drive toward 0.6 m stays in state 3 instead of falling back to 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from palm_common.angles import wrap


@dataclass(frozen=True)
class ApproachParams:
    """Table II's distances (metres, radians)."""

    far_radius: float = 1.8
    via_distance: float = 1.5
    standoff: float = 0.6
    corridor_half_width: float = 0.12
    corridor_slack: float = 0.15
    heading_tolerance: float = 0.15
    front_angle: float = 0.0  # direction of the object's front face normal in its own frame

    def problems(self) -> list[str]:
        out = []
        if not self.standoff < self.via_distance < self.far_radius:
            out.append(
                f"need standoff < via_distance < far_radius, got {self.standoff}, "
                f"{self.via_distance}, {self.far_radius}"
            )
        if self.corridor_half_width <= 0 or self.heading_tolerance <= 0:
            out.append("corridor_half_width and heading_tolerance must be positive")
        return out


def front_pose(obj: tuple[float, float, float], distance: float) -> tuple[float, float, float]:
    """Base pose `distance` in front of the object (along its +x face normal), facing it."""
    ox, oy, oyaw = obj
    return (ox + distance * math.cos(oyaw), oy + distance * math.sin(oyaw), wrap(oyaw + math.pi))


def front_coordinates(
    robot: tuple[float, float, float], obj: tuple[float, float, float]
) -> tuple[float, float]:
    """(along, lateral): the robot's position in the object's frame (its front axis is +x)."""
    dx, dy = robot[0] - obj[0], robot[1] - obj[1]
    c, s = math.cos(obj[2]), math.sin(obj[2])
    return c * dx + s * dy, -s * dx + c * dy


def facing_frame(obj: tuple[float, float, float], p: ApproachParams) -> tuple[float, float, float]:
    """The object pose turned so that its +x is the front face normal the robot approaches."""
    return obj[0], obj[1], wrap(obj[2] + p.front_angle)


def approach_state(
    robot: tuple[float, float, float],
    obj: tuple[float, float, float],
    p: ApproachParams = ApproachParams(),
) -> int:
    """Table II's discrete state (1, 2 or 3) of a robot pose relative to an object pose."""
    obj = facing_frame(obj, p)
    along, lateral = front_coordinates(robot, obj)
    facing = abs(wrap(robot[2] - wrap(obj[2] + math.pi))) < p.heading_tolerance
    if (
        facing
        and along > 0
        and abs(lateral) < p.corridor_half_width
        and along < p.via_distance + p.corridor_slack
    ):
        return 3
    return 1 if math.hypot(robot[0] - obj[0], robot[1] - obj[1]) >= p.far_radius else 2


def approach_reference(
    robot: tuple[float, float, float],
    obj: tuple[float, float, float],
    p: ApproachParams = ApproachParams(),
    reached: int = 1,
) -> tuple[int, tuple[float, float, float]]:
    """(state, turn-drive-turn goal pose) for the current robot and object poses.

    `reached` is the highest state the approach has been in: the policy never returns to an
    earlier via point (a turn that briefly leaves the corridor must not send the robot back).
    """
    state = max(approach_state(robot, obj, p), reached)
    obj = facing_frame(obj, p)
    if state == 1:
        d = np.array([robot[0] - obj[0], robot[1] - obj[1]])
        d /= np.linalg.norm(d)
        x, y = obj[0] + p.via_distance * d[0], obj[1] + p.via_distance * d[1]
        # Facing the object at the via point keeps the next turn small.
        return 1, (float(x), float(y), math.atan2(obj[1] - y, obj[0] - x))
    if state == 2:
        return 2, front_pose(obj, p.via_distance)
    return 3, front_pose(obj, p.standoff)


class ArrivalWatch:
    """Whether the controller has reported the latest turn-drive-turn goal reached.

    The policy's pose tolerance (5 cm on the platform) is wider than the turn-drive-turn's (2 cm),
    so a base standing still inside it may still have driving to do. It stands still mid-approach
    when the controller stalls under load: the simulator stops the base 0.5 s after the last
    /cmd_vel. A controller stalled 1.6 s (sim) 5 cm short of its goal leaves the base still for a
    second, long enough for reach to begin, and when it resumes, its backlog still in
    turn_drive_turn, it turns the base out of the approach pose. A report counts only if
    received `settle` s after the target was sent, so that one about the previous target (still in
    flight) is not taken for it.
    """

    def __init__(self) -> None:
        self.sent_at = math.inf
        self.arrived = False

    def target_sent(self, t: float) -> None:
        """A new turn-drive-turn target went out at sim time t: arrival must be reported anew."""
        self.sent_at, self.arrived = t, False

    def report(self, t: float, mode: str, converged: bool, settle: float) -> None:
        """A /controller/status received at sim time t."""
        if mode == "turn_drive_turn" and t >= self.sent_at + settle:
            self.arrived = converged
