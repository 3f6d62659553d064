"""The controller's cycle (no DDS): mode dispatch and the safety rules of docs/controller.md."""
from pathlib import Path

import numpy as np
import pytest

from refining_policy.controllers_loop import ERROR, OK, ControlLoop, LoopSettings

URDF = Path(__file__).resolve().parents[2] / "sim_bridge" / "urdf" / "platform_robot.urdf"
CORNER_URDF = URDF.with_name("corner_robot.urdf")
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
    commanded = loop.step(0.1, DT)
    assert commanded.level == OK
    out = loop.step(0.7, DT)                         # nothing for 0.7 s > input_timeout
    assert_holding(out, commanded.joint_positions)   # the last command, not the measured joints
    assert "stale /joint_states" in out.message
    loop.on_joint_state(loop.kin.joint_names, [0.1] * loop.kin.dof, 0.8)
    loop.on_odom(0.0, 0.0, 0.0, 0.8)
    out = loop.step(0.8, DT)
    assert out.level == ERROR and "wrench" in out.message
    assert_holding(out, commanded.joint_positions)
    feed(loop, 0.9)
    assert loop.step(0.9, DT).level == OK            # recovers by itself


def test_a_refused_cycle_does_not_restart_the_running_controller(loop):
    """Stale inputs under load hold the robot; the controller then goes on where it was (the
    guarded move keeps its touch latch, turn-drive-turn its phase) instead of starting over."""
    feed(loop, 0.0, wrench=-2.0)
    loop.set_mode("guarded_move")
    loop.set_target("base_link", (0.75, 0.0, 0.9), (0, 0, 0, 1))
    before = loop.step(0.0, DT).joint_positions
    assert loop.controllers["guarded_move"].touched == {"left_palm", "right_palm"}
    assert loop.step(0.7, DT).level == ERROR         # stale: held
    feed(loop, 0.8, wrench=0.0)                      # back, with the touch dipping this sample
    after = loop.step(0.8, DT)
    # The touch latch survives the hold (restarted, the move would push on toward the box).
    assert after.level == OK and loop.controllers["guarded_move"].touched == {"left_palm", "right_palm"}
    assert np.abs(after.joint_positions - before).max() < loop.settings.max_joint_lead


def test_a_refused_cycle_leaves_the_corner_guarded_move_in_its_lift_phase():
    """Restarted in its lift phase, the corner guarded move went back to `set` and lowered the
    arm to the approach height: off the box's edge. After a hold it must go on lifting."""
    lp = ControlLoop(LoopSettings())
    lp.set_robot(CORNER_URDF.read_text())
    q, pose, t = np.zeros(lp.kin.dof), np.zeros(3), 0.0

    def feed_corner(force: float) -> None:
        lp.on_joint_state(lp.kin.joint_names, list(q), t)
        lp.on_odom(*pose, t)
        for sensor in ("heel", "tips"):
            lp.on_wrench("palm", sensor, -0.5 * force, t)

    lp.set_mode("guarded_move")
    lp.set_target("odom", (0.5, 0.0, 0.05), (0, 0, 0, 1))   # the box's edge ahead
    for _ in range(5000):   # a perfect robot: joints and base do what they are told
        feed_corner(0.0)
        out = lp.step(t, DT)
        q = np.array(out.joint_positions)
        pose += DT * np.array([out.v * np.cos(pose[2]), out.v * np.sin(pose[2]), out.w])
        t += DT
        if lp.corner_guard.phase == "lift":
            break
    assert lp.corner_guard.phase == "lift"
    arm = q[lp.kin.joint_names.index("arm_joint")]
    assert lp.step(t + 1.0, DT).level == ERROR        # stale inputs: held
    t += 1.1
    feed_corner(2.0)                                  # then back, touching
    out = lp.step(t, DT)
    assert out.level == OK and lp.corner_guard.phase == "lift"
    assert out.joint_positions[lp.kin.joint_names.index("arm_joint")] >= arm - 1e-3   # not lowered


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
