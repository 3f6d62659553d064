"""The refining state table: structure checks on the data, classification, run-time monitor."""

import dataclasses

import pytest

from refining_policy.state_table import (
    ContactSwitch,
    Predicate,
    RefinementMonitor,
    RefiningTable,
    Situation,
    State,
    Thresholds,
    corner_table,
    platform_table,
)


@pytest.mark.parametrize("build", [platform_table, corner_table])
def test_shipped_tables_are_refining_sequences(build):
    table = build()
    assert table.problems() == []
    assert table.check() is table


def test_platform_table_is_table_three():
    table = platform_table()
    assert [s.name for s in table.states] == [
        "approach_region",
        "approach_object",
        "reach",
        "guarded_move",
        "comply",
        "lift",
    ]
    assert [s.controller for s in table.states] == [
        "follow_path",
        "turn_drive_turn",
        "reach",
        "guarded_move",
        "comply",
        "lift",
    ]


def test_corner_table_fine_stages_are_the_palm_plan():
    names = [s.name for s in corner_table().states]
    assert names[-3:] == ["guarded_move", "plan_pickup", "execute_plan"]


def test_later_conditions_add_to_earlier_ones():
    states = platform_table().states
    for a, b in zip(states, states[1:]):
        assert set(a.condition) <= set(b.condition)


def test_nesting_violation_is_reported():
    good = platform_table()
    states = list(good.states)
    # 'comply' that forgets the guarded move's palm distance: its domain is no longer nested.
    states[4] = dataclasses.replace(
        states[4], condition=tuple(p for p in states[4].condition if p.variable != "d_palms")
    )
    problems = RefiningTable("broken", tuple(states)).problems()
    assert any("not nested" in p and "d_palms" in p for p in problems)
    with pytest.raises(ValueError, match="not a refining sequence"):
        RefiningTable("broken", tuple(states)).check()


def test_prepares_violation_is_reported_for_inconsistent_thresholds():
    # Standing off 0.7 m cannot deliver the base inside r < 0.7 m.
    table = platform_table(Thresholds(standoff=0.7))
    assert any("does not prepare 'reach'" in p for p in table.problems())


def test_predicates_refuse_unknown_variables():
    with pytest.raises(ValueError):
        Predicate("speed", "<", 1.0)
    with pytest.raises(ValueError):
        Predicate("d_base", "<=", 1.0)


def test_classify_picks_smallest_domain():
    table = platform_table()
    far = Situation(d_base=3.0)
    assert table.states[table.classify(far)].name == "approach_region"
    mid = Situation(d_base=2.2)
    assert table.states[table.classify(mid)].name == "approach_object"
    # Near but not at the approach pose: still approach_object (the base is still driving).
    assert table.states[table.classify(Situation(d_base=0.65))].name == "approach_object"
    at_pose = Situation(
        d_base=0.62, pose_error=0.02, heading_error=0.02, base_speed=0.0, d_palms=0.5
    )
    assert table.states[table.classify(at_pose)].name == "reach"
    # At the pose but still turning: not yet reach.
    turning = dataclasses.replace(at_pose, base_speed=0.1)
    assert table.states[table.classify(turning)].name == "approach_object"
    touching = dataclasses.replace(at_pose, d_palms=0.01, c_palms=True)
    assert table.states[table.classify(touching)].name == "comply"
    flat = dataclasses.replace(touching, c_heel=True, c_tips=True)
    assert table.states[table.classify(flat)].name == "lift"
    assert not table.succeeded(flat)
    lifted = dataclasses.replace(flat, lift_height=0.12)
    assert table.succeeded(lifted)
    # The palms carry the box a little away from where it was estimated: the entered last state's
    # loosened domain still holds, so success is not held back by the estimate's lag.
    lagging = dataclasses.replace(lifted, d_palms=1.2 * Thresholds().palm_radius)
    assert not table.succeeded(lagging) and table.succeeded(lagging, slack=0.5)


def test_contact_alone_does_not_skip_the_domain_chain():
    # Contact without the base at the object is not state 5: conditions are cumulative.
    table = platform_table()
    assert table.classify(Situation(d_base=2.0, c_palms=True, c_heel=True, c_tips=True)) == 1


