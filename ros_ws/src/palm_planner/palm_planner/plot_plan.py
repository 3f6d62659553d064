"""`plot_plan`: draw a plan as a strip of frames (wall, floor, box, palm, modes), like Fig. 9."""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .configuration import RobotGeometry, Solver, Task, palm_pose  # noqa: E402
from .planner import (
    PAPER_GEOMETRY,
    PAPER_START,
    PAPER_TASK,
    REFERENCE_START,
    Plan,  # noqa: E402
    describe,
    plan_pickup,
)


def draw(plan: Plan, task: Task, geometry: RobotGeometry, path: str) -> None:
    frames = [("start", plan.start, Solver(task, geometry).solve(plan.start).box, "")]
    frames += [(describe(s), s.end, s.box, "-".join(s.modes)) for s in plan.steps]
    fig, axes = plt.subplots(1, len(frames), figsize=(2.6 * len(frames), 2.8), sharey=True)
    for ax, (title, config, box, modes) in zip(axes, frames):
        ax.plot([0, 0], [0, 0.35], "k", lw=3)
        ax.plot([0, 0.45], [0, 0], "k", lw=3)
        ax.fill(box[:, 0], box[:, 1], color="tab:orange", alpha=0.6)
        plate = palm_pose(config, geometry).polygon()
        ax.fill(plate[:, 0], plate[:, 1], color="tab:blue")
        ax.set_title(f"{title}\n{modes}", fontsize=8)
        ax.set_aspect("equal")
        ax.set_xlim(-0.02, 0.45)
        ax.set_ylim(-0.02, 0.35)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="plan.png")
    parser.add_argument(
        "--paper",
        action="store_true",
        help="the paper's plan shape: PAPER_TASK with the mid-pivot robot",
    )
    args = parser.parse_args(argv)
    task, geometry, start = (
        (PAPER_TASK, PAPER_GEOMETRY, PAPER_START)
        if args.paper
        else (Task(), RobotGeometry(), REFERENCE_START)
    )
    plan = plan_pickup(task, start, geometry)
    if not plan.success:
        raise SystemExit(plan.reason)
    draw(plan, task, geometry, args.out)
    print(f"{plan.summary()} -> {args.out}")


if __name__ == "__main__":
    main()
