"""bag_record and bag_play over real DDS: every project message type, QoS, signals, bad input.

Publishers and subscribers live in this test process; the recorder and player are child
processes started as `ros2 run` would (palm_common.process), on this run's ROS_DOMAIN_ID.
"""

import signal
import subprocess
import time
from pathlib import Path

import pytest
import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import (
    Point,
    Pose,
    PoseStamped,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
    Twist,
    Vector3,
    Wrench,
    WrenchStamped,
)
from nav_msgs.msg import MapMetaData, OccupancyGrid, Odometry, Path as PathMsg
from mcap.reader import make_reader
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, LaserScan
from std_msgs.msg import Header, String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from palm_common.process import NodeProcess, executable_path, isolated_environment, wait_until
from palm_bags.bag_reader import BagReader

COUNT = 20
RELIABLE = QoSProfile(depth=1000)
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
# For bursts: a keep-last publisher drops its oldest unacknowledged samples once its history is
# full, whoever subscribes, so a burst test needs a history longer than the burst.
BURST = QoSProfile(depth=5000)


def header(i: int) -> Header:
    return Header(stamp=Time(sec=i, nanosec=17), frame_id="odom")


def pose(i: int) -> Pose:
    return Pose(position=Point(x=float(i), y=-0.5, z=0.25))


SAMPLES = {  # topic: (type, message i)
    "/t/string": (String, lambda i: String(data=f"s{i}")),
    "/t/clock": (Clock, lambda i: Clock(clock=Time(sec=i, nanosec=5))),
    "/t/joint_states": (
        JointState,
        lambda i: JointState(
            header=header(i),
            name=["arm_joint", "palm_joint"],
            position=[0.1 * i, -0.2],
            velocity=[0.0, 1.0],
        ),
    ),
    "/t/scan": (
        LaserScan,
        lambda i: LaserScan(
            header=header(i), angle_min=-1.5, angle_max=1.5, ranges=[float(i)] * 7, range_max=10.0
        ),
    ),
    "/t/odom": (
        Odometry,
        lambda i: Odometry(
            header=header(i), child_frame_id="base_link", pose=PoseWithCovariance(pose=pose(i))
        ),
    ),
    "/t/grid": (
        OccupancyGrid,
        lambda i: OccupancyGrid(
            header=header(i),
            info=MapMetaData(resolution=0.5, width=3, height=2),
            data=[i % 100, 0, -1, 100, 5, 7],
        ),
    ),
    "/t/path": (
        PathMsg,
        lambda i: PathMsg(
            header=header(i), poses=[PoseStamped(header=header(i), pose=pose(k)) for k in range(3)]
        ),
    ),
    "/t/pose": (PoseStamped, lambda i: PoseStamped(header=header(i), pose=pose(i))),
    "/t/detection": (
        PoseWithCovarianceStamped,
        lambda i: PoseWithCovarianceStamped(
            header=header(i), pose=PoseWithCovariance(pose=pose(i), covariance=[0.01 * i] * 36)
        ),
    ),
    "/t/cmd_vel": (Twist, lambda i: Twist(linear=Vector3(x=0.1 * i), angular=Vector3(z=-0.3))),
    "/t/wrench": (
        WrenchStamped,
        lambda i: WrenchStamped(header=header(i), wrench=Wrench(force=Vector3(z=-float(i)))),
    ),
    "/t/plan": (
        JointTrajectory,
        lambda i: JointTrajectory(
            header=header(i),
            joint_names=["distance", "arm", "palm"],
            points=[JointTrajectoryPoint(positions=[0.3, 0.01 * i, 0.2])],
        ),
    ),
    "/t/markers": (
        MarkerArray,
        lambda i: MarkerArray(
            markers=[Marker(header=header(i), ns="box", id=i, type=Marker.CUBE, pose=pose(i))]
        ),
    ),
    "/t/status": (
        DiagnosticStatus,
        lambda i: DiagnosticStatus(
            name="controller", message=f"m{i}", values=[KeyValue(key="mode", value=str(i))]
        ),
    ),
}


@pytest.fixture
def node():
    rclpy.init()
    test_node = Node("bag_test")
    try:
        yield test_node
    finally:
        test_node.destroy_node()
        rclpy.try_shutdown()


def tool(name: str, tmp_path: Path, arguments: list[str], **kw) -> NodeProcess:
    return NodeProcess(
        "palm_bags",
        name,
        arguments=arguments,
        env=isolated_environment(),
        log_path=tmp_path / f"{name}.log",
        **kw,
    ).start()


