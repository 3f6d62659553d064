"""Parameters from the bringup's command line, as `ros2 launch` users give them.

`--params-file FILE` (any number) goes to every node after the scenario's own file, so a later
file wins, as with `ros2 launch ... --params-file`; `--param NODE:NAME:=VALUE` wins over all
files. A file is checked before anything starts (YAML, `ros__parameters` sections, sections named
after nodes of the graph or `/**`); whether each parameter exists is only known to the node that
declares it, so once the nodes are up the bringup asks each one (its list_parameters service) and
refuses the run, with the names the node has, when one was never declared: rclpy would ignore it
silently and the trial would run without the change.
"""

from __future__ import annotations

import time
from pathlib import Path

import yaml

from palm_bringup.graph import NodeSpec

WILDCARD = "/**"


def read_params_file(path: Path, specs: list[NodeSpec]) -> dict[str, set[str]]:
    """Parameter names by node name (WILDCARD for `/**`) that a ROS parameters file sets;
    ValueError naming the file and the problem when it is not one or names a node not started."""
    try:
        content = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as error:
        raise ValueError(f"--params-file '{path}': {error}") from None
    if not isinstance(content, dict):
        raise ValueError(
            f"--params-file '{path}': expected a mapping of node names to ros__parameters"
        )
    names = {spec.name for spec in specs}
    out: dict[str, set[str]] = {}
    for key, section in content.items():
        node = WILDCARD if key == WILDCARD else str(key).lstrip("/")
        if node != WILDCARD and node not in names:
            raise ValueError(
                f"--params-file '{path}': no node '{key}' in this graph (its nodes: "
                f"{sorted(names)})"
            )
        if not isinstance(section, dict) or not isinstance(section.get("ros__parameters"), dict):
            raise ValueError(
                f"--params-file '{path}': section '{key}' has no ros__parameters mapping"
            )
        out.setdefault(node, set()).update(_flatten(section["ros__parameters"]))
    return out


def normalized_copies(files: list[Path], folder: Path) -> list[Path]:
    """Copies of the user's files in `folder` with every node section named as the scenario file
    names it (`sim_bridge`, not `/sim_bridge`). rclpy applies the sections matching a node in the
    order their names first appeared, so `/sim_bridge` in a user file would otherwise beat a later
    file's (and --param's) `sim_bridge`: with one spelling, later always wins."""
    folder.mkdir(parents=True, exist_ok=True)
    copies = []
    for i, path in enumerate(files):
        content = yaml.safe_load(Path(path).read_text())
        merged: dict = {}
        for key, section in content.items():
            node = WILDCARD if key == WILDCARD else str(key).lstrip("/")
            merged.setdefault(node, {"ros__parameters": {}})["ros__parameters"].update(
                section["ros__parameters"]
            )
        copy = folder / f"{i:02d}_{Path(path).name}"
        copy.write_text(yaml.safe_dump(merged, sort_keys=False))
        copies.append(copy)
    return copies


def _flatten(parameters: dict, prefix: str = "") -> set[str]:
    """Dotted names of nested parameter mappings, as ROS reads them."""
    names: set[str] = set()
    for key, value in parameters.items():
        name = f"{prefix}{key}"
        names |= _flatten(value, name + ".") if isinstance(value, dict) else {name}
    return names


def requested(
    files: list[Path], overrides: dict[str, dict[str, str]], specs: list[NodeSpec]
) -> dict[str, set[str]]:
    """Every parameter name the user set, by node name (WILDCARD: any node), from the files and
    from the `--param` overrides (keyed by graph key)."""
    out: dict[str, set[str]] = {}
    for path in files:
        for node, names in read_params_file(path, specs).items():
            out.setdefault(node, set()).update(names)
    by_key = {spec.key: spec.name for spec in specs}
    for key, values in overrides.items():
        out.setdefault(by_key[key], set()).update(values)
    return out


def undeclared(probe, wanted: dict[str, set[str]], nodes: list[str], timeout: float) -> list[str]:
    """The user's parameters that the started `nodes` do not declare, one reason each (empty:
    all exist); a `/**` name must be declared by at least one of them. `probe` is the bringup's
    GraphProbe (its node calls each node's list_parameters)."""
    from rcl_interfaces.srv import ListParameters

    declared: dict[str, set[str]] = {}
    for target in nodes if WILDCARD in wanted else [n for n in nodes if n in wanted]:
        client = probe.node.create_client(ListParameters, f"/{target}/list_parameters")
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise TimeoutError(
                    f"node '{target}' offers no list_parameters within {timeout:.0f} s"
                )
            future = client.call_async(ListParameters.Request())
            deadline = time.monotonic() + timeout
            while not future.done() and time.monotonic() < deadline:
                probe.spin_for(0.05)
            if not future.done():
                raise TimeoutError(
                    f"node '{target}' did not list its parameters within {timeout:.0f} s"
                )
            declared[target] = set(future.result().result.names)
        finally:
            probe.node.destroy_client(client)
    reasons = []
    for name, names in sorted(wanted.items()):
        if name == WILDCARD:
            known = set().union(*declared.values())
            reasons += [
                f"no node declares parameter '{p}' (set under /**)" for p in sorted(names - known)
            ]
        else:
            reasons += [
                f"node '{name}' has no parameter '{p}' (it has: "
                f"{', '.join(sorted(declared[name]))})"
                for p in sorted(names - declared[name])
            ]
    return reasons
