"""Trial analysis from recorded bags only (no rclpy): what the papers' experiments measure.

Per trial: success (the policy's `/refining_policy/result`), the state sequence and per-stage
durations (from `/refining_policy/state`, sim time), the refinement property (no state re-entered,
never back up the table), the base pose in the box frame at each stage boundary (ground truth),
and the estimated box position (`/object/estimate`, fused in `odom`) expressed in the true box
frame at the end of the stages of the refinement paper's Fig. 6. Across trials: success rate and
the spread (standard deviation) of those quantities per stage. The same bags always give the
same numbers: messages are read in file order and every reduction is deterministic.
"""

from __future__ import annotations

import itertools
import json
import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rosbags.typesys import Stores, get_typestore

from palm_bags.bag_format import BagError
from palm_bags.bag_reader import BagReader
from palm_common.angles import wrap, yaw_of

STATE_TOPIC = "/refining_policy/state"
RESULT_TOPIC = "/refining_policy/result"
ESTIMATE_TOPIC = "/object/estimate"
ODOM_TOPIC = "/odom"
TRUTH_PREFIX = "/sim/ground_truth/"
BASE_TOPIC = TRUTH_PREFIX + "base"
BOX_TOPIC = TRUTH_PREFIX + "box"
# States that are not stages of the refining sequence: before the trial, and its end.
IDLE = "idle"
NO_RESULT = "no result in bag"
# Stages whose end gives a bar of Fig. 6 (estimated box position), per scenario. A skipped stage
# ends where the next visited stage begins (e.g. comply skipped: the start of lift).
ESTIMATE_STAGES = {
    "platform": ("approach_region", "approach_object", "comply"),
    "corner": ("approach_region", "approach_object", "guarded_move"),
}
# Table order of each scenario's stages (refining_policy.state_table, Table III).
STAGE_ORDER = {
    "platform": ("approach_region", "approach_object", "reach", "guarded_move", "comply", "lift"),
    "corner": ("approach_region", "approach_object", "guarded_move", "plan_pickup", "execute_plan"),
}

# Spread changes below this [m] count as "unchanged" (a base standing still between stages).
STILL_TOLERANCE = 0.002

_TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


@dataclass
class Series:
    """A stream of samples: times [s, sim time] and one row of values per sample."""

    t: np.ndarray
    values: np.ndarray

    def at(self, time: float) -> np.ndarray:
        """The last sample at or before `time` (the first sample if none is that early)."""
        index = max(int(np.searchsorted(self.t, time, side="right")) - 1, 0)
        return self.values[index]


@dataclass
class TrialData:
    """What one bag holds for the analysis, decoded."""

    scenario: str
    states: list[tuple[str, float]]
    result: dict | None
    result_time: float | None
    poses: dict[str, Series]
    odom: Series | None
    estimate: Series | None
    warnings: list[str] = field(default_factory=list)


def _stamp(header) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def _pose_row(pose) -> list[float]:
    """x, y, z, yaw of a geometry_msgs/Pose."""
    q = pose.orientation
    return [pose.position.x, pose.position.y, pose.position.z, yaw_of(q.x, q.y, q.z, q.w)]


def _series(rows: list[tuple[float, list[float]]]) -> Series | None:
    if not rows:
        return None
    rows = sorted(rows, key=lambda row: row[0])  # stable: equal stamps keep file order
    return Series(np.array([r[0] for r in rows]), np.array([r[1] for r in rows], dtype=float))


