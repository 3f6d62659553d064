"""The simulator's /tf and /tf_static: what robot_state_publisher and an odometry node would send.

Frames (REP 105): `world` (ground truth) -> `odom` -> `base_link` -> every URDF link, plus
`world` -> `box` (the box's ground truth). world -> odom is the ground-truth base pose times the
inverse of the odometry pose, so world -> odom -> base_link is the true base pose and odom ->
base_link is exactly `/odom`'s pose. Fixed URDF joints go once to /tf_static; the moving joints,
the base and the box go to /tf in one TFMessage per publish (viewers, bags, and the 10 Hz policy,
which places its palms from it: no controller reads /tf, so a modest rate keeps its cost small).

No rclpy here. Pinocchio parses the URDF once: each moving joint is a constant placement (its
origin, from the parent link's frame) times a rotation about its axis, so a publish is a few
vectorised quaternion products for all joints. The message is packed as CDR bytes from a layout
fixed at start (frame names never change), which rclpy publishes as is: building ~20 nested
TransformStamped objects per publish cost ten times more.
"""

from __future__ import annotations

import math
import struct
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from palm_common.angles import quaternion_product, quaternion_rotate

Pose = tuple[Sequence[float], Sequence[float]]  # (x, y, z), quaternion (x, y, z, w)


@dataclass(frozen=True)
class Transform:
    """Pose of `child` in `parent`: translation and unit quaternion (x, y, z, w)."""

    parent: str
    child: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products of quaternions (x, y, z, w), row by row (or broadcast)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def compose(first: Pose, second: Pose) -> Pose:
    """`first * second` as (translation, quaternion), in plain floats (one pose: numpy's call
    overhead would cost more than the arithmetic)."""
    shifted = quaternion_rotate(first[1], second[0])
    return (
        tuple(a + b for a, b in zip(first[0], shifted)),
        quaternion_product(first[1], second[1]),
    )


def invert(pose: Pose) -> Pose:
    """The inverse transform of pose."""
    conj = (-pose[1][0], -pose[1][1], -pose[1][2], pose[1][3])
    return tuple(-v for v in quaternion_rotate(conj, pose[0])), conj


def _transform(parent: str, child: str, translation, rotation) -> Transform:
    return Transform(
        parent, child, tuple(float(v) for v in translation), tuple(float(v) for v in rotation)
    )


