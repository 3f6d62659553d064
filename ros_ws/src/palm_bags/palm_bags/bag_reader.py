"""Reading rosbag2 MCAP bags, including bags whose recorder was killed.

Every chunk's CRC is checked. A complete file is read chunk by chunk through its chunk index, so
a damaged chunk is skipped (and named, with its time range) while every intact one is read; a
file without a summary (SIGKILL, full disk) is read record by record, skipping damaged chunks the
same way, up to where its records stop (truncation, reported with the byte it stops at, a cut
end magic included). Every problem is a `BagError` with a one-line message, never a traceback.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, ChunkIndex, Footer, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk


from .bag_format import METADATA_FILE, BagError, TopicRecord, first_line, load_metadata, parse_qos

MAGIC = b"\x89MCAP0\r\n"


@dataclass(frozen=True)
class BagMessage:
    """One recorded message: serialized CDR bytes, its receive (log) and publish times, and the
    publisher's sequence number (bag_record stores DDS's; 0 when unknown)."""

    topic: str
    log_time: int
    publish_time: int
    data: bytes
    sequence: int = 0


@dataclass(frozen=True)
class DamagedChunk:
    """A chunk whose CRC (or content) did not check: its messages are not read."""

    index: int  # 0-based position among the file's chunks
    offset: int  # byte offset of the chunk record
    start_ns: int
    end_ns: int
    reason: str

    def describe(self, file_name: str) -> str:
        return (
            f"{file_name}: chunk {self.index} at byte {self.offset} is damaged "
            f"({self.reason}): messages logged {self.start_ns / 1e9:.9f} to "
            f"{self.end_ns / 1e9:.9f} s skipped"
        )


@dataclass
class FileSummary:
    """What one MCAP file holds, which chunks are damaged, and whether it ends properly."""

    path: Path
    size: int
    message_count: int = 0
    start_ns: int = 0
    end_ns: int = 0
    chunks: int = 0
    compression: set[str] = field(default_factory=set)
    damaged: list[DamagedChunk] = field(default_factory=list)
    truncated: str = ""  # why the file ends early ("" when it ends with footer and magic)
    indexed: bool = False  # read through its summary's chunk index
    readable_bytes: int = 0

    @property
    def complete(self) -> bool:
        return not self.damaged and not self.truncated

    def notes(self) -> list[str]:
        """One line per problem: each damaged chunk, then the truncation."""
        lines = [chunk.describe(self.path.name) for chunk in self.damaged]
        if self.truncated:
            lines.append(
                f"{self.path.name} is truncated ({self.truncated}): recovered "
                f"{self.message_count} messages in {self.chunks} intact chunks, "
                f"{self.readable_bytes} of {self.size} bytes"
            )
        return lines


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
        """Files, topics and counts of what is readable, every chunk's CRC checked."""
        if self._summary is None:
            files, topics = [], {}
            for path in self.files:
                summary = FileSummary(path=path, size=path.stat().st_size)
                for _ in read_file(path, summary, topics, None):
                    pass
                self._note(summary)
                files.append(summary)
            self._summary = BagSummary(files, topics)
        return self._summary

    def messages(self, topics: set[str] | None = None) -> Iterator[BagMessage]:
        """Every readable message (of `topics`, if given) in file order, damaged chunks skipped."""
        for path in self.files:
            summary = FileSummary(path=path, size=path.stat().st_size)
            yield from read_file(path, summary, {}, topics)
            self._note(summary)

    def _note(self, summary: FileSummary) -> None:
        for line in summary.notes():
            if line not in self.warnings:
                self.warnings.append(line)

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
        files = sorted(path.glob("*.mcap"), key=split_index)
        if not files:
            raise BagError(f"'{path}' holds no {METADATA_FILE} and no .mcap files")
        self.warnings.append(
            f"'{path}' has no {METADATA_FILE} (the recorder did not close it); "
            "reading its .mcap files directly"
        )
        return files


def split_index(path: Path) -> tuple[int, str]:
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
    return TopicRecord(
        name=channel.topic,
        type=schema.name,
        offered_qos=qos,
        type_hash=channel.metadata.get("topic_type_hash", ""),
    )


def read_file(
    path: Path,
    summary: FileSummary,
    topics: dict[str, TopicRecord],
    wanted: set[str] | None,
    seen: dict[str, tuple] | None = None,
) -> Iterator[BagMessage]:
    """A file's readable messages, filling `summary` and `topics` (and `seen`: topic -> its
    (Schema, Channel) records, for rewriting the file): through its chunk index when it has a
    summary, else record by record."""
    seen = {} if seen is None else seen
    with open(path, "rb") as stream:
        index = _summary(stream)
        if index is not None and index.chunk_indexes:
            summary.indexed = True
            yield from _read_indexed(stream, index, summary, topics, wanted, seen)
        else:
            stream.seek(0)
            yield from _scan(stream, summary, topics, wanted, seen)


