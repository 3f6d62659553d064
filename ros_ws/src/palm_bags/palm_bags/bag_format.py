"""The rosbag2 MCAP layout: message definitions, type hashes, QoS records and metadata.yaml.

Everything that makes our bags readable by `ros2 bag` (rosbag2 Jazzy, metadata version 9) and
Foxglove lives here, in one place, without rclpy: the recorder, player and info tool all use it.
"""

from __future__ import annotations

import importlib
import json
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

import yaml

METADATA_VERSION = 9
METADATA_FILE = "metadata.yaml"
STORAGE_ID = "mcap"
PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
ROS_DISTRO = "jazzy"
LIBRARY = "palm_pickup palm_bags bag_record"
# rosbag2 stores the bag's metadata in every MCAP file under this metadata record name and key.
MCAP_METADATA_NAME = "rosbag2"
MCAP_METADATA_KEY = "serialized_metadata"
DEFINITION_SEPARATOR = "=" * 80 + "\n"
# rmw's "infinite" duration, as rosbag2 writes it.
INFINITE_NS = 9223372036854775807

_PRIMITIVES = {
    "bool",
    "byte",
    "char",
    "float32",
    "float64",
    "int8",
    "uint8",
    "int16",
    "uint16",
    "int32",
    "uint32",
    "int64",
    "uint64",
    "string",
    "wstring",
}
# A field's type at the start of a .msg line (the same rule rosbag2's definition cache uses).
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_TYPE_NAME = re.compile(r"^([a-zA-Z][a-zA-Z0-9_]*)/(?:(msg|srv)/)?([a-zA-Z][a-zA-Z0-9_]*)$")


class BagError(Exception):
    """A bag that cannot be read or written; the message is one line meant for the user."""


def _split_type(type_name: str) -> tuple[str, str, str]:
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise BagError(f"message type name '{type_name}' is not of the form pkg/msg/Type")
    return match.group(1), match.group(2) or "msg", match.group(3)


def _share_dirs(package: str) -> list[Path]:
    """Where a package's share folder may be: the ament prefixes, then the Python prefix.

    The ROS wheels from PyPI install share/<pkg> under the venv, outside AMENT_PREFIX_PATH.
    """
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes += [sys.prefix]
    return [Path(p) / "share" / package for p in prefixes]


def _interface_file(type_name: str, suffix: str) -> Path:
    package, namespace, name = _split_type(type_name)
    for share in _share_dirs(package):
        path = share / namespace / f"{name}{suffix}"
        if path.is_file():
            return path
    raise BagError(f"no {suffix} file for {type_name} in any share/{package} folder")


def message_definition(type_name: str) -> str:
    """The full ros2msg text of a type: its .msg, then each nested type once, as rosbag2 writes it.

    Nested types follow depth-first in sorted order, each after a separator line of 80 '=' and a
    `MSG: pkg/Type` line, so Foxglove, rosbags and `ros2 bag` can decode the bag without the
    interface packages installed.
    """
    seen: set[str] = set()

    def expand(name: str) -> str:
        package = _split_type(name)[0]
        text = _interface_file(name, ".msg").read_text()
        for dependency in sorted(_dependencies(text, package)):
            if dependency not in seen:
                seen.add(dependency)
                text += f"\n{DEFINITION_SEPARATOR}MSG: {dependency}\n" + expand(dependency)
        return text

    return expand(type_name)


def _dependencies(text: str, package: str) -> set[str]:
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        name = match.group(1)
        if name in _PRIMITIVES:
            continue
        found.add(name if "/" in name else f"{package}/{name}")
    return found


def type_hash(type_name: str) -> str:
    """The RIHS01 type description hash rosidl generated for the type (empty if unknown)."""
    try:
        description = json.loads(_interface_file(type_name, ".json").read_text())
    except (BagError, ValueError):
        return ""
    package, namespace, name = _split_type(type_name)
    full = f"{package}/{namespace}/{name}"
    for entry in description.get("type_hashes", []):
        if entry.get("type_name") == full:
            return entry.get("hash_string", "")
    return ""


def message_class(type_name: str):
    """The Python class of a ROS message type name such as `sensor_msgs/msg/JointState`."""
    package, namespace, name = _split_type(type_name)
    try:
        return getattr(importlib.import_module(f"{package}.{namespace}"), name)
    except (ImportError, AttributeError) as err:
        raise BagError(f"message type {type_name} is not installed ({err})") from None


