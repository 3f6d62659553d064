"""The physics core without ROS: determinism, reset, joint commands, linkage, contact sensing."""

import math

import numpy as np
import pybullet as p
import pytest

from sim_bridge import world_params
from sim_bridge.physics import WheelOdometry, quaternion_yaw
from sim_bridge.sensors import detection_std, noisy_detection
from sim_bridge.worlds import make_world

FACING = {"start_bearing_spread": 0.0, "start_heading_spread": 0.0, "start_distance_spread": 0.0}


@pytest.fixture
def corner():
    world = make_world("corner")
    yield world
    world.close()


def run_trajectory(scenario: str, seed: int) -> np.ndarray:
    """Ground-truth base and box poses under a fixed command sequence."""
    world = make_world(scenario, {"seed": seed})
    joint = world.robot.commandable[0]
    out = []
    try:
        for k in range(6):
            world.command_base(0.3 if k % 2 == 0 else 0.1, 0.4 * (-1) ** k)
            world.command_joints([joint], positions=[0.2 * (k % 3)])
            world.step(40)
            truth = world.ground_truth()
            out.append(np.concatenate([truth["base"][0], truth["base"][1], truth["box"][0]]))
            out[-1] = np.concatenate([out[-1], [world.robot.odometry.x, world.robot.odometry.y]])
    finally:
        world.close()
    return np.array(out)


@pytest.mark.parametrize("scenario", ["corner", "platform"])
def test_same_seed_and_commands_give_the_same_trajectory(scenario):
    first, second = run_trajectory(scenario, 7), run_trajectory(scenario, 7)
    np.testing.assert_array_equal(first, second)
    assert np.linalg.norm(first[-1, :2] - first[0, :2]) > 0.1  # it really moved
    assert not np.array_equal(first, run_trajectory(scenario, 8))


def test_reset_rebuilds_the_trial_from_its_seed_and_time_keeps_counting(corner):
    start = corner.ground_truth()["base"]
    corner.command_base(0.4, 0.0)
    corner.step(240)
    t = corner.time
    corner.reset()
    assert corner.time == pytest.approx(t)
    np.testing.assert_allclose(corner.ground_truth()["base"][0], start[0], atol=1e-9)
    corner.reset(seed=5)
    assert np.linalg.norm(np.subtract(corner.ground_truth()["base"][0], start[0])) > 1e-3


@pytest.mark.parametrize("seed", range(6))
def test_start_pose_is_about_the_start_distance_from_the_box_and_roughly_facing_it(seed):
    world = make_world("platform", {"seed": seed})
    try:
        (x, y, _), orn = world.ground_truth()["base"]
        bx, by, _ = world.box_pose()[0]
        prm = world.params
        assert (
            abs(math.hypot(bx - x, by - y) - prm["start_distance"])
            <= prm["start_distance_spread"] + 1e-9
        )
        error = math.atan2(by - y, bx - x) - 2.0 * math.atan2(orn[2], orn[3])
        assert (
            abs(math.atan2(math.sin(error), math.cos(error))) <= prm["start_heading_spread"] + 1e-6
        )
        assert 2 <= len(world.obstacles) == prm["obstacle_count"] <= 4
    finally:
        world.close()


@pytest.mark.parametrize("seed", range(8))
def test_platform_obstacles_leave_the_stance_in_front_of_the_box_free(seed):
    world = make_world("platform", {"seed": seed})
    try:
        stance = np.array([world.params["platform_x"] - 0.8, 0.0])
        for body in world.obstacles:
            (lo, hi) = p.getAABB(body, physicsClientId=world.client)
            centre = 0.5 * (np.array(lo[:2]) + np.array(hi[:2]))
            assert np.linalg.norm(centre - stance) > 0.6
    finally:
        world.close()


def test_refused_joint_commands_change_nothing(corner):
    corner.command_joints(["arm_joint"], positions=[0.4])
    before = dict(corner.robot.modes)
    cases = {
        "unknown joint": (["elbow"], [0.1], [], []),
        "outside": (["arm_joint"], [1.5], [], []),
        "not finite": (["arm_joint", "palm_joint"], [0.1, math.nan], [], []),
        "beyond its limit": (["palm_joint"], [], [99.0], []),
        "driven by /cmd_vel": (["left_wheel_joint"], [], [1.0], []),
        "mimics arm_joint": (["arm_coupler_joint"], [0.1], [], []),
        "2 names but 1 position": (["arm_joint", "palm_joint"], [0.1], [], []),
        "duplicate": (["arm_joint", "arm_joint"], [0.1, 0.2], [], []),
    }
    for expected, (names, pos, vel, eff) in cases.items():
        reason = corner.command_joints(names, pos, vel, eff)
        assert reason is not None and expected in reason, (expected, reason)
    assert corner.robot.modes == before
    corner.step(240)
    q = dict(zip(*corner.joint_states()[:2]))
    assert q["arm_joint"] == pytest.approx(0.4, abs=0.01)


