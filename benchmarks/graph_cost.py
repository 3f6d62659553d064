"""What the node graph costs: CPU seconds per simulated second, per node, over one recorded trial.

For each scenario, one seeded trial runs through the bringup (every node and the recorder, as the
main job runs it) at `--real-time-factor` (default 0: as fast as the machine goes). This process
samples every child's CPU time from /proc and the sim time from /clock every 0.1 s wall, and the
graph (which node publishes and subscribes to which topic) once the trial runs. It prints per
node: CPU seconds per simulated second over the trial (from the trial's start to its result) and
over the whole run (start-up and shut-down included), the same for its main thread over the trial
(the simulator's stepping loop; a node's executor and callbacks, without the DDS threads) and
of its other threads by kind (Fast DDS's event, shared-memory and UDP threads; Python's own),
messages received and published per simulated second (from the bag's counts and the graph), the
trial's wall RTF, and the two bounds on it: one over the simulator's stepping thread's CPU per
sim s (physics and publishing run in that one thread: PyBullet and rclpy's publish both hold the
GIL) and two cores over the graph's.

In the same run it measures the anchor the simulator is compared with: a bare PyBullet scene of
similar size from pybullet_data (husky + two kuka_iiwa + a cube, a 360-ray scan at 10 Hz, 240 Hz
steps), and the project's physics core (sim_bridge.worlds with every sensor sampled at the node's
rates), both as CPU RTF (sim seconds per CPU second of the process) in a child process each, and
the ratio core / anchor.

    python benchmarks/graph_cost.py [--scenarios platform,corner] [--seed 3] [--real-time-factor 0]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path

from refining_policy.state_table import TABLES

CLK_TCK = os.sysconf("SC_CLK_TCK")
SAMPLE_PERIOD = 0.1  # s wall between /proc samples
NODE_NAME = re.compile(r"__node:=(\S+)")
TERMINAL = re.compile(r"\[bringup\] state: (\S+)")
# the trial runs while the policy is in a state of its scenario's table (docs/policy.md)
ACTIVE_STATES = {state.name for make in TABLES.values() for state in make().states}
ANCHOR_SECONDS = 20.0  # sim seconds of the anchor and the core


def children_of(pid: int) -> list[int]:
    """Every descendant of `pid` (from /proc/<pid>/task/*/children)."""
    out, todo = [], [pid]
    while todo:
        parent = todo.pop()
        for task in Path(f"/proc/{parent}/task").glob("*"):
            try:
                kids = [int(k) for k in (task / "children").read_text().split()]
            except OSError:
                continue
            out.extend(kids)
            todo.extend(kids)
    return out


def _stat_cpu(path: str) -> tuple[str, float] | None:
    """(name, user + system CPU) from a /proc stat file, None once it is gone."""
    try:
        text = Path(path).read_text()
    except OSError:
        return None
    name, fields = text[text.index("(") + 1 : text.rindex(")")], text.rsplit(")", 1)[1].split()
    return name, (int(fields[11]) + int(fields[12])) / CLK_TCK


def thread_group(name: str) -> str:
    """Fast DDS's threads by kind (dds.ev.0, dds.shm.7004 -> dds.ev, dds.shm); Python's own."""
    parts = name.split(".")
    return ".".join(parts[:2]) if parts[0] == "dds" and len(parts) > 1 else "other threads"


def cpu_by_thread(pid: int) -> dict[str, float] | None:
    """CPU of a process ("process", threads that ended included), of its main thread ("main":
    the simulator's stepping loop, a node's executor and callbacks) and of its other live
    threads by `thread_group`; None once it is gone."""
    total = _stat_cpu(f"/proc/{pid}/stat")
    if total is None:
        return None
    out = {"process": total[1], "main": 0.0}
    for task in Path(f"/proc/{pid}/task").glob("*"):
        stat = _stat_cpu(str(task / "stat"))
        if stat is not None:
            group = "main" if task.name == str(pid) else thread_group(stat[0])
            out[group] = out.get(group, 0.0) + stat[1]
    return out


def label_of(pid: int) -> str | None:
    try:
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return None
    text = " ".join(part.decode(errors="replace") for part in cmd)
    match = NODE_NAME.search(text)
    if match:
        return match.group(1)
    if "bag_record" in text:
        return "bag_recorder"
    return None


class SimClock:
    """The latest /clock value, taken (not spun) every sample from a subscription of a node
    no executor runs, so watching costs the graph next to nothing."""

    def __init__(self):
        import rclpy
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock

        rclpy.init()
        self.rclpy = rclpy
        self.node = rclpy.create_node(
            "_graph_cost", start_parameter_services=False, enable_rosout=False
        )
        self.sub = self.node.create_subscription(
            Clock,
            "/clock",
            lambda _m: None,
            QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT),
        )
        self.now = 0.0

    def sample(self) -> float:
        with self.sub.handle:
            taken = self.sub.handle.take_message(self.sub.msg_type, False)
        if taken is not None:
            clock = taken[0].clock
            self.now = clock.sec + clock.nanosec * 1e-9
        return self.now

    def endpoints(self) -> dict[str, dict[str, list[str]]]:
        """Per node name: topics it publishes and subscribes to (this process's node left out)."""
        out: dict[str, dict[str, list[str]]] = defaultdict(lambda: {"pub": [], "sub": []})

        def owner(name: str) -> str:  # a node's polled inputs are its hidden companion's
            return (
                name[1 : -len("_inputs")]
                if name.startswith("_") and name.endswith("_inputs")
                else name
            )

        for topic, _types in self.node.get_topic_names_and_types():
            for info in self.node.get_publishers_info_by_topic(topic):
                out[owner(info.node_name)]["pub"].append(topic)
            for info in self.node.get_subscriptions_info_by_topic(topic):
                if info.node_name != "_graph_cost":
                    out[owner(info.node_name)]["sub"].append(topic)
        return dict(out)

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def run_trial(
    scenario: str,
    seed: int,
    rtf: float,
    domain: int,
    output: Path,
    record: bool = True,
    params: tuple[str, ...] = (),
) -> dict:
    """One bringup trial with recording; CPU per node over the trial and the whole run."""
    bringup = [
        sys.executable,
        "-u",
        str(executable("palm_bringup", "bringup")),
        "--scenario",
        scenario,
        "--trial",
        "--seed",
        str(seed),
        "--real-time-factor",
        str(rtf),
        "--output",
        str(output),
        "--domain-id",
        str(domain),
    ] + ([] if record else ["--no-record"])
    for param in params:
        bringup += ["--param", param]
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    os.environ.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    clock = SimClock()
    proc = subprocess.Popen(
        bringup, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    marks: dict[str, tuple[float, dict[str, dict[str, float]], float]] = {}
    last: dict[str, dict[str, float]] = {}  # per node: cpu_by_thread
    lines: list[str] = []

    def read_output() -> None:
        for line in proc.stdout:
            lines.append(line)
            match = TERMINAL.search(line)
            if match:
                state = match.group(1)
                key = "start" if state in ACTIVE_STATES else ("end" if state != "idle" else None)
                if key and key not in marks:
                    marks[key] = (clock_now[0], dict(last), time.monotonic())

    clock_now = [0.0]
    reader = threading.Thread(target=read_output, daemon=True)
    reader.start()
    endpoints: dict = {}
    queried = 0.0  # monotonic time of the last endpoints query (at most one a second)
    labels: dict[int, str] = {}
    while proc.poll() is None:
        clock_now[0] = clock.sample()
        for pid in children_of(proc.pid):
            if pid not in labels:
                label = label_of(pid)
                if label is None:
                    continue
                labels[pid] = label
            cpu = cpu_by_thread(pid)
            if cpu is not None:
                last[labels[pid]] = cpu
        if (
            "start" in marks
            and not set(labels.values()) <= set(endpoints)  # until discovery shows every node
            and time.monotonic() - max(marks["start"][2], queried) > 1.0
        ):
            endpoints, queried = clock.endpoints(), time.monotonic()
        time.sleep(SAMPLE_PERIOD)
    reader.join(timeout=5.0)
    clock.close()
    summary_path = next(output.glob(f"{scenario}-*/summary.json"), None)
    summary = json.loads(summary_path.read_text()) if summary_path else {}
    if "start" not in marks or "end" not in marks or "result" not in summary:
        sys.stdout.write("".join(lines[-30:]))
        raise RuntimeError(f"{scenario}: the trial did not run to a result")
    (sim0, cpu0, wall0), (sim1, cpu1, wall1) = marks["start"], marks["end"]
    trial_sim = summary["result"]["duration"]
    counts = summary.get("bag_topics", {})
    whole_sim = clock_now[0]
    nodes = {}
    for name, total in last.items():
        ends = endpoints.get(name, {"pub": [], "sub": []})
        end, begin = cpu1.get(name, total), cpu0.get(name, {})
        per_thread = {
            group: (cpu - begin.get(group, 0.0)) / trial_sim
            for group, cpu in end.items()
            if group != "process"
        }
        nodes[name] = {
            "trial_cpu_per_sim_s": (end["process"] - begin.get("process", 0.0)) / trial_sim,
            "trial_main_thread_cpu_per_sim_s": per_thread.pop("main"),
            "trial_thread_cpu_per_sim_s": per_thread,
            "whole_cpu_per_sim_s": total["process"] / max(whole_sim, 1e-9),
            "received_per_sim_s": sum(counts.get(t, 0) for t in ends["sub"]) / max(whole_sim, 1e-9),
            "published_per_sim_s": sum(counts.get(t, 0) for t in ends["pub"])
            / max(whole_sim, 1e-9),
        }
    return {
        "scenario": scenario,
        "success": summary["result"].get("success"),
        "nodes": nodes,
        "trial_sim_s": trial_sim,
        "trial_wall_s": wall1 - wall0,
        "wall_rtf": (sim1 - sim0) / max(wall1 - wall0, 1e-9),
        "whole_sim_s": whole_sim,
        "bag_messages": sum(counts.values()) if isinstance(counts, dict) else None,
    }


def executable(package: str, name: str) -> Path:
    from ament_index_python.packages import get_package_prefix

    return Path(get_package_prefix(package)) / "lib" / package / name


ANCHOR = """
import math, time, numpy as np, pybullet as p, pybullet_data
p.connect(p.DIRECT); p.setAdditionalSearchPath(pybullet_data.getDataPath())
p.setGravity(0, 0, -9.81); p.setTimeStep(1 / 240)
p.loadURDF("plane.urdf")
husky = p.loadURDF("husky/husky.urdf", [0, 0, 0.2])
arms = [p.loadURDF("kuka_iiwa/model.urdf", [0.6, y, 0.0], useFixedBase=True) for y in (-0.5, 0.5)]
cube = p.loadURDF("cube_small.urdf", [1.0, 0, 0.1], globalScaling=3.0)
wheels = [j for j in range(p.getNumJoints(husky)) if b"wheel" in p.getJointInfo(husky, j)[1]]
angles = np.linspace(-math.pi, math.pi, 360, endpoint=False)
steps = int({seconds} * 240)
start = time.process_time()
next_command = 0.0
for i in range(steps):
    t = i / 240
    if t >= next_command:  # commands arrive at 100 Hz, as the controller's do
        next_command += 0.01
        for j in wheels:
            p.setJointMotorControl2(husky, j, p.VELOCITY_CONTROL, targetVelocity=2.0, force=50)
        for k, arm in enumerate(arms):
            p.setJointMotorControlArray(
                arm, list(range(7)), p.POSITION_CONTROL,
                targetPositions=[0.5 * math.sin(t + j + k) for j in range(7)])
    p.stepSimulation()
    if i % 24 == 0:
        pos, _ = p.getBasePositionAndOrientation(husky)
        origin = np.array(pos) + [0, 0, 0.3]
        ends = origin + 10.0 * np.column_stack([np.cos(angles), np.sin(angles), np.zeros(360)])
        p.rayTestBatch([origin.tolist()] * 360, ends.tolist())
print("\\nCPU_RTF", {seconds} / (time.process_time() - start))
"""

CORE = """
import sys, time
sys.path.insert(0, {bench!r})
from sim_rtf import step_with_sensors
from sim_bridge.physics import DT
from sim_bridge.worlds import make_world
world = make_world({scenario!r})
world.reset()
world.command_base(0.3, 0.2)
start = time.process_time()
step_with_sensors(world, int({seconds} / DT))
print("\\nCPU_RTF", {seconds} / (time.process_time() - start))
"""


def cpu_rtf(code: str) -> float:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.rsplit("CPU_RTF", 1)[1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", default="platform,corner")
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--real-time-factor", type=float, default=0.0)
    parser.add_argument(
        "--domain-id", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "0")) or 151
    )
    parser.add_argument(
        "--no-record", action="store_true", help="run the graph without the recorder"
    )
    parser.add_argument("--json", type=Path, help="also write the figures to this file")
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NODE:NAME:=VALUE",
        help="passed on to the bringup, e.g. sim:tf_rate:=0.0 (repeatable)",
    )
    args = parser.parse_args()
    load = os.getloadavg()
    print(f"load average at start: {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}", flush=True)
    anchor = cpu_rtf(ANCHOR.format(seconds=ANCHOR_SECONDS))
    print(
        f"bare PyBullet anchor (husky + 2 kuka_iiwa + cube, 360-ray scan at 10 Hz): "
        f"CPU RTF {anchor:.1f}x",
        flush=True,
    )
    report = {"anchor_cpu_rtf": anchor, "scenarios": {}}
    for scenario in args.scenarios.split(","):
        core = cpu_rtf(
            CORE.format(bench=str(Path(__file__).parent), scenario=scenario, seconds=ANCHOR_SECONDS)
        )
        with tempfile.TemporaryDirectory() as tmp:
            trial = run_trial(
                scenario,
                args.seed,
                args.real_time_factor,
                args.domain_id,
                Path(tmp),
                record=not args.no_record,
                params=tuple(args.param),
            )
        trial["core_cpu_rtf"] = core
        report["scenarios"][scenario] = trial
        print(
            f"\n{scenario}: trial {'succeeded' if trial['success'] else 'FAILED'}, "
            f"{trial['trial_sim_s']:.1f} s sim in {trial['trial_wall_s']:.1f} s wall: "
            f"wall RTF {trial['wall_rtf']:.2f}x; {trial['bag_messages']} messages recorded"
        )
        print(f"  simulator core CPU RTF {core:.1f}x = {core / anchor:.2f} of the anchor")
        print(
            f"  {'node':<16} {'CPU s/sim s':>11} {'(whole run)':>11} {'main thread':>11} "
            f"{'recv/sim s':>10} {'pub/sim s':>10}"
        )
        totals = [0.0, 0.0]
        for name, row in sorted(
            trial["nodes"].items(), key=lambda kv: -kv[1]["trial_cpu_per_sim_s"]
        ):
            totals[0] += row["trial_cpu_per_sim_s"]
            totals[1] += row["whole_cpu_per_sim_s"]
            print(
                f"  {name:<16} {row['trial_cpu_per_sim_s']:11.3f} "
                f"{row['whole_cpu_per_sim_s']:11.3f} "
                f"{row['trial_main_thread_cpu_per_sim_s']:11.3f} "
                f"{row['received_per_sim_s']:10.0f} {row['published_per_sim_s']:10.0f}"
            )
        print(f"  {'graph':<16} {totals[0]:11.3f} {totals[1]:11.3f}")
        print("  the other threads over the trial (CPU-s per sim s):")
        for name, row in sorted(trial["nodes"].items()):
            threads = sorted(row["trial_thread_cpu_per_sim_s"].items(), key=lambda kv: -kv[1])
            print(f"    {name:<16} " + ", ".join(f"{group} {cpu:.3f}" for group, cpu in threads))
        stepping = trial["nodes"].get("sim_bridge", {}).get("trial_main_thread_cpu_per_sim_s")
        if stepping:
            print(
                f"  bounds on one trial's wall RTF: {1.0 / stepping:.1f}x by the simulator's "
                f"stepping thread (physics and publishing, one thread: both hold the GIL), "
                f"{2.0 / totals[0]:.1f}x by the graph's CPU on 2 cores",
                flush=True,
            )
    load = os.getloadavg()
    print(f"\nload average at the end: {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}")
    if args.json:
        args.json.write_text(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
