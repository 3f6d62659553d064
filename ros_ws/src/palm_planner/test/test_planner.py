"""The planner on the reference corner task: order of actions, mechanics along the plan,
failures."""

import math

import numpy as np
import pytest

from palm_planner.actions import Action, moved
from palm_planner.configuration import RobotConfig, Solver, Task
from palm_planner.mechanics import allowed_palm_velocities, is_stable
from palm_planner.actions import apply
from palm_planner.planner import (
    PAPER_GEOMETRY,
    PAPER_START,
    PAPER_TASK,
    REFERENCE_START,
    merged,
    plan_pickup,
    start_holding,
)
from palm_planner.search import (
    SearchLimits,
    Step,
    flush_error,
    goal_contacts,
    GOAL_MODES,
    is_goal,
    partial_goal,
)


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
    """Fig. 9 / section 4.3: main actions in the order TILT-UP, PUSH, LIFT (the shortest plan
    needs no PUSH: the LIFT reaches the goal surface inside a grid step, docs/planner.md), then
    post-processing that slides the palm under the box and a final TILT-UP; the heel-pivot robot
    from the same start cannot begin with a TILT-UP."""
    plan = plan_pickup(PAPER_TASK, PAPER_START, PAPER_GEOMETRY)
    assert plan.success, plan.reason
    main = [s.action for s in plan.steps if not s.post]
    assert main[0] == "TILT-UP" and main[-1] == "LIFT"
    assert main in (["TILT-UP", "LIFT"], ["TILT-UP", "PUSH", "LIFT"])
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
        n = int(
            step.amount / res[action.value.axis] + 1e-6
        )  # whole grid steps, then the partial one
        amounts = [res[action.value.axis]] * n + [step.amount - n * res[action.value.axis]]
        for amount in amounts:
            if amount <= 1e-12:
                continue
            mode = (action.value.mode,) * 3
            assert is_stable(list(state.contacts), mode, state.com, Task().weight)
            cone = allowed_palm_velocities(list(state.contacts), mode, state.com, 2, Task().weight)
            v = state.palm.velocity_at(
                state.contacts[2].point, action.rate, solver.geometry, state.config.arm
            )
            assert cone.contains(v)
            state = solver.solve(moved(state.config, action, amount), near=state.tilt)
            assert state is not None
    contacts, _, com = goal_contacts(
        solver, plan.steps[[s.post for s in plan.steps].index(True) - 1].end
    )
    assert is_stable(contacts, GOAL_MODES, com, Task().weight)


def test_plan_ends_with_the_box_on_a_level_palm(plan):
    last = plan.steps[-1]
    assert last.end.palm == pytest.approx(0.0)
    assert last.box[:, 0].min() > 0.0 and last.box[:, 1].min() > 0.0  # clear of wall and floor


def test_search_limit_failure_says_how_many_states():
    out = plan_pickup(Task(), REFERENCE_START, limits=SearchLimits(max_states=1))
    assert not out.success and "explored" in out.reason


def _named(start: RobotConfig) -> list[str]:
    return [
        f"{start.distance * 100:.1f} cm from the wall",
        f"arm {math.degrees(start.arm):.1f} deg",
        f"palm {math.degrees(start.palm):.1f} deg",
    ]


def test_invalid_start_is_refused():
    far = RobotConfig(REFERENCE_START.distance + 0.4, REFERENCE_START.arm, REFERENCE_START.palm)
    out = plan_pickup(Task(), far)
    assert not out.success and "start configuration" in out.reason
    assert all(part in out.reason for part in _named(far)), out.reason


def test_no_plan_names_the_start_and_where_the_palm_touches_the_box():
    """A failure says from where: wall distance, arm and palm, the box's tilt and how far from the
    palm's tips the contact is (a touch too near the tips has no plan, docs/planner.md)."""
    for from_tip in (0.04, 0.025):
        start = start_holding(Task(), math.radians(15.0), math.radians(-25.0), from_tip)
        out = plan_pickup(Task(), start, limits=SearchLimits(max_states=1))
        assert not out.success and "explored" in out.reason
        expected = _named(start) + [
            "box tilt 15.0 deg",
            f"contact {from_tip * 100:.1f} cm from the palm's tips",
        ]
        assert all(part in out.reason for part in expected), out.reason


#: a corner trial's /plan_pickup start (seed 1, the wall from the laser, odometry, encoders): a
#: search that tests only each step's end ends there with "no plan: the reachable space is
#: exhausted"
SEED1_START = RobotConfig(0.7792, -0.2997, -0.4292)


def test_the_goal_surface_inside_a_step_whose_end_is_invalid_is_reached():
    """Seven PUSHes from seed 1's start the palm is 0.1 deg from flush; the surface lies 0.4 mm
    into the next 5 mm PUSH, but that step's end is invalid (past flush the box turns up fast,
    beyond the contact's continuation). The goal is still reached, and seed 1's start plans."""
    solver = Solver(Task())
    state = solver.solve(SEED1_START)
    for _ in range(7):
        state = apply(solver, state, Action.PUSH, 0.005, 2)
    assert -math.radians(0.5) < flush_error(state) < 0.0
    assert solver.solve(moved(state.config, Action.PUSH, 0.005), near=state.tilt) is None
    hit = partial_goal(solver, state, Action.PUSH, 0.005, 2)
    assert hit is not None
    amount, reached = hit
    assert 0.0 < amount < 0.001
    assert is_goal(solver, moved(state.config, Action.PUSH, amount))
    assert abs(flush_error(reached)) < math.radians(0.01)
    plan = plan_pickup(Task(), SEED1_START)
    assert plan.success, plan.reason
    assert plan.steps[-1].action == "TILT-UP" and plan.steps[-1].end.palm == pytest.approx(0.0)


def test_trajectory_times_follow_the_nominal_speeds(plan):
    traj = plan.trajectory(0.02, 0.1, 0.1)
    assert [c for _, c in traj] == plan.configs()
    times = [t for t, _ in traj]
    assert times[0] == 0.0 and all(b > a for a, b in zip(times, times[1:]))
    for (t0, a), (t1, b), step in zip(traj, traj[1:], plan.steps):
        speed = 0.02 if step.action in ("PUSH", "PULL") else 0.1
        assert t1 - t0 == pytest.approx(step.amount / speed)


def test_consecutive_actions_of_one_kind_are_one_step(plan):
    """The search's last PUSH and the post-processing's first were listed apart ('PUSH 0.3 cm,
    PUSH 4.0 cm'); merged, they are one step from the first's start to the second's end."""
    a, b, c, d = (RobotConfig(0.5 - 0.01 * k, 0.1, 0.0) for k in range(4))
    box = np.zeros((4, 2))
    search_push = Step("PUSH", 0.01, a, b, box, ("SL", "SL", "SR"))
    post_push = Step("PUSH", 0.01, b, c, box, ("SL", "BR", "SR"), post=True)
    lift = Step("LIFT", 0.02, c, d, box, ("SL", "BR", "SR"), post=True)
    out = merged([search_push, post_push, lift])
    assert [(s.action, s.start, s.end, s.post) for s in out] == [
        ("PUSH", a, c, False),
        ("LIFT", c, d, True),
    ]
    assert out[0].amount == pytest.approx(0.02) and out[0].modes == ("SL", "SL", "SR")
    for p in (plan, plan_pickup(PAPER_TASK, PAPER_START, PAPER_GEOMETRY)):
        actions = [s.action for s in p.steps]
        assert all(x != y for x, y in zip(actions, actions[1:])), p.summary()
