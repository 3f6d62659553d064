"""Loss between the simulator and the bag: per topic, what was published vs what the bag holds.

    python benchmarks/trial_loss.py --seeds 1,2,3 [--scenario platform]   # full bringup trials
    python benchmarks/trial_loss.py --sim-only 20 --rtf 3,5               # sim + recorder only
    python benchmarks/trial_loss.py --bag RUN_DIR/bag [--sim-log RUN_DIR/logs/sim_bridge.log]

Inside the bag, loss is counted from the publishers' DDS sequence numbers (palm_bags.bag_loss):
a jump is a lost message, on every single-publisher topic whatever its rate. At the ends, the
simulator logs how many messages it published per topic when it stops (after waiting for the
recorder's acknowledgements), which gives the messages missed after the last recorded one; the
ones before the first recorded are those published before the recorder had subscribed (bringup
starts the trial only once it has). Also prints the recorder's CPU use and the load average.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from palm_common.process import NodeProcess, isolated_environment, wait_until
from palm_bags.bag_loss import parse_published, topic_losses
from palm_bags.bag_reader import BagReader


def sim_published(log: Path | None) -> dict[str, int]:
    """The per-topic counts the simulator logged at shutdown ({} if it did not)."""
    return parse_published(log.read_text(errors="replace")) if log and log.is_file() else {}


def bag_report(bag: Path, sim_log: Path | None = None) -> int:
    """Prints loss per topic; returns the messages lost after the recorder subscribed."""
    reader = BagReader(bag)
    summary = reader.summary()
    losses = topic_losses(reader.messages())
    published = sim_published(sim_log)
    span = max(1e-9, (summary.end_ns - summary.start_ns) * 1e-9)
    print(
        f"{bag}: {summary.message_count} messages over {span:.1f} s of bag time "
        f"({summary.message_count / span:.0f} /s), complete={summary.complete}"
    )
    print(f"  {'topic':<32} {'recorded':>8} {'/s':>6} {'before':>6} {'lost':>5} {'after':>5}  gaps")
    total = 0
    for name, loss in sorted(losses.items()):
        if not loss.checked:
            print(
                f"  {name:<32} {loss.received:8d} {loss.received / span:6.1f}   (several "
                "publishers: not checked)"
            )
            continue
        after = published[name] - loss.last if name in published else None
        total += loss.lost + (after or 0)
        gaps = ", ".join(f"{n}@{(t - summary.start_ns) * 1e-9:.1f}s" for t, n in loss.gaps[:4])
        print(
            f"  {name:<32} {loss.received:8d} {loss.received / span:6.1f} "
            f"{loss.before_subscribed:6d} {loss.lost:5d} {'?' if after is None else after:>5}  "
            f"{gaps}"
        )
    return total


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a live process."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def sim_only(folder: Path, scenario: str, rtf: float, sim_seconds: float) -> int:
    """Records the simulator alone for `sim_seconds` of sim time at `rtf`; returns messages lost."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    env = isolated_environment(int(os.environ["ROS_DOMAIN_ID"]))
    bag, log = folder / f"sim_{rtf:g}", folder / f"sim_{rtf:g}.log"
    recorder = NodeProcess(
        "palm_bags",
        "bag_record",
        arguments=["-o", str(bag), "--all", "--use-sim-time"],
        env=env,
        log_path=folder / f"rec_{rtf:g}.log",
    ).start()
    sim = NodeProcess(
        "sim_bridge",
        "sim_bridge",
        env=env,
        log_path=log,
        parameters={"scenario": scenario, "real_time_factor": rtf},
    )
    probe = rclpy.create_node("trial_loss_probe")
    now = [0.0]
    probe.create_subscription(
        Clock,
        "/clock",
        lambda m: now.__setitem__(0, m.clock.sec + 1e-9 * m.clock.nanosec),
        QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT),
    )
    try:
        sim.start()
        if not wait_until(lambda: rclpy.spin_once(probe, timeout_sec=0.05) or now[0] > 0.0, 60.0):
            raise RuntimeError("no /clock from the simulator")
        wall, sim0 = time.monotonic(), now[0]
        cpu0 = cpu_seconds(recorder.process.pid)
        wait_until(
            lambda: rclpy.spin_once(probe, timeout_sec=0.05) or now[0] >= sim0 + sim_seconds,
            sim_seconds * 20 + 60.0,
        )
        cpu = cpu_seconds(recorder.process.pid) - cpu0
        wall = time.monotonic() - wall
        achieved = (now[0] - sim0) / wall
    finally:
        probe.destroy_node()
        sim.stop(20)
        recorder.stop(30)
    recorded = BagReader(bag).summary().message_count
    print(
        f"{scenario} at real_time_factor {rtf:g} (achieved {achieved:.1f}) for {wall:.1f} s wall, "
        f"load average {os.getloadavg()[0]:.1f}, recorder CPU {100 * cpu / wall:.0f} % "
        f"(~{1e6 * cpu / recorded:.0f} us per recorded message)"
    )
    return bag_report(bag, log)


def trial(folder: Path, scenario: str, seed: int, extra: list[str]) -> int:
    """Runs one bringup trial and reports its bag; returns the messages lost."""
    out = folder / f"seed_{seed}"
    start = time.monotonic()
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "palm_bringup.bringup",
            "--trial",
            "--scenario",
            scenario,
            "--seed",
            str(seed),
            "--output",
            str(out),
            *extra,
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    run_dir = next(out.glob(f"{scenario}-*"), None)
    result = re.search(r"success\W+(\w+)", run.stdout)
    print(
        f"seed {seed}: exit {run.returncode}, {time.monotonic() - start:.0f} s wall, load average "
        f"{os.getloadavg()[0]:.1f}, success {result.group(1) if result else '?'}"
    )
    if run_dir is None or not (run_dir / "bag").exists():
        print(run.stdout[-2000:], run.stderr[-2000:])
        return -1
    return bag_report(run_dir / "bag", run_dir / "logs" / "sim_bridge.log")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="platform")
    parser.add_argument("--seeds", help="comma-separated trial seeds (bringup --trial)")
    parser.add_argument(
        "--bringup-args", default="", help="extra bringup arguments, e.g. '--real-time-factor 5'"
    )
    parser.add_argument("--sim-only", type=float, metavar="SIM_SECONDS")
    parser.add_argument("--rtf", default="3", help="real-time factors for --sim-only")
    parser.add_argument("--bag", type=Path)
    parser.add_argument("--sim-log", type=Path)
    parser.add_argument("--keep", type=Path, help="keep runs in this folder")
    args = parser.parse_args()
    if args.bag:
        bag_report(args.bag, args.sim_log)
        return
    with tempfile.TemporaryDirectory() as tmp:
        folder = (args.keep / time.strftime("%Y%m%d-%H%M%S")) if args.keep else Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        totals = []
        if args.sim_only:
            import rclpy

            os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 200))
            os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
            rclpy.init()
            for rtf in (float(r) for r in args.rtf.split(",")):
                totals.append(sim_only(folder, args.scenario, rtf, args.sim_only))
        for seed in (int(s) for s in (args.seeds or "").split(",") if s):
            totals.append(trial(folder, args.scenario, seed, args.bringup_args.split()))
        print(f"lost after subscription, per run: {totals}")


if __name__ == "__main__":
    main()
