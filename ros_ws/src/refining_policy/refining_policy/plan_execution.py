"""Execution of the palm planner's plan on the corner robot, segment by segment.

The plan is a JointTrajectory over (base_wall_distance, arm_joint, palm_joint): base_link's distance
from the wall, then the two joints (docs/interfaces.md); each segment changes one coordinate, which
names its action. base_wall_distance changes are driven by the base, relative
to the odometry pose at plan start (robot facing the wall: a smaller distance is a drive
forward); arm and palm changes are joint targets. Throughout, the palm's normal force is
regulated by a bounded admittance offset on the base, so the palm keeps touching the box.

The planner plans from the joints measured when /plan_pickup is called, but the guarded move keeps
regulating the palm's touch until the execution starts (plan_pickup takes up to 8 s sim under load),
so the plan's joint coordinates are anchored at the first step: shifted to start at the measured arm
and palm, as the base's coordinate is relative to the pose at reset. Ramping from the stale start
instead would drop the arm 4-7.5 mrad off the box edge at the first PUSH (the palm's touch
1.2 -> 0 N, guarded_move re-entered).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from refining_policy.base_control import clamp
from palm_common.angles import wrap

PLAN_JOINTS = ("base_wall_distance", "arm_joint", "palm_joint")
ACTIONS = {
    ("base_wall_distance", -1): "PUSH",
    ("base_wall_distance", 1): "PULL",
    ("arm_joint", 1): "LIFT",
    ("arm_joint", -1): "LOWER",
    ("palm_joint", 1): "TILT-UP",
    ("palm_joint", -1): "TILT-DOWN",
}
#: Changes smaller than this (m or rad) are numerical noise, not a coordinate's action.
CHANGE_EPS = 1e-6


@dataclass(frozen=True)
class Segment:
    index: int
    coordinate: int  # index into PLAN_JOINTS
    action: str
    start: np.ndarray  # (base_wall_distance, arm, palm) at the segment's start
    end: np.ndarray


def segments_from(joint_names: list[str], points: list[list[float]]) -> list[Segment]:
    """Segments of a plan; refuses plans whose joints or segments break the contract."""
    if sorted(joint_names) != sorted(PLAN_JOINTS):
        raise ValueError(
            f"plan joints must be {', '.join(PLAN_JOINTS)}, got {', '.join(joint_names)}"
        )
    order = [joint_names.index(n) for n in PLAN_JOINTS]
    pts = np.array([[p[i] for i in order] for p in points], float)
    if len(pts) < 2:
        raise ValueError("plan needs at least two points")
    if not np.all(np.isfinite(pts)):
        raise ValueError("plan has NaN or infinite positions")
    segments = []
    for k in range(len(pts) - 1):
        delta = pts[k + 1] - pts[k]
        moved = np.flatnonzero(np.abs(delta) > CHANGE_EPS)
        if len(moved) != 1:
            raise ValueError(
                f"segment {k} changes {len(moved)} coordinates; each must change exactly one"
            )
        c = int(moved[0])
        segments.append(
            Segment(k, c, ACTIONS[(PLAN_JOINTS[c], int(np.sign(delta[c])))], pts[k], pts[k + 1])
        )
    return segments


@dataclass(frozen=True)
class PlanGains:
    base_speed: float = 0.03  # m/s along a PUSH/PULL
    joint_speed: float = 0.15  # rad/s along a LIFT/LOWER/TILT
    base_gain: float = 2.0  # 1/s on the base displacement error
    heading_gain: float = 2.0  # 1/s holding the start heading
    force_reference: float = 5.0  # N, palm normal force to keep
    force_gain: float = 0.002  # m/s per N: admittance of the base offset
    max_force_offset: float = 0.03  # m
    distance_tolerance: float = 0.005  # m
    joint_tolerance: float = np.deg2rad(1.0)  # rad
    max_start_offset: float = np.deg2rad(
        3.0
    )  # rad: measured joints farther than this from the plan's
    # start mean the plan is not for this configuration


@dataclass(frozen=True)
class PlanCommand:
    v: float
    w: float
    arm: float
    palm: float
    segment: int
    action: str
    progress: float
    done: bool


class PlanExecutor:
    """Tracks the segments in order; the reference ramps from the segment's start to its end."""

    def __init__(self, gains: PlanGains) -> None:
        self.gains = gains
        self.plan: list[Segment] | None = None  # the plan as given (segments_from's list)
        self.segments: list[Segment] = []  # ... anchored at the measured joints

    def reset(self, segments: list[Segment], start_pose: tuple[float, float, float]) -> None:
        """Start `segments` from `start_pose`; the plan already under way (the same list) resumes
        instead. A cycle the controller refused (a stale input under load) or execute_plan entered
        again is no new plan: restarted half done, it would run again from its start (mid TILT-UP
        the palm would step back 0.2 rad and drop the box; anchored at the measured joints, the
        restart would be refused and the robot hold until the state's timeout)."""
        if segments is self.plan:
            return
        self.plan = segments
        self.segments = segments
        self.start_pose = start_pose
        self.current = 0
        self.reference = segments[0].start.copy()
        self.force_offset = 0.0
        self.anchored = False

    def _anchor(self, arm: float, palm: float) -> None:
        """Shift every segment's arm and palm so that the plan starts at the measured joints (the
        module docstring says why); refuses a start too far from the plan's."""
        start = self.segments[0].start
        shift = np.array([0.0, arm - start[1], palm - start[2]])
        if np.max(np.abs(shift)) > self.gains.max_start_offset:
            raise ValueError(
                f"plan starts at arm {start[1]:.3f} / palm {start[2]:.3f} rad, the robot is at "
                f"{arm:.3f} / {palm:.3f} rad (more than {self.gains.max_start_offset:.3f} rad "
                "apart)"
            )
        self.segments = [
            replace(s, start=s.start + shift, end=s.end + shift) for s in self.segments
        ]
        self.reference = self.segments[0].start.copy()
        self.anchored = True

    def _displacement(self, pose: tuple[float, float, float]) -> float:
        """Base travel along the start heading since plan start (forward positive)."""
        x0, y0, yaw0 = self.start_pose
        return (pose[0] - x0) * math.cos(yaw0) + (pose[1] - y0) * math.sin(yaw0)

    def step(
        self,
        pose: tuple[float, float, float],
        arm: float,
        palm: float,
        normal_force: float,
        dt: float,
    ) -> PlanCommand:
        g = self.gains
        if not self.anchored:
            self._anchor(arm, palm)
        wall0 = self.segments[0].start[0]
        # The force offset is deliberate, so progress is measured on what the plan asked for.
        actual = np.array([wall0 - self._displacement(pose) + self.force_offset, arm, palm])
        seg = self.segments[min(self.current, len(self.segments) - 1)]
        c = seg.coordinate
        tolerance = g.distance_tolerance if c == 0 else g.joint_tolerance
        if (
            self.current < len(self.segments)
            and abs(self.reference[c] - seg.end[c]) < 1e-12
            and abs(actual[c] - seg.end[c]) < tolerance
        ):
            self.current += 1
            if self.current < len(self.segments):
                seg = self.segments[self.current]
                c = seg.coordinate
        done = self.current >= len(self.segments)
        if not done:
            speed = g.base_speed if c == 0 else g.joint_speed
            step = clamp(float(seg.end[c] - self.reference[c]), -speed * dt, speed * dt)
            self.reference[c] += step
        # Force regulation: too little force -> creep toward the box (smaller wall distance).
        self.force_offset = clamp(
            self.force_offset + g.force_gain * (g.force_reference - normal_force) * dt,
            -g.max_force_offset,
            g.max_force_offset,
        )
        v = -g.base_gain * (self.reference[0] - actual[0])
        w = g.heading_gain * wrap(self.start_pose[2] - pose[2])
        span = seg.end[c] - seg.start[c]
        progress = 1.0 if done else clamp(float((actual[c] - seg.start[c]) / span), 0.0, 1.0)
        return PlanCommand(
            v,
            w,
            float(self.reference[1]),
            float(self.reference[2]),
            min(self.current, len(self.segments) - 1),
            seg.action,
            progress,
            done,
        )