def log(tmp_path: Path, name: str) -> str:
    path = tmp_path / f"{name}.log"
    return path.read_text() if path.exists() else ""


def spin_until(node: Node, predicate, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            return False
        rclpy.spin_once(node, timeout_sec=0.05)
    return True


def wait_subscribed(node: Node, publishers, timeout: float = 30.0) -> None:
    assert spin_until(
        node, lambda: all(p.get_subscription_count() > 0 for p in publishers), timeout
    ), "the recorder never subscribed"


def acked(publishers) -> None:
    for p in publishers:
        assert p.wait_for_all_acked(Duration(seconds=10.0))


def stop(process: NodeProcess, sig=signal.SIGINT, timeout: float = 30.0) -> int:
    process.process.send_signal(sig)
    try:
        return process.process.wait(timeout)
    finally:
        process.stop()


def same_cdr(a: bytes, b: bytes) -> bool:
    """Equal payloads: transports differ only in padding the CDR to a multiple of 4 bytes."""
    short, long = sorted((a, b), key=len)
    return long.startswith(short) and len(long) - len(short) < 4 and not any(long[len(short) :])


@pytest.mark.ros
def test_round_trip_of_every_project_message_type(node, tmp_path):
    bag = tmp_path / "bag"
    publishers = {t: node.create_publisher(cls, t, RELIABLE) for t, (cls, _) in SAMPLES.items()}
    # The bytes as any subscriber gets them off the wire (padding included): the bag must hold
    # exactly these.
    wire = {t: [] for t in SAMPLES}
    for topic, (cls, _) in SAMPLES.items():
        node.create_subscription(
            cls, topic, lambda data, t=topic: wire[t].append(data), RELIABLE, raw=True
        )
    recorder = tool("bag_record", tmp_path, ["-o", str(bag), "--regex", "/t/.*"])
    try:
        assert spin_until(
            node, lambda: all(p.get_subscription_count() == 2 for p in publishers.values()), 30
        )
        before = time.time_ns()
        for i in range(COUNT):
            for topic, (_, make) in SAMPLES.items():
                publishers[topic].publish(make(i))
        acked(publishers.values())
        after = time.time_ns()
        assert spin_until(node, lambda: all(len(v) == COUNT for v in wire.values()), 10)
        assert stop(recorder) == 0, log(tmp_path, "bag_record")
    finally:
        recorder.stop()

    reader = BagReader(bag)
    recorded = list(reader.messages())
    assert reader.summary().complete and not reader.warnings
    for topic, (cls, make) in SAMPLES.items():
        got = [m.data for m in recorded if m.topic == topic]
        assert len(got) == COUNT and all(map(same_cdr, got, wire[topic])), topic
        assert [deserialize_message(data, cls) for data in got] == [make(i) for i in range(COUNT)]
    stamps = [m.log_time for m in recorded]
    assert stamps == sorted(stamps) and before <= stamps[0] and stamps[-1] <= after
    assert all(before <= m.publish_time <= m.log_time for m in recorded)

    # The independent reader: same topics, types and counts; every message decodes and
    # re-encodes to the bytes recorded (up to the transport's padding).
    with AnyReader([bag], default_typestore=get_typestore(Stores.EMPTY)) as other:
        assert {c.topic: (c.msgtype, c.msgcount) for c in other.connections} == {
            t: (cls.__module__.split(".")[0] + "/msg/" + cls.__name__, COUNT)
            for t, (cls, _) in SAMPLES.items()
        }
        for connection, _, raw in other.messages():
            decoded = other.deserialize(raw, connection.msgtype)
            assert same_cdr(
                bytes(other.typestore.serialize_cdr(decoded, connection.msgtype)), bytes(raw)
            )

    # Played back, every subscriber receives the same bytes in the same order.
    received = {t: [] for t in SAMPLES}
    for topic, (cls, _) in SAMPLES.items():
        node.create_subscription(
            cls, topic, lambda data, t=topic: received[t].append(data), RELIABLE, raw=True
        )
    player = tool("bag_play", tmp_path, [str(bag), "--wait-for-subscribers", "30", "--rate", "2"])
    try:
        assert spin_until(node, lambda: all(len(v) == COUNT for v in received.values()), 60), (
            {t: len(v) for t, v in received.items()},
            log(tmp_path, "bag_play"),
        )
        assert player.process.wait(30) == 0, log(tmp_path, "bag_play")
    finally:
        player.stop()
    for topic in SAMPLES:
        played = [m.data for m in recorded if m.topic == topic]
        assert all(map(same_cdr, received[topic], played)), topic


@pytest.mark.ros
def test_transient_local_topics_are_captured_and_replayed_latched(node, tmp_path):
    bag = tmp_path / "bag"
    description = node.create_publisher(String, "/robot_description", LATCHED)
    description.publish(String(data="<robot name='palm'/>"))  # before the recorder exists
    ticks = node.create_publisher(String, "/ticks", RELIABLE)
    recorder = tool("bag_record", tmp_path, ["-o", str(bag), "/robot_description", "/ticks"])
    try:
        wait_subscribed(node, [description, ticks])
        for i in range(40):  # four seconds of bag, so a late subscriber joins mid-play
            ticks.publish(String(data=str(i)))
            spin_until(node, lambda: False, 0.1)
        acked([ticks])
        assert stop(recorder) == 0, log(tmp_path, "bag_record")
    finally:
        recorder.stop()
    summary = BagReader(bag).summary()
    latched = summary.topics["/robot_description"]
    assert latched.message_count == 1
    assert [q.durability for q in latched.offered_qos] == ["transient_local"]
    node.destroy_publisher(description)

    player = tool("bag_play", tmp_path, [str(bag)])
    try:
        assert spin_until(
            node, lambda: node.get_publishers_info_by_topic("/robot_description"), 30
        ), log(tmp_path, "bag_play")
        (info,) = node.get_publishers_info_by_topic("/robot_description")  # the player's
        assert info.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
        spin_until(node, lambda: False, 1.0)  # the latched message is out before we listen
        late = []
        node.create_subscription(
            String, "/robot_description", lambda m: late.append(m.data), LATCHED
        )
        assert spin_until(node, lambda: late, 10), log(tmp_path, "bag_play")
        assert late == ["<robot name='palm'/>"]
        assert player.process.wait(30) == 0
    finally:
        player.stop()


@pytest.mark.ros
def test_setting_output_splits_into_a_new_bag_that_repeats_the_named_latched(node, tmp_path):
    """`ros2 param set /bag_record output NEW`: the bag so far is closed complete and the
    recorder goes on in NEW, which begins with /robot_description (repeated) and holds only the
    ticks sent after the split; a used folder is refused with the reason."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    first, second = tmp_path / "first", tmp_path / "second"
    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "x").write_text("")
    description = node.create_publisher(String, "/robot_description", LATCHED)
    description.publish(String(data="<robot name='palm'/>"))
    ticks = node.create_publisher(String, "/ticks", RELIABLE)
    recorder = tool(
        "bag_record",
        tmp_path,
        [
            "-o",
            str(first),
            "/robot_description",
            "/ticks",
            "--repeat-transient-local",
            "/robot_description",
        ],
    )
    client = node.create_client(SetParameters, "/bag_record/set_parameters")

    def set_output(folder: Path):
        future = client.call_async(
            SetParameters.Request(
                parameters=[Parameter("output", value=str(folder)).to_parameter_msg()]
            )
        )
        assert spin_until(node, future.done, 30), log(tmp_path, "bag_record")
        return future.result().results[0]

    try:
        wait_subscribed(node, [description, ticks])
        assert client.wait_for_service(timeout_sec=30)
        for i in range(5):
            ticks.publish(String(data=str(i)))
        acked([ticks])
        spin_until(node, lambda: False, 0.5)  # taken by the recorder (every 10 ms)
        refused = set_output(tmp_path / "used")
        assert not refused.successful and "already exists" in refused.reason
        assert set_output(second).successful  # at once; the writer closes the bag in order
        assert wait_until(lambda: (first / "metadata.yaml").is_file(), 10)
        for i in range(5, 8):
            ticks.publish(String(data=str(i)))
        acked([ticks])
        assert stop(recorder) == 0, log(tmp_path, "bag_record")
    finally:
        recorder.stop()

    def topics(bag: Path) -> list[tuple[str, str]]:
        return [
            (m.topic, deserialize_message(m.data, String).data) for m in BagReader(bag).messages()
        ]

    robot = ("/robot_description", "<robot name='palm'/>")
    assert topics(first) == [robot] + [("/ticks", str(i)) for i in range(5)]
    assert topics(second) == [robot] + [("/ticks", str(i)) for i in range(5, 8)]


def sequence(data: bytes) -> int:
    return int(deserialize_message(data, String).data)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.ros
def test_signal_closes_a_complete_bag_with_everything_delivered(node, tmp_path, sig):
    bag = tmp_path / "bag"
    publisher = node.create_publisher(String, "/seq", BURST)
    recorder = tool("bag_record", tmp_path, ["-o", str(bag), "/seq"])
    try:
        wait_subscribed(node, [publisher])
        for i in range(1500):
            publisher.publish(String(data=str(i)))
        acked([publisher])  # all 1500 are in the recorder's reader now
        recorder.process.send_signal(sig)
        for i in range(1500, 2000):  # still publishing while it shuts down
            publisher.publish(String(data=str(i)))
        assert recorder.process.wait(30) == 0, log(tmp_path, "bag_record")
    finally:
        recorder.stop()
    assert (bag / "metadata.yaml").is_file()
    values = [sequence(m.data) for m in BagReader(bag).messages()]
    assert values == list(range(len(values))) and 1500 <= len(values) <= 2000
    with AnyReader([bag], default_typestore=get_typestore(Stores.EMPTY)) as other:
        assert [c.msgcount for c in other.connections] == [len(values)]
    assert f"wrote {len(values)} of {len(values)} received" in log(tmp_path, "bag_record")


def _ignore_sigint() -> None:
    """What a shell does for a background job (`bag_record ... &`): SIGINT starts ignored."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@pytest.mark.parametrize(
    "sig, delay, background",
    [(s, d, False) for s in (signal.SIGINT, signal.SIGTERM) for d in (0.05, 0.3, 0.8, 2.0)]
    + [(signal.SIGINT, d, True) for d in (0.05, 0.8)],
)
@pytest.mark.ros
def test_a_signal_at_any_moment_of_the_start_up_closes_a_complete_bag(
    tmp_path, sig, delay, background
):
    """From the interpreter's start-up (site import and its re-exec, imports, rclpy) to the
    take loop, SIGINT and SIGTERM end the recorder with exit 0, no traceback and a complete,
    indexed, empty bag (docs/bags.md, "Signals")."""
    bag = tmp_path / "bag"
    output = tmp_path / "bag_record.log"
    with open(output, "wb") as out:
        recorder = subprocess.Popen(
            [str(executable_path("palm_bags", "bag_record")), "-o", str(bag), "/never"],
            env=isolated_environment(),
            stdout=out,
            stderr=subprocess.STDOUT,
            preexec_fn=_ignore_sigint if background else None,
        )
        try:
            time.sleep(delay)
            recorder.send_signal(sig)
            code = recorder.wait(30)
        finally:
            recorder.kill()
            recorder.wait(10)
    text = output.read_text()
    assert code == 0 and "Traceback" not in text, text
    assert "wrote 0 of 0 received messages" in text, text
    assert (bag / "metadata.yaml").is_file() and BagReader(bag).summary().complete
    with open(sorted(bag.glob("*.mcap"))[0], "rb") as stream:
        assert make_reader(stream).get_summary().statistics.message_count == 0


