"""The papers' figures from analysed trials (matplotlib, Agg, small PNGs).

- Fig. 5 of the refinement paper: base and palm paths in the box frame over all trials.
- Fig. 6: standard deviation per stage as bars (estimated box position; base and palm poses).
- Fig. 9 of the palm paper: the corner plan as frames (drawn by palm_planner.plot_plan), and the
  box's path during plan execution from the corner bags.
- Robustness maps of a sweep: success rate per cell as heat maps, failure outcomes per cell, and
  the estimate's spread per stage against each swept parameter.
"""

from __future__ import annotations

import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from palm_bringup.analysis import ESTIMATE_STAGES, STAGE_ORDER  # noqa: E402
from palm_bringup.graph import scenario_parameters  # noqa: E402

DPI = 90


def box_footprint(scenario: str) -> tuple[float, float] | None:
    """The box's size in x and y from the scenario's task (None if not set)."""
    params = scenario_parameters(scenario, "sim_bridge")
    if "box_size_x" in params and "box_size_y" in params:
        return float(params["box_size_x"]), float(params["box_size_y"])
    return None


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _draw_box(ax, scenario: str) -> None:
    size = box_footprint(scenario)
    if size is None:
        ax.plot([0], [0], "ks", ms=8)
        return
    ax.add_patch(
        plt.Rectangle(
            (-size[0] / 2, -size[1] / 2),
            size[0],
            size[1],
            color="tab:orange",
            alpha=0.7,
            label="box",
        )
    )


def paths_figure(trials: list[dict], path: Path) -> Path:
    """Base paths (left) and palm paths near the box (right), box frame, every trial."""
    scenario = trials[0]["scenario"]
    fig, (ax_base, ax_palm) = plt.subplots(
        1, 2, figsize=(10, 4.2), gridspec_kw={"width_ratios": [1.6, 1]}
    )
    colors = plt.cm.viridis(np.linspace(0, 0.9, max(len(trials), 1)))
    for color, trial in zip(colors, trials):
        paths = trial["paths"]
        if "base" not in paths:
            continue
        base = paths["base"]
        style = "-" if trial["success"] else ":"
        ax_base.plot(base[:, 1], base[:, 2], style, color=color, lw=1)
        ends = np.array([b["base_in_box"][:2] for b in trial["boundaries"].values()])
        ax_base.plot(ends[:, 0], ends[:, 1], ".", color=color, ms=4)
        # Palms from the end of the base's approach on: the arms' stages, as in Fig. 5 (none
        # for a trial that never got there).
        arms_from = next(
            (end for name, _, end in trial["intervals"] if name == "approach_object"), np.inf
        )
        for part, rows in sorted(paths.items()):
            if part not in ("base", "box"):
                rows = rows[rows[:, 0] >= arms_from]
                ax_palm.plot(rows[:, 1], rows[:, 2], style, color=color, lw=0.8)
    for ax, title in (
        (ax_base, "base (dots: stage boundaries)"),
        (ax_palm, "palms, from the end of approach object"),
    ):
        _draw_box(ax, scenario)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x in box frame [m]")
        ax.set_ylabel("y in box frame [m]")
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
    ok = sum(t["success"] for t in trials)
    fig.suptitle(
        f"{scenario}: paths in the box frame, {len(trials)} trials ({ok} succeeded; "
        "dotted: failed)",
        fontsize=10,
    )
    return _save(fig, path)


def spread_figure(aggregate: dict, path: Path) -> Path:
    """Bars: std of the estimated box position per stage (Fig. 6); base and palm spread."""
    scenario = aggregate["scenario"]
    fig, (ax_est, ax_pose) = plt.subplots(1, 2, figsize=(10, 3.8))
    stages = [s for s in ESTIMATE_STAGES.get(scenario, ()) if s in aggregate["estimate_std"]]
    estimate = aggregate["estimate_std"]
    _paired_bars(
        ax_est,
        [s.replace("_", " ") for s in stages],
        (
            [_cm(estimate[s]["std_xy"]) for s in stages],
            "spread over trials of the estimate (error in box frame)",
        ),
        (
            [_cm(estimate[s]["mean_sigma"]) for s in stages],
            "estimator's own sigma (mean over trials)",
        ),
        "standard deviation [cm]",
        "estimated box position at the end of each stage (Fig. 6)",
        8,
    )
    base = aggregate["base_pose_std"]
    order = [s for s in STAGE_ORDER.get(scenario, ()) if s in base]
    _paired_bars(
        ax_pose,
        [s.replace("_", "\n") for s in order],
        ([_cm(base[s]["std_xy"]) for s in order], "base position"),
        ([_cm(base[s]["palm_std_xyz"]) for s in order], "palm positions (mean over palms)"),
        "standard deviation over trials [cm]",
        "pose relative to the box at the end of each stage",
        7,
    )
    for ax in (ax_est, ax_pose):
        ax.grid(axis="y", alpha=0.3)
    return _save(fig, path)


def _paired_bars(
    ax,
    labels: list[str],
    left: tuple[list[float], str],
    right: tuple[list[float], str],
    ylabel: str,
    title: str,
    tick_size: int,
) -> None:
    """Two bars per stage side by side: (values, legend label) on the left and on the right."""
    x = np.arange(len(labels))
    ax.bar(x - 0.2, left[0], 0.4, label=left[1])
    ax.bar(x + 0.2, right[0], 0.4, label=right[1])
    ax.set_xticks(x, labels, fontsize=tick_size)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)


def _cm(value: float | None) -> float:
    return float("nan") if value is None else 100.0 * value


