"""Small conversions from ROS messages that both nodes of this package need."""

from palm_common.angles import yaw_of as quaternion_yaw


def yaw_of(q) -> float:
    """Rotation about z of a geometry_msgs Quaternion (the planar heading, REP 103)."""
    return quaternion_yaw(q.x, q.y, q.z, q.w)
