"""The corner policy's wall measurement from a laser scan, the near-edge target, and the corner
guarded move in closed loop on the corner robot's URDF.

The guarded move's plant: joints and base follow their commands exactly; the box's near bottom
edge is a horizontal line at EDGE (odom x, height) and pushes back on the palm's contact point as
a linear spring (stiffness K) once that point is under the box and above the edge's height.
"""

import math
from pathlib import Path

import numpy as np
import pytest

from refining_policy.corner_stages import (
    CornerGuardedMove,
    CornerGuardGains,
    box_from_touch,
    near_edge_target,
    wall_x_in_odom,
)
from refining_policy.kinematics import Kinematics
from refining_policy.state_table import Situation, Thresholds, corner_table

URDF = Path(__file__).resolve().parents[2] / "sim_bridge" / "urdf" / "corner_robot.urdf"
K = 2000.0  # N/m
DT = 0.01


def scan_of_wall(distance: float, laser_x: float, noise: float = 0.0, seed: int = 0):
    """A 181-ray 270 deg scan of a wall `distance` ahead of base_link (the laser at laser_x)."""
    angles = np.linspace(-0.75 * math.pi, 0.75 * math.pi, 181)
    with np.errstate(divide="ignore"):
        ranges = np.where(np.cos(angles) > 0.05, (distance - laser_x) / np.cos(angles), np.inf)
    ranges = ranges + noise * np.random.default_rng(seed).standard_normal(len(angles))
    return ranges, angles[0], angles[1] - angles[0]


@pytest.mark.parametrize("robot", [(0.0, 0.0, 0.0), (1.3, -0.2, 0.0), (-0.5, 0.4, 0.02)])
def test_wall_plane_in_odom_from_the_rays_ahead(robot):
    ranges, a0, da = scan_of_wall(0.772, 0.05)
    wall = wall_x_in_odom(ranges, a0, da, 10.0, 0.05, robot)
    # the wall's coordinate along the heading: the robot's own plus the distance ahead
    along = robot[0] * math.cos(robot[2]) + robot[1] * math.sin(robot[2])
    assert wall == pytest.approx(along + 0.772, abs=1e-6)


def test_noise_is_averaged_over_the_rays_ahead():
    errors = [
        wall_x_in_odom(*scan_of_wall(0.772, 0.05, noise=0.005, seed=s), 10.0, 0.05, (0.0, 0.0, 0.0))
        - 0.772
        for s in range(50)
    ]
    assert np.std(errors) < 0.004  # one ray alone has 5 mm


@pytest.mark.parametrize("heading_error", [0.0, 0.03, -0.08])
def test_a_box_taller_than_the_laser_does_not_hide_the_wall(heading_error):
    """The rays straight ahead return from the box's near face (a 0.34 m wide box 0.22 m in front
    of the wall, as a 19 x 15 cm box leaning in the corner is at the laser's height); the wall is
    measured beside it, and a heading not square to the wall does not bias it."""
    angles = np.linspace(-0.75 * math.pi, 0.75 * math.pi, 181)
    laser_wall, face = 0.722, 0.722 - 0.22  # along the wall's normal from the laser
    c, s = np.cos(angles + heading_error), np.sin(angles + heading_error)
    with np.errstate(divide="ignore"):
        ranges = np.where(c > 0.05, laser_wall / c, np.inf)
        to_face = np.where(c > 0.05, face / c, np.inf)
    on_box = np.abs(to_face * s) < 0.17
    ranges = np.where(on_box, to_face, ranges)
    ranges += 0.005 * np.random.default_rng(1).standard_normal(len(angles))
    assert np.count_nonzero(on_box & (np.abs(angles) < 0.3)) >= 15  # every ray straight ahead
    wall = wall_x_in_odom(ranges, angles[0], angles[1] - angles[0], 10.0, 0.05, (0.0, 0.0, 0.0))
    # the wall plane's coordinate along the heading: its distance straight ahead
    assert wall == pytest.approx(0.05 + laser_wall / math.cos(heading_error), abs=0.004)


def test_no_return_ahead_gives_none():
    ranges, a0, da = scan_of_wall(0.772, 0.05)
    ranges[:] = np.inf
    assert wall_x_in_odom(ranges, a0, da, 10.0, 0.05, (0.0, 0.0, 0.0)) is None


@pytest.mark.parametrize("tilt_deg", [5.0, 15.0, 30.0])
@pytest.mark.parametrize("yaw", [0.0, 0.7])
def test_near_edge_target_is_the_leaning_boxs_near_bottom_edge(tilt_deg, yaw):
    w, h, tilt = 0.16, 0.12, math.radians(tilt_deg)
    centre = 0.5 * h * math.sin(tilt) + 0.5 * w * math.cos(tilt)  # from the wall, box in the corner
    edge = h * math.sin(tilt) + w * math.cos(tilt)
    heading = np.array([math.cos(yaw), math.sin(yaw)])
    side = np.array([-heading[1], heading[0]])
    wall = 3.0
    box = heading * (wall - centre) + 0.05 * side
    target = near_edge_target(tuple(box), yaw, wall)
    np.testing.assert_allclose(target, heading * (wall - edge) + 0.05 * side, atol=1e-12)


