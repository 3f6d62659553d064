"""Base controllers on a unicycle plant: path following and turn-drive-turn (Table I)."""

import numpy as np
import pytest

from refining_policy.base_control import (
    BaseLimits,
    MotionWindow,
    PathFollower,
    PathGains,
    TurnDriveTurn,
    TurnDriveTurnGains,
    limit,
)
from palm_common.angles import wrap

DT = 0.01
LIMITS = BaseLimits()


def drive(pose, v, w):
    x, y, yaw = pose
    return (x + v * np.cos(yaw) * DT, y + v * np.sin(yaw) * DT, wrap(yaw + w * DT))


def distance_to_polyline(p, pts):
    best = np.inf
    for a, b in zip(pts[:-1], pts[1:]):
        d = b - a
        t = np.clip((p - a) @ d / (d @ d), 0, 1)
        best = min(best, np.linalg.norm(a + t * d - p))
    return best


def test_follows_a_curved_path_within_5cm():
    s = np.linspace(0, np.pi, 60)
    pts = np.column_stack([1.5 * np.sin(s), 1.5 * (1 - np.cos(s))])  # half circle, r = 1.5 m
    follower = PathFollower(PathGains())
    follower.reset(pts)
    pose, prev, worst = (0.0, 0.0, 0.0), (0.0, 0.0), 0.0
    for _ in range(3000):
        cmd = follower.step(pose, DT)
        if cmd.converged:
            break
        prev = limit(cmd.v, cmd.w, prev, LIMITS, DT)
        pose = drive(pose, *prev)
        worst = max(worst, distance_to_polyline(np.array(pose[:2]), pts))
    assert cmd.converged
    assert np.linalg.norm(np.array(pose[:2]) - pts[-1]) < PathGains().goal_tolerance
    assert worst < 0.05


def test_path_progress_never_goes_back_on_a_self_approaching_path():
    pts = np.array(
        [[0, 0], [2, 0], [2, 0.3], [0, 0.3]], float
    )  # hairpin: the return leg is 30 cm away
    follower = PathFollower(PathGains(lookahead=0.2))
    follower.reset(pts)
    pose, prev, last = (0.0, 0.0, 0.0), (0.0, 0.0), 0.0
    for _ in range(4000):
        cmd = follower.step(pose, DT)
        assert follower.progress >= last
        last = follower.progress
        if cmd.converged:
            break
        prev = limit(cmd.v, cmd.w, prev, LIMITS, DT)
        pose = drive(pose, *prev)
    assert cmd.converged and np.linalg.norm(np.array(pose[:2]) - pts[-1]) < 0.1


@pytest.mark.parametrize(
    "goal", [(1.0, 0.5, np.pi / 2), (-0.8, 0.3, -2.5), (0.0, 0.0, 1.0), (0.05, -1.2, 0.0)]
)
def test_turn_drive_turn_ends_within_2cm_2deg(goal):
    tdt = TurnDriveTurn(TurnDriveTurnGains())
    tdt.reset(goal)
    pose, prev, states = (0.0, 0.0, 0.0), (0.0, 0.0), []
    for _ in range(4000):
        cmd = tdt.step(pose)
        states.append(tdt.state)
        if cmd.converged:
            break
        prev = limit(cmd.v, cmd.w, prev, LIMITS, DT)
        pose = drive(pose, *prev)
    assert cmd.converged
    assert np.hypot(pose[0] - goal[0], pose[1] - goal[1]) < 0.02
    assert abs(np.degrees(wrap(pose[2] - goal[2]))) < 2.0
    if np.hypot(*goal[:2]) > 0.5:  # a real trip: turn, then drive, then the final turn
        first = [states.index(k) for k in (1, 2, 3)]
        assert first == sorted(first)


def test_turn_drive_turn_restarted_inside_the_tolerance_only_turns():
    # 1.5 cm off sideways, 0.05 rad off in yaw: turning toward a goal that close would swing the
    # base through ~90 deg; inside the tolerance only the final turn is left.
    tdt = TurnDriveTurn(TurnDriveTurnGains())
    tdt.reset((0.0, 0.015, 0.05))
    pose, prev, yaws = (0.0, 0.0, 0.0), (0.0, 0.0), []
    for _ in range(2000):
        cmd = tdt.step(pose)
        if cmd.converged:
            break
        assert cmd.v == 0.0 and tdt.state == 3
        prev = limit(cmd.v, cmd.w, prev, LIMITS, DT)
        pose = drive(pose, *prev)
        yaws.append(pose[2])
    assert cmd.converged and max(abs(y) for y in yaws) < 0.06


def test_limit_clamps_speed_and_acceleration():
    v, w = limit(5.0, -5.0, (0.0, 0.0), LIMITS, DT)
    assert v == pytest.approx(LIMITS.max_linear_acc * DT) and w == pytest.approx(
        -LIMITS.max_angular_acc * DT
    )
    v, w = limit(5.0, 0.0, (0.5, 0.0), LIMITS, DT)
    assert v == LIMITS.max_linear


