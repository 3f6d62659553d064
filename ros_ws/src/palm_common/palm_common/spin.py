"""Running a node until Ctrl-C or shutdown, the same way in every executable of the project.

The executor is rclpy's EventsExecutor: its waiting and dispatch are C++, about a third of the
CPU per received message of the SingleThreadedExecutor (benchmarks/rclpy_message_cost.py,
docs/performance.md). It runs timers on sim time and services as the other executors do. Its
`spin()` in this rclpy (7.1.6) runs no timer and never returns, even after shutdown (checked:
a 100 Hz timer never fired, `rclpy.shutdown()` from a timer or a thread did not end it), while
`spin_once` works; so `spin_until_shutdown` loops over `spin_once`.
"""

from __future__ import annotations

from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

from palm_common.params import exit_on_bad_parameter
from palm_common.process import exit_now, wait_for_start_gate


def make_executor() -> EventsExecutor:
    """The project's executor (one place to change it)."""
    return EventsExecutor()


def spin_until_shutdown(executor: EventsExecutor, period: float = 0.25) -> None:
    """Spin until the context shuts down (Ctrl-C does that); each `spin_once` waits at most
    `period` and releases the GIL while it waits. A shutdown from another thread (the
    simulator's Ctrl-C) is the end, not an error."""
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=period)
    except ExternalShutdownException:
        pass


def spin_node(make_node: Callable[[], Node], args: list[str] | None = None) -> None:
    """Spin the node `make_node` builds until Ctrl-C (SIGINT) or an external shutdown.

    Under load a message can be taken while SIGINT shuts the context down; rclpy then raises a
    RuntimeError from `take_message` (also seen in ros/joint_state_publisher#117). Once the
    context is gone that is the shutdown, not a fault; while it is alive the error is real.
    A start parameter the node refuses ends the process with its one line (palm_common.params).
    A gated child (palm_common.process) joins the graph only when its parent lets it.
    """
    if not wait_for_start_gate():
        exit_now()
    rclpy.init(args=args)
    with exit_on_bad_parameter(rclpy.try_shutdown):
        node = make_node()
    executor = make_executor()
    executor.add_node(node)
    try:
        spin_until_shutdown(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        if rclpy.ok():
            raise
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    exit_now()
