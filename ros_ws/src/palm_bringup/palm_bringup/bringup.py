"""Bringup: the node graph of a scenario as child processes, a recorded bag, and a trial.

`launch` is not available from PyPI, so this script does its job: it starts each node with the
scenario's parameters file, waits until each is up (its topics or services are visible), records
every topic to an MCAP bag, optionally runs one trial through `/refining_policy/start` and prints
its summary, and always stops every child: on completion, on Ctrl-C / SIGTERM, and when any child
dies (then it names the node and its exit code and exits non-zero).
"""

from __future__ import annotations

import argparse
import faulthandler
import json
import os
import signal
import sys
import time
from pathlib import Path

from palm_bringup.graph import (
    FOXGLOVE_RELAY,
    RECORDER,
    SCENARIOS,
    ChildDied,
    Graph,
    NodeSpec,
    load_graph,
    scenario_file,
    start_graph,
)
from palm_bringup.params_cli import normalized_copies, requested, undeclared
from palm_bags.bag_format import BagError
from palm_bags.bag_reader import BagReader
from palm_bags.bag_reindex import (
    reindex_unclosed,
)  # imported here: 2 s on a loaded machine, not at exit
from palm_common.process import exit_now, isolated_environment

# s the nodes get after SIGTERM once a child died: the graph is broken and the robot already told
# to stop, so a slow clean shutdown is not waited for (the recorder still closes its bag)
DEAD_CHILD_GRACE = 0.6
# s after the nodes' SIGTERM that the recorder gets its SIGINT once a child died: their last
# messages (and a repair of one it missed: the writers heartbeat every 0.1 s) reach it, and its
# close, the longest step, overlaps their shutdown
DEAD_CHILD_RECORDER_LAG = 0.2
# s the zero /cmd_vel waits for its acknowledgements before the nodes are stopped
STOP_ACK_WAIT = 0.2
# the policy's refusals while it has not heard every stream yet (worth asking again)
NOT_READY_YET = ("no recent data", "no /robot_description received yet")
# s of discovery before looking for other nodes on the domain: at load average 23 on the 2 cores a
# plain node on the domain was first seen after 1.4 s (1 s let the bringup start next to it)
DISCOVERY_WAIT = 3.0
# s of discovery more once the gated children are done importing: their imports take the cores
# the probe's discovery needs (once a node on the domain went unseen for the whole 3 s)
DISCOVERY_AFTER_IMPORTS = 1.0
# s after which a stop still running prints every thread's traceback: longer than its bounded
# steps (10 s for the nodes' SIGINT, 2 s SIGTERM, 3 s SIGKILL, the recorder's as much again)
STOP_WATCH = 40.0
# s the probe's leaving the graph may take before the bringup ends without it (exit code 1,
# with every thread's traceback; the summary and the bag are written by then)
PROBE_CLOSE_WATCH = 10.0
# s between two /refining_policy/start calls while the policy has not heard every stream yet
# (its controller status comes at 20 Hz sim once the controller has the robot and joint states)
START_RETRY = 0.25


def parameter_overrides(entries: list[str], specs: list[NodeSpec]) -> dict[str, dict[str, str]]:
    """`--param NODE:NAME:=VALUE` entries by node key (NODE: a key of config/graph.yaml or a name).

    The value stays text: the node reads it as ROS reads any `-p NAME:=VALUE` (YAML), so a float
    parameter needs 2.0, not 2. A node outside the started graph is an error, not a silent no-op.
    """
    keys = {spec.name: spec.key for spec in specs} | {spec.key: spec.key for spec in specs}
    overrides: dict[str, dict[str, str]] = {}
    for entry in entries:
        node, _, rest = entry.partition(":")
        name, assign, value = rest.partition(":=")
        if not (node and name and assign):
            raise ValueError(f"--param '{entry}': expected NODE:NAME:=VALUE")
        if node not in keys:
            raise ValueError(
                f"--param '{entry}': no node '{node}' in this graph (choose from {sorted(keys)})"
            )
        overrides.setdefault(keys[node], {})[name] = value
    return overrides


