"""The one quaternion-to-heading conversion the nodes share."""

import math

import pytest
from geometry_msgs.msg import Quaternion
from scipy.spatial.transform import Rotation

from refining_policy.messages import yaw_of


@pytest.mark.parametrize("yaw", [0.0, 0.4, -2.9, math.pi / 2])
def test_yaw_of_a_planar_rotation_is_its_heading(yaw):
    x, y, z, w = Rotation.from_euler("z", yaw).as_quat()
    assert yaw_of(Quaternion(x=x, y=y, z=z, w=w)) == pytest.approx(yaw, abs=1e-12)


def test_yaw_of_a_tilted_rotation_ignores_roll_and_pitch():
    x, y, z, w = Rotation.from_euler("ZYX", [1.1, 0.2, -0.3]).as_quat()
    assert yaw_of(Quaternion(x=x, y=y, z=z, w=w)) == pytest.approx(1.1, abs=1e-12)
