"""Messages as serialized CDR bytes: the few fields a node reads, and whole messages it writes.

rclpy turns every taken message into Python objects field by field (an Odometry's two 36-double
covariances included); a node that needs a stamp and a few numbers of it pays that in full. A
raw take plus these readers skips it (docs/performance.md). The other way round, building a
message object and letting rclpy convert and serialize it costs a high-rate publisher more than
DDS's write; a `CdrTemplate` holds the bytes of a message whose strings and sequence lengths are
fixed (frame ids, joint names) and patches only the numbers per message, which rclpy publishes
as they are. The layout is ROS 2's XCDR1: a 4-byte encapsulation header (its second byte 1 for
little endian), then each field aligned to its own size from the start of the payload. Checked
against rclpy's serialization both ways (palm_common/test/test_cdr.py).
"""

from __future__ import annotations

import struct

import numpy as np


class CdrReader:
    """A cursor over one serialized message."""

    def __init__(self, data: bytes):
        self.data = data
        self.order = "<" if data[1] == 1 else ">"
        self.pos = 4

    def _align(self, size: int) -> None:
        self.pos += -(self.pos - 4) % size

    def _unpack(self, code: str, size: int, count: int = 1):
        self._align(size)
        values = struct.unpack_from(f"{self.order}{count}{code}", self.data, self.pos)
        self.pos += size * count
        return values

    def uint8(self) -> int:
        value = self.data[self.pos]
        self.pos += 1
        return value

    def uint32(self) -> int:
        return self._unpack("I", 4)[0]

    def float64(self) -> float:
        return self._unpack("d", 8)[0]

    def float64s(self, count: int) -> tuple[float, ...]:
        return self._unpack("d", 8, count)

    def string(self) -> str:
        length = self.uint32()  # includes the terminating NUL
        text = self.data[self.pos : self.pos + length - 1].decode()
        self.pos += length
        return text

    def stamp(self) -> float:
        """A builtin_interfaces/Time as seconds."""
        sec, nanosec = self._unpack("i", 4)[0], self._unpack("I", 4)[0]
        return sec + nanosec * 1e-9

    def header(self) -> tuple[float, str]:
        """std_msgs/Header: (stamp, frame_id)."""
        return self.stamp(), self.string()

    def float64_sequence(self) -> np.ndarray:
        count = self.uint32()
        self._align(8)
        values = np.frombuffer(self.data, f"{self.order}f8", count, self.pos)
        self.pos += 8 * count
        return values

    def float32_sequence(self) -> np.ndarray:
        count = self.uint32()
        values = np.frombuffer(self.data, f"{self.order}f4", count, self.pos)
        self.pos += 4 * count
        return values

    def strings(self) -> list[str]:
        return [self.string() for _ in range(self.uint32())]


def odometry(data: bytes) -> tuple[float, tuple[float, ...], float, float]:
    """nav_msgs/Odometry: (stamp, pose (x, y, z, qx, qy, qz, qw), twist linear.x, angular.z)."""
    r = CdrReader(data)
    stamp, _ = r.header()
    r.string()  # child_frame_id
    pose = r.float64s(7)
    r.float64s(36)  # pose covariance
    twist = r.float64s(6)
    return stamp, pose, twist[0], twist[5]


def wrench_stamped(data: bytes) -> tuple[float, tuple[float, ...]]:
    """geometry_msgs/WrenchStamped: (stamp, (fx, fy, fz, tx, ty, tz))."""
    r = CdrReader(data)
    stamp, _ = r.header()
    return stamp, r.float64s(6)


def joint_state(data: bytes) -> tuple[float, list[str], np.ndarray]:
    """sensor_msgs/JointState: (stamp, names, positions)."""
    r = CdrReader(data)
    stamp, _ = r.header()
    names = r.strings()
    return stamp, names, r.float64_sequence()


def laser_scan(data: bytes) -> tuple[float, str, tuple[float, ...], np.ndarray]:
    """sensor_msgs/LaserScan: (stamp, frame_id, (angle_min, angle_max, angle_increment,
    time_increment, scan_time, range_min, range_max), ranges)."""
    r = CdrReader(data)
    stamp, frame = r.header()
    fields = r._unpack("f", 4, 7)
    return stamp, frame, fields, r.float32_sequence()


def pose_with_covariance_stamped(data: bytes) -> tuple[float, tuple[float, ...], tuple[float, ...]]:
    """geometry_msgs/PoseWithCovarianceStamped: (stamp, pose (x, y, z, qx, qy, qz, qw),
    the 36 covariance values)."""
    r = CdrReader(data)
    stamp, _ = r.header()
    return stamp, r.float64s(7), r.float64s(36)


_TF_STRUCTS = {
    order: (struct.Struct(order + "I"), struct.Struct(order + "iII"), struct.Struct(order + "7d"))
    for order in "<>"
}


def transforms(data: bytes) -> list[tuple[float, str, str, tuple[float, ...]]]:
    """tf2_msgs/TFMessage: each transform as (stamp, frame_id, child_frame_id, (x, y, z, qx, qy,
    qz, qw)). Read with precompiled structs, not CdrReader's calls per field: a policy cycle
    decodes one message of about 20 transforms, 0.03 ms so and 0.15 ms with the reader."""
    u32, head, pose = _TF_STRUCTS["<" if data[1] == 1 else ">"]
    (count,) = u32.unpack_from(data, 4)
    pos, out = 8, []
    for _ in range(count):
        pos += -(pos - 4) % 4
        sec, nanosec, size = head.unpack_from(data, pos)  # stamp, frame_id's length with its NUL
        parent = data[pos + 12 : pos + 11 + size].decode()
        pos += 12 + size
        pos += -(pos - 4) % 4
        (size,) = u32.unpack_from(data, pos)
        child = data[pos + 4 : pos + 3 + size].decode()
        pos += 4 + size
        pos += -(pos - 4) % 8
        out.append((sec + nanosec * 1e-9, parent, child, pose.unpack_from(data, pos)))
        pos += 56
    return out


