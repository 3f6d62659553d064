"""Where the robot's links are, from /tf and /tf_static: a tf2 buffer's lookup of the newest
transforms, without rclpy or tf2.

Every frame has one parent (REP 105's tree: world -> odom -> base_link -> every link). /tf_static
gives the fixed joints once, /tf the moving joints, odom -> base_link and world -> odom at its
rate; each message replaces the transforms it names. The policy only ever asks for the newest
transform of a chain (it takes the newest /tf at its cycle), so no history is kept and no time is
interpolated: a tf2 `lookupTransform(target, frame, Time())`.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import NamedTuple

import numpy as np

from palm_common.angles import quaternion_product, quaternion_rotate


class FrameTransform(NamedTuple):
    """Pose of `child` in `parent`: (x, y, z, qx, qy, qz, qw), as a TransformStamped has it."""

    parent: str
    child: str
    pose: tuple[float, ...]


def rotation_matrix(qx: float, qy: float, qz: float, qw: float) -> np.ndarray:
    """The rotation of a unit quaternion (x, y, z, w)."""
    return np.array(
        [
            [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
            [2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)],
            [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)],
        ]
    )


class FrameTree:
    """The newest transform to every frame from its parent; poses of frames in their ancestors.

    Transforms are kept as they come and composed in plain floats when a pose is asked for: a
    policy cycle looks up a chain of up to seven transforms per palm, for which numpy's per-call
    overhead cost several times the arithmetic (placing both palms took 0.6 ms with a matrix per
    transform, 0.04 ms so)."""

    def __init__(self) -> None:
        self._up: dict[str, tuple[str, tuple[float, ...]]] = {}  # child -> parent, pose

    def update(self, transforms: Iterable[FrameTransform]) -> None:
        """Take a /tf or /tf_static message's transforms (each replaces its child's)."""
        for parent, child, pose in transforms:
            self._up[child] = (parent, pose)

    def pose(self, target: str, frame: str) -> tuple[np.ndarray, np.ndarray]:
        """(position, rotation) of `frame` in `target`, an ancestor of it; LookupError naming the
        frame whose parent is unknown (its transform not received yet) or a loop of parents."""
        p, q, start = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), frame
        for _ in range(len(self._up) + 1):
            if frame == target:
                return np.array(p), rotation_matrix(*q)
            if frame not in self._up:
                raise LookupError(f"no transform to '{frame}' (on the way to '{target}')")
            frame, up = self._up[frame]
            shifted = quaternion_rotate(up[3:], p)
            p, q = (
                (up[0] + shifted[0], up[1] + shifted[1], up[2] + shifted[2]),
                quaternion_product(up[3:], q),
            )
        raise LookupError(f"the parents of '{start}' loop without reaching '{target}'")
