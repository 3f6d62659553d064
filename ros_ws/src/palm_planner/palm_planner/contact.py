"""Planar frictional contacts and contact modes of the palm paper (sections 2.1-2.2).

Conventions, written down once for the whole mechanics library:

* Plane coordinates (x, y) with y up; gravity acts along -y. In the paper's box example the wall
  is on the LEFT (the line x = 0, inward normal (1, 0)), the floor is y = 0 (inward normal (0, 1))
  and the palm comes from the right. PUSH moves the palm left, towards the wall.
* A contact has a point, a unit normal pointing INTO the object and a Coulomb friction
  coefficient mu >= 0. Its tangent is t = R(+90 deg) n = (-n_y, n_x).
* A mode describes the velocity of the object's contact point RELATIVE to the other body (wall,
  floor or palm): ST zero; SL along +t; SR along -t; BR with a positive component along n (the
  contact separates). For the wall SL is upwards, for the floor SL is towards the wall (-x).
* A planar rigid velocity is a twist xi = (vx, vy, omega); the velocity of the point p is
  v + omega * R90(p). A rotation is named by its velocity centre c and sign (+1 counter-clockwise,
  -1 clockwise): xi = sign * (c_y, -c_x, 1). A translation is a centre at infinity, named by its
  direction u: xi = (u, 0).
* A contact force is a positive combination of the friction-cone edges n + mu t and n - mu t.
  A sliding contact only exerts the edge opposing the slip (SL -> n - mu t, SR -> n + mu t), a
  sticking contact any force in its cone, a breaking contact none.

The three contact types of the paper (palm face on object edge, palm edge on object face, palm
face on object face) all reduce to such a point and normal: for a face the normal is the face's
normal, for a face-face contact the point is any point of the shared segment (choose the end
that carries the load, or split it into two contacts at the segment's ends).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from enum import Enum

import numpy as np


class Mode(str, Enum):
    """Contact mode of the object's contact point relative to the other body."""

    ST = "ST"
    SL = "SL"
    SR = "SR"
    BR = "BR"


MODES: tuple[Mode, ...] = (Mode.ST, Mode.SL, Mode.SR, Mode.BR)


def rot90(v: np.ndarray) -> np.ndarray:
    """Rotate 2-vectors (..., 2) by +90 degrees."""
    return np.asarray(v, dtype=float)[..., ::-1] * _ROT90


_ROT90 = np.array([-1.0, 1.0])


def cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """`z` component of the cross product of 2-vectors (broadcasting)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross products of 3-vectors (..., 3), broadcasting; np.cross costs ten times more on the
    tiny arrays of this library."""
    return a.take(_NEXT, axis=-1) * b.take(_AFTER, axis=-1) - a.take(_AFTER, axis=-1) * b.take(
        _NEXT, axis=-1
    )


_NEXT, _AFTER = np.array([1, 2, 0]), np.array([2, 0, 1])


