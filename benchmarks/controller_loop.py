"""Wall-clock cost of one controller cycle (ControlLoop.step, the node's whole computation).

Runs each mode family on the simulator's URDFs for N cycles at a 100 Hz control period with
live inputs fed in between cycles, and prints the median and p99 per mode, and the share of
the 10 ms period they use. Usage: python benchmarks/controller_loop.py [cycles]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from refining_policy.controllers_loop import ControlLoop, LoopSettings

URDF = Path(__file__).resolve().parents[1] / "ros_ws" / "src" / "sim_bridge" / "urdf"
DT = 0.01


def measure(urdf: str, mode: str, cycles: int, setup) -> np.ndarray:
    loop = ControlLoop(LoopSettings())
    loop.set_robot(urdf)
    loop.on_odom(0.0, 0.0, 0.0, 0.0)
    setup(loop)
    loop.set_mode(mode)
    q = np.zeros(loop.kin.dof)
    cost = np.empty(cycles)
    for i in range(cycles):
        t = i * DT
        loop.on_joint_state(loop.kin.joint_names, list(q), t)
        loop.on_odom(0.0, 0.0, 0.0, t)
        for palm in loop.kin.palms:
            for sensor in ("heel", "tips"):
                loop.on_wrench(palm.name, sensor, -3.0, t)
        start = time.perf_counter()
        out = loop.step(t, DT)
        cost[i] = time.perf_counter() - start
        if out.level != 0:
            raise RuntimeError(f"{mode}: {out.message}")
        q = np.asarray(out.joint_positions, float)
    return cost


def main() -> None:
    cycles = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
    platform = (URDF / "platform_robot.urdf").read_text()
    corner = (URDF / "corner_robot.urdf").read_text()
    box = lambda loop: loop.set_target("base_link", (0.75, 0.0, 0.9), (0.0, 0.0, 0.0, 1.0))  # noqa: E731
    arc = np.column_stack([np.linspace(0, 2, 50), 0.3 * np.sin(np.linspace(0, 3, 50))])
    cases = [
        ("platform", platform, "reach", box),
        ("platform", platform, "guarded_move", box),
        ("platform", platform, "comply", box),
        ("platform", platform, "lift", box),
        ("platform", platform, "follow_path", lambda loop: loop.set_path(arc, "odom")),
        (
            "platform",
            platform,
            "turn_drive_turn",
            lambda loop: loop.set_target("odom", (1.0, 1.0, 0.0), (0, 0, 0, 1)),
        ),
        (
            "corner",
            corner,
            "execute_plan",
            lambda loop: loop.set_plan(
                ["base_wall_distance", "arm_joint", "palm_joint"],
                [[0.3, 0.0, 0.0], [0.3, 0.0, 0.2], [0.2, 0.0, 0.2]],
            ),
        ),
    ]
    print(f"control cycle cost, {cycles} cycles per mode, period {DT * 1e3:.0f} ms (100 Hz)")
    print(f"{'robot':9s} {'mode':16s} {'median ms':>10s} {'p99 ms':>8s} {'p99 / period':>13s}")
    for robot, urdf, mode, setup in cases:
        cost = measure(urdf, mode, cycles, setup) * 1e3
        med, p99 = np.median(cost), np.percentile(cost, 99)
        print(f"{robot:9s} {mode:16s} {med:10.3f} {p99:8.3f} {p99 / (DT * 1e3):12.1%}")


if __name__ == "__main__":
    main()
