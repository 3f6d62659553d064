"""Benchmark of the bag tools: recorder throughput with zero loss, and player timing accuracy.

    python benchmarks/bag_throughput.py [--count N] [--rates 2000,4000,8000,0]
    python benchmarks/bag_throughput.py --trial-bag RUN_DIR/bag   # a bringup trial's bag

1. Recorder: this process publishes N small std_msgs/String messages at each target rate
   (0: as fast as it can) to a `bag_record` child; published vs recorded counts give the loss.
2. Player: a 3 s, 100 Hz bag is played by a `bag_play` child; arrival times here are compared
   with the recorded spacing (scaled by the rate).
3. Full trial hook: `--trial-bag` prints per-topic counts, rates and losses of a bag that
   bringup recorded (benchmarks/trial_loss.py: sequence numbers, and the simulator's own counts
   from the run's logs/sim_bridge.log); `trial_loss.py --seeds ...` runs the trials too.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from palm_bringup.process import NodeProcess, executable_path, isolated_environment
from palm_bags.bag_format import TopicRecord
from palm_bags.bag_reader import BagReader
from palm_bags.bag_writer import BagWriter


# As the simulator's streams (sim_node.STREAM_QOS): a keep-last publisher overwrites what the
# recorder has not taken yet once this many are unacknowledged (docs/bags.md).
PUBLISHER_DEPTH = 1000


def spin_for(node: Node, seconds: float, until=lambda: False) -> bool:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if until():
            return True
        rclpy.spin_once(node, timeout_sec=0.02)
    return until()


def recorder_run(node: Node, folder: Path, count: int, rate: float) -> tuple[float, int, int]:
    """Publishes `count` messages at `rate` (0: flat out); returns (achieved rate, sent, kept)."""
    bag = folder / f"rate_{int(rate)}"
    topic = f"/bench_{int(rate)}"
    publisher = node.create_publisher(String, topic, QoSProfile(depth=PUBLISHER_DEPTH))
    recorder = NodeProcess("palm_bags", "bag_record", arguments=["-o", str(bag), topic],
                           env=isolated_environment(), log_path=folder / f"rec_{int(rate)}.log")
    recorder.start()
    try:
        if not spin_for(node, 30, lambda: publisher.get_subscription_count() > 0):
            raise RuntimeError("recorder did not subscribe")
        spin_for(node, 1.0)  # let discovery finish on the recorder's side too
        message = String(data="x" * 16)
        start = time.monotonic()
        for i in range(count):
            if rate > 0:
                while time.monotonic() < start + i / rate:
                    pass
            publisher.publish(message)
        achieved = count / (time.monotonic() - start)
        publisher.wait_for_all_acked(Duration(seconds=30))
    finally:
        recorder.stop(30)
        node.destroy_publisher(publisher)
    return achieved, count, BagReader(bag).summary().message_count


def player_run(node: Node, folder: Path, rate: float) -> list[float]:
    """Plays a 100 Hz, 3 s bag; returns |arrival error| in ms per message (first one = 0)."""
    bag = folder / f"play_{rate}"
    writer = BagWriter(bag)
    writer.add_topic(TopicRecord("/bench_play", "std_msgs/msg/String"))
    stamps = [1_000_000_000_000 + i * 10_000_000 for i in range(300)]
    for i, stamp in enumerate(stamps):
        writer.write("/bench_play", stamp, stamp, serialize_message(String(data=str(i))))
    writer.close()
    arrivals: list[tuple[float, int]] = []
    node.create_subscription(
        String, "/bench_play", lambda m: arrivals.append((time.monotonic(), int(m.data))),
        QoSProfile(depth=1000))
    player = NodeProcess("palm_bags", "bag_play", env=isolated_environment(),
                         arguments=[str(bag), "--delay", "2", "--rate", str(rate)],
                         log_path=folder / f"play_{rate}.log")
    player.start()
    try:
        spin_for(node, 60, lambda: len(arrivals) == len(stamps))
    finally:
        player.stop(30)
    t0, i0 = arrivals[0]
    return [abs((t - t0) - (stamps[i] - stamps[i0]) * 1e-9 / rate) * 1e3 for t, i in arrivals]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=10000)
    parser.add_argument("--rates", default="2000,4000,8000,0")
    parser.add_argument("--trial-bag", help="report on a bag recorded by bringup instead")
    args = parser.parse_args()
    if args.trial_bag:
        from trial_loss import bag_report  # beside this script
        bag = Path(args.trial_bag)
        bag_report(bag, bag.parent / "logs" / "sim_bridge.log")
        return
    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 200))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    executable_path("palm_bags", "bag_record")  # fails early if the workspace is not sourced
    rclpy.init()
    node = Node("bag_benchmark")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        print(f"recorder, {args.count} x std_msgs/String (16 chars), publisher depth {PUBLISHER_DEPTH}, "
              f"load average {os.getloadavg()[0]:.1f}:")
        print(f"  {'target/s':>9} {'achieved/s':>11} {'published':>10} {'recorded':>9} {'lost':>5}")
        for rate in (float(r) for r in args.rates.split(",")):
            achieved, sent, kept = recorder_run(node, folder, args.count, rate)
            target = f"{rate:.0f}" if rate > 0 else "max"
            print(f"  {target:>9} {achieved:11.0f} {sent:10d} {kept:9d} {sent - kept:5d}")
        print("player, 300 messages at 100 Hz, |arrival - recorded spacing / rate|:")
        for rate in (1.0, 5.0):
            errors = player_run(node, folder, rate)
            errors.sort()
            print(f"  rate {rate:>3.0f}: received {len(errors)}/300, mean "
                  f"{statistics.mean(errors):.2f} ms, p95 {errors[int(0.95 * len(errors))]:.2f} ms,"
                  f" max {errors[-1]:.2f} ms")
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main())
