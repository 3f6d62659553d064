"""What a node's polled readers hold right after its process stalls: one stream can lag the others.

The simulator runs alone (platform, the 8x default). A probe process polls the refining policy's
readers of its streams (the same topics, depths and QoS: /odom 50, /tf 1, /scan 1,
/object/detection 10, each palm wrench 20, best effort) every 50 ms, as the policy does at each
cycle, and keeps the newest stamp of each. This process stops the probe (SIGSTOP) for each
duration in turn, as a starved machine does to a process, and resumes it (SIGCONT). For the first
take rounds after each resume it prints how far each stream's newest stamp lags the newest of
all, in sim seconds. A lag that is gone a round later is DDS handing over the stall's backlog
stream by stream, not a lost stream. The policy must not end a trial on it (docs/policy.md,
"Silent streams").

    python benchmarks/stream_stall.py [--stops 0.5,1,2,3] [--rounds 4]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PERIOD = 0.05  # s wall between the probe's take rounds
SHOWN = 0.25  # s sim: a smaller lag is a stream's own period (detection: 5 Hz)
WRENCHES = ("left_palm/heel", "left_palm/tips", "right_palm/heel", "right_palm/tips")


def probe(seconds: float) -> None:
    """The probe process: one JSON line per take round with the newest stamp of each stream."""
    import rclpy
    from geometry_msgs.msg import PoseWithCovarianceStamped, WrenchStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import LaserScan
    from tf2_msgs.msg import TFMessage

    from palm_common import cdr
    from palm_common.inputs import PolledInputs

    rclpy.init()
    node = rclpy.create_node("stream_stall_probe")
    subscribe = PolledInputs(node).subscribe
    readers = {
        "odom": subscribe(Odometry, "/odom", 50, raw=True),
        "tf": subscribe(TFMessage, "/tf", 1, raw=True),
        "scan": subscribe(LaserScan, "/scan", 1, raw=True),
        "detection": subscribe(PoseWithCovarianceStamped, "/object/detection", 10, raw=True),
        **{w: subscribe(WrenchStamped, f"/{w}/wrench", 20, raw=True) for w in WRENCHES},
    }
    stamp = {name: (lambda data: cdr.CdrReader(data).stamp()) for name in readers}
    stamp["tf"] = lambda data: cdr.transforms(data)[0][0]
    newest: dict[str, float] = {}
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for name, reader in readers.items():
            taken = reader.take_all()
            if taken:
                newest[name] = stamp[name](taken[-1])
        print(json.dumps({"wall": time.monotonic(), "newest": newest}), flush=True)
        time.sleep(PERIOD)
    os._exit(0)


def after_resumes(
    lines: list[str], resumed: list[float], rounds: int
) -> list[list[dict[str, float]]]:
    """Per resume (its monotonic time, the same clock in both processes): each stream's lag
    behind the newest stamp of all, in the first `rounds` rounds after it."""
    samples = [json.loads(line) for line in lines if line.startswith("{")]
    out = []
    for at in resumed:
        after = [sample for sample in samples if sample["wall"] >= at][:rounds]
        lags = []
        for sample in after:
            newest = sample["newest"]
            top = max(newest.values(), default=0.0)
            lags.append({name: top - stamp for name, stamp in newest.items()})
        out.append(lags)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stops", default="0.5,1,2,3", help="stall durations, wall seconds")
    parser.add_argument("--rounds", type=int, default=4, help="take rounds shown after each")
    parser.add_argument("--domain-id", type=int, default=158)
    args = parser.parse_args()
    stops = [float(s) for s in args.stops.split(",")]

    from palm_common.process import NodeProcess, isolated_environment

    env = isolated_environment(args.domain_id)
    print(f"load average at start: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    with tempfile.TemporaryDirectory() as tmp:
        sim = NodeProcess(
            "sim_bridge",
            "sim_bridge",
            parameters={"scenario": "platform"},
            env=env,
            log_path=Path(tmp) / "sim.log",
        ).start()
        seconds = 8.0 + sum(stops) + 3.0 * len(stops)
        reader = subprocess.Popen(
            [sys.executable, __file__, "--probe", str(seconds)],
            env=env,
            stdout=subprocess.PIPE,
            text=True,
        )
        try:
            time.sleep(6.0)  # discovery, and every stream flowing
            resumed = []
            for stop in stops:
                reader.send_signal(signal.SIGSTOP)
                time.sleep(stop)
                reader.send_signal(signal.SIGCONT)
                resumed.append(time.monotonic())
                time.sleep(3.0)
            lines = reader.communicate(timeout=seconds + 30.0)[0].splitlines()
        finally:
            reader.kill()
            sim.stop()
    resumes = after_resumes(lines, resumed, args.rounds)
    print(f"lag behind the newest stream after each resume, s sim (under {SHOWN} s left out)")
    for stop, lags in zip(stops, resumes):
        print(f"stopped {stop:.1f} s wall:")
        for k, lag in enumerate(lags, 1):
            behind = {n: round(v, 2) for n, v in sorted(lag.items(), key=lambda kv: -kv[1])}
            shown = ", ".join(f"{n} {v}" for n, v in behind.items() if v > SHOWN) or "none"
            print(f"  round {k} ({PERIOD * 1e3:.0f} ms apart): {shown}")
    print(f"load average at the end: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    if sys.argv[1:2] == ["--probe"]:
        probe(float(sys.argv[2]))
    else:
        main()
