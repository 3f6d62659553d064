"""bag_record: record topics to a rosbag2 MCAP bag, like `ros2 bag record -s mcap`.

Topics are discovered as they appear; each is subscribed raw (serialized CDR, no
deserialization) with a QoS every publisher is compatible with, and messages go to a queue
that a writer thread turns into compressed chunks. SIGINT/SIGTERM close a complete bag.
"""
from __future__ import annotations

import argparse
import dataclasses
from concurrent.futures import Future, ThreadPoolExecutor
import math
import sys
import time
from pathlib import Path

import rclpy
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.type_support import check_for_type_support

from .bag_format import (BagError, TopicRecord, TopicSelection, message_class, request_qos,
                         type_hash)
from .bag_ros import StopFlag, parse_cli, qos_profile, qos_record
from .bag_writer import COMPRESSIONS, BagWriter, QueuedBagWriter

# Messages taken per callback beyond the first: bursts are drained without an executor round
# trip each (the executor costs far more per message than the take), yet no topic starves.
DRAIN_LIMIT = 500
PARAMETERS = {
    "discovery_period": (0.1, "seconds between looks for new topics", 0.02, 10.0),
    "chunk_interval": (1.0, "longest time (s) a message waits in an open chunk; bounds what a "
                            "SIGKILL loses", 0.05, 10.0),
}


class BagRecorder(Node):
    """Subscribes to selected topics as they appear and queues every message for the writer."""

    def __init__(self, selection: TopicSelection, writer: QueuedBagWriter,
                 use_sim_time: bool = False):
        overrides = [Parameter("use_sim_time", value=True)] if use_sim_time else []
        super().__init__("bag_record", parameter_overrides=overrides)
        for name, (default, text, lo, hi) in PARAMETERS.items():
            self.declare_parameter(name, default, ParameterDescriptor(
                description=text,
                floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi)]))
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.selection = selection
        self.writer = writer
        writer.chunk_interval = self.get_parameter("chunk_interval").value
        self.subscriptions_by_topic: dict[str, object] = {}
        self._skipped: set[str] = set()
        # Loading a message type (Python modules and C type support) takes 0.1-0.5 s here; done
        # on the executor thread it stalled every subscription, and publishers with a short
        # history overwrote what had not been taken yet (docs/bags.md). A loader thread does it.
        self._loader = ThreadPoolExecutor(max_workers=1, thread_name_prefix="type_loader")
        self._types: dict[str, Future] = {}
        # Discovery runs on the steady clock: under sim time, before /clock exists, a ROS timer
        # would never fire and nothing (not even /clock) would be recorded.
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = self.create_timer(self.get_parameter("discovery_period").value,
                                        self.discover, clock=self._steady)
        self.discover()

    def _check_parameters(self, params) -> SetParametersResult:
        for p in params:
            if p.name in PARAMETERS:
                _, _, lo, hi = PARAMETERS[p.name]
                if not isinstance(p.value, float) or not math.isfinite(p.value) \
                        or not lo <= p.value <= hi:
                    return SetParametersResult(
                        successful=False, reason=f"{p.name} must be a float in [{lo}, {hi}]")
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params) -> None:
        for p in params:
            if p.name == "chunk_interval":
                self.writer.chunk_interval = p.value
            elif p.name == "discovery_period":
                self.destroy_timer(self._timer)
                self._timer = self.create_timer(p.value, self.discover, clock=self._steady)

    def discover(self) -> None:
        """Subscribes to every newly seen selected topic that has a publisher."""
        for name, types in self.get_topic_names_and_types():
            if name in self.subscriptions_by_topic or name in self._skipped \
                    or not self.selection.matches(name):
                continue
            publishers = self.get_publishers_info_by_topic(name)
            if not publishers:
                continue  # QoS is learnt from publishers: wait for one
            if len(types) != 1:
                self._skip(name, f"it has several types {types}")
                continue
            try:
                msg_type = self._loaded_type(types[0])
            except BagError as err:
                self._skip(name, str(err))
                continue
            if msg_type is None:
                continue  # still loading: subscribed at a later look
            offers = [qos_record(p.qos_profile) for p in publishers]
            # Keep-all: DDS holds (and acknowledges) every sample until we take it, so a burst
            # never overwrites unread messages while this thread is busy elsewhere.
            request = dataclasses.replace(request_qos(offers), history="keep_all")
            self.writer.add_topic(TopicRecord(name, types[0], offers, type_hash(types[0])))
            self.subscriptions_by_topic[name] = self.create_subscription(
                msg_type, name, self._callback(name), qos_profile(request), raw=True)
            self.get_logger().info(f"recording {name} ({types[0]}, {request.reliability}, "
                                   f"{request.durability})")

    def _loaded_type(self, type_name: str):
        """The message class once the loader thread has it (None until then; BagError if unknown)."""
        future = self._types.get(type_name)
        if future is None:
            self._types[type_name] = self._loader.submit(_load_type, type_name)
            return None
        return future.result() if future.done() else None

    def _skip(self, name: str, why: str) -> None:
        self._skipped.add(name)
        self.get_logger().warning(f"not recording {name}: {why}")

    def _stamp(self):
        """The receive-time source: the ROS clock under sim time, else the (cheaper) system clock.

        Both read the same clock rosbag2 uses; time.time_ns is rclpy's system time without
        building a Time object per message.
        """
        if self.get_parameter("use_sim_time").value:
            clock = self.get_clock()
            return lambda: clock.now().nanoseconds
        return time.time_ns

    def _callback(self, topic: str):
        write = self.writer.write
        stamp = self._stamp()

        def on_message(data: bytes, info: dict) -> None:
            write(topic, stamp(), info["source_timestamp"], data,
                  info["publication_sequence_number"] or 0)
            self._take(topic, DRAIN_LIMIT)
        return on_message

    def _take(self, topic: str, limit: int | None) -> None:
        """Takes up to `limit` (None: all) waiting messages straight from the subscription."""
        write = self.writer.write
        stamp = self._stamp()
        subscription = self.subscriptions_by_topic[topic]
        taken = 0
        with subscription.handle:
            while limit is None or taken < limit:
                message = subscription.handle.take_message(subscription.msg_type, True)
                if message is None:
                    return
                data, info = message
                write(topic, stamp(), info["source_timestamp"], data,
                      info["publication_sequence_number"] or 0)
                taken += 1

    def stop(self) -> None:
        """Takes what DDS still holds for us, then unsubscribes, so the writer closes on it all."""
        self.destroy_timer(self._timer)
        self._loader.shutdown(wait=False, cancel_futures=True)
        for topic in list(self.subscriptions_by_topic):
            self._take(topic, None)
        for subscription in self.subscriptions_by_topic.values():
            self.destroy_subscription(subscription)


