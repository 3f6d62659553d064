"""The bringup starts a scenario's nodes, stops them all on Ctrl-C, and fails loudly when one
dies."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest

from palm_common.process import executable_path, isolated_environment, wait_until

pytestmark = pytest.mark.ros


class Bringup:
    """The bringup as a child process, with its output collected line by line."""

    def __init__(self, args: list[str], output: Path):
        self.lines: list[str] = []
        env = isolated_environment(int(os.environ["ROS_DOMAIN_ID"]))
        self.process = subprocess.Popen(
            [str(executable_path("palm_bringup", "bringup")), "--output", str(output), *args],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
        )
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.process.stdout:
            self.lines.append(line.rstrip())

    @property
    def text(self) -> str:
        return "\n".join(self.lines)

    def child_pids(self) -> dict[str, int]:
        return {m[1]: int(m[2]) for m in re.finditer(r"started (\S+) \(pid (\d+)\)", self.text)}

    def wait_for(self, pattern: str, timeout: float) -> bool:
        return (
            wait_until(
                lambda: (
                    re.search(pattern, self.text) is not None or self.process.poll() is not None
                ),
                timeout,
            )
            and re.search(pattern, self.text) is not None
        )

    def finish(self, timeout: float = 60.0) -> int:
        """The bringup's exit code; past `timeout`, a failure with its output and where each of
        its threads was (its SIGUSR1 traceback dump)."""
        try:
            return self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            self.process.send_signal(signal.SIGUSR1)
            time.sleep(2.0)
            raise AssertionError(
                f"the bringup did not exit within {timeout:.0f} s:\n{self.text}"
            ) from None
        finally:
            if self.process.poll() is None:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait(5)
            self._reader.join(5)


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie counts as gone: it has exited and only waits for its parent.
    stat = Path(f"/proc/{pid}/stat")
    return stat.exists() and stat.read_text().split()[2] != "Z"


def test_ctrl_c_stops_every_child_and_closes_the_bag(tmp_path):
    bringup = Bringup(
        ["--scenario", "platform", "--nodes", "sim", "--real-time-factor", "1"], tmp_path
    )
    try:
        assert bringup.wait_for(r"scenario 'platform' is up", 90), bringup.text
        pids = bringup.child_pids()
        assert set(pids) == {"bag_recorder", "sim_bridge"}, bringup.text
        bringup.process.send_signal(signal.SIGINT)
        assert bringup.finish() == 130, bringup.text
    finally:
        bringup.finish()
    assert all(not alive(pid) for pid in pids.values()), bringup.text
    (run_dir,) = tmp_path.iterdir()
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["error"] == "interrupted by SIGINT"
    bag = Path(summary["bag"])
    assert (bag / "metadata.yaml").is_file(), sorted(p.name for p in bag.iterdir())
    info = subprocess.run(
        [str(executable_path("palm_bags", "bag_info")), str(bag)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert info.returncode == 0, info.stderr
    assert "/joint_states" in info.stdout and "/clock" in info.stdout


@pytest.mark.parametrize(
    "victim", ["sim_bridge", "controller", "palm_planner", "refining_policy", "bag_recorder"]
)
def test_a_killed_node_stops_the_others_and_is_named(tmp_path, victim):
    """SIGKILL of any node of the full corner graph (issue 17): the bringup stops every other
    child, exits non-zero naming the node, and the bag is closed complete (by the recorder, or
    reindexed when the recorder was the one killed). How fast is benchmarks/kill_stop.py's."""
    bringup = Bringup(["--scenario", "corner"], tmp_path)
    try:
        # the previous case's killed node stays on the domain for its 20 s DDS lease
        assert bringup.wait_for(r"scenario 'corner' is up", 180), bringup.text
        pids = bringup.child_pids()
        assert set(pids) == {
            "sim_bridge",
            "controller",
            "palm_planner",
            "refining_policy",
            "bag_recorder",
        }, bringup.text
        # the graph runs a moment first: killed at once, the simulator had not stepped after its
        # resume, and its bag held no /clock (a CI run)
        time.sleep(1.0)
        os.kill(pids[victim], signal.SIGKILL)
        code = bringup.finish(60)
    finally:
        bringup.finish()
    assert code != 0, bringup.text
    assert f"node '{victim}' was killed by SIGKILL" in bringup.text
    left = [name for name, pid in pids.items() if alive(pid)]
    assert not left, f"left running: {left}"
    (run_dir,) = tmp_path.iterdir()
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["error"] == f"node '{victim}' was killed by SIGKILL"
    assert summary["bag_reindexed"] == (victim == "bag_recorder")
    assert (Path(summary["bag"]) / "metadata.yaml").is_file()
    assert isinstance(summary["bag_topics"], dict), summary["bag_topics"]  # not "unreadable: ..."
    if victim != "bag_recorder":  # a killed recorder's bag keeps only its closed chunks
        assert summary["bag_topics"]["/clock"] > 0, summary["bag_topics"]


