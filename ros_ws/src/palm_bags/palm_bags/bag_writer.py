"""Writing a rosbag2 MCAP bag folder: split files, bounded chunks, summary and metadata.yaml.

`BagWriter` does the file work; `QueuedBagWriter` runs it on its own thread so the ROS callback
only appends to a queue (chunk compression and disk writes never delay the subscriptions).
"""

from __future__ import annotations

import dataclasses
import heapq
import os
import queue
import threading
import time
from collections import deque
from pathlib import Path
from typing import BinaryIO

from mcap.writer import CompressionType, Writer

from .bag_format import (
    LIBRARY,
    MCAP_METADATA_KEY,
    MCAP_METADATA_NAME,
    MESSAGE_ENCODING,
    METADATA_FILE,
    PROFILE,
    SCHEMA_ENCODING,
    BagError,
    FileRecord,
    TopicRecord,
    dump_metadata,
    message_definition,
    metadata_dict,
    qos_yaml,
    serialized_metadata,
    split_file_name,
)
from .bag_loss import TopicLoss

COMPRESSIONS = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}


class BagWriter:
    """A bag folder being written: `<folder>/<folder>_<i>.mcap` files and, at close, metadata.yaml.

    A chunk is closed when it reaches `chunk_size` bytes or when `flush_chunk` is called (the
    queued writer does so at least every chunk interval), so a killed recorder leaves every
    closed chunk readable. Files split at `max_file_bytes` or `max_file_duration_ns` (0: never).
    """

    def __init__(
        self,
        bag_dir: Path,
        compression: str = "zstd",
        chunk_size: int = 1 << 20,
        max_file_bytes: int = 0,
        max_file_duration_ns: int = 0,
    ):
        if compression not in COMPRESSIONS:
            raise BagError(
                f"unknown compression '{compression}' (choose {', '.join(COMPRESSIONS)})"
            )
        if bag_dir.exists() and (not bag_dir.is_dir() or any(bag_dir.iterdir())):
            raise BagError(f"output '{bag_dir}' already exists and is not an empty folder")
        try:
            bag_dir.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise BagError(f"cannot create bag folder '{bag_dir}': {err.strerror}") from None
        self.bag_dir = bag_dir
        self._compression_name = compression
        self._compression = COMPRESSIONS[compression]
        self._chunk_size = chunk_size
        self._max_file_bytes = max_file_bytes
        self._max_file_duration_ns = max_file_duration_ns
        self.topics: dict[str, TopicRecord] = {}
        self.files: list[FileRecord] = []
        self._definitions: dict[str, str] = {}
        self._stream: BinaryIO | None = None
        self._mcap: Writer | None = None
        self._schema_ids: dict[str, int] = {}
        self._channel_ids: dict[str, int] = {}
        self.unflushed = 0
        self._open_file()

    def add_topic(self, topic: TopicRecord) -> None:
        """Declares a topic (its schema and channel) before its first message."""
        if topic.name in self.topics:
            return
        if topic.type not in self._definitions:
            try:
                self._definitions[topic.type] = message_definition(topic.type)
            except BagError:
                self._definitions[topic.type] = ""  # still recordable; decoders need the type
        self.topics[topic.name] = topic
        self._register(topic)

    def write(
        self, topic: str, log_time: int, publish_time: int, data: bytes, sequence: int = 0
    ) -> None:
        """Appends one serialized message, splitting the file first if it is full."""
        current = self.files[-1]
        if current.message_count and self._file_full(current, log_time):
            self._close_file()
            self._open_file()
            current = self.files[-1]
        self._mcap.add_message(
            self._channel_ids[topic], log_time, data, publish_time, sequence & 0xFFFFFFFF
        )
        if current.message_count == 0:
            current.start_ns = current.end_ns = log_time
        current.start_ns = min(current.start_ns, log_time)
        current.end_ns = max(current.end_ns, log_time)
        current.message_count += 1
        self.topics[topic].message_count += 1
        self.unflushed += 1

    def flush_chunk(self) -> None:
        """Closes the chunk in progress and hands it to the OS, so it survives a SIGKILL."""
        if self.unflushed:
            self._mcap.flush()
            self.unflushed = 0

    def close(self) -> dict:
        """Finishes the last file (summary, statistics, indexes) and writes metadata.yaml."""
        self._close_file()
        info = metadata_dict(list(self.topics.values()), self.files)
        path = self.bag_dir / METADATA_FILE
        tmp = path.with_suffix(".yaml.tmp")
        tmp.write_text(dump_metadata(info))
        os.replace(tmp, path)
        return info

    def successor(self, bag_dir: Path) -> "BagWriter":
        """A new bag at `bag_dir` with this one's settings and topics (none of its messages)."""
        successor = BagWriter(
            bag_dir,
            compression=self._compression_name,
            chunk_size=self._chunk_size,
            max_file_bytes=self._max_file_bytes,
            max_file_duration_ns=self._max_file_duration_ns,
        )
        for topic in self.topics.values():
            successor.add_topic(dataclasses.replace(topic, message_count=0))
        return successor

    @property
    def end_ns(self) -> int:
        """The latest log time written (0 before any message)."""
        return max((f.end_ns for f in self.files if f.message_count), default=0)

    def _file_full(self, current: FileRecord, log_time: int) -> bool:
        too_big = self._max_file_bytes and self._stream.tell() >= self._max_file_bytes
        too_long = (
            self._max_file_duration_ns and log_time - current.start_ns >= self._max_file_duration_ns
        )
        return bool(too_big or too_long)

    def _open_file(self) -> None:
        name = split_file_name(self.bag_dir, len(self.files))
        self._stream = open(self.bag_dir / name, "wb")  # noqa: SIM115 - closed in _close_file
        self._mcap = Writer(
            self._stream, chunk_size=self._chunk_size, compression=self._compression
        )
        self._mcap.start(profile=PROFILE, library=LIBRARY)
        self.files.append(FileRecord(path=name))
        self._schema_ids.clear()
        self._channel_ids.clear()
        for topic in self.topics.values():
            self._register(topic)
        self._stream.flush()

    def _register(self, topic: TopicRecord) -> None:
        if topic.type not in self._schema_ids:
            self._schema_ids[topic.type] = self._mcap.register_schema(
                topic.type, SCHEMA_ENCODING, self._definitions[topic.type].encode()
            )
        self._channel_ids[topic.name] = self._mcap.register_channel(
            topic.name,
            MESSAGE_ENCODING,
            self._schema_ids[topic.type],
            {
                "offered_qos_profiles": qos_yaml(topic.offered_qos),
                "topic_type_hash": topic.type_hash,
            },
        )

    def _close_file(self) -> None:
        if self._mcap is None:
            return
        info = metadata_dict(list(self.topics.values()), self.files)
        self._mcap.add_metadata(MCAP_METADATA_NAME, {MCAP_METADATA_KEY: serialized_metadata(info)})
        self._mcap.finish()
        self._stream.close()
        self._mcap = None
        self.unflushed = 0


