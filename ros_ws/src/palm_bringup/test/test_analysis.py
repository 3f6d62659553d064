"""Trial analysis on small bags written here (no DDS) with known contents.

Messages are serialized by rclpy's own serializer and written with the project's bag writer; the
analysis decodes them with rosbags, so the two sides share no code. Expected numbers are worked
out by hand (frames chosen so the geometry is exact) or with the statistics module.
"""

import json
import math
import statistics
from dataclasses import asdict
from pathlib import Path

import pytest
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from palm_bringup.analysis import aggregate, analyse_index, analyse_trial, numbers, read_trial
from palm_bringup.figures import box_path_figure
from palm_bringup.report import write_report
from palm_bringup.trials import TrialRecord, classify
from palm_bags.bag_format import QosRecord, TopicRecord, type_hash
from palm_bags.bag_writer import BagWriter

TYPES = {
    "/refining_policy/state": "std_msgs/msg/String",
    "/refining_policy/result": "std_msgs/msg/String",
    "/sim/ground_truth/base": "geometry_msgs/msg/PoseStamped",
    "/sim/ground_truth/box": "geometry_msgs/msg/PoseStamped",
    "/sim/ground_truth/left_palm": "geometry_msgs/msg/PoseStamped",
    "/sim/ground_truth/palm": "geometry_msgs/msg/PoseStamped",
    "/odom": "nav_msgs/msg/Odometry",
    "/object/estimate": "geometry_msgs/msg/PoseWithCovarianceStamped",
}
PLATFORM = ["approach_region", "approach_object", "reach", "guarded_move", "comply", "lift"]


def ns(t: float) -> int:
    return int(round(t * 1e9))


def stamp(msg, t: float) -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns(t), 1_000_000_000)


def set_pose(pose, x: float, y: float, z: float = 0.0, yaw: float = 0.0) -> None:
    pose.position.x, pose.position.y, pose.position.z = float(x), float(y), float(z)
    pose.orientation.z, pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)


def truth(t: float, x: float, y: float, z: float = 0.0, yaw: float = 0.0) -> PoseStamped:
    msg = PoseStamped()
    stamp(msg, t)
    msg.header.frame_id = "world"
    set_pose(msg.pose, x, y, z, yaw)
    return msg


def odom(t: float, x: float, y: float, yaw: float = 0.0) -> Odometry:
    msg = Odometry()
    stamp(msg, t)
    set_pose(msg.pose.pose, x, y, 0.0, yaw)
    return msg


def estimate(t: float, x: float, y: float, var_x: float, var_y: float) -> PoseWithCovarianceStamped:
    msg = PoseWithCovarianceStamped()
    stamp(msg, t)
    set_pose(msg.pose.pose, x, y)
    cov = [0.0] * 36
    cov[0], cov[7] = var_x, var_y
    msg.pose.covariance = cov
    return msg


def write_bag(bag: Path, messages: list[tuple[str, float, object]]) -> Path:
    """A bag of (topic, receive time, message), time-ordered like a recorder's."""
    writer = BagWriter(bag, chunk_size=4000)
    for topic in sorted({topic for topic, _, _ in messages}):
        writer.add_topic(TopicRecord(topic, TYPES[topic], [QosRecord()], type_hash(TYPES[topic])))
    for topic, t, msg in sorted(messages, key=lambda m: m[1]):
        writer.write(topic, ns(t), ns(t), serialize_message(msg))
    writer.close()
    return bag


def states(sequence: list[tuple[str, float]]) -> list:
    return [("/refining_policy/state", t, String(data=name)) for name, t in sequence]


def result(
    t: float, success: bool, reason: str = "", failure_state=None, scenario: str = "platform"
) -> tuple:
    """The policy's result, published just before its final state (at the same sim time)."""
    body = {
        "success": success,
        "outcome": "succeeded" if success else "failed",
        "scenario": scenario,
        "reason": reason,
        "failure_state": failure_state,
    }
    return ("/refining_policy/result", t, String(data=json.dumps(body)))


