"""`run_trials`: seeded trials of a scenario, or of every cell of a parameter sweep, as Ray tasks.

Each Ray task runs a batch of trials of one cell (`--trials-per-graph`) in one `bringup --seeds`
child process: one graph of nodes kept up across the batch, the simulator reset between trials,
one bag per trial. It reserves `--cpus-per-trial` CPUs. A graph's start costs 10-13 CPU-s,
as much as half a trial; a batch pays it once. A local Ray instance is started by
default (listening on localhost only, no dashboard unless asked); `--address` submits to an
existing cluster, whose nodes must share the output folder. On each host a trial holds a
ROS_DOMAIN_ID through a file lock no other trial on that host holds at the same time, so parallel
trials never hear each other. A trial that fails, dies or runs out of time is recorded with its
reason and never run again; a trial whose worker was lost is run again by Ray. The index
`<output>/trials.json` is rewritten as trials finish, so an interrupted run still says what it did.
"""

from __future__ import annotations

import argparse
import ctypes
import fcntl
import itertools
import json
import logging
import math
import os
import platform
import resource
import signal
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import yaml

from palm_bringup.bringup import SCENARIOS, load_graph, trial_folder
from palm_bringup.graph import scenario_file
from palm_common.process import NodeProcess, executable_path, isolated_environment

# Wall seconds a bringup gets beyond its trials' timeouts to start its nodes and stop them again.
STARTUP_AND_STOP = 120.0
# Wall seconds each trial of a batch gets beyond its timeout (reset, recorder, start, drain).
BETWEEN_TRIALS = 30.0
# A trial's processes (simulator, controller, policy, recorder, bringup) took 1.2 cores at the
# scenarios' real-time factor of 3 (docs/experiments.md, "Ray overhead"): one trial per CPU keeps
# today's two trials at once on a 2-core machine.
DEFAULT_CPUS_PER_TRIAL = 1.0
# Ray runs a trial again only when the worker running it was lost (process or node died);
# a trial that ends in any other way, a failure included, is recorded and never retried.
LOST_WORKER_RETRIES = 3
# Away from the test runs' 1..200 (conftest.py); 32 trials at once per host.
DOMAINS = range(201, 233)
LOCK_DIR = Path(tempfile.gettempdir()) / "palm_pickup_domains"
DOMAIN_WAIT = 600.0  # s a trial waits for a free domain id on its host before it is an error
# Ray serves on the node's IP address; with this set before Ray is imported that address is the
# loopback, so a local instance listens on localhost only (it is meant for macOS and Windows).
LOOPBACK_VARIABLE = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
NAMESPACE = "palm_pickup"
LOCAL_RAY_ATTEMPTS = 3  # starts of the local Ray instance before giving up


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
    cell: int = 0
    parameters: dict[str, str] = field(default_factory=dict)
    host: str = ""
    node: str = ""  # Ray node id (first 12 hex digits)
    attempts: int = 0  # more than 1: the worker of an earlier attempt was lost
    started: float = 0.0  # wall clock (epoch s) when the last attempt began
    cpu_time: float = 0.0  # CPU seconds of the bringup and its nodes
    achieved_rtf: float = 0.0  # the trial's sim seconds per wall second (the bringup's summary)


@dataclass(frozen=True)
class TrialSpec:
    """One trial of a batch."""

    seed: int
    cell: int
    parameters: dict[str, str]


@dataclass(frozen=True)
class Batch:
    """What a task needs to run trials of one cell in one graph; `folder` is relative to
    `output`."""

    specs: tuple[TrialSpec, ...]
    output: str
    folder: str
    run_id: str
    bringup_arguments: tuple[str, ...]
    timeout: float  # wall seconds each trial may take, its share of start and stop included

    @property
    def seeds(self) -> list[int]:
        return [spec.seed for spec in self.specs]


class DomainsExhausted(RuntimeError):
    """Every domain id of the range stayed held by other trials on this host."""


