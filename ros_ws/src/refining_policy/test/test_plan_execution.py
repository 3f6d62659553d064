"""Corner-robot plan execution: segment parsing and tracking with force regulation."""

import numpy as np
import pytest


from refining_policy.plan_execution import PlanExecutor, PlanGains, segments_from
from palm_common.angles import wrap

NAMES = ["base_wall_distance", "arm_joint", "palm_joint"]
# TILT-UP 10 deg, PUSH 3 cm, LIFT 0.1 rad, PUSH 1 cm (the shape of the paper's plan).
POINTS = [
    [0.30, 0.0, 0.0],
    [0.30, 0.0, 0.1745],
    [0.27, 0.0, 0.1745],
    [0.27, 0.1, 0.1745],
    [0.26, 0.1, 0.1745],
]


def test_segments_name_their_actions():
    segs = segments_from(NAMES, POINTS)
    assert [s.action for s in segs] == ["TILT-UP", "PUSH", "LIFT", "PUSH"]
    reordered = segments_from(
        ["palm_joint", "base_wall_distance", "arm_joint"], [[p[2], p[0], p[1]] for p in POINTS]
    )
    assert [s.action for s in reordered] == [s.action for s in segs]


@pytest.mark.parametrize(
    "names,points,match",
    [
        (["a", "b", "c"], POINTS, "plan joints"),
        (NAMES, POINTS[:1], "at least two"),
        (NAMES, [[0.3, 0, 0], [0.2, 0.1, 0]], "exactly one"),
        (NAMES, [[0.3, 0, 0], [float("nan"), 0, 0]], "NaN"),
    ],
)
def test_bad_plans_are_refused(names, points, match):
    with pytest.raises(ValueError, match=match):
        segments_from(names, points)


def test_tracks_every_segment_and_keeps_the_palm_pressed():
    """Plant: base moves by (v, w); joints follow targets; the box face is a spring (2000 N/m)
    whose position moves with the palm in PUSH (the box slides) once pressed."""
    gains = PlanGains()
    ex = PlanExecutor(gains)
    ex.reset(segments_from(NAMES, POINTS), (1.0, 2.0, 0.5))
    pose = [1.0 + 0.002 * np.cos(0.5), 2.0 + 0.002 * np.sin(0.5), 0.5]  # starts 2 mm into the box
    arm = palm = 0.0
    box_face = 0.0  # the face's position along the start heading, relative to the start
    dt, seen, low = 0.01, [], np.inf
    for _ in range(20000):
        s = (pose[0] - 1.0) * np.cos(0.5) + (pose[1] - 2.0) * np.sin(0.5)
        force = 2000.0 * max(0.0, s - box_face)
        box_face = max(box_face, s - 0.01)  # beyond 1 cm of squash the box slides along
        cmd = ex.step(tuple(pose), arm, palm, force, dt)
        if cmd.done:
            break
        if seen and seen[-1] == cmd.segment and cmd.progress < 0.99:
            low = min(low, force)
        seen.append(cmd.segment)
        pose = [
            pose[0] + cmd.v * np.cos(pose[2]) * dt,
            pose[1] + cmd.v * np.sin(pose[2]) * dt,
            wrap(pose[2] + cmd.w * dt),
        ]
        arm, palm = cmd.arm, cmd.palm
    assert cmd.done
    assert sorted(set(seen)) == [0, 1, 2, 3]
    assert low > 1.0  # contact kept mid-segment
    s = (pose[0] - 1.0) * np.cos(0.5) + (pose[1] - 2.0) * np.sin(0.5)
    assert s == pytest.approx(0.04, abs=0.01 + gains.max_force_offset)
    assert arm == pytest.approx(0.1) and palm == pytest.approx(0.1745)


def _run_to_the_end(ex: PlanExecutor, arm: float, palm: float, force: float = 5.0):
    """Joints follow their targets, the base its command; returns the first and last commands."""
    pose, first, dt = [0.0, 0.0, 0.0], None, 0.01
    for _ in range(20000):
        cmd = ex.step(tuple(pose), arm, palm, force, dt)
        first = first or cmd
        if cmd.done:
            return first, cmd
        pose[0] += cmd.v * dt
        arm, palm = cmd.arm, cmd.palm
    raise AssertionError("plan not finished")


def test_the_plan_starts_at_the_measured_joints_not_at_its_stale_start():
    """The guarded move raised the arm 7.5 mrad while the plan was computed (seed 11): the first
    arm command is the measured arm, not the plan's start (which dropped the palm off the box),
    and every segment keeps the plan's change from there."""
    ex = PlanExecutor(PlanGains())
    ex.reset(segments_from(NAMES, POINTS), (0.0, 0.0, 0.0))
    first, last = _run_to_the_end(ex, arm=0.0075, palm=-0.002)
    assert first.arm == pytest.approx(0.0075)
    assert first.palm == pytest.approx(
        -0.002, abs=PlanGains().joint_speed * 0.01
    )  # one step of TILT-UP ramp
    assert last.arm == pytest.approx(0.1 + 0.0075) and last.palm == pytest.approx(0.1745 - 0.002)


def test_a_plan_for_another_configuration_is_refused():
    ex = PlanExecutor(PlanGains())
    ex.reset(segments_from(NAMES, POINTS), (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="apart"):
        ex.step((0.0, 0.0, 0.0), PlanGains().max_start_offset + 0.01, 0.0, 5.0, 0.01)


def test_the_plan_under_way_resumes_when_reset_again_and_a_new_plan_starts_over():
    """The controller resets the executor whenever it (re)starts execute_plan, also after one
    refused cycle (a stale input under load): the same plan goes on where it was."""
    ex = PlanExecutor(PlanGains())
    plan = segments_from(NAMES, POINTS)
    ex.reset(plan, (0.0, 0.0, 0.0))
    arm = palm = 0.0
    for _ in range(100):  # 1 s into TILT-UP
        cmd = ex.step((0.0, 0.0, 0.0), arm, palm, 5.0, 0.01)
        arm, palm = cmd.arm, cmd.palm
    assert cmd.segment == 0 and palm > 0.1
    ex.reset(plan, (0.0, 0.0, 0.0))
    resumed = ex.step((0.0, 0.0, 0.0), arm, palm, 5.0, 0.01)
    assert resumed.segment == 0 and resumed.palm >= palm  # not back at the plan's start (0)
    _, last = _run_to_the_end(ex, arm, palm)
    assert last.palm == pytest.approx(0.1745)  # the anchor kept: no shift by the mid-plan joints
    ex.reset(segments_from(NAMES, POINTS), (0.0, 0.0, 0.0))  # a new plan message
    assert ex.step((0.0, 0.0, 0.0), 0.0, 0.0, 5.0, 0.01).progress < 0.1
