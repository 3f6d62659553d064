"""The policy core (no DDS) against a controller that refuses, and a world that is reset or whose
clock jumps (issue 17): a refusal is repaired by sending mode and target again or ends the trial
with the controller's reason, whenever it comes; a reset, a time jump or a teleport ends the trial
with a named outcome."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))  # the scripted scene beside this file
from test_policy_core import DT, platform  # noqa: E402

REFUSED = {
    "mode": "turn_drive_turn",
    "converged": "false",
    "fault": "command",
    "reason": "target frame '' refused (must be odom or base_link)",
}


def in_approach_object(**params):
    scene = platform(box_size_y=0.2, **params)
    scene.pose = (-0.6, 0.3, 0.0)
    scene.start()
    scene.into("approach_object")
    scene.status = {"mode": "turn_drive_turn", "converged": "false"}
    for _ in range(3):
        assert scene.cycle().target is None  # the via pose went out once
    return scene


@pytest.mark.parametrize("after_cycles", [0, 1, 4, 9])
def test_a_refused_target_is_sent_again_at_the_next_cycle_whenever_it_comes(after_cycles):
    scene = in_approach_object()
    sent = scene.core.trial.sent_target
    for _ in range(after_cycles):
        scene.cycle()
    scene.status = dict(REFUSED)
    out = scene.cycle()
    assert out.mode == "turn_drive_turn" and out.target == sent  # mode and target again
    assert (
        "warning",
        "controller error (command): target frame '' refused (must be odom or base_link); "
        "sending mode and target again",
    ) in out.logs
    assert scene.cycle().target == sent and not scene.cycle().logs  # each cycle, logged once
    scene.status = {"mode": "turn_drive_turn", "converged": "false"}  # the controller took it
    out = scene.cycle()
    assert out.target is None and out.result is None and scene.core.state_name == "approach_object"


def test_a_refusal_that_ended_within_the_cycle_is_still_logged():
    scene = in_approach_object()
    scene.t += 0.1
    scene.wall_time += 0.1
    inputs = scene.inputs()
    inputs.status = [
        {
            "mode": "turn_drive_turn",
            "converged": "false",
            "fault": "command",
            "reason": "unknown mode 'dance'",
        },
        {"mode": "turn_drive_turn", "converged": "false"},
    ]
    out = scene.core.step(scene.t, inputs)
    assert any("unknown mode 'dance'" in text for _, text in out.logs) and out.result is None


def test_a_refusal_that_persists_ends_the_trial_with_the_controllers_reason():
    scene = in_approach_object(controller_error_timeout=0.5)
    scene.status = dict(REFUSED)
    out = scene.run_until(lambda o: o.result is not None, cycles=8)
    assert (
        out.result["outcome"] == "controller_error"
        and out.result["failure_state"] == "approach_object"
    )
    assert out.result["reason"].startswith("controller command error for 0.")
    assert out.result["reason"].endswith("target frame '' refused (must be odom or base_link)")
    assert out.mode == "hold" and out.stop_base


def test_a_burst_of_different_refusals_is_one_run_bounded_from_its_first():
    scene = in_approach_object(controller_error_timeout=0.5)
    reasons = [
        "unknown mode 'x'",
        "target frame 'map' refused",
        "target has NaN/inf or a zero quaternion",
    ]
    for k in range(8):
        scene.status = {**REFUSED, "reason": reasons[k % 3]}
        out = scene.cycle()
        if out.result is not None:
            break
    assert out.result["outcome"] == "controller_error" and k == 5


def test_a_stale_input_error_gets_the_sensor_timeout_and_a_failed_controller_the_error_timeout():
    scene = in_approach_object(controller_error_timeout=0.3, sensor_timeout=1.0)
    scene.status = {
        "mode": "turn_drive_turn",
        "converged": "false",
        "fault": "input",
        "reason": "stale /odom (none within 0.5 s)",
    }
    for _ in range(9):
        out = scene.cycle()
        assert out.result is None and out.target is None  # not repaired by sending: it is late data
    scene.status = {
        "mode": "guarded_move",
        "converged": "false",
        "fault": "controller",
        "reason": "corner guarded move: no touch within 0.30 rad of arm rise",
    }
    out = scene.cycle()  # a new kind of error in the same run: bounded from the run's start
    assert out.result["outcome"] == "controller_error"
    assert out.result["reason"].endswith("no touch within 0.30 rad of arm rise")


def test_a_controller_that_lost_its_target_is_sent_it_again():
    scene = in_approach_object()  # e.g. the controller was restarted
    sent = scene.core.trial.sent_target
    scene.status = {
        "mode": "turn_drive_turn",
        "converged": "false",
        "fault": "reference",
        "reason": "turn_drive_turn without a /controller/target",
    }
    out = scene.cycle()
    assert out.mode == "turn_drive_turn" and out.target == sent


def test_sim_time_going_back_ends_the_trial():
    scene = in_approach_object()
    scene.t -= 30.0  # a new simulator
    out = scene.cycle()
    assert out.result["outcome"] == "clock_jump" and out.mode == "hold" and out.stop_base
    assert out.result["reason"].startswith("sim time went back from")


def test_sim_time_jumping_faster_than_any_simulator_ends_the_trial_a_stall_does_not():
    scene = in_approach_object()
    scene.wall_time += 1.0  # this process stalled 1 s: 3 s of sim time at 3x is no jump
    scene.t += 2.9
    assert scene.cycle().result is None
    scene.t += 60.0  # 60 s of sim time in one cycle's 0.1 s wall
    out = scene.cycle()
    assert (
        out.result["outcome"] == "clock_jump" and "jumped 60.10 s in 0.10 s" in out.result["reason"]
    )


def test_odometry_jumping_to_zero_at_a_reset_ends_the_trial():
    scene = platform(box_size_y=0.2, odom_jump=0.1)
    scene.pose = (-0.6, 0.3, 0.0)
    scene.start()
    scene.into("approach_object")
    assert scene.cycle().result is None
    scene.pose = (0.0, 0.0, 0.0)  # /sim/reset: odometry starts again from zero
    out = scene.cycle()
    assert out.result["outcome"] == "odom_jump" and out.mode == "hold" and out.stop_base
    assert (
        "odometry jumped 0.67 m in 0.02 s, from (-0.60, 0.30) to (0.00, 0.00)"
        in out.result["reason"]
    )


def test_a_reset_just_before_the_start_is_no_jump_of_the_trial():
    """The next trial of a graph kept up: the simulator was reset, and the start comes before
    the policy's next cycle has taken the odometry from zero."""
    scene = platform(box_size_y=0.2, odom_jump=0.1)
    scene.pose = (-0.6, 0.3, 0.0)
    for _ in range(6):
        scene.cycle()
    scene.pose = (0.0, 0.0, 0.0)  # /sim/reset
    scene.t += DT
    ok, message = scene.core.start(scene.t, scene.inputs())
    assert ok, message
    for _ in range(5):
        assert scene.cycle().result is None
    assert scene.core.running


