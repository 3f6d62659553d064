"""Simulator speed: real-time factor headless per scenario with all sensors on, and per-step cost.

Core: the physics core alone (sim_bridge.worlds), sensors sampled at the node's default rates.
Node: the sim_bridge node at real_time_factor 0 (as fast as possible), all streams published,
sim time read from /clock by a subscriber in this process.
Profile: where a step of the core goes (physics, laser rays, contact queries, the rest), from
cProfile over the same loop.
Run: python benchmarks/sim_rtf.py [sim_seconds]
"""

from __future__ import annotations

import cProfile
import os
import pstats
import sys
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from palm_common.process import NodeProcess, isolated_environment, wait_until
from sim_bridge.physics import DT
from sim_bridge.worlds import make_world

RATES = {
    "scan": 10.0,
    "detect": 5.0,
    "palm_wrenches": 50.0,
    "joint_states": 100.0,
    "ground_truth": 50.0,
}


PROFILED = {"physics": "stepSimulation", "laser": "rayTestBatch", "contacts": "getContactPoints"}


def step_with_sensors(world, steps: int) -> None:
    """Steps with every sensor sampled at the node's default rates."""
    due = dict.fromkeys(RATES, world.time)
    for _ in range(steps):
        world.step()
        for name, rate in RATES.items():
            if world.time >= due[name]:
                getattr(world, name)()
                due[name] += 1.0 / rate


def core(scenario: str, sim_seconds: float) -> tuple[float, float, float, float]:
    """Wall ms per bare step and per step with sensors, wall RTF, and CPU RTF (sim seconds per
    CPU second of this process: what one free core would give, whatever the machine's load)."""
    world = make_world(scenario)
    try:
        world.command_base(0.3, 0.2)
        steps = int(sim_seconds / DT)
        start = time.perf_counter()
        world.step(steps)
        bare = (time.perf_counter() - start) / steps
        start, cpu = time.perf_counter(), time.process_time()
        step_with_sensors(world, steps)
        full = (time.perf_counter() - start) / steps
        cpu = (time.process_time() - cpu) / steps
    finally:
        world.close()
    return bare, full, DT / full, DT / cpu


def profile(scenario: str, sim_seconds: float) -> dict[str, float]:
    """Share of a step with sensors spent in each PROFILED pybullet call, and in the rest."""
    world = make_world(scenario)
    profiler = cProfile.Profile()
    try:
        world.command_base(0.3, 0.2)
        profiler.runcall(step_with_sensors, world, int(sim_seconds / DT))
    finally:
        world.close()
    stats = pstats.Stats(profiler).stats
    total = sum(tt for _, _, tt, _, _ in stats.values())
    shares = {
        label: sum(tt for (_, _, func), (_, _, tt, _, _) in stats.items() if name in func) / total
        for label, name in PROFILED.items()
    }
    shares["python and other calls"] = 1.0 - sum(shares.values())
    return shares


def node(scenario: str, wall_seconds: float) -> float:
    domain = 150 + os.getpid() % 80
    sim = NodeProcess(
        "sim_bridge",
        "sim_bridge",
        parameters={"scenario": scenario, "real_time_factor": 0.0},
        env=isolated_environment(domain),
    ).start()
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    rclpy.init()
    n = rclpy.create_node("sim_rtf_probe")
    latest = [None]
    n.create_subscription(
        Clock,
        "/clock",
        lambda m: latest.__setitem__(0, m.clock.sec + 1e-9 * m.clock.nanosec),
        QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE),
    )
    try:
        assert wait_until(
            lambda: rclpy.spin_once(n, timeout_sec=0.01) or latest[0] is not None, 40.0
        )
        t0, w0 = latest[0], time.monotonic()
        while time.monotonic() - w0 < wall_seconds:
            rclpy.spin_once(n, timeout_sec=0.01)
        return (latest[0] - t0) / (time.monotonic() - w0)
    finally:
        n.destroy_node()
        rclpy.try_shutdown()
        sim.stop()


def main() -> None:
    sim_seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 10.0
    print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(
        f"{'scenario':10s} {'step ms':>9s} {'step+sensors ms':>16s} {'core RTF':>9s} "
        f"{'CPU RTF':>8s} {'node RTF':>9s}"
    )
    for scenario in ("corner", "platform"):
        bare, full, rtf, cpu_rtf = core(scenario, sim_seconds)
        print(
            f"{scenario:10s} {bare * 1e3:9.3f} {full * 1e3:16.3f} {rtf:9.1f} {cpu_rtf:8.1f} "
            f"{node(scenario, 5.0):9.1f}"
        )
    for scenario in ("corner", "platform"):
        shares = profile(scenario, sim_seconds)
        print(
            f"{scenario} step with sensors: "
            + ", ".join(f"{k} {100 * v:.0f} %" for k, v in shares.items())
        )


if __name__ == "__main__":
    main()
