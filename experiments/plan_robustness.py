"""Robustness of the palm plan in the simulator: perturbed starts, several boxes and frictions.

For every box and friction set: the nominal start holds the box tilted 15 deg with the palm face
(25 deg tips down) under its raised edge 4 cm from the tips (planner.start_holding); each of N
seeded perturbations (distance +-3 mm, arm +-1.5 deg, palm +-2 deg) is replanned and executed
open loop in the corner physics core (palm_planner.open_loop). Prints a markdown table of plan
and physical success counts (docs/planner.md holds the measured one).

With --paper: the same perturbations around planner.PAPER_START, the paper's plan shape task with
the mid-pivot robot (PAPER_GEOMETRY, simulated with sim_bridge.worlds.corner_urdf), also counting
plans whose main actions are TILT-UP, PUSH, LIFT in that order.

Run: python experiments/plan_robustness.py [--perturbations 10] [--seed 0] [--paper]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from palm_planner.configuration import RobotConfig, RobotGeometry, Task
from palm_planner.open_loop import run_plan
from palm_planner.planner import PAPER_GEOMETRY, PAPER_START, PAPER_TASK, plan_pickup, start_holding

BOXES = ((0.16, 0.12), (0.14, 0.10), (0.18, 0.14))  # width along x, height (m)
FRICTIONS = ((0.1, 0.5, 0.2), (0.2, 0.5, 0.3), (0.1, 0.7, 0.4))  # wall, floor, palm
SPREAD = (0.003, math.radians(1.5), math.radians(2.0))  # distance, arm, palm half-widths


def trial(
    task: Task, start: RobotConfig, geometry: RobotGeometry = RobotGeometry()
) -> tuple[str, str]:
    """Plan from `start` and execute it; (summary or reason, physical outcome or '-')."""
    plan = plan_pickup(task, start, geometry)
    if not plan.success:
        return plan.reason, "-"
    return plan.summary(), run_plan(task, plan, geometry=geometry).describe()


def paper(args: argparse.Namespace, rng: np.random.Generator) -> None:
    """Perturbed starts around PAPER_START: planned, paper order, lifted."""
    counts = {"planned": 0, "TILT-UP, PUSH, LIFT first": 0, "lifted": 0}
    t0 = time.perf_counter()
    for _ in range(args.perturbations):
        q = PAPER_START.as_array() + rng.uniform(-1.0, 1.0, 3) * np.array(SPREAD)
        start = RobotConfig(*map(float, q))
        summary, result = trial(PAPER_TASK, start, PAPER_GEOMETRY)
        main = [
            s.action for s in plan_pickup(PAPER_TASK, start, PAPER_GEOMETRY).steps if not s.post
        ]  # fast: solver caches
        counts["planned"] += result != "-"
        counts["TILT-UP, PUSH, LIFT first"] += main[:3] == ["TILT-UP", "PUSH", "LIFT"]
        counts["lifted"] += result.startswith("on the palm alone")
        print(f"  start {np.round(q, 4)}: {summary} -> {result}", flush=True)
    print(f"{counts} of {args.perturbations} ({time.perf_counter() - t0:.0f} s)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--perturbations", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--verbose", action="store_true", help="print every trial")
    parser.add_argument(
        "--paper", action="store_true", help="perturb the paper's plan shape task instead"
    )
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    if args.paper:
        paper(args, rng)
        return
    rows = []
    t0 = time.perf_counter()
    for width, height in BOXES:
        for mu_wall, mu_floor, mu_palm in FRICTIONS:
            task = Task(width, height, 0.5, mu_wall, mu_floor, mu_palm)
            nominal = start_holding(task, math.radians(15.0), math.radians(-25.0), 0.04)
            planned = lifted = 0
            for _ in range(args.perturbations):
                q = nominal.as_array() + rng.uniform(-1.0, 1.0, 3) * np.array(SPREAD)
                summary, result = trial(task, RobotConfig(*map(float, q)))
                planned += result != "-"
                lifted += result.startswith("on the palm alone")
                if args.verbose:
                    print(
                        f"  {width}x{height} mu {mu_wall}/{mu_floor}/{mu_palm} start "
                        f"{np.round(q, 4)}: {summary} -> {result}",
                        flush=True,
                    )
            rows.append(
                (
                    f"{width * 100:.0f} x {height * 100:.0f} cm",
                    f"{mu_wall} / {mu_floor} / {mu_palm}",
                    planned,
                    lifted,
                    args.perturbations,
                )
            )
            print(f"{rows[-1]}", flush=True)
    print()
    print(
        "| box (x by height) | mu wall / floor / palm | plan found | box on the palm alone | "
        "starts |"
    )
    print("|---|---|---|---|---|")
    for box, mu, planned, lifted, n in rows:
        print(f"| {box} | {mu} | {planned} | {lifted} | {n} |")
    total = sum(r[4] for r in rows)
    print(
        f"\ntotal: {sum(r[2] for r in rows)}/{total} planned, {sum(r[3] for r in rows)}/{total} "
        f"lifted onto the palm alone ({time.perf_counter() - t0:.0f} s)"
    )


if __name__ == "__main__":
    main()