@dataclass(frozen=True)
class QosRecord:
    """One offered QoS profile as rosbag2 stores it (metadata version 9: policy names as
    strings)."""

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def to_dict(self) -> dict:
        return {
            "history": self.history,
            "depth": self.depth,
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": _duration(self.deadline_ns),
            "lifespan": _duration(self.lifespan_ns),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": _duration(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": self.avoid_ros_namespace_conventions,
        }

    @classmethod
    def from_dict(cls, data: dict) -> "QosRecord":
        """Reads versions 9 (names) and <= 8 (rmw enum integers) of a QoS entry."""
        return cls(
            history=_policy(data.get("history", 1), _HISTORY),
            depth=int(data.get("depth", 0)),
            reliability=_policy(data.get("reliability", 1), _RELIABILITY),
            durability=_policy(data.get("durability", 2), _DURABILITY),
            deadline_ns=_nanoseconds(data.get("deadline")),
            lifespan_ns=_nanoseconds(data.get("lifespan")),
            liveliness=_policy(data.get("liveliness", 1), _LIVELINESS),
            liveliness_lease_duration_ns=_nanoseconds(data.get("liveliness_lease_duration")),
            avoid_ros_namespace_conventions=bool(data.get("avoid_ros_namespace_conventions")),
        )


# rmw enum values, for bags written with metadata version <= 8.
_HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
_RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
_DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
_LIVELINESS = (
    "system_default",
    "automatic",
    "manual_by_node",
    "manual_by_topic",
    "unknown",
    "best_available",
)


def _policy(value, names: tuple[str, ...]) -> str:
    if isinstance(value, int) and 0 <= value < len(names):
        return names[value]
    return str(value)


def _duration(ns: int) -> dict:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _nanoseconds(value) -> int:
    if not isinstance(value, dict):
        return INFINITE_NS
    ns = int(value.get("sec", 0)) * 1_000_000_000 + int(value.get("nsec", 0))
    return min(ns, INFINITE_NS)


def _dump(data) -> str:
    """Block-style YAML in insertion order, with LibYAML's emitter when PyYAML has it: the pure
    Python one took most of a bag's close (metadata.yaml of 30 topics), which a stopping graph
    waits for."""
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
    return yaml.dump(data, Dumper=dumper, sort_keys=False, default_flow_style=False)


def qos_yaml(profiles: list[QosRecord]) -> str:
    """The `offered_qos_profiles` string of an MCAP channel (a YAML list, as rosbag2 dumps it)."""
    return _dump([p.to_dict() for p in profiles])


def parse_qos(value) -> list[QosRecord]:
    """offered_qos_profiles from a channel (YAML string) or metadata.yaml (list, or v8 string)."""
    if isinstance(value, str):
        value = yaml.safe_load(value) if value.strip() else []
    if not isinstance(value, list):
        raise BagError(f"offered_qos_profiles is not a list: {value!r:.60}")
    return [QosRecord.from_dict(entry) for entry in value]


def request_qos(offers: list[QosRecord]) -> QosRecord:
    """The QoS to subscribe with so every publisher connects (rosbag2's adapt_request_to_offers).

    Reliable only if every publisher is reliable; transient local only if every publisher is, so
    latched messages (/robot_description, plans, states) are received on a late subscription.
    """
    reliable = bool(offers) and all(o.reliability == "reliable" for o in offers)
    latched = bool(offers) and all(o.durability == "transient_local" for o in offers)
    return QosRecord(
        reliability="reliable" if reliable else "best_effort",
        durability="transient_local" if latched else "volatile",
    )


def replay_qos(offers: list[QosRecord]) -> QosRecord:
    """The QoS to replay a topic with: what the original publishers offered, if they agreed.

    History depth is not part of DDS discovery, so it is chosen: 1 for transient-local topics
    (a late subscriber gets the latest value, as from a latched topic), 100 otherwise.
    """
    if not offers or len({(o.reliability, o.durability) for o in offers}) != 1:
        return QosRecord(depth=100)
    first = offers[0]
    reliability = (
        first.reliability if first.reliability in ("reliable", "best_effort") else "reliable"
    )
    latched = first.durability == "transient_local"
    return QosRecord(
        reliability=reliability,
        durability="transient_local" if latched else "volatile",
        depth=1 if latched else 100,
    )


