"""Running a node until Ctrl-C or shutdown, shared by the policy and the controller executables."""
from __future__ import annotations

from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


def spin_node(make_node: Callable[[], Node], args: list[str] | None = None) -> None:
    """Spin the node `make_node` builds until Ctrl-C (SIGINT) or an external shutdown.

    Under load a message can be taken while SIGINT shuts the context down; rclpy then raises a
    RuntimeError from `take_message` (also seen in ros/joint_state_publisher#117). Once the
    context is gone that is the shutdown, not a fault; while it is alive the error is real.
    """
    rclpy.init(args=args)
    node = make_node()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        if rclpy.ok():
            raise
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