def _summary(stream):
    """The file's MCAP summary (None without one: killed writer, cut end, damaged footer)."""
    try:
        return make_reader(stream).get_summary()
    # A damaged end of file fails in many ways (struct, EOF, magic): all mean "scan it instead".
    except Exception:  # noqa: BLE001
        return None


def _read_indexed(
    stream,
    index,
    summary: FileSummary,
    topics: dict[str, TopicRecord],
    wanted: set[str] | None,
    seen: dict[str, tuple],
) -> Iterator[BagMessage]:
    schemas = dict(index.schemas)
    channels = {}
    for channel_id, channel in index.channels.items():
        channels[channel_id] = channel.topic
        topics.setdefault(channel.topic, _topic(channel, schemas))
        seen.setdefault(channel.topic, (schemas.get(channel.schema_id), channel))
    chunk_indexes: list[ChunkIndex] = sorted(
        index.chunk_indexes, key=lambda c: c.chunk_start_offset
    )
    for i, chunk_index in enumerate(chunk_indexes):
        try:
            stream.seek(chunk_index.chunk_start_offset + 1 + 8)  # opcode, record length
            chunk = Chunk.read(ReadDataStream(stream))
            records = breakup_chunk(chunk, validate_crc=True)
        except Exception as err:  # noqa: BLE001 - any decoding failure means a damaged chunk
            summary.damaged.append(
                DamagedChunk(
                    i,
                    chunk_index.chunk_start_offset,
                    chunk_index.message_start_time,
                    chunk_index.message_end_time,
                    first_line(err),
                )
            )
            continue
        summary.chunks += 1
        summary.compression.add(chunk.compression or "none")
        yield from _messages(records, schemas, channels, summary, topics, wanted, seen)
    summary.readable_bytes = summary.size


def _scan(
    stream,
    summary: FileSummary,
    topics: dict[str, TopicRecord],
    wanted: set[str] | None,
    seen: dict[str, tuple],
) -> Iterator[BagMessage]:
    """Reads a file record by record, skipping damaged chunks, up to where its records stop."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, str] = {}
    reader = StreamReader(stream, emit_chunks=True)
    chunk_number = 0
    try:
        for record in reader.records:
            if isinstance(record, Chunk):
                offset = summary.readable_bytes
                chunk_number += 1
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except Exception as err:  # noqa: BLE001 - a damaged chunk; its framing held
                    summary.damaged.append(
                        DamagedChunk(
                            chunk_number - 1,
                            offset,
                            record.message_start_time,
                            record.message_end_time,
                            first_line(err),
                        )
                    )
                    summary.readable_bytes = stream.tell()
                    continue
                summary.chunks += 1
                summary.compression.add(record.compression or "none")
            else:
                inner = [record]
            yield from _messages(inner, schemas, channels, summary, topics, wanted, seen)
            summary.readable_bytes = stream.tell()
            if isinstance(record, Footer):
                break
        else:
            summary.truncated = "no footer: the writer did not close it"
            return
    except BagError:
        raise
    # A record that does not decode ends what can be read: truncation (or damage to a record's
    # framing); what was read so far is kept.
    except Exception as err:  # noqa: BLE001
        if summary.readable_bytes == 0:
            raise BagError(
                f"{summary.path.name} is not a readable MCAP file: {first_line(err)}"
            ) from None
        if summary.readable_bytes == summary.size:
            summary.truncated = "no footer: the writer did not close it"
        elif isinstance(err, (EOFError, StopIteration)) or "EndOfFile" in type(err).__name__:
            summary.truncated = f"ends inside a record at byte {summary.readable_bytes}"
        else:
            summary.truncated = f"{first_line(err)} at byte {summary.readable_bytes}"
        return
    tail = stream.read(len(MAGIC))
    if tail != MAGIC:
        summary.truncated = f"end magic cut: {len(tail)} of {len(MAGIC)} bytes"


def _messages(
    records,
    schemas: dict[int, Schema],
    channels: dict[int, str],
    summary: FileSummary,
    topics: dict[str, TopicRecord],
    wanted: set[str] | None,
    seen: dict[str, tuple],
) -> Iterator[BagMessage]:
    """The messages among decoded records (whole chunks: a chunk counts once it all decoded)."""
    messages = []
    for item in records:
        if isinstance(item, Schema):
            schemas[item.id] = item
        elif isinstance(item, Channel):
            channels[item.id] = item.topic
            topics.setdefault(item.topic, _topic(item, schemas))
            seen.setdefault(item.topic, (schemas.get(item.schema_id), item))
        elif isinstance(item, Message):
            messages.append(item)
    for message in messages:
        topic = channels[message.channel_id]
        _count(summary, topics[topic], message.log_time)
        if wanted is None or topic in wanted:
            yield BagMessage(
                topic, message.log_time, message.publish_time, bytes(message.data), message.sequence
            )


def _count(summary: FileSummary, topic: TopicRecord, log_time: int) -> None:
    if summary.message_count == 0:
        summary.start_ns = summary.end_ns = log_time
    summary.start_ns = min(summary.start_ns, log_time)
    summary.end_ns = max(summary.end_ns, log_time)
    summary.message_count += 1
    topic.message_count += 1
