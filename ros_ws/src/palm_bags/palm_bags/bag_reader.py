"""Reading rosbag2 MCAP bags, including bags whose recorder was killed.

A complete file is summarised from its MCAP summary section; a file without one (SIGKILL,
full disk) is read record by record up to its last intact chunk, and the reader says how much
it recovered. Every problem is a `BagError` with a one-line message, never a traceback.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Footer, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from .bag_format import (METADATA_FILE, BagError, TopicRecord, first_line, load_metadata,
                         parse_qos)


@dataclass(frozen=True)
class BagMessage:
    """One recorded message: serialized CDR bytes, its receive (log) and publish times, and the
    publisher's sequence number (bag_record stores DDS's; 0 when unknown)."""

    topic: str
    log_time: int
    publish_time: int
    data: bytes
    sequence: int = 0


@dataclass
class FileSummary:
    """What one MCAP file holds, and whether it was closed properly."""

    path: Path
    size: int
    message_count: int = 0
    start_ns: int = 0
    end_ns: int = 0
    chunks: int = 0
    compression: set[str] = field(default_factory=set)
    complete: bool = True
    readable_bytes: int = 0
    error: str = ""

    def recovery_note(self) -> str:
        """The warning for a truncated file: how much of it could be read."""
        return (f"{self.path.name} is truncated or corrupt ({self.error}): recovered "
                f"{self.message_count} messages in {self.chunks} chunks, "
                f"{self.readable_bytes} of {self.size} bytes")


@dataclass
class BagSummary:
    """A whole bag: its files, topics with types and counts, and time span."""

    files: list[FileSummary]
    topics: dict[str, TopicRecord]

    @property
    def message_count(self) -> int:
        return sum(f.message_count for f in self.files)

    @property
    def start_ns(self) -> int:
        return min((f.start_ns for f in self.files if f.message_count), default=0)

    @property
    def end_ns(self) -> int:
        return max((f.end_ns for f in self.files if f.message_count), default=0)

    @property
    def complete(self) -> bool:
        return all(f.complete for f in self.files)


class BagReader:
    """A bag folder (metadata.yaml and .mcap files) or a single .mcap file, opened for reading."""

    def __init__(self, path: Path | str):
        self.path = Path(path)
        self.warnings: list[str] = []
        self.metadata: dict | None = None
        self.files = self._resolve_files()
        self._summary: BagSummary | None = None

    def summary(self) -> BagSummary:
        """Files, topics and counts: from each file's summary, or by reading a truncated file."""
        if self._summary is None:
            files, topics = [], {}
            for path in self.files:
                summary = _summary_from_index(path, topics)
                if summary is None:
                    summary = FileSummary(path=path, size=path.stat().st_size)
                    for _ in _scan(path, summary, topics, None):
                        pass
                    if not summary.complete:
                        self.warnings.append(summary.recovery_note())
                files.append(summary)
            self._summary = BagSummary(files, topics)
        return self._summary

    def messages(self, topics: set[str] | None = None) -> Iterator[BagMessage]:
        """Every message (of `topics`, if given) in file order, up to the last intact chunk."""
        for path in self.files:
            scan = FileSummary(path=path, size=path.stat().st_size)
            yield from _scan(path, scan, {}, topics)
            if not scan.complete and scan.recovery_note() not in self.warnings:
                self.warnings.append(scan.recovery_note())

    def _resolve_files(self) -> list[Path]:
        path = self.path
        if not path.exists():
            raise BagError(f"no bag at '{path}'")
        if path.is_file():
            if path.name == METADATA_FILE:
                path = self.path = path.parent
            elif path.suffix == ".mcap":
                return [path]
            else:
                raise BagError(f"'{path}' is neither a bag folder nor an .mcap file")
        metadata_path = path / METADATA_FILE
        if metadata_path.is_file():
            self.metadata = load_metadata(metadata_path)
            files = [path / name for name in self.metadata["relative_file_paths"]]
            missing = [f.name for f in files if not f.is_file()]
            if missing:
                raise BagError(f"bag '{path}' lists missing file(s): {', '.join(missing)}")
            return files
        files = sorted(path.glob("*.mcap"), key=_split_index)
        if not files:
            raise BagError(f"'{path}' holds no {METADATA_FILE} and no .mcap files")
        self.warnings.append(f"'{path}' has no {METADATA_FILE} (the recorder did not close it); "
                             "reading its .mcap files directly")
        return files


