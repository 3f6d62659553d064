"""Pacing sim time to a real-time factor, and noticing when the machine cannot keep up (no ROS)."""

from __future__ import annotations

from collections.abc import Callable
import time

CATCH_UP_LIMIT = 0.25  # wall s behind schedule after which the schedule restarts (no burst)
BEHIND_WINDOW = 3.0  # wall s over which the achieved factor is judged
BEHIND_FRACTION = 0.9  # achieved / requested below this counts as falling behind


class Pacer:
    """Wall-time schedule of the stepping loop for `real_time_factor` (0: as fast as possible).

    `delay` says how long to wait before the next step. Running late by more than
    CATCH_UP_LIMIT restarts the schedule from now, so a stall is not followed by a burst of
    catch-up steps that would outrun the rest of the graph. `behind` returns a warning once
    when the factor achieved over BEHIND_WINDOW wall seconds stays under BEHIND_FRACTION of the
    requested one, and is ready to warn again once the factor has been met for a window.
    """

    def __init__(self, clock: Callable[[], float] = time.monotonic):
        self._clock = clock
        self._anchor: tuple[float, float, float] | None = None  # wall, sim, factor
        self._window: tuple[float, float] | None = None  # wall, sim
        self._warned = False

    def restart(self) -> None:
        """Forget the schedule and the window (after a pause or a reset of sim time)."""
        self._anchor = self._window = None

    def delay(self, sim_now: float, factor: float) -> float:
        """Wall seconds to wait before stepping on from `sim_now`."""
        wall = self._clock()
        if self._anchor is None or self._anchor[2] != factor or sim_now < self._anchor[1]:
            self._anchor = (wall, sim_now, factor)
        if factor <= 0.0:
            return 0.0
        anchor_wall, anchor_sim, _ = self._anchor
        delay = anchor_wall + (sim_now - anchor_sim) / factor - wall
        if delay < -CATCH_UP_LIMIT:
            self._anchor = (wall, sim_now, factor)
        return max(delay, 0.0)

    def behind(self, sim_now: float, factor: float) -> str | None:
        """A warning, once per episode, when the achieved factor stays under the requested one."""
        wall = self._clock()
        if factor <= 0.0 or self._window is None or sim_now < self._window[1]:
            self._window = (wall, sim_now)
            return None
        window_wall, window_sim = self._window
        if wall - window_wall < BEHIND_WINDOW:
            return None
        achieved = (sim_now - window_sim) / (wall - window_wall)
        self._window = (wall, sim_now)
        if achieved >= BEHIND_FRACTION * factor:
            self._warned = False
            return None
        if self._warned:
            return None
        self._warned = True
        return (
            f"falling behind: {achieved:.1f}x real time over the last {wall - window_wall:.1f} s "
            f"against real_time_factor {factor:g} (the machine is short of CPU; sim time stays "
            "exact, the trial just takes longer)"
        )