def _load_type(type_name: str):
    """Imports a message class and its C type support, so subscribing to it is quick."""
    msg_type = message_class(type_name)
    try:
        check_for_type_support(msg_type)
    except Exception as err:  # noqa: BLE001 - whatever rclpy raises, the topic is not recordable
        raise BagError(f"no type support for {type_name} ({err})") from None
    return msg_type


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="bag_record", description="Record ROS 2 topics to a rosbag2 MCAP bag folder.")
    parser.add_argument("topics", nargs="*", help="topics to record")
    parser.add_argument("-o", "--output", type=Path,
                        help="bag folder to create (default: rosbag2_<date>-<time>)")
    parser.add_argument("-a", "--all", action="store_true", help="record every topic")
    parser.add_argument("-e", "--regex", default="", help="record topics matching this regex")
    parser.add_argument("-x", "--exclude-regex", default="", help="do not record matching topics")
    parser.add_argument("--include-hidden-topics", action="store_true",
                        help="also record hidden topics (a name part starting with '_')")
    parser.add_argument("--compression", choices=sorted(COMPRESSIONS), default="zstd",
                        help="MCAP chunk compression (default zstd)")
    parser.add_argument("--chunk-size", type=int, default=1 << 20, metavar="BYTES",
                        help="largest uncompressed chunk (default 1 MiB)")
    parser.add_argument("-b", "--max-bag-size", type=int, default=0, metavar="BYTES",
                        help="start a new file past this size (0: never)")
    parser.add_argument("-d", "--max-bag-duration", type=float, default=0.0, metavar="S",
                        help="start a new file after this many seconds of messages (0: never)")
    parser.add_argument("--use-sim-time", action="store_true",
                        help="stamp messages with the ROS clock from /clock (default: system time, "
                             "like rosbag2)")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parse_cli(parser, argv)
    if not (args.all or args.topics or args.regex):
        parser.error("choose topics: names, --all or --regex")
    if min(args.max_bag_size, args.max_bag_duration, args.chunk_size) < 0:
        parser.error("sizes and durations must not be negative")
    output = args.output or Path(time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S"))
    try:
        selection = TopicSelection(all_topics=args.all, topics=tuple(args.topics),
                                   regex=args.regex, exclude=args.exclude_regex,
                                   include_hidden=args.include_hidden_topics)
        writer = QueuedBagWriter(BagWriter(
            output, compression=args.compression, chunk_size=args.chunk_size,
            max_file_bytes=args.max_bag_size,
            max_file_duration_ns=int(args.max_bag_duration * 1e9)))
    except BagError as err:
        print(f"bag_record: error: {err}", file=sys.stderr)
        return 1
    stop = StopFlag()
    rclpy.init(args=sys.argv if argv is None else argv,
               signal_handler_options=SignalHandlerOptions.NO)
    node = BagRecorder(selection, writer, use_sim_time=args.use_sim_time)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not stop:
            executor.spin_once(timeout_sec=0.1)
    finally:
        node.stop()
        code = _close(writer, node, selection, output)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return code


def _close(writer: QueuedBagWriter, node: BagRecorder, selection: TopicSelection,
           output: Path) -> int:
    try:
        info = writer.close()
    except BagError as err:
        print(f"bag_record: error: {err}", file=sys.stderr)
        return 1
    never = [t for t in selection.topics if t not in node.subscriptions_by_topic]
    if never:
        print(f"bag_record: warning: requested topics never published: {', '.join(never)}",
              file=sys.stderr)
    print(f"bag_record: wrote {info['message_count']} of {writer.received} received messages on "
          f"{len(info['topics_with_message_count'])} topics to {output} "
          f"({len(info['files'])} file(s))", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