@dataclasses.dataclass
class _Split:
    """A request to the writer thread: close the bag, go on in a new one at `bag_dir`."""

    bag_dir: Path
    done: threading.Event = dataclasses.field(default_factory=threading.Event)


class QueuedBagWriter:
    """A `BagWriter` driven from its own thread through a queue; `write_batches` never blocks.

    The queue keeps arrival order (topic declarations and batches alike), and the thread closes
    the chunk in progress whenever it is older than `chunk_interval` seconds. It also counts,
    per topic, the messages lost before they reached us (jumps in the publishers' sequence
    numbers, `bag_loss.TopicLoss`), so the recorder can warn while recording and report at the
    end. `split` closes the bag and goes on in a new one, which begins with the last `repeat`
    messages of each topic named in it (the latched ones a new bag needs, such as /tf_static).
    """

    _STOP = object()

    def __init__(
        self, writer: BagWriter, chunk_interval: float = 1.0, repeat: dict[str, int] | None = None
    ):
        self.writer = writer
        self.chunk_interval = chunk_interval
        self.closed: list[tuple[Path, int]] = []  # the bags closed by splits: folder, messages
        self._latched: dict[str, deque] = {t: deque(maxlen=n) for t, n in (repeat or {}).items()}
        self.received = 0
        self.error: str | None = None
        self.losses: dict[str, TopicLoss] = {}
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run, name="bag_writer", daemon=True)
        self._thread.start()

    @property
    def lost(self) -> int:
        """Messages lost so far on every topic whose sequence numbers could be checked."""
        return sum(loss.lost for loss in list(self.losses.values()) if loss.checked)

    @property
    def backlog(self) -> int:
        """Queued items the writer thread has not written yet (topic declarations or batches)."""
        return self._queue.qsize()

    def add_topic(self, topic: TopicRecord) -> None:
        self._queue.put(topic)

    def write_batches(self, batches: list[tuple[str, list[tuple[int, int, bytes, int]]]]) -> None:
        """Queues one take: per topic, its messages in receipt order, (log_time, publish_time,
        data, sequence) each; they are written merged by log_time."""
        self.received += sum(len(items) for _, items in batches)
        self._queue.put(batches)

    def split(self, bag_dir: Path) -> threading.Event:
        """Everything queued so far goes to the bag, which is then closed (complete, with
        metadata.yaml), and what is queued later to a new bag at `bag_dir`. Returns at once, with
        the event the writer thread sets once it has split (it may be seconds behind under
        load); if the new bag cannot be made, recording stops and `close` raises the BagError."""
        request = _Split(bag_dir)
        self._queue.put(request)
        return request.done

    def close(self, timeout: float = 60.0) -> dict:
        """Writes everything still queued, then closes the bag; raises BagError on a write error."""
        self._queue.put(self._STOP)
        self._thread.join(timeout)
        if self._thread.is_alive():
            raise BagError(f"bag writer did not finish within {timeout:.0f} s")
        if self.error:
            raise BagError(self.error)
        return self._result

    def _run(self) -> None:
        writer = self.writer
        chunk_started = None
        try:
            while True:
                try:
                    item = self._queue.get(timeout=min(0.1, self.chunk_interval))
                except queue.Empty:
                    item = None
                if item is self._STOP:
                    break
                if isinstance(item, TopicRecord):
                    writer.add_topic(item)
                elif isinstance(item, _Split):
                    writer = self._split(item)
                    if writer is None:
                        return
                    chunk_started = None
                elif item is not None:
                    self._write(item)
                    chunk_started = chunk_started or time.monotonic()
                if chunk_started and time.monotonic() - chunk_started >= self.chunk_interval:
                    writer.flush_chunk()
                    chunk_started = None
            self._result = writer.close()
        except (OSError, ValueError, KeyError) as err:
            self.error = f"writing the bag failed: {err}"

    def _split(self, request: _Split) -> BagWriter | None:
        """In the writer thread: the old bag closed, the new one begun (None if it could not
        be made: recording stops, and `close` raises the error)."""
        old = self.writer
        end = old.end_ns
        try:
            info = old.close()
            self.writer = old.successor(request.bag_dir)
        except (BagError, OSError) as err:
            self.error = f"splitting the bag into '{request.bag_dir}' failed: {err}"
            request.done.set()
            return None
        # the latched messages, logged as a recorder started at the split would have them
        repeated = sorted(
            ((item, topic) for topic, items in self._latched.items() for item in items),
            key=lambda entry: entry[0][0],
        )
        for (_, publish_time, data, sequence), topic in repeated:
            self.writer.write(topic, end, publish_time, data, sequence)
        self.closed.append((old.bag_dir, info["message_count"]))
        request.done.set()
        return self.writer

    def _write(self, batches: list[tuple[str, list[tuple[int, int, bytes, int]]]]) -> None:
        write = self.writer.write
        for topic, items in batches:
            if topic not in self.losses:
                self.losses[topic] = TopicLoss(topic)
            count = self.losses[topic].count
            for log_time, _, _, sequence in items:
                count(sequence, log_time)
            if topic in self._latched:
                self._latched[topic].extend(items)
        if len(batches) == 1:
            topic, items = batches[0]
            merged = ((topic, item) for item in items)
        else:
            merged = heapq.merge(
                *([(topic, item) for item in items] for topic, items in batches),
                key=lambda entry: entry[1][0],
            )
        for topic, (log_time, publish_time, data, sequence) in merged:
            write(topic, log_time, publish_time, data, sequence)
