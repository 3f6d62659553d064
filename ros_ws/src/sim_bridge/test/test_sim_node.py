"""The sim_bridge node in the corner scenario over real DDS, driven from this test process."""

import math
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import Twist
from sensor_msgs.msg import JointState

from palm_common.process import wait_until

sys.path.insert(0, str(Path(__file__).parent))  # the shared client beside this file
from sim_node_client import running_sim, yaw_of  # noqa: E402

pytestmark = pytest.mark.ros

FACING = {"start_bearing_spread": 0.0, "start_heading_spread": 0.0, "start_distance_spread": 0.0}
# The geometry these tests are written for (world_params' defaults), whatever corner.yaml's task
# box is: 0.2 m deep and 0.3 m tall (taller than the laser), upright against the wall at x = 2.5.
TEST_BOX = {
    "box_size_x": 0.2,
    "box_size_y": 0.25,
    "box_size_z": 0.3,
    "box_wall_gap": 0.0,
    "box_tilt": 0.0,
    "box_chock_position": 0.0,
}


@pytest.fixture(scope="module")
def corner(tmp_path_factory):
    yield from running_sim("corner", tmp_path_factory.mktemp("corner"), **TEST_BOX)


def test_robot_description_is_latched_and_names_every_joint(corner):
    assert wait_until(lambda: "/robot_description" in corner.latest, 10.0)
    urdf = corner.latest["/robot_description"].data
    assert wait_until(lambda: "/joint_states" in corner.latest, 10.0)
    for name in corner.latest["/joint_states"].name:
        assert f'joint name="{name}"' in urdf


def test_cmd_vel_moves_odom_and_ground_truth_consistently(corner):
    corner.reset(seed=3, **FACING, start_distance=2.0)
    start = corner.history["/sim/ground_truth/base"][0].pose
    drive = Twist()
    drive.linear.x, drive.angular.z = 0.3, 0.4
    corner.wait_sim(2.5, drive=drive)
    corner.wait_sim(1.5, drive=Twist())  # stop
    stopped = corner.now()

    def settled():
        stamps = [corner.latest[n].header.stamp for n in ("/odom", "/sim/ground_truth/base")]
        return min(s.sec + 1e-9 * s.nanosec for s in stamps) > stopped

    assert wait_until(settled, 20.0)
    end = corner.latest["/sim/ground_truth/base"].pose
    odom = corner.latest["/odom"].pose.pose
    yaw0 = yaw_of(start.orientation)
    dx, dy = end.position.x - start.position.x, end.position.y - start.position.y
    local = np.array(
        [math.cos(yaw0) * dx + math.sin(yaw0) * dy, -math.sin(yaw0) * dx + math.cos(yaw0) * dy]
    )
    assert np.linalg.norm(local) > 0.5
    np.testing.assert_allclose(
        [odom.position.x, odom.position.y], local, atol=0.03 + 0.05 * np.linalg.norm(local)
    )
    turned = yaw_of(end.orientation) - yaw0
    assert yaw_of(odom.orientation) == pytest.approx(turned, abs=0.05 + 0.05 * abs(turned))
    assert abs(corner.latest["/odom"].twist.twist.linear.x) < 0.02
    # The drift the wheel noise has built up is in the message: x, y, yaw, positive definite.
    cov = np.array(corner.latest["/odom"].pose.covariance).reshape(6, 6)[
        np.ix_([0, 1, 5], [0, 1, 5])
    ]
    assert np.all(np.linalg.eigvalsh(cov) > 0.0)


def test_laser_sees_the_box_and_the_side_walls_at_their_ranges(corner):
    corner.reset(**FACING, start_distance=1.5)
    scan = corner.latest["/scan"]
    angles = scan.angle_min + scan.angle_increment * np.arange(len(scan.ranges))
    ranges = np.array(scan.ranges)
    base_x = 2.4 - 1.5
    ahead = ranges[np.argmin(abs(angles))]
    assert ahead == pytest.approx(2.3 - (base_x + 0.05), abs=0.03)  # box face at x = 2.3
    for side in (math.pi / 2, -math.pi / 2):
        assert ranges[np.argmin(abs(angles - side))] == pytest.approx(
            2.5, abs=0.03
        )  # walls at y = +-2.5


