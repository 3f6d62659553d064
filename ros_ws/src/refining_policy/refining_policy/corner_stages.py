"""Corner-scenario helpers of the refining policy (no rclpy).

The palm planner plans in the distance from the wall; the policy measures it with the laser
(the rays straight ahead pass over the box, which is lower than the laser) and gives the planner
the wall plane in the odom frame (its `wall_x` parameter) before calling /plan_pickup.
"""
from __future__ import annotations

import math

import numpy as np

#: rays within this angle of straight ahead measure the wall (rad)
WALL_RAY_HALF_ANGLE = math.radians(5.0)


def wall_x_in_odom(ranges: np.ndarray, angle_min: float, angle_increment: float, range_max: float,
                   laser_x: float, robot: tuple[float, float, float]) -> float | None:
    """The wall plane's x in odom for a robot facing the wall along odom +x: the median range of
    the valid rays ahead plus the laser's offset in base_link, projected on the heading (None when
    no ray ahead returns)."""
    angles = angle_min + angle_increment * np.arange(len(ranges))
    r = np.asarray(ranges, float)
    ahead = (np.abs(angles) <= WALL_RAY_HALF_ANGLE) & np.isfinite(r) & (r < range_max)
    if not np.any(ahead):
        return None
    x, _, yaw = robot
    return float(x + (np.median(r[ahead] * np.cos(angles[ahead])) + laser_x) * math.cos(yaw))
