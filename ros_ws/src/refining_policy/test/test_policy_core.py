"""The refining policy's cycle without DDS (refining_policy.policy): each state's behaviour, the
timeouts, refusals, refinement violations, cancel and restart, on the real URDFs and the real
tables, with a scripted robot whose inputs the test writes."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from refining_policy.approach_object import approach_reference
from refining_policy.frames import FrameTransform, FrameTree
from refining_policy.kinematics import Kinematics
from refining_policy.policy import (
    Answer,
    Detection,
    Inputs,
    OdomSample,
    PolicyCore,
    ScanSample,
    TfSample,
    WrenchSample,
    make_config,
)
from refining_policy.policy.config import defaults
from refining_policy.policy.corner import wall_ahead

URDF = Path(__file__).resolve().parents[2] / "sim_bridge" / "urdf"
DT = 0.1  # the policy's cycle (s, sim)
SAMPLES = 5  # odometry and wrench samples per cycle (50 Hz)
# The platform robot's palms at zero joints are 1.06 m ahead, 0.22 m either side, 1.05 m up: a box
# 0.44 m across centred there has its side faces on the palms; standing 1.06 m in front of it is
# the approach pose.
PLATFORM = dict(
    standoff=1.06,
    reach_radius=1.2,
    pose_tolerance=0.05,
    heading_tolerance=0.05,
    box_size_y=0.44,
    region_radius=2.5,
    via_distance=1.5,
    far_radius=1.8,
)
BOX_AT_PALMS = (1.06, 0.0, 1.05, 0.0)
CORNER = dict(
    region_radius=1.7,
    standoff=0.75,
    reach_radius=0.9,
    robot_half_width=0.25,
    box_size_x=0.16,
    box_size_y=0.34,
    box_size_z=0.12,
    contact_release=0.2,
)


class RobotFrames:
    """/tf_static and /tf of a robot at joint positions q, as robot_state_publisher sends them:
    one transform per URDF joint, parent link to child link (from the kinematics' link poses), and
    odom -> base_link at the odometry pose."""

    def __init__(self, urdf: str) -> None:
        self.kin = Kinematics(urdf)
        self.joints = [
            (j.find("parent").get("link"), j.find("child").get("link"), j.get("type") == "fixed")
            for j in ET.fromstring(urdf).iter("joint")
        ]

    def transforms(self, q: np.ndarray, fixed: bool) -> list[FrameTransform]:
        self.kin.update(q)
        out = []
        for parent, child, is_fixed in self.joints:
            if is_fixed == fixed:
                (p0, r0), (p1, r1) = self.kin.pose(parent), self.kin.pose(child)
                pose = (*(r0.T @ (p1 - p0)), *Rotation.from_matrix(r0.T @ r1).as_quat())
                out.append(FrameTransform(parent, child, tuple(float(v) for v in pose)))
        return out

    def static(self) -> TfSample:
        return TfSample(0.0, tuple(self.transforms(self.kin.q, fixed=True)))

    def tf(self, stamp: float, q: np.ndarray, pose: tuple[float, float, float]) -> TfSample:
        x, y, yaw = pose
        base = (x, y, 0.0, 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
        return TfSample(
            stamp, (FrameTransform("odom", "base_link", base), *self.transforms(q, fixed=False))
        )


class Scene:
    """A scripted robot (at rest at `pose`) and box: each `cycle` feeds the core one cycle's
    inputs (odometry and wrenches at 50 Hz, the latest /tf and scan, one detection, the
    controller's status), after /tf_static once."""

    def __init__(self, scenario: str, box=BOX_AT_PALMS, **params) -> None:
        urdf = URDF / ("platform_robot.urdf" if scenario == "platform" else "corner_robot.urdf")
        # the scripted robot is moved from pose to pose: no odometry jump up to 5 m is a reset here
        self.core = PolicyCore(make_config({**defaults(scenario), "odom_jump": 5.0, **params}))
        assert self.core.set_robot(urdf.read_text()) == ""
        self.frames = RobotFrames(urdf.read_text())
        self.core.set_static_transforms(self.frames.static())
        self.t, self.pose = 0.0, (0.0, 0.0, 0.0)
        self.q = np.zeros(self.frames.kin.dof)
        self.forces = {s: 0.0 for s in self.core.world.sensors}
        self.box = box
        self.wall: float | None = None  # distance of a wall straight ahead of the laser (m)
        self.status = {"mode": "hold", "converged": "false"}
        self.plan_service = True
        self.answers: list[Answer] = []
        self.silent: set[str] = set()
        self.wall_time = 0.0

    def inputs(self) -> Inputs:
        x, y, yaw = self.pose
        stamps = self.t - DT + DT / SAMPLES * np.arange(1, SAMPLES + 1)
        bx, by = self.box[0] - x, self.box[1] - y
        c, s = math.cos(yaw), math.sin(yaw)
        seen = np.array([c * bx + s * by, -s * bx + c * by, self.box[2], self.box[3] - yaw])
        ranges = np.full(361, 30.0)
        if (
            self.wall is not None
        ):  # a plane `wall` ahead of the laser, seen by the rays within 10 deg
            ranges[170:191] = self.wall / np.cos(np.radians(np.arange(-10, 11)))
        skip = self.silent
        answers, self.answers = self.answers, []
        return Inputs(
            wall_time=self.wall_time,
            odom=[] if "odom" in skip else [OdomSample(st, x, y, yaw, 0.0, 0.0) for st in stamps],
            tf=None if "tf" in skip else self.frames.tf(self.t, self.q, self.pose),
            wrenches=[]
            if "wrench" in skip
            else [WrenchSample(k, st, f) for k, f in self.forces.items() for st in stamps],
            scan=None
            if "scan" in skip
            else ScanSample(self.t, "laser_link", ranges, -math.pi, math.pi / 180, 0.1, 30.0),
            detections=[] if "detection" in skip else [Detection(self.t, seen, np.eye(4) * 1e-6)],
            status=[] if "status" in skip else [dict(self.status)],
            plan_service_ready=self.plan_service,
            answers=answers,
        )

    def cycle(self):
        self.t += DT
        self.wall_time += DT
        return self.core.step(self.t, self.inputs())

    def start(self, cycles: int = 6):
        """Feed `cycles` cycles (a full stopped-time window of odometry), then start a trial."""
        for _ in range(cycles):
            self.cycle()
        ok, message = self.core.start(self.t)
        assert ok, message

    def run_until(self, predicate, cycles: int = 50):
        """Cycles until predicate(commands); returns those commands."""
        for _ in range(cycles):
            out = self.cycle()
            if predicate(out):
                return out
        raise AssertionError(f"not within {cycles} cycles; state {self.core.state_name}")

    def into(self, state: str, cycles: int = 50):
        return self.run_until(lambda out: state in out.states, cycles)

    def press(self, *parts: str, force: float = 3.0) -> None:
        for sensor in self.forces:
            if sensor.split("/")[1] in parts:
                self.forces[sensor] = force


def platform(**params) -> Scene:
    return Scene("platform", **{**PLATFORM, **params})


def corner(**params) -> Scene:
    return Scene("corner", box=(0.75, 0.0, 0.06, 0.0), **{**CORNER, **params})


# -- starting, cancelling, restarting ---------------------------------------------------------
def test_start_is_refused_without_recent_data_without_a_robot_and_during_a_trial():
    core = PolicyCore(make_config(defaults("platform")))
    ok, message = core.start(0.0)
    assert not ok and message == "no recent data on: odom, tf, detection, controller"
    scene = platform()
    scene.silent = {"status"}
    scene.cycle()
    assert scene.core.start(scene.t) == (False, "no recent data on: controller")
    scene.silent = set()
    scene.start()
    assert scene.core.start(scene.t) == (False, "a trial is already running (cancel it first)")
    bare = PolicyCore(make_config(defaults("platform")))
    bare.world.seen = dict(scene.core.world.seen)
    assert bare.start(scene.t) == (False, "no /robot_description received yet")


def test_palms_come_from_tf_and_tf_static_and_without_them_a_start_is_refused_with_why():
    """The palms are placed from /tf only with /tf_static's fixed joints (wrist -> palm face): a
    /tf that cannot place them does not count as seen, and the refusal says what is missing."""
    scene = platform()
    scene.core.world.frames = FrameTree()  # as if /tf_static never came
    for _ in range(6):
        scene.cycle()
    assert scene.core.start(scene.t) == (
        False,
        "no recent data on: tf (no transform to 'left_palm_link' (on the way to 'base_link'))",
    )
    scene.core.set_static_transforms(scene.frames.static())
    scene.start()
    kin = scene.frames.kin
    kin.update(scene.q)
    for name, centre, normal in scene.core.world.palms_base():
        p, r = kin.pose(f"{name}_link")
        assert np.allclose(centre, p, atol=1e-12) and np.allclose(normal, r[:, 2], atol=1e-12)


def test_the_palms_in_odom_are_at_the_tf_stamp_not_at_the_newest_odometry():
    """Base and arms of one instant: the /tf's odom -> base_link (/odom's pose at that stamp),
    not the newest /odom taken with it, which may be up to a /tf period later."""
    scene = platform()
    scene.cycle()
    world = scene.core.world
    tf = scene.frames.tf(scene.t, scene.q, (1.0, 2.0, math.pi / 2))
    world.take(
        scene.t,
        Inputs(odom=[OdomSample(scene.t + 0.04, 5.0, 5.0, 0.0, 0.0, 0.0)], tf=tf),
        scene.core.cfg,
    )
    assert world.robot == (5.0, 5.0, 0.0) and world.seen["tf"] == scene.t
    for (_, p_base, n_base), (_, p_odom, n_odom) in zip(world.palms_base(), world.palms_odom()):
        assert np.allclose(p_odom, [1.0 - p_base[1], 2.0 + p_base[0], p_base[2]], atol=1e-12)
        assert np.allclose(n_odom, [-n_base[1], n_base[0], n_base[2]], atol=1e-12)


def test_a_bad_robot_description_is_reported_and_the_first_good_one_kept():
    core = PolicyCore(make_config(defaults("platform")))
    assert core.set_robot("<robot").startswith("cannot use /robot_description")
    assert core.set_robot((URDF / "platform_robot.urdf").read_text()) == ""
    assert core.set_robot((URDF / "corner_robot.urdf").read_text()) == ""
    assert [p.name for p in core.world.kin.palms] == ["left_palm", "right_palm"]


def test_a_robot_of_the_other_scenario_is_refused_with_the_reason_until_the_right_one_comes():
    """Started by hand without the corner parameters, the policy (platform by default) sees the
    corner robot: it refuses it and every start, naming the palms, instead of running the
    platform table on it."""
    core = PolicyCore(make_config(defaults("platform")))
    reason = core.set_robot((URDF / "corner_robot.urdf").read_text())
    assert reason.startswith(
        "/robot_description has palms palm (the corner robot), but scenario 'platform' "
        "needs left_palm, right_palm"
    )
    assert core.world.kin is None and core.start(0.0) == (False, reason)
    assert (
        core.set_robot((URDF / "platform_robot.urdf").read_text()) == ""
        and core.robot_problem == ""
    )
    corner = PolicyCore(make_config({**defaults("corner"), **CORNER}))
    assert "(the platform robot), but scenario 'corner' needs palm" in corner.set_robot(
        (URDF / "platform_robot.urdf").read_text()
    )


def test_cancel_stops_the_robot_and_a_restart_begins_afresh():
    scene = platform()
    assert scene.core.cancel(0.0)[:2] == (False, "no trial is running")
    scene.pose = (-0.5, 0.0, 0.0)  # 1.56 m from the box: approach_object
    scene.start()
    scene.into("approach_object")
    ok, message, out = scene.core.cancel(scene.t)
    assert ok and message == "trial cancelled; robot stopped"
    assert out.mode == "hold" and out.stop_base and out.states == ["cancelled"]
    assert out.result["outcome"] == "cancelled" and out.result["failure_state"] == "approach_object"
    assert [level for level, text in out.logs if text.startswith("trial cancelled")] == [
        "info"
    ]  # no failure
    assert scene.cycle().mode is None  # no trial: nothing commanded
    assert scene.core.start(scene.t)[0]
    out = scene.cycle()
    assert out.states == ["approach_object"] and out.target is not None  # its via pose re-sent
    assert scene.core.trial.monitor.visited == ["approach_object"]


def test_a_frozen_clock_ends_the_trial_after_clock_timeout_wall_seconds():
    scene = platform(clock_timeout=2.0)
    scene.start()
    core = scene.core
    assert core.watch_clock(scene.t, 100.0).result is None
    assert core.watch_clock(scene.t, 101.9).result is None
    out = core.watch_clock(scene.t, 102.1)
    assert out.result["outcome"] == "clock_lost" and out.mode == "hold" and out.stop_base


# -- the navigation states --------------------------------------------------------------------
def test_approach_region_follows_a_nurbs_path_over_this_cycles_grid():
    scene = platform()
    scene.pose = (-2.0, 0.3, 0.4)  # 3.07 m from the box
    scene.start()
    out = scene.cycle()
    assert out.states == ["approach_region"] and out.mode == "follow_path"
    assert (
        out.grid is not None and out.grid.cells == 200 and out.grid.origin[2] == pytest.approx(0.4)
    )
    c, s = (
        math.cos(0.4),
        math.sin(0.4),
    )  # the grid's corner: 5 m back and right in the robot's frame
    assert out.grid.origin[:2] == pytest.approx((-2.0 - 5 * c + 5 * s, 0.3 - 5 * s - 5 * c))
    assert all(v == 0 for v in out.grid.data)  # free: the scan returned nothing
    via = np.array([1.06 - 1.5, 0.0])  # 1.5 m in front of the box (its front faces -x)
    assert np.linalg.norm(out.path.points[0] - [-2.0, 0.3]) < 0.05
    assert np.linalg.norm(out.path.points[-1] - via) < 0.1
    assert out.estimate is not None and np.allclose(out.estimate.mean[:2], [1.06, 0.0], atol=1e-3)
    assert "ok" in scene.core.diagnostics()[2]["path"]


def test_approach_object_sends_each_via_pose_once_and_again_after_leaving_the_state():
    scene = platform(box_size_y=0.2)
    scene.pose = (-0.6, 0.3, 0.0)
    scene.start()
    out = scene.into("approach_object")
    expected = approach_reference(scene.pose, (1.06, 0.0, 0.0), scene.core.cfg.approach)[1]
    assert out.mode == "turn_drive_turn"
    assert np.allclose([*out.target.position[:2], out.target.yaw], expected, atol=1e-3)
    assert scene.cycle().target is None  # unchanged: not re-sent
    scene.pose = (0.0, 0.0, 0.0)  # at the approach pose, stopped
    scene.into("reach")
    scene.pose = (-0.3, 0.0, 0.0)  # pushed off it: back to approach_object
    out = scene.into("approach_object")
    assert out.target is not None  # reach's box pose had replaced it


def test_a_stop_must_be_seen_before_reach():
    scene = platform(box_size_y=0.2)
    scene.pose = (-0.3, 0.0, 0.0)
    scene.start()
    scene.into("approach_object")
    scene.silent = {"odom"}  # the policy saw no odometry for 0.3 s ...
    for _ in range(3):
        scene.cycle()
    scene.silent, scene.pose = set(), (0.0, 0.0, 0.0)
    for _ in range(5):  # ... so until the stopped_time window is past the gap
        assert "reach" not in scene.cycle().states
    scene.into("reach", cycles=2)
    scene.silent = {"odom"}  # once in reach, a gap is no evidence of motion either
    scene.cycle()
    scene.silent = set()
    scene.cycle()
    assert scene.core.state_name == "reach"


def test_with_await_arrival_reach_waits_for_the_controllers_report_about_the_latest_target():
    scene = platform(await_arrival=True, box_size_y=0.2)
    scene.start()
    out = scene.cycle()
    assert out.states == ["approach_object"] and out.target is not None  # at the pose, not reported
    scene.status = {"mode": "turn_drive_turn", "converged": "true"}
    for _ in range(4):  # reports within stopped_time of the target may be about the last one
        assert "reach" not in scene.cycle().states
    scene.into("reach", cycles=2)


# -- the platform's arm states ----------------------------------------------------------------
def test_reach_sends_the_box_pose_only_once_the_controller_left_the_base_modes():
    scene = platform(box_size_y=0.2)  # faces 0.12 m inside the palms: not yet near
    scene.status = {"mode": "turn_drive_turn", "converged": "true"}
    scene.start()
    out = scene.into("reach")
    assert out.mode == "reach" and out.target is None
    scene.status = {"mode": "reach", "converged": "false"}
    out = scene.cycle()
    assert np.allclose(
        out.target.position, [1.06, 0.0, 1.05], atol=1e-3
    ) and out.target.yaw == pytest.approx(0.0)


def test_guarded_move_comply_and_lift_refine_the_estimate_and_lift_to_success():
    scene = platform()
    scene.status = {"mode": "reach", "converged": "true"}
    scene.start()
    out = scene.into("guarded_move")
    assert out.mode == "guarded_move" and out.target is not None
    before = scene.core.world.estimator.position_sigma
    scene.box = (1.06, 0.01, 1.05, 0.0)  # vision now 1 cm off: the touch pulls the estimate back
    scene.press("heel")
    out = scene.into("comply")
    assert out.mode == "comply" and scene.core.world.estimator.position_sigma < before
    scene.press("tips")
    out = scene.into("lift")
    assert out.mode == "lift"
    palms_z = 1.05
    assert out.target.position[2] == pytest.approx(
        palms_z + 0.10 + 0.02, abs=0.01
    )  # lift_height + margin
    for _ in range(30):  # the shoulders pitch the palms up, the box with them
        scene.q[[0, 6]] += 0.01
        mid = np.mean([p for _, p, _ in scene.core.world.palms_odom()], axis=0)
        scene.box = (mid[0], mid[1], mid[2], 0.0)
        out = scene.cycle()
        if out.result is not None:
            break
    assert out.result["success"] and out.states[-1] == "succeeded"
    assert out.mode != "hold" and not out.stop_base  # the platform robot keeps holding the box
    assert out.result["visited"] == ["guarded_move", "comply", "lift"]  # the deepest domain first
    assert out.result["in_table_order"] and out.result["violations"] == []
    assert set(out.result["sigma_at_exit"]) == {"guarded_move", "comply", "lift"}


def test_lift_carries_the_estimate_with_the_palms():
    scene = platform()
    scene.press("heel", "tips")
    scene.start()
    scene.into("lift")
    z0 = scene.core.world.estimator.mean[2]
    scene.q[[0, 6]] = 0.05
    scene.silent = {"detection"}  # vision would pull the estimate to where it sees the box
    scene.cycle()
    palms = scene.core.world.palms_odom()
    assert scene.core.world.estimator.mean[2] - z0 == pytest.approx(
        np.mean([p[2] for _, p, _ in palms]) - 1.05, abs=1e-3
    )


# -- failures -----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "state,pose,box_y",
    [
        ("approach_region", (-2.0, 0.0, 0.0), 0.44),
        ("approach_object", (-0.6, 0.3, 0.0), 0.44),
        ("reach", (0.0, 0.0, 0.0), 0.2),
    ],
)
def test_each_state_ends_the_trial_after_its_own_timeout(state, pose, box_y):
    scene = platform(box_size_y=box_y, **{f"timeout_{state}": 1.0})
    scene.status = {"mode": "reach", "converged": "false"}
    scene.pose = pose
    scene.start()
    scene.into(state)
    out = scene.run_until(lambda o: o.result is not None, cycles=12)
    assert out.result["outcome"] == "timeout" and out.result["failure_state"] == state
    assert out.result["reason"] == f"state '{state}' exceeded 1.0 s"
    assert out.mode == "hold" and out.stop_base and out.states == ["timeout"]
    assert scene.core.diagnostics()[0] == "error"


@pytest.mark.parametrize(
    "stream,state,outcome,reason",
    [
        ("status", "approach_object", "controller_lost", "no /controller/status for"),
        ("odom", "approach_object", "sensor_lost", "no odom data for"),
        ("detection", "approach_region", "sensor_lost", "no detection data for"),
        ("scan", "approach_region", "sensor_lost", "no scan data for"),
        ("wrench", "reach", "sensor_lost", "no wrench data for"),
        ("tf", "reach", "sensor_lost", "no tf data for"),
        ("tf", "approach_object", "sensor_lost", "no tf data for"),
    ],
)
def test_a_silent_stream_the_state_needs_ends_the_trial_on_the_second_cycle(
    stream, state, outcome, reason
):
    scene = platform(
        box_size_y=0.2, sensor_timeout=0.5, detection_timeout=0.5, controller_timeout=0.5
    )
    scene.pose = {"approach_region": (-2.0, 0.0, 0.0), "approach_object": (-0.6, 0.3, 0.0)}.get(
        state, (0, 0, 0)
    )
    scene.start()
    scene.into(state)
    scene.silent = {stream}
    for _ in range(5):
        assert scene.cycle().result is None  # 0.5 s of silence is still in time
    assert scene.cycle().result is None  # the first cycle past it: not yet
    out = scene.cycle()
    assert out.result["outcome"] == outcome and reason in out.result["reason"], out.result
    assert out.result["failure_state"] == state and out.stop_base


def test_a_stream_that_comes_back_after_one_silent_cycle_does_not_end_the_trial():
    scene = platform(controller_timeout=0.3)
    scene.pose = (-0.6, 0.3, 0.0)
    scene.start()
    scene.into("approach_object")
    scene.silent = {"status"}
    for _ in range(4):
        scene.cycle()
    scene.silent = set()
    assert scene.cycle().result is None and scene.core.running


EVERY_STREAM = {"odom", "tf", "wrench", "scan", "detection", "status"}


@pytest.mark.parametrize("back", [set(), {"odom"}])
def test_a_silence_ends_the_trial_only_once_the_other_streams_delivered_again(back):
    """A starved policy runs its queued cycles back to back, nothing taken in between, and after a
    stall DDS hands over one stream's backlog a moment after another's (benchmarks/stream_stall.py):
    finding the silence again on such a cycle is no evidence that the stream is gone."""
    scene = platform(sensor_timeout=0.5)
    scene.pose = (-0.6, 0.3, 0.0)
    scene.start()
    scene.into("approach_object")
    scene.silent = {"odom"}
    for _ in range(6):  # the 6th cycle is the first to find the odometry silent
        assert scene.cycle().result is None
    scene.silent = EVERY_STREAM  # back to back: nothing new from any stream
    for _ in range(3):
        assert scene.cycle().result is None
    scene.silent = back  # the others deliver again, the odometry with them or not
    out = scene.cycle()
    if back:
        assert out.result["outcome"] == "sensor_lost", out.result
        assert "no odom data for" in out.result["reason"]
    else:
        assert out.result is None and scene.core.running


def test_a_stream_not_needed_in_the_state_may_stay_silent():
    scene = platform(sensor_timeout=0.3)
    scene.pose = (-0.6, 0.3, 0.0)
    scene.start()
    scene.into("approach_object")
    scene.silent = {"wrench", "scan"}
    for _ in range(10):
        assert scene.cycle().result is None


def test_a_return_to_a_state_already_left_is_a_reported_violation():
    scene = platform(box_size_y=0.2)
    scene.status = {"mode": "reach", "converged": "false"}
    scene.pose = (-0.3, 0.0, 0.0)
    scene.start()
    scene.into("approach_object")
    scene.pose = (0.0, 0.0, 0.0)
    scene.into("reach")
    scene.pose = (-0.3, 0.0, 0.0)  # the base leaves the approach pose
    out = scene.into("approach_object")
    assert any(
        level == "warning"
        and text.startswith("refinement violated: re-entered 'approach_object' from 'reach'")
        for level, text in out.logs
    )
    assert scene.core.diagnostics()[0] == "warn"
    _, _, out = scene.core.cancel(scene.t)
    assert out.result["violations"] and not out.result["in_table_order"]


def test_a_parameter_set_that_breaks_the_table_is_refused_and_a_consistent_one_applies_mid_trial():
    values = {**defaults("platform"), **PLATFORM}
    with pytest.raises(ValueError, match="does not prepare 'reach'"):
        make_config({**values, "standoff": 1.2})
    with pytest.raises(ValueError, match="contact_release must not exceed"):
        make_config({**values, "contact_release": 2.0})
    with pytest.raises(ValueError, match="scenario must be one of"):
        make_config({**values, "scenario": "kitchen"})
    scene = platform()
    scene.pose = (-0.6, 0.3, 0.0)
    scene.start()
    scene.into("approach_object")
    scene.core.configure(make_config({**values, "timeout_approach_object": 1.0}))
    assert scene.core.trial.states[1].row is scene.core.cfg.table.states[1]
    out = scene.run_until(lambda o: o.result is not None, cycles=12)
    assert out.result["reason"] == "state 'approach_object' exceeded 1.0 s"


# -- the corner states --------------------------------------------------------------------------
def corner_in_plan_pickup(**params):
    """A corner scene whose palm touches at the start, and the commands of the cycle that
    entered plan_pickup."""
    scene = corner(**params)
    scene.wall = 0.9
    scene.status = {"mode": "guarded_move", "converged": "false"}
    scene.press("heel", "tips", force=2.0)
    scene.start()
    return scene, scene.into("plan_pickup")


def test_corner_guarded_move_targets_the_boxs_near_edge_by_the_measured_wall():
    scene = corner()
    scene.wall = 0.9
    scene.status = {"mode": "turn_drive_turn", "converged": "true"}
    scene.start()
    out = scene.into("guarded_move")
    assert out.mode == "guarded_move" and out.target is None  # the controller still drives the base
    scene.status = {"mode": "guarded_move", "converged": "false"}
    out = scene.cycle()
    wall = wall_ahead(scene.core.world)
    assert wall == pytest.approx(
        0.9 + scene.core.world.kin.pose("laser_link")[0][0]
    )  # robot at odom 0
    # the near bottom edge is twice as far from the wall as the box's centre
    assert out.target.position[0] == pytest.approx(0.75 - (wall - 0.75), abs=1e-3)
    assert out.target.yaw == pytest.approx(0.0, abs=1e-9)


def test_corner_guarded_move_without_a_wall_ahead_fails_with_the_reason():
    scene = corner()
    scene.status = {"mode": "guarded_move", "converged": "false"}
    scene.start()
    out = scene.run_until(lambda o: o.result is not None)
    assert (
        out.result["outcome"] == "plan_failed"
        and out.result["reason"] == "no laser return from the wall ahead"
    )
    assert out.result["failure_state"] == "guarded_move"


def test_plan_pickup_sets_the_wall_then_calls_the_planner_and_executes_the_plan():
    scene, out = corner_in_plan_pickup()
    request, wall = out.set_planner_wall
    assert wall == pytest.approx(wall_ahead(scene.core.world)) and out.call_plan is None
    assert out.mode == "guarded_move"  # the guarded move keeps the touch meanwhile
    assert scene.cycle().call_plan is None  # waiting for the parameter's answer
    scene.answers = [Answer(request, True, "")]
    out = scene.cycle()
    assert out.call_plan is not None and out.set_planner_wall is None
    scene.answers = [Answer(out.call_plan, True, "PUSH 1.0 cm, LIFT 2 deg")]
    out = scene.cycle()
    assert ("info", "plan: PUSH 1.0 cm, LIFT 2 deg") in out.logs and out.mode == "guarded_move"
    out = scene.cycle()  # plan_ready: the next cycle executes it
    assert out.states == ["execute_plan"] and out.mode == "execute_plan"
    scene.status = {
        "mode": "execute_plan",
        "converged": "false",
        "plan_segment": "1",
        "plan_segments": "2",
        "plan_segment_progress": "0.5",
    }
    assert scene.cycle().result is None
    scene.status = {"mode": "execute_plan", "converged": "true"}
    out = scene.cycle()
    assert out.result["success"] and out.mode == "hold" and out.stop_base  # the corner robot holds
    assert out.result["visited"] == ["plan_pickup", "execute_plan"]


def test_the_corner_touch_under_no_edge_leaves_the_estimate_and_says_so():
    scene = corner()
    scene.wall = 0.9
    scene.status = {"mode": "guarded_move", "converged": "false"}
    scene.start()
    scene.into("guarded_move")
    mean = scene.core.world.estimator.mean.copy()
    scene.press("tips", force=2.0)
    out = scene.into("plan_pickup", cycles=2)
    assert (
        "warning",
        "touch: the palm's face is not under a leaning box's edge; estimate unchanged",
    ) in out.logs
    assert np.allclose(scene.core.world.estimator.mean, mean, atol=1e-3)


@pytest.mark.parametrize(
    "answer,reason",
    [
        ("wall", "palm_planner refused wall_along_heading: read-only"),
        ("plan", "/plan_pickup failed: no plan from the start"),
    ],
)
def test_a_refused_wall_or_plan_fails_the_trial_with_the_reason(answer, reason):
    scene, out = corner_in_plan_pickup()
    request = out.set_planner_wall[0]
    if answer == "wall":
        scene.answers = [Answer(request, False, "read-only")]
    else:
        scene.answers = [Answer(request, True, "")]
        scene.answers = [Answer(scene.cycle().call_plan, False, "no plan from the start")]
    out = scene.cycle()
    assert out.result["outcome"] == "plan_failed" and out.result["reason"] == reason
    assert out.result["failure_state"] == "plan_pickup" and out.mode == "hold" and out.stop_base


def test_no_planner_for_five_seconds_or_no_answer_in_plan_timeout_fails_the_trial():
    scene, _ = corner_in_plan_pickup()
    scene.plan_service = False
    out = scene.run_until(lambda o: o.result is not None, cycles=60)
    assert out.result["reason"] == "/plan_pickup is not available" and scene.t - 5.0 > 0
    scene, out = corner_in_plan_pickup(plan_timeout=2.0)
    scene.answers = [Answer(out.set_planner_wall[0], True, "")]
    assert scene.cycle().call_plan is not None
    out = scene.run_until(lambda o: o.result is not None, cycles=30)
    assert out.result["reason"] == "/plan_pickup gave no answer in 2 s"


def test_the_plan_answer_waits_while_the_touch_is_lost_and_counts_on_return():
    scene, out = corner_in_plan_pickup()
    scene.answers = [Answer(out.set_planner_wall[0], True, "")]
    plan = scene.cycle().call_plan
    scene.press("heel", "tips", force=0.0)  # the touch released: back to guarded_move
    scene.into("guarded_move", cycles=6)
    scene.answers = [Answer(plan, True, "PUSH 1.0 cm")]  # answered meanwhile
    scene.cycle()
    scene.press("heel", "tips", force=2.0)
    out = scene.into(
        "execute_plan", cycles=4
    )  # through plan_pickup: the answer was kept, no new call
    assert out.call_plan is None and scene.core.trial.plan_ready
