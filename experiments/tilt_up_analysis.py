"""Why the paper's TILT-UP (SL-SL-SL) does not start the reference plan: where a TILT-UP turns
the box back down (tilt decreasing, wall and floor sliding left), for the palm face under the box's
raised bottom-right edge, and where the mechanics library accepts the SL-SL-SL edge.

With the box on wall and floor, its one motion is a rotation about c, the intersection of the
wall and floor normals. TILT-UP about the heel moves the palm's contact point along the palm
normal n, so the box turns down (SL-SL) only when n's line at the edge passes below c:
|tan(palm)| > w / (h - w tan(tilt)). Writes docs/images/tilt_up_analysis.png.

Run: python experiments/tilt_up_analysis.py
"""

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from palm_planner.actions import Action, apply
from palm_planner.configuration import Solver, Task
from palm_planner.planner import start_holding

OUT = Path(__file__).resolve().parents[1] / "docs" / "images" / "tilt_up_analysis.png"


def main() -> None:
    fig, axes = plt.subplots(1, 3, figsize=(13, 4), sharey=True)
    tilts = np.radians(np.arange(4, 50, 2))
    palms = np.radians(-np.arange(10, 86, 3))
    for ax, (w, h) in zip(axes, ((0.16, 0.12), (0.12, 0.16), (0.08, 0.24))):
        task = Task(w, h)
        solver = Solver(task)
        down, valid = [], []
        for tilt in tilts:
            for palm in palms:
                limit = h - w * math.tan(tilt)
                if -palm > tilt and limit > 0 and abs(math.tan(palm)) > w / limit:
                    down.append((math.degrees(tilt), -math.degrees(palm)))
                start = start_holding(task, float(tilt), float(palm), 0.04)
                state = solver.solve(start) if start is not None else None
                if state is not None and apply(solver, state, Action.TILT_UP, math.radians(2.0), 2):
                    valid.append((math.degrees(tilt), -math.degrees(palm)))
        for pts, style, label in (
            (down, dict(s=14, c="0.75"), "TILT-UP turns the box down (geometry)"),
            (valid, dict(s=14, c="tab:red", marker="x"), "SL-SL-SL edge valid (mechanics)"),
        ):
            if pts:
                ax.scatter(*np.array(pts).T, label=label, **style)
        ax.plot(
            np.degrees(tilts),
            np.degrees(tilts),
            "k--",
            lw=0.8,
            label="palm flush with the bottom face",
        )
        ax.set_title(f"box {w * 100:.0f} x {h * 100:.0f} cm (reference: 16 x 12)")
        ax.set_xlabel("box tilt (deg)")
    axes[0].set_ylabel("palm tips-down angle (deg)")
    axes[0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT, dpi=90)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
