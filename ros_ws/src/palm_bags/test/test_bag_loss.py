"""No message lost between the simulator and the bag at the trials' real-time factor, and a
right time axis: each message's log_time is the recorder's sim clock when it was received.

Loss accounting (palm_bags.bag_loss) on hand-made message sequences, then the real thing: the
platform simulator at the real_time_factor the trials use (palm_bringup/config/platform.yaml)
recorded by `bag_record` for 10 s of sim time, both child processes over real DDS. Every message
between the first and the last recorded one of the fixed-rate streams must be in the bag (DDS
sequence numbers without a jump, /clock stamps without a missing period) and nothing the
simulator published after the recorder had subscribed may be missing at the end. On the same
recording: `log_time - header.stamp` of /odom and the wrenches within two simulator steps, no
/clock logged before the time it holds, and no long runs of one log_time (bursts stamped alike).
"""

import itertools
from pathlib import Path

import pytest
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock

from palm_common.process import NodeProcess, isolated_environment, wait_until
from palm_bags.bag_loss import Delivery, delivery, parse_published, topic_losses
from palm_bags.bag_reader import BagMessage, BagReader
from sim_bridge.physics import DT
from sim_bridge.published import published_line

STREAMS = {"/clock": 100.0, "/joint_states": 100.0, "/odom": 50.0}  # the sim's default rates
SIM_SECONDS = 10.0
WRENCHES = "/.*/wrench"  # the palms' force sensors, 50 Hz each
MAX_SHARED_LOG_TIME = 3  # consecutive messages of one topic with the same log_time, at most


def message(topic: str, sequence: int, log_time: int = 0) -> BagMessage:
    return BagMessage(topic, log_time, log_time, b"", sequence)


def test_topic_losses_counts_jumps_per_topic():
    messages = [message("/a", s, 10 * s) for s in (5, 6, 7, 10, 11, 15)]
    messages += [message("/b", s) for s in (1, 2, 3)]
    losses = topic_losses(messages)
    a, b = losses["/a"], losses["/b"]
    assert (a.received, a.before_subscribed, a.lost, a.gaps) == (6, 4, 5, [(100, 2), (150, 3)])
    assert (b.received, b.before_subscribed, b.lost, b.gaps) == (3, 0, 0, [])
    assert a.checked and b.checked


def test_topic_losses_refuses_interleaved_publishers():
    losses = topic_losses([message("/rosout", s) for s in (1, 2, 1, 3, 2)])
    assert not losses["/rosout"].checked


def test_delivery_tells_repaired_from_lost_and_the_longest_wait():
    ms = 1_000_000
    # (sequence, published, received): 3 and 4 dropped and resent after 5 arrived; 7 never came;
    # 6 waited 40 ms (its receiver was not running) and came in order
    timeline = [(1, 0, 1), (2, 1, 2), (3, 2, 30), (4, 3, 31), (5, 4, 5), (6, 5, 45), (8, 7, 46)]
    messages = [BagMessage("/a", r * ms, p * ms, b"", s) for s, p, r in timeline]
    assert delivery(reversed(messages)) == Delivery(7, 2, 1, 40 * ms)
    assert delivery([]) == Delivery(0, 0, 0, 0)


def test_published_line_round_trip():
    counts = {"/clock": 1000, "/left_palm/heel/wrench": 500}
    text = f"[INFO] [1.0] [sim_bridge]: {published_line(counts)}; not acknowledged: /x\n"
    assert parse_published("nothing here\n" + text) == counts
    assert parse_published("no counts\n") == {}


@pytest.fixture
def probe():
    rclpy.init()
    node = rclpy.create_node("bag_loss_probe")
    yield node
    node.destroy_node()
    rclpy.shutdown()


