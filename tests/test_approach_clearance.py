"""Approach region with obstacles (issue 6): from starts farther than 2.5 m with an obstacle in the
way (nearer the straight line to the goal than the grown radius, so the direct drive is not
admissible), the robot reaches the approach region without touching any obstacle.

sim_bridge + controller + refining_policy over DDS; the obstacle layout comes from the same
seeded world (sim_bridge.worlds.make_world) and ground truth (/sim/ground_truth/base) gives the
base's path. Two clearances per ground-truth sample, both logged: the base origin's distance to
the nearest obstacle surface (the planner treats the robot as that point and keeps it outside the
obstacles grown by `robot_half_width`: it must stay at least that far), and the base footprint's
distance to it (must stay positive: no touch). The trial is cancelled once approach_object
begins (the region is reached), which keeps the test short.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as p
import pytest

from palm_bringup.graph import scenario_parameters, start_graph
from palm_common.process import wait_until
from sim_bridge.worlds import make_world

sys.path.insert(0, str(Path(__file__).parent))  # the trial helpers beside this file
from test_policy_trials import Probe  # noqa: E402

pytestmark = pytest.mark.ros
START_DISTANCE = 2.7  # m, base origin to box centre: farther than 2.5 m


@pytest.fixture
def probe():
    pr = Probe()
    try:
        yield pr
    finally:
        pr.close()


def grown_radius() -> float:
    return float(scenario_parameters("platform", "refining_policy")["robot_half_width"])


@dataclass
class Layout:
    """The seeded world as the test needs it: obstacles (centre, half size, is_cylinder), the
    base's footprint (half length, half width) from its collision boxes, start and box (x, y)."""

    obstacles: list[tuple[np.ndarray, float, bool]]
    footprint: tuple[float, float]
    start: np.ndarray
    box: np.ndarray


def layout(seed: int) -> Layout:
    world = make_world("platform", {"seed": seed, "start_distance": START_DISTANCE})
    try:
        obstacles = []
        for body in world.obstacles:
            lo, hi = p.getAABB(body, physicsClientId=world.client)
            shape = p.getCollisionShapeData(body, -1, physicsClientId=world.client)[0][2]
            obstacles.append(
                (
                    0.5 * (np.array(lo[:2]) + np.array(hi[:2])),
                    0.5 * (hi[0] - lo[0]),
                    shape == p.GEOM_CYLINDER,
                )
            )
        boxes = [
            d[3]
            for d in p.getCollisionShapeData(world.robot.body, -1, physicsClientId=world.client)
            if d[2] == p.GEOM_BOX
        ]
        footprint = (max(b[0] for b in boxes) / 2, max(b[1] for b in boxes) / 2)
        return Layout(
            obstacles,
            footprint,
            np.array(world.robot.base_pose()[0][:2]),
            np.array(world.box_pose()[0][:2]),
        )
    finally:
        world.close()


def distance_to(obstacle: tuple[np.ndarray, float, bool], points: np.ndarray) -> np.ndarray:
    """Distance of each point to the obstacle (negative inside a cylinder, 0 inside a box)."""
    centre, half, cylinder = obstacle
    d = points - centre
    if cylinder:
        return np.linalg.norm(d, axis=1) - half
    return np.linalg.norm(np.maximum(np.abs(d) - half, 0.0), axis=1)


def footprint_outline(
    x: float, y: float, yaw: float, half: tuple[float, float], step: float = 0.01
) -> np.ndarray:
    """Points every `step` along the footprint rectangle's edges, in the world."""
    hl, hw = half
    corners = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw], [hl, hw]])
    edge = np.vstack(
        [
            np.linspace(a, b, int(np.linalg.norm(b - a) / step) + 1)
            for a, b in zip(corners[:-1], corners[1:])
        ]
    )
    c, s = math.cos(yaw), math.sin(yaw)
    return np.column_stack(
        [x + c * edge[:, 0] - s * edge[:, 1], y + s * edge[:, 0] + c * edge[:, 1]]
    )


def clearances(
    track: list[tuple[float, float, float, float]], obstacles, half
) -> tuple[float, float]:
    """(least base-origin clearance, least footprint clearance) over the ground-truth track."""
    centres = np.array([(x, y) for x, y, _, _ in track])
    origin = min(float(distance_to(o, centres).min()) for o in obstacles)
    footprint = min(
        float(distance_to(o, footprint_outline(x, y, yaw, half)).min())
        for x, y, _, yaw in track
        for o in obstacles
    )
    return origin, footprint


def straight_line_clearance(world: Layout) -> float:
    """Least distance of the straight line from the start to the via pose to an obstacle."""
    line = np.linspace(world.start, world.box - np.array([1.5, 0.0]), 200)
    return min(float(distance_to(o, line).min()) for o in world.obstacles)


def run_approach(tmp_path, probe: Probe, seed: int) -> None:
    world, radius = layout(seed), grown_radius()
    # An obstacle in the way: the straight drive would pass it closer than the grown radius.
    assert straight_line_clearance(world) < radius, "the seed must put an obstacle in the way"
    assert np.linalg.norm(world.start - world.box) > 2.5
    with start_graph(
        "platform", tmp_path, {"sim": {"seed": seed, "start_distance": START_DISTANCE}}
    ):
        probe.start_trial(60.0)
        t0 = time.monotonic()
        reached = wait_until(
            lambda: "approach_object" in probe.states or probe.result is not None, 150.0, 0.1
        )
        assert reached and "approach_object" in probe.states, (probe.states, probe.result)
        track = list(probe.truth["base"])
        probe.call("/refining_policy/cancel")
    # the track covers the whole drive: its first sample is at the layout's start (within the few
    # cm the base may roll before the first ground-truth message reaches this process)
    start_offset = float(np.linalg.norm(np.array(track[0][:2]) - world.start))
    assert len(track) > 50 and start_offset < 0.05, (len(track), start_offset)
    origin, footprint = clearances(track, world.obstacles, world.footprint)
    print(
        f"seed {seed}: approach region reached in {time.monotonic() - t0:.1f} s wall, {len(track)} "
        f"ground-truth samples; least clearance of the base origin {origin:.3f} m "
        f"(grown radius {radius:.2f} m), of the base footprint {footprint:.3f} m"
    )
    assert origin >= radius
    assert footprint > 0.0


def test_approach_region_keeps_clear_of_obstacles(tmp_path, probe):
    run_approach(tmp_path, probe, 1)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [2, 10])
def test_approach_region_keeps_clear_of_obstacles_more_seeds(tmp_path, probe, seed):
    run_approach(tmp_path, probe, seed)
