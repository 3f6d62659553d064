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


@dataclass
class Nurbs:
    """A clamped NURBS curve in the plane with a uniform knot vector."""

    control: np.ndarray
    weights: np.ndarray
    degree: int = 3

    @property
    def order(self) -> int:
        return min(self.degree, len(self.control) - 1)

    def knots(self) -> np.ndarray:
        n, k = len(self.control), self.order
        inner = np.linspace(0.0, 1.0, n - k + 1)
        return np.concatenate([np.zeros(k), inner, np.ones(k)])

    def greville(self) -> np.ndarray:
        """Parameter at which each control point has most influence."""
        t, k = self.knots(), self.order
        return np.array([t[i + 1:i + k + 1].mean() for i in range(len(self.control))])

    def evaluate(self, u: np.ndarray, derivatives: int = 0) -> list[np.ndarray]:
        """Points and up to two derivatives d^i C / du^i at parameters u."""
        hom = np.column_stack([self.control * self.weights[:, None], self.weights])
        spline = BSpline(self.knots(), hom, self.order)
        a = [spline(u, nu=i) if i <= self.order else np.zeros((len(u), 3)) for i in range(derivatives + 1)]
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
    end = idx[0]
    while end + 1 < len(mask) and mask[end + 1]:
        end += 1
    return int(idx[0]), int(end)


def plan_path(grid: OccupancyGrid, start: tuple[float, float, float], goal: tuple[float, float],
              params: PathParams = PathParams()) -> PlannedPath:
    """Plan from start (x, y, yaw) to goal (x, y), both in the grid's frame.

    The paper's greedy repair of the direct curve comes first;
    when it cannot clear the obstacles (an obstacle right in front of the start, a gap the bumps
    cannot thread), the repair starts again from control points along the shortest route through
    the grid (`guide_route`), which the curve then hugs.
    """
    p0 = np.array(start[:2], float)
    p_goal = np.array(goal, float)
    lead = min(params.min_turn_radius, 0.4 * float(np.linalg.norm(p_goal - p0)))
    head = [p0, p0 + lead * np.array([math.cos(start[2]), math.sin(start[2])])]
    path = _repair(grid, np.array(head + [p_goal]), params)
    if path.collision_free or path.reason == "goal is inside a grown obstacle":
        return path
    route = guide_route(grid, p0, p_goal, params.push_margin)
    if route is None:
        return path
    guided = _repair(grid, _resample(route, params.min_turn_radius), params)
    return guided if guided.collision_free else path


def _repair(grid: OccupancyGrid, control: np.ndarray, params: PathParams) -> PlannedPath:
    """The greedy repair loop from a first control polygon (see the module docstring)."""
    curve = Nurbs(np.array(control, float), np.ones(len(control)), params.degree)
    pushed: dict[int, np.ndarray] = {}  # index of an inserted point -> the way it was pushed
    spacing = 0.5 * grid.spec.resolution
    reason = "iteration limit reached"
    max_kappa = 1.0 / params.min_turn_radius
    clear: Nurbs | None = None  # the last collision-free curve, should the radius not be met
    for iteration in range(1, params.max_iterations + 1):
        u = _samples(curve, spacing)
        points = curve.evaluate(u)[0]
        blocked = _judged_blocked(grid, points)
        if blocked[-1]:
            reason = "goal is inside a grown obstacle"
            break
        run = _first_run(blocked)
        kappa = _curvature(curve, u, points)
        if run is None and kappa.max() <= max_kappa:
            return _result(curve, u, grid, True, "clear", iteration, list(pushed))
        if run is None:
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
            d1 = curve.evaluate(u[mid:mid + 1], 1)[1][0]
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
            keep = [np.linalg.norm(bump[0] - curve.control[at - 1]) > gap, True,
                    np.linalg.norm(bump[2] - curve.control[at]) > gap]
            bump = bump[keep]
            curve = Nurbs(np.insert(curve.control, at, bump, axis=0),
                          np.insert(curve.weights, at, np.ones(len(bump))), params.degree)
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
        curve, reason = clear, f"collision-free, but {reason} meeting the {params.min_turn_radius} m turning radius"
    u = _samples(curve, spacing)
    return _result(curve, u, grid, False, reason, iteration, list(pushed))


