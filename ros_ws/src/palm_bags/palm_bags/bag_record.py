"""bag_record: record topics to a rosbag2 MCAP bag, like `ros2 bag record -s mcap`.

Topics are discovered as they appear; each is subscribed raw (serialized CDR, no
deserialization) with a QoS every publisher is compatible with, taken by the recorder's own loop
(`recorder.py`) and stamped with the time DDS received it; a writer thread turns them into
compressed chunks. SIGINT/SIGTERM close a complete bag, at any moment: the executable
(scripts/bag_record) blocks them from the process's start, and the handlers are set, the signals
unblocked and the bag created before rclpy is imported.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

from .bag_cli import StopFlag, parse_cli
from .bag_format import BagError, TopicSelection
from .bag_writer import COMPRESSIONS, BagWriter, QueuedBagWriter


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="bag_record", description="Record ROS 2 topics to a rosbag2 MCAP bag folder."
    )
    parser.add_argument("topics", nargs="*", help="topics to record")
    parser.add_argument(
        "-o", "--output", type=Path, help="bag folder to create (default: rosbag2_<date>-<time>)"
    )
    parser.add_argument("-a", "--all", action="store_true", help="record every topic")
    parser.add_argument("-e", "--regex", default="", help="record topics matching this regex")
    parser.add_argument("-x", "--exclude-regex", default="", help="do not record matching topics")
    parser.add_argument(
        "--include-hidden-topics",
        action="store_true",
        help="also record hidden topics (a name part starting with '_')",
    )
    parser.add_argument(
        "--compression",
        choices=sorted(COMPRESSIONS),
        default="zstd",
        help="MCAP chunk compression (default zstd)",
    )
    parser.add_argument(
        "--chunk-size",
        type=int,
        default=1 << 20,
        metavar="BYTES",
        help="largest uncompressed chunk (default 1 MiB)",
    )
    parser.add_argument(
        "-b",
        "--max-bag-size",
        type=int,
        default=0,
        metavar="BYTES",
        help="start a new file past this size (0: never)",
    )
    parser.add_argument(
        "-d",
        "--max-bag-duration",
        type=float,
        default=0.0,
        metavar="S",
        help="start a new file after this many seconds of messages (0: never)",
    )
    parser.add_argument(
        "--repeat-transient-local",
        action="append",
        default=[],
        metavar="TOPIC[=DEPTH]",
        help="at a split into a new bag (the `output` parameter set), begin it with the last "
        "DEPTH (default 1) messages of TOPIC, as a latched topic's new subscriber gets them "
        "(e.g. /tf_static); repeatable",
    )
    parser.add_argument(
        "--use-sim-time",
        action="store_true",
        help="stamp messages with the ROS clock from /clock (default: system time, like rosbag2)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    stop = StopFlag()
    parser = build_parser()
    args = parse_cli(parser, argv)
    if not (args.all or args.topics or args.regex):
        parser.error("choose topics: names, --all or --regex")
    if min(args.max_bag_size, args.max_bag_duration, args.chunk_size) < 0:
        parser.error("sizes and durations must not be negative")
    output = args.output or Path(time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S"))
    try:
        repeat = repeat_depths(args.repeat_transient_local)
    except ValueError as err:
        parser.error(str(err))
    try:
        selection = TopicSelection(
            all_topics=args.all,
            topics=tuple(args.topics),
            regex=args.regex,
            exclude=args.exclude_regex,
            include_hidden=args.include_hidden_topics,
        )
        writer = QueuedBagWriter(
            BagWriter(
                output,
                compression=args.compression,
                chunk_size=args.chunk_size,
                max_file_bytes=args.max_bag_size,
                max_file_duration_ns=int(args.max_bag_duration * 1e9),
            ),
            repeat=repeat,
        )
    except BagError as err:
        print(f"bag_record: error: {err}", file=sys.stderr)
        return 1
    if stop:  # stopped while starting: the bag is empty but complete
        name = signal.Signals(stop.signal).name
        print(f"bag_record: {name} before recording began: empty bag", file=sys.stderr)
        return _close(writer, selection, subscribed=set())
    import rclpy  # noqa: PLC0415 - after the signal handlers and the bag exist (see module doc)
    from rclpy.signals import SignalHandlerOptions  # noqa: PLC0415

    from palm_common.params import exit_on_bad_parameter  # noqa: PLC0415
    from palm_common.process import wait_for_start_gate  # noqa: PLC0415

    from .recorder import BagRecorder  # noqa: PLC0415

    if not wait_for_start_gate():  # a gated start its parent called off: the bag stays empty
        return _close(writer, selection, subscribed=set())

    rclpy.init(
        args=sys.argv if argv is None else argv, signal_handler_options=SignalHandlerOptions.NO
    )
    node = None
    try:
        if not stop:
            with exit_on_bad_parameter():  # one line and exit 2; the bag is closed (empty)
                node = BagRecorder(selection, writer, use_sim_time=args.use_sim_time)
            node.record(stop)
    finally:
        subscribed = set(node.subscriptions_by_topic) if node is not None else set()
        code = _close(writer, selection, subscribed)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def repeat_depths(entries: list[str]) -> dict[str, int]:
    """`TOPIC[=DEPTH]` entries as topic -> depth (ValueError with the bad entry)."""
    depths = {}
    for entry in entries:
        topic, _, depth = entry.partition("=")
        if not topic.startswith("/") or (depth and not depth.isdigit()) or depth == "0":
            raise ValueError(
                f"--repeat-transient-local '{entry}': expected /TOPIC or /TOPIC=DEPTH (DEPTH >= 1)"
            )
        depths[topic] = int(depth or 1)
    return depths


def _close(writer: QueuedBagWriter, selection: TopicSelection, subscribed: set[str]) -> int:
    try:
        info = writer.close()
    except BagError as err:
        print(f"bag_record: error: {err}", file=sys.stderr)
        return 1
    never = [t for t in selection.topics if t not in subscribed]
    if never:
        print(
            f"bag_record: warning: requested topics never published: {', '.join(never)}",
            file=sys.stderr,
        )
    for folder, count in writer.closed:  # the bags a split closed
        print(f"bag_record: wrote {count} messages to {folder}", file=sys.stderr)
    print(
        f"bag_record: wrote {info['message_count']} of {writer.received} received messages on "
        f"{len(info['topics_with_message_count'])} topics to {writer.writer.bag_dir} "
        f"({len(info['files'])} file(s))",
        file=sys.stderr,
    )
    print(f"bag_record: {loss_report(writer.losses)}", file=sys.stderr, flush=True)
    return 0


def loss_report(losses: dict) -> str:
    """One line: messages lost per topic before they reached the recorder (sequence numbers)."""
    checked = [loss for loss in losses.values() if loss.checked]
    lost = sorted((loss for loss in checked if loss.lost), key=lambda loss: loss.topic)
    unchecked = sorted(loss.topic for loss in losses.values() if not loss.checked)
    text = (
        "lost "
        + ", ".join(
            f"{loss.topic}={loss.lost} (of {loss.received + loss.lost}, {len(loss.gaps)} gap(s))"
            for loss in lost
        )
        if lost
        else f"no message lost on the {len(checked)} topic(s) with one publisher"
    )
    if unchecked:
        text += f"; not checkable (several publishers): {', '.join(unchecked)}"
    return text


if __name__ == "__main__":
    sys.exit(main())