@dataclass
class TopicRecord:
    """A recorded topic: the rosbag2 topic_metadata plus its message count."""

    name: str
    type: str
    offered_qos: list[QosRecord] = field(default_factory=list)
    type_hash: str = ""
    message_count: int = 0

    def to_dict(self) -> dict:
        return {
            "topic_metadata": {
                "name": self.name,
                "type": self.type,
                "serialization_format": MESSAGE_ENCODING,
                "offered_qos_profiles": [q.to_dict() for q in self.offered_qos],
                "type_description_hash": self.type_hash,
            },
            "message_count": self.message_count,
        }


@dataclass
class FileRecord:
    """One MCAP file of a bag, as listed under `files` in metadata.yaml."""

    path: str
    start_ns: int = 0
    end_ns: int = 0
    message_count: int = 0

    def to_dict(self) -> dict:
        return {
            "path": self.path,
            "starting_time": {"nanoseconds_since_epoch": self.start_ns},
            "duration": {"nanoseconds": max(0, self.end_ns - self.start_ns)},
            "message_count": self.message_count,
        }


def metadata_dict(topics: list[TopicRecord], files: list[FileRecord]) -> dict:
    """The `rosbag2_bagfile_information` mapping of metadata.yaml, in rosbag2's key order."""
    used = [f for f in files if f.message_count]
    start = min((f.start_ns for f in used), default=0)
    end = max((f.end_ns for f in used), default=0)
    return {
        "version": METADATA_VERSION,
        "storage_identifier": STORAGE_ID,
        "duration": {"nanoseconds": max(0, end - start)},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(f.message_count for f in files),
        "topics_with_message_count": [t.to_dict() for t in topics],
        # MCAP chunk compression is storage-level: rosbag2 leaves these empty for it.
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path for f in files],
        "files": [f.to_dict() for f in files],
        "custom_data": None,
        "ros_distro": ROS_DISTRO,
    }


def dump_metadata(info: dict) -> str:
    """metadata.yaml text for a `rosbag2_bagfile_information` mapping."""
    return _dump({"rosbag2_bagfile_information": info})


def serialized_metadata(info: dict) -> str:
    """The same mapping unwrapped, as rosbag2 stores it in each MCAP file's metadata record."""
    return _dump(info)


def load_metadata(path: Path) -> dict:
    """The `rosbag2_bagfile_information` mapping of a metadata.yaml, checked enough to use."""
    try:
        # libyaml's loader when PyYAML has it: 8x the pure-Python one (a 21 kB file: 7 ms, not 54)
        data = yaml.load(path.read_text(), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise BagError(f"cannot read {path}: {first_line(err)}") from None
    info = data.get("rosbag2_bagfile_information") if isinstance(data, dict) else None
    if not isinstance(info, dict) or not isinstance(info.get("relative_file_paths"), list):
        raise BagError(f"{path} is not a rosbag2 metadata file")
    if info.get("storage_identifier", STORAGE_ID) != STORAGE_ID:
        raise BagError(
            f"{path}: storage '{info.get('storage_identifier')}' is not supported (only mcap)"
        )
    return info


def split_file_name(bag_dir: Path, index: int) -> str:
    """rosbag2's file naming: <folder name>_<index>.mcap."""
    return f"{bag_dir.name}_{index}.mcap"


def first_line(err: BaseException) -> str:
    return str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__


@dataclass(frozen=True)
class TopicSelection:
    """Which topics to record or play, with `ros2 bag`'s rules.

    Everything (`all_topics`), or the named `topics` plus those matching `regex`; `exclude` then
    removes matches. Hidden topics (a name part starting with '_') need `include_hidden`.
    """

    all_topics: bool = False
    topics: tuple[str, ...] = ()
    regex: str = ""
    exclude: str = ""
    include_hidden: bool = False

    def __post_init__(self) -> None:
        for pattern in (self.regex, self.exclude):
            try:
                re.compile(pattern)
            except re.error as err:
                raise BagError(f"invalid regular expression '{pattern}': {err}") from None

    def matches(self, name: str) -> bool:
        if self.exclude and re.fullmatch(self.exclude, name):
            return False
        if name in self.topics:
            return True
        if any(part.startswith("_") for part in name.split("/")) and not self.include_hidden:
            return False
        return self.all_topics or bool(self.regex and re.fullmatch(self.regex, name))
