"""Robot configuration -> palm pose -> box pose and contacts, in the paper's plane.

The plane is the robot's sagittal plane seen from the robot's left side (+y of base_link):
plane x = distance from the wall towards the robot, plane y = world z (gravity -y). The wall
is the line x = 0 on the left, the floor y = 0. A positive rotation about world +y is CCW in the
plane, so the palm joint (axis -y, positive tips up) turns the palm CW in the plane.

With the box touching the wall and the floor it has one degree of freedom, its tilt psi: the box
is turned CCW by psi, its top-left corner on the wall and its bottom-left corner on the floor, its
right side raised (`contact.box_in_corner`). The palm touches the box at an end of an interval of
tilts at which box and palm do not overlap. Which end: along a plan the box moves continuously, so
the pose is the contact tilt nearest the previous one; at the start (no history) it is the end
into which gravity turns the box (below the balance tilt atan(w/h) the box falls back onto the
palm, above it the box slumps against the palm). That makes the pose unique. Configurations with
no such contact, or where palm or chassis penetrates floor, wall or box, are invalid.
"""

from __future__ import annotations

import enum
import functools
import math
from dataclasses import dataclass, field

import numpy as np

from .contact import Box, Contact, box_in_corner

GRAVITY = 9.81


@dataclass(frozen=True)
class RobotGeometry:
    """Corner robot dimensions (base_link frame, metres); defaults equal corner_robot.urdf."""

    shoulder_x: float = 0.12
    shoulder_z: float = 0.22
    arm_length: float = 0.30
    palm_length: float = 0.24
    palm_thickness: float = 0.012
    #: heel -> palm joint along the plate (0: pivot at the heel, as in corner_robot.urdf); the
    #: coupler carries the joint this far forward of the arm's end, so at palm angle 0 the heel
    #: sits at the arm's end whatever the offset (sim_bridge.worlds.corner_urdf builds that robot)
    palm_pivot_offset: float = 0.0
    base_front: float = 0.18
    base_bottom: float = 0.03
    base_top: float = 0.15
    arm_limits: tuple[float, float] = (-1.05, 1.05)
    palm_limits: tuple[float, float] = (-1.57, 1.57)


@dataclass(frozen=True)
class Task:
    """The box and the frictions of the corner task (box width along the robot's x)."""

    width: float = 0.16
    height: float = 0.12
    mass: float = 0.5
    mu_wall: float = 0.1
    mu_floor: float = 0.5
    mu_palm: float = 0.2

    @property
    def weight(self) -> float:
        return self.mass * GRAVITY


@dataclass(frozen=True, order=True)
class RobotConfig:
    """Distance from the wall to base_link's origin, arm angle, absolute palm angle (rad)."""

    distance: float
    arm: float
    palm: float

    def as_array(self) -> np.ndarray:
        return np.array([self.distance, self.arm, self.palm])


class PalmContactType(enum.Enum):
    """The paper's three palm/object contact types (Fig. 2)."""

    PALM_FACE_OBJECT_EDGE = "palm face / object edge"
    PALM_EDGE_OBJECT_FACE = "palm edge / object face"
    PALM_FACE_OBJECT_FACE = "palm face / object face"


@dataclass(frozen=True)
class PalmPose:
    """The palm plate in the plane: pivot (the palm joint, on the palm face, `offset` from the heel
    along the plate) and absolute angle."""

    pivot: np.ndarray
    angle: float
    length: float
    thickness: float
    offset: float = 0.0

    @property
    def direction(self) -> np.ndarray:
        """Unit vector heel -> tips (towards the wall)."""
        return np.array([-math.cos(self.angle), math.sin(self.angle)])

    @property
    def normal(self) -> np.ndarray:
        """Unit outward normal of the palm face (the direction the palm pushes)."""
        return np.array([math.sin(self.angle), math.cos(self.angle)])

    @property
    def heel(self) -> np.ndarray:
        return self.pivot - self.offset * self.direction

    @property
    def tip(self) -> np.ndarray:
        return self.heel + self.length * self.direction

    def polygon(self) -> np.ndarray:
        """Plate corners CCW-agnostic: heel top, tip top, tip bottom, heel bottom."""
        down = -self.thickness * self.normal
        return np.array([self.heel, self.tip, self.tip + down, self.heel + down])

    def velocity_at(
        self, point: np.ndarray, config_rate: np.ndarray, geometry: RobotGeometry, arm: float
    ) -> np.ndarray:
        """Velocity of the palm's material point at `point` for d(distance, arm, palm)/dt."""
        d_dist, d_arm, d_palm = config_rate
        v = np.array([d_dist, 0.0])
        v += d_arm * geometry.arm_length * np.array([math.sin(arm), math.cos(arm)])
        r = point - self.pivot
        omega = -d_palm  # tips up is CW in the plane
        v += omega * np.array([-r[1], r[0]])
        return v