def run_tdt(goal, pose=(0.0, 0.0, 0.0), hold_every: int = 0, hold_for: int = 0, steps: int = 6000):
    """Turn-drive-turn on the unicycle; every `hold_every` steps the command is held `hold_for`
    steps (a controller stalled under load while the base goes on). Returns the poses, commands,
    states and whether it converged."""
    tdt = TurnDriveTurn(TurnDriveTurnGains())
    tdt.reset(goal)
    prev, poses, cmds, states = (0.0, 0.0), [pose], [], []
    held = 0
    for k in range(steps):
        if held:
            held -= 1
        else:
            cmd = tdt.step(pose)
            if cmd.converged:
                return poses, cmds, states, True
            prev = limit(cmd.v, cmd.w, prev, LIMITS, DT)
            cmds.append(prev)
            states.append(tdt.state)
            if hold_every and k % hold_every == hold_every - 1:
                held = hold_for
        pose = drive(pose, *prev)
        poses.append(pose)
    return poses, cmds, states, False


def test_turn_drive_turn_near_the_goal_drives_on_instead_of_turning_on_the_spot():
    # Heading 4 deg off: it drives at once, and the lateral error shows as a growing bearing near
    # the goal; there it must keep driving (and steer), not fall back to turning in place.
    goal = (1.0, 0.0, 0.0)
    poses, _, states, converged = run_tdt(goal, pose=(0.0, 0.0, np.radians(4.0)))
    assert converged
    near = [s for p, s in zip(poses, states) if np.hypot(p[0] - goal[0], p[1] - goal[1]) < 0.1]
    assert 2 in near and 1 not in near[near.index(2) :]
    assert np.hypot(poses[-1][0] - 1.0, poses[-1][1]) < 0.02


def test_turn_drive_turn_backs_up_onto_a_goal_just_behind():
    poses, cmds, _, converged = run_tdt((-0.3, 0.0, 0.0))
    assert converged
    assert all(abs(w) < 1e-9 for _, w in cmds) and min(v for v, _ in cmds) < 0.0
    assert abs(poses[-1][0] + 0.3) < 0.02 and abs(poses[-1][2]) < np.radians(2.0)


def test_turn_drive_turn_does_not_overshoot_through_controller_stalls():
    # 0.8 s without a new command every 0.5 s (sim), as measured under load at RTF 3.
    goal = (1.5, 0.0, 0.0)
    poses, _, _, converged = run_tdt(goal, hold_every=50, hold_for=80)
    assert converged
    assert max(p[0] for p in poses) < goal[0] + 0.02


ODOM_PERIOD = 0.02  # the simulator's 50 Hz /odom


def window_with(samples):
    motion = MotionWindow()
    for stamp, speed in samples:
        motion.add(stamp, speed)
    return motion


def test_motion_window_sees_a_stop_only_when_it_observed_the_whole_window():
    still = [(70.0 + i * ODOM_PERIOD, 0.001) for i in range(30)]  # 0.58 s at rest
    assert window_with(still).speed(0.5, 0.25) == pytest.approx(0.001)
    assert window_with(still[-20:]).speed(0.5, 0.25) == np.inf  # only 0.38 s seen yet
    assert window_with([]).speed(0.5, 0.25, entered=True) == np.inf


def test_motion_window_counts_motion_inside_the_window_but_not_before_it():
    turning = [(70.0 + i * ODOM_PERIOD, 0.04) for i in range(10)]
    still = [(70.2 + i * ODOM_PERIOD, 0.001) for i in range(40)]
    motion = window_with(turning + still[:20])
    assert motion.speed(0.5, 0.25) == pytest.approx(0.04)  # turned 0.4 s ago
    motion = window_with(turning + still)
    assert motion.speed(0.5, 0.25) == pytest.approx(0.001)  # still for 0.78 s


def test_motion_window_does_not_read_a_stalled_policy_as_a_stop():
    """Platform seed 1 (runs/final): the policy's last sample before a 0.9 s stall showed the base
    at rest (a controller stall had stopped it), the base then turned unseen, and after the stall
    the 5-deep queue held 0.08 s of a base at rest again."""
    before = [(74.0 + i * ODOM_PERIOD, 0.0005) for i in range(29)]  # to 74.56
    after = [(75.42 + i * ODOM_PERIOD, 0.0005) for i in range(5)]  # 75.42 .. 75.50
    motion = window_with(before + after)
    assert motion.speed(0.5, 0.25) == np.inf
    # A state that already needs the base stopped is not left for the gap: it saw no motion.
    assert motion.speed(0.5, 0.25, entered=True) == pytest.approx(0.0005)
    # Seen moving inside the window, it is left whatever the gaps.
    motion.add(75.52, 0.056)
    assert motion.speed(0.5, 0.25, entered=True) == pytest.approx(0.056)


def test_motion_window_tolerates_gaps_up_to_max_gap_and_starts_over_when_time_goes_back():
    sparse = [(70.0 + i * 0.2, 0.001) for i in range(5)]
    assert window_with(sparse).speed(0.5, 0.25) == pytest.approx(0.001)
    assert window_with(sparse).speed(0.5, 0.15) == np.inf
    motion = window_with(sparse)
    motion.add(1.0, 0.3)  # a new trial's clock
    assert list(motion.samples) == [(1.0, 0.3)]