def is_hidden(name: str, namespace: str) -> bool:
    """Hidden nodes (a name part starting with '_', as the ros2 daemon's and tools' are) are
    not another graph: they answer no topic or service of ours."""
    return any(part.startswith("_") for part in [*namespace.split("/"), name] if part)


class GraphProbe:
    """A small rclpy node in the bringup process that watches the graph and drives the trial."""

    def __init__(self):
        import rclpy
        from geometry_msgs.msg import Twist
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String

        from palm_common.qos import COMMAND_QOS

        rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.rclpy = rclpy
        self.node = rclpy.create_node("bringup")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.result: str | None = None
        self.states: list[str] = []
        self.clients: dict[str, object] = {}  # service name: its client (`call`)
        latched = QoSProfile(
            depth=10,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        self.node.create_subscription(String, "/refining_policy/result", self._on_result, latched)
        self.node.create_subscription(String, "/refining_policy/state", self._on_state, latched)
        # made now, not on the stop path (a new writer matches the known readers at once, so the
        # zero command reached the simulator either way; this only saves its making on the way)
        self.cmd_vel = self.node.create_publisher(Twist, "/cmd_vel", COMMAND_QOS)
        self.twist = Twist

    def _on_result(self, msg) -> None:
        self.result = msg.data

    def _on_state(self, msg) -> None:
        if not self.states or self.states[-1] != msg.data:
            self.states.append(msg.data)
            print(f"[bringup] state: {msg.data}", flush=True)

    def spin_for(self, seconds: float) -> None:
        self.executor.spin_once(timeout_sec=seconds)

    def is_up(self, spec: NodeSpec) -> bool:
        topics = {name for name, _ in self.node.get_topic_names_and_types()}
        services = {name for name, _ in self.node.get_service_names_and_types()}
        published = all(
            t in topics and self.node.count_publishers(t) > 0 for t in spec.ready_topics
        )
        return published and all(s in services for s in spec.ready_services)

    def other_nodes(self) -> list[str]:
        """Nodes of other processes already on this domain (DDS discovery has to have run)."""
        own = self.node.get_fully_qualified_name()
        return sorted(
            f"{ns.rstrip('/')}/{name}"
            for name, ns in self.node.get_node_names_and_namespaces()
            if f"{ns.rstrip('/')}/{name}" != own and not is_hidden(name, ns)
        )

    def published_by(self, node_name: str) -> list[str]:
        """The topics the node named `node_name` publishes (as discovered so far)."""
        return sorted(
            topic
            for topic, _ in self.node.get_topic_names_and_types()
            if any(
                info.node_name == node_name
                for info in self.node.get_publishers_info_by_topic(topic)
            )
        )

    def subscribed_by(self, node_name: str, topics: list[str]) -> bool:
        """Whether the node named `node_name` subscribes to every topic in `topics`."""
        return all(
            any(
                info.node_name == node_name
                for info in self.node.get_subscriptions_info_by_topic(topic)
            )
            for topic in topics
        )

    def call(self, service_type, service: str, request, timeout: float):
        """The service's answer, or TimeoutError when it is not there or does not answer.

        One client per service for the probe's life, as a ROS node keeps its clients: a new
        client is two new DDS endpoints that the server (and every other node) must discover
        before an answer can reach it, which took seconds under heavy load. A batch makes six
        calls per trial; at load 30-60 one /sim/pause through a client made for it went
        unanswered for 30 s (docs/bringup.md, "Several trials in one graph")."""
        client = self.clients.get(service)
        if client is None:
            client = self.clients[service] = self.node.create_client(service_type, service)
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f"service {service} not available after {timeout:.0f} s")
        future = client.call_async(request)
        deadline = time.monotonic() + timeout
        while not future.done() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.1)
        if not future.done():
            client.remove_pending_request(future)  # a late answer is not the next call's
            raise TimeoutError(f"service {service} did not answer within {timeout:.0f} s")
        return future.result()

    def call_trigger(self, service: str, timeout: float) -> tuple[bool, str]:
        from std_srvs.srv import Trigger

        try:
            answer = self.call(Trigger, service, Trigger.Request(), timeout)
        except TimeoutError as error:
            return False, str(error)
        return answer.success, answer.message

    def set_parameter(self, node_name: str, name: str, value, timeout: float) -> None:
        """Sets one parameter of a node; RuntimeError with the node's reason if it refuses."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        request = SetParameters.Request(
            parameters=[Parameter(name, value=value).to_parameter_msg()]
        )
        (result,) = self.call(
            SetParameters, f"/{node_name}/set_parameters", request, timeout
        ).results
        if not result.successful:
            raise RuntimeError(f"{node_name} refused {name} = {value}: {result.reason}")

    def stop_robot(self) -> None:
        """Zero /cmd_vel, before the children are stopped: a base whose controller died would
        otherwise drive on until the simulator's cmd_vel_timeout."""
        self.cmd_vel.publish(self.twist())
        self.cmd_vel.wait_for_all_acked(self.rclpy.duration.Duration(seconds=STOP_ACK_WAIT))

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def run_graph(
    probe: GraphProbe,
    graph: Graph,
    seconds: float | None,
    until=None,
    timeout_message: str | None = None,
) -> None:
    """Spin the probe while every child lives, until `until()` holds or `seconds` pass.

    With `timeout_message`, running out of time is an error; without it, it is the normal end.
    `seconds=None` runs until `until()` holds (or forever, until a signal or a dying child).
    """
    deadline = None if seconds is None else time.monotonic() + seconds
    while until is None or not until():
        graph.check_alive()
        if deadline is not None and time.monotonic() > deadline:
            if timeout_message:
                raise TimeoutError(timeout_message)
            return
        probe.spin_for(0.1)