def platform_trial(
    bag: Path,
    base_y_at_region_end: float = 0.0,
    with_comply: bool = True,
    estimate_error: float = 0.1,
) -> Path:
    """Box at (3, 1) turned 90 deg; the base drives up the y axis towards it.

    In the box frame (x along world +y, y along world -x) a base at world (3 + dx, 1 - d)
    facing +y is at x = -d, y = -dx, yaw 0. Odometry equals the truth (no drift), so an estimate
    at world (3 + e, 1) is at box-frame (0, -e).
    """
    sequence = [
        ("idle", 0.5),
        ("approach_region", 1.0),
        ("approach_object", 3.0),
        ("reach", 6.0),
        ("guarded_move", 7.0),
    ]
    sequence += [("comply", 8.0), ("lift", 8.5)] if with_comply else [("lift", 8.5)]
    sequence += [("succeeded", 10.0)]
    messages = [result(10.0, True)] + states(sequence)
    base_track = [
        (0.0, 3.0, -1.5),
        (1.0, 3.0, -1.0),
        (2.9, 3.0 + base_y_at_region_end, -0.5),
        (4.0, 3.0, 0.2),
        (9.9, 3.0, 0.2),
    ]
    for t, x, y in base_track:
        messages.append(("/sim/ground_truth/base", t, truth(t, x, y, 0.0, math.pi / 2)))
        messages.append(("/odom", t, odom(t, x, y, math.pi / 2)))
    for t in (0.0, 5.0, 9.9):
        messages.append(("/sim/ground_truth/box", t, truth(t, 3.0, 1.0, 0.9, math.pi / 2)))
        messages.append(("/sim/ground_truth/left_palm", t, truth(t, 2.9, 0.9, 1.0, math.pi / 2)))
    messages.append(
        ("/object/estimate", 2.5, estimate(2.5, 3.0 + estimate_error, 1.0, 9e-4, 16e-4))
    )
    messages.append(
        ("/object/estimate", 5.0, estimate(5.0, 3.0 + estimate_error / 10, 1.0, 1e-4, 1e-4))
    )
    messages.append(
        ("/object/estimate", 8.2, estimate(8.2, 3.0, 1.0 + estimate_error / 100, 1e-6, 1e-6))
    )
    return write_bag(bag, messages)


def test_durations_boundaries_and_estimates_from_a_known_bag(tmp_path):
    trial = analyse_trial(read_trial(platform_trial(tmp_path / "bag", base_y_at_region_end=0.05)))
    assert trial["success"] and trial["violations"] == []
    assert trial["durations"] == pytest.approx(
        {
            "approach_region": 2.0,
            "approach_object": 3.0,
            "reach": 1.0,
            "guarded_move": 1.0,
            "comply": 0.5,
            "lift": 1.5,
        }
    )
    # approach_region ends at t=3: the last base sample before is world (3.05, -0.5).
    assert trial["boundaries"]["approach_region"]["base_in_box"] == pytest.approx(
        [-1.5, -0.05, 0.0]
    )
    assert trial["boundaries"]["lift"]["base_in_box"] == pytest.approx([-0.8, 0.0, 0.0])
    # Palm 10 cm short of the box in world x and y, 10 cm above its centre.
    assert trial["boundaries"]["reach"]["palms_in_box"]["left_palm"] == pytest.approx(
        [-0.1, 0.1, 0.1]
    )
    est = trial["estimate"]
    assert est["approach_region"]["in_box"] == pytest.approx([0.0, -0.1])
    assert est["approach_region"]["sigma"] == pytest.approx(0.05)
    assert est["approach_object"]["in_box"] == pytest.approx([0.0, -0.01])
    assert est["comply"]["in_box"] == pytest.approx([0.001, 0.0])
    base_path = trial["paths"]["base"]
    assert base_path[:, 0].tolist() == pytest.approx([1.0, 2.9, 4.0, 9.9])


