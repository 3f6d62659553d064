"""Can two threads overlap the simulator's physics and its publishing? No: both hold the GIL.

The simulator's stepping thread bounds one trial's wall RTF (benchmarks/graph_cost.py prints the
bound), and moving part of its work to another thread would only help if that work ran while the
other thread held the GIL. This measures the two candidates in wall time, each alone, one after
the other, and in two threads at once:

- two PyBullet worlds (a plane and two kuka_iiwa of pybullet_data) stepped 4000 times each;
- one world stepped 4000 times beside 4000 publishes of a 14-joint JointState (packed bytes, as
  the simulator publishes) to two subscriber processes.

A ratio threads / one-after-the-other of 1.0 means no overlap at all, 0.5 a perfect one.

    python benchmarks/gil_overlap.py [--steps 4000] [--rounds 3]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
import time

import pybullet as p
import pybullet_data

TOPIC = "/benchmark/gil_overlap"


def qos():
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def subscribe(seconds: float) -> None:
    """A subscriber process: takes every message for `seconds` (the publisher's readers)."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node("gil_overlap_subscriber")
    node.create_subscription(JointState, TOPIC, lambda _m: None, qos(), raw=True)
    executor = EventsExecutor()
    executor.add_node(node)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.1)
    os._exit(0)


def world() -> int:
    client = p.connect(p.DIRECT)
    p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=client)
    p.setGravity(0.0, 0.0, -9.81, physicsClientId=client)
    p.loadURDF("plane.urdf", physicsClientId=client)
    for x in (0.0, 1.0):
        p.loadURDF("kuka_iiwa/model.urdf", [x, 0.0, 0.5], physicsClientId=client)
    return client


def wall(*jobs) -> float:
    """Wall seconds to run `jobs` in threads of their own, all at once."""
    threads = [threading.Thread(target=job) for job in jobs]
    start = time.perf_counter()
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", "157")

    import rclpy
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    readers = [
        subprocess.Popen([sys.executable, __file__, "--subscriber", str(30 * args.rounds)])
        for _ in range(2)
    ]
    rclpy.init()
    node = rclpy.create_node("gil_overlap_publisher")
    publisher = node.create_publisher(JointState, TOPIC, qos())
    joints = 14
    message = serialize_message(
        JointState(
            name=[f"joint_{i}" for i in range(joints)],
            position=[0.0] * joints,
            velocity=[0.0] * joints,
            effort=[0.0] * joints,
        )
    )
    deadline = time.monotonic() + 20.0
    while publisher.get_subscription_count() < len(readers) and time.monotonic() < deadline:
        time.sleep(0.1)
    worlds = [world(), world()]

    def step(client: int):
        return lambda: [p.stepSimulation(physicsClientId=client) for _ in range(args.steps)]

    def publish() -> None:
        for _ in range(args.steps):
            publisher.publish(message)

    print(f"load average at start: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    print(f"{'round':>5} {'work':<22} {'alone (s)':>18} {'in turn':>8} {'threads':>8} {'ratio':>6}")
    try:
        for r in range(args.rounds):
            for label, jobs in (
                ("two worlds stepped", (step(worlds[0]), step(worlds[1]))),
                ("stepping + publishing", (step(worlds[0]), publish)),
            ):
                alone = [wall(job) for job in jobs]
                both = wall(*jobs)
                print(
                    f"{r + 1:>5} {label:<22} {' + '.join(f'{a:.2f}' for a in alone):>18} "
                    f"{sum(alone):8.2f} {both:8.2f} {both / sum(alone):6.2f}",
                    flush=True,
                )
    finally:
        for reader in readers:
            reader.kill()
            reader.wait()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    if sys.argv[1:2] == ["--subscriber"]:
        subscribe(float(sys.argv[2]))
    else:
        main()
