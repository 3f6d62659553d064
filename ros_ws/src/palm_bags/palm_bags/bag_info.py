"""bag_info: what a bag holds, laid out like `ros2 bag info` (files, size, span, topics), and
every damaged chunk (CRC checked) with its time range, and any truncation."""

from __future__ import annotations

import argparse
import sys
import time

from .bag_format import BagError
from .bag_reader import BagReader, BagSummary

LABEL = 19  # width of the left column, as in `ros2 bag info`


def human_size(size: int) -> str:
    value = float(size)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if value < 1024 or unit == "GiB":
            return f"{value:.1f} {unit}" if unit != "B" else f"{size} B"
        value /= 1024
    return f"{size} B"


def stamp(ns: int) -> str:
    seconds, fraction = divmod(ns, 1_000_000_000)
    wall = time.strftime("%b %d %Y %H:%M:%S", time.gmtime(seconds))
    return f"{wall}.{fraction:09d} UTC ({seconds}.{fraction:09d})"


def format_info(reader: BagReader, summary: BagSummary) -> str:
    """The text `bag_info` prints for a bag."""
    lines = []

    def row(label: str, values: list[str]) -> None:
        for i, value in enumerate(values or [""]):
            lines.append(f"{(label + ':') if i == 0 else '':<{LABEL}}{value}")

    compression = sorted(set().union(*(f.compression for f in summary.files)))
    row("Files", [f.path.name for f in summary.files])
    row("Bag size", [human_size(sum(f.size for f in summary.files))])
    row("Storage id", ["mcap"])
    row("ROS Distro", [(reader.metadata or {}).get("ros_distro", "unknown")])
    row("Compression", [", ".join(compression) or "none"])
    row("Duration", [f"{(summary.end_ns - summary.start_ns) / 1e9:.9f}s"])
    row("Start", [stamp(summary.start_ns)])
    row("End", [stamp(summary.end_ns)])
    row("Messages", [str(summary.message_count)])
    row(
        "Topic information",
        [
            f"Topic: {t.name} | Type: {t.type} | Count: {t.message_count} | "
            f"Serialization Format: cdr"
            for t in sorted(summary.topics.values(), key=lambda t: t.name)
        ],
    )
    if not summary.complete:
        row("Status", ["INCOMPLETE: counts above are what is readable"])
        row(
            "Damaged chunks",
            [
                f"{f.path.name} chunk {c.index} at byte {c.offset}: {stamp(c.start_ns)} to "
                f"{stamp(c.end_ns)} ({c.reason})"
                for f in summary.files
                for c in f.damaged
            ]
            or ["none"],
        )
        row(
            "Truncated",
            [f"{f.path.name}: {f.truncated}" for f in summary.files if f.truncated] or ["no"],
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="bag_info", description="Show what a bag holds.")
    parser.add_argument("bag", help="bag folder (or one .mcap file)")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        reader = BagReader(args.bag)
        summary = reader.summary()
    except BagError as err:
        print(f"bag_info: error: {err}", file=sys.stderr)
        return 1
    for warning in reader.warnings:
        print(f"bag_info: warning: {warning}", file=sys.stderr)
    print(format_info(reader, summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
