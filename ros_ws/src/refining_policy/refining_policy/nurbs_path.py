"""A smooth path to the goal region as a NURBS, pulled clear of grown obstacles (paper, II.A).

The first path joins the robot (leaving along its heading) to the goal with no intermediate
control points. While the sampled curve crosses a grown obstacle, a control point is inserted
greedily at the first collision, pushed away from the obstacle; if the curve still collides
there, that point is pushed further and its weight raised (a NURBS weight pulls the curve toward
its point). Where the curvature exceeds 1 / min_turn_radius the nearest control point's weight
is lowered, which flattens the curve there. Greedy, so not complete: failure is reported.

The start heading is a preference (the lead point may be faired away), not a constraint: the
robot turns on the spot, as the paper's RMP base can.

The curve is evaluated with scipy's BSpline on homogeneous coordinates (w P, w), which is an
exact NURBS and vectorised: the whole curve and its derivatives cost one call per iteration,
where geomdl evaluates point by point in Python. geomdl serves as the independent oracle in tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import BSpline
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from refining_policy.occupancy import OccupancyGrid


@dataclass(frozen=True)
class PathParams:
    """Planner settings (metres)."""

    degree: int = 3
    min_turn_radius: float = 0.4
    max_iterations: int = 40
    push_margin: float = 0.10
    min_weight: float = 0.2
    #: greedy repair iterations of the direct curve before the lines-and-arcs fallback is tried
    #: (236 of the benchmark's 300 layouts need at most 4; up to 36 more bought 16 more, at
    #: 0.4 ms each)
    fallback_after: int = 4


@dataclass
class Nurbs:
    """A clamped NURBS curve in the plane with a uniform knot vector."""

    control: np.ndarray
    weights: np.ndarray
    degree: int = 3
    #: explicit clamped knots (the lines-and-arcs fallback); None: uniform
    knot_vector: np.ndarray | None = None

    @property
    def order(self) -> int:
        return min(self.degree, len(self.control) - 1)

    def knots(self) -> np.ndarray:
        if self.knot_vector is not None:
            return self.knot_vector
        n, k = len(self.control), self.order
        inner = np.linspace(0.0, 1.0, n - k + 1)
        return np.concatenate([np.zeros(k), inner, np.ones(k)])

    def greville(self) -> np.ndarray:
        """Parameter at which each control point has most influence (knot averages)."""
        t, k = self.knots(), self.order
        total = np.concatenate([[0.0], np.cumsum(t)])
        i = np.arange(len(self.control))
        return (total[i + k + 1] - total[i + 1]) / k

    def evaluate(self, u: np.ndarray, derivatives: int = 0) -> list[np.ndarray]:
        """Points and up to two derivatives d^i C / du^i at parameters u."""
        hom = np.column_stack([self.control * self.weights[:, None], self.weights])
        spline = BSpline(self.knots(), hom, self.order)
        a = [
            spline(u, nu=i) if i <= self.order else np.zeros((len(u), 3))
            for i in range(derivatives + 1)
        ]
        w = [x[:, 2:3] for x in a]
        c = [a[0][:, :2] / w[0]]
        if derivatives >= 1:
            c.append((a[1][:, :2] - w[1] * c[0]) / w[0])
        if derivatives >= 2:
            c.append((a[2][:, :2] - 2 * w[1] * c[1] - w[2] * c[0]) / w[0])
        return c

    def curvature(self, u: np.ndarray) -> np.ndarray:
        _, d1, d2 = self.evaluate(u, 2)
        speed = np.linalg.norm(d1, axis=1)
        cross = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
        return np.where(speed > 1e-9, cross / np.maximum(speed, 1e-9) ** 3, np.inf)


@dataclass
class PlannedPath:
    """The outcome of one planning cycle, in the frame of the grid (the robot's)."""

    curve: Nurbs
    points: np.ndarray
    ok: bool
    reason: str
    iterations: int
    min_radius: float
    min_clearance: float
    collision_free: bool
    inserted: list[int] = field(default_factory=list)

    def yaws(self) -> np.ndarray:
        d = np.diff(self.points, axis=0)
        yaw = np.arctan2(d[:, 1], d[:, 0])
        return np.append(yaw, yaw[-1]) if len(yaw) else np.zeros(len(self.points))


def _samples(curve: Nurbs, spacing: float) -> np.ndarray:
    length = np.linalg.norm(np.diff(curve.control, axis=0), axis=1).sum()
    return np.linspace(0.0, 1.0, max(16, int(math.ceil(length / spacing)) + 1))


def _curvature(curve: Nurbs, u: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Per sample: the larger of the analytic curvature and the discrete turning rate.

    The analytic value is exact where the curve is regular; the turning rate between samples also
    catches cusps (the curve reversing where its derivative vanishes), which the formula misses.
    """
    d = np.diff(points, axis=0)
    seg = np.linalg.norm(d, axis=1)
    heading = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs((np.diff(heading) + math.pi) % (2 * math.pi) - math.pi)
    discrete = np.zeros(len(points))
    discrete[1:-1] = turn / np.maximum(0.5 * (seg[1:] + seg[:-1]), 1e-9)
    return np.maximum(curve.curvature(u), discrete)


def _judged_blocked(grid: OccupancyGrid, points: np.ndarray) -> np.ndarray:
    """Blocked samples, except a run at the start while it moves away from the obstacles: a robot
    inside a grown margin is leaving it (but a curve that goes on through the obstacle is not)."""
    blocked = grid.blocked(points)
    start_run = _first_run(blocked)
    if start_run is not None and start_run[0] == 0:
        clearance = grid.clearance_at(points[: start_run[1] + 1])
        closing = clearance < np.maximum.accumulate(clearance) - grid.spec.resolution
        leaving = start_run[1] + 1 if not closing.any() else int(np.argmax(closing))
        blocked[:leaving] = False
    return blocked


def _first_run(mask: np.ndarray) -> tuple[int, int] | None:
    """First and last index of the first run of True values."""
    idx = np.flatnonzero(mask)
    if not len(idx):
        return None
    after = np.flatnonzero(~mask[idx[0] :])
    return int(idx[0]), int(idx[0] + after[0] - 1 if len(after) else len(mask) - 1)


def plan_path(
    grid: OccupancyGrid,
    start: tuple[float, float, float],
    goal: tuple[float, float],
    params: PathParams = PathParams(),
) -> PlannedPath:
    """Plan from start (x, y, yaw) to goal (x, y), both in the grid's frame.

    The paper's greedy repair of the direct curve comes first, for at most `fallback_after`
    iterations. When that gives no clear curve that keeps the turning radius (the greedy bumps
    and fairing do not always converge; an obstacle right in front of the start or a narrow gap
    defeats them), fallbacks are tried in order of cost and the first `ok` one is returned: the
    shortest route through the grid (`guide_route`, shortcut to line-of-sight corners) joined by
    arcs of the turning radius (`_arc_path`: the radius holds by construction, the clearance is
    checked as for any curve); then the greedy repair restarted from control points along that
    route. If none is ok, the best path found is returned (collision-free first), not ok, with
    its reason.
    """
    p0 = np.array(start[:2], float)
    p_goal = np.array(goal, float)
    lead = min(params.min_turn_radius, 0.4 * float(np.linalg.norm(p_goal - p0)))
    head = [p0, p0 + lead * np.array([math.cos(start[2]), math.sin(start[2])])]
    path = _repair(grid, np.array(head + [p_goal]), params, params.fallback_after)
    if path.ok or path.reason == "goal is inside a grown obstacle":
        return path
    tried = [path]
    route = guide_route(grid, p0, p_goal, params.push_margin)
    if route is not None:
        arcs = _arc_path(grid, route, params, path.iterations)
        if arcs is not None and arcs.ok:
            return arcs
        guided = _repair(
            grid, _resample(route, params.min_turn_radius), params, params.max_iterations
        )
        if guided.ok:
            return guided
        tried += [guided] + ([arcs] if arcs is not None else [])
    return max(
        tried,
        key=lambda p: (p.collision_free, p.min_radius >= params.min_turn_radius, p.min_clearance),
    )


#: the arcs' radius over the minimum: sampled arcs turn a little faster between samples than
#: their radius (the discrete turning rate of `_curvature`), and the check must not fail on that
ARC_RADIUS_FACTOR = 1.05


def _arc_path(
    grid: OccupancyGrid, corners: np.ndarray, params: PathParams, iterations: int
) -> PlannedPath | None:
    """The corners joined by straight lines and arcs of the turning radius, judged like any curve;
    None when two corners are too close for their arcs."""
    curve = lines_and_arcs(corners, ARC_RADIUS_FACTOR * params.min_turn_radius)
    if curve is None:
        return None
    u = _samples(curve, 0.5 * grid.spec.resolution)
    path = _result(curve, u, grid, False, "", iterations, [])
    path.ok = path.collision_free and path.min_radius >= params.min_turn_radius
    path.reason = (
        "clear (lines and arcs along the route)"
        if path.ok
        else (
            "lines and arcs along the route "
            + ("miss the turning radius" if path.collision_free else "cut into a grown obstacle")
        )
    )
    return path


def lines_and_arcs(corners: np.ndarray, radius: float) -> Nurbs | None:
    """Straight lines between the corners, each interior corner replaced by the arc of `radius`
    tangent to both of its lines, as one exact rational quadratic NURBS (an arc of angle a is a
    Bezier piece with the corner as middle point, weight cos(a / 2); knots doubled at the joints
    and spaced by length). Corners too close for their arcs are merged first (`_room_for_arcs`);
    None when that leaves a reversal."""
    pts = _room_for_arcs(np.asarray(corners, float), radius)
    if pts is None:
        return None
    seg, unit, turn, cut = _fillet_lengths(pts, radius)
    control, weights, lengths = [pts[0]], [1.0], []
    for k in range(len(seg)):
        a, b = pts[k] + cut[k] * unit[k], pts[k + 1] - cut[k + 1] * unit[k]
        if np.linalg.norm(b - a) > 1e-9:
            control += [0.5 * (a + b), b]
            weights += [1.0, 1.0]
            lengths.append(float(np.linalg.norm(b - a)))
        if k + 1 < len(seg) and turn[k] > 1e-9:
            control += [pts[k + 1], pts[k + 1] + cut[k + 1] * unit[k + 1]]
            weights += [math.cos(0.5 * turn[k]), 1.0]
            lengths.append(radius * float(turn[k]))
    ends = np.cumsum(lengths)[:-1] / sum(lengths)
    knots = np.concatenate([[0.0] * 3, np.repeat(ends, 2), [1.0] * 3])
    return Nurbs(np.array(control), np.array(weights), 2, knots)


def _fillet_lengths(
    pts: np.ndarray, radius: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per segment its length and direction; per interior corner its turn angle; per point the
    length of line its arc takes from each side (0 at the ends)."""
    d = np.diff(pts, axis=0)
    seg = np.linalg.norm(d, axis=1)
    unit = d / seg[:, None]
    turn = np.arccos(np.clip((unit[:-1] * unit[1:]).sum(axis=1), -1.0, 1.0))
    return (
        seg,
        unit,
        turn,
        np.concatenate([[0.0], radius * np.tan(0.5 * np.minimum(turn, 3.1)), [0.0]]),
    )


def _room_for_arcs(pts: np.ndarray, radius: float) -> np.ndarray | None:
    """The corners with room for every arc: while a segment is shorter than the lines its two
    arcs take, its corners are merged. Two interior corners become the meeting point of the
    lines before and after them (outside the turn, away from the obstacle a grid route bends
    round), or their midpoint when those lines do not meet ahead; a corner next to the start or
    the goal is dropped (the start heading is free). None at a reversal (turn near 180 deg)."""
    pts = pts[np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-6])]
    if len(pts) < 2:
        return None
    while True:
        seg, unit, turn, cut = _fillet_lengths(pts, radius)
        if (turn > math.pi - 1e-3).any():
            return None
        short = np.flatnonzero(cut[:-1] + cut[1:] > seg + 1e-9)
        if not len(short):
            return pts
        k = int(short[0])  # segment k joins points k and k + 1
        if k == 0 or k + 1 == len(pts) - 1:
            pts = np.delete(pts, 1 if k == 0 else k, axis=0)
            continue
        a, b = unit[k - 1], unit[k + 1]
        det = a[0] * b[1] - a[1] * b[0]
        meet = None
        if abs(det) > 1e-9:
            gap = pts[k + 1] - pts[k]
            s_a = (gap[0] * b[1] - gap[1] * b[0]) / det  # pts[k] + s_a a = pts[k + 1] - s_b b
            s_b = (gap[0] * a[1] - gap[1] * a[0]) / det
            if s_a >= 0 and -s_b >= 0:
                meet = pts[k] + s_a * a
        merged = meet if meet is not None else 0.5 * (pts[k] + pts[k + 1])
        pts = np.concatenate([pts[:k], merged[None], pts[k + 2 :]])
        pts = pts[np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-6])]
        if len(pts) < 2:
            return None


