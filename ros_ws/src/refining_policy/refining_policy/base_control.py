"""Base controllers of section II.A: path following by PD toward a via point, and turn-drive-turn.

Both produce a differential-drive command (v, w) within speed and acceleration limits from a
planar pose (x, y, yaw) in `odom`.
"""

from __future__ import annotations

import bisect
import collections
import itertools
import math
from dataclasses import dataclass

import numpy as np
from palm_common.angles import wrap


def clamp(value: float, low: float, high: float) -> float:
    """np.clip for one float, at a tenth of its cost: min(max(value, low), high)."""
    return min(max(value, low), high)


@dataclass(frozen=True)
class BaseLimits:
    max_linear: float = 0.5  # m/s
    max_angular: float = 1.0  # rad/s
    max_linear_acc: float = 1.0  # m/s^2
    max_angular_acc: float = 3.0  # rad/s^2


@dataclass(frozen=True)
class BaseCommand:
    v: float
    w: float
    converged: bool
    distance_error: float
    heading_error: float


def limit(
    v: float, w: float, previous: tuple[float, float], limits: BaseLimits, dt: float
) -> tuple[float, float]:
    """Clamp (v, w) to the speed limits and to the acceleration limits from the last command."""
    v = clamp(float(v), -limits.max_linear, limits.max_linear)
    w = clamp(float(w), -limits.max_angular, limits.max_angular)
    v = clamp(v, previous[0] - limits.max_linear_acc * dt, previous[0] + limits.max_linear_acc * dt)
    w = clamp(
        w, previous[1] - limits.max_angular_acc * dt, previous[1] + limits.max_angular_acc * dt
    )
    return float(v), float(w)


@dataclass(frozen=True)
class PathGains:
    lookahead: float = 0.4  # m, via point ahead of the projection
    linear_gain: float = 1.0  # 1/s on the distance to the via point
    heading_gain: float = 2.0  # 1/s
    heading_d_gain: float = 0.1  # s
    goal_tolerance: float = 0.10  # m


class PathFollower:
    """PD on position and heading toward a via point `lookahead` ahead along the path.

    The robot is projected onto the path; progress along it never goes back, so a path that
    passes near itself is still followed in order.
    """

    def __init__(self, gains: PathGains) -> None:
        self.gains = gains
        self.points = np.zeros((0, 2))
        self.progress = 0.0
        self._last_heading_error: float | None = None

    def reset(self, points: np.ndarray) -> None:
        self.points = np.asarray(points, float).reshape(-1, 2)
        seg = np.diff(self.points, axis=0)
        self._cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(seg, axis=1))])
        # Per segment, for projecting onto all of them at once: start, direction, squared length
        # and length (as the per-segment loop this replaces computed them, once per cycle).
        self._starts, self._dirs = self.points[:-1], seg
        self._len2 = np.einsum("ij,ij->i", seg, seg)
        self._len = np.sqrt(self._len2)
        self.progress = 0.0
        self._last_heading_error = None

    @property
    def length(self) -> float:
        return float(self._cum[-1]) if len(self.points) else 0.0

    def _project(self, p: np.ndarray) -> float:
        """Arc length of the closest point on the path at or after the current progress (the first
        such segment on a tie), all segments at once."""
        rel = p - self._starts
        along = np.einsum("ij,ij->i", rel, self._dirs)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(self._len2 == 0.0, 0.0, np.clip(along / self._len2, 0.0, 1.0))
        s = self._cum[:-1] + t * self._len
        ahead = np.flatnonzero(s >= self.progress)
        if not len(ahead):
            return self.progress
        off = self._starts[ahead] + t[ahead, None] * self._dirs[ahead] - p
        return float(s[ahead[np.argmin(np.einsum("ij,ij->i", off, off))]])

    def _at(self, s: float) -> np.ndarray:
        i = min(max(int(np.searchsorted(self._cum, s)) - 1, 0), len(self.points) - 2)
        seg = self._cum[i + 1] - self._cum[i]
        t = 0.0 if seg == 0.0 else (s - self._cum[i]) / seg
        return self.points[i] + clamp(float(t), 0.0, 1.0) * self._dirs[i]

    def step(self, pose: tuple[float, float, float], dt: float) -> BaseCommand:
        g = self.gains
        if len(self.points) < 2:
            raise ValueError("path needs at least two points")
        p = np.array(pose[:2])
        self.progress = self._project(p)
        goal = self.points[-1]
        to_goal = math.hypot(goal[0] - pose[0], goal[1] - pose[1])
        if (
            to_goal < g.goal_tolerance
            and self.length - self.progress < g.goal_tolerance + g.lookahead
        ):
            return BaseCommand(0.0, 0.0, True, to_goal, 0.0)
        via = self._at(min(self.progress + g.lookahead, self.length))
        dx, dy = float(via[0] - p[0]), float(via[1] - p[1])
        heading_error = wrap(math.atan2(dy, dx) - pose[2])
        rate = (
            0.0
            if self._last_heading_error is None
            else wrap(heading_error - self._last_heading_error) / dt
        )
        self._last_heading_error = heading_error
        v = g.linear_gain * math.hypot(dx, dy) * max(0.0, math.cos(heading_error))
        w = g.heading_gain * heading_error + g.heading_d_gain * rate
        return BaseCommand(v, w, False, to_goal, heading_error)


