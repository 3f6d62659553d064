"""The object's pose in `odom`, fused from vision over time, then refined by touch.

A Kalman filter on a static state (x, y, z, yaw) in `odom`. Vision detections arrive in
`base_link` with the noise model's covariance; each is moved to `odom` with the odometry pose,
its covariance rotated with it. Odometry drift makes a static object wander in `odom`, so motion
adds process noise in proportion to the distance and angle travelled: the covariance stays honest
(it bounds the real error) instead of shrinking to zero. Touch adds plane constraints: a palm
pressed on a box face puts the box centre half the box's extent behind the palm face along the
face normal, and the face normal gives the yaw modulo 90 degrees; in the corner, the palm under
the leaning box's edge and the wall place the centre along the heading. Each such update is
applied once per stage, since repeating one contact would count the same information many times.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
from palm_common.angles import wrap


X, Y, Z, YAW = range(4)


@dataclass(frozen=True)
class EstimatorParams:
    """Odometry drift (standard deviation per metre / per radian travelled) and touch noise."""

    drift_per_metre: float = 0.02
    drift_per_radian: float = 0.01
    touch_sigma: float = 0.005
    touch_yaw_sigma: float = math.radians(2.0)
    yaw_period: float = math.pi / 2  # the box looks the same after this rotation about z


@dataclass(frozen=True)
class TouchContact:
    """One palm on one box face, in `odom`: a point of the palm face and its push direction."""

    point: np.ndarray
    normal: np.ndarray
    half_extent: float


class PoseHistory:
    """Recent odometry poses by stamp, to move a detection to `odom` with the pose of the instant
    it was taken: under load detections arrive a few tenths of a second late, and rotated with
    the pose at arrival while the base turns at 1 rad/s they would move the box estimate by tens
    of centimetres (which moves the turn-drive-turn goal, which turns the base further)."""

    def __init__(self, keep: float = 2.0) -> None:
        self.keep = keep
        self.times: list[float] = []
        self.poses: list[tuple[float, float, float]] = []

    def add(self, t: float, pose: tuple[float, float, float]) -> None:
        if self.times and t < self.times[-1]:
            self.times, self.poses = [], []  # time went back (a reset): start over
        self.times.append(t)
        self.poses.append(pose)
        cut = next((i for i, ti in enumerate(self.times) if ti >= t - self.keep), len(self.times))
        del self.times[:cut], self.poses[:cut]

    def at(self, t: float) -> tuple[float, float, float] | None:
        """The pose at stamp t, interpolated; the oldest/newest one outside the history; None if
        empty."""
        if not self.times:
            return None
        i = bisect.bisect_left(self.times, t)
        if i == 0:
            return self.poses[0]
        if i == len(self.times):
            return self.poses[-1]
        t0, t1 = self.times[i - 1], self.times[i]
        a, b = self.poses[i - 1], self.poses[i]
        f = 0.0 if t1 == t0 else (t - t0) / (t1 - t0)
        return (
            a[0] + f * (b[0] - a[0]),
            a[1] + f * (b[1] - a[1]),
            wrap(a[2] + f * wrap(b[2] - a[2])),
        )


class ObjectEstimator:
    """Kalman filter of the object pose; `mean` and `cov` are None until the first detection."""

    def __init__(self, params: EstimatorParams = EstimatorParams()) -> None:
        self.params = params
        self.mean: np.ndarray | None = None
        self.cov: np.ndarray | None = None

    @property
    def position_sigma(self) -> float:
        """Standard deviation of the horizontal position: sqrt of the xy covariance's trace."""
        return math.inf if self.cov is None else math.sqrt(self.cov[X, X] + self.cov[Y, Y])

    def predict_motion(self, distance: float, rotation: float) -> None:
        """Grow the covariance by the odometry drift of a motion of the base."""
        if self.cov is None:
            return
        q = (self.params.drift_per_metre**2) * abs(distance)
        self.cov = self.cov + np.diag(
            [q, q, 0.0, (self.params.drift_per_radian**2) * abs(rotation)]
        )

    def carry(self, displacement: np.ndarray) -> None:
        """The box held between the palms moved with them by `displacement` (odom, m).

        A grasp makes the box part of the arm: its motion is known from kinematics, so the mean
        follows it and the covariance is kept (the grasp neither adds nor removes uncertainty).
        """
        if self.mean is not None:
            self.mean[:3] = self.mean[:3] + np.asarray(displacement, float)

    def update_vision(
        self, measured: np.ndarray, measured_cov: np.ndarray, robot: tuple[float, float, float]
    ) -> None:
        """Fuse one detection (x, y, z, yaw) in base_link with its 4x4 covariance."""
        c, s = math.cos(robot[2]), math.sin(robot[2])
        rot = np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
        z = rot @ np.asarray(measured, float) + np.array([robot[0], robot[1], 0.0, robot[2]])
        r = rot @ np.asarray(measured_cov, float) @ rot.T
        if self.mean is None:
            z[YAW] = wrap(z[YAW])
            self.mean, self.cov = z, r
            return
        innovation = z - self.mean
        innovation[YAW] = self._yaw_residual(innovation[YAW])
        self._update(np.eye(4), innovation, r)

    def update_touch(self, contacts: list[TouchContact], with_yaw: bool) -> None:
        """Fuse palm contacts: one plane constraint each and, when palms are flat, the yaw."""
        if self.mean is None or not contacts:
            return
        rows, residuals, variances = [], [], []
        for contact in contacts:
            n = np.asarray(contact.normal, float)[:2]
            n = n / np.linalg.norm(n)
            measured = float(n @ np.asarray(contact.point, float)[:2]) + contact.half_extent
            rows.append([n[0], n[1], 0.0, 0.0])
            residuals.append(measured - float(n @ self.mean[:2]))
            variances.append(self.params.touch_sigma**2)
            if with_yaw:
                rows.append([0.0, 0.0, 0.0, 1.0])
                residuals.append(self._yaw_residual(math.atan2(n[1], n[0]) - self.mean[YAW]))
                variances.append(self.params.touch_yaw_sigma**2)
        self._update(np.array(rows), np.array(residuals), np.diag(variances))

    def update_along(self, direction: np.ndarray, measured: float, sigma: float) -> None:
        """Fuse a measurement of the centre's coordinate along a horizontal direction (odom): the
        corner's touch under the box's edge, with the wall, places the centre along the heading
        (corner_stages.box_from_touch) and says nothing across it."""
        if self.mean is None:
            return
        n = np.asarray(direction, float)[:2]
        n = n / np.linalg.norm(n)
        self._update(
            np.array([[n[0], n[1], 0.0, 0.0]]),
            np.array([measured - float(n @ self.mean[:2])]),
            np.array([[sigma**2]]),
        )

    def _yaw_residual(self, angle: float) -> float:
        """The residual modulo the box's symmetry period, in [-period/2, period/2)."""
        period = self.params.yaw_period
        return (angle + period / 2) % period - period / 2

    def _update(self, h: np.ndarray, innovation: np.ndarray, r: np.ndarray) -> None:
        s = h @ self.cov @ h.T + r
        k = np.linalg.solve(s, h @ self.cov).T
        self.mean = self.mean + k @ innovation
        self.mean[YAW] = wrap(self.mean[YAW])
        # Joseph form: stays symmetric positive definite with many small updates.
        i_kh = np.eye(4) - k @ h
        self.cov = i_kh @ self.cov @ i_kh.T + k @ r @ k.T
