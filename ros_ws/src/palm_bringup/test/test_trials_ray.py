"""The trial runner on Ray: sweeps, per-host domain ids, retries of lost workers only.

The cluster test runs a cheap stand-in trial (it records where it ran and which domain it held);
the local test runs real bringup trials, so the whole path (Ray task, domain lease, `--param`
into the simulator, bag in the output folder) is covered once.
"""

import fcntl
import json
import os
import sys
import time
from pathlib import Path

# Both tests' Ray instances serve on the loopback, whichever runs first (set before Ray loads).
os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
os.environ["RAY_USAGE_STATS_ENABLED"] = "0"

import pytest  # noqa: E402
import ray  # noqa: E402
from ray.cluster_utils import Cluster  # noqa: E402

from palm_bringup.analysis import read_trial  # noqa: E402
from palm_bringup.bringup import load_graph, parameter_overrides  # noqa: E402
from palm_bringup.trials import (  # noqa: E402
    LOCK_DIR,
    Batch,
    DomainLease,
    TrialRecord,
    TrialRunner,
    param_arguments,
    parse_args,
    parse_sweep,
    sweep_cells,
)

# Stand-in trials are pickled by value: Ray's workers cannot import this test module by name.
ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])


def stand_in(batch: Batch, lease: DomainLease, folder: Path, records: list[TrialRecord]) -> None:
    """Seed 1's first attempt kills its worker; seed 2 fails; seed 3 raises; others succeed
    (one trial per batch)."""
    ((spec, record),) = zip(batch.specs, records)
    if spec.seed == 1 and record.attempts == 1:
        os._exit(1)
    if spec.seed == 3:
        raise RuntimeError("a broken trial function")
    # The lease is exclusive on this host: a second lock on the same id must be refused.
    fd = os.open(LOCK_DIR / f"domain_{lease.domain_id:03d}.lock", os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        record.reason = "domain lock was not exclusive"
    except BlockingIOError:
        pass
    finally:
        os.close(fd)
    time.sleep(1.5)
    record.status = "failed" if spec.seed == 2 else "succeeded"


@pytest.fixture
def cluster():
    """Two Ray nodes of 2 CPUs on this machine."""
    nodes = Cluster(
        initialize_head=True, head_node_args={"num_cpus": 2, "include_dashboard": False}
    )
    nodes.add_node(num_cpus=2)
    nodes.wait_for_nodes()
    yield nodes
    ray.shutdown()
    nodes.shutdown()


def overlapping(a: dict, b: dict) -> bool:
    return (
        a["started"] < b["started"] + b["wall_time"]
        and b["started"] < a["started"] + a["wall_time"]
    )


def test_cluster_trials_spread_over_both_nodes_with_domains_unique_per_host(cluster, tmp_path):
    args = parse_args(
        [
            "--address",
            cluster.address,
            "--trials",
            "10",
            "--domains",
            "221-224",
            "--trials-per-graph",
            "1",
            "--output",
            str(tmp_path),
        ]
    )
    TrialRunner(args, trial=stand_in).run()
    index = json.loads((tmp_path / "trials.json").read_text())
    records = {r["seed"]: r for r in index["trials"]}
    assert index["ray"]["nodes"] == 2 and index["workers"] == 4
    ran = [r for r in records.values() if r["seed"] != 3]
    assert len({r["node"] for r in ran}) == 2, [r["node"] for r in ran]
    assert all(221 <= r["domain_id"] <= 224 and r["reason"] == "" for r in ran if r["seed"] != 2), (
        ran
    )
    # Trials running at the same time on the same host never share a domain id.
    for a in ran:
        for b in ran:
            if a is not b and a["host"] == b["host"] and overlapping(a, b):
                assert a["domain_id"] != b["domain_id"], (a, b)
    assert max(sum(overlapping(a, b) for b in ran) for a in ran) >= 3  # they did overlap
    # The lost worker's trial ran again; the failed and the broken trial ran once only.
    assert (records[1]["status"], records[1]["attempts"]) == ("succeeded", 2)
    assert (tmp_path / "seed_001" / "retry_2" / "attempt.json").is_file()
    assert (records[2]["status"], records[2]["attempts"]) == ("failed", 1)
    assert records[3]["status"] == "error" and "a broken trial function" in records[3]["reason"]
    assert not list((tmp_path / "seed_003").glob("retry_*"))
    assert all(records[s]["status"] == "succeeded" for s in range(4, 11))


def test_sweep_cells_and_their_bringup_options():
    sweep = parse_sweep(["box_mass=0.5,1", "policy:reach_timeout=20.0,40.0"], "platform")
    # World parameters are typed from the simulator's table: 1 becomes 1.0 (ROS needs a float).
    assert sweep == {"box_mass": ["0.5", "1.0"], "policy:reach_timeout": ["20.0", "40.0"]}
    cells = sweep_cells(sweep)
    assert cells[1] == {"box_mass": "0.5", "policy:reach_timeout": "40.0"} and len(cells) == 4
    assert param_arguments(cells[1]) == [
        "--param",
        "sim:box_mass:=0.5",
        "--param",
        "policy:reach_timeout:=40.0",
    ]
    assert sweep_cells({}) == [{}]
    for bad, why in (
        ("box_mass=9.0", "above the maximum"),
        ("box_mas=1.0", "neither"),
        ("planner:x=1", "no node 'planner'"),
        ("seed=1,2", "seeds come from"),
        ("obstacle_count=2.5", "invalid literal"),
    ):
        with pytest.raises(ValueError, match=why):
            parse_sweep([bad], "platform")
    specs = load_graph("platform")
    assert parameter_overrides(
        ["sim:box_mass:=0.5", "refining_policy:reach_timeout:=20.0"], specs
    ) == {"sim": {"box_mass": "0.5"}, "policy": {"reach_timeout": "20.0"}}
    for bad in ("sim:box_mass=0.5", "nowhere:x:=1"):
        with pytest.raises(ValueError, match="--param"):
            parameter_overrides([bad], specs)


@pytest.mark.ros
def test_local_ray_runs_a_two_cell_sweep_of_real_trials(tmp_path):
    """2 CPUs, one seed in each of two box heights; each bag shows its cell's box.

    Each trial reserves both CPUs, so they run one after the other (a shared 2-core CI machine).
    """
    args = parse_args(
        [
            "--scenario",
            "platform",
            "--trials",
            "1",
            "--first-seed",
            "4",
            "--sweep",
            "box_size_z=0.25,0.3",
            "--workers",
            "1",
            "--cpus-per-trial",
            "2",
            "--timeout",
            "20",
            "--output",
            str(tmp_path),
        ]
    )
    try:
        TrialRunner(args).run()
    finally:
        ray.shutdown()
    index = json.loads((tmp_path / "trials.json").read_text())
    assert index["ray"]["address"] == "local" and index["ray"]["node_ips"] == ["127.0.0.1"]
    assert index["sweep"] == {"box_size_z": ["0.25", "0.3"]} and index["workers"] == 1
    records = index["trials"]
    assert [(r["cell"], r["parameters"]) for r in records] == [
        (0, {"box_size_z": "0.25"}),
        (1, {"box_size_z": "0.3"}),
    ]
    for record in records:
        assert 201 <= record["domain_id"] <= 232
        assert record["status"] in ("succeeded", "failed", "timeout"), record
        assert record["bag"].startswith(f"cell_{record['cell']:03d}/seed_004/"), record
        assert record["cpu_time"] > 1.0 and record["attempts"] == 1
        box = read_trial(tmp_path / record["bag"]).poses["box"]
        # The box stands on the 0.75 m platform: its centre is half its (swept) height above it.
        height = float(record["parameters"]["box_size_z"])
        assert box.values[0][2] == pytest.approx(0.75 + height / 2, abs=0.005)


class FakeBringup:
    """Stands in for the bringup child of `bringup_batch`: it ends the first seed it is given
    with success and the second with a dead node, and never begins the others (as a bringup
    whose node died in its second trial)."""

    calls: list[list[int]] = []

    def __init__(self, arguments: list[str], **_kwargs):
        self.arguments = arguments

    def start(self) -> "FakeBringup":
        option = lambda name: self.arguments[self.arguments.index(name) + 1]  # noqa: E731
        seeds = [int(s) for s in option("--seeds").split(",")]
        FakeBringup.calls.append(seeds)
        run_dir = Path(option("--output")) / "platform-20261217-120000"
        trials = []
        for number, seed in enumerate(seeds[:2]):
            folder = run_dir / f"seed_{seed:03d}"
            folder.mkdir(parents=True)
            trial = {"seed": seed, "run_dir": str(folder), "cpu_time": 10.0}
            if number == 0:
                trial |= {"result": {"success": True}, "achieved_rtf": 7.5}
            else:
                trial["error"] = "node 'controller' was killed by SIGKILL"
            (folder / "summary.json").write_text(json.dumps(trial))
            trials.append(trial)
        (run_dir / "summary.json").write_text(json.dumps({"trials": trials}))
        return self

    def poll(self) -> int:
        return 1

    def stop(self, timeout: float) -> int:
        return 1


def test_a_batch_runs_the_seeds_a_dead_graph_left_in_a_new_one(tmp_path, monkeypatch):
    from palm_bringup import trials

    monkeypatch.setattr(trials, "BringupProcess", FakeBringup)
    FakeBringup.calls = []
    args = parse_args(["--trials", "5", "--first-seed", "10", "--output", str(tmp_path)])
    args.trials_per_graph = 5
    runner = TrialRunner(args)
    (batch,) = runner.batches
    assert batch.folder == "seeds_010-014" and batch.seeds == [10, 11, 12, 13, 14]
    records = trials.run_on_host(batch, domains=range(225, 229))
    assert FakeBringup.calls == [[10, 11, 12, 13, 14], [12, 13, 14], [14]]
    assert [r.status for r in records] == ["succeeded", "error", "succeeded", "error", "succeeded"]
    assert "killed by SIGKILL" in records[1].reason
    assert records[2].run_dir == "seeds_010-014/rest_1/platform-20261217-120000/seed_012"
    assert all(r.attempts == 1 and 225 <= r.domain_id <= 228 for r in records)


def test_batches_are_one_per_worker_and_cell_and_never_mix_cells(tmp_path):
    args = parse_args(
        [
            "--trials",
            "20",
            "--workers",
            "2",
            "--sweep",
            "box_mass=0.5,1.0",
            "--output",
            str(tmp_path),
        ]
    )
    runner = TrialRunner(args)
    assert [len(b.specs) for b in runner.batches] == [10] * 4
    assert all(len({s.cell for s in b.specs}) == 1 for b in runner.batches)
    assert runner.batches[2].folder == "cell_001/seeds_001-010"
    assert [runner.records[i].seed for i in runner.batch_records[3]] == list(range(11, 21))
    args.trials_per_graph = 3  # the last batch of a cell takes the rest
    assert [len(b.specs) for b in TrialRunner(args).batches] == [3, 3, 3, 3, 3, 3, 2] * 2


def test_a_local_ray_that_will_not_start_is_tried_again_then_one_clear_error(monkeypatch):
    from palm_bringup import trials

    calls = []

    def timed_out(**_kwargs):
        calls.append(1)
        raise Exception("The current node timed out during startup.")

    monkeypatch.setattr(ray, "init", timed_out)
    monkeypatch.setattr(ray, "shutdown", lambda: None)
    with pytest.raises(trials.RayStartError, match="did not start in 3 attempts at load average"):
        trials.start_ray(None, 2, dashboard=False)
    assert len(calls) == trials.LOCAL_RAY_ATTEMPTS