def test_a_skipped_comply_takes_the_estimate_where_lift_begins(tmp_path):
    trial = analyse_trial(read_trial(platform_trial(tmp_path / "bag", with_comply=False)))
    assert "comply" not in trial["durations"]
    assert trial["estimate"]["comply"]["t"] == pytest.approx(8.5)
    assert trial["estimate"]["comply"]["in_box"] == pytest.approx([0.001, 0.0])


def test_re_entering_or_backing_up_is_a_refinement_violation(tmp_path):
    reentry = [
        ("approach_region", 1.0),
        ("approach_object", 2.0),
        ("approach_region", 3.0),
        ("approach_object", 4.0),
        ("succeeded", 5.0),
    ]
    backwards = [
        ("approach_region", 1.0),
        ("reach", 2.0),
        ("approach_object", 3.0),
        ("failed", 4.0),
    ]
    # Skipping forward is allowed; a state message repeated while it runs is not a re-entry.
    good = [
        ("approach_region", 1.0),
        ("approach_object", 2.0),
        ("approach_object", 2.5),
        ("lift", 3.0),
        ("succeeded", 4.0),
    ]
    found = {}
    for name, sequence in (("reentry", reentry), ("backwards", backwards), ("good", good)):
        bag = write_bag(tmp_path / name, [result(sequence[-1][1], True)] + states(sequence))
        found[name] = analyse_trial(read_trial(bag))["violations"]
    assert found["reentry"] == [
        "re-entered approach_region at t=3.00 s",
        "re-entered approach_object at t=4.00 s",
    ]
    assert found["backwards"] == ["went back from reach to approach_object at t=3.00 s"]
    assert found["good"] == []


def test_a_re_entered_stage_is_measured_where_the_trial_finally_left_it(tmp_path):
    """guarded_move -> execute_plan -> guarded_move -> execute_plan: the plan's boundary is its
    last end (the base has moved by then), not the first, 0.5 s after it began."""
    sequence = [
        ("approach_region", 1.0),
        ("guarded_move", 2.0),
        ("execute_plan", 3.0),
        ("guarded_move", 3.5),
        ("execute_plan", 4.0),
        ("succeeded", 6.0),
    ]
    messages = [result(6.0, True)] + states(sequence)
    for t, x in ((0.0, -2.0), (3.4, -1.0), (5.9, -0.5)):
        messages.append(("/sim/ground_truth/base", t, truth(t, x, 0.0)))
    messages.append(("/sim/ground_truth/box", 0.0, truth(0.0, 0.0, 0.0)))
    trial = analyse_trial(read_trial(write_bag(tmp_path / "bag", messages)))
    assert trial["violations"] == [
        "re-entered guarded_move at t=3.50 s",
        "re-entered execute_plan at t=4.00 s",
    ]
    assert trial["boundaries"]["execute_plan"]["t"] == pytest.approx(6.0)
    assert trial["boundaries"]["execute_plan"]["base_in_box"] == pytest.approx([-0.5, 0.0, 0.0])
    assert trial["boundaries"]["guarded_move"]["t"] == pytest.approx(4.0)
    assert trial["durations"]["execute_plan"] == pytest.approx(2.5)


def test_spread_over_trials_is_the_sample_standard_deviation(tmp_path):
    offsets = [0.0, 0.03, -0.02]
    trials = [
        analyse_trial(
            read_trial(
                platform_trial(
                    tmp_path / f"b{i}", base_y_at_region_end=dx, estimate_error=0.1 * (i + 1)
                )
            ),
            f"t{i}",
        )
        for i, dx in enumerate(offsets)
    ]
    agg = aggregate(trials)
    assert agg["success_rate"] == 1.0 and agg["trials"] == 3
    region = agg["base_pose_std"]["approach_region"]
    assert region["std_y"] == pytest.approx(statistics.stdev(offsets))
    assert region["std_x"] == pytest.approx(0.0, abs=1e-12)
    errors = [-0.1, -0.2, -0.3]  # box-frame y of the first estimate, per trial
    assert agg["estimate_std"]["approach_region"]["std_xy"] == pytest.approx(
        statistics.stdev(errors)
    )
    assert agg["estimate_std"]["approach_region"]["mean_sigma"] == pytest.approx(0.05)
    assert agg["estimate_spread_shrinks"] and agg["estimate_sigma_shrinks"]
    assert agg["base_spread_shrinks"]
    assert agg["durations"]["approach_object"]["mean"] == pytest.approx(3.0)


