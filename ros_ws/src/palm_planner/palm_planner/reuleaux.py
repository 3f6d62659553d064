"""Kinematic analysis by Reuleaux's method (palm paper, sections 2.2-2.3).

Every instantaneous planar motion of the object is a rotation about a velocity centre with a sign
(+1 CCW, -1 CW), a translation (a centre at infinity, given by its direction) or rest. Each
contact labels the plane with the rotation signs that do not violate it; a point labelled
consistently by every contact is a possible velocity centre, and each contact's mode can be read
off it (ST at the contact point, SL/SR on its normal line, BR elsewhere).

Exact representation: the label of a contact in a given mode is a conjunction of sign conditions
on linear functions of the twist xi = sign * (c_y, -c_x, 1) (or (u, 0)), i.e. open half-planes
and lines in the plane of centres. The region of centres of one sign for a tuple of modes is
therefore the relatively open convex set {c : P xi(c) > 0, Z xi(c) = 0}, kept as those rows.
Which regions are non-empty is decided on the arrangement of all the rows' lines: every face of
that arrangement (vertex, edge piece, cell) has constant labels, so one representative point per
face reads off every consistent mode tuple; translations are handled the same way on the circle
of directions.

A contact may belong to a moving body (the palm): its point velocity v at the contact is given and
the object's contact point velocity is mu * w for the motion's free scale mu > 0. Then
ST: mu w = v; SL/SR: mu w = v + s d (s > 0, d = +t / -t), the cone of Fig. 4; BR:
(mu w - v) . n > 0, which holds for every w when the palm moves away (v . n < 0). At most one
contact may move, so that the motion's scale is free to match it. The palm's own rotation rate
does not enter: instantaneously only its material point velocity at the contact matters.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from .contact import MODES, Contact, Mode

#: sign tolerance on unit twists against unit rows (geometry normalised to unit size)
SIGN_TOL = 1e-9
#: speeds below this are zero; a palm velocity within this angle (rad) of the tangent is tangent
SPEED_TOL = 1e-12
#: arrangement vertices farther than this (in units of the contacts' spread) count as parallel
FAR = 1e6


@dataclass(frozen=True, eq=False)
class CentreRegion:
    """The velocity centres of one kind that realise one tuple of contact modes, exactly.

    kind: "rotation" (sign +1 CCW / -1 CW), "translation" (sign 0, centres at infinity) or "rest".
    positive, zero: twist rows that are > 0, = 0 on the region (for rotations of sign s the twist
    of the centre c is s * (c_y, -c_x, 1), for translations (u, 0)).
    dim: 2 (open polygon), 1 (open segment/ray/line, or arc of directions), 0 (one centre or one
    direction). example: a centre (rotation), a unit direction (translation), empty (rest).
    """

    kind: str
    sign: int
    positive: np.ndarray
    zero: np.ndarray
    dim: int
    example: np.ndarray

    @classmethod
    def make(cls, kind: str, sign: int, positive: np.ndarray, zero: np.ndarray, dim: int,
             example: np.ndarray) -> "CentreRegion":
        """Same as the constructor, without the frozen dataclass's per-field object.__setattr__
        (an analysis builds about 40 regions; that was a fifth of its time)."""
        self = object.__new__(cls)
        self.__dict__.update(kind=kind, sign=sign, positive=positive, zero=zero, dim=dim, example=example)
        return self

    def twist(self, point: np.ndarray | None = None) -> np.ndarray:
        """Unit-rate twist of a centre (default: the example); zeros for rest."""
        if self.kind == "rest":
            return np.zeros(3)
        p = self.example if point is None else np.asarray(point, dtype=float)
        if self.kind == "translation":
            return np.array([p[0], p[1], 0.0]) / np.hypot(p[0], p[1])
        return self.sign * np.array([p[1], -p[0], 1.0])

    def contains(self, point: np.ndarray, tol: float = 1e-9) -> bool:
        """Whether a centre (rotation) or direction (translation) lies in the region."""
        xi = self.twist(point)
        xi = xi / max(np.linalg.norm(xi), 1e-300)
        pos = self.positive / np.linalg.norm(self.positive, axis=1, keepdims=True) if len(self.positive) else self.positive
        zer = self.zero / np.linalg.norm(self.zero, axis=1, keepdims=True) if len(self.zero) else self.zero
        return bool(np.all(pos @ xi > tol) and np.all(np.abs(zer @ xi) <= tol))


def _mode_rows(p: np.ndarray, n: np.ndarray, v: np.ndarray) -> list[tuple[list, list]]:
    """For one contact, per mode in MODES order: (rows > 0, rows = 0) on the object twist,
    each row (a_x, a_y, p x a) giving the contact point velocity along a."""
    px, py, nx, ny = float(p[0]), float(p[1]), float(n[0]), float(n[1])

    def row(ax: float, ay: float) -> tuple[float, float, float]:
        return (ax, ay, px * ay - py * ax)

    tx, ty = -ny, nx
    speed = math.hypot(v[0], v[1])
    moving = speed > SPEED_TOL
    vx, vy = (float(v[0]) / speed, float(v[1]) / speed) if moving else (0.0, 0.0)
    away = moving and vx * nx + vy * ny < -SIGN_TOL
    out = [([row(vx, vy)], [row(-vy, vx)]) if moving else ([], [row(nx, ny), row(tx, ty)])]  # ST
    for sgn_d in (1.0, -1.0):  # SL: d = t, SR: d = -t
        dx, dy = sgn_d * tx, sgn_d * ty
        c = vx * dy - vy * dx
        if abs(c) <= SIGN_TOL:  # palm at rest or moving along the tangent
            out.append(([row(dx, dy)], [row(nx, ny)]) if vx * dx + vy * dy >= 0.0 else ([], [row(nx, ny)]))
        else:
            s = 1.0 if c > 0 else -1.0
            # cross(v, w) > 0 and cross(w, d) > 0 (times s): w.R90(v) > 0, -w.R90(d) > 0
            out.append(([row(-s * vy, s * vx), row(s * dy, -s * dx)], []))
    out.append(([], []) if away else ([row(nx, ny)], []))  # BR
    return out


def rest_mode(contact: Contact, velocity: np.ndarray) -> Mode | None:
    """Mode of a contact when the object is at rest and the other body moves with `velocity`;
    None if that velocity pushes into the object (rest is then impossible)."""
    rx, ry = -float(velocity[0]), -float(velocity[1])
    speed = math.hypot(rx, ry)
    if speed <= SPEED_TOL:
        return Mode.ST
    nx, ny = contact.normal.tolist()
    rn, rt = (rx * nx + ry * ny) / speed, (ry * nx - rx * ny) / speed
    if rn > SIGN_TOL:
        return Mode.BR
    if rn < -SIGN_TOL:
        return None
    return Mode.SL if rt > 0 else Mode.SR


def tuple_rows(points: np.ndarray, normals: np.ndarray, modes: tuple[Mode, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Exact label of one mode tuple of fixed contacts: its (positive (k, 3), zero (l, 3)) rows."""
    pos: list = []
    zer: list = []
    for p, nrm, m in zip(points, normals, modes):
        rows = _mode_rows(p, nrm, (0.0, 0.0))[MODES.index(m)]
        pos += rows[0]
        zer += rows[1]
    return np.array(pos, dtype=float).reshape(-1, 3), np.array(zer, dtype=float).reshape(-1, 3)


