"""The controller's cycle (no DDS): mode dispatch and the safety rules of docs/controller.md."""
from pathlib import Path

import numpy as np
import pytest

from refining_policy.controllers_loop import ERROR, OK, ControlLoop, LoopSettings

URDF = Path(__file__).resolve().parents[2] / "sim_bridge" / "urdf" / "platform_robot.urdf"
DT = 0.01


@pytest.fixture
def loop():
    lp = ControlLoop(LoopSettings())
    lp.set_robot(URDF.read_text())
    return lp


def feed(lp, t, q=None, wrench=-3.0):
    q = np.full(lp.kin.dof, 0.1) if q is None else q
    lp.on_joint_state(lp.kin.joint_names, list(q), t)
    lp.on_odom(0.0, 0.0, 0.0, t)
    for palm in lp.kin.palms:
        for sensor in ("heel", "tips"):
            lp.on_wrench(palm.name, sensor, wrench, t)


def assert_holding(out, q):
    assert out.level == ERROR and out.v == 0.0 and out.w == 0.0
    assert np.allclose(out.joint_positions, q)


def test_no_description_is_an_error():
    out = ControlLoop(LoopSettings()).step(0.0, DT)
    assert out.level == ERROR and "robot_description" in out.message and out.joint_names == []


def test_unknown_mode_stops_and_says_why_until_a_known_mode(loop):
    feed(loop, 0.0)
    loop.set_mode("turn_drive_turn")
    loop.set_target("odom", (2.0, 1.0, 0.0), (0, 0, 0, 1))
    assert loop.step(0.0, DT).v != 0.0 or loop.step(0.01, DT).w != 0.0
    loop.set_mode("dance")
    out = loop.step(0.02, DT)
    assert_holding(out, np.full(loop.kin.dof, 0.1))
    assert "unknown mode 'dance'" in out.message
    loop.set_mode("hold")
    assert loop.step(0.03, DT).level == OK


@pytest.mark.parametrize("frame,position,quat,reason", [
    ("map", (1, 0, 1), (0, 0, 0, 1), "frame 'map'"),
    ("odom", (float("nan"), 0, 1), (0, 0, 0, 1), "NaN"),
    ("base_link", (1, 0, 1), (0, 0, 0, 0), "zero quaternion"),
])
def test_bad_target_refused(loop, frame, position, quat, reason):
    feed(loop, 0.0)
    loop.set_mode("reach")
    loop.set_target(frame, position, quat)
    out = loop.step(0.0, DT)
    assert_holding(out, np.full(loop.kin.dof, 0.1))
    assert reason in out.values["reason"]


def test_stale_joint_states_and_wrench_hold(loop):
    feed(loop, 0.0)
    loop.set_mode("guarded_move")
    loop.set_target("base_link", (0.75, 0.0, 0.9), (0, 0, 0, 1))
    assert loop.step(0.1, DT).level == OK
    out = loop.step(0.7, DT)                         # nothing for 0.7 s > input_timeout
    assert_holding(out, np.full(loop.kin.dof, 0.1))
    assert "stale /joint_states" in out.message
    loop.on_joint_state(loop.kin.joint_names, [0.1] * loop.kin.dof, 0.8)
    loop.on_odom(0.0, 0.0, 0.0, 0.8)
    out = loop.step(0.8, DT)
    assert out.level == ERROR and "wrench" in out.message
    feed(loop, 0.9)
    assert loop.step(0.9, DT).level == OK            # recovers by itself


def test_nan_joint_state_refused(loop):
    feed(loop, 0.0)
    q = [0.1] * loop.kin.dof
    q[3] = float("nan")
    loop.on_joint_state(loop.kin.joint_names, q, 0.05)
    out = loop.step(0.05, DT)
    assert out.level == ERROR and "NaN" in out.message


def test_commands_stay_within_urdf_limits(loop):
    q = np.clip(np.full(loop.kin.dof, 0.1), loop.kin.lower, loop.kin.upper)
    feed(loop, 0.0, q)
    loop.set_mode("reach")
    loop.set_target("base_link", (3.0, 0.0, 3.0), (0, 0, 0, 1))   # far out of reach
    for i in range(200):
        out = loop.step(i * DT, DT)
        assert out.level == OK
        assert np.all(out.joint_positions >= loop.kin.lower - 1e-12)
        assert np.all(out.joint_positions <= loop.kin.upper + 1e-12)
        assert np.all(np.abs(out.joint_positions - q) <= loop.settings.max_joint_lead + 1e-12)
        q = out.joint_positions
        feed(loop, (i + 1) * DT, q)
    assert out.values["converged"] is False


def test_arm_controllers_hand_over_the_commanded_joints_and_keep_their_memory(loop):
    # The measured joints lag the commands (a stale /joint_states): a new target or the next arm
    # controller must continue from the last command, not jump back to the measured joints.
    q_measured = np.full(loop.kin.dof, 0.1)
    feed(loop, 0.0, q_measured, wrench=-2.0)
    loop.set_mode("guarded_move")
    loop.set_target("base_link", (0.75, 0.0, 0.9), (0, 0, 0, 1))
    first = loop.step(0.0, DT).joint_positions
    loop.set_target("base_link", (0.751, 0.0, 0.9), (0, 0, 0, 1))   # the policy's refined estimate
    second = loop.step(0.01, DT).joint_positions
    lead = np.abs(second - q_measured).max()
    assert lead > np.abs(first - q_measured).max() > 0.0   # kept integrating: not restarted
    assert loop.controllers["guarded_move"].touched == {"left_palm", "right_palm"}  # latch kept
    loop.set_mode("lift")
    loop.set_target("base_link", (0.75, 0.0, 1.02), (0, 0, 0, 1))
    handed = loop.step(0.02, DT).joint_positions
    assert np.abs(handed - second).max() < lead   # continues from the command, not from q_measured