def index(folder: Path, records: list[TrialRecord]) -> Path:
    (folder / "trials.json").write_text(
        json.dumps(
            {
                "scenario": "platform",
                "workers": 2,
                "timeout": 300.0,
                "real_time_factor": None,
                "started": "2026-01-01 00:00:00",
                "wall_time": 120.0,
                "load_average": [2.0, 2.0, 2.0],
                "trials": [asdict(r) for r in records],
            }
        )
    )
    return folder


def failing_folder(tmp_path: Path) -> Path:
    """Three trials: a success, a failure the bag reports, and a timeout with no bag at all."""
    platform_trial(tmp_path / "seed_001" / "bag")
    write_bag(
        tmp_path / "seed_002" / "bag",
        [result(4.0, False, "no path", "approach_region")]
        + states([("approach_region", 1.0), ("failed", 4.0)]),
    )
    return index(
        tmp_path,
        [
            TrialRecord(1, 201, "succeeded", "", 0, 30.0, "seed_001", "seed_001/bag"),
            TrialRecord(
                2, 202, "failed", "approach_region: no path", 1, 20.0, "seed_002", "seed_002/bag"
            ),
            TrialRecord(3, 201, "timeout", "stopped by the runner", None, 420.0),
        ],
    )


def test_failed_and_missing_trials_count_as_failures_with_their_reasons(tmp_path):
    trials = analyse_index(failing_folder(tmp_path))
    agg = aggregate(trials)
    assert [t["success"] for t in trials] == [True, False, False]
    assert agg["successes"] == 1 and agg["success_rate"] == pytest.approx(1 / 3)
    assert agg["failures"] == [
        {"name": "seed 2", "outcome": "failed", "reason": "no path"},
        {"name": "seed 3", "outcome": "timeout", "reason": "stopped by the runner"},
    ]
    assert agg["failures_by_state"] == {"approach_region": 1, "timeout": 1}


def test_a_bag_ending_before_the_final_state_closes_the_last_stage_at_the_result(tmp_path):
    bag = write_bag(
        tmp_path / "bag", states([("approach_region", 1.0), ("lift", 2.5)]) + [result(4.0, True)]
    )
    trial = analyse_trial(read_trial(bag))
    assert trial["success"]
    assert trial["durations"] == pytest.approx({"approach_region": 1.5, "lift": 1.5})


def test_a_bag_without_a_result_is_a_failure_with_the_runners_reason(tmp_path):
    bag = write_bag(tmp_path / "seed_001" / "bag", states([("approach_region", 1.0)]))
    trial = analyse_trial(read_trial(bag))
    assert not trial["success"] and trial["outcome"] == "no result in bag"
    index(
        tmp_path,
        [TrialRecord(1, 201, "error", "start refused", 1, 9.0, "seed_001", "seed_001/bag")],
    )
    [listed] = analyse_index(tmp_path)
    assert (listed["outcome"], listed["reason"]) == (
        "error",
        "start refused (no result in the bag)",
    )


def test_the_same_bags_give_identical_numbers_twice(tmp_path):
    folder = failing_folder(tmp_path)
    first = json.dumps(numbers(analyse_index(folder)), sort_keys=True)
    second = json.dumps(numbers(analyse_index(folder)), sort_keys=True)
    assert first == second


def test_report_writes_tables_and_small_figures(tmp_path):
    report = write_report([failing_folder(tmp_path / "trials")], tmp_path / "results")
    text = report.read_text()
    assert (
        "| successes | refinement paper: 8 of 8, from about 2.25 m, random poses | 1 of 3 (33%)"
        in text
    )
    assert "seed 3: timeout: stopped by the runner" in text
    pngs = sorted(p.name for p in report.parent.glob("*.png"))
    assert {"fig5_paths_platform.png", "fig6_std_platform.png"} <= set(pngs)
    for png in pngs:
        assert f"]({png})" in text
        assert (report.parent / png).stat().st_size < 300_000


