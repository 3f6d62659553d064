"""Composite controllers (eqs. 2-5) in closed loop on the platform robot's URDF.

The plant: joints follow their commanded positions, and the box's two side faces are linear
springs (stiffness K) acting on the heel and tips control points, which is how the sensors see
a stiff contact. The box translates vertically with the palms' midpoint while squeezed.
"""

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from refining_policy.controllers import (
    ArmGains,
    BoxPose,
    Comply,
    GuardedMove,
    Lift,
    PalmForces,
    Reach,
    palm_references,
    squeeze_frame,
)
from refining_policy.kinematics import Kinematics

URDF = Path(__file__).resolve().parents[2] / "sim_bridge" / "urdf" / "platform_robot.urdf"
K = 3000.0  # N/m
SOFT = ArmGains(force_gain=0.002)  # admittance scaled to this softer plant
DT = 0.01
HALF = 0.1016
BOX = np.array([0.75, 0.0, 0.9])


@pytest.fixture(scope="module")
def kin_template():
    return URDF.read_text()


def box(yaw=0.0, centre=BOX):
    return BoxPose(centre.copy(), Rotation.from_euler("z", yaw).as_matrix(), HALF)


def contact_forces(kin, centre):
    """Spring contact of heel and tips points with the faces y = centre_y +- HALF."""
    out = {}
    for p in kin.palms:
        side = 1.0 if p.name == "left_palm" else -1.0
        f = []
        for link in (p.heel, p.tips):
            y = kin.pose(link)[0][1]
            depth = side * (centre[1] + side * HALF - y)
            f.append(K * max(0.0, depth))
        out[p.name] = PalmForces(*f)
    return out


def run(kin, q, controller, ref, steps, centre=BOX, track_box=False, on_step=None):
    centre = centre.copy()
    result = None
    for _ in range(steps):
        kin.update(q)
        forces = contact_forces(kin, centre)
        result = controller.step(kin, ref, forces)
        q = q + kin.clamp_velocity(q, result.qdot, DT) * DT
        if on_step:
            on_step(kin, forces, centre)
        if track_box:
            kin.update(q)
            centre[2] = np.mean([kin.pose(p.centre)[0][2] for p in kin.palms])
    kin.update(q)
    return q, result, contact_forces(kin, centre)


def reached(kin_template, yaw=0.0):
    kin = Kinematics(kin_template)
    q = np.zeros(kin.dof)
    for side in ("left", "right"):
        q[kin.joint_names.index(f"{side}_elbow_joint")] = 0.5
    q, res, _ = run(kin, q, Reach(ArmGains(), 0.10), box(yaw), 1500)
    return kin, q, res


def test_squeeze_frame_is_yaw_modulo_90_and_references_face_the_box():
    for yaw in (0.0, np.pi / 2, -np.pi / 2, np.pi, np.deg2rad(30), np.deg2rad(120)):
        a, f = squeeze_frame(box(yaw))
        assert a[1] > 0.5 and f[0] > 0.5 and abs(a @ f) < 1e-9
    refs = palm_references(box(), 0.1)
    assert np.allclose(refs["left_palm"][0], BOX + [0, HALF + 0.1, 0])
    assert np.allclose(refs["left_palm"][1][:, 2], [0, -1, 0])  # pushes toward the box
    assert np.allclose(refs["right_palm"][1][:, 2], [0, 1, 0])
    assert np.allclose(refs["right_palm"][1][:, 0], [1, 0, 0])  # heel to tips away from robot


def test_reach_gets_both_palms_within_1cm_3deg(kin_template):
    kin, q, res = reached(kin_template)
    assert res.converged
    for name, (p, r) in palm_references(box(), 0.10).items():
        palm = next(x for x in kin.palms if x.name == name)
        pos, rot = kin.pose(palm.centre)
        assert np.linalg.norm(pos - p) < 0.01
        assert np.degrees(np.arccos(np.clip((np.trace(rot.T @ r) - 1) / 2, -1, 1))) < 3.0


