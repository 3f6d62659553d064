"""Quasistatic stability by Brost and Mason's force duals (palm paper, section 2.4.1).

A planar wrench (f_x, f_y, tau) about an origin maps to the signed point (-f_y / tau, f_x / tau)
labelled with the sign of tau (Fig. 6: the point on the far side of the origin, at distance 1/d
from it, d the distance from the origin to the force's line). Positive combinations of wrenches
become the paper's signed convex hull: two points of the same sign span their closed segment, two
of opposite sign the line through them minus the open segment between them (the part beyond the
first point carries its sign, the part beyond the second the other). A friction cone's dual is
the segment between its edges' duals.

The target (the negated gravity wrench, whose dual has the sign s of its torque) is reachable iff
it lies in the part of the hull that carries sign s. That part is the convex set
conv(P_s) + cone({p - q : p in P_s, q in P_-s} U {s R90(f) : tau(f) = 0}), with P_s the duals of
sign s: the segment rule gives conv(P_s), the line-minus-segment rule the rays from p away from
q, and a wrench through the origin (a dual at infinity) a direction. The membership test is exact:
every edge of that 2D polyhedron is a segment between two duals or a ray along a recession
direction, so its facet normals are among the perpendiculars of point differences and of
recession directions (plus the axes, for a hull that is a point), each checked against the
recession cone.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from .contact import Contact, Mode

#: relative tolerance of the dual-plane membership test (dual coordinates are O(1): lengths are
#: normalised by the scene size before dualising)
DUAL_TOL = 1e-9


def force_duals(
    forces: np.ndarray, points: np.ndarray, origin: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Force duals (k, 2) and torque signs (k,) of forces (k, 2) acting at points (k, 2).

    Duals of wrenches through the origin (sign 0) are returned as the direction R90(f) at
    infinity instead of a point.
    """
    forces = np.asarray(forces, dtype=float).reshape(-1, 2)
    arm = np.asarray(points, dtype=float).reshape(-1, 2) - np.asarray(origin, dtype=float)
    tau = arm[:, 0] * forces[:, 1] - arm[:, 1] * forces[:, 0]
    size = (
        DUAL_TOL
        * np.hypot(forces[:, 0], forces[:, 1])
        * np.maximum(np.hypot(arm[:, 0], arm[:, 1]), 1.0)
    )
    sign = (tau > size).astype(int) - (tau < -size)
    perp = forces[:, ::-1] * np.array([-1.0, 1.0])
    zero = sign == 0
    duals = np.where(zero[:, None], perp, perp / np.where(zero, 1.0, tau)[:, None])
    return duals, sign


#: which friction-cone edges (+: n + mu t, -: n - mu t) each mode lets act
EDGES = {
    Mode.ST: (True, True),
    Mode.SL: (False, True),
    Mode.SR: (True, False),
    Mode.BR: (False, False),
}


def edge_forces(contacts: list[Contact]) -> tuple[np.ndarray, np.ndarray]:
    """Every contact's two friction-cone edges (forces (2n, 2), points (2n, 2)); contact i has
    rows 2i = n + mu t and 2i + 1 = n - mu t."""
    forces, points = [], []
    for c in contacts:
        (nx, ny), mu, p = c.normal.tolist(), c.mu, c.point.tolist()
        forces += [(nx - mu * ny, ny + mu * nx), (nx + mu * ny, ny - mu * nx)]  # t = (-ny, nx)
        points += [p, p]
    return np.array(forces).reshape(-1, 2), np.array(points).reshape(-1, 2)


def edge_use(modes_list: list[tuple[Mode, ...]]) -> np.ndarray:
    """(M, 2n) mask of the edges each mode tuple lets act (the rules of `EDGES`), read-only."""
    masks = b"".join([_edges_of(tuple(modes)) for modes in modes_list])
    return np.frombuffer(masks, dtype=bool).reshape(len(modes_list), -1)


@functools.lru_cache(maxsize=4096)
def _edges_of(modes: tuple[Mode, ...]) -> bytes:
    """One mode tuple's edge mask as bytes (cached: a planner asks about the same few tuples)."""
    return bytes(e for m in modes for e in EDGES[Mode(m)])


#: the axes, candidate normals of a hull that is a single point
_AXES = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])


