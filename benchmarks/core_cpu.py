"""The physics core's CPU RTF (sim seconds per CPU second) per scenario and solver setting.

Each run is graph_cost.py's CORE measurement (make_world, then steps with every sensor at the
node's rates, `sim_rtf.step_with_sensors`) in a fresh child process; runs are interleaved
(every setting and scenario once per round) so a change of the machine's load hits them alike.
Prints the median and the range per cell, and the load average before and after.

    python benchmarks/core_cpu.py [--iterations 50,30,20,10] [--rounds 3] [--seconds 10]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
from pathlib import Path

CORE = """
import sys, time
sys.path.insert(0, {bench!r})
from sim_rtf import step_with_sensors
from sim_bridge.physics import DT
from sim_bridge.worlds import make_world
world = make_world({scenario!r}, {params!r})
world.command_base(0.3, 0.2)
start = time.process_time()
step_with_sensors(world, int({seconds} / DT))
print("\\nCPU_RTF", {seconds} / (time.process_time() - start))
"""


def cpu_rtf(scenario: str, params: dict, seconds: float) -> float:
    code = CORE.format(
        bench=str(Path(__file__).parent), scenario=scenario, params=params, seconds=seconds
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.rsplit("CPU_RTF", 1)[1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", default="platform,corner")
    parser.add_argument(
        "--iterations", default="", help="solver_iterations values (default: the world's)"
    )
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=10.0, help="sim seconds per run")
    args = parser.parse_args()
    settings = [int(v) for v in args.iterations.split(",")] if args.iterations else [None]
    load = os.getloadavg()
    print(
        f"load average at start: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} "
        "cores"
    )
    results: dict[tuple[str, int | None], list[float]] = {}
    for _ in range(args.rounds):
        for scenario in args.scenarios.split(","):
            for n in settings:
                params = {} if n is None else {"solver_iterations": n}
                results.setdefault((scenario, n), []).append(
                    cpu_rtf(scenario, params, args.seconds)
                )
    for (scenario, n), values in results.items():
        ms = 1e3 / (240.0 * statistics.median(values))
        print(
            f"{scenario:9s} solver_iterations {n if n is not None else 'default':>7}: CPU RTF "
            f"median {statistics.median(values):5.1f}x (range {min(values):.1f}-{max(values):.1f}, "
            f"{ms:.3f} ms CPU per step, {1 / statistics.median(values):.3f} CPU s per sim s)"
        )
    load = os.getloadavg()
    print(f"load average at the end: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")


if __name__ == "__main__":
    main()
