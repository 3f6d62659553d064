"""`report`: the experiments' Markdown report, figures and numbers from trial folders' bags.

    report --trials runs/exp_platform [--trials runs/exp_corner] --output results/

writes results/README.md (tables, figures, the papers' numbers beside this system's, machine and
versions, wall times), results/analysis_<scenario>.json (every number, per trial and aggregate)
and the PNG figures. Everything but the machine section and the planning times comes from the
bags and the runner's index, so the same trial folders give the same numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from palm_bringup import figures
from palm_bringup.analysis import ESTIMATE_STAGES, STAGE_ORDER, analyse_index, cell_label, numbers

# The papers' reported numbers, beside which this system's are set.
PAPER_TRIALS = {
    "platform": "refinement paper: 8 of 8, from about 2.25 m, random poses",
    "corner": "palm paper: one execution of the plan on the robot (Fig. 9)",
}
PALM_PAPER = {
    "plan": "TILT-UP, PUSH, LIFT, then a small LIFT and PUSH (and post-processing: "
    "LIFT/PUSH under the box, a final TILT-UP)",
    "planning_time": "under 15 s (C++, Sun SPARC Ultra 10)",
}
PACKAGES = ("ros-jazzy-rclpy", "pybullet", "numpy", "scipy", "matplotlib", "mcap", "rosbags")


def _version(package: str) -> str:
    try:
        return version(package)
    except PackageNotFoundError:
        return "not installed"


def _cm(value: float | None, digits: int = 2) -> str:
    return "n/a" if value is None else f"{100 * value:.{digits}f}"


def _clock(seconds: float) -> str:
    return f"{seconds / 60:.1f} min ({seconds:.0f} s)"


def machine_section(indexes: list[dict]) -> list[str]:
    lines = [
        "## Machine and versions",
        "",
        f"- {platform.platform()}, {os.cpu_count()} CPUs, Python {platform.python_version()}",
        "- " + ", ".join(f"{p} {_version(p)}" for p in PACKAGES),
    ]
    for index in indexes:
        load = index.get("load_average")
        lines.append(
            f"- {index['scenario']} trials started {index['started']}, "
            f"{index['workers']} workers"
            + (
                f", load average at the end {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} "
                "(1/5/15 min; other engineers' jobs shared the machine)"
                if load
                else ""
            )
        )
    return lines + [""]


def scenario_section(trials_dir: Path, index: dict, analysis: dict, folder: Path) -> list[str]:
    """Tables and figures for one scenario's trials."""
    agg = analysis["aggregate"]
    scenario = index["scenario"]
    records = index["trials"]
    walls = [r["wall_time"] for r in records if r["wall_time"]]
    lines = [
        f"## `{scenario}` trials ({trials_dir})",
        "",
        "| | paper | this system |",
        "|---|---|---|",
        f"| successes | {PAPER_TRIALS[scenario]} | "
        f"{agg['successes']} of {agg['trials']} ({100 * agg['success_rate']:.0f}%), "
        "seeded random starts about 2.25 m from the box |",
        f"| refinement violations (a state re-entered) | none reported | "
        f"{sum(len(v) for v in agg['violations'].values())} |",
        f"| estimate spread shrinks stage by stage | yes (Fig. 6) | "
        f"{'yes' if agg['estimate_spread_shrinks'] else 'no'} (over trials); "
        f"{'yes' if agg['estimate_sigma_shrinks'] else 'no'} (estimator sigma) |",
        f"| base spread shrinks (or holds while the base stands) | yes (Fig. 5) | "
        f"{'yes' if agg['base_spread_shrinks'] else 'no'} |",
        f"| wall time of the run | - | {_clock(index['wall_time'])} with "
        f"{index['workers']} workers; per trial mean {sum(walls) / max(len(walls), 1):.0f} s, "
        f"max {max(walls, default=0):.0f} s |",
    ]
    if agg["trial_duration"]:
        lines.append(
            f"| trial duration (sim time, successes) | - | mean "
            f"{agg['trial_duration']['mean']:.1f} s, max {agg['trial_duration']['max']:.1f} s |"
        )
    lines.append("")
    if agg["failures"]:
        counts = ", ".join(f"{state} {n}" for state, n in agg["failures_by_state"].items())
        lines += [
            f"Failed trials by the state they failed in: {counts}. Each (from the bag's "
            "result, or the runner's reason when the bag holds none):",
            "",
        ]
        lines += [f"- {f['name']}: {f['outcome']}: {f['reason']}" for f in agg["failures"]]
        lines.append("")
    if agg["violations"]:
        lines += ["Refinement violations:", ""]
        lines += [f"- {name}: {'; '.join(v)}" for name, v in agg["violations"].items()]
        lines.append("")

    lines += [
        "### Spread per stage (successful trials)",
        "",
        "Estimated box position at the end of each stage of Fig. 6, expressed in the true "
        "box frame (a skipped stage ends where the next begins):",
        "",
        "| stage | n | std over trials [cm] | mean error [cm] | estimator sigma, mean [cm] |",
        "|---|---|---|---|---|",
    ]
    for stage in ESTIMATE_STAGES.get(scenario, ()):
        e = agg["estimate_std"].get(stage)
        if e:
            lines.append(
                f"| {stage} | {e['n']} | {_cm(e['std_xy'])} | {_cm(e['mean_error'])} | "
                f"{_cm(e['mean_sigma'])} |"
            )
    lines += [
        "",
        "The refinement paper's Fig. 6 shows these bars without numbers in its text; it "
        "reports that the spread falls from approach region to approach object to comply.",
        "",
        "Base pose and palm positions relative to the box at the end of each stage (ground truth):",
        "",
        "| stage ends | n | base x [cm] | base y [cm] | base yaw [deg] | base xy [cm] | "
        "palms xyz [cm] | duration mean / max [s] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for stage in STAGE_ORDER.get(scenario, ()):
        b = agg["base_pose_std"].get(stage)
        d = agg["durations"].get(stage)
        if b:
            yaw = "n/a" if b["std_yaw"] is None else f"{b['std_yaw'] * 57.2958:.2f}"
            timing = f"{d['mean']:.1f} / {d['max']:.1f}" if d else "-"
            lines.append(
                f"| {stage} | {b['n']} | {_cm(b['std_x'])} | {_cm(b['std_y'])} | {yaw} | "
                f"{_cm(b['std_xy'])} | {_cm(b['palm_std_xyz'])} | {timing} |"
            )
    lines.append("")
    trials = analysis["_trials"]
    drawn = [
        (
            "paths in the box frame (refinement paper Fig. 5)",
            figures.paths_figure(trials, folder / f"fig5_paths_{scenario}.png"),
        ),
        (
            "standard deviation per stage (refinement paper Fig. 6)",
            figures.spread_figure(agg, folder / f"fig6_std_{scenario}.png"),
        ),
    ]
    if scenario == "corner":
        box = figures.box_path_figure(trials, folder / "box_path_corner.png")
        if box is not None:
            drawn.append(("the box's path during plan execution (simulation)", box))
    for title, png in drawn:
        lines += [f"![{title}]({png.name})", "", f"*{scenario}: {title}.*", ""]
    if "sweep" in analysis:
        lines += sweep_section(scenario, analysis["sweep"], folder)
    return lines


def sweep_section(scenario: str, sweep: dict, folder: Path) -> list[str]:
    """A sweep's robustness maps: the table of cells and its three figures."""
    stages = ESTIMATE_STAGES.get(scenario, ())
    lines = [
        f"### Robustness map: {' x '.join(sweep['parameters'])}",
        "",
        "Every cell ran the same seeds; estimate spreads are over the cell's successes "
        "(n/a with fewer than two).",
        "",
        "| cell | trials | successes | failures by outcome | "
        + " | ".join(f"estimate spread, {s} [cm]" for s in stages)
        + " |",
        "|---|---|---|---|" + "---|" * len(stages),
    ]
    for cell in sweep["cells"]:
        failures = ", ".join(f"{kind} {n}" for kind, n in cell["outcomes"].items()) or "-"
        spreads = " | ".join(_cm(cell["estimate_std"].get(s)) for s in stages)
        lines.append(
            f"| {cell_label(cell['parameters'])} | {cell['trials']} | {cell['successes']} | "
            f"{failures} | {spreads} |"
        )
    lines.append("")
    for title, png in (
        (
            "success rate per cell (successes / trials)",
            figures.robustness_figure(sweep, scenario, folder / f"robustness_{scenario}.png"),
        ),
        (
            "failure outcomes per cell",
            figures.outcomes_figure(sweep, scenario, folder / f"outcomes_{scenario}.png"),
        ),
        (
            "estimate spread per stage against the swept values",
            figures.sweep_spread_figure(sweep, scenario, folder / f"sweep_spread_{scenario}.png"),
        ),
    ):
        lines += [f"![{title}]({png.name})", "", f"*{scenario} sweep: {title}.*", ""]
    return lines


def plan_section(folder: Path) -> list[str]:
    lines = [
        "## Corner plan (palm paper, Fig. 9)",
        "",
        "| | palm paper | this system |",
        "|---|---|---|",
    ]
    plans = figures.plan_figures(folder)
    for title, _, summary, seconds in plans:
        lines.append(f"| plan, {title} | {PALM_PAPER['plan']} | {summary} |")
        lines.append(
            f"| planning time, {title} | {PALM_PAPER['planning_time']} | "
            f"{seconds:.2f} s (Python, in-process, this machine under load) |"
        )
    lines.append("")
    for title, png, _, _ in plans:
        if png is not None:
            lines += [f"![{title}]({png.name})", "", f"*The plan as frames: {title}.*", ""]
    return lines


def write_report(trial_dirs: list[Path], output: Path) -> Path:
    """Analyses every trial folder, draws the figures and writes output/README.md."""
    begin = time.monotonic()
    output.mkdir(parents=True, exist_ok=True)
    indexes, sections = [], []
    for trials_dir in trial_dirs:
        index = json.loads((trials_dir / "trials.json").read_text())
        trials = analyse_index(trials_dir)
        analysis = numbers(trials, index.get("sweep"))
        (output / f"analysis_{index['scenario']}.json").write_text(
            json.dumps(analysis, indent=1, sort_keys=True)
        )
        analysis["_trials"] = trials
        indexes.append(index)
        sections += scenario_section(trials_dir, index, analysis, output)
    sections += plan_section(output)
    head = [
        "# Experiments: results",
        "",
        "Generated by `report "
        + " ".join(f"--trials {d}" for d in trial_dirs)
        + f" --output {output}` from the trials' bags (see docs/experiments.md to regenerate). "
        "Every number per trial is in `analysis_<scenario>.json`.",
        "",
    ]
    tail = [
        f"Report written in {time.monotonic() - begin:.0f} s (analysis of every bag, figures "
        "and planning).",
        "",
    ]
    path = output / "README.md"
    path.write_text("\n".join(head + machine_section(indexes) + sections + tail))
    return path


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="report", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--trials",
        type=Path,
        action="append",
        required=True,
        help="a folder written by run_trials (repeat for each scenario)",
    )
    parser.add_argument("--output", type=Path, default=Path("results"))
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    missing = [str(d) for d in args.trials if not (d / "trials.json").is_file()]
    if missing:
        parser.error(f"no trials.json in {', '.join(missing)}")
    print(f"report: {write_report(args.trials, args.output)}")


if __name__ == "__main__":
    main()
