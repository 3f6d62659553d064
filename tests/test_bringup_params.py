"""bringup --params-file / --param as ros2 launch users expect them (later file wins, --param wins
over files, unknown nodes and parameters refused with the reason) and --foxglove's relay."""

from __future__ import annotations

import socket
import sys
from pathlib import Path

import pytest
import yaml

from palm_bringup.graph import load_graph
from palm_bringup.params_cli import WILDCARD, read_params_file, requested
from palm_common.process import wait_until

sys.path.insert(0, str(Path(__file__).parent))
from test_bringup import Bringup  # noqa: E402


def _file(tmp_path: Path, name: str, content) -> Path:
    path = tmp_path / name
    path.write_text(content if isinstance(content, str) else yaml.safe_dump(content))
    return path


def test_files_are_checked_before_anything_starts(tmp_path):
    specs = load_graph("platform")
    good = _file(
        tmp_path,
        "good.yaml",
        {
            "sim_bridge": {"ros__parameters": {"scan_rate": 4.0, "a": {"b": 1}}},
            "/**": {"ros__parameters": {"box_mass": 2.0}},
        },
    )
    assert read_params_file(good, specs) == {
        "sim_bridge": {"scan_rate", "a.b"},
        WILDCARD: {"box_mass"},
    }
    assert requested([good], {"policy": {"reach_timeout": "40.0"}}, specs)["refining_policy"] == {
        "reach_timeout"
    }
    for content, reason in (
        ({"nobody": {"ros__parameters": {"x": 1}}}, "no node 'nobody'"),
        ({"sim_bridge": {"x": 1}}, "no ros__parameters"),
        ("[1, 2]", "expected a mapping"),
        ("a: [", "while parsing"),
    ):
        with pytest.raises(ValueError, match=reason):
            read_params_file(_file(tmp_path, "bad.yaml", content), specs)
    with pytest.raises(ValueError, match="missing.yaml"):
        read_params_file(tmp_path / "missing.yaml", specs)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.ros
def test_later_files_win_param_wins_over_files_and_foxglove_listens(tmp_path):
    import rclpy
    from rcl_interfaces.srv import GetParameters

    first = _file(
        tmp_path,
        "first.yaml",
        {"sim_bridge": {"ros__parameters": {"scan_rate": 4.0, "tf_rate": 2.0}}},
    )
    second = _file(
        tmp_path, "second.yaml", {"/sim_bridge": {"ros__parameters": {"scan_rate": 8.0}}}
    )
    port = _free_port()
    bringup = Bringup(
        [
            "--scenario",
            "platform",
            "--nodes",
            "sim",
            "--no-record",
            "--duration",
            "60",
            "--params-file",
            str(first),
            "--params-file",
            str(second),
            "--param",
            "sim:tf_rate:=5.0",
            "--foxglove",
            str(port),
        ],
        tmp_path,
    )
    node = None
    try:
        # the test's node joins after the start: the bringup refuses a domain with other nodes
        assert bringup.wait_for(r"is up", 90.0), bringup.text
        rclpy.init()
        node = rclpy.create_node("params_test")
        client = node.create_client(GetParameters, "/sim_bridge/get_parameters")
        assert client.wait_for_service(timeout_sec=20.0)
        future = client.call_async(GetParameters.Request(names=["scan_rate", "tf_rate"]))
        rclpy.spin_until_future_complete(node, future, timeout_sec=20.0)
        assert [v.double_value for v in future.result().values] == [8.0, 5.0]
        assert "started foxglove_relay" in bringup.text

        def listening() -> bool:
            with socket.socket() as s:
                return s.connect_ex(("127.0.0.1", port)) == 0

        assert wait_until(listening, 30.0), bringup.text
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        bringup.process.send_signal(2)
        bringup.finish()


@pytest.mark.ros
def test_an_unknown_parameter_is_refused_with_what_the_node_has(tmp_path):
    typo = _file(tmp_path, "typo.yaml", {"sim_bridge": {"ros__parameters": {"scan_rat": 4.0}}})
    bringup = Bringup(
        [
            "--scenario",
            "platform",
            "--nodes",
            "sim",
            "--no-record",
            "--duration",
            "60",
            "--params-file",
            str(typo),
        ],
        tmp_path,
    )
    assert bringup.finish(120.0) == 2, bringup.text
    assert "node 'sim_bridge' has no parameter 'scan_rat' (it has: " in bringup.text
    assert "scan_rate" in bringup.text


def test_run_trials_passes_files_and_params_on_to_every_bringup(tmp_path):
    from palm_bringup.trials import TrialRunner, parse_args

    params = _file(tmp_path, "p.yaml", {"sim_bridge": {"ros__parameters": {"scan_rate": 4.0}}})
    args = parse_args(
        [
            "--output",
            str(tmp_path / "out"),
            "--trials",
            "1",
            "--params-file",
            str(params),
            "--param",
            "sim:tf_rate:=5.0",
            "--sweep",
            "box_mass=1.0,2.0",
        ]
    )
    command = TrialRunner(args).bringup_arguments({"box_mass": "2.0"})
    files = [command[i + 1] for i, a in enumerate(command) if a == "--params-file"]
    assert files[0] == str(params.resolve())
    params_given = [command[i + 1] for i, a in enumerate(command) if a == "--param"]
    assert params_given == ["sim:tf_rate:=5.0"]
    # the swept box mass is a task quantity: every node gets it, in a /** file after the user's
    task = yaml.safe_load(Path(files[1]).read_text())
    assert len(files) == 2 and task == {"/**": {"ros__parameters": {"box_mass": 2.0}}}
