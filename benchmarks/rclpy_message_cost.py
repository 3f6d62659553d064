"""CPU a plain rclpy subscriber spends per received message: what bounds the nodes' real-time
factor.

A child process (this script with --publish) publishes a 14-joint sensor_msgs/JointState (the
platform robot's) at each target rate; this process subscribes with a SingleThreadedExecutor
(spun as `rclpy.spin` does) and reports messages received per second, its CPU share, and CPU
microseconds per message (DDS receive threads included). At a trial's 5x every policy and
controller node takes 2,000-2,800 messages/s (docs/simulator.md "5x on an idle machine").

    python benchmarks/rclpy_message_cost.py [--rates 500,1000,2000,4000] [--seconds 6]
        [--executor single|events|poll]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from palm_common.inputs import PolledInputs
from palm_common.process import isolated_environment

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
TOPIC = "/benchmark/joint_states"
JOINTS = 14
SETTLE = 2.0  # s of discovery and warm-up before the measured window


def publish(rate: float, seconds: float) -> None:
    """Publish at `rate` per second for `seconds`, on an absolute schedule."""
    rclpy.init()
    node = Node("message_cost_publisher")
    publisher = node.create_publisher(JointState, TOPIC, QOS)
    msg = JointState(
        name=[f"joint_{i}" for i in range(JOINTS)],
        position=[0.0] * JOINTS,
        velocity=[0.0] * JOINTS,
        effort=[0.0] * JOINTS,
    )
    start, sent = time.monotonic(), 0
    while time.monotonic() - start < seconds:
        publisher.publish(msg)
        sent += 1
        delay = start + sent / rate - time.monotonic()
        if delay > 0.0:
            time.sleep(delay)
    node.destroy_node()
    rclpy.shutdown()


def spin_for(executor: SingleThreadedExecutor, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)


def measure(
    executor: SingleThreadedExecutor, received: list[int], rate: float, seconds: float, env: dict
) -> tuple[float, float]:
    """Messages per second and CPU percent of this process over the window, with a publisher
    child at `rate`; the executor spins in this thread as `rclpy.spin` would."""
    child = subprocess.Popen(
        [sys.executable, __file__, "--publish", str(rate), "--seconds", str(seconds + 2 * SETTLE)],
        env=env,
    )
    try:
        spin_for(executor, SETTLE)
        count, cpu, wall = received[0], time.process_time(), time.monotonic()
        spin_for(executor, seconds)
        count, cpu, wall = received[0] - count, time.process_time() - cpu, time.monotonic() - wall
        spin_for(executor, SETTLE)
    finally:
        child.wait(timeout=seconds + 4 * SETTLE)
    return count / wall, 100.0 * cpu / wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--rates", default="500,1000,2000,4000", help="messages per second to publish"
    )
    parser.add_argument("--seconds", type=float, default=6.0, help="measured window per rate")
    parser.add_argument(
        "--executor",
        choices=("single", "events", "poll"),
        default="single",
        help="single: SingleThreadedExecutor callbacks; events: EventsExecutor "
        "callbacks; poll: a polled subscription taken by a 100 Hz timer (the "
        "'received' column then counts takes that found a message)",
    )
    parser.add_argument("--publish", type=float, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.publish:
        publish(args.publish, args.seconds)
        return
    env = isolated_environment(domain_id=int(os.environ.get("ROS_DOMAIN_ID", 0)) or 97)
    os.environ.update(env)
    rclpy.init()
    node = Node("message_cost_subscriber")
    received = [0]
    if args.executor == "poll":  # as the policy takes its inputs: newest only, at a 100 Hz timer
        polled = PolledInputs(node).subscribe(JointState, TOPIC, depth=1)
        node.create_timer(
            0.01, lambda: received.__setitem__(0, received[0] + (polled.take_latest() is not None))
        )
    else:
        node.create_subscription(
            JointState, TOPIC, lambda _: received.__setitem__(0, received[0] + 1), QOS
        )
    executor = SingleThreadedExecutor() if args.executor == "single" else EventsExecutor()
    executor.add_node(node)
    print(f"{'rate asked':>10s} {'received/s':>11s} {'CPU %':>6s} {'CPU us/msg':>11s}")
    try:
        for rate in (float(r) for r in args.rates.split(",")):
            per_second, cpu = measure(executor, received, rate, args.seconds, env)
            print(
                f"{rate:10.0f} {per_second:11.0f} {cpu:6.1f} "
                f"{1e4 * cpu / max(per_second, 1e-9):11.1f}",
                flush=True,
            )
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
