"""What reaches a subscriber that is not running while a publisher sends: the DDS side of the
recorder's losses on a loaded machine (docs/bags.md, "10,000 messages/s").

    python benchmarks/dds_stall.py [--count 3000] [--rate 10000] [--depth 1000]

A raw keep-all subscriber child (as the recorder's) is stopped with SIGSTOP, every thread of it,
DDS's too; this process publishes `count` 64 B std_msgs/String at `rate` with a reliable
keep-last publisher of `depth`, then continues the child, which takes what it got after 1.5 s
(time for heartbeats and repairs). Whatever the subscriber does in Python, it cannot get more
than what the transport held for it plus what the publisher's history still had when it asked.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time

import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile
from std_msgs.msg import String

from palm_common.process import isolated_environment

PAYLOAD = "x" * 55  # 64 B serialized, as benchmarks/bag_throughput.py
TOPIC = "/dds_stall"


def subscriber() -> None:
    """The child: subscribes, says so, waits for the parent's line, then takes everything."""
    rclpy.init()
    node = rclpy.create_node("dds_stall_subscriber")
    subscription = node.create_subscription(
        String,
        TOPIC,
        lambda _m: None,
        QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1),
        raw=True,
    )
    print("ready", flush=True)
    sys.stdin.readline()
    time.sleep(1.5)
    got = 0
    with subscription.handle:
        while subscription.handle.take_message(String, True) is not None:
            got += 1
    print(got, flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=3000)
    parser.add_argument("--rate", type=float, default=10000.0)
    parser.add_argument("--depth", type=int, default=1000, help="publisher history (keep-last)")
    parser.add_argument("--subscriber", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.subscriber:
        subscriber()
        return
    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 200))
    env = isolated_environment()
    os.environ.update(env)  # this process too: the same Fast DDS profile as the child
    rclpy.init()
    node = rclpy.create_node("dds_stall_publisher")
    publisher = node.create_publisher(String, TOPIC, QoSProfile(depth=args.depth))
    child = subprocess.Popen(
        [sys.executable, __file__, "--subscriber"],
        env=env,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        child.stdout.readline()
        deadline = time.monotonic() + 30
        while publisher.get_subscription_count() < 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)  # discovery finished on the child's side too
        os.kill(child.pid, signal.SIGSTOP)
        message = String(data=PAYLOAD)
        start = time.monotonic()
        sent = 0
        while sent < args.count:  # on schedule, in 1 ms batches
            due = min(args.count, int((time.monotonic() - start) * args.rate) + 1)
            for _ in range(due - sent):
                publisher.publish(message)
            sent = due
            time.sleep(0.001)
        stopped = time.monotonic() - start
        os.kill(child.pid, signal.SIGCONT)
        child.stdin.write("go\n")
        child.stdin.flush()
        got = int(child.stdout.readline())
        child.wait(30)
    finally:
        if child.poll() is None:  # an error while it was stopped or waiting
            os.kill(child.pid, signal.SIGCONT)
            child.kill()
            child.wait(10)
    print(
        f"published {args.count} at {args.rate:g}/s (publisher depth {args.depth}) while the "
        f"subscriber was stopped {stopped:.2f} s: it got {got}; load average "
        f"{os.getloadavg()[0]:.1f}"
    )
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main())