def read_trial(bag: Path | str) -> TrialData:
    """Decodes the topics the analysis needs from one bag (raises BagError if unreadable)."""
    reader = BagReader(bag)
    types = {name: topic.type for name, topic in reader.summary().topics.items()}
    wanted = {STATE_TOPIC, RESULT_TOPIC, ESTIMATE_TOPIC, ODOM_TOPIC}
    wanted |= {name for name in types if name.startswith(TRUTH_PREFIX)}
    states: list[tuple[str, float]] = []
    result, result_time = None, None
    rows: dict[str, list] = {}
    for message in reader.messages(wanted & set(types)):
        msg = _TYPESTORE.deserialize_cdr(message.data, types[message.topic])
        if message.topic == STATE_TOPIC:
            states.append((msg.data, message.log_time * 1e-9))
        elif message.topic == RESULT_TOPIC:
            result, result_time = json.loads(msg.data), message.log_time * 1e-9
        elif message.topic == ESTIMATE_TOPIC:
            cov = msg.pose.covariance
            rows.setdefault(message.topic, []).append(
                (_stamp(msg.header), _pose_row(msg.pose.pose) + [math.sqrt(cov[0] + cov[7])])
            )
        elif message.topic == ODOM_TOPIC:
            rows.setdefault(message.topic, []).append(
                (_stamp(msg.header), _pose_row(msg.pose.pose))
            )
        else:
            rows.setdefault(message.topic, []).append((_stamp(msg.header), _pose_row(msg.pose)))
    poses = {
        name[len(TRUTH_PREFIX) :]: series
        for name in sorted(rows)
        if name.startswith(TRUTH_PREFIX) and (series := _series(rows[name])) is not None
    }
    scenario = (result or {}).get("scenario") or ("corner" if "palm" in poses else "platform")
    return TrialData(
        scenario=scenario,
        states=states,
        result=result,
        result_time=result_time,
        poses=poses,
        odom=_series(rows.get(ODOM_TOPIC, [])),
        estimate=_series(rows.get(ESTIMATE_TOPIC, [])),
        warnings=list(reader.warnings),
    )