@pytest.mark.parametrize(
    "summary, code, timed_out, expected",
    [
        ({"result": {"success": True}}, 0, False, ("succeeded", "")),
        (
            {"result": {"success": False, "failure_state": "reach", "reason": "palms stuck"}},
            1,
            False,
            ("failed", "reach: palms stuck"),
        ),
        (
            {"error": "no trial result after 300 s"},
            1,
            False,
            ("timeout", "no trial result after 300 s"),
        ),
        (
            {"error": "node 'controller' exited with code 1"},
            1,
            False,
            ("error", "node 'controller' exited with code 1"),
        ),
        (None, -9, False, ("error", "no summary.json (bringup exit code -9)")),
        (
            None,
            None,
            True,
            ("timeout", "stopped by the runner: the bringup did not finish in time"),
        ),
    ],
)
def test_runner_classifies_each_way_a_trial_ends(summary, code, timed_out, expected):
    assert classify(summary, code, timed_out) == expected


def test_corner_box_path_during_plan_execution(tmp_path):
    """Box against a wall at x = 2.5 (box frame = world): it rises 5 cm while the plan runs."""
    sequence = [
        ("guarded_move", 1.0),
        ("plan_pickup", 2.0),
        ("execute_plan", 3.0),
        ("succeeded", 6.0),
    ]
    messages = [result(6.0, True, scenario="corner")] + states(sequence)
    for i, t in enumerate((0.0, 2.5, 4.0, 5.0, 5.9)):
        rise = [0.0, 0.0, 0.02, 0.04, 0.05][i]
        messages.append(("/sim/ground_truth/box", t, truth(t, 2.4 - rise / 5, 0.0, 0.06 + rise)))
        messages.append(("/sim/ground_truth/base", t, truth(t, 2.0, 0.0)))
        messages.append(("/sim/ground_truth/palm", t, truth(t, 2.3, 0.0, 0.05 + rise)))
    trial = analyse_trial(read_trial(write_bag(tmp_path / "bag", messages)), "corner 1")
    assert trial["scenario"] == "corner" and trial["success"] and trial["violations"] == []
    assert trial["boundaries"]["guarded_move"]["palms_in_box"]["palm"] == pytest.approx(
        [-0.1, 0.0, -0.01]
    )
    box = trial["paths"]["box"]
    during = box[(box[:, 0] >= 3.0) & (box[:, 0] <= 6.0)]
    assert during[:, 3].tolist() == pytest.approx([0.02, 0.04, 0.05])
    assert during[:, 1].tolist() == pytest.approx([-0.004, -0.008, -0.01])
    png = box_path_figure([trial], tmp_path / "box.png")
    assert png is not None and png.stat().st_size < 300_000


def sweep_folder(tmp_path: Path) -> Path:
    """A 2 x 2 sweep, two seeds per cell. Seed 2 of box_mass=2.0 fails in reach; every cell of
    floor_friction=0.3 loses seed 1 to a timeout without a bag. A success's estimate error at
    approach_region is 1 cm x (seed + 2 x mass index) (box-frame y = -error)."""
    sweep = {"box_mass": ["0.5", "2.0"], "floor_friction": ["0.3", "0.5"]}
    records = []
    for cell, (mass, friction) in enumerate(
        [(m, f) for m in sweep["box_mass"] for f in sweep["floor_friction"]]
    ):
        parameters = {"box_mass": mass, "floor_friction": friction}
        for seed in (1, 2):
            folder = f"cell_{cell:03d}/seed_{seed:03d}"
            record = TrialRecord(seed, 201, cell=cell, parameters=parameters, run_dir=folder)
            if friction == "0.3" and seed == 1:
                record.status, record.reason, record.run_dir = (
                    "timeout",
                    "stopped by the runner",
                    "",
                )
            elif mass == "2.0" and seed == 2:
                write_bag(
                    tmp_path / folder / "bag",
                    [result(4.0, False, "palms stuck", "reach")]
                    + states([("approach_region", 1.0), ("reach", 2.0), ("failed", 4.0)]),
                )
                record.status, record.bag = "failed", f"{folder}/bag"
            else:
                error = 0.01 * (seed + 2 * sweep["box_mass"].index(mass))
                platform_trial(tmp_path / folder / "bag", estimate_error=error)
                record.status, record.bag = "succeeded", f"{folder}/bag"
            records.append(record)
    (tmp_path / "trials.json").write_text(
        json.dumps(
            {
                "scenario": "platform",
                "workers": 2,
                "timeout": 300.0,
                "real_time_factor": None,
                "started": "2026-01-01 00:00:00",
                "wall_time": 120.0,
                "load_average": [2.0, 2.0, 2.0],
                "sweep": sweep,
                "trials": [asdict(r) for r in records],
            }
        )
    )
    return tmp_path


