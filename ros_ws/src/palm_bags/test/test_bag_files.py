"""Bag files without DDS: writing, splitting, rosbags as an independent reader, damage recovery."""

import shutil
import time
from pathlib import Path

import pytest
import yaml
from geometry_msgs.msg import Twist, Vector3
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from std_msgs.msg import String

from palm_bags.bag_format import BagError, QosRecord, TopicRecord, type_hash
from palm_bags.bag_reader import BagReader
from palm_bags.bag_writer import BagWriter, QueuedBagWriter

T0 = 1_700_000_000_000_000_000
LATCHED = [QosRecord(history="unknown", depth=0, durability="transient_local")]


def stream(count: int) -> list[tuple[str, int, bytes]]:
    """A known interleaving of two topics: (topic, log time, CDR bytes)."""
    out = []
    for i in range(count):
        if i % 3 == 0:
            out.append(
                (
                    "/cmd_vel",
                    T0 + i * 1_000_000,
                    serialize_message(Twist(linear=Vector3(x=float(i)))),
                )
            )
        else:
            out.append(("/chatter", T0 + i * 1_000_000, serialize_message(String(data=f"m{i}"))))
    return out


def write_bag(bag: Path, messages, **options) -> BagWriter:
    writer = BagWriter(bag, **options)
    writer.add_topic(
        TopicRecord("/chatter", "std_msgs/msg/String", LATCHED, type_hash("std_msgs/msg/String"))
    )
    writer.add_topic(
        TopicRecord(
            "/cmd_vel",
            "geometry_msgs/msg/Twist",
            [QosRecord()],
            type_hash("geometry_msgs/msg/Twist"),
        )
    )
    for topic, stamp, data in messages:
        writer.write(topic, stamp, stamp - 5, data)
    return writer


