"""Corner-scenario stages of the refining policy and controller (no rclpy).

The palm planner plans in the distance from the wall; the policy measures it with the laser
(the line through the farthest returns ahead: beside the box, and over it when it is lower than
the laser) and gives the planner the wall plane (its `wall_along_heading` parameter) before
calling /plan_pickup.

The corner guarded move puts the palm's face under the raised near bottom edge of the box, which
rests tilted in the corner (on the simulator's chocks: docs/planner.md "Reaching the start
physically"), and lifts it until it touches: that contact is a start the planner plans from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from refining_policy.base_control import clamp
from refining_policy.kinematics import Kinematics
from palm_common.angles import wrap

#: rays within this angle of straight ahead may see the wall (rad): from the guarded move's 0.7 m
#: off the wall they reach 0.4 m to each side, past a box up to 0.40 m across
WALL_RAY_HALF_ANGLE = math.radians(30.0)
#: m: returns ahead this much nearer than the farthest ones are not the wall (a box taller than the
#: laser plane, 17 cm, stands 10 cm or more in front of it)
WALL_BAND = 0.04
#: m: a return this far off the fitted wall line is not the wall (5 mm range noise: 3 sigma)
WALL_FIT_TOLERANCE = 0.015


def wall_x_in_odom(
    ranges: np.ndarray,
    angle_min: float,
    angle_increment: float,
    range_max: float,
    laser_x: float,
    robot: tuple[float, float, float],
) -> float | None:
    """The wall plane's coordinate along the robot's heading in odom (x cos yaw + y sin yaw of
    its points, the robot facing it): the robot's own coordinate plus the wall's distance straight
    ahead plus the laser's offset in base_link (None when no ray ahead returns). With odom started
    at a random pose the wall's normal is the heading, not odom +x.

    The wall is the line through the farthest returns within WALL_RAY_HALF_ANGLE, evaluated
    straight ahead: a box taller than the laser plane hides the rays straight ahead (they measured
    its near face, 22 cm short of the wall for a 19 x 15 cm box, and the planner refused the start
    as invalid), so the returns beside it measure the wall, and the line's slope takes out a
    heading not quite square to the wall."""
    angles = angle_min + angle_increment * np.arange(len(ranges))
    r = np.asarray(ranges, float)
    ahead = (np.abs(angles) <= WALL_RAY_HALF_ANGLE) & np.isfinite(r) & (r < range_max)
    if not np.any(ahead):
        return None
    along, lateral = r[ahead] * np.cos(angles[ahead]), r[ahead] * np.sin(angles[ahead])
    wall = along >= np.percentile(along, 90.0) - WALL_BAND
    distance = float(np.median(along[wall]))
    for _ in range(2):  # fit, drop what is off the line, fit again
        if np.count_nonzero(wall) < 3 or np.ptp(lateral[wall]) < 0.05:
            break
        slope, distance = (float(v) for v in np.polyfit(lateral[wall], along[wall], 1))
        wall = np.abs(along - (distance + slope * lateral)) <= WALL_FIT_TOLERANCE
    x, y, yaw = robot
    return float(x * math.cos(yaw) + y * math.sin(yaw) + distance + laser_x)


def near_edge_target(box_xy: tuple[float, float], yaw: float, wall: float) -> np.ndarray:
    """Odom (x, y) of the box's near bottom edge for a robot heading `yaw` at a wall at `wall`
    along that heading: a box leaning in the corner (far top corner on the wall, far bottom edge
    on the floor) has that edge twice as far from the wall as its centre, whatever its tilt."""
    heading = np.array([math.cos(yaw), math.sin(yaw)])
    centre = np.asarray(box_xy, float)
    return centre - heading * (wall - float(centre @ heading))


@dataclass(frozen=True)
class LeaningBox:
    """The corner box as the palm's touch places it: centre along the heading and height (odom, m)
    and tilt (rad, near side raised)."""

    centre_along: float
    centre_height: float
    tilt: float


def box_from_touch(
    palm_point: np.ndarray,
    palm_normal: np.ndarray,
    wall: float,
    yaw: float,
    depth: float,
    height: float,
) -> LeaningBox | None:
    """The box whose near bottom edge lies on the palm's face, from the palm (a point of its face
    and its normal, odom) and the wall plane along the heading `yaw`; `depth` is the box's extent
    along the heading. Leaning in the corner (far top edge on the wall, far bottom edge on the
    floor) at tilt t, the near bottom edge sits wall - h sin t - d cos t along the heading and
    d sin t high, and the centre halfway along the diagonal to the wall: the touch fixes the tilt,
    the wall the position (the centre moves only (h cos t - d sin t) / 2, 3.8 mm per 10 deg of
    tilt for the 16 x 12 cm box, so a tilt error hardly moves it). None when no tilt between
    flat and balanced puts the edge on the palm's face (the palm is not under the edge)."""
    heading = np.array([math.cos(yaw), math.sin(yaw)])
    point_along, point_z = float(np.asarray(palm_point)[:2] @ heading), float(palm_point[2])
    normal_along, normal_z = float(np.asarray(palm_normal)[:2] @ heading), float(palm_normal[2])

    def edge_off_face(tilt: float) -> float:
        edge_along = wall - height * math.sin(tilt) - depth * math.cos(tilt)
        return normal_along * (edge_along - point_along) + normal_z * (
            depth * math.sin(tilt) - point_z
        )

    balanced = math.atan2(depth, height)
    if edge_off_face(0.0) * edge_off_face(balanced) > 0.0:
        return None
    tilt = float(brentq(edge_off_face, 0.0, balanced, xtol=1e-9))
    return LeaningBox(
        wall - (height * math.sin(tilt) + depth * math.cos(tilt)) / 2,
        (depth * math.sin(tilt) + height * math.cos(tilt)) / 2,
        tilt,
    )