def _repair(
    grid: OccupancyGrid, control: np.ndarray, params: PathParams, budget: int | None = None
) -> PlannedPath:
    """The greedy repair loop from a first control polygon (see the module docstring), for at
    most `budget` iterations (default `max_iterations`)."""
    curve = Nurbs(np.array(control, float), np.ones(len(control)), params.degree)
    pushed: dict[int, np.ndarray] = {}  # index of an inserted point -> the way it was pushed
    spacing = 0.5 * grid.spec.resolution
    reason = "iteration limit reached"
    max_kappa = 1.0 / params.min_turn_radius
    clear: Nurbs | None = None  # the last collision-free curve, should the radius not be met
    for iteration in range(1, (params.max_iterations if budget is None else budget) + 1):
        u = _samples(curve, spacing)
        points = curve.evaluate(u)[0]
        blocked = _judged_blocked(grid, points)
        if blocked[-1]:
            reason = "goal is inside a grown obstacle"
            break
        run = _first_run(blocked)
        kappa = _curvature(curve, u, points) if run is None else None  # needed only when clear
        if kappa is not None and kappa.max() <= max_kappa:
            return _result(curve, u, grid, True, "clear", iteration, list(pushed))
        if kappa is not None:
            clear = Nurbs(curve.control.copy(), curve.weights.copy(), curve.degree)
        g = curve.greville()
        if run is not None:
            mid = (run[0] + run[1]) // 2
            near = [i for i in pushed if g[i - 1] <= u[mid] <= g[i + 1]]
            if near:
                # Still colliding beside points already inserted: push them further out.
                for i in near:
                    curve.control[i] += 2 * grid.spec.resolution * pushed[i]
                continue
            d1 = curve.evaluate(u[mid : mid + 1], 1)[1][0]
            normal = np.array([-d1[1], d1[0]]) / max(np.linalg.norm(d1), 1e-9)
            target, direction = _push_clear(grid, points[mid], normal, params.push_margin)
            if target is None:
                reason = "no free space beside the obstacle within reach of the path"
                break
            offset = target - points[mid]
            # A bump of three points over the run widened by a turning radius each side keeps
            # the detour smooth.
            step = np.linalg.norm(np.diff(points, axis=0), axis=1).mean()
            pad = int(params.min_turn_radius / max(step, 1e-9))
            ends = [max(run[0] - pad, 1), min(run[1] + pad, len(points) - 2)]
            bump = points[[ends[0], mid, ends[1]]] + offset
            at = min(max(int(np.searchsorted(g, u[mid])), 2), len(curve.control) - 1)
            # Bump ends crowding the neighbouring control points would make a kink: drop them.
            gap = 0.5 * params.min_turn_radius
            keep = [
                np.linalg.norm(bump[0] - curve.control[at - 1]) > gap,
                True,
                np.linalg.norm(bump[2] - curve.control[at]) > gap,
            ]
            bump = bump[keep]
            curve = Nurbs(
                np.insert(curve.control, at, bump, axis=0),
                np.insert(curve.weights, at, np.ones(len(bump))),
                params.degree,
            )
            pushed = {(i + len(bump) if i >= at else i): d for i, d in pushed.items()}
            pushed.update({at + j: direction for j in range(len(bump))})
        else:
            # Too sharp: move the interior control point nearest the peak toward its neighbours'
            # midpoint (fairing), or lower its weight when it is already there.
            worst = int(np.argmax(kappa))
            i = int(np.argmin(np.abs(g[1:-1] - u[worst]))) + 1
            mid_point = 0.5 * (curve.control[i - 1] + curve.control[i + 1])
            if np.linalg.norm(curve.control[i] - mid_point) > 1e-3:
                curve.control[i] += 0.5 * (mid_point - curve.control[i])
            elif curve.weights[i] > params.min_weight:
                curve.weights[i] = max(0.7 * curve.weights[i], params.min_weight)
            else:
                reason = f"cannot meet the minimum turning radius {params.min_turn_radius} m"
                break
    if clear is not None and reason != "goal is inside a grown obstacle":
        curve, reason = (
            clear,
            f"collision-free, but {reason} meeting the {params.min_turn_radius} m turning radius",
        )
    u = _samples(curve, spacing)
    return _result(curve, u, grid, False, reason, iteration, list(pushed))