def rosbags_view(bag: Path) -> tuple[dict, list]:
    """What rosbags sees: {topic: (type, count)} and every message deserialized."""
    with AnyReader([bag], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        topics = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
        decoded = [
            (c.topic, t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()
        ]
    return topics, decoded


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_closed_bag_is_read_back_exactly_by_us_and_by_rosbags(tmp_path, compression):
    bag = tmp_path / "run"
    messages = stream(300)
    info = write_bag(bag, messages, compression=compression, chunk_size=2000).close()
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run_0.mcap"]
    reader = BagReader(bag)
    got = [(m.topic, m.log_time, m.data) for m in reader.messages()]
    assert got == messages
    assert [m.publish_time for m in reader.messages()] == [s - 5 for _, s, _ in messages]
    summary = reader.summary()
    assert summary.complete and summary.files[0].chunks > 1 and not reader.warnings
    assert {t: r.message_count for t, r in summary.topics.items()} == {
        "/chatter": 200,
        "/cmd_vel": 100,
    }
    assert summary.topics["/chatter"].offered_qos == LATCHED
    topics, decoded = rosbags_view(bag)
    assert topics == {
        "/chatter": ("std_msgs/msg/String", 200),
        "/cmd_vel": ("geometry_msgs/msg/Twist", 100),
    }
    assert [d.data for t, _, d in decoded if t == "/chatter"] == [
        f"m{i}" for i in range(300) if i % 3
    ]
    assert info["message_count"] == 300 and info["duration"]["nanoseconds"] == 299_000_000


def test_metadata_yaml_is_rosbag2_version_9(tmp_path):
    write_bag(tmp_path / "b", stream(10)).close()
    info = yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"
    ]
    assert list(info) == [
        "version",
        "storage_identifier",
        "duration",
        "starting_time",
        "message_count",
        "topics_with_message_count",
        "compression_format",
        "compression_mode",
        "relative_file_paths",
        "files",
        "custom_data",
        "ros_distro",
    ]
    assert (info["version"], info["storage_identifier"], info["ros_distro"]) == (9, "mcap", "jazzy")
    chatter = info["topics_with_message_count"][0]
    assert chatter["topic_metadata"]["offered_qos_profiles"][0]["durability"] == "transient_local"
    assert chatter["topic_metadata"]["type_description_hash"] == type_hash("std_msgs/msg/String")
    assert info["files"] == [
        {
            "path": "b_0.mcap",
            "starting_time": {"nanoseconds_since_epoch": T0},
            "duration": {"nanoseconds": 9_000_000},
            "message_count": 10,
        }
    ]


@pytest.mark.parametrize("split", [{"max_file_bytes": 3000}, {"max_file_duration_ns": 50_000_000}])
def test_split_bag_has_every_message_once_across_its_files(tmp_path, split):
    bag = tmp_path / "split"
    messages = stream(400)
    info = write_bag(bag, messages, chunk_size=500, **split).close()
    assert len(info["files"]) > 2
    assert info["relative_file_paths"] == [f"split_{i}.mcap" for i in range(len(info["files"]))]
    assert sum(f["message_count"] for f in info["files"]) == 400
    assert [(m.topic, m.log_time, m.data) for m in BagReader(bag).messages()] == messages
    topics, decoded = rosbags_view(bag)
    assert topics["/chatter"][1] + topics["/cmd_vel"][1] == len(decoded) == 400


def unclosed_copy(tmp_path: Path, flushed: int, extra: int) -> tuple[Path, list]:
    """A bag as a SIGKILL leaves it: `flushed` messages in closed chunks, `extra` still open."""
    bag = tmp_path / "killed"
    messages = stream(flushed + extra)
    writer = write_bag(bag, messages[:flushed], chunk_size=1 << 20)
    writer.flush_chunk()
    for topic, stamp, data in messages[flushed:]:
        writer.write(topic, stamp, stamp, data)
    copy = tmp_path / "copy"
    shutil.copytree(bag, copy)
    writer.close()
    return copy, messages[:flushed]


def test_killed_recorder_bag_keeps_every_closed_chunk(tmp_path):
    bag, flushed = unclosed_copy(tmp_path, flushed=120, extra=30)
    reader = BagReader(bag)
    summary = reader.summary()
    assert not summary.complete and summary.message_count == 120
    assert any("no metadata.yaml" in w for w in reader.warnings)
    assert any(
        "truncated (no footer: the writer did not close it): recovered 120 messages" in w
        for w in reader.warnings
    )
    assert [(m.topic, m.log_time, m.data) for m in reader.messages()] == flushed


def test_any_truncation_recovers_a_prefix_of_whole_chunks(tmp_path):
    bag = tmp_path / "b"
    messages = stream(200)
    write_bag(bag, messages, chunk_size=800).close()
    data = (bag / "b_0.mcap").read_bytes()
    (bag / "metadata.yaml").unlink()
    full_chunks = BagReader(bag).summary().files[0].chunks
    seen_counts = set()
    for cut in range(200, len(data), 97):
        (bag / "b_0.mcap").write_bytes(data[:cut])
        reader = BagReader(bag)
        got = [(m.topic, m.log_time, m.data) for m in reader.messages()]
        assert got == messages[: len(got)], cut
        assert reader.summary().message_count == len(got)
        seen_counts.add(len(got))
    assert len(seen_counts) >= full_chunks - 1  # each closed chunk adds to what is recovered


@pytest.mark.parametrize("summary", [True, False], ids=["indexed", "no-summary"])
def test_a_damaged_chunk_is_named_and_skipped_and_every_intact_one_read(tmp_path, summary):
    bag = tmp_path / "b"
    messages = stream(200)
    write_bag(bag, messages, chunk_size=800, compression="none").close()
    path = bag / "b_0.mcap"
    data = bytearray(path.read_bytes())
    data[data.index(b"m151")] ^= 0xFF  # one flipped byte in a message inside a later chunk
    if not summary:
        data = data[: data.rindex(b"m199") + 4]  # and the end cut off, as a SIGKILL leaves it
    path.write_bytes(bytes(data))
    reader = BagReader(path)
    got = [(m.topic, m.log_time, m.data) for m in reader.messages()]
    assert 0 < len(got) < 200 and set(got) <= set(messages)
    read_up_to = messages.index(got[-1]) + 1  # without a summary, a cut end loses the tail too
    assert read_up_to == 200 or not summary
    missing = [m for m in messages[:read_up_to] if m not in got]
    assert ("/chatter", T0 + 151 * 1_000_000, messages[151][2]) in missing
    # exactly one chunk is lost: consecutive messages around the flipped byte, nothing else
    first, last = messages.index(missing[0]), messages.index(missing[-1])
    assert missing == messages[first : last + 1] and first <= 151 <= last
    file = reader.summary().files[0]
    assert len(file.damaged) == 1 and file.message_count == len(got)
    chunk = file.damaged[0]
    assert (chunk.start_ns, chunk.end_ns) == (missing[0][1], missing[-1][1])
    assert any(
        f"chunk {chunk.index} at byte {chunk.offset} is damaged" in w
        and f"{missing[0][1] / 1e9:.9f} to {missing[-1][1] / 1e9:.9f} s skipped" in w
        for w in reader.warnings
    )
    assert bool(file.truncated) == (not summary)


def test_a_cut_end_magic_is_reported_as_truncation(tmp_path):
    bag = tmp_path / "b"
    messages = stream(50)
    write_bag(bag, messages).close()
    path = bag / "b_0.mcap"
    path.write_bytes(path.read_bytes()[:-3])
    reader = BagReader(bag)
    assert [(m.topic, m.log_time, m.data) for m in reader.messages()] == messages
    assert reader.summary().files[0].truncated == "end magic cut: 5 of 8 bytes"
    assert not reader.summary().complete


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda d: d / "missing", "no bag at"),
        (lambda d: (d / "empty").mkdir() or d / "empty", "no metadata.yaml and no .mcap"),
        (lambda d: (d / "x.txt").write_text("hello") and d / "x.txt", "neither a bag folder"),
        (
            lambda d: (d / "junk.mcap").write_bytes(b"\x01" * 100) and d / "junk.mcap",
            "not a readable MCAP file",
        ),
    ],
)
def test_bad_input_is_one_line_bag_error(tmp_path, make, message):
    with pytest.raises(BagError, match=message) as err:
        BagReader(make(tmp_path)).summary()
    assert "\n" not in str(err.value)