class DomainLease:
    """A ROS_DOMAIN_ID held through an exclusive flock on LOCK_DIR/domain_NNN.lock.

    The kernel drops the lock when every holder of the open file is gone: a trial killed with its
    worker frees its id at once, and a bringup that outlives its worker (it inherits the
    descriptor) keeps it until it has stopped its nodes.
    """

    def __init__(
        self, domains: range = DOMAINS, wait: float = DOMAIN_WAIT, lock_dir: Path = LOCK_DIR
    ):
        self.domains, self.wait, self.lock_dir = domains, wait, lock_dir
        self.fd = -1
        self.domain_id = -1

    def __enter__(self) -> "DomainLease":
        self.lock_dir.mkdir(parents=True, exist_ok=True)
        deadline = time.monotonic() + self.wait
        while True:
            for domain in self.domains:
                fd = os.open(
                    self.lock_dir / f"domain_{domain:03d}.lock", os.O_RDWR | os.O_CREAT, 0o666
                )
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    os.close(fd)
                    continue
                self.fd, self.domain_id = fd, domain
                return self
            if time.monotonic() > deadline:
                raise DomainsExhausted(
                    f"no free ROS_DOMAIN_ID in {self.domains.start}.."
                    f"{self.domains.stop - 1} on {socket.gethostname()} "
                    f"for {self.wait:.0f} s"
                )
            time.sleep(0.5)

    def __exit__(self, *_exc) -> None:
        os.close(self.fd)


_LIBC = ctypes.CDLL(None, use_errno=True)
_PR_SET_PDEATHSIG = 1


def _terminate_with_parent() -> None:
    """In the bringup child: SIGTERM (its clean stop) when the worker that started it dies."""
    _LIBC.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


@dataclass
class BringupProcess(NodeProcess):
    """The bringup script as a child: started and stopped like a node (SIGINT, TERM, KILL).

    It keeps the domain lease's descriptor and is stopped when its Ray worker dies.
    """

    keep_fds: tuple[int, ...] = ()

    def command(self) -> list[str]:
        return [str(executable_path(self.package, self.executable)), *self.arguments]

    def start(self) -> "BringupProcess":
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.log_path, "wb") as log:
            self.process = subprocess.Popen(
                self.command(),
                env=self.env,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,
                pass_fds=self.keep_fds,
                preexec_fn=_terminate_with_parent,
            )
        return self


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


Trial = Callable[["Batch", DomainLease, Path, list[TrialRecord]], None]


def bringup_batch(
    batch: Batch, lease: DomainLease, folder: Path, records: list[TrialRecord]
) -> None:
    """The batch's trials through `bringup --seeds` on the lease's domain, in `folder`; fills
    `records`. A bringup that ends before its last trial (a node died, a trial timed out) leaves
    the seeds it did not begin to another bringup in `folder`/rest_K."""
    remaining = list(range(len(batch.specs)))
    part = 0
    while remaining:
        output = folder if part == 0 else folder / f"rest_{part}"
        done = _bringup_part(batch, lease, output, [(i, records[i]) for i in remaining])
        remaining = [i for i in remaining if i not in done]
        part += 1


def _bringup_part(
    batch: Batch,
    lease: DomainLease,
    output: Path,
    todo: list[tuple[int, TrialRecord]],
) -> set[int]:
    """One bringup for the trials `todo`; returns the indices it ended (at least the first)."""
    seeds = [batch.specs[i].seed for i, _ in todo]
    child = BringupProcess(
        package="palm_bringup",
        executable="bringup",
        arguments=[
            *batch.bringup_arguments,
            "--seeds",
            ",".join(map(str, seeds)),
            "--domain-id",
            str(lease.domain_id),
            "--output",
            str(output),
        ],
        env=isolated_environment(lease.domain_id),
        log_path=output / "bringup.log",
        keep_fds=(lease.fd,),
    )
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    began = time.monotonic()
    child.start()
    deadline = began + batch.timeout * len(todo)
    try:
        while child.poll() is None and time.monotonic() < deadline:
            time.sleep(0.5)
        timed_out = child.poll() is None
    finally:  # also when Ray cancels the task (KeyboardInterrupt): the bringup stops cleanly
        exit_code = child.stop(timeout=60.0)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    wall = time.monotonic() - began
    runs = sorted(output.glob("*/summary.json"))
    run_dir = runs[-1].parent if runs else None
    done: dict[int, dict] = {}
    for i, record in todo:
        path = (
            trial_folder(run_dir, record.seed, several=True) / "summary.json" if run_dir else None
        )
        if path is not None and path.is_file():
            done[i] = json.loads(path.read_text())
    if not done:  # nothing began (the start failed) or the first trial was stopped: it ends here
        first = todo[0][0]
        done[first] = json.loads(runs[-1].read_text()) if runs else None
    ended = [(i, record) for i, record in todo if i in done]
    # the start and stop of the graph shared by the trials it ran (each trial's own CPU is its)
    own = sum((done[i] or {}).get("cpu_time", 0.0) for i, _ in ended)
    for i, record in ended:
        summary = done[i]
        stopped = timed_out and (summary is None or "result" not in summary)
        record.exit_code = exit_code
        record.status, record.reason = classify(summary, exit_code, stopped)
        record.achieved_rtf = (summary or {}).get("achieved_rtf", 0.0)
        record.cpu_time = (summary or {}).get("cpu_time", 0.0) + max(cpu - own, 0.0) / len(ended)
        record.wall_time = wall / len(ended)
        if summary and "run_dir" in summary:
            trial_dir = Path(summary["run_dir"])
            record.run_dir = str(trial_dir.relative_to(batch.output))
            if (trial_dir / "bag").is_dir():
                record.bag = str((trial_dir / "bag").relative_to(batch.output))
    return set(done)


