"""Platform layout guarantees the policy relies on (docs/simulator.md, "Platform layout")."""

import math

import numpy as np
import pybullet as p
import pytest

from sim_bridge.worlds import OBSTACLE_HEIGHT, START_CLEARANCE, make_world


@pytest.mark.parametrize("seed", range(20))
def test_obstacles_keep_clear_of_the_start_and_below_the_arms(seed):
    world = make_world("platform", {"seed": seed})
    try:
        (x, y, _), _ = world.ground_truth()["base"]
        arms = min(
            p.getAABB(
                world.robot.body,
                world.robot.links[f"{side}_forearm_link"],
                physicsClientId=world.client,
            )[0][2]
            for side in ("left", "right")
        )
        for body in world.obstacles:
            lo, hi = p.getAABB(body, physicsClientId=world.client)
            centre, half = 0.5 * (np.array(lo[:2]) + np.array(hi[:2])), 0.5 * (hi[0] - lo[0])
            # AABBs carry PyBullet's small collision margin: allow 1 cm.
            assert math.hypot(centre[0] - x, centre[1] - y) - half >= START_CLEARANCE - 0.01
            assert OBSTACLE_HEIGHT[0] - 0.01 <= hi[2] <= OBSTACLE_HEIGHT[1] + 0.01
            assert hi[2] < arms  # the arms at home pass over every obstacle
            # The policy's via pose 1.5 m in front of the box, where the base turns, stays clear.
            via = np.array(world.box_pose()[0][:2]) - np.array([1.5, 0.0])
            assert np.linalg.norm(centre - via) - half >= 0.5 - 0.01
    finally:
        world.close()
