"""The corner policy's wall measurement from a laser scan."""
import math

import numpy as np
import pytest

from refining_policy.corner_stages import wall_x_in_odom


def scan_of_wall(distance: float, laser_x: float, noise: float = 0.0, seed: int = 0):
    """A 181-ray 270 deg scan of a wall `distance` ahead of base_link (the laser at laser_x)."""
    angles = np.linspace(-0.75 * math.pi, 0.75 * math.pi, 181)
    with np.errstate(divide="ignore"):
        ranges = np.where(np.cos(angles) > 0.05, (distance - laser_x) / np.cos(angles), np.inf)
    ranges = ranges + noise * np.random.default_rng(seed).standard_normal(len(angles))
    return ranges, angles[0], angles[1] - angles[0]


@pytest.mark.parametrize("robot", [(0.0, 0.0, 0.0), (1.3, -0.2, 0.0), (-0.5, 0.4, 0.02)])
def test_wall_plane_in_odom_from_the_rays_ahead(robot):
    ranges, a0, da = scan_of_wall(0.772, 0.05)
    wall = wall_x_in_odom(ranges, a0, da, 10.0, 0.05, robot)
    assert wall == pytest.approx(robot[0] + 0.772 * math.cos(robot[2]), abs=1e-6)


def test_noise_is_averaged_over_the_rays_ahead():
    errors = [wall_x_in_odom(*scan_of_wall(0.772, 0.05, noise=0.005, seed=s), 10.0, 0.05, (0.0, 0.0, 0.0)) - 0.772
              for s in range(50)]
    assert np.std(errors) < 0.004   # one ray alone has 5 mm


def test_no_return_ahead_gives_none():
    ranges, a0, da = scan_of_wall(0.772, 0.05)
    ranges[:] = np.inf
    assert wall_x_in_odom(ranges, a0, da, 10.0, 0.05, (0.0, 0.0, 0.0)) is None