@dataclass(frozen=True)
class TurnDriveTurnGains:
    # 1/s. Below 1/(longest controller stall): a command v = k r held through a stall of T s
    # travels k r T < r, so it cannot overshoot the goal. Under load the controller stalls for up to
    # 0.8 s (sim) at RTF 3, through which a 0.37 m/s drive at 1.0/s overshoots by 0.2 m.
    linear_gain: float = 0.5
    angular_gain: float = 2.0  # 1/s
    position_tolerance: float = 0.02  # m
    angle_tolerance: float = np.deg2rad(2.0)  # rad
    drive_heading_tolerance: float = np.deg2rad(10.0)  # turn first if pointing further off
    min_linear: float = 0.02  # m/s, so the last centimetres do not take forever
    min_angular: float = 0.05  # rad/s
    latch: float = 0.75  # position latched within this fraction of position_tolerance
    near: float = 0.10  # m, the drive keeps driving (no turn on the spot) this close
    reverse_distance: float = 0.5  # m, past a goal this close: back up onto it, do not turn round


class TurnDriveTurn:
    """Table I: turn toward the goal (state 1), drive to it (state 2), turn to its yaw (state 3).

    State variables of eq. 1: r (distance to the goal), beta (bearing of the goal), alpha (yaw
    error). Position is latched once within `latch` of the tolerance, so the final turn's small
    drift does not restart the drive unless the robot leaves the tolerance. Within `near` of the
    goal the drive never falls back to turning: there a centimetre sideways is a large bearing,
    and turning toward it on the spot, driving, overshooting and turning again dithered for tens
    of seconds under load; the drive instead creeps (backing up when past the goal) while its
    steering fades with the distance.
    """

    def __init__(self, gains: TurnDriveTurnGains) -> None:
        self.gains = gains
        self.goal = (0.0, 0.0, 0.0)
        self.state = 1
        self.at_position: bool | None = None  # None until the first step after a reset

    def reset(self, goal: tuple[float, float, float]) -> None:
        self.goal, self.state, self.at_position = goal, 1, None

    def step(self, pose: tuple[float, float, float]) -> BaseCommand:
        g = self.gains
        dx, dy = self.goal[0] - pose[0], self.goal[1] - pose[1]
        r = math.hypot(dx, dy)
        alpha = wrap(self.goal[2] - pose[2])
        if self.at_position is None:
            # Started inside the tolerance: only the final turn is left. Turning toward a goal a
            # centimetre away would swing the base through a large, arbitrary angle.
            self.at_position = r < g.position_tolerance
        elif r < g.latch * g.position_tolerance:
            self.at_position = True
        elif r > g.position_tolerance:
            self.at_position = False
        if self.at_position:
            self.state = 3
            if (
                abs(alpha) < g.latch * g.angle_tolerance
            ):  # stop inside the tolerance, not on its edge
                return BaseCommand(0.0, 0.0, r < g.position_tolerance, r, alpha)
            return BaseCommand(
                0.0, _at_least(g.angular_gain * alpha, g.min_angular), False, r, alpha
            )
        beta = wrap(math.atan2(dy, dx) - pose[2])
        near = r < g.near
        # Close to the goal and past it: back up onto it rather than turning around.
        if r < g.reverse_distance and abs(beta) > math.pi / 2:
            bearing, direction = wrap(beta + math.pi), -1.0
        else:
            bearing, direction = beta, 1.0
        drifting = abs(bearing) > g.drive_heading_tolerance and not (self.state == 2 and near)
        if self.state != 2 and abs(bearing) > g.drive_heading_tolerance / 2 or drifting:
            self.state = 1
            return BaseCommand(
                0.0, _at_least(g.angular_gain * bearing, g.min_angular), False, r, alpha
            )
        self.state = 2
        v = direction * max(g.linear_gain * r * abs(math.cos(bearing)), g.min_linear)
        w = g.angular_gain * bearing * min(1.0, r / g.near)
        return BaseCommand(float(v), float(w), False, r, alpha)