def wait_up(probe: GraphProbe, graph: Graph, spec: NodeSpec, timeout: float) -> None:
    run_graph(
        probe,
        graph,
        timeout,
        lambda: probe.is_up(spec),
        f"node '{spec.name}' not up after {timeout:.0f} s (waiting for topics "
        f"{list(spec.ready_topics)} and services {list(spec.ready_services)})",
    )
    print(f"[bringup] {spec.name} is up", flush=True)


def wait_domain_free(probe: GraphProbe, graph: Graph, timeout: float, imports: float) -> None:
    """Refuses to start on a domain where another graph runs: its nodes would answer ours.

    Discovery gets DISCOVERY_WAIT seconds first, then until the gated children are done importing
    (at most `imports` seconds), then DISCOVERY_AFTER_IMPORTS more. Nodes of a process that was
    killed stay discoverable until their DDS lease runs out (Fast DDS: 20 s), hence the wait of
    up to `timeout` before refusing.
    """
    run_graph(probe, graph, DISCOVERY_WAIT)
    run_graph(
        probe,
        graph,
        imports,
        graph.at_gates,
        f"the nodes did not finish importing within {imports:.0f} s",
    )
    run_graph(probe, graph, DISCOVERY_AFTER_IMPORTS)
    if not probe.other_nodes():
        return
    print(
        f"[bringup] waiting up to {timeout:.0f} s for ROS_DOMAIN_ID "
        f"{os.environ.get('ROS_DOMAIN_ID', '0')} to be free (nodes there: {probe.other_nodes()})",
        flush=True,
    )
    run_graph(
        probe,
        graph,
        timeout,
        lambda: not probe.other_nodes(),
        f"ROS_DOMAIN_ID {os.environ.get('ROS_DOMAIN_ID', '0')} is in use by {probe.other_nodes()}: "
        "another graph runs there; stop it or choose another --domain-id",
    )


