"""Corner trials over a grid of box sizes and masses inside the supported range, and their table.

Runs `run_trials --scenario corner` with a sweep of box_size_x, box_size_z and box_mass (each a
task quantity: run_trials gives it to every node under /**, so the simulator's box and chocks, the
policy's touch and estimate and the planner's task all change together), then judges every trial
by its bag's ground truth as well: at the end the box must be clear of the floor, the chocks and
the wall by 5 mm (held by the robot alone). Prints the markdown table of docs/planner.md
"Box sizes" with the load average.

Run: python experiments/corner_box_sizes.py [--trials 2] [--output runs/box_sizes] [--judge-only]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
from collections import Counter
from pathlib import Path

import numpy as np
import yaml
from rosbags.typesys import Stores, get_typestore
from scipy.spatial.transform import Rotation

from palm_bags.bag_reader import BagReader
from palm_bringup.graph import scenario_file
from palm_common.process import executable_path
from sim_bridge.world_params import chock_layout

WIDTHS = ("0.16", "0.18", "0.20")  # box_size_x, m: the supported range's ends and middle
HEIGHTS = ("0.10", "0.12", "0.14")  # box_size_z, m
MASSES = ("0.3", "0.8")  # kg
CLEARANCE = 0.005  # m, from floor, chocks and wall at the end
TYPES = get_typestore(Stores.ROS2_JAZZY)


def run(args: argparse.Namespace) -> None:
    """The sweep, through run_trials (2 workers: the project's 2 cores)."""
    command = [
        str(executable_path("palm_bringup", "run_trials")),
        "--scenario",
        "corner",
        "--trials",
        str(args.trials),
        "--workers",
        str(args.workers),
        "--sweep",
        "box_size_x=" + ",".join(WIDTHS),
        "--sweep",
        "box_size_z=" + ",".join(HEIGHTS),
        "--sweep",
        "box_mass=" + ",".join(MASSES),
        "--output",
        str(args.output),
        *args.run_trials_arg,
    ]
    subprocess.run(command, check=False)


def final_box(bag: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """The box's last ground-truth position and rotation matrix in the bag (None if none)."""
    reader = BagReader(bag)
    topic = "/sim/ground_truth/box"
    kind = reader.summary().topics[topic].type
    last = None
    for message in reader.messages({topic}):
        last = message
    if last is None:
        return None
    pose = TYPES.deserialize_cdr(last.data, kind).pose
    q = pose.orientation
    return (
        np.array([pose.position.x, pose.position.y, pose.position.z]),
        Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix(),
    )


def held_alone(record: dict, output: Path, task: dict) -> str:
    """'' when the trial's box ends clear of floor, chocks and wall, else what it still touches."""
    values = {**task, **{k: float(v) for k, v in record["parameters"].items()}}
    if not record.get("bag"):
        return "no bag"
    try:
        box = final_box(output / record["bag"])
    except (OSError, KeyError, ValueError) as error:
        return f"bag unreadable: {error}"
    if box is None:
        return "no ground truth"
    position, rotation = box
    half = 0.5 * np.array([values["box_size_x"], values["box_size_y"], values["box_size_z"]])
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    corners = position + (signs * half) @ rotation.T
    touching = []
    if corners[:, 2].min() < chock_layout(values).height + CLEARANCE:
        touching.append("floor/chocks")
    if values["wall_x"] - corners[:, 0].max() < CLEARANCE:
        touching.append("wall")
    return " and ".join(touching)


def table(output: Path) -> str:
    """The markdown table of the sweep in `output` (trials.json and the bags)."""
    index = json.loads((output / "trials.json").read_text())
    task = yaml.safe_load(scenario_file("corner").read_text())["/**"]["ros__parameters"]
    cells: dict[tuple, list[dict]] = {}
    for record in index["trials"]:
        p = record["parameters"]
        cells.setdefault((p["box_size_x"], p["box_size_z"], p["box_mass"]), []).append(record)
    lines = [
        "| box_size_x (m) | box_size_z (m) | box_mass (kg) | succeeded | box held alone "
        "(ground truth) | failures |",
        "|---|---|---|---|---|---|",
    ]
    totals = Counter()
    for (x, z, m), records in cells.items():
        done = [r for r in records if r["status"] != "pending"]
        ok = [r for r in done if r["status"] == "succeeded"]
        held = [r for r in ok if not held_alone(r, output, task)]
        failures = Counter(
            f"{r['status']}: {r['reason'][:90]}" for r in done if r["status"] != "succeeded"
        )
        failures.update(
            f"box touches the {held_alone(r, output, task)}" for r in ok if r not in held
        )
        totals.update(trials=len(done), ok=len(ok), held=len(held))
        text = "; ".join(f"{n} x {why}" if n > 1 else why for why, n in failures.items()) or "-"
        lines.append(
            f"| {x} | {z} | {m} | {len(ok)}/{len(done)} | {len(held)}/{len(done)} | {text} |"
        )
    load = index.get("load_average", [])
    lines.append("")
    lines.append(
        f"total: {totals['ok']}/{totals['trials']} succeeded, {totals['held']}/{totals['trials']} "
        f"with the box held alone; {index['workers']} workers, wall time "
        f"{index['wall_time'] / 60:.1f} min, load average at the end "
        f"{', '.join(f'{v:.1f}' for v in load)} (this machine: {os.cpu_count()} cores)"
    )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=2, help="seeds per cell")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--output", type=Path, default=Path("runs/box_sizes"))
    parser.add_argument("--judge-only", action="store_true", help="table of an existing sweep")
    parser.add_argument(
        "--run-trials-arg",
        action="append",
        default=[],
        help="passed to run_trials as is (repeat for each), e.g. --domains=176-185",
    )
    args = parser.parse_args()
    if not args.judge_only:
        run(args)
    print(table(args.output))


if __name__ == "__main__":
    main()