def test_bad_metadata_is_reported(tmp_path):
    bag = tmp_path / "b"
    write_bag(bag, stream(5)).close()
    meta = bag / "metadata.yaml"
    text = meta.read_text()
    meta.write_text(text.replace("b_0.mcap", "b_7.mcap"))
    with pytest.raises(BagError, match="missing file"):
        BagReader(bag)
    meta.write_text("rosbag2_bagfile_information: [unclosed")
    with pytest.raises(BagError, match="cannot read"):
        BagReader(bag)
    meta.write_text("just text")
    with pytest.raises(BagError, match="not a rosbag2 metadata"):
        BagReader(bag)


def test_writer_refuses_a_used_output_folder_and_unknown_compression(tmp_path):
    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "file").write_text("x")
    with pytest.raises(BagError, match="already exists"):
        BagWriter(tmp_path / "used")
    with pytest.raises(BagError, match="unknown compression"):
        BagWriter(tmp_path / "new", compression="bz2")


def test_queued_writer_keeps_order_and_closes_chunks_by_age(tmp_path):
    bag = tmp_path / "q"
    queued = QueuedBagWriter(BagWriter(bag), chunk_interval=0.05)
    queued.add_topic(TopicRecord("/chatter", "std_msgs/msg/String"))
    chatter = [m for m in stream(60) if m[0] == "/chatter"]
    skipped = 25  # one sequence number never arrives: the writer counts it lost
    for first, end in ((0, 10), (10, 20), (20, 40)):
        queued.write_batches(
            [
                (
                    "/chatter",
                    [
                        (stamp, stamp, data, i + 1 + (i >= skipped))
                        for i, (_, stamp, data) in enumerate(chatter[first:end], first)
                    ],
                )
            ]
        )
        time.sleep(0.3)  # longer than the chunk interval: the open chunk must be closed
    info = queued.close()
    assert info["message_count"] == queued.received == 40
    assert (queued.lost, queued.losses["/chatter"].gaps) == (1, [(chatter[skipped][1], 1)])
    assert [m.data for m in BagReader(bag).messages()] == [d for _, _, d in chatter]
    assert BagReader(bag).summary().files[0].chunks == 3  # 1 MiB chunks: closed by age only


def test_a_split_closes_the_bag_and_the_next_begins_with_the_repeated_latched(tmp_path):
    """The recorder's split between trials: every message in exactly one bag, in order; the new
    bag declares every topic and begins with the last message of each repeated topic, logged
    at the split; a topic not repeated (the policy's latched result) does not come back."""
    queued = QueuedBagWriter(BagWriter(tmp_path / "first"), repeat={"/chatter": 1})
    queued.add_topic(TopicRecord("/chatter", "std_msgs/msg/String", LATCHED))
    queued.add_topic(TopicRecord("/cmd_vel", "geometry_msgs/msg/Twist", LATCHED))
    messages = stream(30)

    def write(part):
        for topic, stamp, data in part:
            queued.write_batches([(topic, [(stamp, stamp - 5, data, 0)])])

    write(messages[:20])
    split = queued.split(tmp_path / "second")  # returns at once: the writer splits in order
    write(messages[20:])
    assert split.wait(10)
    info = queued.close()
    assert queued.closed == [(tmp_path / "first", 20)]
    first = [(m.topic, m.log_time, m.data) for m in BagReader(tmp_path / "first").messages()]
    assert first == messages[:20]
    second = [(m.topic, m.log_time, m.data) for m in BagReader(tmp_path / "second").messages()]
    last_chatter = next(m for m in reversed(messages[:20]) if m[0] == "/chatter")
    assert second[0] == ("/chatter", messages[19][1], last_chatter[2])  # at the split
    assert second[1:] == messages[20:]
    assert info["message_count"] == 11
    assert {t["topic_metadata"]["name"] for t in info["topics_with_message_count"]} == {
        "/chatter",
        "/cmd_vel",
    }


def test_a_split_into_a_used_folder_stops_recording_with_the_reason(tmp_path):
    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "x").write_text("")
    queued = QueuedBagWriter(BagWriter(tmp_path / "first"))
    assert queued.split(tmp_path / "used").wait(10)
    with pytest.raises(BagError, match="splitting the bag into .* failed: .* already exists"):
        queued.close()
    assert (tmp_path / "first" / "metadata.yaml").is_file()  # the first bag is complete
