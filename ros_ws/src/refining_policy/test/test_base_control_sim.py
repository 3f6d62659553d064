"""Base controllers on the platform robot over DDS with the simulator (issue 5).

The test plays the policy (publishes /controller/mode, /controller/path, /controller/target in
odom) and judges by ground truth. The robot starts 3.6 m from the box, facing it, at about
x = -0.95 m: the floor behind the obstacle band (obstacle faces at x >= 0.42 m) is free for the
manoeuvres. Odometry's wheel-scale errors are set to zero so that ground truth measures the
controller, not the drift (the policy's estimator is what copes with drift); so is the wheel noise.
The simulated wheels roll what their rotation says (docs/simulator.md "Wheels"), so the
controller's tolerances hold in ground truth, not only in its own odometry frame.
"""

import math
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from palm_common.process import wait_until


sys.path.insert(0, str(Path(__file__).parent))  # the shared harness beside this file
from sim_harness import running  # noqa: E402
from palm_common.angles import wrap

pytestmark = pytest.mark.ros
SIM = {
    "start_distance": 3.6,
    "start_distance_spread": 0.0,
    "start_bearing_spread": 0.0,
    "start_heading_spread": 0.0,
    "real_time_factor": 2.0,
    "odom_scale_error_left": 0.0,
    "odom_scale_error_right": 0.0,
    "odom_noise": 0.0,
}
PALMS = ("left_palm", "right_palm")
CROSS_TRACK_TOLERANCE = 0.05  # m, docs/controller.md


@pytest.fixture
def probe(tmp_path):
    """A fresh simulator per test: each manoeuvre starts from the same free pose."""
    with running("platform", SIM, {}, int(os.environ["ROS_DOMAIN_ID"]), tmp_path, PALMS) as p:
        yield p


def truth_yaw(probe) -> float:
    r = probe.truth["base"][1]
    return math.atan2(r[1, 0], r[0, 0])


def odom_to_world(probe):
    """The map from odom to world (x, y, yaw), from the current odometry and ground truth."""
    ox, oy, oyaw = probe.odom
    (tx, ty, _), tyaw = probe.truth["base"][0], truth_yaw(probe)
    d = tyaw - oyaw
    c, s = math.cos(d), math.sin(d)

    def apply(x: float, y: float, yaw: float = 0.0) -> tuple[float, float, float]:
        dx, dy = x - ox, y - oy
        return tx + c * dx - s * dy, ty + s * dx + c * dy, wrap(yaw + d)

    return apply


def settle(probe) -> None:
    """Hold until ground truth shows the base at rest (bounded)."""
    probe.send_mode("hold")
    n = len(probe.base_track)
    assert wait_until(lambda: len(probe.base_track) > n + 20, 20.0)

    def resting() -> bool:
        recent = np.array(probe.base_track[-10:])
        return bool(np.ptp(recent[:, 0]) + np.ptp(recent[:, 1]) < 1e-3)

    assert wait_until(resting, 20.0)


def distance_to_polyline(p: np.ndarray, pts: np.ndarray) -> float:
    a, b = pts[:-1], pts[1:]
    d = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
    return float(np.min(np.linalg.norm(a + t[:, None] * d - p, axis=1)))


def test_follow_path_tracks_an_arc_within_the_documented_tolerance(probe):
    settle(probe)
    to_world = odom_to_world(probe)
    x, y, yaw = probe.odom
    # A 120 deg left arc of radius 1.0 m from the current pose (1.9 m of path).
    s = np.linspace(0.0, math.radians(120.0), 80)
    local = np.column_stack([np.sin(s), 1.0 - np.cos(s)])
    c, sn = math.cos(yaw), math.sin(yaw)
    path = np.column_stack(
        [x + c * local[:, 0] - sn * local[:, 1], y + sn * local[:, 0] + c * local[:, 1]]
    )
    world = np.array([to_world(px, py)[:2] for px, py in path])
    start, odom_start = len(probe.base_track), len(probe.odom_track)
    probe.send_path(path)
    probe.send_mode("follow_path")
    assert wait_until(lambda: probe.mode_status("follow_path", True), 90.0), probe.values()
    settle(probe)
    track = np.array(probe.base_track[start:])[:, :2]
    odom = np.array(probe.odom_track[odom_start:])[:, :2]
    assert len(track) > 50 and len(odom) > 50  # both streams arrived all the way (50 Hz sim)
    truth_error = max(distance_to_polyline(p, world) for p in track)
    odom_error = max(distance_to_polyline(p, path) for p in odom)
    print(
        f"follow_path arc R 1.0 m, 1.9 m long: max cross-track {odom_error * 100:.1f} cm in "
        f"odometry, {truth_error * 100:.1f} cm in ground truth; end "
        f"{np.linalg.norm(track[-1] - world[-1]) * 100:.1f} cm from the last pose"
    )
    assert odom_error < CROSS_TRACK_TOLERANCE
    assert truth_error < CROSS_TRACK_TOLERANCE
    assert np.linalg.norm(odom[-1] - path[-1]) < 0.10 + 0.01  # path_goal_tolerance (+ noise)


def test_turn_drive_turn_ends_within_2cm_2deg(probe):
    settle(probe)
    to_world = odom_to_world(probe)
    x, y, yaw = probe.odom
    # 1.5 m away, 70 deg to the left of the heading, final yaw turned 100 deg further left.
    bearing = yaw + math.radians(70.0)
    goal = (
        x + 1.5 * math.cos(bearing),
        y + 1.5 * math.sin(bearing),
        wrap(yaw + math.radians(170.0)),
    )
    gx, gy, gyaw = to_world(*goal)
    probe.send_target(
        "odom",
        (goal[0], goal[1], 0.0),
        np.array(
            [
                [math.cos(goal[2]), -math.sin(goal[2]), 0],
                [math.sin(goal[2]), math.cos(goal[2]), 0],
                [0, 0, 1],
            ]
        ),
    )
    probe.send_mode("turn_drive_turn")
    assert wait_until(lambda: probe.mode_status("turn_drive_turn", True), 90.0), probe.values()
    settle(probe)
    ox, oy, oyaw = probe.odom
    (tx, ty, _), tyaw = probe.truth["base"][0], truth_yaw(probe)
    odom_errors = math.hypot(ox - goal[0], oy - goal[1]), abs(math.degrees(wrap(oyaw - goal[2])))
    truth_errors = math.hypot(tx - gx, ty - gy), abs(math.degrees(wrap(tyaw - gyaw)))
    print(
        f"turn_drive_turn 1.5 m: odometry {odom_errors[0] * 100:.2f} cm, {odom_errors[1]:.2f} deg; "
        f"ground truth {truth_errors[0] * 100:.2f} cm, {truth_errors[1]:.2f} deg from the goal"
    )
    assert odom_errors[0] < 0.02 and odom_errors[1] < 2.0
    assert truth_errors[0] < 0.02 and truth_errors[1] < 2.0