def start_trial(probe: GraphProbe, graph: Graph, timeout: float) -> None:
    """Calls /refining_policy/start, asking again while the policy has not heard every stream yet.

    Nodes count as up when their topics exist; on a loaded machine the policy may not have heard
    every stream (or the latched robot description) by then and refuses with one of
    NOT_READY_YET. Any other refusal, or still not ready after `timeout` seconds, is an error.
    """
    deadline = time.monotonic() + timeout
    while True:
        ok, message = probe.call_trigger("/refining_policy/start", timeout=30.0)
        if ok:
            return
        if not message.startswith(NOT_READY_YET) or time.monotonic() > deadline:
            raise RuntimeError(f"/refining_policy/start refused: {message}")
        run_graph(probe, graph, START_RETRY)


def non_negative(text: str) -> float:
    """A finite number >= 0 for argparse: a bad value stops the bringup before anything exists."""
    value = float(text)
    if not 0.0 <= value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return value


def domain_id(text: str) -> int:
    """A ROS_DOMAIN_ID in [0, 232] for argparse (the range Fast DDS accepts on Linux)."""
    value = int(text)
    if not 0 <= value <= 232:
        raise argparse.ArgumentTypeError(f"must be in [0, 232], got {value}")
    return value


def seed_list(text: str) -> list[int]:
    """Comma-separated distinct seeds >= 0 for argparse."""
    try:
        seeds = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got '{text}'")
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"expected distinct seeds >= 0, got '{text}'")
    return seeds


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="bringup",
        description="Start the palm pickup node graph of a scenario, record a bag, "
        "optionally run one trial, and stop everything cleanly.",
    )
    parser.add_argument("--scenario", default="platform", choices=SCENARIOS)
    parser.add_argument(
        "--nodes",
        default=None,
        help="comma-separated subset of the scenario's nodes to start "
        "(default: all of them; see config/graph.yaml)",
    )
    parser.add_argument(
        "--domain-id",
        type=domain_id,
        default=None,
        help="ROS_DOMAIN_ID for every node (default: inherited)",
    )
    parser.add_argument("--seed", type=int, default=None, help="simulator seed (trial start pose)")
    parser.add_argument(
        "--real-time-factor",
        type=non_negative,
        default=None,
        help="simulator real-time factor (0 = as fast as possible)",
    )
    parser.add_argument("--gui", action="store_true", help="PyBullet GUI instead of DIRECT")
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NODE:NAME:=VALUE",
        help="parameter override for one node (its key in config/graph.yaml or "
        "its name), e.g. sim:box_mass:=2.0; repeatable, wins over the options above",
    )
    parser.add_argument(
        "--params-file",
        action="append",
        default=[],
        type=Path,
        metavar="FILE",
        help="ROS parameters file for every node after the scenario's (sections: node "
        "names or /**); repeatable, a later file wins, --param wins over all",
    )
    parser.add_argument(
        "--foxglove",
        nargs="?",
        type=int,
        const=8765,
        default=None,
        metavar="PORT",
        help="live view: relay every topic to the Foxglove app on ws://127.0.0.1:PORT "
        "(default 8765; docs/visualization.md)",
    )
    parser.add_argument(
        "--trial", action="store_true", help="start one trial and stop when its result arrives"
    )
    parser.add_argument(
        "--seeds",
        type=seed_list,
        default=None,
        metavar="S1,S2,...",
        help="a trial per seed, one after the other in the same graph (the simulator reset "
        "between them); each trial's bag and summary in seed_NNN/ of the run folder",
    )
    parser.add_argument(
        "--trial-timeout",
        type=non_negative,
        default=600.0,
        help="wall-clock seconds to wait for the trial result",
    )
    parser.add_argument(
        "--duration",
        type=non_negative,
        default=None,
        help="without --trial: stop after this many wall-clock seconds",
    )
    parser.add_argument("--no-record", action="store_true", help="do not record a bag")
    parser.add_argument(
        "--render",
        action="store_true",
        help="after the run, draw the bag as trial.gif in the run folder (bag_render)",
    )
    parser.add_argument(
        "--output",
        type=Path,
        default=Path("runs"),
        help="folder for this run's bag, logs and summary",
    )
    parser.add_argument("--startup-timeout", type=non_negative, default=60.0)
    parser.add_argument(
        "--domain-wait",
        type=non_negative,
        default=30.0,
        help="seconds to wait for nodes already on the domain to go away before refusing to start",
    )
    parser.add_argument(
        "--drain",
        type=non_negative,
        default=0.5,
        help="wall-clock seconds the graph keeps running after the trial result (the recorder "
        "takes what DDS holds for it when it stops, so this is only the tail after the result)",
    )
    args = parser.parse_args(argv)
    if args.seeds is not None and args.seed is not None:
        parser.error("--seeds and --seed exclude each other")
    if args.seeds is not None and args.nodes is not None:
        parser.error("--seeds runs trials: it needs the whole graph (no --nodes)")
    return args


