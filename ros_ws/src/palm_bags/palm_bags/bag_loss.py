"""Messages lost between publishers and a bag, from the publishers' sequence numbers (no rclpy).

bag_record stores each message's DDS publication sequence number, which a writer counts up by one
per message it publishes. For a topic with one publisher, a jump between two recorded messages is
exactly the number lost in between, whatever the topic's rate or stamps, and the first number
tells how many were published before the recorder was subscribed (volatile topics cannot be
recorded before that). A topic whose numbers do not increase (several publishers interleaved, or
no numbers) cannot be checked this way and is reported as such. The simulator logs how many it
published per topic when it stops (`sim_bridge.published.published_line`), which accounts for
the end of the run; `parse_published` reads that line.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Iterable

from .bag_reader import BagMessage

_PUBLISHED = re.compile(r"published: ([^;\n]*)")


@dataclass
class TopicLoss:
    """Sequence accounting of one topic in a bag."""

    topic: str
    received: int = 0
    first: int = 0
    last: int = 0
    lost: int = 0
    gaps: list[tuple[int, int]] = field(default_factory=list)  # (log_time ns after it, missing)
    checked: bool = True

    @property
    def before_subscribed(self) -> int:
        """Messages published before the first recorded one (missed while discovering)."""
        return max(0, self.first - 1)

    def add(self, message: BagMessage) -> None:
        self.count(message.sequence, message.log_time)

    def count(self, sequence: int, log_time: int) -> None:
        """Accounts for the next message received on the topic."""
        if not self.checked or sequence <= self.last:
            self.checked = False
        elif self.received == 0:
            self.first = sequence
        elif sequence > self.last + 1:
            self.lost += sequence - self.last - 1
            self.gaps.append((log_time, sequence - self.last - 1))
        self.received += 1
        self.last = max(self.last, sequence)


def topic_losses(messages: Iterable[BagMessage]) -> dict[str, TopicLoss]:
    """Loss per topic over `messages` in receive (file) order."""
    losses: dict[str, TopicLoss] = {}
    for message in messages:
        losses.setdefault(message.topic, TopicLoss(message.topic)).add(message)
    return losses


@dataclass(frozen=True)
class Delivery:
    """How one publisher's messages reached the recorder, from their sequence numbers and DDS
    times: `repaired` came after a message published later (dropped on the way, e.g. by a full
    shared-memory port queue, and resent from the publisher's history), `gaps` were never
    filled, and `longest_wait_ns` is the longest a message that came in order took from its
    publication to its receipt by the recorder's DDS: the longest time that process did not
    receive, e.g. because it was not scheduled."""

    received: int
    repaired: int
    gaps: int
    longest_wait_ns: int


def delivery(messages: Iterable[BagMessage]) -> Delivery:
    """The Delivery of the messages of one topic with one publisher (log_time the receipt time,
    publish_time the source time, as bag_record on system time writes them)."""
    ordered = sorted((m.sequence, m.log_time, m.publish_time) for m in messages)
    first_later_receipt = None  # the earliest receipt of a message published after this one
    repaired = longest = 0
    for _, received, published in reversed(ordered):
        if first_later_receipt is not None and received > first_later_receipt:
            repaired += 1
        else:
            longest = max(longest, received - published)
            first_later_receipt = received
    gaps = sum(1 for a, b in zip(ordered, ordered[1:]) if b[0] > a[0] + 1)
    return Delivery(len(ordered), repaired, gaps, longest)


def parse_published(log_text: str) -> dict[str, int]:
    """The counts of the last `published: /topic=N ...` line in a log ({} if there is none)."""
    found = _PUBLISHED.findall(log_text)
    if not found:
        return {}
    return {topic: int(n) for topic, n in (item.rsplit("=", 1) for item in found[-1].split())}
