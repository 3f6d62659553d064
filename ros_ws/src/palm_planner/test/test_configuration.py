"""Configuration -> palm pose -> box pose: URDF agreement, plane mapping, contact solving."""

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from palm_planner.configuration import (
    PalmContactType,
    RobotConfig,
    RobotGeometry,
    Solver,
    Task,
    box_polygon,
    box_polygons,
    palm_pose,
    separation,
    separations,
)
from palm_planner.contact import Box, box_in_corner
from palm_planner.planner import REFERENCE_START, start_holding
from sim_bridge.worlds import corner_urdf

URDF = Path(__file__).resolve().parents[2] / "sim_bridge" / "urdf" / "corner_robot.urdf"
needs_urdf = pytest.mark.skipif(not URDF.exists(), reason="corner_robot.urdf not written yet")


def _joint(root, name):
    return next(j for j in root.iter("joint") if j.get("name") == name)


def _xyz(elem):
    return [float(v) for v in elem.find("origin").get("xyz").split()]


@needs_urdf
@pytest.mark.parametrize("offset", [0.0, 0.12])
def test_defaults_match_urdf(offset):
    """corner_robot.urdf is the default geometry; corner_urdf(offset) is the same robot with the
    palm joint `offset` along the plate."""
    root = ET.parse(corner_urdf(offset)).getroot()
    g = RobotGeometry(palm_pivot_offset=offset)
    shoulder = _xyz(_joint(root, "arm_joint"))
    assert shoulder[0] == pytest.approx(g.shoulder_x) and shoulder[2] == pytest.approx(g.shoulder_z)
    assert _xyz(_joint(root, "arm_coupler_joint"))[0] == pytest.approx(g.arm_length)
    assert _xyz(_joint(root, "palm_joint"))[0] == pytest.approx(g.palm_pivot_offset)
    face = _xyz(_joint(root, "palm_face_joint"))[0]
    tips = _xyz(_joint(root, "palm_tips_joint"))[0]
    heel = _xyz(_joint(root, "palm_heel_joint"))[0]
    plate = next(link for link in root.iter("link") if link.get("name") == "palm_tips_link")
    size = [float(v) for v in plate.find("collision/geometry/box").get("size").split()]
    assert face + heel - size[0] / 2 == pytest.approx(
        -g.palm_pivot_offset
    )  # heel end, from the pivot
    assert face + tips + size[0] / 2 == pytest.approx(g.palm_length - g.palm_pivot_offset)
    assert size[2] == pytest.approx(g.palm_thickness)
    base = next(link for link in root.iter("link") if link.get("name") == "base_link")
    chassis = [float(v) for v in base.find("collision/geometry/box").get("size").split()]
    assert chassis[0] / 2 == pytest.approx(g.base_front)
    for name, limits in (("arm_joint", g.arm_limits), ("palm_joint", g.palm_limits)):
        lim = _joint(root, name).find("limit")
        assert (float(lim.get("lower")), float(lim.get("upper"))) == pytest.approx(limits)


@needs_urdf
@pytest.mark.parametrize("offset", [0.0, 0.12])
@pytest.mark.parametrize("arm,palm", [(0.0, 0.0), (-0.3, -0.4), (0.5, 0.7), (-0.8, 1.2)])
def test_palm_pose_matches_urdf_kinematics(arm, palm, offset):
    """Pinocchio's forward kinematics of the URDF, mapped into the plane, equals palm_pose."""
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromUrdf(str(corner_urdf(offset)))
    data = model.createData()
    q = pin.neutral(model)
    for name, value in (("arm_joint", arm), ("arm_coupler_joint", -arm), ("palm_joint", palm)):
        jid = model.getJointId(name)
        if jid < model.njoints and model.joints[jid].nq == 1:
            q[model.joints[jid].idx_q] = value
    pin.framesForwardKinematics(model, data, q)
    wall_x = 2.5
    geometry = RobotGeometry(palm_pivot_offset=offset)
    pose = palm_pose(RobotConfig(wall_x, arm, palm), geometry)
    for frame, along in (("palm_pivot_link", offset), ("palm_link", 0.12)):  # from the heel
        world = data.oMf[model.getFrameId(frame)].translation
        plane = np.array([wall_x - world[0], world[2]])
        assert np.allclose(plane, pose.heel + along * pose.direction, atol=1e-9)
    assert np.allclose(pose.pivot, pose.heel + offset * pose.direction, atol=1e-12)
    # the palm face normal (+z of palm_link) maps onto PalmPose.normal
    rot = data.oMf[model.getFrameId("palm_link")].rotation
    z = rot[:, 2]
    assert np.allclose([-z[0], z[2]], pose.normal, atol=1e-9)


