"""Facade of the palm paper's quasistatic multi-contact mechanics, as the planner uses it.

* `consistent_modes`: kinematically consistent mode tuples (Reuleaux's method, `reuleaux`), each
  with its exact velocity-centre regions (sections 2.2-2.3).
* `is_stable` / `stability_margin`: quasistatic equilibrium under a mode tuple by force duals
  (`force_dual`, section 2.4.1).
* `object_motion`: the velocity centre(s) and, when determined, the twist of a mode (2.4.2).
* `analyze`: all of the above for one configuration.
* `allowed_palm_velocities`: the palm velocities that keep a mode (section 3.1);
  `palm_velocity_cones` the same for several mode tuples of one configuration at once.

Conventions (frames, normals, mode names, signs) are in `palm_planner.contact`. The palm is one
of the contacts, named by its index; its velocity is the palm's material point velocity at the
contact (2D, m/s). The palm's angular rate is not an input: instantaneously the contact mode
depends only on that point velocity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .contact import Contact, Mode, cross2, cross3, index_pairs
from .force_dual import DUAL_TOL, margins
from .reuleaux import SIGN_TOL, CentreRegion, label_regions, tuple_rows

#: angular tolerance (rad) of palm-velocity cone membership: the sign tolerance of
#: `consistent_modes`, so that both answer alike down to a box 1e-9 rad from flat or upright
CONE_TOL = SIGN_TOL


@dataclass(frozen=True)
class ModeRegion:
    """A kinematically consistent mode tuple (contact order) and its velocity-centre regions."""

    modes: tuple[Mode, ...]
    regions: tuple[CentreRegion, ...]

    @property
    def unique(self) -> bool:
        """One velocity centre (or one translation direction, or rest)."""
        return len(self.regions) == 1 and self.regions[0].dim == 0


@dataclass(frozen=True)
class Motion:
    """The object's instantaneous motion under a mode tuple.

    regions: the consistent velocity-centre regions (empty if the modes are inconsistent);
    unique: a single centre; twist (vx, vy, omega): the motion itself when unique and the palm
    velocity fixes its scale (None otherwise); stable: the modes are in quasistatic equilibrium.
    """

    modes: tuple[Mode, ...]
    regions: tuple[CentreRegion, ...]
    unique: bool
    twist: np.ndarray | None
    stable: bool

    @property
    def consistent(self) -> bool:
        return len(self.regions) > 0

    @property
    def centre(self) -> np.ndarray | None:
        """The velocity centre of a unique rotation."""
        if self.unique and self.regions[0].kind == "rotation":
            return self.regions[0].example
        return None


@dataclass(frozen=True)
class Analysis:
    """Full mode analysis of one configuration: consistent modes, the stable ones, the motion
    (of the single stable mode, None when none or several are stable)."""

    consistent: list[ModeRegion]
    stable: list[tuple[Mode, ...]]
    motion: Motion | None


@dataclass(frozen=True)
class PalmVelocityCone:
    """Palm velocities (at the contact) that keep a mode, up to the motion's scale (3.1).

    kind: "cone" (open positive hull of `rays`, the paper's interior), "halfplane" (v . normal
    < 0), "all", "zero" (only v = 0) or "empty". stable: whether the mode is in equilibrium.
    """

    modes: tuple[Mode, ...]
    kind: str
    rays: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    normal: np.ndarray = field(default_factory=lambda: np.zeros(2))
    stable: bool = False

    def contains(self, v: np.ndarray) -> bool:
        v = _vector(v, "palm velocity")
        speed = float(np.hypot(v[0], v[1]))
        if self.kind == "empty":
            return False
        if self.kind == "zero":
            return speed <= 1e-12
        if speed <= 1e-12:
            return False
        if self.kind == "all":
            return True
        if self.kind == "halfplane":
            return float(v @ self.normal) / speed < -CONE_TOL
        return _in_open_cone(self.rays, v / speed)


def _in_open_cone(rays: np.ndarray, u: np.ndarray) -> bool:
    """`u` (unit) in the relative interior of the positive hull of unit rays."""
    first = rays[0]
    if np.all(np.abs(cross2(first, rays)) <= CONE_TOL):
        if abs(float(cross2(first, u))) > CONE_TOL:
            return False
        if np.all(rays @ first > 0):
            return float(u @ first) > 0  # a ray
        return True  # a line
    ang = np.sort(np.mod(np.arctan2(rays[:, 1], rays[:, 0]), 2 * np.pi))
    gaps = np.diff(np.concatenate([ang, [ang[0] + 2 * np.pi]]))
    k = int(np.argmax(gaps))
    if gaps[k] < np.pi - CONE_TOL:
        return True  # the whole plane
    start = ang[(k + 1) % len(ang)]
    span = 2 * np.pi - gaps[k]
    rel = np.mod(np.arctan2(u[1], u[0]) - start, 2 * np.pi)
    return CONE_TOL < rel < span - CONE_TOL


def _vector(value: object, what: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what} must be a finite 2-vector of numbers, got {value!r}") from exc
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be a finite 2-vector, got {value!r}")
    return arr


def _check_contacts(
    contacts: list[Contact], palm_index: object, needs_palm: bool = False
) -> int | None:
    """Validates the contacts and the palm index; returns the index as an int (or None).

    A bool, float or string index is refused rather than converted: True would silently name
    contact 1 and 2.0 would fail deep inside with an IndexError."""
    if isinstance(contacts, (str, bytes)) or not hasattr(contacts, "__len__"):
        raise ValueError(f"contacts must be a list of Contact objects, got {contacts!r}")
    if len(contacts) == 0:
        raise ValueError("the object needs at least one contact")
    for c in contacts:
        if not isinstance(c, Contact):
            raise ValueError(f"contacts must be Contact objects, got {type(c).__name__}")
    if palm_index is None:
        if needs_palm:
            raise ValueError("palm_index is required: the index of the palm's contact")
        return None
    if isinstance(palm_index, (bool, np.bool_)) or not isinstance(palm_index, (int, np.integer)):
        raise ValueError(
            f"palm_index must be an int (the palm's contact index), got {palm_index!r}"
        )
    if not 0 <= palm_index < len(contacts):
        raise ValueError(f"palm_index {palm_index} is out of range for {len(contacts)} contacts")
    return int(palm_index)


def _check_modes(contacts: list[Contact], modes: object) -> tuple[Mode, ...]:
    if isinstance(modes, (str, bytes)) or not hasattr(modes, "__len__"):
        raise ValueError(
            f"modes must be a sequence of contact modes (ST, SL, SR, BR), got {modes!r}"
        )
    if len(modes) != len(contacts):
        raise ValueError(f"{len(modes)} modes given for {len(contacts)} contacts")
    try:
        return tuple(Mode(m) for m in modes)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"unknown contact mode in {modes!r}; use ST, SL, SR or BR") from exc


def _weight(weight: object) -> float:
    if isinstance(weight, (bool, np.bool_)):
        raise ValueError(f"weight must be a number, got {weight!r}")
    try:
        value = float(weight)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"weight must be a number, got {weight!r}") from exc
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"weight must be finite and > 0, got {weight!r}")
    return value


def _velocities(
    contacts: list[Contact], palm_index: object, palm_velocity
) -> tuple[np.ndarray, int | None]:
    palm_index = _check_contacts(contacts, palm_index)
    vel = np.zeros((len(contacts), 2))
    if palm_velocity is not None:
        if palm_index is None:
            raise ValueError("a palm velocity needs the palm's contact index (palm_index)")
        vel[palm_index] = _vector(palm_velocity, "palm velocity")
    return vel, palm_index


def consistent_modes(
    contacts: list[Contact], palm_index: int | None = None, palm_velocity: np.ndarray | None = None
) -> list[ModeRegion]:
    """Kinematically consistent mode tuples with their exact velocity-centre regions.

    Without a palm velocity every contact is fixed (a palm at rest is a fixed contact).
    """
    return _consistent(contacts, _velocities(contacts, palm_index, palm_velocity)[0])


def _consistent(contacts: list[Contact], vel: np.ndarray) -> list[ModeRegion]:
    """`consistent_modes` of validated arguments (each contact's other-body velocity)."""
    grouped: dict[tuple[Mode, ...], list[CentreRegion]] = {}
    for modes, region in label_regions(contacts, vel):
        grouped.setdefault(modes, []).append(region)
    return [ModeRegion(m, tuple(r)) for m, r in grouped.items()]


def stability_margin(
    contacts: list[Contact], modes: tuple[Mode, ...], com: np.ndarray, weight: float = 1.0
) -> float:
    """Force-dual equilibrium margin (dual-plane units of the normalised scene; > 0 stable)."""
    _check_contacts(contacts, None)
    return float(
        margins(
            contacts,
            [_check_modes(contacts, modes)],
            _vector(com, "centre of mass"),
            _weight(weight),
        )[0]
    )


def is_stable(
    contacts: list[Contact], modes: tuple[Mode, ...], com: np.ndarray, weight: float = 1.0
) -> bool:
    """Quasistatic equilibrium of the object under gravity with the forces the modes allow."""
    return stability_margin(contacts, modes, com, weight) >= -DUAL_TOL


def _scaled_twist(
    region: CentreRegion, contact: Contact, mode: Mode, v: np.ndarray
) -> np.ndarray | None:
    """The twist of a unique motion whose scale the palm velocity v fixes (None if it does not)."""
    if region.kind == "rest":
        return np.zeros(3)
    xi = region.twist()
    p = contact.point
    w = xi[:2] + xi[2] * np.array([-p[1], p[0]])
    if float(np.hypot(v[0], v[1])) <= 1e-12 or mode is Mode.BR:
        return None
    if mode is Mode.ST:
        return xi * float(w @ v) / float(w @ w) if float(w @ w) > 1e-24 else None
    d = contact.tangent if mode is Mode.SL else -contact.tangent
    a = np.column_stack([w, -d])
    if abs(np.linalg.det(a)) < 1e-12:
        return None
    scale, _ = np.linalg.solve(a, v)
    return xi * scale


def _motion(contacts, modes, regions, stable: bool, palm_index, palm_velocity) -> Motion:
    unique = len(regions) == 1 and regions[0].dim == 0
    twist = None
    if unique and palm_index is not None and palm_velocity is not None:
        twist = _scaled_twist(regions[0], contacts[palm_index], modes[palm_index], palm_velocity)
    elif unique and regions[0].kind == "rest":
        twist = np.zeros(3)
    return Motion(modes, regions, unique, twist, stable)


def object_motion(
    contacts: list[Contact],
    modes: tuple[Mode, ...],
    com: np.ndarray,
    palm_index: int | None = None,
    palm_velocity: np.ndarray | None = None,
    weight: float = 1.0,
) -> Motion:
    """Velocity centre(s) of the object under `modes` given the palm velocity; `unique` flags a
    single centre (section 2.4.2: all-sliding/breaking modes may have a set of centres)."""
    vel, palm_index = _velocities(contacts, palm_index, palm_velocity)
    modes = _check_modes(contacts, modes)
    found = [r for r in _consistent(contacts, vel) if r.modes == modes]
    regions = found[0].regions if found else ()
    vel = None if palm_velocity is None else _vector(palm_velocity, "palm velocity")
    stable = is_stable(contacts, modes, _vector(com, "centre of mass"), weight)
    return _motion(contacts, modes, regions, stable, palm_index, vel)


def analyze(
    contacts: list[Contact],
    com: np.ndarray,
    weight: float = 1.0,
    palm_index: int | None = None,
    palm_velocity: np.ndarray | None = None,
) -> Analysis:
    """Consistent modes, the stable ones, and the motion of the single stable mode."""
    com = _vector(com, "centre of mass")
    weight = _weight(weight)
    vel, palm_index = _velocities(contacts, palm_index, palm_velocity)
    consistent = _consistent(contacts, vel)
    ok = margins(contacts, [r.modes for r in consistent], com, weight) >= -DUAL_TOL
    stable = [r for r, s in zip(consistent, ok) if s]
    motion = None
    if len(stable) == 1:
        vel = None if palm_velocity is None else _vector(palm_velocity, "palm velocity")
        motion = _motion(contacts, stable[0].modes, stable[0].regions, True, palm_index, vel)
    return Analysis(consistent, [r.modes for r in stable], motion)


def _unit_rows(rows: np.ndarray) -> np.ndarray:
    return rows / np.sqrt((rows * rows).sum(axis=1, keepdims=True))


def _cone_rays(pos: np.ndarray, zero: np.ndarray) -> tuple[np.ndarray | None, bool]:
    """Generators of the closed twist cone {P xi >= 0, Z xi = 0} (None if it is {0}), and
    whether the open set {P xi > 0, Z xi = 0} is non-empty (the generators' sum is in it then:
    a positive combination of all generators lies in the relative interior)."""
    if len(zero):
        _, s, vt = np.linalg.svd(_unit_rows(zero))
        basis = vt[int(np.count_nonzero(s > SIGN_TOL)) :]
    else:
        basis = _EYE3
    if len(basis) == 0:
        return None, False
    # candidate generators: the subspace basis, the rows' projections, pairwise intersections
    proj = pos @ basis.T @ basis
    i, j = index_pairs(len(proj))
    cand = np.concatenate(
        [
            basis,
            proj,
            cross3(proj[:, None, :], basis[None, :, :]).reshape(-1, 3),
            cross3(proj.take(i, axis=0), proj.take(j, axis=0)),
        ]
    )
    if len(basis) == 2:  # keep candidates in the plane
        normal = cross3(basis[0], basis[1])
        cand = np.concatenate([cand, cross3(normal, cand)])
        cand = cand - np.outer(cand @ normal, normal)
    elif len(basis) == 1:
        cand = np.outer(cand @ basis[0], basis[0])
    cand = np.concatenate([cand, -cand])
    norms = np.sqrt((cand * cand).sum(axis=1))
    keep = norms > SIGN_TOL
    cand = cand[keep] / norms[keep, None]
    if len(pos) == 0:
        return (cand if len(cand) else None), len(cand) > 0
    unit = _unit_rows(pos)
    cand = cand[(cand @ unit.T >= -SIGN_TOL).all(axis=1)]
    if len(cand) == 0:
        return None, False
    inside = cand.sum(axis=0)
    size = math.sqrt(float(inside @ inside))
    return cand, size > SIGN_TOL and bool((unit @ inside > SIGN_TOL * size).all())


_EYE3 = np.eye(3)


def allowed_palm_velocities(
    contacts: list[Contact],
    modes: tuple[Mode, ...],
    com: np.ndarray,
    palm_index: int,
    weight: float = 1.0,
) -> PalmVelocityCone:
    """Palm velocities keeping `modes` (section 3.1): with w the object's contact point velocity
    allowed by the fixed contacts' modes, ST needs v = w; SL/SR need v inside the cone of w and
    the negated sliding direction; BR needs the palm to leave (or the point to move away)."""
    return palm_velocity_cones(contacts, [modes], com, palm_index, weight)[0]


def palm_velocity_cones(
    contacts: list[Contact],
    modes_list: list[tuple[Mode, ...]],
    com: np.ndarray,
    palm_index: int,
    weight: float = 1.0,
) -> list[PalmVelocityCone]:
    """`allowed_palm_velocities` of several mode tuples of one configuration (e.g. every action
    at a planner state) at once: one vectorised stability call for all of them, and the fixed
    contacts' twist cone once per distinct tuple of fixed-contact modes."""
    palm_index = _check_contacts(contacts, palm_index, needs_palm=True)
    if isinstance(modes_list, (str, bytes)) or not hasattr(modes_list, "__iter__"):
        raise ValueError(f"modes_list must be a list of mode tuples, got {modes_list!r}")
    modes_list = [_check_modes(contacts, modes) for modes in modes_list]
    stable = (
        margins(contacts, modes_list, _vector(com, "centre of mass"), _weight(weight)) >= -DUAL_TOL
    ).tolist()
    fixed = [c for i, c in enumerate(contacts) if i != palm_index]
    palm = contacts[palm_index]
    velocities: dict[tuple[Mode, ...], np.ndarray | None] = {}
    out = []
    for modes, ok in zip(modes_list, stable):
        fixed_modes = modes[:palm_index] + modes[palm_index + 1 :]
        if fixed_modes not in velocities:
            velocities[fixed_modes] = _contact_velocities(fixed, fixed_modes, palm.point)
        out.append(_palm_cone(modes, modes[palm_index], palm, velocities[fixed_modes], ok))
    return out


def _contact_velocities(
    fixed: list[Contact], fixed_modes: tuple[Mode, ...], p: np.ndarray
) -> np.ndarray | None:
    """Unit velocities (k, 2) of the object's point p under the generators of the fixed contacts'
    closed twist cone (None if those modes are inconsistent; zero velocities dropped)."""
    pos, zer = tuple_rows([c.point for c in fixed], [c.normal for c in fixed], fixed_modes)
    rays, open_ = _cone_rays(pos, zer)
    if not open_ and not all(m is Mode.ST for m in fixed_modes):  # all ST: the object may rest
        return None
    if rays is None:
        return np.zeros((0, 2))
    w = rays[:, :2] + rays[:, 2:] * np.array([-p[1], p[0]])
    speed = np.hypot(w[:, 0], w[:, 1])
    keep = speed > 1e-12
    return w[keep] / speed[keep, None]


def _palm_cone(
    modes: tuple[Mode, ...], mode: Mode, palm: Contact, w: np.ndarray | None, stable: bool
) -> PalmVelocityCone:
    """The palm velocity cone of section 3.1 for the palm's `mode`, from the object's contact
    point velocities w allowed by the fixed contacts (None: their modes are inconsistent)."""
    if w is None:
        return PalmVelocityCone(modes, "empty", stable=stable)
    if mode is Mode.BR:
        if len(w) and np.any(w @ palm.normal > CONE_TOL):
            return PalmVelocityCone(modes, "all", stable=stable)
        return PalmVelocityCone(modes, "halfplane", normal=palm.normal.copy(), stable=stable)
    if mode is Mode.ST:
        if len(w) == 0:
            return PalmVelocityCone(modes, "zero", stable=stable)
        return PalmVelocityCone(modes, "cone", rays=w, stable=stable)
    d = palm.tangent if mode is Mode.SL else -palm.tangent
    gens = np.concatenate([w, -d[None, :]]) if len(w) else -d[None, :]
    return PalmVelocityCone(modes, "cone", rays=gens, stable=stable)