def run(args: argparse.Namespace) -> int:
    specs = load_graph(args.scenario)
    if args.nodes:
        chosen = [key.strip() for key in args.nodes.split(",") if key.strip()]
        unknown = sorted(set(chosen) - {spec.key for spec in specs})
        if unknown:
            raise ValueError(
                f"unknown node(s) {unknown} for scenario '{args.scenario}' "
                f"(choose from {[spec.key for spec in specs]})"
            )
        specs = [spec for spec in specs if spec.key in chosen]
    extra_parameters = parameter_overrides(args.param, specs)
    wanted = requested(args.params_file, extra_parameters, specs)  # files checked before any start
    env = isolated_environment(args.domain_id)  # before the run folder: a refused value leaves none
    stamp = time.strftime("%Y%m%d-%H%M%S")
    run_dir = (args.output / f"{args.scenario}-{stamp}").resolve()
    run_dir.mkdir(parents=True, exist_ok=True)
    os.environ.update(
        {k: env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID") if k in env}
    )
    graph = Graph(env, run_dir / "logs")

    stopping = {"signal": None}

    def on_signal(signum, _frame):
        stopping["signal"] = signum
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    probe = GraphProbe()
    # the trials' seeds: --seeds, one --trial (its seed may be the scenario's), or none
    seeds = args.seeds or ([args.seed] if args.trial else [])
    bag_dir = trial_folder(run_dir, seeds[0] if seeds else None, args.seeds is not None) / "bag"
    summary: dict = {"scenario": args.scenario, "run_dir": str(run_dir)}
    if args.seeds is not None:
        summary["trials"] = []
    current: dict | None = None  # the trial running, which an error ends
    grace = 10.0  # s the nodes get after SIGINT for a clean shutdown
    recorder_lag = None  # the recorder stops after the nodes
    try:
        # All nodes start at once (each copes with partners that come later: latched robot
        # description, NOT_READY_YET), so the start-up costs the slowest node's, not the sum.
        # They start gated: each imports, then waits to join the graph until discovery has shown
        # the domain free, so the check and the imports overlap (docs/bringup.md, "Start-up").
        sim = {
            name: value
            for name, value in (
                ("seed", seeds[0] if seeds else args.seed),
                ("real_time_factor", args.real_time_factor),
                ("gui", args.gui or None),
            )
            if value is not None
        }
        if not args.no_record:
            sim["start_paused"] = True  # sim time begins once the recorder has every stream
        overrides = {
            spec.key: {**(sim if spec.key == "sim" else {}), **extra_parameters.get(spec.key, {})}
            for spec in specs
        }
        graph = start_graph(
            args.scenario,
            run_dir / "logs",
            overrides,
            nodes=[spec.key for spec in specs],
            env=env,
            record=None if args.no_record else bag_dir,
            quiet=False,
            params_files=[
                scenario_file(args.scenario),
                *normalized_copies(args.params_file, run_dir / "params"),
            ],
            gated=True,
        )
        wait_domain_free(probe, graph, args.domain_wait, args.startup_timeout)
        graph.open_gates()
        if args.foxglove is not None:
            graph.start(
                FOXGLOVE_RELAY,
                [],
                arguments=["--port", str(args.foxglove)],
                parameters={"use_sim_time": "sim" in graph.nodes},
            )
        for spec in specs:
            wait_up(probe, graph, spec, args.startup_timeout)
        refused = (
            undeclared(probe, wanted, [spec.name for spec in specs], args.startup_timeout)
            if wanted
            else []
        )
        if refused:
            raise ValueError("; ".join(refused))
        if not args.no_record:
            # Nothing of the run may be missed: the simulator, started paused, steps only once
            # the recorder has every stream; so its stepping costs nothing while the other nodes
            # start (1-2 CPU-s of a corner start).
            wait_recording(probe, graph, specs, args.startup_timeout)
            if "sim" in graph.nodes:
                ok, message = probe.call_trigger("/sim/resume", timeout=30.0)
                if not ok:
                    raise RuntimeError(f"/sim/resume failed: {message}")
        print(f"[bringup] scenario '{args.scenario}' is up; logs in {graph.log_dir}", flush=True)

        if seeds:
            for number, seed in enumerate(seeds):
                folder = trial_folder(run_dir, seed, args.seeds is not None)
                current = summary if args.seeds is None else {"seed": seed, "run_dir": str(folder)}
                if args.seeds is not None:
                    summary["trials"].append(current)
                began = graph.cpu_seconds()
                if number:
                    next_trial(probe, graph, specs, seed, folder, args)
                run_trial(probe, graph, args, current)
                current["cpu_time"] = graph.cpu_seconds() - began
                if args.seeds is not None:
                    write_summary(folder, current)  # complete but for the bag, written at the end
                current = None
        else:
            run_graph(probe, graph, args.duration)
        code = 0 if all(t.get("result", {}).get("success", True) for t in trials(summary)) else 1
    except ChildDied as died:
        print(
            f"[bringup] error: {died}; stopping the other nodes "
            f"(see {graph.log_dir / (died.label + '.log')})",
            file=sys.stderr,
            flush=True,
        )
        summary["error"] = str(died)
        code = died.code if died.code > 0 else 1
        grace = DEAD_CHILD_GRACE
        recorder_lag = DEAD_CHILD_RECORDER_LAG
    except KeyboardInterrupt:
        name = signal.Signals(stopping["signal"]).name if stopping["signal"] else "SIGINT"
        print(f"[bringup] {name}: stopping all nodes", flush=True)
        summary["error"] = f"interrupted by {name}"
        code = 130
    except (TimeoutError, RuntimeError) as error:
        print(f"[bringup] error: {error}", file=sys.stderr, flush=True)
        summary["error"] = str(error)
        code = 1
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        if current is not None and "error" in summary:  # the error ended the trial running
            current["error"] = summary["error"]
        # where each thread is, should the stop take longer than it can (its steps are bounded)
        faulthandler.dump_traceback_later(STOP_WATCH)
        # the zero /cmd_vel before a clean stop; after a dead child every node gets SIGTERM at
        # once, and the simulator stops stepping with it, so none is needed (nor a wait for the
        # acknowledgement of a dead recorder's reader)
        if (
            recorder_lag is None
            and graph.joined
            and "sim" in graph.nodes
            and graph.nodes["sim"].poll() is None
        ):
            probe.stop_robot()  # (a dead simulator's reader would hold the wait to its bound)
        graph.stop(grace, recorder_lag)
        faulthandler.cancel_dump_traceback_later()
        if sys.exc_info()[1] is not None:  # leaving with an error (a refused parameter)
            close_probe(probe)

    for trial in trials(summary):
        folder = Path(trial["run_dir"])
        bag = folder / "bag"
        if not args.no_record and bag.exists():
            trial["bag"] = str(bag)
            trial["bag_reindexed"] = reindex_unclosed(bag)
            trial["bag_topics"] = bag_topic_counts(bag)
            if args.render:
                from palm_bringup.bag_render import render

                try:
                    render(bag, folder / "trial.gif", args.scenario)
                    trial["video"] = str(folder / "trial.gif")
                except ValueError as error:
                    trial["video"] = f"not rendered: {error}"
        if trial is not summary:
            write_summary(folder, trial)
    write_summary(run_dir, summary)
    print_summary(summary)
    close_probe(probe)  # last: everything is written should its DDS teardown hang
    return code


def close_probe(probe: GraphProbe) -> None:
    """The probe leaves the graph; if that hangs, the bringup ends without it, with the trace."""
    faulthandler.dump_traceback_later(PROBE_CLOSE_WATCH, exit=True)
    probe.close()
    faulthandler.cancel_dump_traceback_later()


def trial_folder(run_dir: Path, seed: int | None, several: bool) -> Path:
    """Where a trial's bag and summary go: the run's folder, or seed_NNN in it with --seeds."""
    return run_dir / f"seed_{seed:03d}" if several else run_dir


def trials(summary: dict) -> list[dict]:
    """The trials of a run's summary: those of --seeds, else the run itself."""
    return summary.get("trials", [summary])


def write_summary(folder: Path, summary: dict) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "summary.json").write_text(json.dumps(summary, indent=2))


