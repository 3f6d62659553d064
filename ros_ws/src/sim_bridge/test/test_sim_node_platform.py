"""The sim_bridge node in the platform scenario over real DDS, driven from this test process."""

import math
import re
import sys
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
from geometry_msgs.msg import Twist

from sim_bridge.worlds import make_world

sys.path.insert(0, str(Path(__file__).parent))  # the shared client beside this file
from sim_node_client import running_sim, yaw_of  # noqa: E402

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def platform(tmp_path_factory):
    yield from running_sim("platform", tmp_path_factory.mktemp("platform"))


def test_laser_sees_the_platform_obstacles(platform):
    platform.reset(seed=4)
    scan = platform.latest["/scan"]
    base = platform.latest["/sim/ground_truth/base"].pose
    yaw = yaw_of(base.orientation)
    laser = np.array([base.position.x, base.position.y]) + 0.26 * np.array(
        [math.cos(yaw), math.sin(yaw)]
    )
    world = make_world(
        "platform", {"seed": 4}
    )  # the same seeded layout, to know where obstacles are
    try:
        obstacles = [p.getAABB(b, physicsClientId=world.client) for b in world.obstacles]
    finally:
        world.close()
    angles = scan.angle_min + scan.angle_increment * np.arange(len(scan.ranges))
    seen = 0
    for lo, hi in obstacles:
        centre = 0.5 * (np.array(lo[:2]) + np.array(hi[:2]))
        half = 0.5 * (hi[0] - lo[0])
        bearing = math.atan2(centre[1] - laser[1], centre[0] - laser[0]) - yaw
        bearing = math.atan2(math.sin(bearing), math.cos(bearing))
        if abs(bearing) > 0.5 * (scan.angle_max - scan.angle_min):
            continue
        distance = float(np.linalg.norm(centre - laser))
        measured = scan.ranges[int(np.argmin(abs(angles - bearing)))]
        assert measured <= distance - half + 0.03  # never seen through
        seen += measured >= distance - math.sqrt(2) * half - 0.03
    assert seen >= 1


def test_reset_with_the_same_seed_gives_the_same_start(platform):
    def start(seed):
        # The start pose the reset placed the robot at (its answer), and the first ground truth
        # after it: the robot may settle on its wheels by a fraction of a millimetre.
        answer = platform.reset(seed=seed)
        placed = np.array(
            [float(v) for v in re.search(r"robot at x (\S+) y (\S+) yaw (\S+)", answer).groups()]
        )
        p = platform.history["/sim/ground_truth/base"][0].pose
        np.testing.assert_allclose(
            [p.position.x, p.position.y, yaw_of(p.orientation)], placed, atol=5e-3
        )
        return placed

    first = start(11)
    drive = Twist()
    drive.linear.x = 0.3
    platform.wait_sim(1.0, drive=drive)
    platform.wait_sim(0.2, drive=Twist())  # no drive command left in flight across the reset
    np.testing.assert_allclose(start(11), first, atol=1e-4)
    assert np.linalg.norm(start(12) - first) > 1e-3
