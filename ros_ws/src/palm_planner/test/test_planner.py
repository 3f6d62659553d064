"""The planner on the reference corner task: order of actions, mechanics along the plan, failures."""
import dataclasses
import math

import numpy as np
import pytest

from palm_planner.actions import Action, moved
from palm_planner.configuration import RobotConfig, Solver, Task
from palm_planner.contact import Mode
from palm_planner.mechanics import allowed_palm_velocities, is_stable
from palm_planner.planner import PAPER_GEOMETRY, PAPER_START, PAPER_TASK, REFERENCE_START, plan_pickup
from palm_planner.search import SearchLimits, goal_contacts, GOAL_MODES


@pytest.fixture(scope="module")
def plan():
    return plan_pickup(Task(), REFERENCE_START)


def test_reference_plan_shape(plan):
    assert plan.success, plan.reason
    main = [s.action for s in plan.steps if not s.post]
    post = [s.action for s in plan.steps if s.post]
    assert main and set(main) <= {"PUSH", "LIFT"}
    assert post[-1] == "TILT-UP" and "PUSH" in post
    assert plan.summary().count(",") == len(plan.steps) - 1


def test_mid_pivot_reproduces_the_papers_plan_shape():
    """Fig. 9 / section 4.3: main actions TILT-UP, PUSH, LIFT in that order, then post-processing
    that slides the palm under the box and a final TILT-UP; the heel-pivot robot from the same
    start cannot begin with a TILT-UP."""
    plan = plan_pickup(PAPER_TASK, PAPER_START, PAPER_GEOMETRY)
    assert plan.success, plan.reason
    assert [s.action for s in plan.steps if not s.post] == ["TILT-UP", "PUSH", "LIFT"]
    post = [s.action for s in plan.steps if s.post]
    assert post[-1] == "TILT-UP" and set(post[:-1]) <= {"PUSH", "LIFT"} and post[:-1]
    tilt_up = plan.steps[0]
    assert tilt_up.modes == ("SL", "SL", "SL")
    solver = Solver(PAPER_TASK, PAPER_GEOMETRY)
    start = solver.solve(PAPER_START)
    after = solver.solve(moved(PAPER_START, Action.TILT_UP, math.radians(2.0)), near=start.tilt)
    assert after.tilt < start.tilt  # the box turns back down: wall and floor slide left (SL)
    heel = plan_pickup(PAPER_TASK, PAPER_START)  # same configuration, pivot at the heel
    assert not heel.success or heel.steps[0].action != "TILT-UP"


def test_every_main_state_is_stable_with_the_required_mode(plan):
    """Walk the main actions on the grid again and check stability + palm velocity at each state."""
    solver = Solver(Task())
    state = solver.solve(plan.start)
    res = SearchLimits().resolution
    for step in [s for s in plan.steps if not s.post]:
        action = Action.from_label(step.action)
        n = int(round(step.amount / res[action.value.axis]))
        amounts = [res[action.value.axis]] * n + [step.amount - n * res[action.value.axis]]
        for amount in amounts:
            if amount <= 1e-12:
                continue
            mode = (action.value.mode,) * 3
            assert is_stable(list(state.contacts), mode, state.com, Task().weight)
            cone = allowed_palm_velocities(list(state.contacts), mode, state.com, 2, Task().weight)
            v = state.palm.velocity_at(state.contacts[2].point, action.rate, solver.geometry, state.config.arm)
            assert cone.contains(v)
            state = solver.solve(moved(state.config, action, amount), near=state.tilt)
            assert state is not None
    contacts, _, com = goal_contacts(solver, plan.steps[[s.post for s in plan.steps].index(True) - 1].end)
    assert is_stable(contacts, GOAL_MODES, com, Task().weight)


def test_plan_ends_with_the_box_on_a_level_palm(plan):
    last = plan.steps[-1]
    assert last.end.palm == pytest.approx(0.0)
    assert last.box[:, 0].min() > 0.0 and last.box[:, 1].min() > 0.0  # clear of wall and floor


def test_search_limit_failure_says_how_many_states():
    out = plan_pickup(Task(), REFERENCE_START, limits=SearchLimits(max_states=1))
    assert not out.success and "explored" in out.reason


def test_invalid_start_is_refused():
    far = RobotConfig(REFERENCE_START.distance + 0.4, REFERENCE_START.arm, REFERENCE_START.palm)
    out = plan_pickup(Task(), far)
    assert not out.success and "start configuration" in out.reason


def test_trajectory_times_follow_the_nominal_speeds(plan):
    traj = plan.trajectory(0.02, 0.1, 0.1)
    assert [c for _, c in traj] == plan.configs()
    times = [t for t, _ in traj]
    assert times[0] == 0.0 and all(b > a for a, b in zip(times, times[1:]))
    for (t0, a), (t1, b), step in zip(traj, traj[1:], plan.steps):
        speed = 0.02 if step.action in ("PUSH", "PULL") else 0.1
        assert t1 - t0 == pytest.approx(step.amount / speed)
