"""The policy's palms from the simulator's /tf and /tf_static are the kinematics' palms.

The policy places its palms from /tf (with /tf_static) instead of the 100 Hz /joint_states
(docs/policy.md, "Inputs"): for joint positions across each robot's range, the simulator's own
message bytes (sim_bridge.transforms), decoded with the policy's raw reader, give every palm's
centre and face normal in base_link as the policy's kinematics computed them from the joints, and
in odom with /odom's pose of the same instant.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from refining_policy.kinematics import Kinematics
from refining_policy.policy import Inputs
from refining_policy.policy.config import defaults, make_config
from refining_policy.policy.world import World
from refining_policy.policy_messages import tf_sample
from sim_bridge.transforms import RobotTf

URDF = Path(__file__).resolve().parents[1] / "ros_ws/src/sim_bridge/urdf"


@pytest.mark.parametrize("robot", ["platform", "corner"])
def test_palms_from_the_simulators_tf_equal_those_from_the_joint_positions(robot):
    urdf = (URDF / f"{robot}_robot.urdf").read_text()
    cfg = make_config(defaults("platform"))  # World reads no scenario-specific value
    sim_tf, kin = RobotTf(urdf), Kinematics(urdf)
    world = World(cfg.estimator)
    world.set_robot(urdf)
    world.set_static(tf_sample(sim_tf.static_message(0, 0)))
    rng = np.random.default_rng(11)
    for i in range(20):
        q = rng.uniform(kin.lower, kin.upper)
        wheels = rng.uniform(-3.0, 3.0, 2)  # /joint_states has them; the palms do not move
        names = [*kin.joint_names, "left_wheel_joint", "right_wheel_joint"]
        odom = (rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-math.pi, math.pi))
        truth = ((odom[0] + 0.1, odom[1] - 0.2, 0.0), (0.0, 0.0, 0.0, 1.0))  # drifted odometry
        box = ((1.0, 0.0, 0.1), (0.0, 0.0, 0.0, 1.0))
        stamp = 12.0 + 0.05 * i
        data = sim_tf.message(
            int(stamp), round(stamp % 1 * 1e9), truth, odom, names, [*q, *wheels], [box]
        )
        world.take(stamp, Inputs(tf=tf_sample(data)), cfg)
        assert world.seen["tf"] == pytest.approx(stamp, abs=1e-9)
        kin.update(q)
        c, s = math.cos(odom[2]), math.sin(odom[2])
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        expected = [(p.name, *kin.pose(p.centre)) for p in kin.palms]
        base, in_odom = world.palms_base(), world.palms_odom()
        assert [n for n, _, _ in base] == [n for n, _, _ in in_odom] == [n for n, _, _ in expected]
        for (_, centre, normal), (_, o_centre, o_normal), (_, p, r) in zip(base, in_odom, expected):
            assert np.abs(centre - p).max() < 1e-9 and np.abs(normal - r[:, 2]).max() < 1e-9
            assert np.abs(o_centre - (rot @ p + [odom[0], odom[1], 0.0])).max() < 1e-9
            assert np.abs(o_normal - rot @ r[:, 2]).max() < 1e-9