class LinkTree:
    """Every URDF joint as parent link -> child link from joint positions, as
    robot_state_publisher computes it (mimic joints follow their leader when not given)."""

    def __init__(self, urdf_xml: str) -> None:
        model = pin.buildModelFromXML(urdf_xml)
        data = model.createData()
        pin.forwardKinematics(model, data, pin.neutral(model))
        pin.updateFramePlacements(model, data)
        root = ET.fromstring(urdf_xml)
        self.root_link = root.find("link").get("name")
        self.mimic: dict[str, tuple[str, float, float]] = {}
        self.static: list[Transform] = []
        moving, origins, axes = [], [], []
        for joint in root.iter("joint"):
            parent, child = joint.find("parent").get("link"), joint.find("child").get("link")
            # at the neutral configuration every joint's transform is its origin
            origin = data.oMf[model.getFrameId(parent)].actInv(data.oMf[model.getFrameId(child)])
            xyzquat = pin.SE3ToXYZQUAT(origin)
            if joint.get("type") == "fixed":
                self.static.append(_transform(parent, child, xyzquat[:3], xyzquat[3:]))
                continue
            if joint.get("type") not in ("revolute", "continuous"):
                raise ValueError(
                    f"joint '{joint.get('name')}': only fixed, revolute and continuous joints are "
                    "supported"
                )
            axis = joint.find("axis")
            axes.append(
                [float(v) for v in (axis.get("xyz") if axis is not None else "1 0 0").split()]
            )
            moving.append((joint.get("name"), parent, child))
            origins.append(xyzquat)
            mimic = joint.find("mimic")
            if mimic is not None:
                self.mimic[joint.get("name")] = (
                    mimic.get("joint"),
                    float(mimic.get("multiplier", 1.0)),
                    float(mimic.get("offset", 0.0)),
                )
        self.joints = tuple(name for name, _, _ in moving)
        self.moving_pairs = tuple((parent, child) for _, parent, child in moving)
        origins_array = np.array(origins, dtype=float).reshape(-1, 7)
        self._origin_xyz, self._origin_quat = origins_array[:, :3], origins_array[:, 3:]
        axes_array = np.array(axes, dtype=float).reshape(-1, 3)
        self._axes = axes_array / np.linalg.norm(axes_array, axis=1, keepdims=True)
        self._index = {name: i for i, name in enumerate(self.joints)}

    @property
    def frames(self) -> set[str]:
        """Every link frame of the tree."""
        return (
            {self.root_link}
            | {t.child for t in self.static}
            | {child for _, child in self.moving_pairs}
        )

    def positions(self, names: Sequence[str], values: Sequence[float]) -> np.ndarray:
        """Joint positions in this tree's order; unnamed joints 0, unnamed mimic joints follow."""
        q = np.zeros(len(self.joints))
        for name, value in zip(names, values):
            i = self._index.get(name)
            if i is not None:
                q[i] = value
        named = set(names)
        for follower, (leader, multiplier, offset) in self.mimic.items():
            if follower not in named and leader in self._index:
                q[self._index[follower]] = multiplier * q[self._index[leader]] + offset
        return q

    def moving(
        self, names: Sequence[str], values: Sequence[float]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Translations (n, 3) and quaternions (n, 4) of every moving joint's parent -> child,
        in `moving_pairs` order: its origin times the rotation about its axis."""
        half = self.positions(names, values)[:, None] / 2.0
        return self._origin_xyz, quat_multiply(
            self._origin_quat, np.hstack([self._axes * np.sin(half), np.cos(half)])
        )


def base_transforms(
    base_truth: Pose, odom_x: float, odom_y: float, odom_yaw: float
) -> tuple[Pose, Pose]:
    """`world` -> `odom` and `odom` -> `base_link` such that their product is the true base pose."""
    odom_base = (
        (odom_x, odom_y, 0.0),
        (0.0, 0.0, math.sin(odom_yaw / 2.0), math.cos(odom_yaw / 2.0)),
    )
    return compose(base_truth, invert(odom_base)), odom_base


class TfPacker:
    """CDR bytes of a tf2_msgs/TFMessage whose transforms' frame pairs are fixed at start:
    one struct.pack of stamps and poses per message (rclpy publishes bytes as they are)."""

    def __init__(self, pairs: Sequence[tuple[str, str]]) -> None:
        self.pairs = tuple(pairs)
        parts, offset = ["<4sI"], 4  # encapsulation (not aligned against), count

        def pad(align: int) -> None:
            nonlocal offset
            gap = -offset % align
            if gap:
                parts.append(f"{gap}x")
            offset += gap

        for parent, child in self.pairs:
            pad(4)
            parts.append("iI")  # header.stamp sec, nanosec
            offset += 8
            for name in (parent, child):  # frame_id, child_frame_id: length with NUL, bytes
                pad(4)
                size = len(name.encode()) + 1
                parts.append(f"I{size}s")
                offset += 4 + size
            pad(8)
            parts.append("7d")  # translation xyz, rotation xyzw
            offset += 56
        self._struct = struct.Struct("".join(parts))
        self._names = [
            (len(p.encode()) + 1, p.encode(), len(c.encode()) + 1, c.encode())
            for p, c in self.pairs
        ]

    def pack(
        self, sec: int, nanosec: int, translations: np.ndarray, rotations: np.ndarray
    ) -> bytes:
        """The message with every transform stamped (sec, nanosec); rows in `pairs` order."""
        poses = np.hstack([translations, rotations]).tolist()
        values: list = [b"\x00\x01\x00\x00", len(self.pairs)]
        for (plen, parent, clen, child), pose in zip(self._names, poses):
            values += (sec, nanosec, plen, parent, clen, child, *pose)
        return self._struct.pack(*values)

    def pack_transforms(self, sec: int, nanosec: int, transforms: Sequence[Transform]) -> bytes:
        """pack() of Transform objects (their pairs must be this packer's)."""
        assert tuple((t.parent, t.child) for t in transforms) == self.pairs
        return self.pack(
            sec,
            nanosec,
            np.array([t.translation for t in transforms]).reshape(-1, 3),
            np.array([t.rotation for t in transforms]).reshape(-1, 4),
        )


class RobotTf:
    """The simulator's /tf_static message once and its /tf message per publish."""

    def __init__(self, urdf_xml: str, ground_truth_frames: Sequence[str] = ("box",)) -> None:
        self.tree = LinkTree(urdf_xml)
        self.truth_frames = tuple(ground_truth_frames)
        self.static = TfPacker([(t.parent, t.child) for t in self.tree.static])
        self.dynamic = TfPacker(
            [
                ("world", "odom"),
                ("odom", "base_link"),
                *self.tree.moving_pairs,
                *(("world", name) for name in self.truth_frames),
            ]
        )

    @property
    def frames(self) -> set[str]:
        """Every frame either message names."""
        return {"world", "odom", *self.truth_frames} | self.tree.frames

    def static_message(self, sec: int, nanosec: int) -> bytes:
        return self.static.pack_transforms(sec, nanosec, self.tree.static)

    def message(
        self,
        sec: int,
        nanosec: int,
        base_truth: Pose,
        odom: tuple[float, float, float],
        joint_names: Sequence[str],
        joint_positions: Sequence[float],
        truth: Sequence[Pose] = (),
    ) -> bytes:
        """/tf at one instant: world -> odom -> base_link, every moving joint, world -> each
        ground-truth frame (`truth` in `ground_truth_frames` order)."""
        (wo_xyz, wo_quat), (ob_xyz, ob_quat) = base_transforms(base_truth, *odom)
        joint_xyz, joint_quat = self.tree.moving(joint_names, joint_positions)
        rows = 2 + len(joint_xyz) + len(truth)
        xyz, quat = np.empty((rows, 3)), np.empty((rows, 4))
        xyz[0], quat[0], xyz[1], quat[1] = wo_xyz, wo_quat, ob_xyz, ob_quat
        xyz[2 : 2 + len(joint_xyz)], quat[2 : 2 + len(joint_xyz)] = joint_xyz, joint_quat
        for i, pose in enumerate(truth, start=2 + len(joint_xyz)):
            xyz[i], quat[i] = pose[0], pose[1]
        return self.dynamic.pack(sec, nanosec, xyz, quat)