def _attempt_folder(batch: Batch) -> tuple[int, Path]:
    """This attempt's number and folder: the batch's folder, then retry_K for a retried batch."""
    base = Path(batch.output) / batch.folder
    earlier = [
        p
        for p in [base / "attempt.json", *base.glob("retry_*/attempt.json")]
        if p.is_file() and json.loads(p.read_text()).get("run_id") == batch.run_id
    ]
    attempt = len(earlier) + 1
    folder = base if attempt == 1 else base / f"retry_{attempt}"
    folder.mkdir(parents=True, exist_ok=True)
    return attempt, folder


def run_on_host(
    batch: Batch, domains: range = DOMAINS, trial: Trial = bringup_batch
) -> list[TrialRecord]:
    """A batch on this host under a domain id it holds alone; always returns its records.

    Run as a Ray task by the runner, or called directly (the overhead benchmark). The attempt's
    start goes to its folder's attempt.json, which gives the runner its time left.
    """
    attempt, folder = _attempt_folder(batch)
    records = [
        TrialRecord(
            seed=spec.seed,
            domain_id=-1,
            cell=spec.cell,
            parameters=spec.parameters,
            host=socket.gethostname(),
            attempts=attempt,
            started=time.time(),
        )
        for spec in batch.specs
    ]
    node = ""
    if "ray" in sys.modules and sys.modules["ray"].is_initialized():
        node = sys.modules["ray"].get_runtime_context().get_node_id()[:12]
    for record in records:
        record.node = node
    (folder / "attempt.json").write_text(
        json.dumps(
            {
                "run_id": batch.run_id,
                "attempt": attempt,
                "started": records[0].started,
                "host": records[0].host,
                "node": node,
                "seeds": batch.seeds,
            }
        )
    )
    begin = time.monotonic()
    try:
        with DomainLease(domains) as lease:
            for record in records:
                record.domain_id = lease.domain_id
            trial(batch, lease, folder, records)
    except DomainsExhausted as error:
        for record in records:
            record.status, record.reason = "error", str(error)
    finally:
        for record in records:
            record.wall_time = record.wall_time or (time.monotonic() - begin) / len(records)
    return records


def parse_sweep(entries: list[str], scenario: str) -> dict[str, list[str]]:
    """`NAME=V1,V2,...` entries: a world parameter of the simulator or NODE:PARAM of the graph.

    World parameters are checked against the simulator's table (range and type) here, so a typo
    fails before any trial runs, and written with their type (a float as 2.0, which ROS needs).
    NODE:PARAM values go to the node as written.
    """
    from sim_bridge.world_params import SPECS

    nodes = {spec.key for spec in load_graph(scenario)} | {
        spec.name for spec in load_graph(scenario)
    }
    sweep: dict[str, list[str]] = {}
    for entry in entries:
        name, _, values = entry.partition("=")
        texts = [v.strip() for v in values.split(",") if v.strip()]
        if not name or not texts:
            raise ValueError(f"--sweep '{entry}': expected NAME=VALUE,VALUE,...")
        if name in sweep:
            raise ValueError(f"--sweep: {name} is swept twice")
        if ":" in name:
            node = name.split(":", 1)[0]
            if node not in nodes:
                raise ValueError(
                    f"--sweep '{entry}': no node '{node}' in the {scenario} graph "
                    f"(choose from {sorted(nodes)})"
                )
        elif name == "seed":
            raise ValueError("--sweep: seeds come from --first-seed and --trials")
        elif name in SPECS:
            kind = type(SPECS[name].default)
            try:
                typed = [kind(v) if kind is not bool else v.lower() == "true" for v in texts]
            except ValueError as error:
                raise ValueError(f"--sweep '{entry}': {error}") from None
            problems = [p for v in typed if (p := SPECS[name].check(v))]
            if problems:
                raise ValueError(f"--sweep '{entry}': {'; '.join(problems)}")
            texts = [str(v).lower() if kind is bool else str(v) for v in typed]
        else:
            raise ValueError(
                f"--sweep '{entry}': '{name}' is neither a simulator world parameter "
                "(docs/simulator.md) nor NODE:PARAM"
            )
        sweep[name] = texts
    return sweep


