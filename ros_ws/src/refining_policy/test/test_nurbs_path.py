"""NURBS path: exact NURBS against geomdl, collision repair, minimum turning radius, failures."""
import math

import numpy as np
import pytest
from geomdl import NURBS

from refining_policy.nurbs_path import Nurbs, PathParams, plan_path, region_goal
from refining_policy.occupancy import GridSpec, OccupancyGrid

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
        pts = np.vstack([disc(rng.uniform([1.0, -1.2], [3.5, 1.2])) for _ in range(rng.integers(1, 3))])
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
    tight = plan_path(grid_with([]), (0, 0, math.pi / 2), (3.0, 0.0), PathParams(min_turn_radius=0.6))
    assert tight.ok and tight.iterations > 1
    assert tight.min_radius >= 0.6


def test_start_heading_is_a_preference_not_a_constraint():
    # Facing away from a goal 0.3 m behind: the robot turns on the spot, the path goes straight.
    path = plan_path(grid_with([]), (0, 0, math.pi), (0.3, 0.0), PathParams(min_turn_radius=5.0))
    assert path.ok and np.allclose(path.points[:, 1], 0.0) and np.all(np.diff(path.points[:, 0]) > 0)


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