def _at_least(value: float, minimum: float) -> float:
    """Keep a nonzero command at least `minimum` in magnitude (overcomes base friction)."""
    return 0.0 if value == 0.0 else math.copysign(max(abs(value), minimum), value)


class MotionWindow:
    """The base's largest odometry speed over a recent window, by odometry stamps (sim time).

    "Stopped" must be seen, not inferred from silence. Under load the policy can be descheduled
    for ~0.9 s (sim) while the controller finishes a turn; its odometry queue then holds only the
    last samples, all still, which a window over arrival times reads as 0.5 s at rest: reach would
    begin while the turn-drive-turn's next commands still turn the base (0.13 rad/s), and reach
    would be left again. So a window that is not fully observed -- it
    reaches back less than `window` or has a gap between stamps longer than `max_gap` -- has not
    seen the base stop, and `speed` reports it as moving (inf) unless `entered`: a state that
    already holds the base stopped is left only on observed motion, since a gap is no evidence of
    motion either (a stalled policy would otherwise leave every such state).
    """

    def __init__(self, keep: float = 10.0) -> None:
        self.keep = keep
        self.samples: collections.deque[tuple[float, float]] = collections.deque()

    def add(self, stamp: float, speed: float) -> None:
        """One odometry sample: its stamp (s) and speed (m/s, turning counted at the half width)."""
        if self.samples and stamp < self.samples[-1][0]:
            self.samples.clear()  # time went back (a new simulator or trial): start over
        self.samples.append((stamp, speed))
        while len(self.samples) > 1 and self.samples[1][0] <= stamp - self.keep:
            self.samples.popleft()

    def speed(self, window: float, max_gap: float, entered: bool = False) -> float:
        """Largest speed over the last `window` s before the newest stamp; inf if there is none,
        or if the window is not fully observed and not `entered`."""
        if not self.samples:
            return math.inf
        times = [t for t, _ in self.samples]
        start = times[-1] - window
        first = bisect.bisect_left(times, start)
        fastest = max(v for _, v in itertools.islice(self.samples, first, None))
        if entered:
            return fastest
        # The sample at or before the window's start bounds it; from there on no gap may hide
        # motion.
        bound = first if first < len(times) and times[first] == start else first - 1
        observed = bound >= 0 and all(
            b - a <= max_gap for a, b in zip(times[bound:], times[bound + 1 :])
        )
        return fastest if observed else math.inf