def _split_index(path: Path) -> tuple[int, str]:
    match = re.search(r"_(\d+)\.mcap$", path.name)
    return (int(match.group(1)) if match else 0, path.name)


def _topic(channel: Channel, schemas: dict[int, Schema]) -> TopicRecord:
    schema = schemas.get(channel.schema_id)
    if schema is None:
        raise BagError(f"channel {channel.topic} has no schema")
    try:
        qos = parse_qos(channel.metadata.get("offered_qos_profiles", ""))
    except BagError:
        qos = []
    return TopicRecord(name=channel.topic, type=schema.name, offered_qos=qos,
                       type_hash=channel.metadata.get("topic_type_hash", ""))


def _summary_from_index(path: Path, topics: dict[str, TopicRecord]) -> FileSummary | None:
    """The file's summary section, or None when it has none (then the file must be scanned)."""
    try:
        with open(path, "rb") as stream:
            summary = make_reader(stream).get_summary()
    # A damaged end of file fails in many ways (struct, EOF, magic): all mean "scan it instead".
    except Exception:  # noqa: BLE001
        return None
    if summary is None or summary.statistics is None:
        return None
    stats = summary.statistics
    result = FileSummary(path=path, size=path.stat().st_size, message_count=stats.message_count,
                         start_ns=stats.message_start_time, end_ns=stats.message_end_time,
                         chunks=stats.chunk_count, readable_bytes=path.stat().st_size,
                         compression={c.compression or "none" for c in summary.chunk_indexes})
    for channel_id, channel in summary.channels.items():
        record = topics.setdefault(channel.topic, _topic(channel, summary.schemas))
        record.message_count += stats.channel_message_counts.get(channel_id, 0)
    return result


def _scan(path: Path, summary: FileSummary, topics: dict[str, TopicRecord],
          wanted: set[str] | None) -> Iterator[BagMessage]:
    """Reads a file record by record, filling `summary`; stops quietly at the first bad record."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, str] = {}
    with open(path, "rb") as stream:
        reader = StreamReader(stream, emit_chunks=True)
        records = reader.records
        try:
            for record in records:
                if isinstance(record, Chunk):
                    inner = breakup_chunk(record, validate_crc=True)
                    summary.chunks += 1
                    summary.compression.add(record.compression or "none")
                else:
                    inner = [record]
                messages = []
                for item in inner:
                    if isinstance(item, Schema):
                        schemas[item.id] = item
                    elif isinstance(item, Channel):
                        channels[item.id] = item.topic
                        topics.setdefault(item.topic, _topic(item, schemas))
                    elif isinstance(item, Message):
                        messages.append(item)
                # A chunk counts only once all of it decoded: its messages go out together.
                for message in messages:
                    topic = channels[message.channel_id]
                    _count(summary, topics[topic], message.log_time)
                    if wanted is None or topic in wanted:
                        yield BagMessage(topic, message.log_time, message.publish_time,
                                         bytes(message.data), message.sequence)
                summary.readable_bytes = stream.tell()
                if isinstance(record, Footer):
                    return
        except BagError:
            raise
        # Any failure to decode past this point is damage (truncation, corruption): what was
        # read so far is kept, the rest of the file is reported as lost.
        except Exception as err:  # noqa: BLE001
            if summary.readable_bytes == 0:
                raise BagError(f"{path.name} is not a readable MCAP file: {first_line(err)}") \
                    from None
            summary.complete = False
            summary.error = first_line(err) if not isinstance(err, StopIteration) else "ends early"
            return
    summary.complete = False
    summary.error = "no footer"


def _count(summary: FileSummary, topic: TopicRecord, log_time: int) -> None:
    if summary.message_count == 0:
        summary.start_ns = summary.end_ns = log_time
    summary.start_ns = min(summary.start_ns, log_time)
    summary.end_ns = max(summary.end_ns, log_time)
    summary.message_count += 1
    topic.message_count += 1
