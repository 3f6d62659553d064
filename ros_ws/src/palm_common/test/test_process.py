"""Child node processes: the environment they get (isolation, the DDS profile, a checked domain)
and how they stop."""

import signal
import subprocess
import sys
from pathlib import Path

import pytest

from palm_common.dds_profile import PROFILE_VARIABLES
from palm_common.process import NodeProcess, isolated_environment, stop_all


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