def test_monitor_records_order_durations_and_reentry():
    table = platform_table()
    monitor = RefinementMonitor(table)
    for t, i in [(0.0, 1), (1.0, 1), (5.0, 2), (6.0, 3)]:
        assert monitor.observe(i, t) is None
    violation = monitor.observe(2, 7.5)
    assert violation is not None and violation.state == "reach" and violation.left == "guarded_move"
    monitor.close(9.0)
    assert monitor.visited == ["approach_object", "reach", "guarded_move", "reach"]
    assert monitor.durations == pytest.approx(
        {"approach_object": 5.0, "reach": 2.5, "guarded_move": 1.5}
    )
    assert not monitor.in_table_order()
    assert "re-entered 'reach'" in str(monitor.violations[0])


def test_monitor_accepts_skipped_states():
    monitor = RefinementMonitor(platform_table())
    for t, i in enumerate([1, 2, 4, 5]):
        assert monitor.observe(i, float(t)) is None
    assert monitor.in_table_order() and monitor.violations == []


def test_empty_table_and_goal_less_last_state_are_problems():
    assert RefiningTable("empty", ()).problems() == ["the table has no states"]
    only = State("a", "hold", (), ())
    assert any("no goal" in p for p in RefiningTable("t", (only,)).problems())


def test_hysteresis_keeps_an_entered_state_on_boundary_noise():
    table = platform_table(Thresholds(pose_tolerance=0.05))
    reach = table.index("reach")
    noisy = Situation(d_base=0.62, pose_error=0.06, heading_error=0.02, base_speed=0.0, d_palms=0.5)
    # Not yet in reach: 6 cm is outside the 5 cm tolerance.
    assert table.classify(noisy) == reach - 1
    # Already in reach: 6 cm is inside the loosened 7.5 cm, so no fall back (no re-entry).
    assert table.classify(noisy, current=reach, slack=0.5) == reach
    # A real departure still counts.
    assert (
        table.classify(dataclasses.replace(noisy, pose_error=0.2), current=reach, slack=0.5)
        == reach - 1
    )


def test_inherited_conditions_keep_their_hysteresis_into_the_next_state():
    table = platform_table(Thresholds(pose_tolerance=0.05))
    reach = table.index("reach")
    # In reach, the base has drifted to 6 cm (inside the loosened 7.5 cm) and the palms arrived.
    drifted = Situation(
        d_base=0.62, pose_error=0.06, heading_error=0.02, base_speed=0.0, d_palms=0.05
    )
    assert table.classify(drifted, current=reach, slack=0.5) == table.index("guarded_move")
    # The predicate the next state adds is still entered on its exact threshold.
    far_palms = dataclasses.replace(drifted, d_palms=0.25)
    assert table.classify(far_palms, current=reach, slack=0.5) == reach


# The corner palm's tips force at 50 Hz as the first PUSH began (seed 13 of runs/final/corner, N).
SEED_13_TIPS = [1.21, 1.17, 0.20, 0.06, 0.34, 0.45, 0.54, 0.34, 0.9, 1.6, 2.5]


def _switch(forces, release_time, start=0.0, period=0.02):
    switch, states = ContactSwitch(), []
    for k, f in enumerate(forces):
        states.append(
            switch.update(
                f, start + k * period, threshold=1.0, release=0.2, release_time=release_time
            )
        )
    return states


def test_contact_is_made_above_the_threshold_and_kept_down_to_the_release():
    assert _switch([0.5, 0.9, 1.1, 0.6, 0.25], 0.0) == [False, False, True, True, True]


def test_a_dip_of_a_few_samples_does_not_release_the_contact():
    assert all(_switch(SEED_13_TIPS, release_time=0.3))
    # Released at once (the trial's guarded_move re-entry) without the release time.
    assert _switch(SEED_13_TIPS, release_time=0.0)[3] is False


def test_a_real_loss_of_contact_is_released_after_the_release_time():
    states = _switch([1.5] + [0.0] * 30, release_time=0.3)  # 20 ms samples
    assert states[:15] == [True] * 15 and not any(states[16:])
    # Released, it is made again only above the threshold, not at the release.
    switch = ContactSwitch()
    assert [
        switch.update(f, 0.02 * k, 1.0, 0.2, 0.0) for k, f in enumerate([1.5, 0.1, 0.5, 1.2])
    ] == [True, False, False, True]
