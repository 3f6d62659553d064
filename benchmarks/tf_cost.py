"""What /tf costs the simulator: its CPU seconds per simulated second with /tf on and off.

The simulator alone (no controller or policy, whose trials vary) runs as fast as it can
(real_time_factor 0) with the recorder subscribed to everything, as in a recorded trial, for
`--seconds` of wall time per setting after a warm-up; the simulator's and the recorder's CPU
come from /proc, the sim time from /clock. Settings alternate (`--repeats` times) so a change in
the machine's load hits both alike.

    python benchmarks/tf_cost.py [--scenario platform] [--seconds 20] [--repeats 2] [--rates 20,0]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import rclpy
from rosgraph_msgs.msg import Clock

from palm_common.process import NodeProcess, isolated_environment, wait_until

CLK_TCK = os.sysconf("SC_CLK_TCK")
WARM_UP = 5.0  # s wall before the first sample: start-up is not the steady cost


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def measure(
    scenario: str, tf_rate: float, seconds: float, domain: int, tmp: Path
) -> tuple[float, float]:
    """(simulator, recorder) CPU s per sim s at this tf_rate."""
    env = isolated_environment(domain)
    recorder = NodeProcess(
        "palm_bags",
        "bag_record",
        arguments=["-o", str(tmp / f"bag_{tf_rate}_{time.time_ns()}"), "--all", "--use-sim-time"],
        env=env,
        log_path=tmp / "recorder.log",
    ).start()
    sim = NodeProcess(
        "sim_bridge",
        "sim_bridge",
        parameters={"scenario": scenario, "real_time_factor": 0.0, "tf_rate": tf_rate},
        env=env,
        log_path=tmp / "sim.log",
    ).start()
    node = rclpy.create_node("tf_cost_clock")
    now = [0.0]
    node.create_subscription(
        Clock, "/clock", lambda m: now.__setitem__(0, m.clock.sec + 1e-9 * m.clock.nanosec), 10
    )
    try:
        assert wait_until(lambda: rclpy.spin_once(node, timeout_sec=0.05) or now[0] > 0.0, 60.0), (
            "no /clock"
        )
        end = time.monotonic() + WARM_UP
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        t0, s0, r0 = now[0], cpu_seconds(sim.process.pid), cpu_seconds(recorder.process.pid)
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        sim_s = now[0] - t0
        return (
            (cpu_seconds(sim.process.pid) - s0) / sim_s,
            (cpu_seconds(recorder.process.pid) - r0) / sim_s,
        )
    finally:
        node.destroy_node()
        sim.stop()
        recorder.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="platform")
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--rates", default="20,0", help="tf_rate values [Hz sim] to compare")
    parser.add_argument(
        "--domain-id", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "0")) or 152
    )
    args = parser.parse_args()
    os.environ.update(ROS_DOMAIN_ID=str(args.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    rclpy.init()
    print(f"load average at start: {' '.join(f'{v:.1f}' for v in os.getloadavg())}", flush=True)
    results: dict[float, list[tuple[float, float]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeats):
            for rate in (float(r) for r in args.rates.split(",")):
                results.setdefault(rate, []).append(
                    measure(args.scenario, rate, args.seconds, args.domain_id, Path(tmp))
                )
                sim_cost, rec_cost = results[rate][-1]
                print(
                    f"tf_rate {rate:5.1f} Hz: simulator {sim_cost:.4f}, recorder {rec_cost:.4f} "
                    "CPU s / sim s",
                    flush=True,
                )
    for rate, runs in results.items():
        sims, recs = [r[0] for r in runs], [r[1] for r in runs]
        print(
            f"{args.scenario} tf_rate {rate:g}: simulator mean {sum(sims) / len(sims):.4f} (runs "
            f"{', '.join(f'{v:.4f}' for v in sims)}), recorder mean {sum(recs) / len(recs):.4f}"
        )
    print(f"load average at the end: {' '.join(f'{v:.1f}' for v in os.getloadavg())}")
    rclpy.shutdown()


if __name__ == "__main__":
    main()
