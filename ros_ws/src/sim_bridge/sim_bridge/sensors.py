"""Emulated sensors: planar laser, camera-like box detection, palm contact wrenches (no rclpy)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

from sim_bridge.physics import WORLD_MASK, link_frame


def scan_angles(params: dict) -> np.ndarray:
    """Ray angles in the laser frame, centred ahead, first ray at -fov/2 (LaserScan order)."""
    half = 0.5 * params["scan_fov"]
    return np.linspace(-half, half, params["scan_rays"])


def laser_scan(client: int, body: int, link: int, params: dict, rng: np.random.Generator) -> np.ndarray:
    """Ranges of a planar scan by ray casting, the robot's own links excluded.

    No return within range_max gives +inf (REP 117); hits get Gaussian range noise.
    """
    pos, orn = link_frame(client, body, link)
    yaw_dirs = scan_angles(params)
    rotation = Rotation.from_quat(orn)
    directions = rotation.apply(np.column_stack([np.cos(yaw_dirs), np.sin(yaw_dirs), np.zeros_like(yaw_dirs)]))
    origin = np.asarray(pos)
    r_min, r_max = params["scan_range_min"], params["scan_range_max"]
    starts = origin + r_min * directions
    ends = origin + r_max * directions
    hits = p.rayTestBatch(starts.tolist(), ends.tolist(), collisionFilterMask=WORLD_MASK,
                          physicsClientId=client)
    fraction = np.array([h[2] if h[0] >= 0 else np.inf for h in hits])
    ranges = r_min + fraction * (r_max - r_min)
    hit = np.isfinite(ranges)
    if params["scan_noise"] > 0.0:
        ranges[hit] += params["scan_noise"] * rng.standard_normal(int(hit.sum()))
    ranges[hit] = np.clip(ranges[hit], r_min, r_max)
    return ranges


@dataclass(frozen=True)
class Detection:
    """A box pose measured in base_link, with the 6x6 covariance of its noise model."""

    position: np.ndarray
    orientation: np.ndarray  # quaternion x, y, z, w
    covariance: np.ndarray  # x, y, z, rot x, rot y, rot z (fixed axes of base_link)
    distance: float


def detection_std(distance: float, params: dict) -> tuple[float, float]:
    """Position and orientation noise std, each growing linearly with distance."""
    return (params["detection_noise_base"] + params["detection_noise_per_metre"] * distance,
            params["detection_angle_noise_base"] + params["detection_angle_noise_per_metre"] * distance)


def noisy_detection(position, orientation, camera_offset, params: dict,
                    rng: np.random.Generator) -> Detection:
    """The true relative pose plus the noise model's sample; the covariance is the model's."""
    position = np.asarray(position, dtype=float)
    distance = float(np.linalg.norm(position - np.asarray(camera_offset)))
    sigma_p, sigma_r = detection_std(distance, params)
    noisy_position = position + sigma_p * rng.standard_normal(3)
    noisy_rotation = Rotation.from_rotvec(sigma_r * rng.standard_normal(3)) * Rotation.from_quat(orientation)
    covariance = np.diag([sigma_p**2] * 3 + [sigma_r**2] * 3)
    return Detection(noisy_position, noisy_rotation.as_quat(), covariance, distance)


def visible(relative_position, camera_offset, params: dict) -> bool:
    """Inside the camera's range and horizontal field of view (camera looks along base x)."""
    d = np.asarray(relative_position) - np.asarray(camera_offset)
    bearing = np.arctan2(d[1], d[0])
    return bool(np.linalg.norm(d) <= params["detection_range"] and abs(bearing) <= 0.5 * params["detection_fov"])


def line_of_sight(client: int, start, target_body: int) -> bool:
    """True when the first world body on the ray from the camera to the target is the target."""
    end = p.getBasePositionAndOrientation(target_body, physicsClientId=client)[0]
    hit = p.rayTestBatch([list(start)], [list(end)], collisionFilterMask=WORLD_MASK, physicsClientId=client)[0]
    return hit[0] in (-1, target_body)


def contact_wrench(client: int, body: int, link: int, frame_link: int) -> np.ndarray:
    """Total contact wrench the environment applies to `link`, about and in `frame_link`'s frame.

    Returns (fx, fy, fz, tx, ty, tz); pressing a palm face on something gives fz < 0.
    """
    contacts = [c for c in p.getContactPoints(bodyA=body, linkIndexA=link, physicsClientId=client)
                if c[2] != body]
    if not contacts:
        return np.zeros(6)
    pos, orn = link_frame(client, body, frame_link)
    rotation = np.asarray(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
    points = np.array([c[5] for c in contacts]) - np.asarray(pos)
    forces = np.array([c[9] * np.asarray(c[7]) + c[10] * np.asarray(c[11]) + c[12] * np.asarray(c[13])
                       for c in contacts])
    force = forces.sum(axis=0)
    # sum of points x forces, written out: np.cross costs ~3x more for a handful of points and
    # runs every physics step while a palm touches something.
    torque = (points[:, [1, 2, 0]] * forces[:, [2, 0, 1]] - points[:, [2, 0, 1]] * forces[:, [1, 2, 0]]).sum(axis=0)
    return np.concatenate([rotation.T @ force, rotation.T @ torque])


class WrenchSensor:
    """Mean contact wrench on one sensor link over the steps since the last reading."""

    def __init__(self, client: int, body: int, link: int, frame_link: int):
        self.client, self.body, self.link, self.frame_link = client, body, link, frame_link
        self.total = np.zeros(6)
        self.count = 0

    def sample(self) -> None:
        self.total += contact_wrench(self.client, self.body, self.link, self.frame_link)
        self.count += 1

    def read(self, noise: float, rng: np.random.Generator) -> np.ndarray:
        if self.count == 0:
            self.sample()
        mean = self.total / self.count
        self.total = np.zeros(6)
        self.count = 0
        if noise > 0.0:
            mean[:3] += noise * rng.standard_normal(3)
        return mean
