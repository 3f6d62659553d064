"""Occupancy grid rebuilt from one laser scan, in the robot's frame (refinement paper, II.A).

Each cycle discards all prior obstacles and references the grid to the robot's latest pose; all
space outside the grid is assumed free. Obstacles are grown by half the robot's width so the path
planner can treat the robot as a point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage


@dataclass(frozen=True)
class GridSpec:
    """A square grid centred on the robot: `size` metres per side, `resolution` metres per cell."""

    size: float = 10.0
    resolution: float = 0.05

    def __post_init__(self) -> None:
        if self.size <= 0 or self.resolution <= 0 or self.resolution > self.size:
            raise ValueError(f"invalid grid: size {self.size} m, resolution {self.resolution} m")

    @property
    def cells(self) -> int:
        return int(round(self.size / self.resolution))

    @property
    def origin(self) -> float:
        """Robot-frame coordinate (x and y) of the lower corner of cell (0, 0)."""
        return -0.5 * self.cells * self.resolution


@dataclass(frozen=True)
class Scan:
    """The fields of a sensor_msgs/LaserScan that matter here, plus the laser's pose on the base."""

    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    sensor_x: float = 0.0
    sensor_y: float = 0.0
    sensor_yaw: float = 0.0


class OccupancyGrid:
    """Obstacle cells and obstacles grown by a radius, indexed [row = y, column = x]."""

    def __init__(self, spec: GridSpec, occupied: np.ndarray, grow_radius: float) -> None:
        self.spec = spec
        self.occupied = occupied
        self.grow_radius = grow_radius
        # Distance (m) from each cell centre to the nearest obstacle cell centre; inf when none.
        if occupied.any():
            self.clearance = ndimage.distance_transform_edt(~occupied) * spec.resolution
        else:
            self.clearance = np.full(occupied.shape, np.inf)
        self.grown = self.clearance <= grow_radius

    def cell_of(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(row, column, inside) for robot-frame points of shape (N, 2)."""
        idx = np.floor(
            (np.asarray(points, float) - self.spec.origin) / self.spec.resolution
        ).astype(int)
        n = self.spec.cells
        inside = (idx[:, 0] >= 0) & (idx[:, 0] < n) & (idx[:, 1] >= 0) & (idx[:, 1] < n)
        return idx[:, 1], idx[:, 0], inside

    def blocked(self, points: np.ndarray) -> np.ndarray:
        """Per point: inside a grown obstacle (outside the grid is free, as in the paper)."""
        rows, cols, inside = self.cell_of(points)
        out = np.zeros(len(rows), bool)
        out[inside] = self.grown[rows[inside], cols[inside]]
        return out

    def clearance_at(self, points: np.ndarray) -> np.ndarray:
        """Per point: distance to the nearest obstacle cell (inf outside the grid or with none)."""
        rows, cols, inside = self.cell_of(points)
        out = np.full(len(rows), np.inf)
        out[inside] = self.clearance[rows[inside], cols[inside]]
        return out


def scan_points(scan: Scan) -> np.ndarray:
    """Robot-frame (x, y) of every valid return; out-of-range and non-finite ranges are dropped."""
    r = np.asarray(scan.ranges, float)
    angles = scan.angle_min + scan.angle_increment * np.arange(len(r)) + scan.sensor_yaw
    valid = np.isfinite(r) & (r >= scan.range_min) & (r < scan.range_max)
    r, angles = r[valid], angles[valid]
    return np.column_stack([scan.sensor_x + r * np.cos(angles), scan.sensor_y + r * np.sin(angles)])


def build_grid(scan: Scan, spec: GridSpec, grow_radius: float) -> OccupancyGrid:
    """A fresh grid from one scan: hits mark cells, nothing else is remembered."""
    n = spec.cells
    occupied = np.zeros((n, n), bool)
    points = scan_points(scan)
    if len(points):
        idx = np.floor((points - spec.origin) / spec.resolution).astype(int)
        keep = (idx >= 0).all(axis=1) & (idx < n).all(axis=1)
        occupied[idx[keep, 1], idx[keep, 0]] = True
    return OccupancyGrid(spec, occupied, grow_radius)


def to_ros_data(grid: OccupancyGrid) -> list[int]:
    """Row-major int8 cells for nav_msgs/OccupancyGrid: 100 obstacle, 50 grown margin, 0 free."""
    data = np.where(grid.occupied, 100, np.where(grid.grown, 50, 0)).astype(np.int8)
    return data.ravel().tolist()
