"""NURBS path: exact NURBS against geomdl, collision repair, minimum turning radius, failures, and
the lines-and-arcs fallback on the benchmark layouts where the greedy repair failed."""

import math

import numpy as np
import pytest
from geomdl import NURBS

from refining_policy.nurbs_path import (
    Nurbs,
    PathParams,
    _repair,
    approach_path,
    guide_route,
    lines_and_arcs,
    plan_path,
    region_goal,
)
from refining_policy.occupancy import GridSpec, OccupancyGrid, Scan, build_grid

SPEC = GridSpec(10.0, 0.05)


def grid_with(points, radius=0.3) -> OccupancyGrid:
    occ = np.zeros((SPEC.cells, SPEC.cells), bool)
    if len(points):
        idx = np.floor((np.asarray(points) - SPEC.origin) / SPEC.resolution).astype(int)
        occ[idx[:, 1], idx[:, 0]] = True
    return OccupancyGrid(SPEC, occ, radius)


def disc(centre, r=0.2):
    a = np.linspace(0, 2 * math.pi, 40)
    return np.column_stack([centre[0] + r * np.cos(a), centre[1] + r * np.sin(a)])


def test_curve_matches_geomdl_nurbs():
    rng = np.random.default_rng(3)
    control = rng.uniform(-2, 2, (7, 2))
    weights = rng.uniform(0.3, 3.0, 7)
    ours = Nurbs(control, weights, 3)
    ref = NURBS.Curve()
    ref.degree = 3
    ref.ctrlptsw = [[x * w, y * w, w] for (x, y), w in zip(control, weights)]
    ref.knotvector = ours.knots().tolist()
    u = np.linspace(0, 1, 25)
    pts = ours.evaluate(u)[0]
    expected = np.array([ref.evaluate_single(float(v)) for v in u])
    assert np.allclose(pts, expected, atol=1e-9)
    # First derivative against geomdl's rational derivative.
    d1 = ours.evaluate(u[5:6], 1)[1][0]
    assert np.allclose(d1, ref.derivatives(float(u[5]), 1)[1], atol=1e-7)