def guide_route(grid: OccupancyGrid, start: np.ndarray, goal: np.ndarray, margin: float,
                pad: float = 1.5, grown_cost: float = 50.0) -> np.ndarray | None:
    """Corners of the shortest 8-connected route from start to goal through the grid, or None.

    Obstacle cells are impassable; grown cells cost `grown_cost` times their length (a start
    inside a grown margin leaves it the shortest way); cells within `margin` of a grown margin
    cost up to twice their length, so the route keeps clear where it can. The search is limited
    to the box around start and goal widened by `pad`. The route is then shortcut to the corners
    between which the straight line stays `margin` clear of the grown obstacles.
    """
    res, n = grid.spec.resolution, grid.spec.cells
    cells = np.floor((np.vstack([start, goal]) - grid.spec.origin) / res).astype(int)
    lo = np.clip(cells.min(axis=0) - int(pad / res), 0, n - 1)
    hi = np.clip(cells.max(axis=0) + int(pad / res), 0, n - 1) + 1
    if (cells < 0).any() or (cells >= n).any():
        return None
    clearance = grid.clearance[lo[1]:hi[1], lo[0]:hi[0]]
    rows, cols = clearance.shape
    excess = np.clip((clearance - grid.grow_radius) / max(margin, 1e-9), 0.0, 1.0)
    weight = np.where(clearance <= grid.grow_radius, grown_cost, 2.0 - excess)
    passable = grid.occupied[lo[1]:hi[1], lo[0]:hi[0]] == 0
    index = np.arange(rows * cols).reshape(rows, cols)
    src, dst, cost = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r0, r1 = max(0, -dr), rows - max(0, dr)
        c0, c1 = max(0, -dc), cols - max(0, dc)
        a = (slice(r0, r1), slice(c0, c1))
        b = (slice(r0 + dr, r1 + dr), slice(c0 + dc, c1 + dc))
        ok = passable[a] & passable[b]
        if dr and dc:  # no diagonal squeeze between two obstacle cells touching at a corner
            ok &= passable[r0 + dr:r1 + dr, c0:c1] & passable[r0:r1, c0 + dc:c1 + dc]
        length = res * math.hypot(dr, dc)
        src.append(index[a][ok])
        dst.append(index[b][ok])
        cost.append(0.5 * length * (weight[a][ok] + weight[b][ok]))
    graph = csr_matrix((np.concatenate(cost), (np.concatenate(src), np.concatenate(dst))),
                       shape=(rows * cols, rows * cols))
    s_cell = index[cells[0, 1] - lo[1], cells[0, 0] - lo[0]]
    g_cell = index[cells[1, 1] - lo[1], cells[1, 0] - lo[0]]
    dist, pred = dijkstra(graph, directed=False, indices=s_cell, return_predecessors=True)
    if not np.isfinite(dist[g_cell]):
        return None
    route = [g_cell]
    while route[-1] != s_cell:
        route.append(pred[route[-1]])
    r, c = np.divmod(np.array(route[::-1]), cols)
    points = grid.spec.origin + (np.column_stack([c + lo[0], r + lo[1]]) + 0.5) * res
    points[0], points[-1] = start, goal
    return _shortcut(grid, points, margin)


def _shortcut(grid: OccupancyGrid, points: np.ndarray, margin: float) -> np.ndarray:
    """Keep only the corners between which the straight line stays `margin` clear of grown
    obstacles (or no worse than the route itself, where the route runs inside a margin)."""
    corners, i = [points[0]], 0
    needed = grid.grow_radius + margin
    while i < len(points) - 1:
        j = len(points) - 1
        while j > i + 1:
            seg = np.linspace(points[i], points[j], max(2, int(np.linalg.norm(points[j] - points[i]) / 0.02) + 1))
            route_clear = min(needed, float(grid.clearance_at(points[i:j + 1]).min()))
            if grid.clearance_at(seg).min() >= route_clear:
                break
            j -= 1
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


def _push_clear(grid: OccupancyGrid, point: np.ndarray, normal: np.ndarray,
                margin: float) -> tuple[np.ndarray | None, np.ndarray]:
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


def _result(curve: Nurbs, u: np.ndarray, grid: OccupancyGrid, ok: bool, reason: str,
            iterations: int, inserted: list[int]) -> PlannedPath:
    points = curve.evaluate(u)[0]
    kappa = _curvature(curve, u, points)
    min_radius = float(1.0 / kappa.max()) if kappa.max() > 0 else math.inf
    return PlannedPath(curve, points, ok, reason, iterations, min_radius,
                       float(grid.clearance_at(points).min()), not _judged_blocked(grid, points).any(),
                       sorted(inserted))


def region_goal(grid: OccupancyGrid, robot: np.ndarray, target: np.ndarray, radius: float,
                step: float = math.radians(10.0)) -> np.ndarray | None:
    """The free point on the circle of `radius` around `target` closest in angle to the robot."""
    robot, target = np.asarray(robot, float), np.asarray(target, float)
    if np.linalg.norm(robot - target) <= radius:
        return robot.copy()
    base = math.atan2(robot[1] - target[1], robot[0] - target[0])
    for k in range(int(math.pi / step) + 1):
        for sign in ((1,) if k == 0 else (1, -1)):
            a = base + sign * k * step
            p = target + radius * np.array([math.cos(a), math.sin(a)])
            if not grid.blocked(p[None])[0]:
                return p
    return None


def approach_path(grid: OccupancyGrid, via: np.ndarray, target: np.ndarray,
                  params: PathParams = PathParams()) -> PlannedPath | None:
    """The approach region's path in the robot frame (robot at the origin facing +x): to the via
    point; if that is inside a grown obstacle, to the nearest free point on the circle through it
    around `target`. None when nothing on that circle is free."""
    goal = np.asarray(via, float)
    if grid.blocked(goal[None])[0]:
        goal = region_goal(grid, np.zeros(2), target, float(np.linalg.norm(goal - target)))
        if goal is None:
            return None
    return plan_path(grid, (0.0, 0.0, 0.0), goal, params)
