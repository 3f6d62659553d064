"""Angles, headings and quaternions, in one place for every package (no rclpy, no numpy)."""

from __future__ import annotations

import math
from collections.abc import Sequence


def wrap(angle: float) -> float:
    """The angle in [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def yaw_of(x: float, y: float, z: float, w: float) -> float:
    """Rotation about z of the quaternion (x, y, z, w): the planar heading (REP 103)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """The quaternion (x, y, z, w) of a rotation by `yaw` about z."""
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def quaternion_product(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float, float]:
    """The Hamilton product a b of quaternions (x, y, z, w), in plain floats (a chain of a few
    transforms costs less so than with numpy's per-call overhead)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def quaternion_rotate(q: Sequence[float], v: Sequence[float]) -> tuple[float, float, float]:
    """The vector v rotated by the unit quaternion q: v + w t + u x t, t = 2 u x v (u: q's xyz)."""
    qx, qy, qz, qw = q
    tx, ty, tz = (
        2 * (qy * v[2] - qz * v[1]),
        2 * (qz * v[0] - qx * v[2]),
        2 * (qx * v[1] - qy * v[0]),
    )
    return (
        v[0] + qw * tx + qy * tz - qz * ty,
        v[1] + qw * ty + qz * tx - qx * tz,
        v[2] + qw * tz + qx * ty - qy * tx,
    )