def test_tilting_up_lowers_a_contact_behind_the_pivot_and_raises_one_in_front():
    """Why the pivot location flips the TILT-UP's effect on the box (docs/planner.md)."""
    geometry = RobotGeometry(palm_pivot_offset=0.12)
    config = RobotConfig(0.73, -0.4, -0.6)
    pose = palm_pose(config, geometry)
    rate = np.array([0.0, 0.0, 1.0])  # palm tips up
    behind = pose.velocity_at(pose.heel + 0.06 * pose.direction, rate, geometry, config.arm)
    front = pose.velocity_at(pose.tip - 0.06 * pose.direction, rate, geometry, config.arm)
    assert behind @ pose.normal == pytest.approx(-0.06) and front @ pose.normal == pytest.approx(
        0.06
    )
    heel_pivot = RobotGeometry()
    pose0 = palm_pose(config, heel_pivot)
    anywhere = pose0.velocity_at(pose0.heel + 0.06 * pose0.direction, rate, heel_pivot, config.arm)
    assert anywhere @ pose0.normal == pytest.approx(0.06)  # heel pivot: every contact rises


def test_positive_rotation_about_world_y_is_ccw_in_plane():
    beta = 0.3
    rot_y = np.array(
        [[math.cos(beta), 0, math.sin(beta)], [0, 1, 0], [-math.sin(beta), 0, math.cos(beta)]]
    )
    for v in (np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), np.array([0.6, 0, -0.8])):
        before = np.array([-v[0], v[2]])
        w = rot_y @ v
        after = np.array([-w[0], w[2]])
        turned = math.atan2(before[0] * after[1] - before[1] * after[0], before @ after)
        assert turned == pytest.approx(beta)


def test_reference_start_touches_wall_floor_and_palm():
    solver = Solver(Task())
    state = solver.solve(REFERENCE_START)
    assert state is not None
    wall, floor, palm = state.contacts
    assert wall.point[0] == pytest.approx(0.0, abs=1e-12) and floor.point[1] == pytest.approx(
        0.0, abs=1e-12
    )
    assert abs(separation(state.box, state.palm.polygon())) < 1e-7
    assert state.box[:, 0].min() >= -1e-12 and state.box[:, 1].min() >= -1e-12
    assert palm.normal @ np.array([0.0, 1.0]) > 0  # the palm holds the box up


def test_far_palm_is_invalid_and_box_poses_do_not_penetrate():
    solver = Solver(Task())
    assert (
        solver.solve(
            RobotConfig(REFERENCE_START.distance + 0.3, REFERENCE_START.arm, REFERENCE_START.palm)
        )
        is None
    )
    for tilt in np.radians([5, 20, 45, 70]):
        box = box_polygon(Task(), tilt)
        assert box[:, 0].min() == pytest.approx(0.0, abs=1e-12) and box[
            :, 1
        ].min() == pytest.approx(0.0, abs=1e-12)


def test_vectorised_box_polygons_equal_the_mechanics_corner_box():
    tilts = np.radians([1.0, 15.0, 37.0, 60.0, 79.0])
    many = box_polygons(Task(), tilts)
    for poly, tilt in zip(many, tilts):
        corner = box_in_corner(Box(Task().width, Task().height), float(tilt), 0.1, 0.5)
        assert np.allclose(poly, corner.corners, atol=1e-12)


def test_separations_gap_and_depth_of_squares():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    shifted = np.stack([square + [1.5, 0.0], square + [0.75, 0.0], square + [1.0, 0.0]])
    assert np.allclose(separations(shifted, square), [0.5, -0.25, 0.0])
    assert separation(shifted[1], square) == pytest.approx(-0.25)


def test_start_holding_rebuilds_the_reference_start():
    start = start_holding(Task(), math.radians(15.0), REFERENCE_START.palm, 0.04)
    assert start.distance == pytest.approx(REFERENCE_START.distance, abs=1e-3)
    assert start.arm == pytest.approx(REFERENCE_START.arm, abs=1e-3)
    state = Solver(Task()).solve(start)
    assert state.palm_type is PalmContactType.PALM_FACE_OBJECT_EDGE
    assert np.linalg.norm(state.contacts[2].point - state.palm.tip) == pytest.approx(0.04, abs=1e-3)