def test_parallel_linkage_keeps_the_palm_pitch_when_the_arm_moves(corner):
    for arm in (-0.6, 0.0, 0.7):
        corner.command_joints(["arm_joint", "palm_joint"], positions=[arm, 0.3])
        corner.step(480)
        q = dict(zip(*corner.joint_states()[:2]))
        assert q["arm_joint"] == pytest.approx(arm, abs=0.01)
        assert q["arm_coupler_joint"] == pytest.approx(-arm, abs=0.01)
        _, orn = corner.ground_truth()["palm"]
        pitch = p.getEulerFromQuaternion(orn)[1]
        assert -pitch == pytest.approx(0.3, abs=0.02)  # tips up = negative pitch about world y


def test_corner_geometry_matches_the_brief(corner):
    corner.update_params(FACING)
    corner.reset()
    base, _ = corner.ground_truth()["base"]
    palm, _ = corner.ground_truth()["palm"]
    # arm and palm at zero: pivot at (0.12 + 0.30, 0, 0.22), face centre 0.12 ahead of it
    np.testing.assert_allclose(np.subtract(palm, base), [0.54, 0.0, 0.22], atol=2e-3)
    box, _ = corner.box_pose()
    assert box[0] + corner.params["box_size_x"] / 2 == pytest.approx(
        corner.params["wall_x"], abs=1e-6
    )


def test_pressing_the_palm_face_on_the_box_loads_the_sensor_and_releasing_unloads_it():
    """Palm face turned toward the box (tips down), then driven against it and back."""
    arm = 0.3
    base_x = 2.3 - (0.12 + 0.30 * math.cos(arm)) - 0.3  # pivot 0.3 m before the box face
    world = make_world("corner", {**FACING, "start_distance": 2.4 - base_x})
    try:
        world.command_joints(["arm_joint"], positions=[arm])
        world.step(120)
        world.command_joints(["palm_joint"], positions=[-1.5])
        world.step(360)
        assert all(abs(w[2]) < 1.0 for w in world.palm_wrenches().values())
        world.command_base(0.15, 0.0)
        world.step(600)
        pressed = world.palm_wrenches()
        assert pressed["palm/heel"][2] + pressed["palm/tips"][2] < -5.0  # the face pushes: fz < 0
        world.command_base(-0.15, 0.0)
        world.step(240)
        world.palm_wrenches()  # the mean since the press, discarded
        world.step(24)
        assert all(abs(w[2]) < 1.0 for w in world.palm_wrenches().values())
    finally:
        world.close()


@pytest.mark.parametrize("mass", [0.5, 2.0])
def test_a_box_resting_on_the_level_palm_sinks_by_the_pads_stiffness(mass):
    """Each pad is `palm_pad_stiffness` pressed flat on a face: Bullet keeps four points per pad
    and applies the per-point value (stiffness / 4) at each (docs/simulator.md, palm pads)."""
    half = 0.04
    world = make_world(
        "corner",
        {**FACING, "box_size_x": 0.2, "box_size_y": 0.16, "box_size_z": 2 * half, "box_mass": mass},
    )
    try:
        world.step(240)
        pos, orn = world.ground_truth()["palm"]
        world.set_box_pose((pos[0], pos[1], pos[2] + half + 0.0005), orn)  # across heel and tips
        world.step(960)
        face_z = world.ground_truth()["palm"][0][2]  # palm_link: the face's centre
        sink = face_z - (world.box_pose()[0][2] - half)
        points = p.getContactPoints(
            bodyA=world.box, bodyB=world.robot.body, physicsClientId=world.client
        )
        assert len(points) == 2 * 4
        assert mass * 9.81 / sink == pytest.approx(2 * world.params["palm_pad_stiffness"], rel=0.02)
    finally:
        world.close()