@functools.lru_cache(maxsize=1024)
def _directions(sign: tuple[int, ...], target_sign: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Index pairs (a, b) giving the hull's edge directions dual[a] - dual[b]: same-sign pairs
    (j > i), then the recession directions (same minus opposite sign, and +-dual for duals at
    infinity, with index k standing for the zero vector); and where the recession part starts."""
    k = len(sign)
    same = [i for i in range(k) if sign[i] == target_sign]
    pairs = [(j, i) for i in same for j in same if j > i]
    rec = [(p, q) for p in same for q in range(k) if sign[q] == -target_sign]
    rec += [(q, k) if target_sign > 0 else (k, q) for q in range(k) if sign[q] == 0]
    ab = np.array(pairs + rec, dtype=np.intp).reshape(-1, 2)
    return ab[:, 0], ab[:, 1], len(pairs)


def signed_hull(duals: np.ndarray, sign: np.ndarray, target_sign: int, use: np.ndarray):
    """Supporting half-planes of the sign-`target_sign` part of the signed convex hull of the
    duals selected by each row of `use` (M, k).

    Returns (normals (C, 2) unit, valid (M, C), support (M, C), any_same (M,)): for subset m the
    part is {x : a . x >= support[m, c] for every valid c}; any_same[m] says whether it has a
    dual of the target's sign at all (else the part is empty). The candidate normals are the
    axes and +-d, +-R90(d) for every edge direction d (see the module docstring).
    """
    a, b, split = _directions(tuple(sign.tolist()), int(target_sign))
    same = sign == target_sign
    pts = np.concatenate([duals, np.zeros((1, 2))])
    always = np.concatenate([use, np.ones((len(use), 1), bool)], axis=1)
    base = pts[a] - pts[b]
    base_use = always[:, a] & always[:, b]
    length = np.hypot(base[:, 0], base[:, 1])
    ok = length > DUAL_TOL
    unit = base[ok] / length[ok, None]
    turned = unit[:, ::-1] * np.array([-1.0, 1.0])
    cand = np.concatenate([_AXES, unit, -unit, turned, -turned])
    valid = np.concatenate([np.ones((len(use), 4), bool)] + [base_use[:, ok]] * 4, axis=1)
    rec_ok = ok[split:]
    if rec_ok.any():
        # a normal is valid only if every recession direction of the subset is on its inner side
        bad = (cand @ unit[int(np.count_nonzero(ok[:split])) :].T) < -DUAL_TOL
        valid &= (base_use[:, split:][:, rec_ok].astype(float) @ bad.T.astype(float)) == 0
    same_use = use[:, same]
    vals = cand @ duals[same].T
    support = np.where(same_use[:, None, :], vals[None, :, :], np.inf).min(axis=2, initial=np.inf)
    return cand, valid, support, same_use.any(axis=1)


def margins(
    contacts: list[Contact],
    modes_list: list[tuple[Mode, ...]],
    com: np.ndarray,
    weight: float = 1.0,
) -> np.ndarray:
    """Force-dual equilibrium margins (> 0 stable) of several mode tuples of one configuration.

    The duals are taken about an origin one scene size left of the centre of mass, with lengths
    normalised by the scene size: the negated gravity wrench then has positive torque and the
    dual (-1, 0), and all dual coordinates are O(1). The margin is the least slack of the
    target against the supporting lines (+inf if the part is the plane, -inf if empty).
    """
    try:
        finite = (
            not isinstance(weight, (bool, np.bool_))
            and math.isfinite(float(weight))
            and float(weight) > 0
        )
    except (TypeError, ValueError):
        finite = False
    if not finite:
        raise ValueError(f"weight must be finite and > 0, got {weight!r}")
    try:
        com = np.asarray(com, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"centre of mass must be a finite 2-vector, got {com!r}") from exc
    if com.shape != (2,) or not np.isfinite(com).all():
        raise ValueError(f"centre of mass must be a finite 2-vector, got {com!r}")
    for modes in modes_list:
        if len(modes) != len(contacts):
            raise ValueError(f"{len(modes)} modes given for {len(contacts)} contacts")
    if not modes_list:
        return np.zeros(0)
    forces, points = edge_forces(contacts)
    arm = points - com
    scale = max(float(np.hypot(arm[:, 0], arm[:, 1]).max()), 1e-9)
    duals, sign = force_duals(forces, arm / scale + np.array([1.0, 0.0]), _ORIGIN)
    cand, valid, support, any_same = signed_hull(duals, sign, 1, edge_use(modes_list))
    slack = np.where(valid, -cand[:, 0] - support, np.inf)  # the target's dual is (-1, 0)
    out = slack.min(axis=1)
    out[~any_same] = -np.inf
    return out


_ORIGIN = np.zeros(2)


def stability_margin(
    contacts: list[Contact], modes: tuple[Mode, ...], com: np.ndarray, weight: float = 1.0
) -> float:
    """Force-dual margin of quasistatic equilibrium under one mode tuple (> 0 stable)."""
    return float(margins(contacts, [tuple(modes)], com, weight)[0])
