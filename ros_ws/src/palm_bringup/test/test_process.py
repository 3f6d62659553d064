"""The environment every child node gets: isolation, the project's DDS profile, a checked domain."""
from pathlib import Path

import pytest

from palm_bringup.process import PROFILE_VARIABLES, isolated_environment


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