def is_corner_robot(kin: Kinematics) -> bool:
    """The palm paper's robot: one palm on a parallel arm (arm_joint) with a palm_joint."""
    return {"arm_joint", "palm_joint"} <= set(kin.joint_names) and [p.name for p in kin.palms] == [
        "palm"
    ]


@dataclass(frozen=True)
class CornerGuardGains:
    """The corner guarded move's set-up and limits (ROS parameters of the controller)."""

    palm_angle: float = math.radians(-25.0)  # rad, absolute palm pitch (tips down) for the contact
    contact_offset: float = 0.08  # m, contact point from the palm centre towards the tips
    approach_height: float = 0.033  # m, contact point's height under the edge before the lift
    approach_speed: float = 0.03  # m/s, base drive until the contact point is under the edge
    lift_rate: float = 0.03  # rad/s, arm rise until touch
    force_gain: float = 0.01  # rad/s per N of force error after the touch
    force_reference: float = 1.5  # N, kept after the touch (above contact_threshold,
    # below what lifts the box off its chocks)
    contact_threshold: float = 1.0  # N, the touch
    max_lift: float = 0.3  # rad of arm rise without a touch: no box there
    gain: float = 2.0  # 1/s, set-up and drive proportional gains
    joint_rate: float = 0.5  # rad/s, set-up joint rate limit
    heading_tolerance: float = 0.01  # rad
    height_tolerance: float = 0.003  # m
    angle_tolerance: float = math.radians(1.0)  # rad
    position_tolerance: float = 0.003  # m
    redrive_tolerance: float = 0.01  # m, edge error in the lift (before the touch) above
    # which the arm waits while the base corrects it


@dataclass(frozen=True)
class CornerCommand:
    qdot: np.ndarray
    v: float
    w: float
    converged: bool
    errors: dict


