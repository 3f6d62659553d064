"""Benchmark of the bag tools: recorder throughput with zero loss, and player timing accuracy.

    python benchmarks/bag_throughput.py [--rates 2000,5000,10000] [--no-player] [--stall S]
                                        [--depth N]
    python benchmarks/bag_throughput.py --trial-bag RUN_DIR/bag   # a bringup trial's bag

1. Recorder: this process publishes 64 B std_msgs/String messages at each target rate for 4 s
   to a `bag_record` child, then offers the same to a plain rclpy subscriber child, each alone
   on the machine's 2 cores with the publisher; per run the rate the publisher achieved (a run
   that fell short of the offered rate is marked SHORT), received vs published, the CPU
   microseconds per published message of the subscriber's process (/proc), the 1-minute load
   average at its start and the cores the rest of the machine used meanwhile. For the recorder
   the bag tells how its messages came (palm_bags.bag_loss.delivery): how many were resent
   after a drop on the way (repaired), the gaps never filled, and the longest wait between
   publication and receipt, i.e. the longest time its process did not run. `--stall S` stops
   each subscriber process for S s mid-run, as a loaded machine deschedules it.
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
import threading
import time
from pathlib import Path

import rclpy
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.signals import SignalHandlerOptions
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from palm_common.process import (
    NodeProcess,
    executable_path,
    isolated_environment,
    with_stream_profile,
)
from palm_bags.bag_format import TopicRecord
from palm_bags.bag_loss import delivery
from palm_bags.bag_reader import BagReader
from palm_bags.bag_writer import BagWriter


# The publisher's keep-last history. A message Fast DDS dropped on the way while the recorder's
# process was not running (its shared-memory port queue holds 512) is resent from it if it still
# holds it; 1000 (the simulator's streams' depth, 1.25 s at their fastest) is 0.1 s at
# 10,000/s. 4000 is 0.4 s: a Fast DDS writer's history must stay below its resource limit
# (max_samples 5000), where a write waits for acknowledgements instead (up to 2 s here) and
# the publisher falls short of its rate (benchmarks/dds_stall.py, docs/bags.md).
PUBLISHER_DEPTH = 4000
PAYLOAD = "x" * 55  # a std_msgs/String of 64 bytes serialized (CDR header, length, text, NUL)
SECONDS = 4.0  # publishing time per rate: enough CPU ticks (10 ms each) for a per-message cost
SHORT = 0.99  # a publisher below this share of the offered rate did not offer it


def short(run: dict, rate: float) -> str:
    """Marks a run whose publisher did not offer the rate: it does not measure that rate."""
    return " SHORT" if run["achieved"] < SHORT * rate else ""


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
    the recorder is compared with; prints how many it received when SIGINT comes (handled here
    alone: rclpy's handler also raises KeyboardInterrupt, which could cut the print short)."""
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = Node("plain_subscriber")
    count = [0]
    node.create_subscription(
        String,
        topic,
        lambda _m: count.__setitem__(0, count[0] + 1),
        QoSProfile(depth=depth),
    )
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.1)
    print(f"received {count[0]}", flush=True)


def machine_busy_seconds() -> float:
    """CPU seconds the whole machine spent busy (all cores, every process), from /proc/stat."""
    fields = [int(f) for f in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:9]]
    user, nice, system, idle, iowait, irq, softirq, steal = fields
    return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")


def offer(publisher, rate: float, count: int, stall: float, pid: int) -> float:
    """Publishes `count` 64 B messages at `rate` on schedule, in 1 ms batches (a busy loop
    would take a core); returns the rate achieved. `stall` > 0 stops process `pid` (SIGSTOP,
    every thread) that long mid-run: the descheduling a loaded machine imposes, repeatable."""
    message = String(data=PAYLOAD)
    start = time.monotonic()
    stall_at = [SECONDS / 2, SECONDS / 2 + stall] if stall > 0 else []
    sent = 0
    while sent < count:
        if stall_at and time.monotonic() - start >= stall_at[0]:
            os.kill(pid, signal.SIGSTOP if len(stall_at) == 2 else signal.SIGCONT)
            stall_at.pop(0)
        due = min(count, int((time.monotonic() - start) * rate) + 1)
        for _ in range(due - sent):
            publisher.publish(message)
        sent = due
        time.sleep(0.001)
    return count / (time.monotonic() - start)


