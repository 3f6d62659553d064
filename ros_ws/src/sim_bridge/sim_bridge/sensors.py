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


def laser_scan(
    client: int, body: int, link: int, params: dict, rng: np.random.Generator
) -> np.ndarray:
    """Ranges of a planar scan by ray casting, the robot's own links excluded.

    No return within range_max gives +inf (REP 117); hits get Gaussian range noise.
    """
    pos, orn = link_frame(client, body, link)
    yaw_dirs = scan_angles(params)
    rotation = Rotation.from_quat(orn)
    directions = rotation.apply(
        np.column_stack([np.cos(yaw_dirs), np.sin(yaw_dirs), np.zeros_like(yaw_dirs)])
    )
    origin = np.asarray(pos)
    r_min, r_max = params["scan_range_min"], params["scan_range_max"]
    starts = origin + r_min * directions
    ends = origin + r_max * directions
    hits = p.rayTestBatch(
        starts.tolist(), ends.tolist(), collisionFilterMask=WORLD_MASK, physicsClientId=client
    )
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
    return (
        params["detection_noise_base"] + params["detection_noise_per_metre"] * distance,
        params["detection_angle_noise_base"] + params["detection_angle_noise_per_metre"] * distance,
    )


def noisy_detection(
    position, orientation, camera_offset, params: dict, rng: np.random.Generator
) -> Detection:
    """The true relative pose plus the noise model's sample; the covariance is the model's."""
    position = np.asarray(position, dtype=float)
    distance = float(np.linalg.norm(position - np.asarray(camera_offset)))
    sigma_p, sigma_r = detection_std(distance, params)
    noisy_position = position + sigma_p * rng.standard_normal(3)
    noisy_rotation = Rotation.from_rotvec(sigma_r * rng.standard_normal(3)) * Rotation.from_quat(
        orientation
    )
    covariance = np.diag([sigma_p**2] * 3 + [sigma_r**2] * 3)
    return Detection(noisy_position, noisy_rotation.as_quat(), covariance, distance)


def visible(relative_position, camera_offset, params: dict) -> bool:
    """Inside the camera's range and horizontal field of view (camera looks along base x)."""
    d = np.asarray(relative_position) - np.asarray(camera_offset)
    bearing = np.arctan2(d[1], d[0])
    return bool(
        np.linalg.norm(d) <= params["detection_range"]
        and abs(bearing) <= 0.5 * params["detection_fov"]
    )


def line_of_sight(client: int, start, target_body: int) -> bool:
    """True when the first world body on the ray from the camera to the target is the target."""
    end = p.getBasePositionAndOrientation(target_body, physicsClientId=client)[0]
    hit = p.rayTestBatch(
        [list(start)], [list(end)], collisionFilterMask=WORLD_MASK, physicsClientId=client
    )[0]
    return hit[0] in (-1, target_body)


def contact_wrench(contacts, frame: tuple[tuple, tuple]) -> list[float]:
    """Total wrench of PyBullet contact points on a link, about and in `frame` (position,
    quaternion), as (fx, fy, fz, tx, ty, tz); pressing a palm face on something gives fz < 0.

    Scalar sums: this runs per pad per physics step for a handful of points, where numpy's
    small-array calls cost several times the arithmetic.
    """
    (ox, oy, oz), orn = frame
    fx = fy = fz = tx = ty = tz = 0.0
    for c in contacts:
        (px, py, pz), n, normal, d1, lateral1, d2, lateral2 = (
            c[5],
            c[7],
            c[9],
            c[11],
            c[10],
            c[13],
            c[12],
        )
        gx = normal * n[0] + lateral1 * d1[0] + lateral2 * d2[0]
        gy = normal * n[1] + lateral1 * d1[1] + lateral2 * d2[1]
        gz = normal * n[2] + lateral1 * d1[2] + lateral2 * d2[2]
        rx, ry, rz = px - ox, py - oy, pz - oz
        fx += gx
        fy += gy
        fz += gz
        tx += ry * gz - rz * gy
        ty += rz * gx - rx * gz
        tz += rx * gy - ry * gx
    m = p.getMatrixFromQuaternion(orn)  # row-major world <- frame; the wrench goes by its transpose
    return [
        m[0] * fx + m[3] * fy + m[6] * fz,
        m[1] * fx + m[4] * fy + m[7] * fz,
        m[2] * fx + m[5] * fy + m[8] * fz,
        m[0] * tx + m[3] * ty + m[6] * tz,
        m[1] * tx + m[4] * ty + m[7] * tz,
        m[2] * tx + m[5] * ty + m[8] * tz,
    ]


class WrenchSensor:
    """Mean contact wrench on one sensor link (in `frame_link`) over the steps since the last
    reading; `PadSensors` samples it."""

    def __init__(self, link: int, frame_link: int):
        self.link, self.frame_link = link, frame_link
        self.total = [0.0] * 6
        self.count = 0

    def add(self, wrench: list[float] | None) -> None:
        """One step's wrench (None: no contact)."""
        if wrench is not None:
            self.total = [a + b for a, b in zip(self.total, wrench)]
        self.count += 1

    def read(self, noise: float, rng: np.random.Generator) -> np.ndarray:
        mean = np.array(self.total) / self.count
        self.total = [0.0] * 6
        self.count = 0
        if noise > 0.0:
            mean[:3] += noise * rng.standard_normal(3)
        return mean


class PadSensors:
    """Samples every wrench sensor of a robot from one contact query per step (instead of one
    per pad), each sensor frame looked up once per step and only while its pads touch."""

    def __init__(self, client: int, body: int, sensors: dict[str, WrenchSensor]):
        self.client, self.body = client, body
        self.sensors = tuple(sensors.values())
        self.by_link = {s.link: s for s in self.sensors}

    def sample(self) -> None:
        touching: dict[int, list] = {}
        for c in p.getContactPoints(bodyA=self.body, physicsClientId=self.client):
            if c[3] in self.by_link and c[2] != self.body:
                touching.setdefault(c[3], []).append(c)
        frames: dict[int, tuple[tuple, tuple]] = {}
        for sensor in self.sensors:
            contacts = touching.get(sensor.link)
            if contacts is None:
                sensor.add(None)
                continue
            if sensor.frame_link not in frames:
                frames[sensor.frame_link] = link_frame(self.client, self.body, sensor.frame_link)
            sensor.add(contact_wrench(contacts, frames[sensor.frame_link]))
