"""The simulator's pacing: the schedule of a real-time factor, no catch-up burst, one warning."""

import pytest

from sim_bridge.pacing import BEHIND_WINDOW, CATCH_UP_LIMIT, Pacer


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_steps_are_scheduled_at_the_factor():
    clock = FakeClock()
    pacer = Pacer(clock)
    assert pacer.delay(0.0, 8.0) == 0.0  # the first step anchors the schedule
    assert pacer.delay(0.8, 8.0) == pytest.approx(0.1)  # 0.8 s sim at 8x is 0.1 s wall
    clock.now += 0.1
    assert pacer.delay(0.8, 8.0) == pytest.approx(0.0)
    assert pacer.delay(0.0, 0.0) == 0.0 and pacer.delay(10.0, 0.0) == 0.0  # 0: as fast as possible


def test_a_stall_restarts_the_schedule_instead_of_bursting():
    clock = FakeClock()
    pacer = Pacer(clock)
    pacer.delay(0.0, 4.0)
    clock.now += 2 * CATCH_UP_LIMIT  # the process was descheduled
    assert pacer.delay(0.1, 4.0) == 0.0
    # the schedule starts again from here: the next 0.4 s sim take 0.1 s wall, not 0
    assert pacer.delay(0.5, 4.0) == pytest.approx(0.1)


def test_falling_behind_is_said_once_until_the_factor_is_met_again():
    clock = FakeClock()
    pacer = Pacer(clock)
    assert pacer.behind(0.0, 8.0) is None
    clock.now += BEHIND_WINDOW
    warning = pacer.behind(3.0 * BEHIND_WINDOW, 8.0)  # 3x of the 8x asked
    assert warning and "3.0x" in warning and "real_time_factor 8" in warning
    clock.now += BEHIND_WINDOW
    assert pacer.behind(6.0 * BEHIND_WINDOW, 8.0) is None  # still behind: said already
    clock.now += BEHIND_WINDOW
    assert pacer.behind(14.0 * BEHIND_WINDOW, 8.0) is None  # 8x met: ready to warn again
    clock.now += BEHIND_WINDOW
    assert pacer.behind(15.0 * BEHIND_WINDOW, 8.0) is not None


def test_a_pause_is_not_falling_behind():
    clock = FakeClock()
    pacer = Pacer(clock)
    pacer.behind(0.0, 8.0)
    clock.now += 10 * BEHIND_WINDOW  # paused: no sim time passes
    pacer.restart()
    assert pacer.behind(0.0, 8.0) is None
    clock.now += BEHIND_WINDOW
    assert pacer.behind(8.0 * BEHIND_WINDOW, 8.0) is None
