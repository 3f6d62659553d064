"""What the bag nodes share with rclpy: QoS conversion."""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from .bag_format import INFINITE_NS, QosRecord


def qos_record(profile: QoSProfile) -> QosRecord:
    """An offered profile (from graph discovery) in rosbag2's stored form."""
    return QosRecord(
        history=profile.history.name.lower(),
        depth=int(profile.depth),
        reliability=profile.reliability.name.lower(),
        durability=profile.durability.name.lower(),
        deadline_ns=min(profile.deadline.nanoseconds, INFINITE_NS),
        lifespan_ns=min(profile.lifespan.nanoseconds, INFINITE_NS),
        liveliness=profile.liveliness.name.lower(),
        liveliness_lease_duration_ns=min(
            profile.liveliness_lease_duration.nanoseconds, INFINITE_NS
        ),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def qos_profile(record: QosRecord) -> QoSProfile:
    """The rclpy profile for a chosen record (history, depth, reliability, durability)."""
    history = HistoryPolicy.KEEP_ALL if record.history == "keep_all" else HistoryPolicy.KEEP_LAST
    return QoSProfile(
        history=history,
        depth=max(1, record.depth),
        reliability=ReliabilityPolicy[record.reliability.upper()],
        durability=DurabilityPolicy[record.durability.upper()],
        liveliness=LivelinessPolicy.AUTOMATIC,
    )
