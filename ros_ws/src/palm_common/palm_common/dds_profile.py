"""The project's Fast DDS profile (config/fastdds_streams.xml), set in one place for every node.

Writers heartbeat every 0.1 s instead of Fast DDS's 3 s, so a sample a reliable reader such as the
bag recorder missed is resent before the publisher's history moves on (docs/bags.md). No rclpy.
"""

from collections.abc import MutableMapping
from pathlib import Path

from ament_index_python.packages import get_package_share_directory

PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def with_stream_profile(env: MutableMapping[str, str]) -> None:
    """Names the stream profile in `env` (os.environ or a child's environment) unless a user's
    own profile is named there already."""
    if not any(env.get(name) for name in PROFILE_VARIABLES):
        env[PROFILE_VARIABLES[0]] = str(
            Path(get_package_share_directory("palm_common")) / "config" / "fastdds_streams.xml"
        )