@pytest.mark.ros
def test_sim_recording_at_trial_rate_loses_nothing(tmp_path, probe):
    env = isolated_environment()
    bag, sim_log = tmp_path / "bag", tmp_path / "sim_bridge.log"
    recorder = NodeProcess(
        "palm_bags",
        "bag_record",
        env=env,
        log_path=tmp_path / "rec.log",
        arguments=["-o", str(bag), "--use-sim-time", *STREAMS, "--regex", WRENCHES],
    )
    # at the trials' real-time factor: the simulator's default
    sim = NodeProcess(
        "sim_bridge", "sim_bridge", env=env, log_path=sim_log, parameters={"scenario": "platform"}
    )
    now = [-1.0]
    probe.create_subscription(
        Clock,
        "/clock",
        lambda m: now.__setitem__(0, m.clock.sec + 1e-9 * m.clock.nanosec),
        QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT),
    )

    def spin_until(condition, timeout: float) -> bool:
        return wait_until(lambda: rclpy.spin_once(probe, timeout_sec=0.02) or condition(), timeout)

    def recorder_subscribed() -> bool:
        return all(
            any(info.node_name == "bag_record" for info in probe.get_subscriptions_info_by_topic(t))
            for t in STREAMS
        )

    recorder.start()
    try:
        sim.start()
        assert spin_until(lambda: recorder_subscribed() and now[0] >= 0.0, 90.0), (
            "the recorder did not subscribe to the sim's streams"
        )
        start = now[0]
        assert spin_until(lambda: now[0] >= start + SIM_SECONDS, 120.0), "sim time did not advance"
    finally:
        sim.stop(20)  # the sim waits for the recorder's acknowledgements, then logs its counts
        recorder.stop(30)
    published = parse_published(sim_log.read_text())
    losses = topic_losses(BagReader(bag).messages())
    for topic, rate in STREAMS.items():
        loss = losses[topic]
        assert loss.checked, topic
        assert loss.received >= SIM_SECONDS * rate * 0.9, f"{topic}: {loss.received} messages"
        assert (loss.lost, loss.gaps) == (0, []), f"{topic} lost {loss.lost} in the bag"
        assert published[topic] == loss.last, (
            f"{topic}: {published[topic] - loss.last} lost at the end"
        )
    clock = [deserialize_message(m.data, Clock).clock for m in BagReader(bag).messages({"/clock"})]
    stamps = [c.sec + 1e-9 * c.nanosec for c in clock]
    # Every period is at most one physics step longer than 1/rate (steps do not divide it).
    assert max(b - a for a, b in zip(stamps, stamps[1:])) <= 1.0 / STREAMS["/clock"] + DT + 1e-6
    assert_time_axis(bag)


def assert_time_axis(bag: Path) -> None:
    """log_time is the sim clock at receipt for every message (messages received before the
    recorder's first /clock carry 0, as rosbag2 stamps them, and come only before it)."""
    reader = BagReader(bag)
    topics = {m.topic for m in reader.messages()}
    wrenches = sorted(t for t in topics if t.endswith("/wrench"))
    assert wrenches, topics
    first_clock = min(m.log_time for m in reader.messages({"/clock"}))
    for topic, cls in [("/odom", Odometry)] + [(w, WrenchStamped) for w in wrenches]:
        messages = list(reader.messages({topic}))
        timed = [m for m in messages if m.log_time > 0]
        assert len(timed) >= len(messages) - 5, f"{topic}: {len(messages) - len(timed)} unstamped"
        offsets = []
        for m in timed:
            header = deserialize_message(m.data, cls).header.stamp
            offsets.append(m.log_time - (header.sec * 1_000_000_000 + header.nanosec))
        assert max(abs(o) for o in offsets) <= 2 * DT * 1e9, (
            f"{topic}: log_time - stamp in [{min(offsets) / 1e9}, {max(offsets) / 1e9}] s"
        )
        assert first_clock > 0
        runs = [len(list(group)) for _, group in itertools.groupby(m.log_time for m in messages)]
        assert max(runs) <= MAX_SHARED_LOG_TIME, f"{topic}: {max(runs)} messages share a log_time"
    for m in reader.messages({"/clock"}):
        held = deserialize_message(m.data, Clock).clock
        assert m.log_time >= held.sec * 1_000_000_000 + held.nanosec
