"""Kinematics from a URDF: pinocchio poses checked against hand geometry and finite differences."""

import numpy as np
import pytest

from refining_policy.kinematics import Kinematics

ARM = """<?xml version="1.0"?>
<robot name="test_arm">
  <link name="base_link"/>
  <link name="wheel"/><link name="l1"/><link name="l2"/><link name="coupler"/>
  <link name="palm_link"/>
  <link name="palm_heel_link"/><link name="palm_tips_link"/>
  <joint name="left_wheel_joint" type="continuous"><parent link="base_link"/><child link="wheel"/>
    <axis xyz="0 1 0"/></joint>
  <joint name="yaw_joint" type="revolute"><parent link="base_link"/><child link="l1"/>
    <origin xyz="0 0 0.5"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" velocity="1.5" effort="10"/></joint>
  <joint name="arm_joint" type="revolute"><parent link="l1"/><child link="l2"/>
    <axis xyz="0 -1 0"/><limit lower="-1" upper="1.5" velocity="0.8" effort="10"/></joint>
  <joint name="arm_coupler_joint" type="revolute"><parent link="l2"/><child link="coupler"/>
    <origin xyz="0.6 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1.5" upper="1" velocity="0.8" effort="10"/>
    <mimic joint="arm_joint" multiplier="-1" offset="0"/></joint>
  <joint name="palm_joint" type="revolute"><parent link="coupler"/><child link="palm_link"/>
    <origin xyz="0.1 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1" upper="1" effort="10" velocity="0"/></joint>
  <joint name="heel" type="fixed"><parent link="palm_link"/><child link="palm_heel_link"/>
    <origin xyz="-0.05 0 0"/></joint>
  <joint name="tips" type="fixed"><parent link="palm_link"/><child link="palm_tips_link"/>
    <origin xyz="0.05 0 0"/></joint>
</robot>"""


@pytest.fixture
def kin():
    return Kinematics(ARM)


def test_joints_palms_and_limits_from_urdf(kin):
    assert kin.joint_names == ["yaw_joint", "arm_joint", "palm_joint"]
    assert [p.name for p in kin.palms] == ["palm"]
    assert np.allclose(kin.lower, [-2, -1, -1]) and np.allclose(kin.upper, [2, 1.5, 1])
    assert np.allclose(kin.velocity_limit, [1.5, 0.8, 1.0])  # zero in the URDF -> default


def test_parallel_linkage_keeps_palm_angle(kin):
    # Arm up by a: the coupler mimics -a, so the palm keeps its absolute pitch.
    for a in (-0.5, 0.0, 0.7):
        kin.update(np.array([0.0, a, 0.2]))
        p, r = kin.pose("palm_link")
        assert np.allclose(p, [0.6 * np.cos(a) + 0.1, 0.0, 0.5 + 0.6 * np.sin(a)], atol=1e-9)
        pitch_up = np.arctan2(r[2, 0], r[0, 0])  # palm x axis elevation
        assert np.isclose(pitch_up, 0.2)


def test_jacobian_matches_finite_differences(kin):
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(-0.8, 0.8, kin.dof)
        kin.update(q)
        jac = kin.jacobian("palm_tips_link")
        p0, r0 = kin.pose("palm_tips_link")
        eps = 1e-6
        for i in range(kin.dof):
            dq = q.copy()
            dq[i] += eps
            kin.update(dq)
            p1, r1 = kin.pose("palm_tips_link")
            assert np.allclose((p1 - p0) / eps, jac[:3, i], atol=1e-4)
            w = r1 @ r0.T
            omega = np.array([w[2, 1] - w[1, 2], w[0, 2] - w[2, 0], w[1, 0] - w[0, 1]]) / (2 * eps)
            assert np.allclose(omega, jac[3:, i], atol=1e-4)
        kin.update(q)


def test_clamp_respects_velocity_and_position_limits(kin):
    q = np.array([1.95, 0.0, 0.0])
    qdot = kin.clamp_velocity(q, np.array([3.0, 0.4, 0.0]), dt=0.1)
    assert np.all(np.abs(qdot) <= kin.velocity_limit + 1e-12)
    assert q[0] + qdot[0] * 0.1 <= 2.0 + 1e-12
    assert np.isclose(qdot[1], 0.4 * 1.5 / 3.0)  # direction kept by the common scale


def test_positions_from_joint_state_by_name(kin):
    q = kin.positions_from(
        ["palm_joint", "left_wheel_joint", "arm_joint", "yaw_joint"], [0.3, 9.0, 0.2, 0.1]
    )
    assert np.allclose(q, [0.1, 0.2, 0.3])
    with pytest.raises(KeyError):
        kin.positions_from(["arm_joint"], [0.0])
