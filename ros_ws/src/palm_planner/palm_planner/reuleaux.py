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

from .contact import MODES, Contact, Mode, cross3, index_pairs

#: sign tolerance on unit twists against unit rows (geometry normalised to unit size): above
#: rounding (1e-15) and below the features of a box 1e-9 rad from flat or upright (1e-10)
SIGN_TOL = 1e-12
#: speeds below this are zero; a palm velocity within this angle (rad) of the tangent is tangent
SPEED_TOL = 1e-12
# small constant arrays of the arrangement and candidate assembly
_DIMS3 = np.array([2, 1, 0])
_FLIP_X, _SWAP = np.array([1.0, -1.0, 0.0]), np.array([1, 0, 2])
_EX, _EY, _EZ = (
    np.array([[1.0, 0.0, 0.0]]),
    np.array([[0.0, 1.0, 0.0]]),
    np.array([[0.0, 0.0, 1.0]]),
)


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
    def make(
        cls,
        kind: str,
        sign: int,
        positive: np.ndarray,
        zero: np.ndarray,
        dim: int,
        example: np.ndarray,
    ) -> "CentreRegion":
        """Same as the constructor, without the frozen dataclass's per-field object.__setattr__
        (an analysis builds about 40 regions, and those setattr calls would be a fifth of its
        time)."""
        self = object.__new__(cls)
        self.__dict__.update(
            kind=kind, sign=sign, positive=positive, zero=zero, dim=dim, example=example
        )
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
        pos = (
            self.positive / np.linalg.norm(self.positive, axis=1, keepdims=True)
            if len(self.positive)
            else self.positive
        )
        zer = (
            self.zero / np.linalg.norm(self.zero, axis=1, keepdims=True)
            if len(self.zero)
            else self.zero
        )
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
            out.append(
                ([row(dx, dy)], [row(nx, ny)]) if vx * dx + vy * dy >= 0.0 else ([], [row(nx, ny)])
            )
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


def tuple_rows(
    points: np.ndarray, normals: np.ndarray, modes: tuple[Mode, ...]
) -> tuple[np.ndarray, np.ndarray]:
    """Exact label of one mode tuple of fixed contacts: its (positive (k, 3), zero (l, 3)) rows."""
    pos: list = []
    zer: list = []
    for p, nrm, m in zip(points, normals, modes):
        rows = _mode_rows(p, nrm, (0.0, 0.0))[MODES.index(m)]
        pos += rows[0]
        zer += rows[1]
    return np.array(pos, dtype=float).reshape(-1, 3), np.array(zer, dtype=float).reshape(-1, 3)


