"""Full mode analyses (consistent modes, stability of each, motion) per second on one core.

Runs `palm_planner.mechanics.analyze` on the paper's box example (a box leaning in the corner,
the palm under its bottom face) over a sweep of tilts, palm positions and palm velocities, like
the configurations the planner explores, and prints the rates of each part, and the cost of
`allowed_palm_velocities` and `palm_velocity_cones` (the planner's hot path).
Rates are given per second of this process's CPU time (what one core does, nearly independent of
the other load on the shared machine) and per second of wall time (which is not).
Usage: python benchmarks/mechanics_rate.py [--seconds 3]
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

from palm_planner.contact import Box, Contact, Mode, box_in_corner
from palm_planner.mechanics import (
    allowed_palm_velocities,
    analyze,
    consistent_modes,
    is_stable,
    palm_velocity_cones,
)

SR3, SL3 = (Mode.SR,) * 3, (Mode.SL,) * 3


def configurations(count: int, seed: int = 0):
    """Random corner-box configurations with a palm contact and a palm velocity."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        box = Box(rng.uniform(0.2, 0.6), rng.uniform(0.2, 0.6))
        cb = box_in_corner(box, rng.uniform(0.1, 1.3), rng.uniform(0.1, 0.8), rng.uniform(0.1, 0.8))
        palm = Contact(
            cb.bottom_face_point(rng.uniform(0.2, 1.0)),
            cb.bottom_face_normal,
            rng.uniform(0.1, 0.8),
            "palm",
        )
        ang = rng.uniform(0, 2 * math.pi)
        out.append(([cb.wall, cb.floor, palm], cb.com, np.array([math.cos(ang), math.sin(ang)])))
    return out


def rate(fn, items, seconds: float) -> tuple[float, float]:
    """Calls per CPU second and per wall second."""
    done, start, cpu = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - start < seconds:
        for item in items:
            fn(*item)
        done += len(items)
    return done / (time.process_time() - cpu), done / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0)
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    items = configurations(200)
    cases = [
        (
            "full analyses (all modes, stability, motion)",
            lambda cs, com, v: analyze(cs, com, palm_index=2, palm_velocity=v),
        ),
        ("kinematic mode enumeration only", lambda cs, com, v: consistent_modes(cs, 2, v)),
        ("is_stable for one mode tuple", lambda cs, com, v: is_stable(cs, SR3, com)),
        (
            "allowed_palm_velocities (SR-SR-SR)",
            lambda cs, com, v: allowed_palm_velocities(cs, SR3, com, 2),
        ),
        (
            "palm_velocity_cones, SR-SR-SR and SL-SL-SL at once",
            lambda cs, com, v: palm_velocity_cones(cs, [SR3, SL3], com, 2),
        ),
    ]
    for label, fn in cases:
        cpu, wall = rate(fn, items, args.seconds)
        print(f"{label + ':':52s} {cpu:7.0f} /s CPU ({1e3 / cpu:6.3f} ms), {wall:7.0f} /s wall")
    modes = np.mean(
        [len(analyze(cs, com, palm_index=2, palm_velocity=v).consistent) for cs, com, v in items]
    )
    print(f"mean consistent mode tuples per configuration: {modes:.1f}")
    print(
        f"load average at the end: {os.getloadavg()[0]:.2f} (the machine is shared; wall figures "
        "scale with it)"
    )


if __name__ == "__main__":
    main()
