"""foxglove_relay: every ROS topic live in the Foxglove app through the Foxglove SDK's WebSocket
server (127.0.0.1 only).

Each topic is a channel of raw CDR with its `ros2msg` schema, resolved as the recorder resolves
it (bag_format.message_definition), so the app decodes it exactly as it decodes our bags. With
no client connected the relay costs next to nothing: a topic is subscribed over DDS only while a
client subscribes to its channel, and a message is logged only when the channel has a sink.
The SDK has no latching, so the transient-local topics (/robot_description, /tf_static, the
policy's state, the plan) are subscribed all the time, their last messages kept and re-sent to
every new subscriber. The asset handler serves `package://PKG/PATH` files from the packages'
share folders, so a URDF layer given the robot's file by URL finds it too.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import queue
import sys
import time
from pathlib import Path

import foxglove
import rclpy
from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

from .bag_format import BagError, message_class, message_definition, request_qos
from .bag_ros import qos_profile, qos_record

DISCOVERY_PERIOD = 1.0  # s wall between looks for new topics
LOOP_PERIOD = 0.05  # s wall: the longest a subscribe request waits to be served


def package_asset(uri: str) -> bytes | None:
    """The file a `package://PKG/PATH` URI names in PKG's share folder (None if none)."""
    if not uri.startswith("package://"):
        return None
    package, _, relative = uri[len("package://") :].partition("/")
    try:
        share = Path(get_package_share_directory(package))
    except (PackageNotFoundError, ValueError):
        return None
    path = Path(
        os.path.normpath(share / relative)
    )  # '..' removed; symlinks (--symlink-install) kept
    if share not in path.parents or not path.is_file():
        return None
    return path.read_bytes()


class _Listener(foxglove.ServerListener):
    """Hands the SDK thread's subscribe events to the node's loop (rclpy is not touched here)."""

    def __init__(self) -> None:
        self.events: queue.SimpleQueue[tuple[str, str]] = queue.SimpleQueue()

    def on_subscribe(self, client, channel) -> None:
        self.events.put(("subscribe", channel.topic))

    def on_unsubscribe(self, client, channel) -> None:
        self.events.put(("unsubscribe", channel.topic))


@dataclasses.dataclass
class _Topic:
    type_name: str
    channel: foxglove.Channel
    latched: bool
    clients: int = 0
    subscription: object | None = None
    last: bytes | None = None


class FoxgloveRelay(Node):
    """Advertises every ROS topic as a Foxglove channel and relays the ones clients watch."""

    def __init__(self, port: int) -> None:
        super().__init__("foxglove_relay")
        self.listener = _Listener()
        self.topics: dict[str, _Topic] = {}
        self.skipped: set[str] = set()
        self.server = foxglove.start_server(
            name="palm pickup",
            host="127.0.0.1",
            port=port,
            server_listener=self.listener,
            asset_handler=package_asset,
        )
        self.get_logger().info(f"Foxglove WebSocket server on ws://127.0.0.1:{self.server.port}")

    def discover(self) -> None:
        """Advertises each new topic that has a publisher and a resolvable type."""
        for name, types in self.get_topic_names_and_types():
            if name in self.topics or name in self.skipped:
                continue
            publishers = self.get_publishers_info_by_topic(name)
            if not publishers:
                continue
            if len(types) != 1:
                self._skip(name, f"it has several types {types}")
                continue
            try:
                schema = foxglove.Schema(
                    name=types[0], encoding="ros2msg", data=message_definition(types[0]).encode()
                )
                message_class(types[0])
            except BagError as err:
                self._skip(name, str(err))
                continue
            latched = (
                request_qos([qos_record(p.qos_profile) for p in publishers]).durability
                == "transient_local"
            )
            topic = _Topic(
                types[0], foxglove.Channel(name, schema=schema, message_encoding="cdr"), latched
            )
            self.topics[name] = topic
            if latched:
                self._subscribe(name, topic)

    def serve_events(self) -> None:
        """Subscribes over DDS on a channel's first client, unsubscribes after its last one,
        re-sends a latched topic's last message to a new subscriber."""
        while True:
            try:
                event, name = self.listener.events.get_nowait()
            except queue.Empty:
                return
            topic = self.topics.get(name)
            if topic is None:
                continue
            if event == "subscribe":
                topic.clients += 1
                if topic.subscription is None:
                    self._subscribe(name, topic)
                elif topic.last is not None:
                    topic.channel.log(topic.last, log_time=self._now())
            else:
                topic.clients = max(0, topic.clients - 1)
                if topic.clients == 0 and not topic.latched and topic.subscription is not None:
                    self.destroy_subscription(topic.subscription)
                    topic.subscription = None

    def _subscribe(self, name: str, topic: _Topic) -> None:
        offers = [qos_record(p.qos_profile) for p in self.get_publishers_info_by_topic(name)]
        request = qos_profile(request_qos(offers))

        def relay(data: bytes) -> None:
            if topic.latched:
                topic.last = data
            if topic.channel.has_sinks():
                topic.channel.log(data, log_time=self._now())

        topic.subscription = self.create_subscription(
            message_class(topic.type_name), name, relay, request, raw=True
        )

    def _now(self) -> int:
        return self.get_clock().now().nanoseconds

    def _skip(self, name: str, why: str) -> None:
        self.skipped.add(name)
        self.get_logger().warning(f"not relaying {name}: {why}")

    def close(self) -> None:
        self.server.stop()
        self.destroy_node()


def main(argv: list[str] | None = None) -> None:
    args_in = sys.argv[1:] if argv is None else argv
    ros_args = rclpy.utilities.remove_ros_args(["foxglove_relay", *args_in])[1:]
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--port", type=int, default=8765, help="WebSocket port on 127.0.0.1 (0: any free one)"
    )
    args = parser.parse_args(ros_args)
    rclpy.init(args=["foxglove_relay", *args_in])
    node = FoxgloveRelay(args.port)
    executor = EventsExecutor()  # the project's executor (palm_common.spin), C++ dispatch
    executor.add_node(node)
    next_discovery = 0.0
    try:
        while rclpy.ok():
            now = time.monotonic()
            if now >= next_discovery:
                node.discover()
                next_discovery = now + DISCOVERY_PERIOD
            node.serve_events()
            executor.spin_once(timeout_sec=LOOP_PERIOD)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.close()
        rclpy.try_shutdown()
