"""Log lines throttled per reason, not per call site.

rclpy's `throttle_duration_sec` keeps one timer per call site: after one refusal is logged, a
different refusal at the same call site within that period is never logged (issue 17). A
`ReasonThrottle` keeps one timer per message text instead, so each distinct reason is logged at
most once a period and none is hidden behind another.
"""

from __future__ import annotations

import time
from collections.abc import Callable

#: distinct reasons remembered before those older than the period are forgotten
MAX_REASONS = 256


class ReasonThrottle:
    """Warnings to `logger`, each distinct text at most once every `period` seconds (wall)."""

    def __init__(
        self, logger, period: float = 1.0, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.logger = logger
        self.period = period
        self.clock = clock
        self._last: dict[str, float] = {}  # text -> when it was last logged

    def warning(self, text: str) -> bool:
        """Log `text` unless the same text was logged less than `period` ago; whether it was."""
        now = self.clock()
        last = self._last.get(text)
        if last is not None and now - last < self.period:
            return False
        if len(self._last) >= MAX_REASONS:  # reasons carrying values could grow it without bound
            self._last = {k: t for k, t in self._last.items() if now - t < self.period}
        self._last[text] = now
        self.logger.warning(text)
        return True
