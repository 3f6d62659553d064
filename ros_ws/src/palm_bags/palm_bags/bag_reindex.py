"""bag_reindex: repair a bag whose recorder was killed, as `ros2 bag reindex` does for rosbag2.

A SIGKILL leaves `.mcap` files without a summary section and no metadata.yaml; rosbags and
indexed MCAP readers then cannot open the bag. Each file is rewritten from every message of its
intact chunks (CRC checked, damaged chunks left out and named), with the bag's own schemas and
channels, a summary, and the rosbag2 metadata record; then metadata.yaml is written. Each file
is replaced only once its rewritten copy is complete.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from mcap.writer import Writer

from .bag_format import (
    LIBRARY,
    MCAP_METADATA_KEY,
    MCAP_METADATA_NAME,
    METADATA_FILE,
    PROFILE,
    BagError,
    FileRecord,
    dump_metadata,
    metadata_dict,
    serialized_metadata,
)
from .bag_reader import FileSummary, read_file, split_index
from .bag_writer import COMPRESSIONS


def reindex(bag: Path) -> tuple[dict, list[str]]:
    """Rewrites every .mcap file of `bag` with a summary and writes metadata.yaml; returns the
    metadata and the problems found (damaged chunks, truncations)."""
    files = sorted(bag.glob("*.mcap"), key=split_index) if bag.is_dir() else []
    if not files:
        raise BagError(f"'{bag}' is not a folder holding .mcap files")
    topics: dict = {}
    records: list[FileRecord] = []
    notes: list[str] = []
    for path in files:
        summary, record = _rewrite(path, topics, records)
        records.append(record)
        notes += summary.notes()
    info = metadata_dict(list(topics.values()), records)
    target = bag / METADATA_FILE
    tmp = target.with_suffix(".yaml.tmp")
    tmp.write_text(dump_metadata(info))
    os.replace(tmp, target)
    return info, notes


def _rewrite(path: Path, topics: dict, done: list[FileRecord]) -> tuple[FileSummary, FileRecord]:
    summary = FileSummary(path=path, size=path.stat().st_size)
    for _ in read_file(path, summary, {}, None):  # first pass: compression and damage
        pass
    compression = next((name for name in ("zstd", "lz4") if name in summary.compression), "none")
    tmp = path.with_name(path.name + ".reindex")
    record = FileRecord(path=path.name)
    seen: dict[str, tuple] = {}
    with open(tmp, "wb") as stream:
        writer = Writer(stream, compression=COMPRESSIONS[compression])
        writer.start(profile=PROFILE, library=LIBRARY)
        schema_ids: dict[str, int] = {}
        channel_ids: dict[str, int] = {}

        def channel_id(topic: str) -> int:
            if topic not in channel_ids:
                schema, channel = seen[topic]
                if schema is not None and schema.name not in schema_ids:
                    schema_ids[schema.name] = writer.register_schema(
                        schema.name, schema.encoding, schema.data
                    )
                channel_ids[topic] = writer.register_channel(
                    topic,
                    channel.message_encoding,
                    schema_ids[schema.name] if schema is not None else 0,
                    channel.metadata,
                )
            return channel_ids[topic]

        rewritten = FileSummary(path=path, size=summary.size)
        for message in read_file(path, rewritten, topics, None, seen):
            writer.add_message(
                channel_id(message.topic),
                message.log_time,
                message.data,
                message.publish_time,
                message.sequence,
            )
            if record.message_count == 0:
                record.start_ns = record.end_ns = message.log_time
            record.start_ns = min(record.start_ns, message.log_time)
            record.end_ns = max(record.end_ns, message.log_time)
            record.message_count += 1
        for topic in seen:
            channel_id(topic)  # topics declared without a message in this file stay declared
        info = metadata_dict(list(topics.values()), [*done, record])
        writer.add_metadata(MCAP_METADATA_NAME, {MCAP_METADATA_KEY: serialized_metadata(info)})
        writer.finish()
    os.replace(tmp, path)
    return summary, record


def reindex_unclosed(bag: Path) -> bool:
    """Reindexes `bag` if its recorder did not close it (no metadata.yaml); True if it did."""
    if (bag / METADATA_FILE).exists() or not any(bag.glob("*.mcap")):
        return False
    reindex(bag)
    return True


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="bag_reindex",
        description="Rebuild metadata.yaml and each file's MCAP summary of a "
        "bag whose recorder was killed.",
    )
    parser.add_argument("bag", type=Path, help="bag folder")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        info, notes = reindex(args.bag)
    except (BagError, OSError) as err:
        print(f"bag_reindex: error: {err}", file=sys.stderr)
        return 1
    for note in notes:
        print(f"bag_reindex: warning: {note}", file=sys.stderr)
    print(
        f"bag_reindex: {args.bag}: {info['message_count']} messages on "
        f"{len(info['topics_with_message_count'])} topics in {len(info['files'])} file(s), "
        f"metadata.yaml and summaries rebuilt",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