class CornerGuardedMove:
    """Three phases, each started when the previous one has converged (none is re-entered):
    `set` turns the base to the target heading and puts the palm at `palm_angle` with its contact
    point at `approach_height`; `drive` moves the base until that point is under the target edge;
    `lift` raises the arm at `lift_rate` until the palm force exceeds `contact_threshold`, then
    keeps `force_reference` with a bounded admittance (the arm never pushes on).

    Until the touch the lift keeps the base on the latest target (the policy refines the edge every
    cycle), and the arm waits while the point is more than `redrive_tolerance` off it: the drive
    latches on one noisy target, which can be centimetres short of where the refined edge settles,
    and a touch that far off (the tips 1.2 cm past the edge) leaves the planner no plan (with the
    palm that near its tips no stable goal state is reachable). After the touch the base stays
    still: driving would push the box."""

    PHASES = ("set", "drive", "lift")

    def __init__(self, gains: CornerGuardGains) -> None:
        self.gains = gains
        self.reset()

    def reset(self) -> None:
        self.phase = "set"
        self.touched = False
        self.lift_from: float | None = None

    def step(
        self,
        kin: Kinematics,
        pose: tuple[float, float, float],
        target_xy: np.ndarray,
        target_yaw: float,
        force: float,
        dt: float,
    ) -> CornerCommand:
        g = self.gains
        ia, ip = kin.joint_names.index("arm_joint"), kin.joint_names.index("palm_joint")
        palm = kin.palms[0]
        positions, rotations, jacobians = kin.frames((palm.centre,))
        (r00, _, _), (r10, _, _), (r20, _, _) = rotations[0].tolist()
        offset = (r00 * g.contact_offset, r10 * g.contact_offset, r20 * g.contact_offset)
        cx, _, cz = positions[0].tolist()
        point_x, point_z = cx + offset[0], cz + offset[2]
        qdot = np.zeros(kin.dof)
        v = w = 0.0
        x, y, yaw = pose
        ahead = (
            float((target_xy[0] - x) * math.cos(yaw) + (target_xy[1] - y) * math.sin(yaw)) - point_x
        )
        heading_error = wrap(target_yaw - yaw)
        height_error = g.approach_height - point_z
        angle_error = g.palm_angle - float(kin.q[ip])
        if self.phase == "set":
            w = g.gain * heading_error
            qdot[ip] = g.gain * angle_error
            # the contact point's vertical speed per arm rate: v_point = v_centre + omega x offset
            jac_z, jac_wx, jac_wy = jacobians[0, 2, ia], jacobians[0, 3, ia], jacobians[0, 4, ia]
            dz = float(jac_z - (offset[0] * jac_wy - offset[1] * jac_wx))
            qdot[ia] = g.gain * height_error / dz if abs(dz) > 1e-3 else 0.0
            qdot = np.minimum(np.maximum(qdot, -g.joint_rate), g.joint_rate)  # np.clip, cheaper
            if (
                abs(heading_error) < g.heading_tolerance
                and abs(height_error) < g.height_tolerance
                and abs(angle_error) < g.angle_tolerance
            ):
                self.phase = "drive"
        elif self.phase == "drive":
            v = clamp(g.gain * ahead, -g.approach_speed, g.approach_speed)
            w = g.gain * heading_error
            if abs(ahead) < g.position_tolerance:
                self.phase, self.lift_from = "lift", float(kin.q[ia])
        else:
            self.touched = self.touched or force > g.contact_threshold
            if self.touched:
                qdot[ia] = clamp(
                    g.force_gain * (g.force_reference - force), -g.lift_rate, g.lift_rate
                )
            elif kin.q[ia] - self.lift_from > g.max_lift:
                raise ValueError(
                    f"corner guarded move: no touch within {g.max_lift:.2f} rad of arm rise"
                )
            else:
                v = clamp(g.gain * ahead, -g.approach_speed, g.approach_speed)
                qdot[ia] = g.lift_rate if abs(ahead) < g.redrive_tolerance else 0.0
            w = g.gain * heading_error
        converged = self.touched and force > g.contact_threshold
        return CornerCommand(
            qdot,
            v,
            w,
            converged,
            {
                "guarded_phase": self.phase,
                "edge_ahead_error": ahead,
                "approach_height_error": height_error,
                "palm_angle_error": angle_error,
                "heading_error": heading_error,
                "force_error": g.force_reference - force if self.touched else 0.0,
            },
        )