def sweep_cells(sweep: dict[str, list[str]]) -> list[dict[str, str]]:
    """Every combination of the swept values (the first parameter varies slowest); one empty
    cell without a sweep."""
    return [dict(zip(sweep, values)) for values in itertools.product(*sweep.values())]


def shared_task_keys(scenario: str) -> frozenset[str]:
    """The task quantities the scenario's file gives every node under `/**` (box size and mass,
    frictions, wall, chocks): a sweep of one changes it for every node that reads it."""
    config = yaml.safe_load(scenario_file(scenario).read_text())
    return frozenset(config.get("/**", {}).get("ros__parameters", {}))


def param_arguments(parameters: dict[str, str], shared: frozenset[str] = frozenset()) -> list[str]:
    """A cell's parameters as bringup `--param NODE:NAME:=VALUE` options (world ones: the sim),
    but for the task quantities in `shared`, which go to every node in the cell's task file
    (`task_file`): given to the simulator alone, a box size left the policy's touch and the
    planner's task on the old box."""
    arguments = []
    for name, value in parameters.items():
        if name not in shared:
            arguments += ["--param", f"{name if ':' in name else 'sim:' + name}:={value}"]
    return arguments


def task_file(parameters: dict[str, str], shared: frozenset[str], path: Path) -> Path | None:
    """The cell's task quantities (those in `shared`) written under `/**` in a ROS parameters file
    at `path`, for every node (None when the cell sets none)."""
    task = {name: yaml.safe_load(value) for name, value in parameters.items() if name in shared}
    if not task:
        return None
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": task}}, sort_keys=False))
    return path


def start_ray(address: str | None, cpus: int, dashboard: bool):
    """Ray, connected: a new local instance on localhost (address None) or an existing cluster."""
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    if address is None:
        os.environ[LOOPBACK_VARIABLE] = "0"
    import ray

    if address is None:
        for attempt in range(1, LOCAL_RAY_ATTEMPTS + 1):
            try:
                ray.init(
                    address="local",
                    num_cpus=cpus,
                    include_dashboard=dashboard,
                    dashboard_host="127.0.0.1",
                    namespace=NAMESPACE,
                    log_to_driver=False,
                    logging_level=logging.WARNING,
                    object_store_memory=100 * 2**20,
                )
                break
            # Ray raises a bare Exception when its raylet does not register within its fixed
            # 30 s: at load 20-30 on 2 cores it did not
            except Exception as error:  # noqa: BLE001
                ray.shutdown()
                load = os.getloadavg()[0]
                if attempt == LOCAL_RAY_ATTEMPTS:
                    raise RayStartError(
                        f"the local Ray instance did not start in {attempt} attempts at load "
                        f"average {load:.0f}: {error}"
                    ) from None
                sys.stderr.write(
                    f"[run_trials] the local Ray instance did not start (load average "
                    f"{load:.0f}: {error}); trying again\n"
                )
    else:
        ray.init(
            address=address, namespace=NAMESPACE, log_to_driver=False, logging_level=logging.WARNING
        )
    return ray


class RayStartError(RuntimeError):
    """The local Ray instance would not start."""


