"""The QoS profiles of every node, by meaning, in one place.

Publishers keep a deep history (PUBLISH_QOS): a reliable reader that stalls for a moment, the bag
recorder above all, is resent what it missed instead of having it overwritten (docs/bags.md).
Subscriptions keep a short queue: a node acts on the newest command, not on a backlog.
"""

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

SENSOR_QOS = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
PUBLISH_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)  # 3 s at 100 Hz, 3x
# the occupancy grid is 40 kB a message: 10 s of history at 10 Hz instead of PUBLISH_QOS's 1000
GRID_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
LATCHED_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
# /refining_policy/state: every transition of a trial reaches a late or briefly stalled reader
STATE_QOS = QoSProfile(
    depth=50, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
# The simulator's sensor streams. A keep-last writer overwrites its oldest sample once `depth`
# are unacknowledged, and that sample is lost for a reader that has not taken it yet: the
# recorder can stall for 0.5-1 s on a loaded machine (importing a message type while
# subscribing), which overflows depth 100 at 100 Hz x 3 (docs/bags.md). 1000 holds 10 s of sim
# time of the fastest (100 Hz) stream; a sample lost in transport is resent within the 0.1 s
# heartbeat of sim_bridge's config/fastdds_streams.xml. Keep-all is not used: a stalled reader
# would then block the simulator's publish.
STREAM_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