def guide_route(
    grid: OccupancyGrid,
    start: np.ndarray,
    goal: np.ndarray,
    margin: float,
    pad: float = 1.5,
    grown_cost: float = 50.0,
    step: int = 2,
) -> np.ndarray | None:
    """Corners of the shortest 8-connected route from start to goal through the grid, or None.

    Obstacle cells are impassable; grown cells cost `grown_cost` times their length (a start
    inside a grown margin leaves it the shortest way); cells within `margin` of a grown margin
    cost up to twice their length, so the route keeps clear where it can. The search is limited
    to the box around start and goal widened by `pad`, on blocks of `step` x `step` cells (a
    block is an obstacle if any of its cells is, its clearance is theirs least: 4 times fewer
    nodes, the search was most of a fallback's cost). The route is then shortcut, on the grid's
    own cells, to the corners between which the straight line stays `margin` clear of the grown
    obstacles.
    """
    res, n = grid.spec.resolution, grid.spec.cells
    cells = np.floor((np.vstack([start, goal]) - grid.spec.origin) / res).astype(int)
    lo = np.clip(cells.min(axis=0) - int(pad / res), 0, n - 1)
    hi = np.clip(cells.max(axis=0) + int(pad / res), 0, n - 1) + 1
    if (cells < 0).any() or (cells >= n).any():
        return None
    extra = [(0, (-(hi[1] - lo[1])) % step), (0, (-(hi[0] - lo[0])) % step)]  # whole blocks
    clearance = np.pad(grid.clearance[lo[1] : hi[1], lo[0] : hi[0]], extra, mode="edge")
    occupied = np.pad(grid.occupied[lo[1] : hi[1], lo[0] : hi[0]], extra)
    rows, cols = clearance.shape[0] // step, clearance.shape[1] // step
    clearance = clearance.reshape(rows, step, cols, step).min(axis=(1, 3))
    passable = ~occupied.reshape(rows, step, cols, step).any(axis=(1, 3))
    res = res * step
    excess = np.clip((clearance - grid.grow_radius) / max(margin, 1e-9), 0.0, 1.0)
    weight = np.where(clearance <= grid.grow_radius, grown_cost, 2.0 - excess)
    index = np.arange(rows * cols).reshape(rows, cols)
    src, dst, cost = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r0, r1 = max(0, -dr), rows - max(0, dr)
        c0, c1 = max(0, -dc), cols - max(0, dc)
        a = (slice(r0, r1), slice(c0, c1))
        b = (slice(r0 + dr, r1 + dr), slice(c0 + dc, c1 + dc))
        ok = passable[a] & passable[b]
        if dr and dc:  # no diagonal squeeze between two obstacle cells touching at a corner
            ok &= passable[r0 + dr : r1 + dr, c0:c1] & passable[r0:r1, c0 + dc : c1 + dc]
        length = res * math.hypot(dr, dc)
        src.append(index[a][ok])
        dst.append(index[b][ok])
        cost.append(0.5 * length * (weight[a][ok] + weight[b][ok]))
    graph = csr_matrix(
        (np.concatenate(cost), (np.concatenate(src), np.concatenate(dst))),
        shape=(rows * cols, rows * cols),
    )
    block = (cells - lo) // step
    s_cell, g_cell = index[block[0, 1], block[0, 0]], index[block[1, 1], block[1, 0]]
    dist, pred = dijkstra(graph, directed=False, indices=s_cell, return_predecessors=True)
    if not np.isfinite(dist[g_cell]):
        return None
    route = [g_cell]
    while route[-1] != s_cell:
        route.append(pred[route[-1]])
    r, c = np.divmod(np.array(route[::-1]), cols)
    points = grid.spec.origin + lo * grid.spec.resolution + (np.column_stack([c, r]) + 0.5) * res
    points[0], points[-1] = start, goal
    return _shortcut(grid, points, margin)