def diagnostic_status(data: bytes) -> tuple[int, str, str, dict[str, str]]:
    """diagnostic_msgs/DiagnosticStatus: (level, name, message, values as a dict)."""
    r = CdrReader(data)
    level = r.uint8()
    name, message = r.string(), r.string()
    r.string()  # hardware_id
    values = {}
    for _ in range(r.uint32()):
        key = r.string()
        values[key] = r.string()
    return level, name, message, values


class CdrTemplate:
    """The little-endian CDR bytes of one message type with fixed strings and sequence lengths,
    built field by field in the message's order; `pack` fills the numeric fields declared with
    a slot, in declaration order, and leaves the rest as built."""

    def __init__(self) -> None:
        self.buf = bytearray(b"\x00\x01\x00\x00")
        self.slots: list[tuple[int, struct.Struct]] = []

    def _align(self, size: int) -> None:
        self.buf += bytes(-(len(self.buf) - 4) % size)

    def _slot(self, code: str, size: int, count: int) -> CdrTemplate:
        self._align(size)
        self.slots.append((len(self.buf), struct.Struct(f"<{count}{code}")))
        self.buf += bytes(size * count)
        return self

    def stamp(self) -> CdrTemplate:
        """A builtin_interfaces/Time slot, filled with (sec, nanosec)."""
        self._align(4)
        self.slots.append((len(self.buf), struct.Struct("<iI")))
        self.buf += bytes(8)
        return self

    def header(self, frame_id: str) -> CdrTemplate:
        """std_msgs/Header: a stamp slot and the fixed frame id."""
        return self.stamp().string(frame_id)

    def string(self, text: str) -> CdrTemplate:
        data = text.encode() + b"\0"
        self._align(4)
        self.buf += struct.pack("<I", len(data)) + data
        return self

    def strings(self, texts) -> CdrTemplate:
        self.uint32(len(texts))
        for text in texts:
            self.string(text)
        return self

    def uint32(self, value: int) -> CdrTemplate:
        self._align(4)
        self.buf += struct.pack("<I", value)
        return self

    def float64s(self, count: int) -> CdrTemplate:
        """A slot of `count` doubles (a fixed array or consecutive double fields)."""
        return self._slot("d", 8, count)

    def float32s(self, count: int) -> CdrTemplate:
        return self._slot("f", 4, count)

    def float64_sequence(self, count: int) -> CdrTemplate:
        """A sequence of `count` doubles: its length, then a slot (none when empty)."""
        self.uint32(count)
        return self.float64s(count) if count else self

    def float32_sequence(self, count: int) -> CdrTemplate:
        self.uint32(count)
        return self.float32s(count) if count else self

    def pack(self, *values) -> bytes:
        """The message with each slot's values (a sequence each, in slot order)."""
        out = bytearray(self.buf)
        for (offset, layout), value in zip(self.slots, values):
            if isinstance(value, np.ndarray):  # a numpy array's bytes, without a float per value
                data = value.astype("<" + layout.format[-1]).tobytes()
                if len(data) != layout.size:
                    raise ValueError(f"{value.size} values for a slot of {layout.format[1:]}")
                out[offset : offset + layout.size] = data
            else:
                layout.pack_into(out, offset, *value)
        return bytes(out)


def time_of(t: float) -> tuple[int, int]:
    """Seconds as a builtin_interfaces/Time's (sec, nanosec)."""
    sec, nanosec = divmod(round(t * 1e9), 1_000_000_000)
    return int(sec), int(nanosec)


def clock_template() -> CdrTemplate:
    """rosgraph_msgs/Clock: pack((sec, nanosec))."""
    return CdrTemplate().stamp()


def joint_state_template(names, velocity: bool = True, effort: bool = True) -> CdrTemplate:
    """sensor_msgs/JointState with these names and every position (and velocity and effort,
    unless left empty): pack(stamp, positions[, velocities][, efforts])."""
    n = len(names)
    return (
        CdrTemplate()
        .header("")
        .strings(names)
        .float64_sequence(n)
        .float64_sequence(n if velocity else 0)
        .float64_sequence(n if effort else 0)
    )


def odometry_template(frame_id: str, child_frame_id: str) -> CdrTemplate:
    """nav_msgs/Odometry: pack(stamp, pose (x, y, z, qx, qy, qz, qw), pose covariance (36),
    twist (vx, vy, vz, wx, wy, wz), twist covariance (36))."""
    return (
        CdrTemplate()
        .header(frame_id)
        .string(child_frame_id)
        .float64s(7)
        .float64s(36)
        .float64s(6)
        .float64s(36)
    )


def wrench_stamped_template(frame_id: str) -> CdrTemplate:
    """geometry_msgs/WrenchStamped: pack(stamp, (fx, fy, fz, tx, ty, tz))."""
    return CdrTemplate().header(frame_id).float64s(6)


def pose_stamped_template(frame_id: str) -> CdrTemplate:
    """geometry_msgs/PoseStamped: pack(stamp, (x, y, z, qx, qy, qz, qw))."""
    return CdrTemplate().header(frame_id).float64s(7)


def laser_scan_template(frame_id: str, count: int) -> CdrTemplate:
    """sensor_msgs/LaserScan with `count` ranges and no intensities: pack(stamp, (angle_min,
    angle_max, angle_increment, time_increment, scan_time, range_min, range_max), ranges)."""
    return CdrTemplate().header(frame_id).float32s(7).float32_sequence(count).float32_sequence(0)
