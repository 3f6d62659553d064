"""Child node processes: the environment they get (isolation, the DDS profile, a checked domain)
and how they stop."""

import signal
import subprocess
import sys
from pathlib import Path

import pytest

from palm_common.dds_profile import PROFILE_VARIABLES
from palm_common.process import (
    START_GATE_ENV,
    NodeProcess,
    isolated_environment,
    stop_all,
    wait_for_start_gate,
    wait_until,
)


def test_children_get_localhost_discovery_the_domain_and_the_stream_profile():
    env = isolated_environment(7, base={"PATH": "/bin"})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["ROS_DOMAIN_ID"] == "7"
    profile = Path(env[PROFILE_VARIABLES[0]])
    assert profile.is_file() and "heartbeatPeriod" in profile.read_text()


@pytest.mark.parametrize("variable", PROFILE_VARIABLES)
def test_a_users_own_dds_profile_is_kept(variable):
    env = isolated_environment(None, base={variable: "/etc/my_profile.xml"})
    assert env[variable] == "/etc/my_profile.xml"
    assert not any(env.get(other) for other in PROFILE_VARIABLES if other != variable)
    assert "ROS_DOMAIN_ID" not in env


def test_an_out_of_range_domain_is_refused():
    with pytest.raises(ValueError, match="ROS_DOMAIN_ID"):
        isolated_environment(233, base={})


def _child(ignored: tuple[str, ...]) -> NodeProcess:
    """A real process that ignores the named signals and otherwise waits to be stopped."""
    script = (
        "import signal, sys, time\n"
        + "".join(f"signal.signal(signal.{name}, signal.SIG_IGN)\n" for name in ignored)
        + "print('ready', flush=True)\ntime.sleep(60)\n"
    )
    child = NodeProcess("none", "none")
    child.process = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE)
    assert child.process.stdout.readline().strip() == b"ready"  # its handlers are installed
    return child


def test_stop_all_escalates_per_child_until_every_one_has_stopped():
    polite, stubborn, deaf = _child(()), _child(("SIGINT",)), _child(("SIGINT", "SIGTERM"))
    stop_all([polite, stubborn, deaf], timeout=0.5)
    assert polite.poll() == -signal.SIGINT
    assert stubborn.poll() == -signal.SIGTERM
    assert deaf.poll() == -signal.SIGKILL


def _gated_child(tmp_path: Path) -> NodeProcess:
    """A real gated child: it writes what its gate said (or nothing, if it never got there)."""
    script = tmp_path / "gated.py"
    script.write_text(
        "import sys\n"
        "from palm_common.process import wait_for_start_gate\n"
        "print('imported', flush=True)\n"
        "print('joined' if wait_for_start_gate() else 'called off', flush=True)\n"
    )
    script.chmod(0o755)
    child = NodeProcess("none", "none", gated=True, log_path=tmp_path / "gated.log")
    child.command = lambda: [sys.executable, str(script)]  # type: ignore[method-assign]
    return child.start()


def _output_when_done(child: NodeProcess, tmp_path: Path) -> list[str]:
    child.process.wait(10)
    return (tmp_path / "gated.log").read_text().split("\n")[:-1]


def test_a_gated_child_waits_after_its_imports_until_the_gate_opens(tmp_path):
    child = _gated_child(tmp_path)
    try:
        assert wait_until(child.at_gate, 10.0)  # it says so once it waits there
        assert (tmp_path / "gated.log").read_text() == "imported\n"
        with pytest.raises(subprocess.TimeoutExpired):
            child.process.wait(0.5)  # imported, and waiting
        assert (tmp_path / "gated.log").read_text() == "imported\n"
        child.open_gate()
        assert _output_when_done(child, tmp_path) == ["imported", "joined"]
        assert child.process.returncode == 0 and child.gate is None
    finally:
        stop_all([child], timeout=1.0)


def test_stopping_a_gated_child_calls_its_start_off_without_a_signal(tmp_path):
    child = _gated_child(tmp_path)
    assert wait_until(lambda: (tmp_path / "gated.log").read_text() == "imported\n", 10.0)
    stop_all([child], timeout=5.0)
    assert _output_when_done(child, tmp_path)[-1] == "called off"
    assert child.process.returncode == 0  # it ended by itself: the gate closed, no signal


def test_a_gated_child_whose_parent_is_gone_does_not_start(tmp_path):
    """The write end closes with its owner (a bringup killed with SIGKILL): EOF, not a hang."""
    child = _gated_child(tmp_path)
    child.close_gate()
    assert _output_when_done(child, tmp_path)[-1] == "called off"


def test_a_node_started_without_a_gate_goes_on_at_once(monkeypatch):
    monkeypatch.delenv(START_GATE_ENV, raising=False)
    assert wait_for_start_gate() is True


def test_a_stop_in_a_hurry_begins_with_sigterm_and_ends_with_sigkill():
    polite, stubborn = _child(()), _child(("SIGTERM",))
    stop_all([polite, stubborn], timeout=0.5, first=signal.SIGTERM)
    assert polite.poll() == -signal.SIGTERM
    assert stubborn.poll() == -signal.SIGKILL