def _shortcut(grid: OccupancyGrid, points: np.ndarray, margin: float) -> np.ndarray:
    """Keep only the corners between which the straight line stays `margin` clear of grown
    obstacles (or no worse than the route itself, where the route runs inside a margin).
    From each corner, the lines to every later point are sampled (2 cm apart) in one go."""
    needed = grid.grow_radius + margin
    clearance = grid.clearance_at(points)
    corners, i = [points[0]], 0
    while i < len(points) - 1:
        j = i + 1
        later = points[i + 2 :]
        if len(later):
            reach = later - points[i]
            k = max(2, int(np.linalg.norm(reach, axis=1).max() / 0.02) + 1)
            t = np.linspace(0.0, 1.0, k)[None, :, None]
            line_clear = grid.clearance_at(
                (points[i] + t * reach[:, None, :]).reshape(-1, 2)
            ).reshape(len(later), k)
            route_clear = np.minimum(needed, np.minimum.accumulate(clearance[i:])[2:])
            good = np.flatnonzero(line_clear.min(axis=1) >= route_clear)
            j = i + 2 + int(good[-1]) if len(good) else j
        corners.append(points[j])
        i = j
    return np.array(corners)


def _resample(polyline: np.ndarray, spacing: float) -> np.ndarray:
    """Points along a polyline at most `spacing` apart, its corners kept: a cubic B-spline with
    control points that dense stays within a few centimetres of the polyline."""
    out = [polyline[0]]
    for a, b in zip(polyline[:-1], polyline[1:]):
        k = max(1, int(math.ceil(np.linalg.norm(b - a) / spacing)))
        out.extend(a + (b - a) * t for t in np.linspace(0, 1, k + 1)[1:])
    return np.array(out)


