"""The trial runner with real bringup trials over DDS, read back by the analysis (slow: minutes)."""

import json

import pytest

from palm_bringup.analysis import analyse_index
from palm_bringup.trials import TrialRunner, parse_args

pytestmark = pytest.mark.slow


def run(tmp_path, *options: str) -> dict:
    TrialRunner(parse_args(["--scenario", "platform", "--output", str(tmp_path), *options])).run()
    return json.loads((tmp_path / "trials.json").read_text())


def test_trials_that_run_out_of_time_are_recorded_and_the_run_goes_on(tmp_path):
    index = run(tmp_path, "--trials", "2", "--workers", "2", "--first-seed", "5", "--timeout", "3")
    records = index["trials"]
    assert [r["seed"] for r in records] == [5, 6]
    assert len({r["domain_id"] for r in records}) == 2
    # Each ends in time (or, on a loaded machine, may be refused at its start): never a success,
    # always with the reason, and both were run.
    assert all(r["status"] in ("timeout", "error") and r["reason"] for r in records), records
    assert all(
        "no trial result after 3 s" in r["reason"] for r in records if r["status"] == "timeout"
    )
    analysed = analyse_index(tmp_path)
    assert [t["success"] for t in analysed] == [False, False]


def test_a_full_trial_is_analysed_from_its_bag_like_the_policy_reported_it(tmp_path):
    index = run(tmp_path, "--trials", "1", "--workers", "1", "--first-seed", "3")
    record = index["trials"][0]
    assert record["bag"], record
    summary = json.loads((tmp_path / record["run_dir"] / "summary.json").read_text())
    [trial] = analyse_index(tmp_path)
    assert trial["success"] == summary["result"]["success"] == (record["status"] == "succeeded")
    # The policy times its stages on its own clock; the bag's state messages must agree.
    reported = summary["result"]["durations"]
    assert set(trial["durations"]) == set(reported)
    for stage, seconds in reported.items():
        assert trial["durations"][stage] == pytest.approx(seconds, abs=0.5)
    assert trial["violations"] == []