def leaning_edge(
    wall: float, tilt: float, depth: float = 0.16, height: float = 0.12
) -> tuple[float, float]:
    """The near bottom edge (along the heading, height) of a box leaning in the corner."""
    return wall - height * math.sin(tilt) - depth * math.cos(tilt), depth * math.sin(tilt)


@pytest.mark.parametrize("tilt_deg", [5.0, 14.4, 30.0])
@pytest.mark.parametrize("palm_deg", [-10.0, -25.0, -45.0])
@pytest.mark.parametrize("yaw", [0.0, 2.2])
def test_the_touch_under_the_edge_and_the_wall_give_the_leaning_boxs_centre(
    tilt_deg, palm_deg, yaw
):
    tilt, palm = math.radians(tilt_deg), math.radians(palm_deg)
    heading = np.array([math.cos(yaw), math.sin(yaw)])
    wall = 1.7
    edge_along, edge_z = leaning_edge(wall, tilt)
    # the palm's face through the edge, its centre 5 cm behind the edge along the face
    tips = math.cos(palm) * np.append(heading, 0.0) + np.array([0.0, 0.0, math.sin(palm)])
    normal = -math.sin(palm) * np.append(heading, 0.0) + np.array([0.0, 0.0, math.cos(palm)])
    point = (
        np.append(edge_along * heading, edge_z)
        - 0.05 * tips
        + 0.3 * np.array([-heading[1], heading[0], 0.0])
    )
    box = box_from_touch(point, normal, wall, yaw, 0.16, 0.12)
    assert box.tilt == pytest.approx(tilt, abs=1e-6)
    centre_from_wall = 0.06 * math.sin(tilt) + 0.08 * math.cos(tilt)
    assert box.centre_along == pytest.approx(wall - centre_from_wall, abs=1e-9)
    assert box.centre_height == pytest.approx(
        0.08 * math.sin(tilt) + 0.06 * math.cos(tilt), abs=1e-9
    )
    # the same box near_edge_target aims the guarded move at
    target = near_edge_target(tuple(box.centre_along * heading), yaw, wall)
    np.testing.assert_allclose(target, edge_along * heading, atol=1e-9)


def test_a_palm_above_any_leaning_box_places_none():
    normal = np.array([math.sin(0.4), 0.0, math.cos(0.4)])
    assert box_from_touch(np.array([1.5, 0.0, 0.4]), normal, 1.7, 0.0, 0.16, 0.12) is None


def contact_point(kin, gains):
    centre, rot = kin.pose(kin.palms[0].centre)
    return centre + rot[:, 0] * gains.contact_offset


def run_guarded(edge, steps=4000, gains=CornerGuardGains(), drive_target=None):
    """Closed loop from the home pose facing +x; returns the move, the trace and the final state.
    `drive_target`: the target's odom x until the lift begins (a noisy estimate the drive latches
    on), the edge's from then on (the refined estimate)."""
    kin = Kinematics(URDF.read_text())
    q = np.zeros(kin.dof)
    pose = np.array([0.0, 0.0, 0.05])
    move = CornerGuardedMove(gains)
    trace = []
    force = 0.0
    for _ in range(steps):
        kin.update(q)
        target = edge[0] if drive_target is None or move.phase == "lift" else drive_target
        cmd = move.step(kin, tuple(pose), np.array([target, 0.0]), 0.0, force, DT)
        q = q + kin.clamp_velocity(q, cmd.qdot, DT) * DT
        pose += DT * np.array([cmd.v * math.cos(pose[2]), cmd.v * math.sin(pose[2]), cmd.w])
        kin.update(q)
        point = contact_point(kin, gains)
        x_odom = pose[0] + point[0] * math.cos(pose[2])
        force = K * max(0.0, point[2] - edge[1]) if edge[1] > 0 and x_odom > edge[0] - 0.03 else 0.0
        trace.append((move.phase, force, cmd.converged, cmd.v))
        if cmd.converged and len(trace) > 50 and all(c for _, _, c, _ in trace[-50:]):
            break
    return move, trace, kin, pose


