"""Counts for docs/mechanics.md: force duals vs LP and Reuleaux vs twist space on every mode
tuple of random corner-box scenes (the three palm contact types, random frictions and palm
velocities), with the degenerate band of the property tests.

Usage: python benchmarks/mechanics_crosscheck.py [--scenes 500] [--seed 0]
"""

from __future__ import annotations

import argparse
import itertools
import math
import time

import numpy as np

from palm_planner import crosscheck
from palm_planner.contact import MODES, Box, Contact, box_in_corner
from palm_planner.mechanics import consistent_modes, is_stable

BAND = crosscheck.DEGENERATE_BAND


def scene(rng: np.random.Generator):
    box = Box(rng.uniform(0.05, 2.0), rng.uniform(0.05, 2.0))
    cb = box_in_corner(box, rng.uniform(0.01, 1.56), rng.uniform(0, 1.5), rng.uniform(0, 1.5))
    right = -(cb.corners[1] - cb.corners[0]) / box.width
    kind = rng.integers(3)
    if kind == 0:
        point, normal = cb.bottom_face_point(rng.uniform()), cb.bottom_face_normal
    elif kind == 1:
        s = rng.uniform()
        point, normal = cb.corners[1], (1 - s) * cb.bottom_face_normal + s * right
    else:
        f = rng.uniform()
        point, normal = (1 - f) * cb.corners[1] + f * cb.corners[2], right
    palm = Contact(point, normal, rng.uniform(0, 1.5), "palm")
    a = rng.uniform(0, 2 * math.pi)
    v = None if rng.uniform() < 0.15 else np.array([math.cos(a), math.sin(a)])
    return [cb.wall, cb.floor, palm], cb.com, v


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    counts = dict(
        cases=0,
        stable=0,
        consistent=0,
        stab_disagree=0,
        stab_degenerate=0,
        kin_disagree=0,
        kin_degenerate=0,
    )
    start = time.perf_counter()
    for _ in range(args.scenes):
        contacts, com, v = scene(rng)
        found = {m.modes for m in consistent_modes(contacts, 2, v)}
        for modes in itertools.product(MODES, repeat=3):
            counts["cases"] += 1
            fd, lp = (
                is_stable(contacts, modes, com),
                crosscheck.lp_equilibrium(contacts, modes, com),
            )
            counts["stable"] += lp
            if fd != lp:
                key = (
                    "stab_degenerate"
                    if crosscheck.stability_degenerate(contacts, modes, com)
                    else "stab_disagree"
                )
                counts[key] += 1
            re_, tw = modes in found, crosscheck.twist_feasible(contacts, modes, 2, v)
            counts["consistent"] += tw
            if re_ != tw:
                degenerate = crosscheck.kinematics_degenerate(contacts, modes, 2, v)
                counts["kin_degenerate" if degenerate else "kin_disagree"] += 1
    print(
        f"{args.scenes} scenes x 64 mode tuples = {counts['cases']} cases in "
        f"{time.perf_counter() - start:.0f} s"
    )
    print(
        f"stability: {counts['stable']} stable by LP; force-dual disagreements outside the band: "
        f"{counts['stab_disagree']}, inside the band (|LP margin| < {BAND:g} or friction "
        f"+-{crosscheck.FRICTION_BAND:g} flips it): {counts['stab_degenerate']}"
    )
    print(
        f"kinematics: {counts['consistent']} consistent by twist space; Reuleaux disagreements "
        f"outside the band: {counts['kin_disagree']}, inside the band (|LP slack| < {BAND:g} or "
        f"equality rows within {BAND:g} of losing rank): {counts['kin_degenerate']}"
    )


if __name__ == "__main__":
    main()
