"""The rosbag2 layout pieces: definitions, type hashes, QoS records, selection, playback timing."""

import pytest
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

from palm_bags.bag_format import (
    DEFINITION_SEPARATOR,
    BagError,
    QosRecord,
    TopicSelection,
    message_class,
    message_definition,
    parse_qos,
    qos_yaml,
    replay_qos,
    request_qos,
    type_hash,
)
from palm_bags.bag_playback import PlaybackClock, unknown_topics

PROJECT_TYPES = [
    "std_msgs/msg/String",
    "rosgraph_msgs/msg/Clock",
    "sensor_msgs/msg/JointState",
    "sensor_msgs/msg/LaserScan",
    "nav_msgs/msg/Odometry",
    "nav_msgs/msg/OccupancyGrid",
    "nav_msgs/msg/Path",
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/PoseWithCovarianceStamped",
    "geometry_msgs/msg/Twist",
    "geometry_msgs/msg/WrenchStamped",
    "trajectory_msgs/msg/JointTrajectory",
    "visualization_msgs/msg/MarkerArray",
    "diagnostic_msgs/msg/DiagnosticStatus",
]


@pytest.mark.parametrize("type_name", PROJECT_TYPES)
def test_definition_reproduces_the_rosidl_type_hash(type_name):
    """An independent parser (rosbags) rebuilds from our text the exact type rosidl hashed."""
    text = message_definition(type_name)
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(text, type_name))
    assert store.hash_rihs01(type_name) == type_hash(type_name) != ""
    headers = [line for line in text.splitlines() if line.startswith("MSG: ")]
    assert len(headers) == len(set(headers))


def test_definition_layout_follows_rosbag2():
    text = message_definition("sensor_msgs/msg/JointState")
    own, *nested = text.split("\n" + DEFINITION_SEPARATOR)
    assert own.rstrip().endswith("float64[] effort")
    assert [n.splitlines()[0] for n in nested] == [
        "MSG: std_msgs/Header",
        "MSG: builtin_interfaces/Time",
    ]


def test_type_hash_is_rosidls_and_unknown_types_are_refused():
    assert type_hash("std_msgs/msg/String") == (
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
    )
    with pytest.raises(BagError, match="no .msg file"):
        message_definition("no_such_msgs/msg/Thing")
    with pytest.raises(BagError, match="not of the form"):
        message_definition("String")
    with pytest.raises(BagError, match="not installed"):
        message_class("no_such_msgs/msg/Thing")
    assert message_class("geometry_msgs/msg/Twist").__name__ == "Twist"


def test_qos_round_trips_through_channel_yaml_and_reads_version_8_integers():
    profiles = [
        QosRecord(
            history="unknown", depth=0, durability="transient_local", lifespan_ns=10_000_000_000
        ),
        QosRecord(reliability="best_effort"),
    ]
    assert parse_qos(qos_yaml(profiles)) == profiles
    assert "transient_local" in qos_yaml(profiles)
    v8 = parse_qos(
        [
            {
                "history": 1,
                "depth": 5,
                "reliability": 2,
                "durability": 1,
                "deadline": {"sec": 0, "nsec": 0},
                "liveliness": 1,
            }
        ]
    )
    assert (v8[0].history, v8[0].reliability, v8[0].durability, v8[0].deadline_ns) == (
        "keep_last",
        "best_effort",
        "transient_local",
        0,
    )
    with pytest.raises(BagError):
        parse_qos("{a: 1}")


def test_subscription_qos_connects_to_every_publisher():
    latched = QosRecord(durability="transient_local")
    sensor = QosRecord(reliability="best_effort")
    assert request_qos([latched, latched]).durability == "transient_local"
    assert request_qos([latched, QosRecord()]).durability == "volatile"
    assert request_qos([QosRecord(), sensor]).reliability == "best_effort"
    assert request_qos([QosRecord()]).reliability == "reliable"


def test_replay_qos_keeps_what_publishers_offered():
    assert (
        replay_qos([QosRecord(durability="transient_local")] * 2).durability,
        replay_qos([QosRecord(durability="transient_local")]).depth,
    ) == ("transient_local", 1)
    assert replay_qos([QosRecord(reliability="best_effort")]).reliability == "best_effort"
    mixed = replay_qos([QosRecord(reliability="best_effort"), QosRecord()])
    assert (mixed.reliability, mixed.durability) == ("reliable", "volatile")


def test_topic_selection_follows_ros2_bag_rules():
    everything = TopicSelection(all_topics=True, exclude="/sim/.*")
    assert everything.matches("/odom") and not everything.matches("/sim/ground_truth/box")
    assert not everything.matches("/_hidden/topic")
    assert TopicSelection(all_topics=True, include_hidden=True).matches("/_hidden/topic")
    chosen = TopicSelection(topics=("/odom",), regex="/palm/.*")
    assert chosen.matches("/odom") and chosen.matches("/palm/heel/wrench")
    assert not chosen.matches("/scan")
    with pytest.raises(BagError, match="invalid regular expression"):
        TopicSelection(regex="(")
    assert unknown_topics(["/a", "/b", "/c"], ["/b"]) == ["/a", "/c"]


def test_playback_clock_scales_time_and_stays_continuous_when_the_rate_changes():
    clock = PlaybackClock(bag_start_ns=5_000_000_000, wall_start=100.0, rate=2.0)
    assert clock.wall_time(7_000_000_000) == pytest.approx(101.0)
    assert clock.bag_time(101.0) == 7_000_000_000
    clock.set_rate(0.5, wall_now=101.0)
    assert clock.bag_time(101.0) == 7_000_000_000
    assert clock.wall_time(8_000_000_000) == pytest.approx(103.0)
    with pytest.raises(ValueError):
        clock.set_rate(0.0, 103.0)
