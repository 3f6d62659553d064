"""`run_trials`: N seeded trials of a scenario through the bringup, in parallel, one bag each.

Each trial is one `bringup --trial` child process (its own graph of nodes and recorder) on the
ROS_DOMAIN_ID of its worker slot, so parallel trials never hear each other. A trial that fails,
dies or runs out of time is recorded with its reason and the run goes on. The index
`<output>/trials.json` is rewritten after every trial, so an interrupted run still says what it did.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import queue
import signal
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import asdict, dataclass
from pathlib import Path

from palm_bringup.bringup import SCENARIOS
from palm_bringup.process import NodeProcess, executable_path, isolated_environment

# Wall seconds a bringup gets beyond its trial timeout to start its nodes and stop them again.
STARTUP_AND_STOP = 120.0


@dataclass
class TrialRecord:
    """One trial as the index lists it; paths are relative to the output folder."""

    seed: int
    domain_id: int
    status: str = "pending"  # succeeded | failed | timeout | error | interrupted
    reason: str = ""
    exit_code: int | None = None
    wall_time: float = 0.0
    run_dir: str = ""
    bag: str = ""


class BringupProcess(NodeProcess):
    """The bringup script as a child: started and stopped like a node (SIGINT, TERM, KILL)."""

    def command(self) -> list[str]:
        return [str(executable_path(self.package, self.executable)), *self.arguments]


def classify(summary: dict | None, exit_code: int | None, timed_out: bool) -> tuple[str, str]:
    """The trial's status and reason from the bringup's summary.json and exit code."""
    if timed_out:
        return "timeout", "stopped by the runner: the bringup did not finish in time"
    if summary is None:
        return "error", f"no summary.json (bringup exit code {exit_code})"
    result = summary.get("result")
    if result is not None:
        if result.get("success"):
            return "succeeded", ""
        return "failed", f"{result.get('failure_state')}: {result.get('reason', '')}"
    error = summary.get("error", f"bringup exit code {exit_code}")
    return ("timeout" if "no trial result" in error else "error"), error


class TrialRunner:
    """Runs the trials of one experiment and keeps its index up to date."""

    def __init__(self, args: argparse.Namespace):
        self.args = args
        self.output: Path = args.output.resolve()
        self.output.mkdir(parents=True, exist_ok=True)
        seeds = range(args.first_seed, args.first_seed + args.trials)
        self.records = [TrialRecord(seed=s, domain_id=-1) for s in seeds]
        self.slots: queue.SimpleQueue = queue.SimpleQueue()
        for slot in range(args.workers):
            self.slots.put(args.domain_base + slot)
        self.begun: dict[int, float] = {}
        self.lock = threading.Lock()
        self.stopping = threading.Event()
        self.started = time.monotonic()
        self.started_at = time.strftime("%Y-%m-%d %H:%M:%S")

    def bringup_arguments(self, record: TrialRecord, folder: Path) -> list[str]:
        args = self.args
        command = ["--trial", "--scenario", args.scenario, "--seed", str(record.seed),
                   "--domain-id", str(record.domain_id), "--output", str(folder),
                   "--trial-timeout", str(args.timeout)]
        if args.real_time_factor is not None:
            command += ["--real-time-factor", str(args.real_time_factor)]
        return command + args.bringup_arg

    def run_one(self, record: TrialRecord) -> TrialRecord:
        """One bringup trial on a free worker slot's domain; always leaves a record."""
        record.domain_id = self.slots.get()
        folder = self.output / f"seed_{record.seed:03d}"
        begin = time.monotonic()
        try:
            if self.stopping.is_set():
                record.status, record.reason = "interrupted", "the run was interrupted"
                return record
            child = BringupProcess(
                package="palm_bringup", executable="bringup",
                arguments=self.bringup_arguments(record, folder),
                env=isolated_environment(record.domain_id), log_path=folder / "bringup.log")
            with self.lock:
                child.start()
                self.begun[record.seed] = begin
            deadline = begin + self.args.timeout + STARTUP_AND_STOP
            while child.poll() is None and time.monotonic() < deadline and not self.stopping.is_set():
                time.sleep(0.5)
            timed_out = child.poll() is None and not self.stopping.is_set()
            record.exit_code = child.stop(timeout=60.0)
            summaries = sorted(folder.glob("*/summary.json"))
            summary = json.loads(summaries[-1].read_text()) if summaries else None
            record.status, record.reason = classify(summary, record.exit_code, timed_out)
            if self.stopping.is_set() and record.status != "succeeded":
                record.status, record.reason = "interrupted", "the run was interrupted"
            if summaries:
                run_dir = summaries[-1].parent
                record.run_dir = str(run_dir.relative_to(self.output))
                if (run_dir / "bag").is_dir():
                    record.bag = str((run_dir / "bag").relative_to(self.output))
        finally:
            record.wall_time = time.monotonic() - begin
            with self.lock:
                self.begun.pop(record.seed, None)
            self.slots.put(record.domain_id)
        return record

    def write_index(self) -> None:
        index = {
            "scenario": self.args.scenario, "workers": self.args.workers,
            "timeout": self.args.timeout, "real_time_factor": self.args.real_time_factor,
            "started": self.started_at, "wall_time": time.monotonic() - self.started,
            "load_average": list(os.getloadavg()),
            "machine": {"cpu_count": os.cpu_count(), "python": platform.python_version(),
                        "platform": platform.platform()},
            "trials": [asdict(r) for r in self.records],
        }
        tmp = self.output / "trials.json.tmp"
        tmp.write_text(json.dumps(index, indent=2))
        os.replace(tmp, self.output / "trials.json")

    def progress(self, final: bool = False) -> None:
        done = [r for r in self.records if r.status != "pending"]
        ok = sum(r.status == "succeeded" for r in done)
        total = len(self.records)
        now = time.monotonic()
        elapsed = now - self.started
        eta = None
        if done:
            # Work left: a mean trial for each one waiting, the rest of one for each running.
            mean = sum(r.wall_time for r in done) / len(done)
            with self.lock:
                running = [now - begin for begin in self.begun.values()]
            waiting = total - len(done) - len(running)
            eta = (waiting * mean + sum(max(mean - t, 0.0) for t in running)) / self.args.workers
        width = 30
        filled = int(width * len(done) / total) if total else width
        line = (f"\r[{'#' * filled}{'.' * (width - filled)}] {len(done)}/{total} trials, "
                f"{ok} ok, {len(done) - ok} failed, {_clock(elapsed)} elapsed, "
                f"ETA {_clock(eta) if eta is not None else '?'}  ")
        sys.stderr.write(line + ("\n" if final else ""))
        sys.stderr.flush()

    def run(self) -> list[TrialRecord]:
        self.write_index()
        with ThreadPoolExecutor(max_workers=self.args.workers, thread_name_prefix="trial") as pool:
            futures: set[Future] = {pool.submit(self.run_one, r) for r in self.records}
            try:
                while futures:
                    finished, futures = wait(futures, timeout=5.0, return_when=FIRST_COMPLETED)
                    if finished:
                        self.write_index()
                    if futures:
                        self.progress()
            except KeyboardInterrupt:
                self.stopping.set()
                sys.stderr.write("\n[run_trials] interrupted: stopping the running trials\n")
                wait(futures)
            finally:
                self.write_index()
                self.progress(final=True)
        return self.records


