"""Small conversions from ROS messages that both nodes of this package need."""

import math


def yaw_of(q) -> float:
    """Rotation about z of a geometry_msgs Quaternion (the planar heading, REP 103)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
