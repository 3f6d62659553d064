"""Occupancy grid from a scan: hits land in the right cells, growing, no memory, outside free."""

import math

import numpy as np
import pytest

from refining_policy.occupancy import GridSpec, Scan, build_grid, scan_points, to_ros_data

SPEC = GridSpec(size=10.0, resolution=0.05)


def wall_scan(distance: float, n: int = 361) -> Scan:
    """A laser at the base origin facing a wall x = distance (returns only ahead of the robot)."""
    angles = np.linspace(-math.pi, math.pi, n, endpoint=False)
    ranges = np.where(np.cos(angles) > 0.2, distance / np.maximum(np.cos(angles), 1e-9), np.inf)
    return Scan(ranges, -math.pi, 2 * math.pi / n, 0.05, 30.0)


def test_spec_cells_and_origin():
    assert SPEC.cells == 200 and SPEC.origin == pytest.approx(-5.0)
    with pytest.raises(ValueError):
        GridSpec(size=1.0, resolution=0.0)


def test_hits_mark_cells_at_their_range():
    grid = build_grid(wall_scan(2.0), SPEC, grow_radius=0.3)
    ys, xs = np.nonzero(grid.occupied)
    x = SPEC.origin + (xs + 0.5) * SPEC.resolution
    assert np.all(np.abs(x - 2.0) <= SPEC.resolution)
    assert grid.blocked(np.array([[2.0, 0.0]]))[0]
    assert not grid.blocked(np.array([[1.0, 0.0]]))[0]


def test_growing_by_radius_uses_euclidean_distance():
    ranges = np.full(360, np.inf)
    ranges[0] = 2.0  # one return straight ahead
    grid = build_grid(Scan(ranges, 0.0, 2 * math.pi / 360, 0.05, 30.0), SPEC, grow_radius=0.3)
    hit = np.array([2.0, 0.0])
    assert grid.occupied.sum() == 1
    for angle in np.linspace(0, 2 * math.pi, 16, endpoint=False):
        d = np.array([math.cos(angle), math.sin(angle)])
        assert grid.blocked((hit + 0.22 * d)[None])[0]
        assert not grid.blocked((hit + 0.40 * d)[None])[0]
    # The grown disc has about pi r^2 / cell^2 cells.
    assert grid.grown.sum() == pytest.approx(math.pi * 0.3**2 / 0.05**2, rel=0.15)


def test_invalid_and_out_of_range_returns_are_free():
    ranges = np.array([np.nan, np.inf, 0.01, 40.0, 3.0])
    pts = scan_points(Scan(ranges, 0.0, 0.1, 0.05, 30.0))
    assert pts.shape == (1, 2)
    assert np.allclose(pts[0], [3.0 * math.cos(0.4), 3.0 * math.sin(0.4)])


def test_sensor_offset_and_yaw_are_applied():
    pts = scan_points(
        Scan(
            np.array([1.0]),
            0.0,
            0.1,
            0.05,
            30.0,
            sensor_x=0.2,
            sensor_y=0.1,
            sensor_yaw=math.pi / 2,
        )
    )
    assert np.allclose(pts[0], [0.2, 1.1])


def test_each_grid_forgets_previous_obstacles():
    first = build_grid(wall_scan(2.0), SPEC, 0.3)
    second = build_grid(wall_scan(3.0), SPEC, 0.3)
    assert first.blocked(np.array([[2.0, 0.0]]))[0]
    assert not second.blocked(np.array([[2.0, 0.0]]))[0]
    assert second.blocked(np.array([[3.0, 0.0]]))[0]


def test_outside_the_grid_is_free_and_clear():
    grid = build_grid(wall_scan(2.0), SPEC, 0.3)
    far = np.array([[50.0, 0.0], [-7.0, 3.0]])
    assert not grid.blocked(far).any()
    assert np.isinf(grid.clearance_at(far)).all()


def test_empty_scan_gives_empty_grid():
    grid = build_grid(Scan(np.full(10, np.inf), 0.0, 0.1, 0.05, 30.0), SPEC, 0.3)
    assert not grid.grown.any()


def test_ros_data_levels():
    grid = build_grid(wall_scan(2.0), SPEC, 0.3)
    data = np.array(to_ros_data(grid)).reshape(SPEC.cells, SPEC.cells)
    assert set(np.unique(data)) == {0, 50, 100}
    assert (data == 100).sum() == grid.occupied.sum()