def test_unknown_node_subset_is_refused(tmp_path):
    bringup = Bringup(["--scenario", "platform", "--nodes", "sim,planner"], tmp_path)
    assert bringup.finish(30) == 2
    assert "unknown node(s) ['planner']" in bringup.text


def test_a_domain_where_another_graph_runs_is_refused(tmp_path):
    import rclpy

    context = rclpy.Context()  # its own: other tests of this process may hold the default one
    context.init()
    squatter = rclpy.create_node("other_graph_node", context=context)
    seen: set[str] = set()  # every node the squatter's graph ever showed
    try:
        bringup = Bringup(
            ["--scenario", "platform", "--nodes", "sim", "--domain-wait", "2"], tmp_path
        )
        deadline = time.monotonic() + 60.0
        while bringup.process.poll() is None and time.monotonic() < deadline:
            seen.update(name for name, _ in squatter.get_node_names_and_namespaces())
            time.sleep(0.05)
        code = bringup.finish(60)
        pids = bringup.child_pids()
    finally:
        squatter.destroy_node()
        context.try_shutdown()
    assert code == 1, bringup.text
    assert "is in use by ['/other_graph_node']" in bringup.text
    # The children imported while the domain was checked, but none joined it, and none is left.
    assert "sim_bridge" in pids and not any(alive(pid) for pid in pids.values()), bringup.text
    assert seen <= {"other_graph_node", "bringup"}, f"a node joined a busy domain: {seen}"


def test_a_hidden_node_such_as_the_ros2_daemon_is_not_another_graph(tmp_path):
    """Any `ros2` command starts the daemon (`_ros2cli_daemon_<domain>_<id>`, hidden as every
    tool node is): the bringup starts next to it; a real node still makes it refuse (above)."""
    import rclpy

    from palm_bringup.bringup import is_hidden

    domain = os.environ["ROS_DOMAIN_ID"]
    assert is_hidden(f"_ros2cli_daemon_{domain}_0a1b2c3d", "/") and is_hidden("echo", "/_tools")
    assert not is_hidden("sim_bridge", "/") and not is_hidden("other_graph_node", "/")
    context = rclpy.Context()
    context.init()
    daemon = rclpy.create_node(f"_ros2cli_daemon_{domain}_0a1b2c3d", context=context)
    try:
        bringup = Bringup(
            [
                "--scenario",
                "platform",
                "--nodes",
                "sim",
                "--no-record",
                "--domain-wait",
                "2",
                "--real-time-factor",
                "1",
                "--duration",
                "1",
            ],
            tmp_path,
        )
        code = bringup.finish(120)
    finally:
        daemon.destroy_node()
        context.try_shutdown()
    assert code == 0, bringup.text
    assert "started sim_bridge" in bringup.text and "in use" not in bringup.text


def test_seeds_run_one_after_the_other_in_one_graph_each_with_its_own_bag(tmp_path):
    """`--seeds 4,5`: one graph, the simulator reset between the trials, a bag per trial that
    holds its trial only, from the seed's start pose on."""
    from palm_bags.bag_reader import BagReader
    from palm_bringup.analysis import read_trial

    bringup = Bringup(["--scenario", "corner", "--seeds", "4,5"], tmp_path)
    try:
        code = bringup.finish(420)
    finally:
        bringup.finish()
    (run_dir,) = tmp_path.iterdir()
    summary = json.loads((run_dir / "summary.json").read_text())
    trials = summary["trials"]
    assert [t["seed"] for t in trials] == [4, 5], bringup.text
    assert code == (0 if all(t["result"]["success"] for t in trials) else 1), bringup.text
    started = re.findall(r"started (\S+) \(pid", bringup.text)
    assert sorted(started) == sorted(set(started)), started  # one graph: each node once
    reset = re.search(
        r"next trial: trial seed 5 from t \S+ s: robot at x (\S+) y (\S+)", bringup.text
    )
    assert reset, bringup.text
    first, second = (read_trial(t["bag"]) for t in trials)
    for trial, data in zip(trials, (first, second)):
        assert json.loads((Path(trial["run_dir"]) / "summary.json").read_text()) == trial
        assert data.result == trial["result"] and not trial["bag_reindexed"]
        assert trial["cpu_time"] > 0.0
    # the second bag begins after the first ends, with the robot at seed 5's start, and holds
    # none of the first trial's (latched) states, but the latched robot description
    assert second.poses["base"].t[0] > first.poses["base"].t[-1]
    assert min(t for _, t in second.states) >= second.poses["base"].t[0]
    assert all(
        BagReader(t["bag"]).summary().topics["/robot_description"].message_count == 1
        for t in trials
    )
    assert second.poses["base"].values[0][:2] == pytest.approx(
        [float(reset[1]), float(reset[2])], abs=0.005
    )
