"""Between the policy core's plain data and ROS messages: the node's inputs decoded from raw
takes, its commands as messages (no state; the node calls these).

The inputs are taken raw and only the fields the core uses are read (palm_common.cdr): building
the whole Python message was most of the node's cost per sample (docs/performance.md).
"""

from __future__ import annotations

import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import OccupancyGrid as GridMsg
from nav_msgs.msg import Path
from std_msgs.msg import Header

from palm_common import cdr
from palm_common.angles import yaw_of
from refining_policy.frames import FrameTransform
from refining_policy.policy import Detection, OdomSample, ScanSample, TfSample, WrenchSample
from refining_policy.policy.data import Estimate, GridCommand, PathCommand

POSE_INDEX = [0, 1, 2, 5]  # x, y, z, yaw of a 6x6 pose covariance
LEVELS = {"ok": DiagnosticStatus.OK, "warn": DiagnosticStatus.WARN, "error": DiagnosticStatus.ERROR}


def odom_sample(data: bytes) -> OdomSample:
    stamp, pose, v, w = cdr.odometry(data)
    return OdomSample(stamp, pose[0], pose[1], yaw_of(*pose[3:]), v, w)


def tf_sample(data: bytes | None) -> TfSample | None:
    """A /tf or /tf_static message, stamped with its newest transform's stamp."""
    if data is None:
        return None
    transforms = cdr.transforms(data)
    return TfSample(
        max((t[0] for t in transforms), default=0.0),
        tuple(FrameTransform(parent, child, pose) for _, parent, child, pose in transforms),
    )


def detection_sample(data: bytes) -> Detection:
    stamp, pose, covariance = cdr.pose_with_covariance_stamped(data)
    cov = np.array(covariance).reshape(6, 6)[np.ix_(POSE_INDEX, POSE_INDEX)]
    return Detection(stamp, np.array([pose[0], pose[1], pose[2], yaw_of(*pose[3:])]), cov)


def scan_sample(data: bytes | None) -> ScanSample | None:
    if data is None:
        return None
    stamp, frame, fields, ranges = cdr.laser_scan(data)
    angle_min, _, increment, _, _, range_min, range_max = fields
    return ScanSample(
        stamp, frame, ranges.astype(float), angle_min, increment, range_min, range_max
    )


def wrench_sample(sensor: str, data: bytes) -> WrenchSample:
    stamp, wrench = cdr.wrench_stamped(data)
    return WrenchSample(sensor, stamp, -wrench[2])


def pose_message(position, yaw: float, stamp) -> PoseStamped:
    msg = PoseStamped()
    msg.header.frame_id, msg.header.stamp = "odom", stamp
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in position)
    msg.pose.orientation.z, msg.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return msg


def grid_message(grid: GridCommand, stamp) -> GridMsg:
    msg = GridMsg()
    msg.header.frame_id, msg.header.stamp = "odom", stamp
    msg.info.resolution, msg.info.width, msg.info.height = (
        grid.resolution,
        grid.cells,
        grid.cells,
    )
    x, y, yaw = grid.origin
    msg.info.origin.position.x, msg.info.origin.position.y = x, y
    msg.info.origin.orientation.z, msg.info.origin.orientation.w = (
        math.sin(yaw / 2),
        math.cos(yaw / 2),
    )
    msg.data = grid.data
    return msg


def estimate_message(estimate: Estimate, stamp) -> PoseWithCovarianceStamped:
    m, msg = estimate.mean, PoseWithCovarianceStamped()
    msg.header.frame_id, msg.header.stamp = "odom", stamp
    msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = (
        float(v) for v in m[:3]
    )
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = (
        math.sin(m[3] / 2),
        math.cos(m[3] / 2),
    )
    full = np.zeros((6, 6))
    full[np.ix_(POSE_INDEX, POSE_INDEX)] = estimate.cov
    full[3, 3] = full[4, 4] = 1e6  # roll and pitch are not estimated
    msg.pose.covariance = full.ravel().tolist()
    return msg


def path_message(path: PathCommand, stamp) -> Path:
    msg = Path()
    msg.header.frame_id, msg.header.stamp = "odom", stamp
    msg.poses = [
        pose_message((x, y, 0.0), yaw, stamp) for (x, y), yaw in zip(path.points, path.yaws)
    ]
    return msg


def diagnostics_message(level: str, message: str, values: dict[str, str], stamp) -> DiagnosticArray:
    status = DiagnosticStatus(
        name="refining_policy",
        hardware_id="policy",
        level=LEVELS[level],
        message=message,
        values=[KeyValue(key=k, value=v) for k, v in values.items()],
    )
    return DiagnosticArray(header=Header(stamp=stamp), status=[status])


def parameters_answer(result) -> tuple[bool, str]:
    """A SetParameters result as the core's answer: all set, or the first refusal's reason."""
    refused = [r.reason for r in result.results if not r.successful]
    return not refused, refused[0] if refused else ""
