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

import numpy as np

from .contact import Contact, Mode, cross2, rot90

#: relative tolerance of the dual-plane membership test (dual coordinates are O(1): lengths are
#: normalised by the scene size before dualising)
DUAL_TOL = 1e-9


def force_duals(forces: np.ndarray, points: np.ndarray, origin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Force duals (k, 2) and torque signs (k,) of forces (k, 2) acting at points (k, 2).

    Duals of wrenches through the origin (sign 0) are returned as the direction R90(f) at
    infinity instead of a point.
    """
    forces = np.asarray(forces, dtype=float).reshape(-1, 2)
    arm = np.asarray(points, dtype=float).reshape(-1, 2) - np.asarray(origin, dtype=float)
    tau = cross2(arm, forces)
    size = np.hypot(forces[:, 0], forces[:, 1]) * np.maximum(np.hypot(arm[:, 0], arm[:, 1]), 1.0)
    sign = np.where(tau > DUAL_TOL * size, 1, np.where(tau < -DUAL_TOL * size, -1, 0))
    perp = rot90(forces)
    safe = np.where(sign == 0, 1.0, tau)
    duals = np.where(sign[:, None] == 0, perp, perp / safe[:, None])
    return duals, sign


def contact_forces(contacts: list[Contact], modes: tuple[Mode, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Generators (forces (k, 2), points (k, 2)) of the contact wrenches allowed by the modes:
    ST its whole cone (both edges), SL the edge n - mu t, SR n + mu t, BR nothing."""
    if len(modes) != len(contacts):
        raise ValueError(f"{len(modes)} modes given for {len(contacts)} contacts")
    forces, points = [], []
    for c, m in zip(contacts, modes):
        plus, minus = c.friction_edges()
        m = Mode(m)
        chosen = {Mode.ST: (plus, minus), Mode.SL: (minus,), Mode.SR: (plus,), Mode.BR: ()}[m]
        forces += list(chosen)
        points += [c.point] * len(chosen)
    return np.array(forces).reshape(-1, 2), np.array(points).reshape(-1, 2)


def hull_margin(duals: np.ndarray, sign: np.ndarray, target: np.ndarray, target_sign: int) -> float:
    """Signed margin of `target` in the sign-`target_sign` part of the signed convex hull.

    > 0 strictly inside, < 0 outside (minus the distance to the worst supporting line), in
    dual-plane units; -inf when no dual has the target's sign; +inf when that part is the plane.
    """
    same = duals[sign == target_sign]
    if len(same) == 0:
        return -np.inf
    opposite = duals[sign == -target_sign]
    at_inf = target_sign * duals[sign == 0]
    rec = np.concatenate([(same[:, None, :] - opposite[None, :, :]).reshape(-1, 2), at_inf])
    rec = rec[np.hypot(rec[:, 0], rec[:, 1]) > DUAL_TOL]
    ii, jj = np.triu_indices(len(same), 1)
    diffs = np.concatenate([same[jj] - same[ii], rec])
    cand = np.concatenate([np.eye(2), -np.eye(2), diffs, -diffs, rot90(diffs), -rot90(diffs)])
    length = np.hypot(cand[:, 0], cand[:, 1])
    cand = cand[length > DUAL_TOL] / length[length > DUAL_TOL, None]
    if len(rec):
        rec_unit = rec / np.hypot(rec[:, 0], rec[:, 1])[:, None]
        valid = np.all(cand @ rec_unit.T >= -DUAL_TOL, axis=1)
        cand = cand[valid]
    if len(cand) == 0:
        return np.inf
    support = np.min(cand @ same.T, axis=1)
    return float(np.min(cand @ np.asarray(target, dtype=float) - support))


def equilibrium_margin(forces: np.ndarray, points: np.ndarray, target_force: np.ndarray,
                       target_point: np.ndarray, origin: np.ndarray) -> float:
    """Force-dual margin of the target wrench (a force at a point) in the positive hull of the
    generator wrenches, dualised about `origin` (which must not lie on the target's line)."""
    target_dual, target_sign = force_duals(target_force, target_point, origin)
    if target_sign[0] == 0:
        raise ValueError("the force-dual origin lies on the target force's line; choose another")
    duals, sign = force_duals(forces, points, origin)
    return hull_margin(duals, sign, target_dual[0], int(target_sign[0]))


def gravity_origin(com: np.ndarray, scale: float) -> np.ndarray:
    """A dualisation origin one scene size to the left of the centre of mass, so that the
    negated gravity wrench has positive torque and a finite dual at (-1/scale, 0)."""
    return np.asarray(com, dtype=float) - np.array([scale, 0.0])


def stability_margin(contacts: list[Contact], modes: tuple[Mode, ...], com: np.ndarray,
                     weight: float = 1.0) -> float:
    """Force-dual margin of quasistatic equilibrium under the modes (> 0 stable)."""
    if not np.isfinite(weight) or weight <= 0:
        raise ValueError(f"weight must be finite and > 0, got {weight}")
    com = np.asarray(com, dtype=float)
    if com.shape != (2,) or not np.all(np.isfinite(com)):
        raise ValueError(f"centre of mass must be a finite 2-vector, got {com!r}")
    forces, points = contact_forces(contacts, modes)
    pts = np.array([c.point for c in contacts])
    scale = max(float(np.max(np.hypot(*(pts - com).T))), 1e-9)
    if len(forces) == 0:
        return -np.inf
    # normalise lengths so that dual coordinates are O(1)
    origin = gravity_origin(com, scale)
    return equilibrium_margin(forces, (points - origin) / scale, np.array([0.0, weight]),
                              (com - origin) / scale, np.zeros(2))