def _sphere_points(
    circles: np.ndarray, through: np.ndarray, boundary: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """One unit twist on every face (cell, arc, vertex) of the arrangement of great circles on the
    sphere of twists, with the face dims.

    `circles`: unit rows whose zero sets bound faces; the equator (omega = 0: the translations,
    centres at infinity) is added, so rotations about far centres and translations are one
    arrangement and no centre is too far to be found (a box 1e-9 rad from flat has centres 1e9
    sizes away). `through`: unit twists of the rotations about the contacts, where every row of
    a contact vanishes (a pair of circles through one contact meets there: taken as is, not from
    their cross product, which is ill-conditioned for nearly equal circles). `boundary`: the
    other rows, whose zero sets split the equator too (a translation's label changes there).
    The arrays are tiny (about 8 circles).
    """
    circles = np.concatenate([circles, _EZ])
    m = len(circles)
    i, j = index_pairs(m)
    at_contact = np.abs(circles @ through.T) <= SIGN_TOL
    apart = ~(at_contact.take(i, axis=0) & at_contact.take(j, axis=0)).any(axis=1)
    i, j = i[apart], j[apart]
    meet = cross3(circles.take(i, axis=0), circles.take(j, axis=0))
    verts = np.concatenate([meet, boundary.take(_SWAP, axis=1) * _FLIP_X, through])
    norm = np.sqrt((verts * verts).sum(axis=1))
    keep = norm > 1e-12
    verts = verts[keep] / norm[keep, None]
    verts = np.concatenate([verts, -verts])
    # incidence: numerically on a circle, or on both circles that made it (by construction)
    on = np.abs(verts @ circles.T) <= SIGN_TOL
    made = np.zeros((len(keep), m), bool)
    made[np.arange(len(i)), i] = made[np.arange(len(i)), j] = True
    made[len(i) + len(boundary) :, :] = at_contact.T
    made = made[keep]
    on |= np.concatenate([made, made])
    # an orthonormal basis (e1, e2) of each circle's plane; the equator's is (x, y)
    e1 = cross3(circles, np.where(np.abs(circles[:, :1]) < 0.9, _EX, _EY))
    e1[-1] = _EX[0]
    e1 /= np.sqrt((e1 * e1).sum(axis=1, keepdims=True))
    e2 = cross3(circles, e1)
    # per circle its vertices' angles, sorted, equal ones (to 1e-12) once; an arc's midpoint
    # between each and the next (the last one's next is the first, a turn later)
    ang = np.where(on.T, np.arctan2(verts @ e2.T, verts @ e1.T).round(12).T, np.inf)
    ang.sort(axis=1)
    distinct = np.isfinite(ang)
    distinct[:, 1:] &= ang[:, 1:] > ang[:, :-1]
    ks_a, col = distinct.nonzero()
    vals = ang[ks_a, col]
    last = np.ones(len(ks_a), bool)
    last[:-1] = ks_a[1:] != ks_a[:-1]
    first = np.flatnonzero(np.concatenate([[True], last[:-1]]))
    nxt = np.arange(1, len(vals) + 1)
    nxt[last] = first
    mids_a = 0.5 * (vals + vals.take(nxt % max(len(vals), 1)) + np.where(last, 2 * math.pi, 0.0))
    bare = np.flatnonzero(~distinct.any(axis=1))  # a circle no other meets: one point on it
    if len(bare):
        ks_a, mids_a = np.concatenate([ks_a, bare]), np.concatenate([mids_a, np.zeros(len(bare))])
    edges = np.cos(mids_a)[:, None] * e1.take(ks_a, axis=0) + np.sin(mids_a)[:, None] * e2.take(
        ks_a, axis=0
    )
    dist = np.abs(edges @ circles.T)
    dist[np.arange(len(edges)), ks_a] = np.inf
    eps = 0.5 * dist.min(axis=1)
    off = np.where(eps < np.inf, eps, 0.5)[:, None] * circles.take(ks_a, axis=0)
    cells = np.concatenate([edges + off, edges - off])
    cells /= np.sqrt((cells * cells).sum(axis=1, keepdims=True))
    points = np.concatenate([cells, edges, verts])
    return points, np.repeat(_DIMS3, [len(cells), len(edges), len(verts)])


def label_regions(
    contacts: list[Contact], velocities: np.ndarray
) -> list[tuple[tuple[Mode, ...], CentreRegion]]:
    """All non-empty (mode tuple, centre region) pairs, including rest, by Reuleaux's method.

    `velocities` (n, 2): the other body's point velocity at each contact (zero for fixed ones;
    at most one non-zero). The sign test of every candidate centre against every (contact,
    mode) label is one matrix product; a region's rows are shared (read-only) by all regions
    of its mode tuple. Small arrays: the cost is the number of numpy calls, kept low.
    """
    n = len(contacts)
    if n == 0:
        raise ValueError("the object needs at least one contact")
    vel = np.asarray(velocities, dtype=float).reshape(n, 2).tolist()
    if sum(math.hypot(x, y) > SPEED_TOL for x, y in vel) > 1:
        raise ValueError("at most one contact (the palm) may move")
    pts = [c.point.tolist() for c in contacts]
    ox, oy = sum(p[0] for p in pts) / n, sum(p[1] for p in pts) / n
    scale = max(math.hypot(x - ox, y - oy) for x, y in pts)
    scale = scale if scale > 1e-12 else 1.0
    local = [((x - ox) / scale, (y - oy) / scale) for x, y in pts]
    # one table of distinct rows (geometry normalised, equal when equal to 12 decimals); each
    # (contact, mode) refers to it. Most repeats are exact (a contact's normal row in several
    # modes), so rounding is done once per exact row.
    table: dict[tuple, int] = {}
    exact: dict[tuple, int] = {}
    raw: list[tuple] = []
    index: list[list[tuple[list[int], list[int]]]] = []
    line_ids: set[int] = set()
    for p, c, v in zip(local, contacts, vel):
        per_mode = []
        for pos, zer in _mode_rows(p, c.normal.tolist(), v):
            ids = []
            for r in pos + zer:
                q = exact.get(r)
                if q is None:
                    key = (round(r[0], 12), round(r[1], 12), round(r[2], 12))
                    q = table.get(key)
                    if q is None:
                        q = table[key] = len(raw)
                        raw.append(r)
                    exact[r] = q
                ids.append(q)
            per_mode.append((ids[: len(pos)], ids[len(pos) :]))
            # a positive row only matters on a zero row's line when it has one (there it splits
            # the line at the contact point, an explicit vertex), else its line is a boundary
            line_ids.update(ids[len(pos) :] if zer else ids)
        index.append(per_mode)
    rows = np.array(raw)
    unit = rows / np.sqrt((rows * rows).sum(axis=1, keepdims=True))
    # one key per line of centres (a row and its negation are one line): the unit row, signed
    # so that its first non-zero entry is positive, to 9 decimals
    lead = np.take_along_axis(unit, (np.abs(unit) > 1e-12).argmax(axis=1)[:, None], axis=1)
    line_of = list(map(tuple, (unit * np.where(lead < 0, -1.0, 1.0)).round(9).tolist()))
    # the same rows in world coordinates: p = origin + scale p'
    world = rows @ np.array([[1.0, 0.0, -oy], [0.0, 1.0, ox], [0.0, 0.0, scale]])

    through = np.array([(y, -x, 1.0) for x, y in local])
    through /= np.sqrt((through * through).sum(axis=1, keepdims=True))
    lines = sorted(line_ids)
    others = sorted(set(range(len(raw))) - line_ids)
    xi, dim = _sphere_points(unit.take(lines, axis=0), through, unit.take(others, axis=0))
    order = (-dim).argsort(kind="stable")  # higher-dimensional faces first: generic examples
    xi, dim = xi.take(order, axis=0), dim.take(order)
    kind = (xi[:, 2] > SIGN_TOL).astype(int) - (xi[:, 2] < -SIGN_TOL)
    vals = xi @ unit.T
    # met[c, j, m]: candidate c satisfies contact j's label in mode m (all its rows' signs)
    which = [
        (w * len(raw) + r, 4 * j + m)
        for j, per_mode in enumerate(index)
        for m, label in enumerate(per_mode)
        for w in (0, 1)
        for r in label[w]
    ]
    need = np.zeros((2 * len(raw), 4 * n))
    need[tuple(np.array(which).T)] = 1.0
    signs = np.concatenate([vals > SIGN_TOL, np.abs(vals) <= SIGN_TOL], axis=1).astype(float)
    met = (signs @ need == need.sum(axis=0)).reshape(len(xi), n, 4)
    cand = np.arange(len(xi))
    code = np.zeros(len(xi), dtype=np.int64)
    for j in range(n):  # expand to every mode tuple each candidate satisfies (candidates ascending)
        hit, m = met[cand, j].nonzero()
        cand, code = cand.take(hit), code.take(hit) + m * 4**j
    # per (mode tuple, kind) its first candidate, in candidate order (ties: by mode code)
    key = code * 3 + kind.take(cand) + 1
    by_key = key.argsort(kind="stable")
    sorted_keys = key.take(by_key)
    head = np.ones(len(key), bool)
    head[1:] = sorted_keys[1:] != sorted_keys[:-1]
    first = by_key[head]
    first = first.take(np.lexsort((key.take(first), cand.take(first))))
    cands = cand.take(first)
    codes = code.take(first).tolist()
    # examples: a rotation's centre (in world coordinates), a translation's unit direction
    chosen, rot = xi.take(cands, axis=0), kind.take(cands) != 0
    om = np.where(rot, chosen[:, 2], 1.0)[:, None]
    centres = np.concatenate([-chosen[:, 1:2] / om, chosen[:, :1] / om], axis=1) * scale + np.array(
        [ox, oy]
    )
    dirs = chosen[:, :2] / np.maximum(
        np.sqrt((chosen[:, :2] ** 2).sum(axis=1, keepdims=True)), 1e-300
    )
    where = np.where(rot[:, None], centres, dirs)
    # every distinct tuple's rows, gathered in one go (read-only, shared by its regions)
    tuples: dict[int, tuple] = {}
    ids: list[int] = []
    for cd in dict.fromkeys(codes):
        modes, mode_idx = _decode(cd, n)
        start = len(ids)
        for j, m in mode_idx:
            ids += index[j][m][0]
        middle = len(ids)
        for j, m in mode_idx:
            ids += index[j][m][1]
        # a region's dim is at most what its zero rows leave (distinct lines; a translation
        # with any zero row is one direction): a candidate within the tolerance of a line it is
        # not on must not make a single centre look like a set
        lines = len({line_of[q] for q in ids[middle:]})
        tuples[cd] = (modes, start, middle, len(ids), (2 - min(lines, 2), 0 if lines else 1))
    gathered = world.take(np.array(ids, dtype=np.intp), axis=0)
    gathered.flags.writeable = False
    out = []
    for cd, k, d, example in zip(codes, kind.take(cands).tolist(), dim.take(cands).tolist(), where):
        modes, s0, s1, s2, cap = tuples[cd]
        out.append(
            (
                modes,
                CentreRegion.make(
                    "translation" if k == 0 else "rotation",
                    k,
                    gathered[s0:s1],
                    gathered[s1:s2],
                    min(d, cap[k == 0]),
                    example,
                ),
            )
        )
    rest = [rest_mode(c, v) for c, v in zip(contacts, vel)]
    if all(m is not None for m in rest):
        out.append(
            (
                tuple(rest),
                CentreRegion.make("rest", 0, np.zeros((0, 3)), np.zeros((0, 3)), 0, np.zeros(0)),
            )
        )
    return out


@functools.lru_cache(maxsize=4096)
def _decode(code: int, n: int) -> tuple[tuple[Mode, ...], tuple[tuple[int, int], ...]]:
    """Mode tuple of a base-4 code (contact j's mode index is digit j), and (j, mode index)
    pairs."""
    idx = tuple((j, (code >> (2 * j)) & 3) for j in range(n))
    return tuple(MODES[m] for _, m in idx), idx