@functools.lru_cache(maxsize=64)
def index_pairs(m: int) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs i < j of m items (np.triu_indices, cached: the same few sizes recur)."""
    return np.triu_indices(m, 1)


def _finite_vector(value: object, what: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what} must be a 2-vector of numbers, got {value!r}") from exc
    if arr.shape != (2,):
        raise ValueError(f"{what} must be a 2-vector, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be finite, got {arr.tolist()} (NaN or infinity)")
    return arr


@dataclass(frozen=True, eq=False)
class Contact:
    """A point contact on the object: point, unit inward normal (normalised here), friction."""

    point: np.ndarray
    normal: np.ndarray
    mu: float
    name: str = ""

    def __post_init__(self) -> None:
        label = f"contact {self.name!r}" if self.name else "contact"
        point = _finite_vector(self.point, f"{label} point")
        normal = _finite_vector(self.normal, f"{label} normal")
        length = float(np.hypot(normal[0], normal[1]))
        if length < 1e-12:
            raise ValueError(f"{label} normal has zero length; it must point into the object")
        try:
            mu = float(self.mu)
        except (TypeError, ValueError) as exc:
            raise ValueError(
                f"{label} friction coefficient must be a number, got {self.mu!r}"
            ) from exc
        if math.isnan(mu) or math.isinf(mu):
            raise ValueError(f"{label} friction coefficient must be finite, got {mu}")
        if mu < 0.0:
            raise ValueError(f"{label} friction coefficient must be >= 0, got {mu}")
        point.setflags(write=False)
        normal = normal / length
        normal.setflags(write=False)
        object.__setattr__(self, "point", point)
        object.__setattr__(self, "normal", normal)
        object.__setattr__(self, "mu", mu)

    @property
    def tangent(self) -> np.ndarray:
        """`t = R(+90 deg) n`: the direction of left sliding (SL)."""
        return rot90(self.normal)

    def friction_edges(self) -> tuple[np.ndarray, np.ndarray]:
        """The two friction-cone edge forces (n + mu t, n - mu t), unnormalised."""
        n, t = self.normal, self.tangent
        return n + self.mu * t, n - self.mu * t

    def __repr__(self) -> str:
        return (
            f"Contact(point={self.point.tolist()}, normal={self.normal.tolist()}, "
            f"mu={self.mu}, name={self.name!r})"
        )


@dataclass(frozen=True)
class Box:
    """A rectangular object (the paper's example), width along its x axis, height along its y."""

    width: float
    height: float

    def __post_init__(self) -> None:
        for what in ("width", "height"):
            value = getattr(self, what)
            try:
                value = float(value)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"box {what} must be a number, got {value!r}") from exc
            if not math.isfinite(value) or value <= 0.0:
                raise ValueError(f"box {what} must be finite and > 0 (degenerate box), got {value}")
            object.__setattr__(self, what, value)

    def corners(self, origin: np.ndarray, angle: float) -> np.ndarray:
        """Corners (4, 2) bottom-left, bottom-right, top-right, top-left of the box whose
        bottom-left corner is at `origin`, rotated counter-clockwise by `angle` (rad)."""
        origin = _finite_vector(origin, "box origin")
        if not math.isfinite(angle):
            raise ValueError(f"box angle must be finite, got {angle}")
        c, s = math.cos(angle), math.sin(angle)
        ex, ey = np.array([c, s]), np.array([-s, c])
        local = np.array(
            [[0.0, 0.0], [self.width, 0.0], [self.width, self.height], [0.0, self.height]]
        )
        return origin + local[:, :1] * ex + local[:, 1:] * ey


@dataclass(frozen=True, eq=False)
class CornerBox:
    """A box leaning in the corner of the paper's task: bottom-left corner on the floor, top-left
    corner on the wall, tilted counter-clockwise by `angle` from standing flat in the corner."""

    box: Box
    angle: float
    corners: np.ndarray
    com: np.ndarray
    wall: Contact
    floor: Contact

    def bottom_face_point(self, fraction: float) -> np.ndarray:
        """Point at `fraction` (0 = bottom-left, 1 = bottom-right) along the bottom face."""
        if not 0.0 <= fraction <= 1.0:
            raise ValueError(f"fraction along the bottom face must be in [0, 1], got {fraction}")
        return (1.0 - fraction) * self.corners[0] + fraction * self.corners[1]

    @property
    def bottom_face_normal(self) -> np.ndarray:
        """Inward normal of the bottom face (the palm's normal when its face is on that face)."""
        return rot90(self.corners[1] - self.corners[0]) / self.box.width


def box_in_corner(box: Box, angle: float, mu_wall: float, mu_floor: float) -> CornerBox:
    """The paper's box example: the box leans against the wall (x = 0) on the floor (y = 0),
    tilted by `angle` in (0, pi/2); returns its corners, centre of mass and the two contacts."""
    if not (math.isfinite(angle) and 0.0 < angle < math.pi / 2):
        raise ValueError(f"corner box angle must be in (0, pi/2) rad, got {angle}")
    origin = np.array([box.height * math.sin(angle), 0.0])
    corners = box.corners(origin, angle)
    com = corners.mean(axis=0)
    wall = Contact(corners[3], (1.0, 0.0), mu_wall, "wall")
    floor = Contact(corners[0], (0.0, 1.0), mu_floor, "floor")
    return CornerBox(box, float(angle), corners, com, wall, floor)