def test_guarded_move_stops_on_contact_without_pushing_in(kin_template):
    kin, q, _ = reached(kin_template)
    gains = SOFT
    peak = [0.0]
    q, res, forces = run(
        kin,
        q,
        GuardedMove(gains),
        box(),
        2000,
        on_step=lambda k, f, c: peak.__setitem__(0, max(peak[0], *(x.total for x in f.values()))),
    )
    assert res.converged
    assert all(f.total > gains.contact_threshold for f in forces.values())
    assert peak[0] <= 2.0 * gains.guarded_force
    # Still there and still gentle a while later: it stopped rather than pushing in.
    q, res, forces = run(kin, q, GuardedMove(gains), box(), 300)
    assert all(
        gains.contact_threshold < f.total <= 2 * gains.guarded_force for f in forces.values()
    )


def test_comply_brings_heel_and_tips_into_contact_on_both_palms(kin_template):
    # Palms reached for a box estimate 5 deg off, so each palm meets the face heel or tips first.
    kin, q, _ = reached(kin_template, yaw=np.deg2rad(5.0))
    gains = SOFT
    q, res, forces = run(kin, q, GuardedMove(gains), box(np.deg2rad(5.0)), 2000)
    assert any(min(f.heel, f.tips) < gains.contact_threshold for f in forces.values())
    comply = Comply(gains)
    kin.update(q)
    comply.reset(kin)
    q, res, forces = run(kin, q, comply, box(), 3000)
    assert res.converged
    for f in forces.values():
        assert f.heel > gains.contact_threshold and f.tips > gains.contact_threshold
        assert abs(f.total - gains.comply_force) < 0.2 * gains.comply_force


def touching_box_ready_to_lift(kin_template):
    """Both palms on the box after a guarded move, a reset Lift, and the palms' start midpoint."""
    kin, q, _ = reached(kin_template)
    q, _, _ = run(kin, q, GuardedMove(SOFT), box(), 2000)
    lift = Lift(SOFT)
    kin.update(q)
    lift.reset(kin)
    return kin, q, lift, np.mean([kin.pose(p.centre)[0] for p in kin.palms], axis=0)


def test_lift_moves_midpoint_up_keeping_the_squeeze(kin_template):
    kin, q, lift, mid0 = touching_box_ready_to_lift(kin_template)
    gains = SOFT
    goal = mid0 + [0.0, 0.0, 0.15]
    low = [np.inf]
    q, res, forces = run(
        kin,
        q,
        lift,
        goal,
        1500,
        track_box=True,
        on_step=lambda k, f, c: low.__setitem__(0, min(low[0], *(x.total for x in f.values()))),
    )
    assert res.converged
    mid = np.mean([kin.pose(p.centre)[0] for p in kin.palms], axis=0)
    assert mid[2] - mid0[2] > 0.14
    for f in forces.values():
        assert abs(f.total - gains.lift_force) < 0.1 * gains.lift_force
    assert low[0] > gains.contact_threshold  # never let go on the way up


def test_lift_squeezes_before_it_rises(kin_template):
    kin, q, lift, mid0 = touching_box_ready_to_lift(kin_template)
    gains = SOFT
    before_grip = []  # rise of the midpoint while some palm squeezes less than the grip force

    def watch(k, forces, centre):
        if min(f.total for f in forces.values()) < gains.lift_grip * gains.lift_force:
            before_grip.append(np.mean([k.pose(p.centre)[0][2] for p in k.palms]) - mid0[2])

    q, res, _ = run(kin, q, lift, mid0 + [0.0, 0.0, 0.15], 1500, track_box=True, on_step=watch)
    assert before_grip and max(abs(z) for z in before_grip) < 1e-3  # it waited, squeezing
    assert res.converged and lift.gripped


def test_composites_refuse_a_robot_without_two_palms():
    corner = (URDF.parent / "corner_robot.urdf").read_text()
    kin = Kinematics(corner)
    with pytest.raises(ValueError, match="left_palm"):
        Reach(ArmGains(), 0.1).step(kin, box(), {})
