"""The physics core's outputs over a short seeded run, pinned against values recorded before the
per-step bookkeeping was optimised: odometry pose, covariance and twist variance, mean palm
wrenches (noise included), joint states, laser ranges and detections, in both scenarios.

A change that moves them is a change of the simulator's behaviour, not an optimisation. Re-record
(after checking the change is meant) with `python ros_ws/src/sim_bridge/test/test_core_pinned.py`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from sim_bridge.worlds import make_world

PINNED = Path(__file__).with_name("core_pinned.json")
# The solver setting the values were recorded with (PyBullet's default then), so the pin checks
# the bookkeeping whatever the world's default `solver_iterations` is.
RECORDED_WITH = {"solver_iterations": 50}


def _corner_run(params: dict) -> list[dict]:
    """The palm face pressed on the box and released (test_physics_core's press), while the
    base drives and turns, with an effort-controlled palm in between."""
    arm = 0.3
    base_x = 2.3 - (0.12 + 0.30 * math.cos(arm)) - 0.3
    world = make_world(
        "corner",
        {
            **params,
            "start_bearing_spread": 0.0,
            "start_heading_spread": 0.0,
            "start_distance_spread": 0.0,
            "start_distance": 2.4 - base_x,
            "seed": 4,
        },
    )
    phases = [
        ((0.0, 0.0), (["arm_joint"], [arm], [], []), 120),
        ((0.0, 0.3), (["palm_joint"], [-1.5], [], []), 120),
        ((0.0, -0.3), None, 120),
        ((0.15, 0.0), None, 600),
        ((0.0, 0.0), (["palm_joint"], [], [], [-2.0]), 60),
        ((-0.15, 0.2), (["palm_joint"], [], [0.5], []), 240),
    ]
    return _record(world, phases)


def _platform_run(params: dict) -> list[dict]:
    """A drive with turns while both arms move, one wrist under effort control."""
    world = make_world("platform", {**params, "seed": 3})
    phases = [
        (
            (0.3, 0.0),
            (["left_shoulder_pitch_joint", "right_elbow_joint"], [-1.0, 2.0], [], []),
            240,
        ),
        ((0.2, 0.6), (["left_wrist_yaw_joint"], [], [], [1.5]), 240),
        ((0.0, -0.8), (["right_shoulder_roll_joint"], [], [0.4], []), 240),
    ]
    return _record(world, phases)


def _record(world, phases) -> list[dict]:
    """Readings every 24 steps (wrench means over them), a scan and a detection every 96."""
    out = []
    try:
        for (linear, angular), joints, steps in phases:
            world.command_base(linear, angular)
            if joints:
                assert world.command_joints(*joints) is None
            for k in range(steps // 24):
                world.step(24)
                odo = world.robot.odometry
                names, q, qd, effort = world.joint_states()
                row = {
                    "odom": [odo.x, odo.y, odo.yaw, odo.linear, odo.angular],
                    "covariance": np.asarray(odo.covariance, dtype=float).ravel().tolist(),
                    "twist_variance": list(odo.twist_variance),
                    "wrench": {n: [float(v) for v in w] for n, w in world.palm_wrenches().items()},
                    "joints": dict(zip(names, map(list, zip(q, qd, effort)))),
                }
                if k % 4 == 3:
                    row["scan"] = world.scan().tolist()
                    detection = world.detect()
                    row["detection"] = (
                        None
                        if detection is None
                        else (detection.position.tolist() + detection.orientation.tolist())
                    )
                out.append(row)
    finally:
        world.close()
    return out


RUNS = {"corner": _corner_run, "platform": _platform_run}


def _flatten(value) -> list[float]:
    if isinstance(value, dict):
        return [x for key in sorted(value) for x in _flatten(value[key])]
    if isinstance(value, list):
        return [x for item in value for x in _flatten(item)]
    return [math.nan if value is None else float(value)]


@pytest.mark.parametrize("scenario", sorted(RUNS))
def test_a_seeded_run_reproduces_its_pinned_outputs(scenario):
    expected = json.loads(PINNED.read_text())[scenario]
    actual = RUNS[scenario](RECORDED_WITH)
    assert len(actual) == len(expected)
    for k, (got, want) in enumerate(zip(actual, expected)):
        assert got.keys() == want.keys(), k
        for key in want:
            np.testing.assert_allclose(
                _flatten(got[key]),
                _flatten(want[key]),
                rtol=0.0,
                atol=1e-9,
                equal_nan=True,
                err_msg=f"row {k} {key}",
            )


def test_the_pinned_runs_touch_and_drive():
    """The pin covers the cases it is for: pads pressed, the base moved and drifted."""
    pinned = json.loads(PINNED.read_text())
    corner = pinned["corner"]
    assert (
        min(row["wrench"]["palm/heel"][2] + row["wrench"]["palm/tips"][2] for row in corner) < -5.0
    )
    for rows in pinned.values():
        assert math.hypot(*rows[-1]["odom"][:2]) > 0.1 and rows[-1]["covariance"][0] > 0.0


if __name__ == "__main__":
    PINNED.write_text(
        json.dumps({name: run(RECORDED_WITH) for name, run in RUNS.items()}, indent=None) + "\n"
    )
    print(f"recorded {PINNED}")
