"""The reference plan works physically: executed open loop in the corner physics core (PyBullet,
no ROS), the box ends on the palm alone, lifted clear of floor and wall."""

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from sim_bridge.world_params import SPECS
from sim_bridge.worlds import CornerWorld

from palm_planner.configuration import Solver, Task
from palm_planner.open_loop import (
    NOMINAL_SPEEDS,
    corner_world,
    execute,
    lift_until_touch,
    measured_config,
    outcome,
    place_start,
    run_plan,
)
from palm_planner.planner import (
    PAPER_GEOMETRY,
    PAPER_START,
    PAPER_TASK,
    REFERENCE_START,
    plan_pickup,
    start_holding,
)

SCENARIO = (
    Path(__file__).resolve().parents[2] / "palm_bringup" / "config" / "corner.yaml"
)  # the task spec


@pytest.fixture(scope="module")
def task():
    return Task()


@pytest.fixture(scope="module")
def plan(task):
    out = plan_pickup(task, REFERENCE_START)
    assert out.success, out.reason
    return out


@pytest.fixture
def world(task):
    w = corner_world(task)
    try:
        yield w
    finally:
        w.close()


def test_start_places_the_box_on_the_palm_against_floor(task, world):
    """The teleported start is physical: the box leans on palm and floor at about the planned
    tilt."""
    state = Solver(task).solve(REFERENCE_START)
    place_start(world, state)
    contacts = world.box_contacts()
    assert contacts["palm"] > 0.5 and contacts["floor"] > 0.5 and contacts["robot"] == 0.0
    _, quat = world.box_pose()
    tilt = 2.0 * math.atan2(quat[1], quat[3])
    assert abs(tilt - state.tilt) < math.radians(3.0)


def test_reference_plan_lifts_the_box_onto_the_palm_alone(task, plan, world):
    place_start(world, Solver(task).solve(plan.start))
    execute(world, plan.trajectory(*NOMINAL_SPEEDS))
    result = outcome(world, task)
    assert result.success, result.describe()
    assert result.contacts["palm"] == pytest.approx(
        task.weight, rel=0.05
    )  # it carries all the weight


def test_without_the_final_tilt_the_box_is_not_picked_up(task, plan, world):
    """The check can fail: stopping before the last TILT-UP leaves the box on the wall."""
    place_start(world, Solver(task).solve(plan.start))
    execute(world, plan.trajectory(*NOMINAL_SPEEDS)[:-1])
    result = outcome(world, task)
    assert not result.success
    assert result.contacts["wall"] > 0.0 or result.contacts["floor"] > 0.0


def test_joints_follow_the_trajectory(task, plan, world):
    """The open-loop executor ends at the plan's last configuration (encoders and odometry)."""
    place_start(world, Solver(task).solve(plan.start))
    odom0 = world.robot.odometry.x
    execute(world, plan.trajectory(*NOMINAL_SPEEDS))
    names, q, _, _ = world.joint_states()
    joints = dict(zip(names, q))
    end = plan.configs()[-1]
    assert np.allclose([joints["arm_joint"], joints["palm_joint"]], [end.arm, end.palm], atol=0.01)
    assert world.robot.odometry.x - odom0 == pytest.approx(
        plan.start.distance - end.distance, abs=0.002
    )


def test_papers_plan_shape_lifts_the_box_with_the_mid_pivot_robot():
    """The plan of the mid-pivot robot (TILT-UP first, then LIFT: docs/planner.md)
    (sim_bridge.worlds.corner_urdf(0.12)) lifts the box onto its palm alone."""
    plan = plan_pickup(PAPER_TASK, PAPER_START, PAPER_GEOMETRY)
    assert [s.action for s in plan.steps if not s.post][:1] == ["TILT-UP"]
    result = run_plan(PAPER_TASK, plan, geometry=PAPER_GEOMETRY)
    assert result.success, result.describe()
    assert result.contacts["palm"] == pytest.approx(PAPER_TASK.weight, rel=0.05)


def test_a_touch_under_the_chocked_boxs_raised_edge_is_a_start_whose_plan_lifts_the_box(task):
    """The trial's world (sim config: box tilted on its chocks, resting by itself): the palm put
    under the raised near edge (teleported 4 deg of arm below the holding configuration) and lifted
    until it touches is a plannable start, and that plan lifts the box onto the palm alone."""
    config = yaml.safe_load(SCENARIO.read_text())
    params = {**config["/**"]["ros__parameters"], **config["sim_bridge"]["ros__parameters"]}
    world = CornerWorld(
        {k: v for k, v in params.items() if k in SPECS} | {"start_wall_distance": 1.0}
    )
    try:
        world.step(240)
        _, quat = world.box_pose()
        assert math.degrees(2 * math.asin(quat[1])) == pytest.approx(
            math.degrees(params["box_tilt"]), abs=1.5
        )
        assert world.box_contacts()["chock"] > 0.5  # resting on the chocks, not on the robot
        holding = start_holding(task, params["box_tilt"], math.radians(-25.0), 0.04)
        world.set_robot_pose(params["wall_x"] - holding.distance, 0.0, 0.0)
        world.set_arm(holding.arm - math.radians(4.0), holding.palm)
        world.step(120)
        assert world.box_contacts()["palm"] == 0.0
        assert lift_until_touch(world) > 1.0
        plan = plan_pickup(task, measured_config(world))
        assert plan.success, plan.reason
        execute(world, plan.trajectory(*NOMINAL_SPEEDS))
        result = outcome(world, task)
        assert result.success, result.describe()
    finally:
        world.close()