def subscriber_run(
    node: Node, folder: Path, rate: float, name: str, kind: str, stall: float, depth: int
) -> dict:
    """Offers `rate` for SECONDS to one subscriber child, `kind` "recorder" (`bag_record`) or
    "plain" (plain_subscriber), alone on its topic; returns the load at its start, sent,
    achieved rate, received, its CPU us per message, and the other processes' CPU (cores)
    over the window (what the machine did besides this benchmark). `name` names the topic,
    bag and logs."""
    topic = f"/bench_{kind}_{name}"
    bag = folder / f"rate_{name}"
    log = folder / f"{kind}_{name}.log"
    count = int(rate * SECONDS)
    publisher = node.create_publisher(String, topic, QoSProfile(depth=depth))
    if kind == "recorder":
        child = NodeProcess(
            "palm_bags",
            "bag_record",
            arguments=["-o", str(bag), topic],
            env=isolated_environment(),
            log_path=log,
        )
        process = child.start().process
    else:
        process = subprocess.Popen(
            [sys.executable, __file__, "--plain-subscriber", topic, "--depth", str(depth)],
            env=isolated_environment(),
            stdout=open(log, "wb"),
        )
    try:
        if not spin_for(node, 30, lambda: publisher.get_subscription_count() >= 1):
            raise RuntimeError(f"the {kind} subscriber did not subscribe")
        spin_for(node, 1.0)  # let discovery finish on the subscriber's side too
        load = os.getloadavg()[0]
        ours = [os.getpid(), process.pid]
        cpu_start = [cpu_seconds(pid) for pid in ours]
        busy_start, start = machine_busy_seconds(), time.monotonic()
        achieved = offer(publisher, rate, count, stall, process.pid)
        publisher.wait_for_all_acked(Duration(seconds=30))
        time.sleep(0.2)
        cpu = [cpu_seconds(pid) - before for pid, before in zip(ours, cpu_start)]
        others = (machine_busy_seconds() - busy_start - sum(cpu)) / (time.monotonic() - start)
    finally:
        os.kill(process.pid, signal.SIGCONT)  # if an error came during a stall
        if kind == "recorder":
            child.stop(30)
        else:
            process.send_signal(signal.SIGINT)
            process.wait(30)
        node.destroy_publisher(publisher)
    run = {
        "load": load,
        "sent": count,
        "achieved": achieved,
        "cpu_us": cpu[1] / count * 1e6,
        "others": max(0.0, others),
    }
    if kind == "recorder":
        report = delivery(BagReader(bag).messages())
        run.update(
            received=report.received,
            repaired=report.repaired,
            gaps=report.gaps,
            wait_ms=report.longest_wait_ns / 1e6,
        )
    else:
        run["received"] = int(log.read_text().split("received")[-1])
    return run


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
        help=f"the publisher's keep-last history (and the plain subscriber's); {PUBLISHER_DEPTH}",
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
            f"recorder, then a plain rclpy subscriber, each alone on the same offered load: "
            f"std_msgs/String of 64 B for {SECONDS:g} s, publisher depth {args.depth}"
            + (f", the subscriber stopped {args.stall:g} s mid-run" if args.stall else "")
            + "; load: 1-min average at the start; others: cores the rest of the machine used "
            f"over the run ({os.cpu_count()} cores); SHORT: publisher below {SHORT:.0%} of the "
            "offered rate, not a valid run"
        )
        print(
            f"  {'target/s':>8} | {'load':>4} {'others':>6} {'achieved':>8} {'recorded':>8} "
            f"{'lost':>5} {'gaps':>4} {'repaired':>8} {'wait ms':>7} {'us/msg':>6} | {'load':>4} "
            f"{'others':>6} {'achieved':>8} {'plain got':>9} {'lost':>5} {'us/msg':>6}"
        )
        for index, rate in enumerate(float(r) for r in args.rates.split(",")):
            name = f"{index}_{int(rate)}"
            rec = subscriber_run(node, folder, rate, name, "recorder", args.stall, args.depth)
            plain = subscriber_run(node, folder, rate, name, "plain", args.stall, args.depth)
            print(
                f"  {rate:8.0f} | {rec['load']:4.2f} {rec['others']:6.2f} "
                f"{rec['achieved']:8.0f}{short(rec, rate)} {rec['received']:8d} "
                f"{rec['sent'] - rec['received']:5d} {rec['gaps']:4d} {rec['repaired']:8d} "
                f"{rec['wait_ms']:7.1f} {rec['cpu_us']:6.1f} | {plain['load']:4.2f} "
                f"{plain['others']:6.2f} {plain['achieved']:8.0f}{short(plain, rate)} "
                f"{plain['received']:9d} {plain['sent'] - plain['received']:5d} "
                f"{plain['cpu_us']:6.1f}",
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
