"""Approach-region cycle time: occupancy grid from one scan + NURBS path, as the policy runs it.

10 m x 10 m grid at 5 cm cells (200 x 200), a 1081-ray 270 deg laser in a room with 2-4 random
obstacles between the robot and a goal 3-4.5 m ahead. Prints median and p99 over many cycles,
how many cycles needed collision repair or the lines-and-arcs fallback, and how many paths the
policy would follow (collision-free) that miss the turning radius (there should be none).
Run: python benchmarks/approach_region_cycle.py
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

from refining_policy.nurbs_path import PathParams, plan_path
from refining_policy.occupancy import GridSpec, Scan, build_grid


def ray_cast(
    obstacles: list[tuple[np.ndarray, float]], angles: np.ndarray, room: float
) -> np.ndarray:
    """Ranges from the origin to circles and to a square room of half-size `room`."""
    d = np.column_stack([np.cos(angles), np.sin(angles)])
    with np.errstate(divide="ignore"):
        walls = np.min(np.abs(room / np.where(np.abs(d) > 1e-12, d, 1e-12)), axis=1)
    ranges = walls
    for centre, r in obstacles:
        b = d @ centre
        disc = b * b - (centre @ centre - r * r)
        hit = np.where(disc >= 0, b - np.sqrt(np.maximum(disc, 0)), np.inf)
        ranges = np.minimum(ranges, np.where(hit > 0, hit, np.inf))
    return ranges


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=300)
    parser.add_argument("--rays", type=int, default=1081)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--grow", type=float, default=0.42, help="obstacle growing radius (platform config)"
    )
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    spec = GridSpec(10.0, 0.05)
    angles = np.linspace(-0.75 * math.pi, 0.75 * math.pi, args.rays)
    grid_t, path_t, total, cpu, repaired, ok, free, arcs, loose = [], [], [], [], 0, 0, 0, 0, []
    for _ in range(args.cycles):
        obstacles = [
            (rng.uniform([1.0, -1.5], [3.0, 1.5]), float(rng.uniform(0.1, 0.18)))
            for _ in range(rng.integers(2, 5))
        ]
        ranges = ray_cast(obstacles, angles, 4.5) + rng.normal(0, 0.005, args.rays)
        scan = Scan(ranges, angles[0], angles[1] - angles[0], 0.05, 10.0, 0.26, 0.0, 0.0)
        goal = (float(rng.uniform(3.5, 4.2)), float(rng.uniform(-1.0, 1.0)))
        c0 = time.process_time()
        t0 = time.perf_counter()
        grid = build_grid(scan, spec, args.grow)
        t1 = time.perf_counter()
        path = plan_path(grid, (0.0, 0.0, float(rng.uniform(-0.5, 0.5))), goal, PathParams())
        t2 = time.perf_counter()
        cpu.append(time.process_time() - c0)
        grid_t.append(t1 - t0)
        path_t.append(t2 - t1)
        total.append(t2 - t0)
        repaired += bool(path.inserted)
        arcs += path.reason.startswith("clear (lines and arcs")
        ok += path.ok
        free += path.collision_free
        if path.collision_free and not path.ok:
            loose.append(len(total) - 1)
    ms = lambda v, q: 1000 * float(np.percentile(v, q))  # noqa: E731
    print(
        f"grid {spec.cells}x{spec.cells} at {spec.resolution * 100:.0f} cm, {args.rays} rays, "
        f"{args.cycles} cycles"
    )
    print(f"grid update  median {ms(grid_t, 50):6.2f} ms   p99 {ms(grid_t, 99):6.2f} ms")
    print(f"NURBS path   median {ms(path_t, 50):6.2f} ms   p99 {ms(path_t, 99):6.2f} ms")
    print(
        f"cycle total  median {ms(total, 50):6.2f} ms   p99 {ms(total, 99):6.2f} ms   (budget 100 "
        "ms at 10 Hz)"
    )
    print(
        f"cycle CPU    median {ms(cpu, 50):6.2f} ms   p99 {ms(cpu, 99):6.2f} ms   (process time: "
        "what the cycle costs when the machine is shared)"
    )
    print(
        f"grown by {args.grow} m; paths needing repair {repaired}/{args.cycles}; lines-and-arcs "
        f"fallback {arcs}/{args.cycles}; planner ok (clear + radius) {ok}/{args.cycles}; "
        f"collision-free {free}/{args.cycles}"
    )
    print(
        f"collision-free but missing the radius (the policy would follow them): {len(loose)} "
        f"{loose}"
    )
    print(
        f"load average at the end: {os.getloadavg()[0]:.2f} (wall figures include waiting for a "
        "core)"
    )


if __name__ == "__main__":
    main()