@pytest.mark.ros
def test_sigkill_leaves_every_finished_chunk_readable(node, tmp_path):
    bag = tmp_path / "bag"
    publisher = node.create_publisher(String, "/seq", BURST)
    recorder = tool(
        "bag_record", tmp_path, ["-o", str(bag), "/seq"], parameters={"chunk_interval": 0.2}
    )
    try:
        wait_subscribed(node, [publisher])
        for i in range(1000):
            publisher.publish(String(data=str(i)))
        acked([publisher])
        spin_until(node, lambda: False, 1.5)  # well past the chunk interval: all is in chunks
        for i in range(1000, 1300):  # these may be lost with the open chunk
            publisher.publish(String(data=str(i)))
        recorder.process.send_signal(signal.SIGKILL)
        recorder.process.wait(10)
    finally:
        recorder.stop()
    assert not (bag / "metadata.yaml").exists()
    reader = BagReader(bag)
    values = [sequence(m.data) for m in reader.messages()]
    assert values == list(range(len(values))) and 1000 <= len(values) <= 1300, len(values)
    assert not reader.summary().complete
    info = subprocess.run(
        [str(executable_path("palm_bags", "bag_info")), str(bag)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert info.returncode == 0 and f"Count: {len(values)}" in info.stdout
    assert f"recovered {len(values)} messages" in info.stderr
    with pytest.raises(Exception):  # noqa: B017 - rosbags refuses a bag without metadata.yaml
        AnyReader([bag], default_typestore=get_typestore(Stores.EMPTY)).open()
    reindexed = run_tool("bag_reindex", str(bag))
    assert reindexed.returncode == 0 and f"{len(values)} messages" in reindexed.stderr, (
        reindexed.stderr
    )
    with AnyReader([bag], default_typestore=get_typestore(Stores.EMPTY)) as rosbags:
        decoded = [
            int(rosbags.deserialize(raw, c.msgtype).data) for c, _, raw in rosbags.messages()
        ]
    assert decoded == values  # every recovered message, in order, from the bag's own schema
    with open(sorted(bag.glob("*.mcap"))[0], "rb") as stream:  # an indexed MCAP reader too
        indexed = make_reader(stream)
        assert indexed.get_summary().statistics.message_count == len(values)
        assert len(list(indexed.iter_messages())) == len(values)
    assert BagReader(bag).summary().complete


def run_tool(name: str, *arguments: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(executable_path("palm_bags", name)), *arguments],
        capture_output=True,
        text=True,
        timeout=60,
        env=isolated_environment(),
    )


@pytest.fixture
def small_bag(tmp_path) -> Path:
    from palm_bags.bag_format import TopicRecord
    from palm_bags.bag_writer import BagWriter

    writer = BagWriter(tmp_path / "small")
    writer.add_topic(TopicRecord("/chatter", "std_msgs/msg/String"))
    for i in range(50):
        writer.write("/chatter", 10**18 + i * 10**6, 10**18, serialize_message(String(data="x")))
    writer.close()
    return tmp_path / "small"


def test_bad_input_gives_one_line_errors_and_non_zero_exits(tmp_path, small_bag):
    (tmp_path / "junk.mcap").write_bytes(b"\x00" * 64)
    cases = [
        (run_tool("bag_info", str(tmp_path / "missing")), 1, "no bag at"),
        (run_tool("bag_info", str(tmp_path / "junk.mcap")), 1, "not a readable MCAP file"),
        (run_tool("bag_play", str(tmp_path / "missing")), 1, "no bag at"),
        (
            run_tool("bag_play", str(small_bag), "--topics", "/chatter", "/nope"),
            1,
            "topic(s) not in the bag: /nope",
        ),
        (run_tool("bag_record", "-o", str(small_bag), "--all"), 1, "already exists"),
        (run_tool("bag_record", "-o", str(tmp_path / "new")), 2, "choose topics"),
        (run_tool("bag_play", str(small_bag), "--rate", "0"), 2, "--rate must be in"),
        (
            run_tool(
                "bag_record",
                "-o",
                str(tmp_path / "p"),
                "--all",
                "--ros-args",
                "-p",
                "discovery_period:=-1.0",
            ),
            2,
            "parameter 'discovery_period' must be a number in [0.02, 10], got -1.0",
        ),
        (
            run_tool("bag_play", str(small_bag), "--ros-args", "-p", "rate:=-3.0"),
            2,
            "parameter 'rate' must be a number in [0.01, 100], got -3.0",
        ),
    ]
    for result, code, text in cases:
        assert result.returncode == code, (result.args, result.stderr)
        assert text in result.stderr and "Traceback" not in result.stderr, result.stderr
    assert len(cases[0][0].stderr.strip().splitlines()) == 1


def test_truncated_bag_plays_up_to_its_last_good_chunk(tmp_path, small_bag):
    data = (small_bag / "small_0.mcap").read_bytes()
    (small_bag / "metadata.yaml").unlink()
    (small_bag / "small_0.mcap").write_bytes(data[: len(data) - 200])  # summary section cut
    played = run_tool("bag_play", str(small_bag), "--rate", "10")
    assert played.returncode == 3, played.stderr  # EXIT_SKIPPED: the unreadable end
    assert "recovered 50 messages in 1 intact chunks" in played.stderr
    assert (
        "played 50 messages" in played.stderr and "unreadable end of small_0.mcap" in played.stderr
    )
    info = run_tool("bag_info", str(small_bag))
    assert info.returncode == 0 and "Count: 50" in info.stdout and "INCOMPLETE" in info.stdout
    assert "Truncated:" in info.stdout and "small_0.mcap" in info.stdout


def test_play_skips_a_damaged_chunk_plays_the_others_and_exits_non_zero(tmp_path):
    from palm_bags.bag_format import TopicRecord
    from palm_bags.bag_writer import BagWriter

    writer = BagWriter(tmp_path / "d", compression="none", chunk_size=600)
    writer.add_topic(TopicRecord("/chatter", "std_msgs/msg/String"))
    for i in range(60):
        writer.write(
            "/chatter", 10**18 + i * 10**6, 10**18, serialize_message(String(data=f"m{i:02d}"))
        )
    writer.close()
    path = tmp_path / "d" / "d_0.mcap"
    data = bytearray(path.read_bytes())
    data[data.index(b"m30")] ^= 0xFF
    path.write_bytes(bytes(data))
    summary = BagReader(tmp_path / "d").summary()
    (damaged,) = summary.files[0].damaged
    intact = summary.message_count
    assert 0 < intact < 60
    info = run_tool("bag_info", str(tmp_path / "d"))
    assert info.returncode == 0 and f"chunk {damaged.index} at byte {damaged.offset}" in info.stdout
    played = run_tool("bag_play", str(tmp_path / "d"), "--rate", "100")
    assert played.returncode == 3, played.stderr
    assert f"played {intact} messages" in played.stderr
    assert (
        "skipped 1 damaged chunk(s)" in played.stderr and f"chunk {damaged.index}" in played.stderr
    )
    nothing = run_tool(
        "bag_play", str(tmp_path / "d"), "--topics", "/chatter", "--start-offset", "100"
    )
    assert nothing.returncode == 3  # damage wins over "nothing played"


def test_play_exits_non_zero_when_nothing_was_played(small_bag):
    played = run_tool("bag_play", str(small_bag), "--start-offset", "10")
    assert played.returncode == 4 and "played 0 messages" in played.stderr, played.stderr


@pytest.mark.ros
def test_use_sim_time_stamps_messages_with_the_clock_topic(node, tmp_path):
    bag = tmp_path / "bag"
    clock = node.create_publisher(Clock, "/clock", QoSProfile(depth=10))
    chatter = node.create_publisher(String, "/chatter", RELIABLE)
    recorder = tool("bag_record", tmp_path, ["-o", str(bag), "/chatter", "--use-sim-time"])
    try:
        wait_subscribed(node, [chatter])
        assert spin_until(node, lambda: clock.get_subscription_count() > 0, 30)  # its clock

        def hold_clock(second: int, seconds: float) -> None:
            """Re-publish one sim time like a simulator would: the recorder's time source is
            best effort, depth 1, so a single /clock message may be dropped under load."""
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                clock.publish(Clock(clock=Time(sec=second)))
                spin_until(node, lambda: False, 0.02)

        for second in range(100, 105):
            hold_clock(second, 1.5)
            chatter.publish(String(data=str(second)))
            hold_clock(second, 0.3)
        acked([chatter])
        assert stop(recorder) == 0, log(tmp_path, "bag_record")
    finally:
        recorder.stop()
    stamps = {sequence(m.data): m.log_time for m in BagReader(bag).messages()}
    assert stamps == {s: s * 1_000_000_000 for s in range(100, 105)}


def test_a_header_stamp_ahead_of_the_last_clock_is_its_log_time(node, tmp_path):
    """/clock slower than a stream: a message stamped after the last /clock was received when
    sim time had reached its stamp, so that is its log_time; a stamp more than MAX_STAMP_LEAD
    ahead is not trusted and gets the /clock time, as a message without a header does."""
    bag = tmp_path / "bag"
    clock = node.create_publisher(Clock, "/clock", QoSProfile(depth=10))
    odom = node.create_publisher(Odometry, "/odom", RELIABLE)
    chatter = node.create_publisher(String, "/chatter", RELIABLE)
    recorder = tool("bag_record", tmp_path, ["-o", str(bag), "/odom", "/chatter", "--use-sim-time"])
    try:
        wait_subscribed(node, [odom, chatter])
        assert spin_until(node, lambda: clock.get_subscription_count() > 0, 30)
        end = time.monotonic() + 1.5
        while time.monotonic() < end:  # sim time 50 s, held (a best-effort /clock may drop one)
            clock.publish(Clock(clock=Time(sec=50)))
            spin_until(node, lambda: False, 0.02)
        for nanosec, sec in ((250_000_000, 50), (0, 53)):  # 0.25 s ahead; 3 s ahead
            msg = Odometry()
            msg.header.stamp = Time(sec=sec, nanosec=nanosec)
            odom.publish(msg)
        chatter.publish(String(data="no header"))
        acked([odom, chatter])
        assert stop(recorder) == 0, log(tmp_path, "bag_record")
    finally:
        recorder.stop()
    log_times = [(m.topic, m.log_time) for m in BagReader(bag).messages()]
    assert sorted(log_times) == [
        ("/chatter", 50_000_000_000),
        ("/odom", 50_000_000_000),
        ("/odom", 50_250_000_000),
    ]
