"""Robot kinematics from the URDF on `/robot_description`, with pinocchio.

The controller only moves the arm joints kinematically; the wheels belong to the base
controllers, so they are locked out of the model. Mimic joints (the corner robot's parallel
linkage) follow their master, so Jacobians are taken with respect to the actuated joints only.
Poses and Jacobians are expressed in `base_link`, where the arm tasks are written.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

DEFAULT_VELOCITY_LIMIT = 1.0  # rad/s (or m/s) when the URDF gives none


@dataclass(frozen=True)
class Palm:
    """A palm's control-point frames: centre, heel half and fingertip half of its face."""

    name: str
    centre: str
    heel: str
    tips: str


class Kinematics:
    """Forward kinematics and frame Jacobians of a robot's arm joints, in the base frame."""

    def __init__(self, urdf: str, base_frame: str = "base_link") -> None:
        root = ET.fromstring(urdf)
        joints = {j.get("name"): j for j in root.iter("joint")}
        full = pin.buildModelFromXML(urdf)
        # Wheels (continuous joints) are the base's business: lock them at zero.
        locked = [
            full.getJointId(n)
            for n, j in joints.items()
            if j.get("type") == "continuous" and full.existJointName(n)
        ]
        self.model = pin.buildReducedModel(full, locked, pin.neutral(full)) if locked else full
        self.data = self.model.createData()
        mimic = {n: j.find("mimic") for n, j in joints.items() if j.find("mimic") is not None}
        model_joints = [self.model.names[i] for i in range(1, self.model.njoints)]
        self.joint_names: list[str] = [n for n in model_joints if n not in mimic]
        self._index = {n: i for i, n in enumerate(self.joint_names)}
        nq = self.model.nq
        # q_model = M q_actuated + offset (mimic joints follow their masters).
        self._map = np.zeros((nq, len(self.joint_names)))
        self._offset = np.zeros(nq)
        for name in model_joints:
            iq = self.model.joints[self.model.getJointId(name)].idx_q
            if name in mimic:
                tag = mimic[name]
                self._map[iq, self._index[tag.get("joint")]] = float(tag.get("multiplier", 1.0))
                self._offset[iq] = float(tag.get("offset", 0.0))
            else:
                self._map[iq, self._index[name]] = 1.0
        cols = [self.model.joints[self.model.getJointId(n)].idx_q for n in self.joint_names]
        self.lower = np.array([self.model.lowerPositionLimit[i] for i in cols])
        self.upper = np.array([self.model.upperPositionLimit[i] for i in cols])
        vel = np.array(
            [
                self.model.velocityLimit[self.model.joints[self.model.getJointId(n)].idx_v]
                for n in self.joint_names
            ]
        )
        self.velocity_limit = np.where(vel > 0.0, vel, DEFAULT_VELOCITY_LIMIT)
        if not self.model.existFrame(base_frame):
            raise ValueError(f"URDF has no frame '{base_frame}'")
        self._base = self.model.getFrameId(base_frame)
        # Frame ids by name (the first frame of a name, as getFrameId): the controllers look frames
        # up several times a cycle, and pinocchio's lookup by name is a linear search.
        self._frame_ids: dict[str, int] = {}
        for i, frame in enumerate(self.model.frames):
            self._frame_ids.setdefault(frame.name, i)
        # Shortcuts that leave the results bit for bit as the general formulas give them: no mimic
        # joint (q_model = q), and a base frame fixed to the model's root at the identity (the
        # URDF's root link), whose placement then never changes and needs no re-expression.
        self._map_is_identity = bool(
            np.array_equal(self._map, np.eye(nq)) and not np.any(self._offset)
        )
        self._base_is_root = self.model.frames[self._base].parentJoint == 0
        self.palms = self._find_palms()
        self.q = np.clip(np.zeros(len(self.joint_names)), self.lower, self.upper)
        self.update(self.q)
        if self._base_is_root:
            self._read_base()
        self._base_is_identity = self._base_is_root and bool(
            np.array_equal(self._r_base, np.eye(3)) and not np.any(self._p_base)
        )

    def _find_palms(self) -> list[Palm]:
        palms = []
        for frame in self.model.frames:
            if frame.name.endswith("palm_link"):
                name = frame.name[: -len("_link")]
                heel, tips = f"{name}_heel_link", f"{name}_tips_link"
                if self.model.existFrame(heel) and self.model.existFrame(tips):
                    palms.append(Palm(name, frame.name, heel, tips))
        return sorted(palms, key=lambda p: p.name)

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    def positions_from(self, names: list[str], positions: list[float]) -> np.ndarray:
        """Actuated joint vector from a JointState-like (names, positions); missing -> KeyError."""
        lookup = dict(zip(names, positions))
        return np.array([lookup[n] for n in self.joint_names], float)

    def update(self, q: np.ndarray) -> None:
        """Forward kinematics and Jacobians at actuated joint positions `q`."""
        self.q = np.asarray(q, float)
        qm = self.q if self._map_is_identity else self._map @ self.q + self._offset
        pin.computeJointJacobians(self.model, self.data, qm)
        pin.updateFramePlacements(self.model, self.data)
        if not self._base_is_root:
            self._read_base()
        self._cache: dict[tuple, object] = {}  # controllers ask for the same frames often

    def _read_base(self) -> None:
        base = self.data.oMf[self._base]
        self._r_base = base.rotation.T.copy()
        self._p_base = base.translation.copy()

    def _frame_id(self, frame: str) -> int:
        fid = self._frame_ids.get(frame)
        return self.model.getFrameId(frame) if fid is None else fid

    def pose(self, frame: str) -> tuple[np.ndarray, np.ndarray]:
        """(position, rotation) of `frame` in the base frame."""
        p, r = self._pose(frame)
        return p.copy(), r.copy()

    def _pose(self, frame: str) -> tuple[np.ndarray, np.ndarray]:
        key = ("pose", frame)
        cached = self._cache.get(key)
        if cached is None:
            m = self.data.oMf[self._frame_id(frame)]
            if self._base_is_identity:
                cached = (m.translation, m.rotation)
            else:
                cached = (self._r_base @ (m.translation - self._p_base), self._r_base @ m.rotation)
            self._cache[key] = cached
        return cached

    def jacobian(self, frame: str) -> np.ndarray:
        """6 x dof Jacobian (linear over angular) of `frame`'s origin, base-frame axes."""
        return self._cached_jacobian(frame).copy()

    def _cached_jacobian(self, frame: str) -> np.ndarray:
        key = ("jacobian", frame)
        cached = self._cache.get(key)
        if cached is None:
            cached = self._cache[key] = self._jacobian(frame)
        return cached

    def frames(self, frames: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions (k x 3), rotations (k x 3 x 3) and Jacobians (k x 6 x dof) of `frames`, as
        `pose` and `jacobian` give them, stacked for batched task arithmetic. The arrays are
        read-only and shared until the next `update` (the controllers take them several times)."""
        key = ("frames", frames)
        cached = self._cache.get(key)
        if cached is None:
            poses = [self._pose(f) for f in frames]
            cached = (
                np.array([p for p, _ in poses]).reshape(-1, 3),
                np.array([r for _, r in poses]).reshape(-1, 3, 3),
                np.array([self._cached_jacobian(f) for f in frames]).reshape(-1, 6, self.dof),
            )
            for array in cached:
                array.flags.writeable = False
            self._cache[key] = cached
        return cached

    def _jacobian(self, frame: str) -> np.ndarray:
        j = pin.getFrameJacobian(
            self.model, self.data, self._frame_id(frame), pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        if not self._map_is_identity:
            j = j @ self._map
        if self._base_is_identity:
            return j
        out = np.empty_like(j)
        out[:3] = self._r_base @ j[:3]
        out[3:] = self._r_base @ j[3:]
        return out

    def clamp_velocity(self, q: np.ndarray, qdot: np.ndarray, dt: float) -> np.ndarray:
        """Scale `qdot` to the velocity limits (keeping its direction), then stop at position
        limits."""
        scale = float((np.abs(qdot) / self.velocity_limit).max(initial=0.0))
        if scale > 1.0:
            qdot = qdot / scale
        nxt = np.minimum(
            np.maximum(q + qdot * dt, self.lower), self.upper
        )  # np.clip, without its overhead
        return (nxt - q) / dt