def test_detection_noise_matches_its_covariance_and_grows_with_distance():
    params = world_params.defaults("corner")
    rng = np.random.default_rng(0)
    spreads = []
    for distance in (1.0, 4.0):
        samples = [
            noisy_detection([distance, 0.0, 0.0], [0, 0, 0, 1], [0, 0, 0], params, rng)
            for _ in range(2000)
        ]
        positions = np.array([s.position for s in samples])
        sigma_p, _ = detection_std(distance, params)
        np.testing.assert_allclose(positions.std(axis=0), sigma_p, rtol=0.08)
        np.testing.assert_allclose(samples[0].covariance[:3, :3], np.eye(3) * sigma_p**2)
        spreads.append(positions.std())
    assert spreads[1] > 2.0 * spreads[0]


def test_invalid_parameters_are_refused_with_a_reason_and_change_nothing(corner):
    before = dict(corner.params)
    assert "above the maximum" in corner.update_params({"box_mass": 50.0})
    assert "expected int" in corner.update_params({"scan_rays": 10.5})
    assert "scan_range_min" in corner.update_params({"scan_range_min": 0.9, "scan_range_max": 0.6})
    assert "unknown parameter" in corner.update_params({"gravity": 1.0})
    assert "needs the box tilted" in corner.update_params({"box_chock_position": 0.64})
    assert corner.params == before
    assert corner.update_params({"box_mass": 1.5}) is None and corner.params["box_mass"] == 1.5
    with pytest.raises(ValueError):
        make_world("platform", {"box_edge_offset": 0.05})


EXACT_ODOMETRY = {"odom_scale_error_left": 0.0, "odom_scale_error_right": 0.0, "odom_noise": 0.0}


def _base_xy_yaw(world) -> tuple[float, float, float]:
    (x, y, _), q = world.robot.base_pose()
    return x, y, quaternion_yaw(q)


@pytest.mark.parametrize(
    "scenario, pose", [("platform", (-0.7, -1.5, math.pi / 2)), ("corner", None)]
)
def test_the_wheels_roll_what_their_rotation_says(scenario, pose):
    """With odometry's modelled errors off, odometry is ground truth: no wheel slip or creep
    (a URDF cylinder, PyBullet's convex hull, rolled about 2 % farther; docs/simulator.md)."""
    world = make_world(scenario, EXACT_ODOMETRY)
    try:
        if pose:
            world.set_robot_pose(*pose)  # free floor ahead of it
        world.step(240)
        for linear, angular, seconds in ((0.3, 0.0, 1.0 / 0.3), (0.0, 0.8, math.pi / 0.8)):
            x0, y0, yaw0 = _base_xy_yaw(world)
            odo = world.robot.odometry
            ox, oy, oyaw = odo.x, odo.y, odo.yaw
            world.command_base(linear, angular)
            world.step(round(seconds * 240))
            world.command_base(0.0, 0.0)
            world.step(240)
            x1, y1, yaw1 = _base_xy_yaw(world)
            travelled = math.hypot(x1 - x0, y1 - y0)
            assert travelled == pytest.approx(
                math.hypot(odo.x - ox, odo.y - oy), abs=0.002 + 0.002 * travelled
            )
            turned = math.remainder(yaw1 - yaw0, math.tau)
            assert abs(math.remainder(turned - (odo.yaw - oyaw), math.tau)) < math.radians(0.3)
            assert travelled > 0.9 if linear else abs(turned) > math.radians(170.0)
    finally:
        world.close()


def test_odometry_covariance_matches_the_spread_of_its_noise():
    """The propagated pose covariance against 400 odometries fed the same wheel rotations."""
    params = dict(EXACT_ODOMETRY, odom_noise=0.02)
    steps = [(0.02, 0.02)] * 300 + [(0.01, 0.03)] * 300  # straight, then an arc to the left
    runs = [WheelOdometry(0.1, 0.58, np.random.default_rng(k)) for k in range(400)]
    for odo in runs:
        for left, right in steps:
            odo.update(left, right, 1.0 / 240.0, params)
    sample = np.cov(np.array([[o.x, o.y, o.yaw] for o in runs]).T)
    model = np.mean([o.covariance for o in runs], axis=0)
    np.testing.assert_allclose(np.diag(sample), np.diag(model), rtol=0.25)
    assert sample[1, 2] == pytest.approx(
        model[1, 2], rel=0.3
    )  # lateral error follows the heading's
    assert np.all(np.linalg.eigvalsh(model) > 0.0)
