"""The policy core's inputs and commands: plain decoded data, no ROS types.

At each cycle the node takes what its subscriptions hold, decodes it into `Inputs` and publishes the
`Commands` the core returns. The asynchronous ROS interactions (the /plan_pickup call, the planner's
`wall_along_heading` parameter) are requests numbered in the commands and `Answer`s in the inputs of
a later cycle, so the core never waits and runs the same under pytest as in the node.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from refining_policy.frames import FrameTransform


@dataclass(frozen=True)
class OdomSample:
    """One /odom message: stamp (s, sim), pose in odom, forward and turn rates."""

    stamp: float
    x: float
    y: float
    yaw: float
    v: float
    w: float


@dataclass(frozen=True)
class TfSample:
    """One /tf (or /tf_static) message: its transforms and the newest of their stamps (s, sim)."""

    stamp: float
    transforms: tuple[FrameTransform, ...]


@dataclass(frozen=True)
class WrenchSample:
    """One palm sensor's sample: `sensor` is "<palm>/<heel|tips>", `force` the pressing normal
    force (N, the negated z of the sensor's wrench)."""

    sensor: str
    stamp: float
    force: float


@dataclass(frozen=True)
class ScanSample:
    stamp: float
    frame_id: str
    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float


@dataclass(frozen=True)
class Detection:
    """The box seen by the camera: (x, y, z, yaw) in base_link at `stamp`, its 4x4 covariance."""

    stamp: float
    pose: np.ndarray
    cov: np.ndarray


@dataclass(frozen=True)
class Answer:
    """The answer to request `request` of the commands (a service call or a parameter set)."""

    request: int
    ok: bool
    text: str


@dataclass
class Inputs:
    """Everything taken at one cycle; lists oldest first. `status` holds the key/value pairs of
    each /controller/status taken; `plan_service_ready` whether /plan_pickup has a server."""

    wall_time: float = 0.0
    odom: list[OdomSample] = field(default_factory=list)
    tf: TfSample | None = None
    wrenches: list[WrenchSample] = field(default_factory=list)
    scan: ScanSample | None = None
    detections: list[Detection] = field(default_factory=list)
    status: list[dict[str, str]] = field(default_factory=list)
    plan_service_ready: bool = False
    answers: list[Answer] = field(default_factory=list)


@dataclass(frozen=True)
class Target:
    """A /controller/target in odom."""

    position: np.ndarray
    yaw: float


@dataclass(frozen=True)
class PathCommand:
    """The path for /refining_policy/path and /controller/path: odom points and headings."""

    points: np.ndarray
    yaws: np.ndarray


@dataclass(frozen=True)
class GridCommand:
    """The occupancy grid in odom: its origin pose (x, y, yaw), cell size, side in cells, cells."""

    origin: tuple[float, float, float]
    resolution: float
    cells: int
    data: list[int]


@dataclass(frozen=True)
class Estimate:
    """The box estimate in odom: (x, y, z, yaw) and its 4x4 covariance."""

    mean: np.ndarray
    cov: np.ndarray


@dataclass
class Commands:
    """What one call of the core asks the node to do, published in this order: `states` (each
    transition), `target`, `path`, `grid`, `mode`, `estimate`, `stop_base` (zero /cmd_vel),
    `result`; `call_plan` / `set_planner_wall` are requests to answer in later inputs; `logs` are
    (level, text) with level one of info, warning, error."""

    states: list[str] = field(default_factory=list)
    target: Target | None = None
    path: PathCommand | None = None
    grid: GridCommand | None = None
    mode: str | None = None
    estimate: Estimate | None = None
    stop_base: bool = False
    result: dict | None = None
    call_plan: int | None = None
    set_planner_wall: tuple[int, float] | None = None
    logs: list[tuple[str, str]] = field(default_factory=list)