def run_trial(probe: GraphProbe, graph: Graph, args: argparse.Namespace, trial: dict) -> None:
    """One trial through /refining_policy/start, its result and pace into `trial`, then the
    drain (the recorder takes the last messages, the result among them)."""
    probe.result, probe.states = None, []
    start_trial(probe, graph, args.startup_timeout)
    began = time.monotonic()
    run_graph(
        probe,
        graph,
        args.trial_timeout,
        lambda: probe.result is not None,
        f"no trial result after {args.trial_timeout:.0f} s",
    )
    trial["result"] = json.loads(probe.result)
    trial["trial_wall_time"] = time.monotonic() - began
    trial["achieved_rtf"] = trial["result"].get("duration", 0.0) / trial["trial_wall_time"]
    trial["states"] = probe.states
    print(
        f"[bringup] trial {'succeeded' if trial['result'].get('success') else 'failed'} "
        f"in {trial['trial_wall_time']:.1f} s ({trial['achieved_rtf']:.1f}x real time)",
        flush=True,
    )
    run_graph(probe, graph, args.drain)


def wait_recording(probe: GraphProbe, graph: Graph, specs: list[NodeSpec], timeout: float) -> None:
    """Until the recorder subscribes to every topic of the nodes and every stream of the
    simulator."""
    sim_name = next((spec.name for spec in specs if spec.key == "sim"), None)
    topics = lambda: [  # noqa: E731
        *(topic for spec in specs for topic in spec.ready_topics),
        *(probe.published_by(sim_name) if sim_name else []),
    ]
    run_graph(
        probe,
        graph,
        timeout,
        lambda: probe.subscribed_by(RECORDER.name, topics()),
        f"the recorder did not subscribe to {topics()}",
    )


