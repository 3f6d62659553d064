"""The node graph of a scenario, started one way for the bringup, the tests and the benchmarks.

`start_graph` runs the scenario's nodes (config/graph.yaml) with the shipped configuration (the
scenario's one parameter file, config/<scenario>.yaml) plus per-node overrides, so a test or a
benchmark runs exactly what the main job runs, with only what it says changed.
"""

from __future__ import annotations

import os
import resource
import signal
import threading
from dataclasses import dataclass
from pathlib import Path

import yaml
from ament_index_python.packages import get_package_share_directory

from palm_common.process import NodeProcess, isolated_environment, stop_all, wait_all

SCENARIOS = ("corner", "platform")


@dataclass(frozen=True)
class NodeSpec:
    """A node of the graph and what proves it is up (topics it publishes, services it serves)."""

    key: str
    package: str
    executable: str
    name: str
    ready_topics: tuple[str, ...] = ()
    ready_services: tuple[str, ...] = ()


RECORDER = NodeSpec("recorder", "palm_bags", "bag_record", "bag_recorder")
# the live view (`bringup --foxglove`): every topic to the Foxglove app over a local WebSocket
FOXGLOVE_RELAY = NodeSpec("foxglove", "palm_bags", "foxglove_relay", "foxglove_relay")


# the latched topics a trial's bag needs when the recorder splits between trials (the policy's
# latched state and result are the last trial's: a new bag begins without them)
REPEATED_LATCHED = ("/robot_description", "/tf_static=10")


def recorder_arguments(bag: Path) -> list[str]:
    """The recorder's command line: every topic to `bag`, logged on sim time."""
    repeat = [arg for topic in REPEATED_LATCHED for arg in ("--repeat-transient-local", topic)]
    return ["-o", str(bag), "--all", "--use-sim-time", *repeat]


def _config_dir() -> Path:
    return Path(get_package_share_directory("palm_bringup")) / "config"


def load_graph(scenario: str) -> list[NodeSpec]:
    """The nodes of a scenario, in start order, from palm_bringup/config/graph.yaml."""
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario '{scenario}' (choose from {', '.join(SCENARIOS)})")
    graph = yaml.safe_load((_config_dir() / "graph.yaml").read_text())
    specs = []
    for key in graph["scenarios"][scenario]:
        entry = graph["nodes"][key]
        specs.append(
            NodeSpec(
                key=key,
                package=entry["package"],
                executable=entry["executable"],
                name=entry["name"],
                ready_topics=tuple(entry.get("ready_topics", ())),
                ready_services=tuple(entry.get("ready_services", ())),
            )
        )
    return specs


def scenario_file(scenario: str) -> Path:
    """The scenario's one parameter file: the task under `/**`, then each node's own section."""
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario '{scenario}' (choose from {', '.join(SCENARIOS)})")
    return _config_dir() / f"{scenario}.yaml"


def scenario_parameters(scenario: str, node_name: str) -> dict:
    """What a node of the scenario is given: the shared `/**` values, then its own section's."""
    config = yaml.safe_load(scenario_file(scenario).read_text())
    return {
        **config.get("/**", {}).get("ros__parameters", {}),
        **config.get(node_name, {}).get("ros__parameters", {}),
    }


class ChildDied(RuntimeError):
    """A child node exited while the graph was supposed to be running."""

    def __init__(self, label: str, code: int):
        how = (
            f"was killed by {signal.Signals(-code).name}"
            if code < 0
            else f"exited with code {code}"
        )
        super().__init__(f"node '{label}' {how}")
        self.label = label
        self.code = code


