"""What running trials as Ray tasks costs against running the same trials directly.

    python benchmarks/ray_overhead.py [--trials 20] [--work 0.5]

Both paths run the same trial function through `palm_bringup.trials.run_on_host` (domain lease,
attempt.json): directly, one after the other in this process, and as the runner's Ray tasks on a
local instance with one worker (`TrialRunner`, the real `run_trials` path, index and progress
included). The trial starts a child process (`true`, as a trial starts its bringup) and then
holds for `--work` seconds, so the difference per trial is Ray's: task submission, scheduling,
the worker and the result's return. Start-up is the local instance's start and stop, timed alone.
A real trial takes 40-100 s, so the per-trial figure is what matters for a sweep.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from palm_bringup.trials import (
    Batch,
    DomainLease,
    TrialRecord,
    TrialRunner,
    parse_args,
    run_on_host,
    start_ray,
)


def held_trial(batch: Batch, lease: DomainLease, folder: Path, records: list[TrialRecord]) -> None:
    """A stand-in batch of one trial: a child process, then `--work` seconds."""
    subprocess.run(["true"], check=True)
    time.sleep(float(batch.bringup_arguments[-1]))
    for record in records:
        record.status = "succeeded"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--work", type=float, default=0.5, help="seconds each stand-in trial holds")
    options = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        args = parse_args(
            [
                "--trials",
                str(options.trials),
                "--workers",
                "1",
                "--trials-per-graph",
                "1",
                "--output",
                str(Path(tmp) / "ray"),
                "--bringup-arg",
                str(options.work),
            ]
        )

        begin = time.monotonic()
        ray = start_ray(None, 1, dashboard=False)
        started = time.monotonic()
        ray.shutdown()
        startup, shutdown = started - begin, time.monotonic() - started

        runner = TrialRunner(args, trial=held_trial)
        direct = []
        for batch in runner.batches:
            t = time.monotonic()
            run_on_host(replace(batch, output=str(Path(tmp) / "direct")), trial=held_trial)
            direct.append(time.monotonic() - t)

        t = time.monotonic()
        records = runner.run()
        through_ray = time.monotonic() - t
    assert all(r.status == "succeeded" for r in records), [r.reason for r in records]
    n = options.trials
    per_trial_ray = (through_ray - startup - shutdown) / n
    print(f"{n} stand-in trials of {options.work:.2f} s, one at a time")
    print(f"local Ray start-up {startup:.2f} s, shutdown {shutdown:.2f} s")
    print(
        f"direct: {statistics.mean(direct):.3f} s per trial (median "
        f"{statistics.median(direct):.3f} s)"
    )
    print(
        f"Ray:    {per_trial_ray:.3f} s per trial (run {through_ray:.2f} s less start-up and "
        "shutdown)"
    )
    print(
        f"overhead per trial {per_trial_ray - statistics.mean(direct):+.3f} s; Ray's own wall time "
        f"in a run of {n}: {through_ray - sum(direct):.1f} s"
    )
    sys.stdout.flush()


if __name__ == "__main__":
    main()
