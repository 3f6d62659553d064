"""What the bag tools do before rclpy is imported: a clean stop on SIGINT/SIGTERM, CLI parsing.

The tools install it first thing in `main`, before rclpy and the message packages are imported
(1-3 s under load): until then a SIGINT from a Python parent would be a KeyboardInterrupt with
a traceback, and one from a shell background job (which starts with SIGINT ignored) would be
lost. Installed, both only set the flag, and the tool closes a complete bag. bag_record's
executable blocks both signals from the process's start (scripts/bag_record); StopFlag unblocks
them once its handlers are set, and one sent meanwhile is delivered then.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopFlag:
    """Set by SIGINT or SIGTERM, so a tool finishes its bag instead of dying mid-write."""

    def __init__(self) -> None:
        self.event = threading.Event()
        self.signal: int | None = None
        for sig in STOP_SIGNALS:
            signal.signal(sig, self._on_signal)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)  # a pending one arrives now

    def _on_signal(self, signum, _frame) -> None:
        self.signal = signum
        self.event.set()

    def __bool__(self) -> bool:
        return self.event.is_set()


def without_ros_args(argv: list[str]) -> list[str]:
    """`argv` without its `--ros-args ... [--]` sections (what rclpy's remove_ros_args does)."""
    kept, in_ros = [], False
    for arg in argv:
        if arg == "--ros-args":
            in_ros = True
        elif in_ros and arg == "--":
            in_ros = False
        elif not in_ros:
            kept.append(arg)
    return kept


def parse_cli(parser: argparse.ArgumentParser, argv: list[str] | None) -> argparse.Namespace:
    """The tool's own arguments, with everything after --ros-args left for rclpy."""
    argv = sys.argv if argv is None else argv
    return parser.parse_args(without_ros_args(argv)[1:])