def test_curvature_of_a_circle_arc():
    # A quadratic NURBS quarter circle of radius 2: curvature 1/2 everywhere.
    w = math.sqrt(0.5)
    arc = Nurbs(np.array([[2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]), np.array([1.0, w, 1.0]), 2)
    u = np.linspace(0, 1, 50)
    assert np.allclose(np.linalg.norm(arc.evaluate(u)[0], axis=1), 2.0)
    assert np.allclose(arc.curvature(u), 0.5, atol=1e-9)


def test_free_space_gives_direct_path_along_heading():
    path = plan_path(grid_with([]), (0.0, 0.0, 0.0), (4.0, 0.0))
    assert path.ok and path.iterations == 1 and path.inserted == []
    assert np.allclose(path.points[0], [0, 0]) and np.allclose(path.points[-1], [4, 0])
    assert np.allclose(path.points[:, 1], 0.0)


def test_wall_across_the_way_is_repaired_by_inserted_points():
    wall = np.column_stack([np.full(40, 2.0), np.linspace(-1.0, 1.0, 40)])
    grid = grid_with(wall)
    straight = np.column_stack([np.linspace(0, 4.5, 100), np.zeros(100)])
    assert grid.blocked(straight).any()
    path = plan_path(grid, (0, 0, 0), (4.5, 0))
    assert path.ok, path.reason
    assert len(path.inserted) >= 1
    assert not grid.blocked(path.points).any()
    assert path.min_clearance > grid.grow_radius
    assert path.min_radius >= PathParams().min_turn_radius


def test_minimum_turning_radius_is_met_on_random_fields():
    rng = np.random.default_rng(7)
    params = PathParams(min_turn_radius=0.4)
    solved = 0
    for _ in range(40):
        pts = np.vstack(
            [disc(rng.uniform([1.0, -1.2], [3.5, 1.2])) for _ in range(rng.integers(1, 3))]
        )
        grid = grid_with(pts)
        path = plan_path(grid, (0, 0, rng.uniform(-0.5, 0.5)), (4.5, rng.uniform(-1, 1)), params)
        if path.ok:
            solved += 1
            assert path.min_radius >= params.min_turn_radius - 1e-9
            assert not grid.blocked(path.points[1:]).any()
    assert solved >= 36


def test_tight_radius_is_enforced_by_fairing():
    # Start heading across the goal direction: the first curve (start, heading lead, goal) turns
    # more sharply than a 0.6 m radius allows; the planner flattens it until it does not.
    first = Nurbs(np.array([[0.0, 0.0], [0.0, 0.6], [3.0, 0.0]]), np.ones(3), 3)
    assert 1.0 / first.curvature(np.linspace(0, 1, 200)).max() < 0.6
    tight = plan_path(
        grid_with([]), (0, 0, math.pi / 2), (3.0, 0.0), PathParams(min_turn_radius=0.6)
    )
    assert tight.ok and tight.iterations > 1
    assert tight.min_radius >= 0.6


def test_start_heading_is_a_preference_not_a_constraint():
    # Facing away from a goal 0.3 m behind: the robot turns on the spot, the path goes straight.
    path = plan_path(grid_with([]), (0, 0, math.pi), (0.3, 0.0), PathParams(min_turn_radius=5.0))
    assert (
        path.ok and np.allclose(path.points[:, 1], 0.0) and np.all(np.diff(path.points[:, 0]) > 0)
    )


def test_detour_tighter_than_the_radius_is_reported_not_hidden():
    wall = np.column_stack([np.full(40, 2.0), np.linspace(-1.0, 1.0, 40)])
    path = plan_path(grid_with(wall), (0, 0, 0), (2.8, 0), PathParams(min_turn_radius=3.0))
    assert not path.ok and path.reason


def test_goal_inside_obstacle_fails_with_reason():
    path = plan_path(grid_with(disc((3.0, 0.0))), (0, 0, 0), (3.0, 0.0))
    assert not path.ok and "goal is inside" in path.reason


def test_region_goal_avoids_obstacles_and_prefers_line_of_sight():
    target = np.array([4.0, 0.0])
    free = region_goal(grid_with([]), np.array([0.0, 0.0]), target, 2.0)
    assert np.allclose(free, [2.0, 0.0])
    blocked = region_goal(grid_with(disc((2.0, 0.0))), np.array([0.0, 0.0]), target, 2.0)
    assert np.linalg.norm(blocked - target) == pytest.approx(2.0)
    assert np.linalg.norm(blocked - np.array([2.0, 0.0])) > 0.3
    inside = region_goal(grid_with([]), np.array([3.0, 0.0]), target, 2.0)
    assert np.allclose(inside, [3.0, 0.0])


def face(centre, r):
    """The near face of a round obstacle as a laser in front of it sees it (an arc facing -x)."""
    a = math.pi + np.linspace(-1.2, 1.2, 30)
    return np.column_stack([centre[0] + r * np.cos(a), centre[1] + r * np.sin(a)])


@pytest.mark.parametrize("centre, r", [((0.7, 0.0), 0.25), ((0.8, 0.0), 0.3), ((0.6, -0.1), 0.2)])
def test_obstacle_just_ahead_of_the_start_is_passed_by_the_guided_repair(centre, r):
    # Seed 0 of the old platform layout: the greedy bumps of the direct curve cannot clear an
    # obstacle this close ahead; restarted from the grid route, the repair can.
    grid = grid_with(face(centre, r), 0.42)
    goal = np.array([1.4, 0.1])
    direct = _repair(grid, np.array([[0.0, 0.0], [0.4, 0.0], goal]), PathParams())
    assert not direct.collision_free
    path = plan_path(grid, (0.0, 0.0, 0.0), goal)
    assert path.collision_free, path.reason
    leaving = grid.clearance_at(path.points) > grid.grow_radius
    assert (
        leaving.any()
        and grid.clearance_at(path.points[np.argmax(leaving) :]).min() > grid.grow_radius
    )
    assert np.allclose(path.points[-1], goal)


def test_a_start_inside_a_margin_excuses_leaving_it_not_crossing_the_obstacle():
    grid = grid_with(face((0.55, 0.0), 0.15), 0.42)  # the start is 0.4 m from the face: inside
    assert grid.blocked(np.zeros((1, 2)))[0]
    path = plan_path(grid, (0.0, 0.0, 0.0), (1.4, 0.0))
    assert path.collision_free
    # It may only move away from the obstacle until it is clear of the margin: never closer.
    c = grid.clearance_at(path.points)
    assert c.min() >= c[0] - SPEC.resolution


def test_guide_route_keeps_clear_and_reports_an_enclosed_goal():
    grid = grid_with(disc((1.5, 0.0), 0.3), 0.3)
    route = guide_route(grid, np.zeros(2), np.array([3.0, 0.0]), 0.1)
    seg = np.vstack([np.linspace(a, b, 50) for a, b in zip(route[:-1], route[1:])])
    assert not grid.blocked(seg).any() and len(route) >= 3
    a = np.linspace(0, 2 * math.pi, 400)
    ring = np.column_stack([3.0 + 0.6 * np.cos(a), 0.6 * np.sin(a)])  # a closed wall round the goal
    walled = grid_with(ring, 0.1)
    assert not walled.blocked(np.array([[3.0, 0.0]]))[0]
    assert guide_route(walled, np.zeros(2), np.array([3.0, 0.0]), 0.1) is None


def test_approach_path_goes_to_the_via_point_or_the_free_point_beside_it():
    target = np.array([3.0, 0.5])
    free = approach_path(grid_with([]), np.array([1.5, 0.5]), target)
    assert free.ok and np.allclose(free.points[-1], [1.5, 0.5])
    blocked = approach_path(grid_with(disc((1.5, 0.5), 0.1), 0.3), np.array([1.5, 0.5]), target)
    end = blocked.points[-1]
    assert np.linalg.norm(end - target) == pytest.approx(1.5, abs=1e-6)
    assert blocked.collision_free and np.linalg.norm(end - np.array([1.5, 0.5])) > 0.3


# --- the benchmark's layouts where the greedy repair alone failed, and the fallback ------------


def ray_cast(obstacles, angles, room):
    """Ranges from the origin to circles and to a square room
    (benchmarks/approach_region_cycle.py)."""
    d = np.column_stack([np.cos(angles), np.sin(angles)])
    with np.errstate(divide="ignore"):
        ranges = np.min(np.abs(room / np.where(np.abs(d) > 1e-12, d, 1e-12)), axis=1)
    for centre, r in obstacles:
        b = d @ centre
        disc = b * b - (centre @ centre - r * r)
        hit = np.where(disc >= 0, b - np.sqrt(np.maximum(disc, 0)), np.inf)
        ranges = np.minimum(ranges, np.where(hit > 0, hit, np.inf))
    return ranges


def benchmark_layouts(wanted):
    """The layouts `benchmarks/approach_region_cycle.py` draws with its default seed 0 (the same
    random draws in the same order): {index: (grid grown by 0.42 m, start yaw, goal)}."""
    rng = np.random.default_rng(0)
    angles = np.linspace(-0.75 * math.pi, 0.75 * math.pi, 1081)
    out = {}
    for k in range(max(wanted) + 1):
        obstacles = [
            (rng.uniform([1.0, -1.5], [3.0, 1.5]), float(rng.uniform(0.1, 0.18)))
            for _ in range(rng.integers(2, 5))
        ]
        ranges = ray_cast(obstacles, angles, 4.5) + rng.normal(0, 0.005, len(angles))
        goal = (float(rng.uniform(3.5, 4.2)), float(rng.uniform(-1.0, 1.0)))
        yaw = float(rng.uniform(-0.5, 0.5))
        if k in wanted:
            scan = Scan(ranges, angles[0], angles[1] - angles[0], 0.05, 10.0, 0.26, 0.0, 0.0)
            out[k] = (build_grid(scan, SPEC, 0.42), yaw, goal)
    return out


#: before the fallback, the planner returned these 12 of the 300 not ok: 146 with a collision
#: (iteration limit), the others collision-free but tighter than the 0.4 m radius
FAILED = (56, 62, 70, 72, 108, 114, 122, 131, 146, 163, 188, 285)


@pytest.fixture(scope="module")
def failed_layouts():
    return benchmark_layouts(set(FAILED))


@pytest.mark.parametrize("index", FAILED)
def test_benchmark_layouts_the_greedy_repair_failed_get_a_clear_path_with_the_radius(
    index, failed_layouts
):
    grid, yaw, goal = failed_layouts[index]
    params = PathParams()
    lead = 0.4 * np.array([math.cos(yaw), math.sin(yaw)])
    greedy = _repair(grid, np.array([[0.0, 0.0], lead, goal]), params)  # all 40 iterations
    assert not greedy.ok
    path = plan_path(grid, (0.0, 0.0, yaw), goal, params)
    assert path.ok and path.collision_free, path.reason
    assert path.min_radius >= params.min_turn_radius
    assert not grid.blocked(path.points).any() and path.min_clearance > grid.grow_radius
    assert np.allclose(path.points[0], 0.0) and np.allclose(path.points[-1], goal)
    # the reported figures are the path's own: radius from its curvature, clearance from the grid
    assert path.min_clearance == pytest.approx(float(grid.clearance_at(path.points).min()))
    assert path.min_radius <= 1.0 / path.curve.curvature(np.linspace(0, 1, 400)).max() + 1e-9


def test_approach_path_falls_back_inside_the_library(failed_layouts):
    """The policy calls approach_path and follows any collision-free path: on the layout whose
    greedy curve collided (146) it gets a usable path that also keeps the radius."""
    grid, _, goal = failed_layouts[146]
    path = approach_path(grid, np.array(goal), np.array(goal) + np.array([1.5, 0.0]))
    assert path.collision_free and path.ok and path.min_radius >= PathParams().min_turn_radius
    assert len(path.yaws()) == len(path.points)


def test_lines_and_arcs_is_an_exact_nurbs_of_lines_and_arcs():
    """Curvature 0 on the lines and 1 / radius on the arcs, tangent where they join, and the same
    curve as geomdl's evaluation of the same control points, weights and (non-uniform) knots."""
    corners = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [4.0, 3.0]])
    curve = lines_and_arcs(corners, 0.5)
    u = np.linspace(0, 1, 401)
    pts, d1, _ = curve.evaluate(u, 2)
    kappa = curve.curvature(u)
    assert np.all((np.abs(kappa) < 1e-6) | (np.abs(kappa - 2.0) < 1e-6))
    assert (np.abs(kappa - 2.0) < 1e-6).sum() > 50
    heading = np.unwrap(np.arctan2(d1[:, 1], d1[:, 0]))
    assert np.abs(np.diff(heading)).max() < 0.05  # no kink at the joints
    assert np.allclose(pts[0], corners[0]) and np.allclose(pts[-1], corners[-1])
    ref = NURBS.Curve()
    ref.degree = 2
    ref.ctrlptsw = [[x * w, y * w, w] for (x, y), w in zip(curve.control, curve.weights)]
    ref.knotvector = curve.knots().tolist()
    assert np.allclose(pts[::20], [ref.evaluate_single(float(v)) for v in u[::20]], atol=1e-9)


def test_lines_and_arcs_merges_corners_too_close_for_their_arcs():
    # two 45 deg corners 0.1 m apart cannot both take an arc of 0.5 m: they become one corner
    # where the outer lines meet, and the path turns 90 deg on one arc
    corners = np.array(
        [[0.0, 0.0], [2.0, 0.0], [2.0 + 0.1 / math.sqrt(2), 0.1 / math.sqrt(2)], [2.1, 2.0]]
    )
    curve = lines_and_arcs(corners, 0.5)
    assert curve is not None
    kappa = curve.curvature(np.linspace(0, 1, 400))
    assert kappa.max() == pytest.approx(2.0, abs=1e-6)
    assert (
        lines_and_arcs(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0001]]), 0.5) is None
    )  # a reversal