def _push_clear(
    grid: OccupancyGrid, point: np.ndarray, normal: np.ndarray, margin: float
) -> tuple[np.ndarray | None, np.ndarray]:
    """The nearer of the two points, along +normal or -normal, clear of the grown obstacles."""
    needed = grid.grow_radius + margin
    step = grid.spec.resolution
    offsets = np.arange(1, int(grid.spec.size / step)) * step
    best: tuple[float, np.ndarray | None, np.ndarray] = (math.inf, None, normal)
    for direction in (normal, -normal):
        candidates = point + offsets[:, None] * direction
        free = np.flatnonzero(grid.clearance_at(candidates) > needed)
        if len(free) and offsets[free[0]] < best[0]:
            best = (offsets[free[0]], candidates[free[0]], direction)
    return best[1], best[2]


def _result(
    curve: Nurbs,
    u: np.ndarray,
    grid: OccupancyGrid,
    ok: bool,
    reason: str,
    iterations: int,
    inserted: list[int],
) -> PlannedPath:
    points = curve.evaluate(u)[0]
    kappa = _curvature(curve, u, points)
    min_radius = float(1.0 / kappa.max()) if kappa.max() > 0 else math.inf
    return PlannedPath(
        curve,
        points,
        ok,
        reason,
        iterations,
        min_radius,
        float(grid.clearance_at(points).min()),
        not _judged_blocked(grid, points).any(),
        sorted(inserted),
    )


