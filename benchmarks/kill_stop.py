"""Time from `kill -9` of one node to the bringup's exit, for each node of a scenario (issue 17:
every other child stopped and the bringup gone within 2 s).

    python benchmarks/kill_stop.py [--scenario platform] [--repeat 1]

For each node: the bringup starts the whole graph (recording, no trial), the node is killed once
the graph is up, and the bringup's exit is timed; the script also checks that no child outlived
it and prints one line per node: seconds from the kill to the bringup's exit, and where they went
(the bringup's error line, the last other node gone, the recorder gone, the bringup's summary).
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


def watch_exits(pids: dict[str, int], gone: dict[str, float], done: threading.Event) -> None:
    """Notes in `gone` the monotonic time each child is first seen exited (polled every 5 ms)."""
    while not done.is_set() and len(gone) < len(pids):
        for name, pid in pids.items():
            if name not in gone and not alive(pid):
                gone[name] = time.monotonic()
        time.sleep(0.005)


def kill_to_exit(
    scenario: str, victim: str, output: Path, domain: int
) -> tuple[float, dict[str, float], list[str]]:
    """Seconds from SIGKILL of node `victim` (its name) to the bringup's exit, the phases on the
    way (seconds from the kill) and any children left running."""
    lines: list[tuple[float, str]] = []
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
        target=lambda: lines.extend((time.monotonic(), line.rstrip()) for line in bringup.stdout),
        daemon=True,
    )
    reader.start()
    done = threading.Event()
    try:
        if not wait_until(lambda: any("is up; logs in" in line for _, line in lines), 120.0):
            raise RuntimeError("graph not up:\n" + "\n".join(line for _, line in lines[-20:]))
        pids = {
            m[1]: int(m[2])
            for _, line in lines
            if (m := re.search(r"started (\S+) \(pid (\d+)\)", line))
        }
        time.sleep(1.0)  # the graph running for a moment
        gone: dict[str, float] = {}
        watcher = threading.Thread(target=watch_exits, args=(pids, gone, done), daemon=True)
        watcher.start()
        killed = time.monotonic()
        os.kill(pids[victim], signal.SIGKILL)
        bringup.wait(60.0)
        took = time.monotonic() - killed
        done.set()
        watcher.join(1.0)
        reader.join(5.0)
        others = [t for name, t in gone.items() if name not in (victim, RECORDER.name)]
        phases = {
            "error": next((t for t, line in lines if "[bringup] error: node" in line), None),
            "others": max(others, default=None),
            "recorder": gone.get(RECORDER.name) if victim != RECORDER.name else None,
            "summary": next((t for t, line in lines if line.startswith("scenario: ")), None),
        }
        phases = {k: t - killed for k, t in phases.items() if t is not None}
        return took, phases, [name for name, pid in pids.items() if alive(pid)]
    finally:
        done.set()
        if bringup.poll() is None:
            os.killpg(bringup.pid, signal.SIGKILL)
            bringup.wait(5.0)
        reader.join(5.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="platform")
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--domain-id", type=int, default=1 + os.getpid() % 200)
    parser.add_argument("--output", type=Path, help="keep the runs (logs, bags) here")
    args = parser.parse_args()
    names = [spec.name for spec in load_graph(args.scenario)] + [RECORDER.name]
    worst = 0.0
    print("load average %.2f %.2f %.2f" % os.getloadavg(), flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        output = args.output or Path(tmp)
        for name in names:
            for _ in range(args.repeat):
                took, phases, left = kill_to_exit(args.scenario, name, output, args.domain_id)
                worst = max(worst, took)
                print(
                    f"{name:<16} kill -9 to bringup exit {took:5.2f} s  ("
                    + ", ".join(f"{k} {t:.2f}" for k, t in phases.items())
                    + ")"
                    + (f"  LEFT RUNNING: {left}" if left else ""),
                    flush=True,
                )
    print("load average %.2f %.2f %.2f" % os.getloadavg())
    print(f"worst {worst:.2f} s ({'within' if worst <= 2.0 else 'over'} 2 s)")
    sys.exit(0 if worst <= 2.0 else 1)


if __name__ == "__main__":
    main()
