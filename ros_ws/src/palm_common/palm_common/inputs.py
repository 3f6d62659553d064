"""Inputs a node reads when it needs them, instead of being called for every message.

rclpy runs a Python callback for every message a subscription receives; at the simulator's
rates (joint states at 100 Hz, four wrench sensors at 50 Hz, times the real-time factor) that
per-message executor cost was most of what the 10 Hz policy and the planner spent
(docs/performance.md). A `Polled` subscription leaves the messages in the DDS reader's
keep-last history, which costs no Python at all, and its node takes them at its own cycle:
`take_latest` for a stream only sampled (older samples were overwritten inside DDS), `take_all`
for one whose every sample counts (odometry speeds, contact switches).

The subscriptions belong to a hidden companion node (`_<node>_inputs`) that no executor spins, so
no executor ever waits on them. Topic names are resolved by the owning node first, so its
namespace and command-line remappings (`-r /odom:=/robot/odom`) apply to them as to its own.
"""

from __future__ import annotations

from typing import Generic, TypeVar

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

MsgT = TypeVar("MsgT")


class Polled(Generic[MsgT]):
    """One polled subscription: the messages received since the last take, at most `depth`."""

    def __init__(self, subscription, node: Node):
        self._subscription = subscription
        self._node = node

    @property
    def topic(self) -> str:
        return self._subscription.topic_name

    def take_all(self) -> list[MsgT]:
        """Every message waiting, oldest first (the reader keeps the newest `depth`)."""
        out: list[MsgT] = []
        sub = self._subscription
        with sub.handle:
            while True:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
                if taken is None:
                    return out
                out.append(taken[0])

    def take_latest(self) -> MsgT | None:
        """The newest message waiting (None if none arrived since the last take)."""
        messages = self.take_all()
        return messages[-1] if messages else None

    def close(self) -> None:
        """Ends the subscription: DDS stops delivering to it (a stream taken only for a while)."""
        self._node.destroy_subscription(self._subscription)


class PolledInputs:
    """The polled subscriptions of one node, on its hidden companion node."""

    def __init__(self, owner: Node):
        self._owner = owner
        self._reader = Node(
            f"_{owner.get_name()}_inputs",
            namespace=owner.get_namespace(),
            context=owner.context,
            use_global_arguments=False,
            enable_rosout=False,
            start_parameter_services=False,
        )

    def subscribe(
        self,
        msg_type: type[MsgT],
        topic: str,
        depth: int,
        reliable: bool = False,
        raw: bool = False,
    ) -> Polled[MsgT]:
        """A subscription keeping the newest `depth` messages until taken; best effort unless
        `reliable` (a reliable reader also matches only reliable writers' full history); `raw`
        takes give the serialized bytes (read with palm_common.cdr: no Python message built)."""
        qos = QoSProfile(
            depth=depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        )
        name = self._owner.resolve_topic_name(topic)
        return Polled(
            self._reader.create_subscription(msg_type, name, _never_called, qos, raw=raw),
            self._reader,
        )

    def destroy(self) -> None:
        self._reader.destroy_node()


def _never_called(_msg) -> None:
    """The callback rclpy requires; no executor spins the companion node, so it never runs."""
    raise AssertionError("a polled subscription's callback ran: its node is being spun")


def stop_following_clock(node: Node) -> None:
    """Stops `node`'s clock from following /clock, when it is on sim time (on system time
    nothing changes): the clock stays a ROS-time clock, which the node may set with
    `set_ros_time_override` from a /clock it takes itself.

    For a node that needs the time only at a call (the planner) or takes it from its input's
    stamps (the controller): rclpy's TimeSource subscribes to /clock for the node's whole life,
    and every message costs a Python callback, and a wake-up of the process when nothing else
    arrives with it (0.16-0.36 ms of CPU each for an idle node, docs/performance.md). rclpy has
    no public way to drop that subscription and keep the clock on ROS time, hence its
    TimeSource's attribute.
    """
    source = node._time_source  # noqa: SLF001 - see the docstring
    if source.ros_time_is_active and source._clock_sub is not None:  # noqa: SLF001
        node.destroy_subscription(source._clock_sub)  # noqa: SLF001
        source._clock_sub = None  # noqa: SLF001