def test_a_reset_whose_odometry_arrives_after_the_start_is_no_jump_of_the_trial():
    """As above, but the start came before any odometry from zero reached the policy, and at a
    sim time before the last odometry's stamp (the policy's clock lags its streams)."""
    scene = platform(box_size_y=0.2, odom_jump=0.1)
    scene.pose = (-0.6, 0.3, 0.0)
    for _ in range(6):
        scene.cycle()
    ok, message = scene.core.start(scene.t - 0.01)
    assert ok, message
    scene.pose = (0.0, 0.0, 0.0)  # /sim/reset: its samples come after the start
    for _ in range(5):
        assert scene.cycle().result is None
    assert scene.core.running
    scene.pose = (0.6, 0.3, 0.0)  # and a jump within the trial still ends it
    assert scene.cycle().result["outcome"] == "odom_jump"


def test_odometry_driving_at_the_bases_speed_or_spaced_by_a_stall_is_no_jump():
    scene = platform(box_size_y=0.2, odom_jump=0.1)
    scene.pose = (-0.6, 0.3, 0.0)
    scene.start()
    scene.into("approach_object")
    for _ in range(5):  # 0.5 m/s: 5 cm a cycle
        scene.pose = (scene.pose[0] + 0.05, scene.pose[1], 0.0)
        assert scene.cycle().result is None
    scene.silent = {"odom"}
    for _ in range(10):
        scene.cycle()
    scene.silent = set()
    scene.pose = (scene.pose[0] + 0.5, scene.pose[1], 0.0)  # 1 s without odometry, 0.5 m driven
    assert scene.cycle().result is None
