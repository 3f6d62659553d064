"""What following /clock costs a node that has nothing else to do (the planner between calls).

    python benchmarks/clock_cost.py [--rate 400] [--seconds 8] [--repeat 2]

This process publishes /clock (packed CDR, as the simulator does) at `--rate` wall messages per
second, 400 being the 100 Hz sim-time /clock of a trial at 4x; a child node, spun as every node
of the project is (palm_common.spin, the EventsExecutor), takes it one of four ways, and its CPU
from /proc over the window gives the microseconds per message:

- sim:  use_sim_time true (rclpy's TimeSource subscription and callback)
- raw:  use_sim_time false and a raw subscription with an empty callback
- msg:  use_sim_time false and a deserializing subscription with an empty callback
- none: use_sim_time false and no subscription (the node's own idle cost)
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

MODES = ("sim", "raw", "msg", "none")


def child(mode: str) -> None:
    """The measured node: takes /clock the way `mode` says until SIGINT."""
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock

    from palm_common.spin import spin_node

    class ClockReader(Node):
        def __init__(self) -> None:
            super().__init__(
                "clock_reader",
                parameter_overrides=[Parameter("use_sim_time", value=mode == "sim")],
            )
            if mode in ("raw", "msg"):
                self.create_subscription(Clock, "/clock", lambda _m: None, 10, raw=mode == "raw")

    spin_node(ClockReader)


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def measure(mode: str, rate: float, seconds: float) -> float:
    """Microseconds of the child's CPU per /clock message published."""
    import rclpy
    from rosgraph_msgs.msg import Clock

    from palm_common.cdr import clock_template, time_of

    reader = subprocess.Popen([sys.executable, __file__, "--child", mode])
    rclpy.init()
    node = rclpy.create_node("clock_publisher")
    try:
        publisher = node.create_publisher(Clock, "/clock", 10)
        template, sim = clock_template(), 0.0
        deadline = time.monotonic() + 20.0  # the reader's imports and discovery
        while publisher.get_subscription_count() == 0 and mode in ("sim", "raw", "msg"):
            if time.monotonic() > deadline:
                raise RuntimeError(f"{mode}: the reader never subscribed")
            time.sleep(0.05)
        time.sleep(1.0)
        start_cpu, sent, start = cpu_seconds(reader.pid), 0, time.monotonic()
        while time.monotonic() - start < seconds:
            sim += 0.01
            publisher.publish(template.pack(time_of(sim)))
            sent += 1
            time.sleep(max(0.0, start + sent / rate - time.monotonic()))
        return (cpu_seconds(reader.pid) - start_cpu) / sent * 1e6
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        reader.send_signal(2)
        reader.wait(10)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rate", type=float, default=400.0, help="/clock messages per wall s")
    parser.add_argument("--seconds", type=float, default=8.0)
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--child", choices=MODES, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child)
        return
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    print(f"load average at start: {' '.join(f'{v:.1f}' for v in os.getloadavg())}")
    print(f"/clock at {args.rate:.0f} msg/s, {args.seconds:.0f} s per run: child CPU us/message")
    for mode in MODES:
        runs = [measure(mode, args.rate, args.seconds) for _ in range(args.repeat)]
        print(f"  {mode:<5} " + "  ".join(f"{us:6.1f}" for us in runs), flush=True)


if __name__ == "__main__":
    main()