def test_corner_guarded_move_sets_up_drives_under_the_edge_and_stops_at_touch():
    gains = CornerGuardGains()
    edge = (0.65, 0.041)
    move, trace, kin, pose = run_guarded(edge)
    phases = [p for p, _, _, _ in trace]
    firsts = [phases.index(p) for p in CornerGuardedMove.PHASES]
    assert firsts == sorted(firsts)  # set, drive, lift, each entered once
    assert all(
        a <= b
        for a, b in zip(
            map(CornerGuardedMove.PHASES.index, phases),
            map(CornerGuardedMove.PHASES.index, phases[1:]),
        )
    )
    assert trace[-1][2], "not converged"
    point = contact_point(kin, gains)
    assert abs(pose[0] + point[0] - edge[0]) < 0.004  # the contact point under the edge
    assert abs(kin.q[kin.joint_names.index("palm_joint")] - gains.palm_angle) < math.radians(1.5)
    assert abs(pose[2]) < 0.02  # turned to the target heading
    forces = [f for _, f, _, _ in trace]
    assert max(forces) < gains.force_reference + 1.0  # never pushed on
    assert trace[-1][1] == pytest.approx(gains.force_reference, abs=0.3)
    assert all(f == 0.0 for p, f, _, _ in trace if p != "lift")


@pytest.mark.parametrize("error", [-0.026, 0.02])
def test_corner_guarded_move_lifts_under_the_refined_edge_not_the_latched_one(error):
    """Corner seed 4 (session 3): the drive latched on a target 2.6 cm short of the edge the
    refined estimate then gave; the touch was that far off and the planner found no plan. The
    lift keeps the base on the latest target until the touch, in either direction."""
    gains = CornerGuardGains()
    edge = (0.65, 0.041)
    move, trace, kin, pose = run_guarded(edge, drive_target=edge[0] + error)
    phases = [p for p, _, _, _ in trace]
    assert all(
        a <= b
        for a, b in zip(
            map(CornerGuardedMove.PHASES.index, phases),
            map(CornerGuardedMove.PHASES.index, phases[1:]),
        )
    )
    assert trace[-1][2], "not converged"
    point = contact_point(kin, gains)
    assert abs(pose[0] + point[0] - edge[0]) < 0.004  # under the refined edge
    touch = next(i for i, (_, f, _, _) in enumerate(trace) if f > gains.contact_threshold)
    assert all(v == 0.0 for _, _, _, v in trace[touch + 1 :])  # the base stays still once touched
    assert max(f for _, f, _, _ in trace) < gains.force_reference + 1.0


def test_the_touch_of_the_guarded_move_places_the_box_it_touched():
    """Closed loop on the corner robot's kinematics: the palm's face pressed 1.5 N under the
    edge of a box leaning 14.4 deg (the trial's chocked box) gives back its tilt and centre."""
    wall, tilt = 0.85, math.radians(14.4)
    move, trace, kin, pose = run_guarded(leaning_edge(wall, tilt))
    assert trace[-1][2], "not converged"
    centre, rot = kin.pose(kin.palms[0].centre)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    in_odom = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    point = in_odom @ centre + np.array([pose[0], pose[1], 0.0])
    box = box_from_touch(point, in_odom @ rot[:, 2], wall, pose[2], 0.16, 0.12)
    # 1 deg: the plant presses at the contact point, up to 4 mm along the face from the edge, and
    # gives 0.75 mm; the centre hardly depends on the tilt (3.8 mm per 10 deg)
    assert box.tilt == pytest.approx(tilt, abs=math.radians(1.0))
    assert box.centre_along == pytest.approx(
        wall - 0.06 * math.sin(tilt) - 0.08 * math.cos(tilt), abs=0.001
    )


def test_corner_guarded_move_without_a_box_fails_instead_of_lifting_on():
    with pytest.raises(ValueError, match="no touch"):
        run_guarded((0.65, 0.0))


def test_corner_plan_states_hold_while_the_base_drives_off_the_approach_pose():
    """guarded_move and the plan drive the base: their domains keep the heading and the distance
    of the approach pose, not its position or the stopped base (which the platform table keeps)."""
    t = Thresholds(reach_radius=0.9, standoff=0.75)
    table = corner_table(t).check()
    pushing = Situation(
        d_base=0.62,
        pose_error=0.14,
        heading_error=0.01,
        base_speed=0.04,
        c_palms=True,
        plan_ready=True,
    )
    assert table.states[table.classify(pushing)].name == "execute_plan"
    turned = Situation(**{**pushing.__dict__, "heading_error": 2 * t.heading_tolerance})
    assert table.states[table.classify(turned)].name == "approach_object"
    creeping = Situation(d_base=0.85, pose_error=0.1, heading_error=0.01, base_speed=0.03)
    assert table.states[table.classify(creeping)].name == "guarded_move"
    turning = Situation(
        **{**creeping.__dict__, "base_speed": 0.3}
    )  # still in the approach's final turn
    assert table.states[table.classify(turning)].name == "approach_object"
