"""The simulator's shutdown log line of messages published per topic (no rclpy, no bag code).

Bag tools (palm_bags.bag_loss.parse_published) read it back to account for messages that never
reached the bag after its last recorded one.
"""

from collections.abc import Mapping


def published_line(counts: Mapping[str, int]) -> str:
    """`published: /topic=N ...`, topics sorted, as logged when the simulator stops."""
    return "published: " + " ".join(f"{topic}={n}" for topic, n in sorted(counts.items()))