def test_pressing_the_palm_on_the_box_raises_its_wrench_and_releasing_drops_it(corner):
    arm = 0.3
    base_x = 2.3 - (0.12 + 0.30 * math.cos(arm)) - 0.3
    corner.reset(**FACING, start_distance=2.4 - base_x)
    corner.command(arm_joint=arm)
    corner.wait_sim(0.5)
    corner.command(palm_joint=-1.5)
    corner.wait_sim(1.5)

    def force(sensor: str) -> float:
        return corner.latest[f"/palm/{sensor}/wrench"].wrench.force.z

    assert abs(force("heel")) < 1.0 and abs(force("tips")) < 1.0
    forward, back = Twist(), Twist()
    forward.linear.x, back.linear.x = 0.15, -0.15
    # the palm is 0.3 m short of the box; 0.15 m/s closes that in 2 s of sim time
    assert corner.drive_until(forward, lambda: force("heel") < -1.0, within=5.0), (
        f"no heel contact: {corner.latest['/palm/heel/wrench'].wrench.force}"
    )  # above the 1 N threshold
    assert corner.latest["/palm/heel/wrench"].header.frame_id == "palm_link"
    # backing off releases both sensors (the box may have leant onto the tips for a while)
    assert corner.drive_until(
        back, lambda: abs(force("heel")) < 1.0 and abs(force("tips")) < 1.0, within=5.0
    ), f"not released: heel {force('heel'):.2f} N, tips {force('tips'):.2f} N"


def test_detection_spread_grows_with_distance_and_matches_its_covariance(corner):
    spreads = []
    for distance in (1.0, 3.0):
        corner.reset(**FACING, start_distance=distance, detection_rate=50.0)
        assert wait_until(lambda: len(corner.history["/object/detection"]) >= 60, 20.0)
        samples = corner.history["/object/detection"][:60]
        xyz = np.array(
            [
                [m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]
                for m in samples
            ]
        )
        truth = np.array([distance, 0.0, 0.15])
        measured = np.sqrt(((xyz - xyz.mean(axis=0)) ** 2).mean())
        modelled = math.sqrt(
            np.mean([np.mean(np.array(m.pose.covariance)[[0, 7, 14]]) for m in samples])
        )
        assert measured == pytest.approx(modelled, rel=0.25)
        np.testing.assert_allclose(xyz.mean(axis=0), truth, atol=4 * modelled)
        assert samples[0].header.frame_id == "base_link"
        spreads.append(measured)
    assert spreads[1] > 1.5 * spreads[0]
    assert all(r.successful for r in corner.set_params(detection_rate=5.0))


def test_invalid_commands_and_parameters_are_refused(corner):
    corner.reset()
    corner.command(arm_joint=0.2)
    corner.wait_sim(1.0)
    held = corner.joints()["arm_joint"]
    assert held == pytest.approx(0.2, abs=0.02)
    corner.command(arm_joint=2.0)  # outside the limits
    corner.command(elbow_joint=0.1)  # unknown
    corner.command(arm_joint=math.nan)
    corner.joint_command.publish(JointState(name=["arm_joint", "palm_joint"], position=[0.5]))
    corner.wait_sim(1.0)
    assert corner.joints()["arm_joint"] == pytest.approx(held, abs=0.01)
    results = {
        "range": corner.set_params(real_time_factor=-1.0),
        "consistency": (
            corner.set_params(scan_range_max=0.6),
            corner.set_params(scan_range_min=0.9),
        )[1],
        "read-only": corner.set_params(scenario="platform"),
        "type": corner.set_params(box_mass="heavy"),
    }
    for label, result in results.items():
        assert not any(r.successful for r in result), label
        assert all(r.reason for r in result), label
    assert "scan_range_min" in results["consistency"][0].reason
    assert corner.set_params(box_mass=0.7, scan_range_max=10.0)[0].successful
    assert corner.now() > 0 and corner.call("/sim/reset").success  # still running


def test_pause_stops_sim_time_and_resume_restarts_it(corner):
    answer = corner.call("/sim/pause")
    assert answer.success
    # "paused at t = 12.345 s": to the millisecond, so the time itself is within 0.5 ms of it
    paused_at = float(answer.message.split("=")[1].split()[0])
    # the /clock messages already sent arrive (the last one at most a clock period before the pause)
    assert wait_until(lambda: corner.now() >= paused_at - 0.06, 10.0)
    time.sleep(0.5)  # no sim time passes while paused: nothing newer arrives
    assert corner.now() <= paused_at + 0.0005 + 1e-9
    assert corner.call("/sim/resume").success
    assert wait_until(lambda: corner.now() > paused_at + 0.5, 10.0)