def palm_pose(config: RobotConfig, geometry: RobotGeometry) -> PalmPose:
    """Forward kinematics of the parallel-arm palm in the plane (the coupler stays level, so the
    pivot is `palm_pivot_offset` towards the wall from the arm's end)."""
    pivot = np.array(
        [
            config.distance
            - geometry.shoulder_x
            - geometry.arm_length * math.cos(config.arm)
            - geometry.palm_pivot_offset,
            geometry.shoulder_z + geometry.arm_length * math.sin(config.arm),
        ]
    )
    return PalmPose(
        pivot,
        config.palm,
        geometry.palm_length,
        geometry.palm_thickness,
        geometry.palm_pivot_offset,
    )


def box_polygon(task: Task, tilt: float) -> np.ndarray:
    """Box corners (bottom-left, bottom-right, top-right, top-left) at `tilt` in the corner."""
    return Box(task.width, task.height).corners(np.array([task.height * math.sin(tilt), 0.0]), tilt)


def box_polygons(task: Task, tilts: np.ndarray) -> np.ndarray:
    """`box_polygon` for many tilts at once, (N, 4, 2): the contact scan evaluates them together."""
    t = np.asarray(tilts, dtype=float)[:, None]
    c, s = np.cos(t), np.sin(t)
    local = np.array([[0.0, 0.0], [task.width, 0.0], [task.width, task.height], [0.0, task.height]])
    x = task.height * s + local[:, 0] * c - local[:, 1] * s
    y = local[:, 0] * s + local[:, 1] * c
    return np.stack([x, y], axis=-1)


def _edge_normals(polys: np.ndarray) -> np.ndarray:
    edges = polys[..., [1, 2, 3, 0], :] if polys.shape[-2] == 4 else np.roll(polys, -1, axis=-2)
    edges = edges - polys
    normals = np.stack([edges[..., 1], -edges[..., 0]], axis=-1)
    return normals / np.linalg.norm(normals, axis=-1, keepdims=True)


def separations(many: np.ndarray, other: np.ndarray) -> np.ndarray:
    """Separating-axis gap of each convex polygon many[k] (N, m, 2) to `other` (n, 2): > 0 apart,
    0 touching, < 0 overlap depth (vectorised over k)."""
    normals = np.concatenate(
        [_edge_normals(many), np.broadcast_to(_edge_normals(other), (len(many), len(other), 2))],
        axis=1,
    )
    pa = np.einsum("kij,kaj->kia", many, normals)
    pb = np.einsum("ij,kaj->kia", other, normals)
    gap = np.maximum(pb.min(axis=1) - pa.max(axis=1), pa.min(axis=1) - pb.max(axis=1))
    return gap.max(axis=1)


def separation(a: np.ndarray, b: np.ndarray) -> float:
    """Separating-axis gap of two convex polygons: > 0 apart, 0 touching, < 0 overlap depth."""
    return float(separations(a[None], b)[0])


def base_polygons(config: RobotConfig, geometry: RobotGeometry) -> list[np.ndarray]:
    """The chassis front in the plane (the part that can hit the box or the wall)."""
    x0 = config.distance - geometry.base_front
    return [
        np.array(
            [
                [x0, geometry.base_bottom],
                [x0 + 2 * geometry.base_front, geometry.base_bottom],
                [x0 + 2 * geometry.base_front, geometry.base_top],
                [x0, geometry.base_top],
            ]
        )
    ]


@dataclass(frozen=True)
class State:
    """A valid configuration: palm, box tilt, the contacts (wall, floor, palm...) and the COM."""

    config: RobotConfig
    palm: PalmPose
    tilt: float
    box: np.ndarray
    com: np.ndarray
    contacts: tuple[Contact, ...]
    palm_type: PalmContactType
    palm_indices: tuple[int, ...] = field(default=(2,))