def next_trial(
    probe: GraphProbe,
    graph: Graph,
    specs: list[NodeSpec],
    seed: int,
    folder: Path,
    args: argparse.Namespace,
) -> None:
    """The same graph, ready for the next trial: the simulator paused, the last trial's bag
    closed and the next one begun by the recorder (its `output` parameter), the world rebuilt
    from `seed` (sim time keeps counting; the controller holds where the reset put the
    joints), then resumed. Costs a fraction of a second where a new graph costs 10-13 CPU-s."""
    began, cpu = time.monotonic(), graph.cpu_seconds()
    ok, message = probe.call_trigger("/sim/pause", timeout=30.0)
    if not ok:
        raise RuntimeError(f"/sim/pause failed: {message}")
    if not args.no_record:  # the recorder closes this trial's bag and goes on in the next one
        probe.set_parameter(RECORDER.name, "output", str(folder / "bag"), timeout=30.0)
    sim_name = next(spec.name for spec in specs if spec.key == "sim")
    probe.set_parameter(sim_name, "seed", seed, timeout=30.0)
    ok, reset = probe.call_trigger("/sim/reset", timeout=30.0)
    if not ok:
        raise RuntimeError(f"/sim/reset for seed {seed} failed: {reset}")
    ok, message = probe.call_trigger("/sim/resume", timeout=30.0)
    if not ok:
        raise RuntimeError(f"/sim/resume failed: {message}")
    print(
        f"[bringup] next trial: {reset} (switched in {time.monotonic() - began:.1f} s, "
        f"{graph.cpu_seconds() - cpu:.1f} CPU-s)",
        flush=True,
    )


