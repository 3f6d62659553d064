"""The simulator's high-rate streams as CDR bytes, packed from templates fixed at start.

Building a JointState, Odometry or WrenchStamped object per message and letting rclpy convert
and serialize it cost the simulator about as much as stepping the physics (docs/performance.md);
frame ids and joint names never change during a run, so each stream's bytes are a template with
its stamp and numbers patched in (palm_common.cdr). rclpy publishes bytes as they are. No rclpy.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from palm_common import cdr
from palm_common.angles import yaw_quaternion

PLANAR = (0, 1, 5)  # x, y, yaw in a 6x6 pose covariance (x, y, z, roll, pitch, yaw)
PLANAR_INDEX = np.array([i * 6 + j for i in PLANAR for j in PLANAR])


class StreamMessages:
    """Bytes of /clock, /joint_states, /odom, the palm wrenches, ground truth and /scan."""

    def __init__(self, wrench_frames: dict[str, str], scan_frame: str = "laser_link") -> None:
        self._clock = cdr.clock_template()
        self._joints: dict[tuple[str, ...], cdr.CdrTemplate] = {}
        self._odom = cdr.odometry_template("odom", "base_link")
        self._wrench = {name: cdr.wrench_stamped_template(f) for name, f in wrench_frames.items()}
        self._truth = cdr.pose_stamped_template("world")
        self._scan_frame = scan_frame
        self._scans: dict[int, cdr.CdrTemplate] = {}
        self._pose_covariance = np.zeros(36)
        self._twist_covariance = np.zeros(36)

    def clock(self, stamp: tuple[int, int]) -> bytes:
        return self._clock.pack(stamp)

    def joint_state(
        self,
        stamp: tuple[int, int],
        names: Sequence[str],
        positions: np.ndarray,
        velocities: np.ndarray,
        efforts: np.ndarray,
    ) -> bytes:
        key = tuple(names)
        template = self._joints.get(key)
        if template is None:  # one per joint set (a world has one)
            template = self._joints[key] = cdr.joint_state_template(key)
        return template.pack(
            stamp, np.asarray(positions), np.asarray(velocities), np.asarray(efforts)
        )

    def odometry(self, stamp: tuple[int, int], odometry) -> bytes:
        """nav_msgs/Odometry of a sensors.WheelOdometry: planar pose and twist, their variances."""
        self._pose_covariance[PLANAR_INDEX] = np.asarray(odometry.covariance, float).ravel()
        self._twist_covariance[0], self._twist_covariance[35] = odometry.twist_variance
        return self._odom.pack(
            stamp,
            (odometry.x, odometry.y, 0.0, *yaw_quaternion(odometry.yaw)),
            self._pose_covariance,
            (odometry.linear, 0.0, 0.0, 0.0, 0.0, odometry.angular),
            self._twist_covariance,
        )

    def wrench(self, stamp: tuple[int, int], sensor: str, wrench: np.ndarray) -> bytes:
        return self._wrench[sensor].pack(stamp, np.asarray(wrench, float))

    def ground_truth(self, stamp: tuple[int, int], pose) -> bytes:
        """geometry_msgs/PoseStamped in `world` of a (position, quaternion xyzw) pose."""
        return self._truth.pack(stamp, (*pose[0], *pose[1]))

    def scan(
        self,
        stamp: tuple[int, int],
        angles: np.ndarray,
        scan_time: float,
        range_limits: tuple[float, float],
        ranges: np.ndarray,
    ) -> bytes:
        """sensor_msgs/LaserScan over `angles` (evenly spaced), no intensities."""
        template = self._scans.get(len(ranges))
        if template is None:
            template = self._scans[len(ranges)] = cdr.laser_scan_template(
                self._scan_frame, len(ranges)
            )
        fields = (
            angles[0],
            angles[-1],
            angles[1] - angles[0],
            0.0,
            scan_time,
            *range_limits,
        )
        return template.pack(stamp, fields, np.asarray(ranges))
