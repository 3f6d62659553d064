"""Reading the few fields a node needs straight from a message's serialized CDR bytes.

rclpy turns every taken message into Python objects field by field (an Odometry's two 36-double
covariances included); a node that needs a stamp and a few numbers of it pays that in full. A
raw take plus these readers skips it (docs/performance.md). The layout is ROS 2's XCDR1: a
4-byte encapsulation header (its second byte 1 for little endian), then each field aligned to
its own size from the start of the payload. Checked field for field against rclpy's
deserialization (palm_common/test/test_cdr.py).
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