@functools.lru_cache(maxsize=64)
def _pairs(m: int) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs i < j of m items (cached: the arrangement asks for the same few sizes)."""
    return np.triu_indices(m, 1)


def _arrangement_points(lines: np.ndarray, extra: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One point on every face of the arrangement of the rows' centre lines, with face dims.

    `lines`: twist rows whose zero sets are arrangement lines; `extra`: points that split lines
    (the contact points, where a row that only matters on another row's line changes sign).
    The arrays are tiny (about 7 lines), so the per-line bookkeeping is plain Python.
    """
    a = lines[:, 1::-1] * np.array([-1.0, 1.0])
    norm = np.hypot(a[:, 0], a[:, 1])
    a, b = a / norm[:, None], lines[:, 2] / norm
    flip = np.where((a[:, 0] < -1e-12) | ((np.abs(a[:, 0]) <= 1e-12) & (a[:, 1] < 0)), -1.0, 1.0)
    a, b = a * flip[:, None], b * flip
    seen: dict[tuple, int] = {}
    for q, key in enumerate(map(tuple, np.round(np.column_stack([a, b]), 9).tolist())):
        seen.setdefault(key, q)
    if len(seen) < len(a):
        first = sorted(seen.values())
        a, b = a[first], b[first]
    m = len(a)
    i, j = _pairs(m)
    det = a[i, 0] * a[j, 1] - a[i, 1] * a[j, 0]
    ok = np.abs(det) > 1e-9
    i, j, det = i[ok], j[ok], det[ok]
    verts = np.column_stack([(-b[i] * a[j, 1] + b[j] * a[i, 1]) / det,
                             (-a[i, 0] * b[j] + a[j, 0] * b[i]) / det])
    verts = np.concatenate([verts[np.hypot(verts[:, 0], verts[:, 1]) < FAR], extra])
    base, d = -b[:, None] * a, a[:, ::-1] * np.array([-1.0, 1.0])
    # each line's vertices by their parameter along it (merged when equal to 1e-12); edge pieces
    # beyond both ends and between consecutive vertices; a line without vertices: one point
    on = (np.abs(verts @ a.T + b) < 1e-9).T.tolist()
    along = np.round(verts @ d.T, 12).T.tolist()
    params: list[float] = []
    edge_line: list[int] = []
    for k in range(m):
        s = sorted({x for x, o in zip(along[k], on[k]) if o})
        if s:
            span = max(1.0, s[-1] - s[0])
            s = [s[0] - span] + [0.5 * (p + q) for p, q in zip(s, s[1:])] + [s[-1] + span]
        else:
            s = [0.0]
        params += s
        edge_line += [k] * len(s)
    params = np.array(params)
    edge_line = np.array(edge_line)
    edges = base[edge_line] + params[:, None] * d[edge_line]
    dist = np.abs(edges @ a.T + b)
    dist[np.arange(len(edges)), edge_line] = np.inf
    eps = 0.5 * np.min(dist, axis=1)
    off = np.where(np.isfinite(eps), eps, 1.0)[:, None] * a[edge_line]
    points = np.concatenate([edges + off, edges - off, edges, verts])
    dims = np.repeat(np.array([2, 1, 0]), [2 * len(edges), len(edges), len(verts)])
    return points, dims


