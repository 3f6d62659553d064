"""Refusal logs throttled per reason (issue 17): a second reason within the period is logged."""

from palm_common.throttle import MAX_REASONS, ReasonThrottle


class Logger:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def warning(self, text: str) -> None:
        self.lines.append(text)


def test_each_reason_is_logged_once_a_period_and_none_hides_another():
    now = [0.0]
    log = Logger()
    throttle = ReasonThrottle(log, 1.0, clock=lambda: now[0])
    assert throttle.warning("refused /cmd_vel: not finite")
    now[0] = 0.2
    assert not throttle.warning("refused /cmd_vel: not finite")
    assert throttle.warning(
        "refused /joint_command: unknown joint 'x'"
    )  # a different reason: logged
    now[0] = 1.1
    assert throttle.warning("refused /cmd_vel: not finite")
    assert log.lines == [
        "refused /cmd_vel: not finite",
        "refused /joint_command: unknown joint 'x'",
        "refused /cmd_vel: not finite",
    ]


def test_reasons_carrying_values_do_not_grow_it_without_bound():
    now = [0.0]
    throttle = ReasonThrottle(Logger(), 1.0, clock=lambda: now[0])
    for k in range(3 * MAX_REASONS):
        now[0] = k * 0.01
        assert throttle.warning(f"refused: value {k}")
    assert len(throttle._last) <= MAX_REASONS
