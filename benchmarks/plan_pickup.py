"""plan_pickup timings: the /plan_pickup service round trip over DDS, the library call, states
explored, and time against grid resolution.

Round trip: the palm_planner node runs as a child process (palm_common.process, localhost
discovery, its own ROS_DOMAIN_ID); this script publishes /joint_states and /odom for the
reference start, moved by a different sub-millimetre offset before every call so that each call
plans from a new start (the node's caches keep only the start-independent goal surface useful),
and times Trigger calls from request to answer.

Run: python benchmarks/plan_pickup.py [--calls 20]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

from palm_planner import actions, configuration, search
from palm_planner.configuration import RobotConfig, Task
from palm_planner.planner import REFERENCE_START, plan_pickup
from palm_planner.search import SearchLimits


def clear_caches() -> None:
    """Forget every cached result (a cold planner)."""
    configuration.Solver.solve.cache_clear()
    actions._mode_holds.cache_clear()
    search.goal_bounds.cache_clear()


def spread(times: list[float]) -> str:
    q = statistics.quantiles(times, n=4) if len(times) > 1 else times * 3
    return (
        f"median {statistics.median(times):.3f} s (min {min(times):.3f}, quartiles "
        f"{q[0]:.3f}-{q[2]:.3f}, max {max(times):.3f}, n={len(times)})"
    )


def offset_start(k: int) -> RobotConfig:
    """The reference start moved by k * 0.1 mm towards the wall (a new start each call)."""
    return RobotConfig(
        REFERENCE_START.distance - 1e-4 * k, REFERENCE_START.arm, REFERENCE_START.palm
    )


def library(calls: int) -> None:
    clear_caches()
    t = time.perf_counter()
    plan = plan_pickup(Task(), REFERENCE_START)
    print(
        f"library, cold (no caches): {time.perf_counter() - t:.3f} s, {plan.explored} states "
        f"explored: {plan.summary()}"
    )
    times = []
    for k in range(1, calls + 1):
        t = time.perf_counter()
        plan = plan_pickup(Task(), offset_start(k))
        times.append(time.perf_counter() - t)
    print(f"library, new start each call: {spread(times)}, {plan.explored} states explored")


def round_trip(calls: int) -> None:
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

    from palm_common.process import NodeProcess, isolated_environment

    domain = int(os.environ.get("ROS_DOMAIN_ID", str(100 + os.getpid() % 100)))
    env = isolated_environment(domain)
    os.environ.update({"ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})
    planner = NodeProcess("palm_planner", "palm_planner", env=env).start()
    rclpy.init()
    node = rclpy.create_node("plan_pickup_benchmark")
    try:
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        joints = node.create_publisher(JointState, "/joint_states", qos)
        odom = node.create_publisher(Odometry, "/odom", qos)
        client = node.create_client(Trigger, "/plan_pickup")
        if not client.wait_for_service(timeout_sec=30.0):
            raise RuntimeError("no /plan_pickup service within 30 s")

        def publish(start: RobotConfig) -> None:
            joints.publish(
                JointState(name=["arm_joint", "palm_joint"], position=[start.arm, start.palm])
            )
            msg = Odometry()
            msg.pose.pose.position.x = 2.5 - start.distance  # the node's default wall_x
            odom.publish(msg)

        def call() -> tuple[float, Trigger.Response]:
            t = time.perf_counter()
            future = client.call_async(Trigger.Request())
            while not future.done():
                rclpy.spin_once(node, timeout_sec=0.01)
                if time.perf_counter() - t > 60.0:
                    raise RuntimeError("plan_pickup did not answer within 60 s")
            return time.perf_counter() - t, future.result()

        times = []
        for k in range(0, calls + 1):
            start = offset_start(calls + 10 + k)
            for _ in range(5):  # best effort: repeat, then let the node take them in
                publish(start)
            deadline = time.perf_counter() + 0.3
            while time.perf_counter() < deadline:
                rclpy.spin_once(node, timeout_sec=0.02)
            dt, answer = call()
            if not answer.success:
                raise RuntimeError(f"plan_pickup failed: {answer.message}")
            if k == 0:
                print(f"round trip, first call (cold node): {dt:.3f} s: {answer.message}")
            else:
                times.append(dt)
        print(f"round trip, new start each call: {spread(times)}")
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        planner.stop()


def resolutions() -> None:
    print("resolution (mm, deg)   time cold (s)   explored   success")
    for d_mm, deg in ((10, 4), (5, 2), (2.5, 1), (1.25, 0.5)):
        limits = SearchLimits((d_mm / 1000, math.radians(deg), math.radians(deg)), max_states=5000)
        clear_caches()
        t = time.perf_counter()
        plan = plan_pickup(Task(), REFERENCE_START, limits=limits)
        print(
            f"{d_mm:8.2f} {deg:6.2f} {time.perf_counter() - t:14.3f} {plan.explored:10d}   "
            f"{plan.success}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=20)
    parser.add_argument("--no-ros", action="store_true", help="skip the service round trip")
    args = parser.parse_args()
    library(args.calls)
    if not args.no_ros:
        round_trip(args.calls)
    resolutions()


if __name__ == "__main__":
    main()
