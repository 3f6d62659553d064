"""Time from `kill -9` of one node to the bringup's exit, for each node of a scenario (issue 17:
every other child stopped and the bringup gone within 2 s).

    python benchmarks/kill_stop.py [--scenario platform] [--repeat 1]

For each node: the bringup starts the whole graph (recording, no trial), the node is killed once
the graph is up, and the bringup's exit is timed; the script also checks that no child outlived
it and prints one line per node (seconds from the kill to the bringup's exit).
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from palm_bringup.graph import RECORDER, load_graph
from palm_common.process import executable_path, isolated_environment, wait_until


def alive(pid: int) -> bool:
    """Whether `pid` runs (a zombie has exited)."""
    stat = Path(f"/proc/{pid}/stat")
    try:
        return stat.read_text().split()[2] != "Z"
    except (FileNotFoundError, IndexError):
        return False


def kill_to_exit(scenario: str, victim: str, output: Path, domain: int) -> tuple[float, list[str]]:
    """Seconds from SIGKILL of node `victim` (its name) to the bringup's exit, and any children
    left running."""
    lines: list[str] = []
    bringup = subprocess.Popen(
        [
            str(executable_path("palm_bringup", "bringup")),
            "--scenario",
            scenario,
            "--output",
            str(output),
        ],
        env=isolated_environment(domain),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    reader = threading.Thread(
        target=lambda: lines.extend(line.rstrip() for line in bringup.stdout), daemon=True
    )
    reader.start()
    try:
        if not wait_until(lambda: any("is up; logs in" in line for line in lines), 120.0):
            raise RuntimeError("graph not up:\n" + "\n".join(lines[-20:]))
        pids = {
            m[1]: int(m[2])
            for line in lines
            if (m := re.search(r"started (\S+) \(pid (\d+)\)", line))
        }
        time.sleep(1.0)  # the graph running for a moment
        killed = time.monotonic()
        os.kill(pids[victim], signal.SIGKILL)
        bringup.wait(60.0)
        took = time.monotonic() - killed
        return took, [name for name, pid in pids.items() if alive(pid)]
    finally:
        if bringup.poll() is None:
            os.killpg(bringup.pid, signal.SIGKILL)
            bringup.wait(5.0)
        reader.join(5.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="platform")
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--domain-id", type=int, default=1 + os.getpid() % 200)
    args = parser.parse_args()
    names = [spec.name for spec in load_graph(args.scenario)] + [RECORDER.name]
    worst = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            for _ in range(args.repeat):
                took, left = kill_to_exit(args.scenario, name, Path(tmp), args.domain_id)
                worst = max(worst, took)
                print(
                    f"{name:<16} kill -9 to bringup exit {took:5.2f} s"
                    + (f"  LEFT RUNNING: {left}" if left else ""),
                    flush=True,
                )
    print(f"worst {worst:.2f} s ({'within' if worst <= 2.0 else 'over'} 2 s)")
    sys.exit(0 if worst <= 2.0 else 1)


if __name__ == "__main__":
    main()