@dataclass(frozen=True)
class Solver:
    """Solves configurations of one task with one robot; tolerances are in metres/radians."""

    task: Task
    geometry: RobotGeometry = RobotGeometry()
    min_tilt: float = math.radians(1.0)
    max_tilt: float = math.radians(80.0)
    scan_step: float = math.radians(1.0)
    max_jump: float = math.radians(6.0)

    def gap(self, palm: PalmPose, tilt: float) -> float:
        return separation(box_polygon(self.task, tilt), palm.polygon())

    def contact_tilts(
        self, palm: PalmPose, lo: float | None = None, hi: float | None = None
    ) -> list[tuple[float, int]]:
        """Tilts in [lo, hi] where box and palm just touch, with +1 if the overlap is below (the
        palm holds the box up) or -1 if it is above (the palm stops it slumping)."""
        lo = self.min_tilt if lo is None else max(lo, self.min_tilt)
        hi = self.max_tilt if hi is None else min(hi, self.max_tilt)
        tilts = np.append(np.arange(lo, hi, self.scan_step), hi)
        gaps = separations(box_polygons(self.task, tilts), palm.polygon())
        found = []
        for i in range(len(tilts) - 1):
            if (gaps[i] < 0.0) != (gaps[i + 1] < 0.0):
                found.append((self._root(palm, tilts[i], tilts[i + 1]), 1 if gaps[i] < 0.0 else -1))
        return found

    def _root(
        self, palm: PalmPose, lo: float, hi: float, rounds: int = 2, samples: int = 33
    ) -> float:
        """The touching tilt in a sign-changing bracket: `rounds` vectorised subdivisions (1 deg ->
        1e-3 deg), then linear interpolation of the locally smooth gap (error ~1e-10 m); about five
        times faster than brentq on single gap evaluations."""
        polygon = palm.polygon()
        for _ in range(rounds):
            tilts = np.linspace(lo, hi, samples)
            gaps = separations(box_polygons(self.task, tilts), polygon)
            k = int(np.flatnonzero((gaps[:-1] < 0.0) != (gaps[1:] < 0.0))[0])
            lo, hi, g_lo, g_hi = tilts[k], tilts[k + 1], gaps[k], gaps[k + 1]
        return float(lo + (hi - lo) * g_lo / (g_lo - g_hi))

    def tilt_for(self, palm: PalmPose, near: float | None = None) -> float | None:
        """The box's tilt held by `palm`: the contact nearest `near`, else where gravity rests
        it."""
        if near is not None:
            found = self.contact_tilts(palm, near - self.max_jump, near + self.max_jump)
            close = [t for t, _ in found if abs(t - near) <= self.max_jump]
            return min(close, key=lambda t: abs(t - near)) if close else None
        found = self.contact_tilts(palm)
        balance = math.atan2(self.task.width, self.task.height)
        resting = [t for t, side in found if (side > 0) == (t < balance)]
        return resting[0] if resting else None

    def environment_clear(self, config: RobotConfig, palm: PalmPose, box: np.ndarray) -> bool:
        """Palm above the floor and off the wall; chassis clear of the box and the wall."""
        plate = palm.polygon()
        if plate[:, 1].min() < -1e-9 or plate[:, 0].min() < -1e-9:
            return False
        lo_a, hi_a = self.geometry.arm_limits
        lo_p, hi_p = self.geometry.palm_limits
        if not (lo_a <= config.arm <= hi_a and lo_p <= config.palm <= hi_p):
            return False
        for chassis in base_polygons(config, self.geometry):
            if chassis[:, 0].min() <= 0.0 or separation(box, chassis) <= 0.0:
                return False
        return True

    @functools.lru_cache(maxsize=16384)
    def solve(self, config: RobotConfig, near: float | None = None) -> State | None:
        """The box pose and contacts for `config` (continuing from tilt `near`), None if invalid."""
        palm = palm_pose(config, self.geometry)
        tilt = self.tilt_for(palm, near)
        if tilt is None:
            return None
        if not self.environment_clear(config, palm, box_polygon(self.task, tilt)):
            return None
        return self.state_at(config, palm, tilt)

    def state_at(self, config: RobotConfig, palm: PalmPose, tilt: float) -> State | None:
        """Contacts of the box at `tilt` held by `palm` (None if the palm does not touch it)."""
        task = self.task
        corner = box_in_corner(Box(task.width, task.height), tilt, task.mu_wall, task.mu_floor)
        palm_contacts, kind = self._palm_contacts(palm, corner.corners)
        if not palm_contacts:
            return None
        contacts = (corner.wall, corner.floor, *palm_contacts)
        return State(
            config,
            palm,
            tilt,
            corner.corners,
            corner.com,
            contacts,
            kind,
            tuple(range(2, len(contacts))),
        )

    def _palm_contacts(
        self, palm: PalmPose, box: np.ndarray
    ) -> tuple[list[Contact], PalmContactType]:
        mu = self.task.mu_palm
        n, d = palm.normal, palm.direction
        rel = box - palm.heel
        height, along = rel @ n, rel @ d
        on_face = [
            i for i in range(4) if abs(height[i]) < 1e-5 and -1e-9 <= along[i] <= palm.length + 1e-9
        ]
        if len(on_face) == 2:
            pts = [box[i] for i in on_face]
            return (
                [Contact(p, n.copy(), mu, f"palm_{k}") for k, p in enumerate(pts)],
                PalmContactType.PALM_FACE_OBJECT_FACE,
            )
        if len(on_face) == 1:
            return [
                Contact(box[on_face[0]], n.copy(), mu, "palm")
            ], PalmContactType.PALM_FACE_OBJECT_EDGE
        # palm tip (or heel) corner on a box face: the normal is the face's inward normal
        centre = box.mean(axis=0)
        for corner in (palm.tip, palm.heel, *palm.polygon()[2:]):
            for i in range(4):
                a, b = box[i], box[(i + 1) % 4]
                e = (b - a) / np.linalg.norm(b - a)
                inward = np.array([-e[1], e[0]])
                if inward @ (centre - a) < 0:
                    inward = -inward
                off = (corner - a) @ inward
                t = (corner - a) @ e
                if abs(off) < 1e-5 and 0.0 <= t <= np.linalg.norm(b - a):
                    return [
                        Contact(corner.copy(), inward, mu, "palm")
                    ], PalmContactType.PALM_EDGE_OBJECT_FACE
        return [], PalmContactType.PALM_FACE_OBJECT_EDGE
