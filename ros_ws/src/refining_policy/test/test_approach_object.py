"""Table II: the approach-object policy's states, their transitions and via points."""

import math

import numpy as np
import pytest

from refining_policy.approach_object import (
    ApproachParams,
    ArrivalWatch,
    approach_reference,
    approach_state,
    front_pose,
)
from palm_common.angles import wrap

OBJ = (0.0, 0.0, 0.0)  # front face normal along +x: the robot approaches from +x
P = ApproachParams()


def test_far_state_drives_toward_object_to_via_distance():
    state, ref = approach_reference((2.2, 0.8, 0.3), OBJ)
    assert state == 1
    assert math.hypot(ref[0], ref[1]) == pytest.approx(1.5)
    # On the line between robot and object, facing the object.
    assert math.atan2(ref[1], ref[0]) == pytest.approx(math.atan2(0.8, 2.2))
    assert wrap(ref[2] - math.atan2(-ref[1], -ref[0])) == pytest.approx(0.0)


def test_near_state_goes_to_pose_directly_in_front():
    state, ref = approach_reference((1.2, 0.9, 0.0), OBJ)
    assert state == 2
    assert ref == pytest.approx((1.5, 0.0, -math.pi))


def test_corridor_state_goes_to_standoff():
    state, ref = approach_reference((1.5, 0.02, math.pi - 0.03), OBJ)
    assert state == 3
    assert ref == pytest.approx((0.6, 0.0, -math.pi))


def test_corridor_requires_facing_the_object():
    assert approach_state((1.5, 0.0, 0.0), OBJ) == 2


def test_states_follow_the_turn_drive_turn_sequence():
    """Executing each reference exactly (an ideal turn-drive-turn) visits 1, 2, 3 in order."""
    robot = (2.0, -1.0, 1.0)
    visited = []
    for _ in range(5):
        state, ref = approach_reference(robot, OBJ)
        visited.append(state)
        if visited.count(3) > 1:
            break
        robot = ref
    assert visited[:3] == [1, 2, 3]
    assert robot == pytest.approx(front_pose(OBJ, P.standoff))


def test_driving_from_via_to_standoff_stays_in_state_three():
    for x in np.linspace(1.5, 0.6, 20):
        assert approach_state((float(x), 0.01, math.pi), OBJ) == 3


def test_front_angle_turns_the_approach_side():
    p = ApproachParams(front_angle=math.pi)
    state, ref = approach_reference((-1.2, 0.5, 0.0), OBJ, p)
    assert state == 2 and ref == pytest.approx((-1.5, 0.0, 0.0), abs=1e-9)


def test_param_problems():
    assert ApproachParams().problems() == []
    assert ApproachParams(standoff=2.0).problems()


def test_policy_never_returns_to_an_earlier_via_point():
    # Turned out of the corridor while driving to the standoff: state 2 by the partition, but
    # having reached state 3 the reference stays the standoff pose.
    robot = (1.0, 0.05, math.pi - 0.4)
    assert approach_state(robot, OBJ) == 2
    state, ref = approach_reference(robot, OBJ, reached=3)
    assert state == 3 and ref == pytest.approx(front_pose(OBJ, P.standoff))


def test_arrival_is_the_controllers_report_about_the_latest_target():
    watch = ArrivalWatch()
    watch.report(10.0, "turn_drive_turn", True, 0.5)
    assert not watch.arrived  # no target sent yet
    watch.target_sent(10.0)
    watch.report(10.2, "turn_drive_turn", True, 0.5)
    assert not watch.arrived  # may be about the previous target, still in flight
    watch.report(12.0, "turn_drive_turn", False, 0.5)
    assert not watch.arrived  # seed 11: stalled 5 cm short, the base at rest
    watch.report(14.0, "turn_drive_turn", True, 0.5)
    assert watch.arrived
    watch.report(14.1, "reach", False, 0.5)
    assert watch.arrived  # the next controller's reports are about its own goal
    watch.target_sent(15.0)  # the estimate moved: a new goal
    assert not watch.arrived
    watch.report(15.6, "turn_drive_turn", False, 0.5)
    watch.report(16.0, "turn_drive_turn", True, 0.5)
    assert watch.arrived
    watch.report(16.1, "turn_drive_turn", False, 0.5)
    assert not watch.arrived  # driving again (it left its tolerance)