class Graph:
    """Started children; stops the nodes together, then the recorder (it records their last words).

    A context manager: leaving the `with` block stops everything it started.
    """

    def __init__(self, env: dict, log_dir: Path, quiet: bool = False, gated: bool = False):
        self.env = env
        self.log_dir = log_dir
        self.quiet = quiet
        self.gated = gated  # children wait for open_gates() before joining the graph
        self.children: list[NodeProcess] = []
        self.nodes: dict[str, NodeProcess] = {}  # by graph key

    def start(
        self,
        spec: NodeSpec,
        params_files: list[Path],
        arguments: list[str] | None = None,
        parameters: dict | None = None,
    ) -> NodeProcess:
        child = NodeProcess(
            package=spec.package,
            executable=spec.executable,
            name=spec.name,
            params_files=params_files,
            parameters=parameters or {},
            arguments=arguments or [],
            env=self.env,
            log_path=self.log_dir / f"{spec.name}.log",
            gated=self.gated,
        )
        self.children.append(child.start())
        self.nodes[spec.key] = child
        if not self.quiet:
            print(f"[bringup] started {spec.name} (pid {child.process.pid})", flush=True)
        return child

    @property
    def joined(self) -> bool:
        """Whether the children may be on the graph (started ungated, or their gates opened)."""
        return not self.gated

    def at_gates(self) -> bool:
        """Whether every child is done importing (at its gate, through it, or gone)."""
        return all(child.at_gate() for child in self.children)

    def open_gates(self) -> None:
        """Let every gated child join the graph; children started from now on are not gated."""
        for child in self.children:
            child.open_gate()
        self.gated = False

    def cpu_seconds(self) -> float:
        """CPU seconds used so far by this process and every child it started, stopped ones
        included (a reaped child's time moves from /proc into RUSAGE_CHILDREN)."""
        total = sum(
            getattr(resource.getrusage(who), field)
            for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)
            for field in ("ru_utime", "ru_stime")
        )
        tick = os.sysconf("SC_CLK_TCK")
        for child in self.children:
            if child.process is None or child.process.returncode is not None:
                continue
            try:
                fields = Path(f"/proc/{child.process.pid}/stat").read_text().rsplit(")", 1)[1]
            except OSError:
                continue  # gone this instant; its time is in RUSAGE_CHILDREN once reaped
            utime, stime = fields.split()[11:13]
            total += (int(utime) + int(stime)) / tick
        return total

    def check_alive(self) -> None:
        for child in self.children:
            code = child.poll()
            if code is not None:
                raise ChildDied(child.label, code)

    def stop(self, grace: float = 10.0, recorder_lag: float | None = None) -> None:
        """The nodes get `grace` seconds after SIGINT (then SIGTERM for a fifth of it, SIGKILL);
        the recorder its full 10 s, so the bag is closed complete. The recorder is told to stop
        once the nodes are gone (the bag holds their last messages), or with `recorder_lag` at
        most that many seconds after them: when a child died, the bag closes while the nodes go
        instead of after them (the close is the longest step: 0.3-1.5 s), and the nodes get
        SIGTERM, not SIGINT (the simulator then waits for no acknowledgement from a recorder
        that may be the dead child), then SIGKILL after `grace`."""
        recorders = [c for c in self.children if c.label == RECORDER.name]
        nodes = [c for c in self.children if c not in recorders]
        if recorder_lag is None:
            stop_all(nodes, grace, min(3.0, grace / 5))
            stop_all(recorders)
            return

        def close_bag() -> None:
            wait_all(nodes, recorder_lag)
            stop_all(recorders)

        closing = threading.Thread(target=close_bag, name="close_bag")
        closing.start()
        stop_all(nodes, grace, first=signal.SIGTERM)
        closing.join()

    def __enter__(self) -> "Graph":
        return self

    def __exit__(self, *_exc) -> None:
        self.stop()


def start_graph(
    scenario: str,
    log_dir: Path,
    overrides: dict[str, dict] | None = None,
    nodes: list[str] | None = None,
    env: dict | None = None,
    record: Path | None = None,
    params_files: list[Path] | None = None,
    quiet: bool = True,
    gated: bool = False,
) -> Graph:
    """Start the scenario's nodes with the shipped configuration plus `overrides` (by graph key:
    {"sim": {"seed": 3}}), optionally only the `nodes` keys, optionally recording every topic to
    `record` (the recorder first, so it is subscribed when the streams begin). `params_files`
    replaces the scenario's file (a later file wins, as with ros2 launch). Nothing is waited for:
    the caller decides what "up" means. `gated`: the children import and then wait for
    `Graph.open_gates()` before joining the graph. Raises ValueError for an unknown node key."""
    specs = load_graph(scenario)
    keys = [spec.key for spec in specs]
    unknown = sorted((set(nodes or ()) | set(overrides or ())) - set(keys))
    if unknown:
        raise ValueError(
            f"unknown node(s) {unknown} for scenario '{scenario}' (choose from {keys})"
        )
    graph = Graph(
        env if env is not None else isolated_environment(), log_dir, quiet=quiet, gated=gated
    )
    try:
        if record is not None:
            graph.start(RECORDER, [], arguments=recorder_arguments(record))
        for spec in specs:
            if nodes is None or spec.key in nodes:
                graph.start(
                    spec,
                    params_files or [scenario_file(scenario)],
                    parameters=(overrides or {}).get(spec.key),
                )
    except BaseException:
        graph.stop()
        raise
    return graph