def test_a_sweep_is_mapped_per_cell_pair_and_value(tmp_path):
    folder = sweep_folder(tmp_path / "trials")
    trials = analyse_index(folder)
    assert trials[0]["name"] == "seed 1 (box_mass=0.5, floor_friction=0.3)"
    sweep = numbers(trials, json.loads((folder / "trials.json").read_text())["sweep"])["sweep"]
    cells = {tuple(c["parameters"].values()): c for c in sweep["cells"]}
    assert [(c["trials"], c["successes"], c["outcomes"]) for c in sweep["cells"]] == [
        (2, 1, {"timeout": 1}),
        (2, 2, {}),
        (2, 0, {"reach": 1, "timeout": 1}),
        (2, 1, {"reach": 1}),
    ]
    # Two successes in cell (0.5, 0.5): errors 1 and 2 cm; one success elsewhere: no spread.
    assert cells[("0.5", "0.5")]["estimate_std"]["approach_region"] == pytest.approx(
        statistics.stdev([0.01, 0.02])
    )
    assert cells[("0.5", "0.3")]["estimate_std"]["approach_region"] is None
    [grid] = sweep["maps"]
    assert (grid["x"], grid["y"]) == ("box_mass", "floor_friction")
    assert grid["successes"] == [[1, 0], [2, 1]] and grid["trials"] == [[2, 2], [2, 2]]
    # box_mass=0.5 pools both frictions: successes with errors 2 (seed 2, 0.3), 1 and 2 cm.
    assert sweep["by_value"]["box_mass"]["0.5"]["approach_region"] == pytest.approx(
        statistics.stdev([0.02, 0.01, 0.02])
    )
    assert sweep["by_value"]["box_mass"]["2.0"]["approach_region"] is None  # one success only
    assert sweep["by_value"]["floor_friction"]["0.5"]["approach_region"] == pytest.approx(
        statistics.stdev([0.01, 0.02, 0.03])
    )

    report = write_report([folder], tmp_path / "results")
    text = report.read_text()
    assert "### Robustness map: box_mass x floor_friction" in text
    assert "| box_mass=2.0, floor_friction=0.3 | 2 | 0 | reach 1, timeout 1 |" in text
    for png in ("robustness_platform.png", "outcomes_platform.png", "sweep_spread_platform.png"):
        assert f"]({png})" in text
        assert 0 < (report.parent / png).stat().st_size < 300_000


def test_a_one_parameter_sweep_maps_a_single_row(tmp_path):
    folder = sweep_folder(tmp_path)
    index = json.loads((folder / "trials.json").read_text())
    trials = [t for t in analyse_index(folder) if t["parameters"]["floor_friction"] == "0.5"]
    for t in trials:
        t["parameters"] = {"box_mass": t["parameters"]["box_mass"]}
    [grid] = numbers(trials, {"box_mass": index["sweep"]["box_mass"]})["sweep"]["maps"]
    assert grid["y"] is None and grid["successes"] == [[2, 1]] and grid["trials"] == [[2, 2]]