def _clock(seconds: float) -> str:
    minutes, secs = divmod(int(round(seconds)), 60)
    return f"{minutes}:{secs:02d}"


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="run_trials", description="Run N seeded trials of a scenario through the bringup, "
        "in parallel worker processes, one bag per trial; writes <output>/trials.json.")
    parser.add_argument("--scenario", default="platform", choices=SCENARIOS)
    parser.add_argument("--trials", type=int, default=20, help="number of trials")
    parser.add_argument("--first-seed", type=int, default=1, help="seeds are first..first+N-1")
    parser.add_argument("--workers", type=int, default=2, help="trials run at the same time")
    parser.add_argument("--domain-base", type=int, default=None,
                        help="ROS_DOMAIN_ID of worker 0 (worker k uses base+k; default from pid)")
    parser.add_argument("--timeout", type=float, default=300.0,
                        help="wall seconds a trial may take once its nodes are up")
    parser.add_argument("--real-time-factor", type=float, default=None,
                        help="simulator real-time factor (default: the scenario's)")
    parser.add_argument("--output", type=Path, required=True, help="folder for the trials")
    parser.add_argument("--bringup-arg", action="append", default=[],
                        help="extra argument passed to every bringup as is (repeat for each)")
    args = parser.parse_args(argv)
    if args.trials < 1 or args.workers < 1:
        parser.error("--trials and --workers must be at least 1")
    if args.domain_base is None:
        # Away from the test runs' 1..200 (conftest.py) unless the pid says otherwise.
        args.domain_base = 201 + (os.getpid() % max(1, 30 - args.workers))
    if not 0 <= args.domain_base <= 232 - args.workers + 1:
        parser.error(f"--domain-base must leave room for {args.workers} domains in 0..232")
    return args


def _interrupt(_signum, _frame) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> None:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    # SIGTERM too stops the running trials cleanly (and SIGINT even when started in background).
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    records = TrialRunner(args).run()
    ok = sum(r.status == "succeeded" for r in records)
    print(f"{ok}/{len(records)} trials succeeded; index: {args.output.resolve() / 'trials.json'}")
    for r in records:
        if r.status != "succeeded":
            print(f"  seed {r.seed}: {r.status}: {r.reason}")
    sys.exit(0 if ok == len(records) else 1)


if __name__ == "__main__":
    main()