def region_goal(
    grid: OccupancyGrid,
    robot: np.ndarray,
    target: np.ndarray,
    radius: float,
    step: float = math.radians(10.0),
) -> np.ndarray | None:
    """The free point on the circle of `radius` around `target` closest in angle to the robot."""
    robot, target = np.asarray(robot, float), np.asarray(target, float)
    if np.linalg.norm(robot - target) <= radius:
        return robot.copy()
    base = math.atan2(robot[1] - target[1], robot[0] - target[0])
    for k in range(int(math.pi / step) + 1):
        for sign in (1,) if k == 0 else (1, -1):
            a = base + sign * k * step
            p = target + radius * np.array([math.cos(a), math.sin(a)])
            if not grid.blocked(p[None])[0]:
                return p
    return None


def approach_path(
    grid: OccupancyGrid, via: np.ndarray, target: np.ndarray, params: PathParams = PathParams()
) -> PlannedPath | None:
    """The approach region's path in the robot frame (robot at the origin facing +x): to the via
    point; if that is inside a grown obstacle, to the nearest free point on the circle through it
    around `target`. None when nothing on that circle is free."""
    goal = np.asarray(via, float)
    if grid.blocked(goal[None])[0]:
        goal = region_goal(grid, np.zeros(2), target, float(np.linalg.norm(goal - target)))
        if goal is None:
            return None
    return plan_path(grid, (0.0, 0.0, 0.0), goal, params)