def bag_topic_counts(bag_dir: Path) -> dict[str, int] | str:
    """Messages per topic in the run's bag from its metadata.yaml (written by the recorder or
    bag_reindex), or why it could not be read. The file, not the chunks: reading every chunk
    took 0.2-1.3 s after a short run and grows with the bag."""
    try:
        metadata = BagReader(bag_dir).metadata
    except BagError as error:
        return f"unreadable: {error}"
    if metadata is None:
        return "unreadable: no metadata.yaml"
    return {
        entry["topic_metadata"]["name"]: entry["message_count"]
        for entry in sorted(
            metadata.get("topics_with_message_count") or [],
            key=lambda entry: entry["topic_metadata"]["name"],
        )
    }


def print_summary(summary: dict) -> None:
    """The run's outcome in a few lines a person reads at the end of the main job."""
    print("=" * 72)
    print(f"scenario: {summary['scenario']}")
    several = "trials" in summary
    for trial in trials(summary):
        if several:
            print(f"seed {trial['seed']}: {trial['run_dir']}")
        print_trial(trial)
    if (
        several
        and "error" in summary
        and summary["error"] != (summary["trials"] or [{}])[-1].get("error")
    ):
        print(f"error:    {summary['error']}")  # (between trials: no trial of its own)
    print(f"summary:  {summary['run_dir']}/summary.json")
    print("=" * 72, flush=True)


def print_trial(trial: dict) -> None:
    result = trial.get("result")
    if result is not None:
        verdict = "SUCCESS" if result.get("success") else f"FAILED in {result.get('failure_state')}"
        print(f"trial:    {verdict}" + (f" ({result['reason']})" if result.get("reason") else ""))
        for state, seconds in result.get("durations", {}).items():
            print(f"  {state:<24} {seconds:8.2f} s sim time")
        if "achieved_rtf" in trial:
            print(
                f"pace:     {result.get('duration', 0.0):.1f} s sim in "
                f"{trial['trial_wall_time']:.1f} s wall: {trial['achieved_rtf']:.1f}x real time"
            )
    if "error" in trial:
        print(f"error:    {trial['error']}")
    if "bag" in trial:
        print(f"bag:      {trial['bag']}  (inspect: ros2 run palm_bags bag_info {trial['bag']})")
        counts = trial["bag_topics"]
        if isinstance(counts, str):
            print(f"          {counts}")
        else:
            print(f"          {sum(counts.values())} messages on {len(counts)} topics")


def main(argv: list[str] | None = None) -> None:
    # `kill -USR1 <pid>` prints where every thread of the bringup is (a stop that hangs)
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        code = run(args)
    except ValueError as error:
        print(f"bringup: {error}", file=sys.stderr)
        sys.exit(2)
    exit_now(code)  # every child stopped, the summary written: skip the finalization


if __name__ == "__main__":
    main()