def to_frame(frame: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Planar points (..., 2) from the parent frame into `frame` (x, y, yaw in the parent)."""
    c, s = math.cos(frame[2]), math.sin(frame[2])
    d = np.asarray(xy, dtype=float) - frame[:2]
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)


def from_frame(frame: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Planar points (..., 2) given in `frame` into its parent frame."""
    c, s = math.cos(frame[2]), math.sin(frame[2])
    p = np.asarray(xy, dtype=float)
    return np.stack(
        [frame[0] + c * p[..., 0] - s * p[..., 1], frame[1] + s * p[..., 0] + c * p[..., 1]],
        axis=-1,
    )


def planar(row: np.ndarray) -> np.ndarray:
    """x, y, yaw of an (x, y, z, yaw, ...) row."""
    return np.array([row[0], row[1], row[3]])


def relative_pose(frame_row: np.ndarray, row: np.ndarray) -> list[float]:
    """A pose (x, y, z, yaw row) in the planar frame of another (x, y, yaw in that frame)."""
    frame = planar(frame_row)
    x, y = to_frame(frame, np.array(row[:2]))
    return [float(x), float(y), wrap(float(row[3]) - float(frame[2]))]


def point_in_box(box_row: np.ndarray, row: np.ndarray) -> list[float]:
    """A point's x, y in the box's planar frame and its height above the box centre."""
    x, y = to_frame(planar(box_row), np.array(row[:2]))
    return [float(x), float(y), float(row[2] - box_row[2])]


def stage_intervals(
    states: list[tuple[str, float]], result_time: float | None = None
) -> list[tuple[str, float, float]]:
    """(stage, entered, left) for every stage of the sequence; the final state closes the last.

    A state entered before the trial's result is still a stage when the result came (the bag
    ended before the final state was recorded): the result's time closes it.
    """
    sequence: list[tuple[str, float]] = []
    for name, t in states:
        # A state published again while it runs (a latched re-publish) is no new entry.
        if name != IDLE and (not sequence or sequence[-1][0] != name):
            sequence.append((name, t))
    if sequence and result_time is not None and sequence[-1][1] < result_time:
        sequence.append(("", result_time))
    return [(name, start, end) for (name, start), (_, end) in zip(sequence, sequence[1:])]


def refinement_violations(intervals: list[tuple[str, float, float]], scenario: str) -> list[str]:
    """Every return to a stage already left, and every step back up the table."""
    order = STAGE_ORDER.get(scenario, ())
    seen: list[str] = []
    problems = []
    for name, start, _ in intervals:
        if name in seen:
            problems.append(f"re-entered {name} at t={start:.2f} s")
        elif (
            seen
            and name in order
            and seen[-1] in order
            and order.index(name) < order.index(seen[-1])
        ):
            problems.append(f"went back from {seen[-1]} to {name} at t={start:.2f} s")
        seen.append(name)
    return problems


def stage_end(intervals: list[tuple[str, float, float]], stage: str, scenario: str) -> float | None:
    """When `stage` was last left, or, if it was skipped, when the next stage in table order began.

    A stage entered again (a violation, reported as such) is judged where the trial finally went
    on from it: its first end may come moments after it began, before it did its work.
    """
    ends = [end for name, _, end in intervals if name == stage]
    if ends:
        return ends[-1]
    order = STAGE_ORDER.get(scenario, ())
    if stage not in order:
        return None
    later = order[order.index(stage) + 1 :]
    return next((start for name, start, _ in intervals if name in later), None)


def analyse_trial(data: TrialData, name: str = "") -> dict:
    """The per-trial numbers (plain JSON types) and, under "paths", arrays for the figures."""
    intervals = stage_intervals(data.states, data.result_time)
    result = data.result
    trial = {
        "name": name,
        "scenario": data.scenario,
        "success": bool(result and result.get("success")),
        "outcome": (result or {}).get("outcome", NO_RESULT),
        "failure_state": (result or {}).get("failure_state"),
        "reason": (result or {}).get("reason", "")
        if result
        else "the bag holds no /refining_policy/result",
        "states": [state for state, _ in data.states],
        "durations": {},
        "violations": refinement_violations(intervals, data.scenario),
        "boundaries": {},
        "estimate": {},
        "warnings": data.warnings,
        "intervals": intervals,
    }
    for stage, start, end in intervals:
        trial["durations"][stage] = trial["durations"].get(stage, 0.0) + (end - start)
    base, box = data.poses.get("base"), data.poses.get("box")
    trial["paths"] = {}
    if base is None or box is None or not intervals:
        return trial
    start, finish = intervals[0][1], intervals[-1][2]
    box_start = box.at(start)
    for stage in dict.fromkeys(
        name for name, _, _ in intervals
    ):  # each stage once, at its last end
        end = stage_end(intervals, stage, data.scenario)
        trial["boundaries"][stage] = {
            "t": end,
            "base_in_box": relative_pose(box.at(end), base.at(end)),
            "palms_in_box": {
                part: point_in_box(box.at(end), series.at(end))
                for part, series in data.poses.items()
                if part not in ("base", "box")
            },
        }
    if data.estimate is not None and data.odom is not None:
        for stage in ESTIMATE_STAGES.get(data.scenario, ()):
            end = stage_end(intervals, stage, data.scenario)
            if end is None or data.estimate.t[0] > end:
                continue
            estimate = data.estimate.at(end)
            # Odometry's view of the estimate in base_link, placed at the true base, then in
            # the true box frame: the estimate's error as the robot would act on it.
            in_base = to_frame(planar(data.odom.at(end)), estimate[:2])
            in_world = from_frame(planar(base.at(end)), in_base)
            in_box = to_frame(planar(box.at(end)), in_world)
            trial["estimate"][stage] = {
                "t": end,
                "in_box": [float(v) for v in in_box],
                "sigma": float(estimate[4]),
            }
    trial["paths"] = {
        part: path_in_box(box_start, series, start, finish) for part, series in data.poses.items()
    }
    return trial


def path_in_box(box_start: np.ndarray, series: Series, start: float, end: float) -> np.ndarray:
    """Rows of t, x, y (box frame at the trial's start), z above the box's starting centre."""
    mask = (series.t >= start) & (series.t <= end)
    values = series.values[mask]
    return np.column_stack(
        [series.t[mask], to_frame(planar(box_start), values[:, :2]), values[:, 2] - box_start[2]]
    )


def spread(values: list[list[float]]) -> list[float] | None:
    """Per-axis sample standard deviation across trials (None with fewer than two)."""
    if len(values) < 2:
        return None
    return [float(v) for v in np.std(np.array(values, dtype=float), axis=0, ddof=1)]


def _position_spread(stds: list[float] | None) -> float | None:
    return None if stds is None else float(math.hypot(stds[0], stds[1]))


def _point_spread(stds: list[float] | None) -> float | None:
    return None if stds is None else float(np.linalg.norm(stds))


def _shrinks(values: list[float | None], tolerance: float = 0.0) -> bool:
    """Whether the spread never grows (by more than `tolerance`) and ends below where it began.

    The tolerance is for stages in which the quantity does not move (the base stands still
    while the arms work): there its spread stays the same up to the sampling.
    """
    known = [v for v in values if v is not None]
    return (
        len(known) >= 2
        and known[-1] < known[0]
        and all(b <= a + tolerance for a, b in zip(known, known[1:]))
    )


def aggregate(trials: list[dict]) -> dict:
    """Across trials: success rate, std per stage boundary and per estimate stage, durations."""
    scenario = trials[0]["scenario"] if trials else ""
    order = [s for s in STAGE_ORDER.get(scenario, ()) if any(s in t["boundaries"] for t in trials)]
    ok = [t for t in trials if t["success"]]
    base = {}
    for stage in order:
        poses = [t["boundaries"][stage]["base_in_box"] for t in ok if stage in t["boundaries"]]
        stds = spread(poses)
        palms = [
            _point_spread(
                spread(
                    [
                        t["boundaries"][stage]["palms_in_box"][part]
                        for t in ok
                        if stage in t["boundaries"]
                    ]
                )
            )
            for part in sorted(
                {p for t in ok for b in t["boundaries"].values() for p in b["palms_in_box"]}
            )
        ]
        known = [p for p in palms if p is not None]
        base[stage] = {
            "n": len(poses),
            "std_x": None if stds is None else stds[0],
            "std_y": None if stds is None else stds[1],
            "std_yaw": None if stds is None else stds[2],
            "std_xy": _position_spread(stds),
            "palm_std_xyz": float(np.mean(known)) if known else None,
        }
    estimate = {}
    for stage in ESTIMATE_STAGES.get(scenario, ()):
        found = [t["estimate"][stage] for t in ok if stage in t["estimate"]]
        stds = spread([e["in_box"] for e in found])
        estimate[stage] = {
            "n": len(found),
            "std_xy": _position_spread(stds),
            "mean_error": float(np.mean([math.hypot(*e["in_box"]) for e in found]))
            if found
            else None,
            "mean_sigma": float(np.mean([e["sigma"] for e in found])) if found else None,
        }
    durations = {}
    for stage in STAGE_ORDER.get(scenario, ()):
        values = [t["durations"][stage] for t in ok if stage in t["durations"]]
        if values:
            durations[stage] = {
                "n": len(values),
                "mean": float(np.mean(values)),
                "std": float(np.std(values, ddof=1)) if len(values) > 1 else None,
                "max": float(np.max(values)),
            }
    totals = [sum(t["durations"].values()) for t in ok]
    return {
        "scenario": scenario,
        "trials": len(trials),
        "successes": len(ok),
        "success_rate": len(ok) / len(trials) if trials else 0.0,
        "failures": [
            {"name": t["name"], "outcome": t["outcome"], "reason": t["reason"]}
            for t in trials
            if not t["success"]
        ],
        "failures_by_state": dict(
            sorted(
                Counter(
                    t["failure_state"] or t["outcome"] for t in trials if not t["success"]
                ).items()
            )
        ),
        "violations": {t["name"]: t["violations"] for t in trials if t["violations"]},
        "base_pose_std": base,
        # Spreads compare only over the same trials: the boundaries every success passed
        # (a stage some trials skip, such as comply, has a different set).
        "base_spread_shrinks": _shrinks(
            [base[s]["std_xy"] for s in order if base[s]["n"] == len(ok)], STILL_TOLERANCE
        ),
        "estimate_std": estimate,
        "estimate_spread_shrinks": _shrinks([e["std_xy"] for e in estimate.values()]),
        "estimate_sigma_shrinks": _shrinks([e["mean_sigma"] for e in estimate.values()]),
        "durations": durations,
        "trial_duration": {"mean": float(np.mean(totals)), "max": float(np.max(totals))}
        if totals
        else None,
    }


def failed_trial(name: str, scenario: str, outcome: str, reason: str) -> dict:
    """A trial without a readable bag: it counts as a failure, with the runner's reason."""
    return {
        "name": name,
        "scenario": scenario,
        "success": False,
        "outcome": outcome,
        "failure_state": None,
        "reason": reason,
        "states": [],
        "durations": {},
        "violations": [],
        "boundaries": {},
        "estimate": {},
        "warnings": [],
        "intervals": [],
        "paths": {},
    }


def analyse_index(trials_dir: Path) -> list[dict]:
    """Every trial listed in `trials_dir/trials.json` (the runner's index), in index order."""
    index = json.loads((Path(trials_dir) / "trials.json").read_text())
    analysed = []
    for entry in index["trials"]:
        parameters = entry.get("parameters", {})
        name = f"seed {entry['seed']}" + (f" ({cell_label(parameters)})" if parameters else "")
        bag = entry.get("bag")
        if not bag:
            trial = failed_trial(name, index["scenario"], entry["status"], entry.get("reason", ""))
        else:
            try:
                trial = analyse_trial(read_trial(Path(trials_dir) / bag), name)
            except BagError as error:
                trial = failed_trial(name, index["scenario"], "unreadable bag", str(error))
            if trial["outcome"] == NO_RESULT and entry.get("reason"):
                # The bag never got a result (the trial did not start, or the recording lost
                # it): the runner knows why.
                trial["outcome"], trial["reason"] = (
                    entry["status"],
                    entry["reason"] + " (no result in the bag)",
                )
        trial["cell"], trial["parameters"] = entry.get("cell", 0), parameters
        analysed.append(trial)
    return analysed


def cell_label(parameters: dict[str, str]) -> str:
    return ", ".join(f"{name}={value}" for name, value in parameters.items())


def sweep_analysis(trials: list[dict], sweep: dict[str, list[str]]) -> dict:
    """A sweep's robustness numbers from its analysed trials.

    cells: per combination of swept values (the runner's order), the trial count, successes,
    failure outcomes and the estimate's spread per stage over the cell's successes.
    maps: per pair of swept parameters (one parameter: itself alone), successes and trials over
    every cell with those two values, rows the second parameter's values, columns the first's.
    by_value: per parameter and value, the estimate's spread per stage over the successes of
    every cell with that value (what the parameter does, whatever the others are).
    """
    names = list(sweep)
    cells = []
    for values in itertools.product(*sweep.values()):
        parameters = dict(zip(names, values))
        members = [t for t in trials if t["parameters"] == parameters]
        failures = [t for t in members if not t["success"]]
        cells.append(
            {
                "parameters": parameters,
                "trials": len(members),
                "successes": len(members) - len(failures),
                "outcomes": dict(
                    sorted(Counter(t["failure_state"] or t["outcome"] for t in failures).items())
                ),
                "estimate_std": _estimate_spreads(members),
            }
        )
    maps = []
    for pair in itertools.combinations(names, 2) if len(names) > 1 else [(names[0], None)]:
        x, y = pair
        rows = sweep[y] if y else [None]
        grid = [
            [
                [
                    t
                    for t in trials
                    if t["parameters"][x] == vx and (y is None or t["parameters"][y] == vy)
                ]
                for vx in sweep[x]
            ]
            for vy in rows
        ]
        maps.append(
            {
                "x": x,
                "y": y,
                "x_values": sweep[x],
                "y_values": sweep[y] if y else [],
                "successes": [[sum(t["success"] for t in c) for c in row] for row in grid],
                "trials": [[len(c) for c in row] for row in grid],
            }
        )
    by_value = {
        name: {
            value: _estimate_spreads([t for t in trials if t["parameters"][name] == value])
            for value in values
        }
        for name, values in sweep.items()
    }
    return {"parameters": names, "cells": cells, "maps": maps, "by_value": by_value}


def _estimate_spreads(trials: list[dict]) -> dict[str, float | None]:
    """The estimate's spread (std of the box-frame error, xy) per stage over the successes."""
    if not trials:
        return {}
    return {stage: e["std_xy"] for stage, e in aggregate(trials)["estimate_std"].items()}


def numbers(trials: list[dict], sweep: dict[str, list[str]] | None = None) -> dict:
    """The JSON-ready analysis: aggregate plus per-trial numbers (paths left out), and a sweep's
    robustness numbers when the trials are one."""
    result = {
        "aggregate": aggregate(trials),
        "trials": [{k: v for k, v in t.items() if k != "paths"} for t in trials],
    }
    if sweep:
        result["sweep"] = sweep_analysis(trials, sweep)
    return result