def box_path_figure(trials: list[dict], path: Path, stage: str = "execute_plan") -> Path | None:
    """The box's path (x forward from the wall side, height) during plan execution, per trial."""
    fig, ax = plt.subplots(figsize=(5, 3.6))
    drawn = 0
    for trial in trials:
        box = trial["paths"].get("box")
        for name, start, end in trial.get("intervals", []):
            if name != stage or box is None:
                continue
            rows = box[(box[:, 0] >= start) & (box[:, 0] <= end)]
            ax.plot(100 * rows[:, 1], 100 * rows[:, 3], lw=1, label=trial["name"])
            drawn += 1
    if not drawn:
        plt.close(fig)
        return None
    ax.set_xlabel("box x, box frame at the trial's start [cm]")
    ax.set_ylabel("box centre height change [cm]")
    ax.set_title(f"box path during {stage.replace('_', ' ')} ({drawn} trials)", fontsize=9)
    ax.grid(alpha=0.3)
    if drawn <= 10:
        ax.legend(fontsize=6)
    return _save(fig, path)


def robustness_figure(sweep: dict, scenario: str, path: Path) -> Path:
    """Success rate per cell as a heat map for each pair of swept parameters, k/n in each cell."""
    maps = sweep["maps"]
    fig, axes = plt.subplots(1, len(maps), figsize=(4.2 * len(maps), 3.6), squeeze=False)
    for ax, grid in zip(axes[0], maps):
        ok, n = np.array(grid["successes"], float), np.array(grid["trials"], float)
        rate = np.divide(ok, n, out=np.full_like(ok, np.nan), where=n > 0)
        image = ax.imshow(rate, cmap="RdYlGn", vmin=0.0, vmax=1.0, origin="lower", aspect="auto")
        for (row, col), value in np.ndenumerate(ok):
            ax.text(
                col, row, f"{int(value)}/{int(n[row, col])}", ha="center", va="center", fontsize=8
            )
        ax.set_xticks(range(len(grid["x_values"])), grid["x_values"], fontsize=7)
        ax.set_xlabel(grid["x"], fontsize=8)
        if grid["y"]:
            ax.set_yticks(range(len(grid["y_values"])), grid["y_values"], fontsize=7)
            ax.set_ylabel(grid["y"], fontsize=8)
        else:
            ax.set_yticks([])
    fig.colorbar(image, ax=list(axes[0]), label="success rate", shrink=0.9)
    fig.suptitle(f"{scenario}: successes / trials per cell", fontsize=10)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def outcomes_figure(sweep: dict, scenario: str, path: Path) -> Path:
    """Per cell, its trials by outcome (succeeded, or the state or way it failed) as a stacked
    bar."""
    cells = sweep["cells"]
    kinds = sorted({kind for cell in cells for kind in cell["outcomes"]})
    fig, ax = plt.subplots(figsize=(7, 0.9 + 0.28 * len(cells)))
    y = np.arange(len(cells))
    left = np.array([cell["successes"] for cell in cells], float)
    ax.barh(y, left, color="tab:green", label="succeeded")
    colors = plt.cm.tab10(np.linspace(0, 1, max(len(kinds), 1)))
    for color, kind in zip(colors, kinds):
        counts = np.array([cell["outcomes"].get(kind, 0) for cell in cells], float)
        ax.barh(y, counts, left=left, color=color, label=kind)
        left += counts
    ax.set_yticks(
        y, [", ".join(f"{k}={v}" for k, v in c["parameters"].items()) for c in cells], fontsize=7
    )
    ax.invert_yaxis()
    ax.set_xlabel("trials")
    ax.set_title(f"{scenario}: outcome of each cell's trials", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.grid(axis="x", alpha=0.3)
    return _save(fig, path)


def sweep_spread_figure(sweep: dict, scenario: str, path: Path) -> Path:
    """The estimate's spread at the end of each stage against each swept parameter's values."""
    names = sweep["parameters"]
    stages = ESTIMATE_STAGES.get(scenario, ())
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 3.4), squeeze=False)
    for ax, name in zip(axes[0], names):
        values = list(sweep["by_value"][name])
        for stage in stages:
            ax.plot(
                range(len(values)),
                [_cm(sweep["by_value"][name][v].get(stage)) for v in values],
                "o-",
                label=stage.replace("_", " "),
            )
        ax.set_xticks(range(len(values)), values, fontsize=7)
        ax.set_xlabel(name, fontsize=8)
        ax.set_ylabel("estimate spread over successes [cm]", fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"{scenario}: estimate spread per stage against the swept values", fontsize=10)
    return _save(fig, path)


def plan_figures(folder: Path) -> list[tuple[str, Path | None, str, float]]:
    """The corner plan as frames for the reference robot and the paper's (mid-pivot) robot.

    Returns (title, png or None, plan summary, planning wall time [s]) per plan; the drawing
    is palm_planner.plot_plan's.
    """
    from palm_planner.configuration import RobotGeometry, Task
    from palm_planner.planner import (
        PAPER_GEOMETRY,
        PAPER_START,
        PAPER_TASK,
        REFERENCE_START,
        plan_pickup,
    )
    from palm_planner.plot_plan import draw

    drawn = []
    for title, task, geometry, start, name in (
        (
            "reference corner robot (pivot at the heel)",
            Task(),
            RobotGeometry(),
            REFERENCE_START,
            "fig9_plan_reference.png",
        ),
        (
            "the paper's task, palm pivoting at its middle",
            PAPER_TASK,
            PAPER_GEOMETRY,
            PAPER_START,
            "fig9_plan_paper.png",
        ),
    ):
        begin = time.perf_counter()
        plan = plan_pickup(task, start, geometry)
        seconds = time.perf_counter() - begin
        if plan.success:
            draw(plan, task, geometry, str(folder / name))
        drawn.append((title, folder / name if plan.success else None, plan.summary(), seconds))
    return drawn
