"""bag_play: replay a rosbag2 MCAP bag onto the ROS graph, like `ros2 bag play`.

Messages are published as their recorded serialized bytes, on publishers with the recorded
QoS (transient-local topics stay transient-local), at their original spacing scaled by the
`rate` parameter. `--clock` publishes /clock from bag time so sim-time nodes follow the bag.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import threading
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.duration import Duration
from rclpy.qos import QoSProfile
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock

from palm_common.params import ParamSpec, ProjectNode, exit_on_bad_parameter

from .bag_format import BagError, TopicRecord, message_class, replay_qos
from .bag_playback import PlaybackClock, unknown_topics
from .bag_reader import BagReader, BagSummary
from .bag_cli import StopFlag, parse_cli
from .bag_ros import qos_profile

RATE_RANGE = (0.01, 100.0)
# The node's parameter table (palm_common.param_spec); the default is --rate's
RATE = ParamSpec(
    "rate", 1.0, "playback speed factor (1: recorded timing); may change while playing", *RATE_RANGE
)
CLOCK_TOPIC = "/clock"
# Exit codes (docs/bags.md): 0 all played, 1 error, 2 bad arguments (argparse), and these two.
EXIT_SKIPPED = 3  # damaged chunks or a truncated end were skipped; every intact chunk was played
EXIT_NOTHING = 4  # the bag is readable but no message was played


class BagPlayer(ProjectNode):
    """Publishers for the played topics, a /clock publisher, and the `rate` parameter."""

    def __init__(self, topics: list[TopicRecord], rate: float, clock_hz: float):
        super().__init__("bag_play", sim_time_default=False)  # ros2 bag's convention
        self.declare_table((dataclasses.replace(RATE, default=rate),), apply=self._apply_rate)
        self.playback: PlaybackClock | None = None
        self.publishers_by_topic = {}
        for topic in topics:
            try:
                msg_type = message_class(topic.type)
            except BagError as err:
                self.get_logger().warning(f"not playing {topic.name}: {err}")
                continue
            self.publishers_by_topic[topic.name] = self.create_publisher(
                msg_type, topic.name, qos_profile(replay_qos(topic.offered_qos))
            )
        self.clock_period = 1.0 / clock_hz if clock_hz > 0 else 0.0
        self.clock_publisher = (
            self.create_publisher(Clock, CLOCK_TOPIC, QoSProfile(depth=10))
            if clock_hz > 0
            else None
        )

    def _apply_rate(self, changes: dict[str, float]) -> None:
        if self.playback is not None:
            self.playback.set_rate(changes["rate"], time.monotonic())

    def publish_clock(self, bag_ns: int) -> None:
        seconds, nanoseconds = divmod(bag_ns, 1_000_000_000)
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = seconds, nanoseconds
        self.clock_publisher.publish(msg)

    def play_once(self, messages, start_ns: int, stop: StopFlag) -> int:
        """Publishes `messages` (from bag time `start_ns` on) on schedule; returns how many.

        The schedule starts at the first played message, not at the bag's start, so a loop wraps
        without a pause; messages stamped 0 (received before a sim clock existed) go out at once.
        """
        self.playback = None
        next_tick = time.monotonic()
        count = 0
        for message in messages:
            if message.log_time < start_ns or message.topic not in self.publishers_by_topic:
                continue
            if self.playback is None and message.log_time > 0:
                self.playback = PlaybackClock(
                    message.log_time, time.monotonic(), self.get_parameter("rate").value
                )
            while self.playback is not None and not stop:
                now = time.monotonic()
                due = self.playback.wall_time(message.log_time)
                if self.clock_publisher is not None and next_tick <= now:
                    self.publish_clock(min(self.playback.bag_time(now), message.log_time))
                    next_tick = now + self.clock_period
                if due <= now:
                    break
                wake = min(due, next_tick) if self.clock_publisher is not None else due
                stop.event.wait(min(wake - now, 0.1))
            if stop:
                break
            self.publishers_by_topic[message.topic].publish(message.data)
            count += 1
        return count

    def wait_for_subscribers(self, timeout: float, stop: StopFlag) -> list[str]:
        """Waits until every played topic has a matched subscriber; returns those still without."""
        deadline = time.monotonic() + timeout
        while True:
            lonely = sorted(
                t
                for t, pub in self.publishers_by_topic.items()
                if pub.get_subscription_count() == 0
            )
            if not lonely or stop or time.monotonic() >= deadline:
                return lonely
            stop.event.wait(0.05)

    def wait_for_delivery(self, timeout: float) -> None:
        """Lets reliable subscribers acknowledge the last messages before the publishers go."""
        deadline = time.monotonic() + timeout
        for publisher in self.publishers_by_topic.values():
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                break
            publisher.wait_for_all_acked(Duration(seconds=remaining))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="bag_play", description="Replay a rosbag2 MCAP bag onto the ROS graph."
    )
    parser.add_argument("bag", help="bag folder (or one .mcap file)")
    parser.add_argument("-r", "--rate", type=float, default=1.0, help="speed factor (default 1)")
    parser.add_argument("-l", "--loop", action="store_true", help="play again and again")
    parser.add_argument(
        "--start-offset",
        type=float,
        default=0.0,
        metavar="S",
        help="skip the first S seconds of the bag",
    )
    parser.add_argument(
        "--topics", nargs="+", default=[], metavar="TOPIC", help="play only these topics"
    )
    parser.add_argument(
        "--clock",
        type=float,
        nargs="?",
        const=40.0,
        default=0.0,
        metavar="HZ",
        help="publish /clock from bag time at HZ (default 40 when given); the "
        "bag's own /clock is then not replayed",
    )
    parser.add_argument(
        "-d",
        "--delay",
        type=float,
        default=0.0,
        metavar="S",
        help="wait S seconds after creating publishers (for discovery)",
    )
    parser.add_argument(
        "--wait-for-subscribers",
        type=float,
        default=0.0,
        metavar="S",
        help="before playing, wait up to S seconds until every played topic has "
        "a subscriber (after --delay); topics still without one are named",
    )
    return parser


def select_topics(
    summary_topics: dict[str, TopicRecord], requested: list[str], with_clock: bool
) -> list[TopicRecord]:
    """The topics to play; raises BagError if a requested topic is not in the bag."""
    missing = unknown_topics(requested, list(summary_topics))
    if missing:
        raise BagError(
            f"topic(s) not in the bag: {', '.join(missing)} "
            f"(it has {', '.join(sorted(summary_topics))})"
        )
    chosen = [summary_topics[t] for t in requested] if requested else list(summary_topics.values())
    return [t for t in chosen if not (with_clock and t.name == CLOCK_TOPIC)]


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parse_cli(parser, argv)
    lo, hi = RATE_RANGE
    if not lo <= args.rate <= hi:
        parser.error(f"--rate must be in [{lo}, {hi}]")
    if min(args.start_offset, args.delay, args.clock, args.wait_for_subscribers) < 0:
        parser.error(
            "--start-offset, --delay, --clock and --wait-for-subscribers must not be negative"
        )
    try:
        reader = BagReader(args.bag)
        summary = reader.summary()
        topics = select_topics(summary.topics, args.topics, args.clock > 0)
    except BagError as err:
        print(f"bag_play: error: {err}", file=sys.stderr)
        return 1
    shown = _show_warnings(reader, 0)
    stop = StopFlag()
    rclpy.init(
        args=sys.argv if argv is None else argv, signal_handler_options=SignalHandlerOptions.NO
    )
    with exit_on_bad_parameter(rclpy.try_shutdown):
        node = BagPlayer(topics, args.rate, args.clock)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    played_out = threading.Event()

    def spin() -> None:  # parameter services (rate changes) while the main thread publishes
        while not played_out.is_set():
            executor.spin_once(timeout_sec=0.1)

    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    try:
        stop.event.wait(args.delay)
        if args.wait_for_subscribers > 0:
            lonely = node.wait_for_subscribers(args.wait_for_subscribers, stop)
            if lonely:
                print(
                    f"bag_play: warning: no subscriber after {args.wait_for_subscribers:g} s "
                    f"on {', '.join(lonely)}",
                    file=sys.stderr,
                )
        start_ns = summary.start_ns + int(args.start_offset * 1e9)
        names = {t.name for t in topics}
        total = 0
        while not stop:
            played = node.play_once(reader.messages(names), start_ns, stop)
            total += played
            print(f"bag_play: played {played} messages", file=sys.stderr)
            shown = _show_warnings(reader, shown)
            if not args.loop or played == 0:
                break
        if not stop:
            node.wait_for_delivery(5.0)
    except BagError as err:
        print(f"bag_play: error: {err}", file=sys.stderr)
        return 1
    finally:
        played_out.set()
        spinner.join()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return _exit_code(summary, total)


def _exit_code(summary: BagSummary, played: int) -> int:
    """EXIT_SKIPPED when damage made anything unplayable, EXIT_NOTHING when nothing played."""
    damaged = sum(len(f.damaged) for f in summary.files)
    truncated = [f.path.name for f in summary.files if f.truncated]
    if damaged or truncated:
        print(
            f"bag_play: skipped {damaged} damaged chunk(s)"
            + (f" and the unreadable end of {', '.join(truncated)}" if truncated else "")
            + " (see the warnings above)",
            file=sys.stderr,
        )
        return EXIT_SKIPPED
    if played == 0:
        print("bag_play: nothing was played", file=sys.stderr)
        return EXIT_NOTHING
    return 0


def _show_warnings(reader: BagReader, shown: int) -> int:
    """Prints the reader's warnings from number `shown` on; returns how many are shown now."""
    for warning in reader.warnings[shown:]:
        print(f"bag_play: warning: {warning}", file=sys.stderr)
    return len(reader.warnings)


if __name__ == "__main__":
    sys.exit(main())