def _circle_directions(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One direction on every face (arc or boundary direction) of the translation circle."""
    rows = rows[np.hypot(rows[:, 0], rows[:, 1]) > 1e-12]
    ang = np.arctan2(rows[:, 0], -rows[:, 1])
    ang = np.unique(np.round(np.mod(np.concatenate([ang, ang + np.pi]), 2 * np.pi), 12))
    if len(ang) == 0:
        ang = np.zeros(1)
    all_ang = np.concatenate([0.5 * (ang + np.append(ang[1:], ang[0] + 2 * np.pi)), ang])
    dims = np.repeat(np.array([1, 0]), [len(ang), len(ang)])
    return np.column_stack([np.cos(all_ang), np.sin(all_ang)]), dims


def label_regions(contacts: list[Contact], velocities: np.ndarray) -> list[tuple[tuple[Mode, ...], CentreRegion]]:
    """All non-empty (mode tuple, centre region) pairs, including rest, by Reuleaux's method.

    `velocities` (n, 2): the other body's point velocity at each contact (zero for fixed ones;
    at most one non-zero). The sign test of every candidate centre against every (contact,
    mode) label is two matrix products; a region's rows are shared (read-only) by all regions
    of its mode tuple.
    """
    n = len(contacts)
    if n == 0:
        raise ValueError("the object needs at least one contact")
    velocities = np.asarray(velocities, dtype=float).reshape(n, 2)
    if np.count_nonzero(np.hypot(velocities[:, 0], velocities[:, 1]) > SPEED_TOL) > 1:
        raise ValueError("at most one contact (the palm) may move")
    points = np.array([c.point for c in contacts])
    origin = points.mean(axis=0)
    scale = float(np.max(np.hypot(*(points - origin).T)))
    scale = scale if scale > 1e-12 else 1.0
    local = (points - origin) / scale
    # one table of distinct unit rows (geometry normalised); each (contact, mode) refers to it
    table: dict[tuple, int] = {}
    raw: list[tuple] = []
    index: list[list[tuple[list[int], list[int]]]] = []
    line_ids: set[int] = set()
    for p, nrm, v in zip(local.tolist(), (c.normal for c in contacts), velocities.tolist()):
        per_mode = []
        for pos, zer in _mode_rows(p, nrm, v):
            ids = []
            for r in pos + zer:
                key = (round(r[0], 12), round(r[1], 12), round(r[2], 12))
                if key not in table:
                    table[key] = len(raw)
                    raw.append(r)
                ids.append(table[key])
            per_mode.append((ids[:len(pos)], ids[len(pos):]))
            # a positive row only matters on a zero row's line when it has one (there it splits
            # the line at the contact point, an explicit vertex), else its line is a boundary
            line_ids.update(ids[len(pos):] if zer else ids)
        index.append(per_mode)
    rows = np.array(raw)
    unit = rows / np.linalg.norm(rows, axis=1, keepdims=True)
    # the same rows in world coordinates: p = origin + scale p'
    world = rows @ np.array([[1.0, 0.0, -origin[1]], [0.0, 1.0, origin[0]], [0.0, 0.0, scale]])

    centres, cdims = _arrangement_points(unit[sorted(line_ids)], local)
    dirs, ddims = _circle_directions(unit)
    nc = len(centres)
    xi_c = np.column_stack([centres[:, 1], -centres[:, 0], np.ones(nc)])
    xi_c /= np.linalg.norm(xi_c, axis=1, keepdims=True)
    xi = np.concatenate([xi_c, -xi_c, np.column_stack([dirs, np.zeros(len(dirs))])])
    kind = np.repeat(np.array([1, -1, 0]), [nc, nc, len(dirs)])
    dim = np.concatenate([cdims, cdims, ddims])
    world_centres = origin + scale * centres
    where = np.concatenate([world_centres, world_centres, dirs])
    order = np.argsort(-dim, kind="stable")
    xi, kind, dim, where = xi[order], kind[order], dim[order], where[order]
    vals = xi @ unit.T
    # ok[c, 4 j + m]: candidate c satisfies contact j's label in mode m (counts of rows met)
    which = [(w, 4 * j + m, r) for j, per_mode in enumerate(index) for m, label in enumerate(per_mode)
             for w in (0, 1) for r in label[w]]
    need = np.zeros((2, len(raw), 4 * n))
    if which:
        need[tuple(np.array(which).T[[0, 2, 1]])] = 1.0
    met = ((vals > SIGN_TOL).astype(float) @ need[0] == need[0].sum(axis=0)) & \
        ((np.abs(vals) <= SIGN_TOL).astype(float) @ need[1] == need[1].sum(axis=0))
    met = met.reshape(len(xi), n, 4)
    cand = np.arange(len(xi))
    code = np.zeros(len(xi), dtype=np.int64)
    for j in range(n):  # expand to every mode tuple each candidate satisfies (ascending candidates)
        hit, m = np.nonzero(met[cand, j])
        cand, code = cand[hit], code[hit] + m * 4 ** j
    key = code * 3 + (kind[cand] + 1)
    _, first = np.unique(key, return_index=True)  # the first (lowest-dimension-last) candidate per key
    first = first[np.lexsort((key[first], cand[first]))]
    cands = cand[first]
    tuples: dict[int, tuple] = {}
    out = []
    for c, cd, k, d, example in zip(cands.tolist(), code[first].tolist(), kind[cands].tolist(),
                                    dim[cands].tolist(), where[cands]):
        found = tuples.get(cd)
        if found is None:
            mode_idx = [(cd >> (2 * j)) & 3 for j in range(n)]
            pos = world.take([i for j, m in enumerate(mode_idx) for i in index[j][m][0]], axis=0)
            zer = world.take([i for j, m in enumerate(mode_idx) for i in index[j][m][1]], axis=0)
            pos.flags.writeable = zer.flags.writeable = False
            found = tuples[cd] = (tuple(MODES[m] for m in mode_idx), pos, zer)
        out.append((found[0], CentreRegion.make("translation" if k == 0 else "rotation", k, found[1],
                                                found[2], d, example)))
    rest = [rest_mode(c, v) for c, v in zip(contacts, velocities)]
    if all(m is not None for m in rest):
        out.append((tuple(rest), CentreRegion.make("rest", 0, np.zeros((0, 3)), np.zeros((0, 3)), 0, np.zeros(0))))
    return out