class TrialRunner:
    """Runs the trials of one experiment (every cell x every seed) and keeps its index up to
    date."""

    def __init__(self, args: argparse.Namespace, trial: Trial = bringup_batch):
        self.args = args
        self.trial = trial
        self.output: Path = args.output.resolve()
        self.output.mkdir(parents=True, exist_ok=True)
        self.cells = sweep_cells(args.sweep)
        run_id = uuid.uuid4().hex
        self.records: list[TrialRecord] = []
        self.batches: list[Batch] = []
        self.batch_records: list[list[int]] = []  # each batch's indices into self.records
        seeds = list(range(args.first_seed, args.first_seed + args.trials))
        size = args.trials_per_graph or max(1, math.ceil(args.trials / args.workers))
        for cell, parameters in enumerate(self.cells):
            prefix = "" if not args.sweep else f"cell_{cell:03d}/"
            for start in range(0, len(seeds), size):
                chunk = seeds[start : start + size]
                self.batch_records.append(
                    list(range(len(self.records), len(self.records) + len(chunk)))
                )
                self.records += [
                    TrialRecord(seed=seed, domain_id=-1, cell=cell, parameters=parameters)
                    for seed in chunk
                ]
                name = (
                    f"seed_{chunk[0]:03d}"
                    if len(chunk) == 1
                    else f"seeds_{chunk[0]:03d}-{chunk[-1]:03d}"
                )
                self.batches.append(
                    Batch(
                        specs=tuple(TrialSpec(seed, cell, parameters) for seed in chunk),
                        output=str(self.output),
                        folder=prefix + name,
                        run_id=run_id,
                        bringup_arguments=tuple(self.bringup_arguments(parameters)),
                        timeout=args.timeout + BETWEEN_TRIALS + STARTUP_AND_STOP / len(chunk),
                    )
                )
        self.slots = 1
        self.ray_info: dict = {}
        self.started = time.monotonic()
        self.started_at = ""

    def bringup_arguments(self, parameters: dict[str, str]) -> list[str]:
        args = self.args
        command = ["--scenario", args.scenario, "--trial-timeout", str(args.timeout)]
        if args.real_time_factor is not None:
            command += ["--real-time-factor", str(args.real_time_factor)]
        for path in args.params_file:  # absolute: a Ray worker may run elsewhere
            command += ["--params-file", str(path.resolve())]
        # the cell's task quantities in a /** file after the user's files, so every node reads them
        shared = shared_task_keys(args.scenario)
        cell = f"cell_{self.cells.index(parameters):03d}" if parameters in self.cells else "cell"
        task = task_file(parameters, shared, self.output / f"{cell}_task.yaml")
        if task is not None:
            command += ["--params-file", str(task)]
        # the sweep cell's other values win over the fixed --param ones, as they come later
        for entry in args.param:
            command += ["--param", entry]
        return command + param_arguments(parameters, shared) + args.bringup_arg

    def write_index(self) -> None:
        index = {
            "scenario": self.args.scenario,
            "workers": self.slots,
            "cpus_per_trial": self.args.cpus_per_trial,
            "ray": self.ray_info,
            "timeout": self.args.timeout,
            "real_time_factor": self.args.real_time_factor,
            "sweep": self.args.sweep,
            "cells": self.cells,
            "started": self.started_at,
            "wall_time": time.monotonic() - self.started,
            "load_average": list(os.getloadavg()),
            "machine": {
                "cpu_count": os.cpu_count(),
                "python": platform.python_version(),
                "platform": platform.platform(),
            },
            "trials": [asdict(r) for r in self.records],
        }
        tmp = self.output / "trials.json.tmp"
        tmp.write_text(json.dumps(index, indent=2))
        os.replace(tmp, self.output / "trials.json")

    def ended_in(self, pending: list[int]) -> tuple[int, int]:
        """Trials of the running batches that have ended so far, and how many succeeded (each
        trial's summary.json is written as it ends)."""
        ended = ok = 0
        for b in pending:
            batch = self.batches[b]
            base = Path(batch.output) / batch.folder
            for path in [base / "attempt.json", *base.glob("retry_*/attempt.json")]:
                try:
                    if json.loads(path.read_text()).get("run_id") != batch.run_id:
                        continue
                except (OSError, ValueError):
                    continue
                for summary in path.parent.glob("**/seed_*/summary.json"):
                    try:
                        result = json.loads(summary.read_text()).get("result") or {}
                    except (OSError, ValueError):
                        continue
                    ended += 1
                    ok += bool(result.get("success"))
                break
        return ended, ok

    def progress(self, pending: list[int], final: bool = False) -> None:
        done = [r for r in self.records if r.status != "pending"]
        ended, ended_ok = self.ended_in(pending) if pending else (0, 0)
        count = len(done) + ended
        ok = sum(r.status == "succeeded" for r in done) + ended_ok
        total = len(self.records)
        elapsed = time.monotonic() - self.started
        # the pace so far: trials ended per wall second, all workers together
        eta = (total - count) * elapsed / count if count else None
        width = 30
        filled = int(width * count / total) if total else width
        line = (
            f"\r[{'#' * filled}{'.' * (width - filled)}] {count}/{total} trials, "
            f"{ok} ok, {count - ok} failed, {_clock(elapsed)} elapsed, "
            f"ETA {_clock(eta) if eta is not None else '?'}  "
        )
        sys.stderr.write(line + ("\n" if final else ""))
        sys.stderr.flush()

    def collect(self, ray, refs: dict, ready: list) -> None:
        """Records of finished batches; a task that raised (its worker lost too often, or the
        trial function failed) is an error with Ray's reason for each of its trials."""
        for ref in ready:
            b = refs.pop(ref)
            indices = self.batch_records[b]
            try:
                for i, record in zip(indices, ray.get(ref)):
                    self.records[i] = record
                continue
            except ray.exceptions.TaskCancelledError:
                status, reason = "interrupted", "the run was interrupted"
            except ray.exceptions.RayError as error:
                # A trial function's own exception is its cause; a lost worker has none.
                cause = getattr(error, "cause", None) or error
                lines = str(cause).strip().splitlines()
                status, reason = "error", f"{type(cause).__name__}: {lines[0] if lines else ''}"
            for i in indices:
                self.records[i].status, self.records[i].reason = status, reason

    def run(self) -> list[TrialRecord]:
        args = self.args
        self.started, self.started_at = time.monotonic(), time.strftime("%Y-%m-%d %H:%M:%S")
        cpus = math.ceil(args.workers * args.cpus_per_trial) if args.address is None else 0
        ray = start_ray(args.address, cpus, args.dashboard)
        refs: dict = {}
        try:
            self.slots = max(1, int(ray.cluster_resources().get("CPU", 0) // args.cpus_per_trial))
            alive = [n for n in ray.nodes() if n["Alive"]]
            self.ray_info = {
                "address": args.address or "local",
                "version": ray.__version__,
                "nodes": len(alive),
                "node_ips": sorted({n["NodeManagerAddress"] for n in alive}),
            }
            self.write_index()
            task = ray.remote(run_on_host).options(
                num_cpus=args.cpus_per_trial,
                max_retries=LOST_WORKER_RETRIES,
                retry_exceptions=False,
                scheduling_strategy="SPREAD",
            )
            domains = range(args.domains[0], args.domains[1] + 1)
            # Seed-major order: every cell has trials early, so a stopped sweep still maps.
            order = sorted(
                range(len(self.batches)),
                key=lambda b: (self.batches[b].seeds[0], self.batches[b].specs[0].cell),
            )
            refs = {task.remote(self.batches[b], domains, self.trial): b for b in order}
            try:
                while refs:
                    ready, _ = ray.wait(list(refs), num_returns=1, timeout=5.0)
                    if ready:
                        self.collect(ray, refs, ready)
                        self.write_index()
                    if refs:
                        self.progress(sorted(refs.values()))
            except KeyboardInterrupt:
                sys.stderr.write("\n[run_trials] interrupted: stopping the running trials\n")
                for ref in refs:
                    ray.cancel(ref)
                ready, _ = ray.wait(list(refs), num_returns=len(refs), timeout=90.0)
                self.collect(ray, refs, ready)
                for b in refs.values():
                    for i in self.batch_records[b]:
                        self.records[i] = replace(
                            self.records[i], status="interrupted", reason="the run was interrupted"
                        )
                refs.clear()
        finally:
            self.write_index()
            self.progress([], final=True)
            ray.shutdown()
        return self.records


def _clock(seconds: float) -> str:
    minutes, secs = divmod(int(round(seconds)), 60)
    return f"{minutes}:{secs:02d}"


def _domain_range(text: str) -> tuple[int, int]:
    low, _, high = text.partition("-")
    return int(low), int(high or low)


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="run_trials",
        description="Run seeded trials of a scenario (or of every cell of a "
        "parameter sweep) through the bringup as Ray tasks, one bag per trial; writes "
        "<output>/trials.json.",
    )
    parser.add_argument("--scenario", default="platform", choices=SCENARIOS)
    parser.add_argument("--trials", type=int, default=20, help="seeds (trials per cell)")
    parser.add_argument("--first-seed", type=int, default=1, help="seeds are first..first+N-1")
    parser.add_argument(
        "--sweep",
        action="append",
        default=[],
        metavar="NAME=V1,V2,...",
        help="swept parameter: a simulator world parameter (box_mass, "
        "floor_friction, start_distance, scan_noise, ...) or NODE:PARAM of a node "
        "of the graph (policy:..., controller:...); repeat for a grid",
    )
    parser.add_argument(
        "--trials-per-graph",
        type=int,
        default=None,
        metavar="K",
        help="trials of a cell run one after the other in one graph (one Ray task); default: "
        "the cell's trials / workers, so each worker starts one graph per cell",
    )
    parser.add_argument(
        "--cpus-per-trial",
        type=float,
        default=DEFAULT_CPUS_PER_TRIAL,
        help=f"Ray CPUs each trial reserves (default {DEFAULT_CPUS_PER_TRIAL})",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local Ray instance: trials at the same time (its CPUs are workers x "
        "cpus-per-trial; default: this machine's CPUs / cpus-per-trial)",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="an existing Ray cluster (host:port or ray://...) instead of a local "
        "instance; its nodes must share --output",
    )
    parser.add_argument(
        "--dashboard",
        action="store_true",
        help="local Ray instance: start Ray's dashboard (on localhost)",
    )
    parser.add_argument(
        "--domains",
        type=_domain_range,
        default=(DOMAINS.start, DOMAINS.stop - 1),
        metavar="LOW-HIGH",
        help="ROS_DOMAIN_IDs the trials of a host take from "
        f"(default {DOMAINS.start}-{DOMAINS.stop - 1})",
    )
    parser.add_argument(
        "--timeout",
        type=float,
        default=300.0,
        help="wall seconds a trial may take once its nodes are up",
    )
    parser.add_argument(
        "--real-time-factor",
        type=float,
        default=None,
        help="simulator real-time factor (default: the scenario's)",
    )
    parser.add_argument("--output", type=Path, required=True, help="folder for the trials")
    parser.add_argument(
        "--params-file",
        action="append",
        default=[],
        type=Path,
        metavar="FILE",
        help="passed to every bringup (a ROS parameters file; repeatable, later wins)",
    )
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NODE:NAME:=VALUE",
        help="passed to every bringup (repeatable)",
    )
    parser.add_argument(
        "--bringup-arg",
        action="append",
        default=[],
        help="extra argument passed to every bringup as is (repeat for each)",
    )
    args = parser.parse_args(argv)
    if args.trials < 1 or args.cpus_per_trial <= 0:
        parser.error("--trials must be at least 1 and --cpus-per-trial positive")
    if args.trials_per_graph is not None and args.trials_per_graph < 1:
        parser.error("--trials-per-graph must be at least 1")
    if args.address is not None and (args.workers is not None or args.dashboard):
        parser.error("--workers and --dashboard are for the local instance; a cluster has its own")
    if args.workers is None:
        args.workers = max(1, int((os.cpu_count() or 1) // args.cpus_per_trial))
    if args.workers < 1:
        parser.error("--workers must be at least 1")
    low, high = args.domains
    if not 0 <= low <= high <= 232:
        parser.error("--domains must lie in 0-232")
    try:
        args.sweep = parse_sweep(args.sweep, args.scenario)
    except ValueError as error:
        parser.error(str(error))
    return args


def _interrupt(_signum, _frame) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> None:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    # SIGTERM too stops the running trials cleanly (and SIGINT even when started in background).
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        records = TrialRunner(args).run()
    except RayStartError as error:
        print(f"run_trials: error: {error}", file=sys.stderr)
        sys.exit(1)
    ok = sum(r.status == "succeeded" for r in records)
    print(f"{ok}/{len(records)} trials succeeded; index: {args.output.resolve() / 'trials.json'}")
    paces = [r.achieved_rtf for r in records if r.achieved_rtf > 0.0]
    if paces:
        print(
            f"achieved real-time factor per trial: {min(paces):.1f}x-{max(paces):.1f}x "
            f"(median {sorted(paces)[len(paces) // 2]:.1f}x)"
        )
    for r in records:
        where = f" {r.parameters}" if r.parameters else ""
        if r.status != "succeeded":
            print(f"  seed {r.seed}{where}: {r.status}: {r.reason}")
    sys.exit(0 if ok == len(records) else 1)


if __name__ == "__main__":
    # Run from the imported module, not __main__: Ray's workers import the task function by name.
    from palm_bringup.trials import main as imported_main

    imported_main()
