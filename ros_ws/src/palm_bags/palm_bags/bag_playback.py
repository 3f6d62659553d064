"""Playback timing: when each recorded message is due, at a rate that may change mid-play."""

from __future__ import annotations


class PlaybackClock:
    """Maps bag time (ns) to a monotonic wall time (s) through an anchor and a rate.

    Changing the rate re-anchors at the current point, so bag time stays continuous: the part
    already played keeps its timing and only what follows speeds up or slows down.
    """

    def __init__(self, bag_start_ns: int, wall_start: float, rate: float = 1.0):
        if rate <= 0.0:
            raise ValueError(f"rate must be positive, got {rate}")
        self._bag_anchor = bag_start_ns
        self._wall_anchor = wall_start
        self.rate = rate

    def wall_time(self, bag_ns: int) -> float:
        """When a message stamped `bag_ns` is due."""
        return self._wall_anchor + (bag_ns - self._bag_anchor) * 1e-9 / self.rate

    def bag_time(self, wall: float) -> int:
        """The bag time being played at wall time `wall` (what /clock publishes)."""
        return self._bag_anchor + int(round((wall - self._wall_anchor) * self.rate * 1e9))

    def set_rate(self, rate: float, wall_now: float) -> None:
        if rate <= 0.0:
            raise ValueError(f"rate must be positive, got {rate}")
        self._bag_anchor = self.bag_time(wall_now)
        self._wall_anchor = wall_now
        self.rate = rate


def unknown_topics(requested: list[str], available: list[str]) -> list[str]:
    """Requested topic names that the bag (or graph) does not have, in request order."""
    known = set(available)
    return [t for t in requested if t not in known]
