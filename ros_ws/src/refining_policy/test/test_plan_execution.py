"""Corner-robot plan execution: segment parsing and tracking with force regulation."""
import numpy as np
import pytest

from refining_policy.base_control import wrap
from refining_policy.plan_execution import PlanExecutor, PlanGains, segments_from

NAMES = ["wall_distance", "arm_joint", "palm_joint"]
# TILT-UP 10 deg, PUSH 3 cm, LIFT 0.1 rad, PUSH 1 cm (the shape of the paper's plan).
POINTS = [[0.30, 0.0, 0.0], [0.30, 0.0, 0.1745], [0.27, 0.0, 0.1745], [0.27, 0.1, 0.1745], [0.26, 0.1, 0.1745]]


def test_segments_name_their_actions():
    segs = segments_from(NAMES, POINTS)
    assert [s.action for s in segs] == ["TILT-UP", "PUSH", "LIFT", "PUSH"]
    reordered = segments_from(["palm_joint", "wall_distance", "arm_joint"], [[p[2], p[0], p[1]] for p in POINTS])
    assert [s.action for s in reordered] == [s.action for s in segs]


@pytest.mark.parametrize("names,points,match", [
    (["a", "b", "c"], POINTS, "plan joints"),
    (NAMES, POINTS[:1], "at least two"),
    (NAMES, [[0.3, 0, 0], [0.2, 0.1, 0]], "exactly one"),
    (NAMES, [[0.3, 0, 0], [float("nan"), 0, 0]], "NaN"),
])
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
    box_face = 0.0   # the face's position along the start heading, relative to the start
    dt, seen, low = 0.01, [], np.inf
    for _ in range(20000):
        s = (pose[0] - 1.0) * np.cos(0.5) + (pose[1] - 2.0) * np.sin(0.5)
        force = 2000.0 * max(0.0, s - box_face)
        box_face = max(box_face, s - 0.01)       # beyond 1 cm of squash the box slides along
        cmd = ex.step(tuple(pose), arm, palm, force, dt)
        if cmd.done:
            break
        if seen and seen[-1] == cmd.segment and cmd.progress < 0.99:
            low = min(low, force)
        seen.append(cmd.segment)
        pose = [pose[0] + cmd.v * np.cos(pose[2]) * dt, pose[1] + cmd.v * np.sin(pose[2]) * dt,
                wrap(pose[2] + cmd.w * dt)]
        arm, palm = cmd.arm, cmd.palm
    assert cmd.done
    assert sorted(set(seen)) == [0, 1, 2, 3]
    assert low > 1.0   # contact kept mid-segment
    s = (pose[0] - 1.0) * np.cos(0.5) + (pose[1] - 2.0) * np.sin(0.5)
    assert s == pytest.approx(0.04, abs=0.01 + gains.max_force_offset)
    assert arm == pytest.approx(0.1) and palm == pytest.approx(0.1745)
