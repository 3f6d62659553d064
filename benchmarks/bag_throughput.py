"""Benchmark of the bag tools: recorder throughput with zero loss, and player timing accuracy.

    python benchmarks/bag_throughput.py [--rates 2000,5000,10000] [--no-player] [--stall S]
                                        [--depth N]
    python benchmarks/bag_throughput.py --trial-bag RUN_DIR/bag   # a bringup trial's bag

1. Recorder: this process publishes 64 B std_msgs/String messages at each target rate for 4 s
   to a `bag_record` child and, in the same run, a plain rclpy subscriber child; published vs
   recorded (received) counts give the loss, /proc the CPU microseconds per message of each,
   and the 1-minute load average at each run's start is printed beside them. `--stall S` stops
   both subscriber processes for S s mid-run, as a loaded machine deschedules them.
2. Player: a 3 s, 100 Hz bag is played by a `bag_play` child; arrival times here are compared
   with the recorded spacing (scaled by the rate).
3. Full trial hook: `--trial-bag` prints per-topic counts, rates and losses of a bag that
   bringup recorded (benchmarks/trial_loss.py: sequence numbers, and the simulator's own counts
   from the run's logs/sim_bridge.log); `trial_loss.py --seeds ...` runs the trials too.
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from palm_common.process import (
    NodeProcess,
    executable_path,
    isolated_environment,
    with_stream_profile,
)
from palm_bags.bag_format import TopicRecord
from palm_bags.bag_reader import BagReader
from palm_bags.bag_writer import BagWriter


# As the simulator's streams (sim_node.STREAM_QOS): a keep-last publisher overwrites what the
# recorder has not taken yet once this many are unacknowledged (docs/bags.md).
PUBLISHER_DEPTH = 1000
PAYLOAD = "x" * 55  # a std_msgs/String of 64 bytes serialized (CDR header, length, text, NUL)
SECONDS = 4.0  # publishing time per rate: enough CPU ticks (10 ms each) for a per-message cost


def spin_for(node: Node, seconds: float, until=lambda: False) -> bool:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if until():
            return True
        rclpy.spin_once(node, timeout_sec=0.02)
    return until()


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process (all its threads), from /proc."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def plain_subscriber(topic: str, depth: int) -> None:
    """A plain rclpy subscriber (SingleThreadedExecutor, one callback per message), the baseline
    the recorder runs beside; prints how many it received when interrupted."""
    rclpy.init()
    node = Node("plain_subscriber")
    count = [0]
    node.create_subscription(
        String,
        topic,
        lambda _m: count.__setitem__(0, count[0] + 1),
        QoSProfile(depth=depth),
    )
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    print(f"received {count[0]}", flush=True)


def recorder_run(
    node: Node,
    folder: Path,
    rate: float,
    index: int,
    stall: float = 0.0,
    depth: int = PUBLISHER_DEPTH,
) -> dict:
    """Publishes 64 B messages at `rate` for SECONDS to a `bag_record` child and a plain rclpy
    subscriber; returns sent, achieved rate, and for each: received, CPU us per message. `index`
    names this run's bag, topic and logs (a rate may be given more than once). `stall` > 0
    stops both subscribers (SIGSTOP, every thread) that long mid-run: the descheduling a loaded
    machine imposes, made repeatable."""
    name = f"{index}_{int(rate)}"
    bag = folder / f"rate_{name}"
    topic = f"/bench_{name}"
    count = int(rate * SECONDS)
    publisher = node.create_publisher(String, topic, QoSProfile(depth=depth))
    recorder = NodeProcess(
        "palm_bags",
        "bag_record",
        arguments=["-o", str(bag), topic],
        env=isolated_environment(),
        log_path=folder / f"rec_{name}.log",
    )
    plain_log = folder / f"plain_{name}.log"
    plain = subprocess.Popen(
        [sys.executable, __file__, "--plain-subscriber", topic, "--depth", str(depth)],
        env=isolated_environment(),
        stdout=open(plain_log, "wb"),
    )
    recorder.start()
    try:
        if not spin_for(node, 30, lambda: publisher.get_subscription_count() >= 2):
            raise RuntimeError("recorder or plain subscriber did not subscribe")
        spin_for(node, 1.0)  # let discovery finish on the subscribers' side too
        message = String(data=PAYLOAD)
        cpu_start = {"recorder": cpu_seconds(recorder.process.pid), "plain": cpu_seconds(plain.pid)}
        start = time.monotonic()
        stall_at = [SECONDS / 2, SECONDS / 2 + stall] if stall > 0 else []
        sent = 0
        while sent < count:  # on schedule, in 1 ms batches: a busy loop would take a core
            if stall_at and time.monotonic() - start >= stall_at[0]:
                pause = signal.SIGSTOP if len(stall_at) == 2 else signal.SIGCONT
                for pid in (recorder.process.pid, plain.pid):
                    os.kill(pid, pause)
                stall_at.pop(0)
            due = min(count, int((time.monotonic() - start) * rate) + 1)
            for _ in range(due - sent):
                publisher.publish(message)
            sent = due
            time.sleep(0.001)
        achieved = count / (time.monotonic() - start)
        publisher.wait_for_all_acked(Duration(seconds=30))
        time.sleep(0.2)
        cpu = {
            "recorder": cpu_seconds(recorder.process.pid) - cpu_start["recorder"],
            "plain": cpu_seconds(plain.pid) - cpu_start["plain"],
        }
    finally:
        for pid in (recorder.process.pid, plain.pid):
            os.kill(pid, signal.SIGCONT)  # if an error came during a stall
        recorder.stop(30)
        plain.send_signal(signal.SIGINT)
        plain.wait(30)
        node.destroy_publisher(publisher)
    received = int(plain_log.read_text().split("received")[-1])
    return {
        "sent": count,
        "achieved": achieved,
        "recorder": (BagReader(bag).summary().message_count, cpu["recorder"] / count * 1e6),
        "plain": (received, cpu["plain"] / count * 1e6),
    }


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
        String,
        "/bench_play",
        lambda m: arrivals.append((time.monotonic(), int(m.data))),
        QoSProfile(depth=1000),
    )
    player = NodeProcess(
        "palm_bags",
        "bag_play",
        env=isolated_environment(),
        arguments=[str(bag), "--delay", "2", "--rate", str(rate)],
        log_path=folder / f"play_{rate}.log",
    )
    player.start()
    try:
        spin_for(node, 60, lambda: len(arrivals) == len(stamps))
    finally:
        player.stop(30)
    t0, i0 = arrivals[0]
    return [abs((t - t0) - (stamps[i] - stamps[i0]) * 1e-9 / rate) * 1e3 for t, i in arrivals]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rates", default="2000,5000,10000")
    parser.add_argument("--no-player", action="store_true", help="only the recorder figures")
    parser.add_argument(
        "--stall",
        type=float,
        default=0.0,
        metavar="S",
        help="stop the recorder and the plain subscriber for S seconds in the middle of each run",
    )
    parser.add_argument(
        "--depth",
        type=int,
        default=PUBLISHER_DEPTH,
        help="the publisher's keep-last history (and the plain subscriber's); default the "
        "simulator's streams' 1000",
    )
    parser.add_argument("--plain-subscriber", metavar="TOPIC", help=argparse.SUPPRESS)
    parser.add_argument("--trial-bag", help="report on a bag recorded by bringup instead")
    args = parser.parse_args()
    if args.plain_subscriber:
        plain_subscriber(args.plain_subscriber, args.depth)
        return
    if args.trial_bag:
        from trial_loss import bag_report  # beside this script

        bag = Path(args.trial_bag)
        bag_report(bag, bag.parent / "logs" / "sim_bridge.log")
        return
    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 200))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    with_stream_profile(os.environ)  # the publisher heartbeats as the simulator's streams do
    executable_path("palm_bags", "bag_record")  # fails early if the workspace is not sourced
    rclpy.init()
    node = Node("bag_benchmark")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        print(
            f"recorder beside a plain rclpy subscriber, std_msgs/String of 64 B for {SECONDS:g} s "
            f"per rate, publisher depth {args.depth}, both stopped for {args.stall:g} s "
            "mid-run; load: 1-min load average at the start of each run (2 cores, shared):"
        )
        print(
            f"  {'load':>5} {'target/s':>9} {'achieved/s':>11} {'published':>10} | "
            f"{'recorded':>9} {'lost':>5} {'CPU us/msg':>10} | {'plain got':>9} {'lost':>5} "
            f"{'CPU us/msg':>10}"
        )
        for index, rate in enumerate(float(r) for r in args.rates.split(",")):
            load = os.getloadavg()[0]
            run = recorder_run(node, folder, rate, index, args.stall, args.depth)
            (kept, rec_us), (got, plain_us) = run["recorder"], run["plain"]
            print(
                f"  {load:5.2f} {rate:9.0f} {run['achieved']:11.0f} {run['sent']:10d} | "
                f"{kept:9d} {run['sent'] - kept:5d} {rec_us:10.1f} | {got:9d} "
                f"{run['sent'] - got:5d} {plain_us:10.1f}",
                flush=True,
            )
        if args.no_player:
            return
        print("player, 300 messages at 100 Hz, |arrival - recorded spacing / rate|:")
        for rate in (1.0, 5.0):
            errors = player_run(node, folder, rate)
            errors.sort()
            print(
                f"  rate {rate:>3.0f}: received {len(errors)}/300, mean "
                f"{statistics.mean(errors):.2f} ms, p95 {errors[int(0.95 * len(errors))]:.2f} ms,"
                f" max {errors[-1]:.2f} ms"
            )
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main())
