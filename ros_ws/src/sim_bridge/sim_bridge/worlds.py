"""The two simulated worlds, `corner` and `platform`: build, reset(seed), step, sense (no rclpy).

    world = make_world("corner", {"box_mass": 0.8})
    world.reset(seed=3)
    world.command_joints(["arm_joint", "palm_joint"], positions=[-0.5, 0.2])
    world.command_base(0.2, 0.0)
    world.step(240)                       # one second of sim time
    pos, quat = world.box_pose()
    wrenches = world.palm_wrenches()      # {"palm/heel": 6-vector in palm_link, ...}

Every reset rebuilds the whole PyBullet scene from the seed, so the same seed and the same
command sequence give the same trajectory; sim time keeps counting across resets.
"""

from __future__ import annotations

import math
import os
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pybullet as p

from sim_bridge import world_params
from sim_bridge.physics import DT, Robot, configure, connect, link_frame
from sim_bridge.sensors import (
    Detection,
    PadSensors,
    WrenchSensor,
    laser_scan,
    line_of_sight,
    noisy_detection,
    visible,
)

URDF_DIR = Path(__file__).resolve().parent.parent / "urdf"
FACE_CONTACT_POINTS = 4  # contact points Bullet keeps between two flat box faces
# The links of the mobile base (both robots); only these may not touch the box at the start (a palm
# plan's start holds the box on the palm)
BASE_LINKS = (
    "base_link",
    "front_caster_link",
    "rear_caster_link",
    "left_wheel_link",
    "right_wheel_link",
    "laser_link",
    "camera_link",
)
START_PENETRATION = 0.001  # m a start pose's robot may overlap a static body (contact, not inside)


def urdf_path(name: str) -> Path:
    """A robot model: the package share when installed, else the source tree."""
    try:
        from ament_index_python.packages import get_package_share_directory

        path = Path(get_package_share_directory("sim_bridge")) / "urdf" / name
        if path.is_file():
            return path
    except (ImportError, LookupError, ValueError):
        pass
    return URDF_DIR / name


def _static_box(client: int, half, position, friction: float, color=(0.7, 0.7, 0.7, 1)) -> int:
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    visual = p.createVisualShape(
        p.GEOM_BOX, halfExtents=half, rgbaColor=color, physicsClientId=client
    )
    body = p.createMultiBody(0.0, shape, visual, position, physicsClientId=client)
    p.changeDynamics(body, -1, lateralFriction=friction, physicsClientId=client)
    return body


def _static_cylinder(client: int, radius: float, height: float, position, friction: float) -> int:
    shape = p.createCollisionShape(
        p.GEOM_CYLINDER, radius=radius, height=height, physicsClientId=client
    )
    visual = p.createVisualShape(
        p.GEOM_CYLINDER,
        radius=radius,
        length=height,
        rgbaColor=(0.4, 0.5, 0.7, 1),
        physicsClientId=client,
    )
    body = p.createMultiBody(0.0, shape, visual, position, physicsClientId=client)
    p.changeDynamics(body, -1, lateralFriction=friction, physicsClientId=client)
    return body


def _room(client: int, x_min: float, x_max: float, half_width: float, friction: float) -> list[int]:
    """Four 1 m high walls, 0.1 m thick, whose inner faces bound the rectangle."""
    cx, length = 0.5 * (x_min + x_max), x_max - x_min
    return [
        _static_box(client, [0.05, half_width + 0.1, 0.5], [x_min - 0.05, 0, 0.5], friction),
        _static_box(client, [0.05, half_width + 0.1, 0.5], [x_max + 0.05, 0, 0.5], friction),
        _static_box(client, [0.5 * length, 0.05, 0.5], [cx, half_width + 0.05, 0.5], friction),
        _static_box(client, [0.5 * length, 0.05, 0.5], [cx, -half_width - 0.05, 0.5], friction),
    ]


class World:
    """Common machinery of a scenario: robot, box, sensors, seeded randomness, sim time."""

    scenario = ""
    urdf = ""
    palms: tuple[str, ...] = ()
    home: dict[str, float] = {}
    mimic: dict[str, tuple[str, float]] = {}
    wheel_radius = 0.0
    wheel_separation = 0.0

    def __init__(self, params: dict | None = None, gui: bool = False):
        values = world_params.defaults(self.scenario)
        values.update(params or {})
        reason = world_params.validate(values, self.scenario)
        if reason:
            raise ValueError(reason)
        self.params = values
        self.client = connect(gui)
        self.steps = 0
        self.reset()

    # -- lifecycle --------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Sim time [s]; monotonic across resets."""
        return self.steps * DT

    def update_params(self, changes: dict) -> str | None:
        """Change parameters (live ones act now, the others at the next reset); reason if
        refused."""
        values = dict(self.params)
        values.update(changes)
        reason = world_params.validate(values, self.scenario)
        if reason is None:
            self.params = values
        return reason

    def reset(self, seed: int | None = None) -> None:
        """Rebuild the scene for a new trial from `seed` (default: the `seed` parameter)."""
        if seed is not None:
            reason = self.update_params({"seed": int(seed)})
            if reason:
                raise ValueError(reason)
        seed = self.params["seed"]
        p.resetSimulation(physicsClientId=self.client)
        configure(self.client, self.params["solver_iterations"])
        layout_rng = np.random.default_rng([seed, 0])
        self.sensor_rng = np.random.default_rng([seed, 1])
        self.floor = p.createMultiBody(
            0.0,
            p.createCollisionShape(p.GEOM_PLANE, physicsClientId=self.client),
            physicsClientId=self.client,
        )
        p.changeDynamics(
            self.floor,
            -1,
            lateralFriction=self.params["floor_friction"],
            physicsClientId=self.client,
        )
        self.box = self._build(layout_rng)
        pose = self._start_pose(layout_rng)
        self._place_obstacles(layout_rng, pose)
        self.robot = Robot(
            self.client,
            str(urdf_path(self.urdf)),
            pose,
            self.home,
            self.mimic,
            self.wheel_radius,
            self.wheel_separation,
            np.random.default_rng([seed, 2]),
        )
        body = self.robot.body
        wheel_friction = 1.0 / max(self.params["floor_friction"], 0.1)  # wheel-floor traction 1.0
        for wheel in ("left_wheel_link", "right_wheel_link"):
            p.changeDynamics(
                body,
                self.robot.links[wheel],
                lateralFriction=wheel_friction,
                physicsClientId=self.client,
            )
        self.wrench_sensors: dict[str, WrenchSensor] = {}
        for palm in self.palms:
            for part in ("heel", "tips"):
                link = self.robot.links[f"{palm}_{part}_link"]
                # A rubber pad: a compliant normal contact instead of Bullet's rigid one, so that
                # position-controlled arms can regulate a contact force through it. Bullet's
                # stiffness and damping act per contact point, and a flat face contact has four.
                p.changeDynamics(
                    body,
                    link,
                    lateralFriction=self.params["palm_friction"],
                    contactStiffness=self.params["palm_pad_stiffness"] / FACE_CONTACT_POINTS,
                    contactDamping=self.params["palm_pad_damping"] / FACE_CONTACT_POINTS,
                    physicsClientId=self.client,
                )
                self.wrench_sensors[f"{palm}/{part}"] = WrenchSensor(
                    link, self.robot.links[f"{palm}_link"]
                )
        self.pads = PadSensors(self.client, body, self.wrench_sensors)

    def close(self) -> None:
        p.disconnect(physicsClientId=self.client)

    # -- scenario hooks ---------------------------------------------------------------------
    def _build(self, rng: np.random.Generator) -> int:
        """Static world and the box; returns the box body."""
        raise NotImplementedError

    def _place_obstacles(self, rng: np.random.Generator, start: tuple[float, float, float]) -> None:
        """Floor obstacles clear of the start pose (none by default)."""

    def _start_pose(self, rng: np.random.Generator) -> tuple[float, float, float]:
        """Random start about `start_distance` from the box, on its -x side, roughly facing it."""
        prm = self.params
        bx, by = p.getBasePositionAndOrientation(self.box, physicsClientId=self.client)[0][:2]
        d = prm["start_distance"] + rng.uniform(-1.0, 1.0) * prm["start_distance_spread"]
        bearing = rng.uniform(-1.0, 1.0) * prm["start_bearing_spread"]
        x, y = bx - d * math.cos(bearing), by - d * math.sin(bearing)
        heading = math.atan2(by - y, bx - x) + rng.uniform(-1.0, 1.0) * prm["start_heading_spread"]
        return x, y, heading

    # -- commands and stepping --------------------------------------------------------------
    def command_base(self, linear: float, angular: float) -> None:
        self.robot.command_base(linear, angular)

    def command_joints(self, names, positions=(), velocities=(), efforts=()) -> str | None:
        """Joint targets by name; returns why the whole command is refused, or None."""
        return self.robot.command_joints(names, positions, velocities, efforts)

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            self.robot.before_step(self.params)
            p.stepSimulation(physicsClientId=self.client)
            self.robot.after_step(self.params)
            self.pads.sample()
            self.steps += 1

    def set_robot_pose(self, x: float, y: float, yaw: float) -> None:
        self.robot.set_base_pose(x, y, yaw)

    def set_box_pose(self, position, orientation=(0.0, 0.0, 0.0, 1.0)) -> None:
        """Teleport the box (its centre, world frame) and zero its velocity."""
        p.resetBasePositionAndOrientation(
            self.box, position, orientation, physicsClientId=self.client
        )
        p.resetBaseVelocity(self.box, [0, 0, 0], [0, 0, 0], physicsClientId=self.client)

    # -- readings ---------------------------------------------------------------------------
    def joint_states(self):
        return self.robot.joint_states()

    def box_pose(self) -> tuple[tuple, tuple]:
        return p.getBasePositionAndOrientation(self.box, physicsClientId=self.client)

    def start_problem(self) -> str | None:
        """Why the robot's start pose is not free, or None: a robot link more than
        START_PENETRATION inside a wall, a floor obstacle, the platform or a chock, or a base link
        inside the box. A robot started inside a wall spun its wheels on the spot (issue 16)."""
        names = {index: name for name, index in self.robot.links.items()}
        statics = {
            "the wall": self.walls,
            "an obstacle": getattr(self, "obstacles", []),
            "a chock": getattr(self, "chocks", []),
            "the platform": [self.platform] if hasattr(self, "platform") else [],
        }
        checks = [(what, body, None) for what, bodies in statics.items() for body in bodies]
        checks.append(("the box", self.box, BASE_LINKS))
        for what, body, links in checks:
            for point in p.getClosestPoints(
                self.robot.body, body, 0.0, physicsClientId=self.client
            ):
                link = names.get(point[3], "base_link")
                if point[8] < -START_PENETRATION and (links is None or link in links):
                    (x, y, _), orn = self.robot.base_pose()
                    return (
                        f"the start pose (x {x:.3f} y {y:.3f} yaw "
                        f"{2.0 * math.atan2(orn[2], orn[3]):.3f}) is not free: {link} is "
                        f"{-point[8]:.3f} m inside {what}"
                    )
        return None

    def ground_truth(self) -> dict[str, tuple[tuple, tuple]]:
        """World poses of base_link, the box and each palm_link (evaluation only)."""
        truth = {"base": self.robot.base_pose(), "box": self.box_pose()}
        for palm in self.palms:
            truth[palm] = link_frame(self.client, self.robot.body, self.robot.links[f"{palm}_link"])
        return truth

    def scan(self) -> np.ndarray:
        return laser_scan(
            self.client,
            self.robot.body,
            self.robot.links["laser_link"],
            self.params,
            self.sensor_rng,
        )

    def detect(self) -> Detection | None:
        """Box pose in base_link with distance-dependent noise, or None when not seen."""
        base_pos, base_orn = self.robot.base_pose()
        inv_pos, inv_orn = p.invertTransform(base_pos, base_orn)
        rel_pos, rel_orn = p.multiplyTransforms(inv_pos, inv_orn, *self.box_pose())
        camera_world, _ = link_frame(self.client, self.robot.body, self.robot.links["camera_link"])
        camera = p.multiplyTransforms(inv_pos, inv_orn, camera_world, (0, 0, 0, 1))[0]
        if not visible(rel_pos, camera, self.params) or not line_of_sight(
            self.client, camera_world, self.box
        ):
            return None
        return noisy_detection(rel_pos, rel_orn, camera, self.params, self.sensor_rng)

    def palm_wrenches(self) -> dict[str, np.ndarray]:
        """Mean contact wrench per sensor ("<palm>/heel", "<palm>/tips") since the last call (the
        wrench now if no step was made since)."""
        if not all(s.count for s in self.wrench_sensors.values()):
            self.pads.sample()
        return {
            name: s.read(self.params["wrench_noise"], self.sensor_rng)
            for name, s in self.wrench_sensors.items()
        }


def corner_urdf(palm_pivot_offset: float) -> Path:
    """corner_robot.urdf with the palm joint `palm_pivot_offset` from the heel along the plate (0:
    the file itself). The level coupler carries the joint that far forward (a bracket) and
    palm_link (face centre) moves back by as much, so at palm 0 the plate stays where it was: only
    the tilting axis moves. Written once per offset to a temporary file."""
    base = urdf_path(CornerWorld.urdf)
    if palm_pivot_offset == 0.0:
        return base
    out = Path(tempfile.gettempdir()) / f"corner_robot_pivot_{palm_pivot_offset:.4f}.urdf"
    if not out.is_file():
        root = ET.parse(base).getroot()
        joints = {j.get("name"): j for j in root.iter("joint")}
        for name, shift in (
            ("palm_joint", palm_pivot_offset),
            ("palm_face_joint", -palm_pivot_offset),
        ):
            origin = joints[name].find("origin")
            xyz = [float(v) for v in origin.get("xyz").split()]
            origin.set("xyz", f"{xyz[0] + shift:.6g} {xyz[1]:.6g} {xyz[2]:.6g}")
        partial = out.with_suffix(f".{os.getpid()}.part")
        ET.ElementTree(root).write(partial)
        partial.replace(out)  # atomic: parallel test runs never read half a file
    return out


class CornerWorld(World):
    """The palm paper's task: the palm robot, a box on the floor against a wall."""

    scenario = "corner"
    urdf = "corner_robot.urdf"
    palms = ("palm",)
    home = {"arm_joint": 0.0, "palm_joint": 0.0}
    mimic = {"arm_coupler_joint": ("arm_joint", -1.0)}
    wheel_radius = 0.05
    wheel_separation = 0.34

    def __init__(
        self, params: dict | None = None, gui: bool = False, palm_pivot_offset: float = 0.0
    ):
        """`palm_pivot_offset` > 0: the robot of `corner_urdf` (the planner's geometry option)."""
        if palm_pivot_offset:
            self.urdf = str(corner_urdf(palm_pivot_offset))  # absolute: urdf_path keeps it
        super().__init__(params, gui)

    def _build(self, rng: np.random.Generator) -> int:
        prm, c = self.params, self.client
        wall_x = prm["wall_x"]
        self.walls = _room(c, wall_x - 4.5, wall_x, 2.5, prm["wall_friction"])
        self.chocks = self._chocks() if prm["box_chock_position"] > 0.0 else []
        return _make_box(c, prm, self.box_start_pose())

    def _chocks(self) -> list[int]:
        """Two static chocks under the tilted box, placed from its size (world_params.chock_layout):
        beside the palm's path, their far top edges 1 mm below its bottom face beyond its centre of
        mass, so the box rests on floor, chocks and wall. Tipping the box with the single palm
        fails (docs/planner.md "Reaching the start physically")."""
        prm = self.params
        chocks = world_params.chock_layout(prm)
        half_length = world_params.CHOCK_LENGTH / 2
        return [
            _static_box(
                self.client,
                [half_length, world_params.CHOCK_WIDTH / 2, chocks.height / 2],
                [prm["wall_x"] - chocks.distance - half_length, side, chocks.height / 2],
                prm["floor_friction"],
                (0.4, 0.4, 0.4, 1),
            )
            for side in (chocks.offset, -chocks.offset)
        ]

    def reset(self, seed: int | None = None) -> None:
        """As World.reset; with `start_wall_distance` > 0 the arm and palm start at their start
        values."""
        super().reset(seed)
        if self.params["start_wall_distance"] > 0.0:
            self.set_arm(self.params["start_arm"], self.params["start_palm"])

    def _start_pose(self, rng: np.random.Generator) -> tuple[float, float, float]:
        """A palm plan's start (facing the wall, `start_wall_distance` from it) or the random
        start."""
        distance = self.params["start_wall_distance"]
        if distance > 0.0:
            return self.params["wall_x"] - distance, 0.0, 0.0
        return super()._start_pose(rng)

    def set_arm(self, arm: float, palm: float) -> None:
        """Teleport arm_joint and palm_joint (the coupler follows) at rest and hold them there:
        for starting a palm plan mid-way, e.g. with the box already tilted on the palm."""
        self.robot.reset_joints({"arm_joint": arm, "palm_joint": palm, "arm_coupler_joint": -arm})
        self.robot.hold({"arm_joint": arm, "palm_joint": palm})

    def box_contacts(self) -> dict[str, float]:
        """Total normal force [N] on the box from the "floor", the "wall"s, the "chock"s, the "palm"
        and the rest of the "robot" (now)."""
        palm = {self.robot.links[f"palm_{part}_link"] for part in ("heel", "tips")}
        out = {"floor": 0.0, "wall": 0.0, "chock": 0.0, "palm": 0.0, "robot": 0.0}
        for c in p.getContactPoints(bodyA=self.box, physicsClientId=self.client):
            other, link = c[2], c[4]
            if other == self.robot.body:
                out["palm" if link in palm else "robot"] += c[9]
            elif other in self.chocks:
                out["chock"] += c[9]
            else:
                out["floor" if other == self.floor else "wall"] += c[9]
        return out

    def box_start_pose(self) -> tuple[list[float], tuple]:
        """Box centre and orientation from gap to wall and tilt about y, lowest point on the
        floor."""
        prm = self.params
        size = np.array([prm["box_size_x"], prm["box_size_y"], prm["box_size_z"]])
        corners = (
            np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
            * size
            / 2
        )
        tilt = prm["box_tilt"]
        rot = np.array(
            [[math.cos(tilt), 0, math.sin(tilt)], [0, 1, 0], [-math.sin(tilt), 0, math.cos(tilt)]]
        )
        rotated = corners @ rot.T
        centre = [
            prm["wall_x"] - prm["box_wall_gap"] - rotated[:, 0].max(),
            0.0,
            -rotated[:, 2].min(),
        ]
        return centre, (0.0, math.sin(tilt / 2), 0.0, math.cos(tilt / 2))


START_CLEARANCE = 0.6  # m, platform obstacles' surfaces from the start pose's base origin
OBSTACLE_HEIGHT = (0.45, 0.6)  # m, platform obstacles: seen by the laser, passed under by the arms


class PlatformWorld(World):
    """The refinement paper's task: a two-armed robot, a box on a raised platform, obstacles."""

    scenario = "platform"
    urdf = "platform_robot.urdf"
    palms = ("left_palm", "right_palm")
    home = {
        f"{s}_{j}": v
        for s in ("left", "right")
        for j, v in (
            ("shoulder_pitch_joint", -1.4),
            ("elbow_joint", 2.4),
            ("wrist_pitch_joint", -1.0),
        )
    }
    wheel_radius = 0.1
    wheel_separation = 0.58
    PLATFORM_DEPTH = 0.8
    PLATFORM_HALF_WIDTH = 0.6

    def _build(self, rng: np.random.Generator) -> int:
        prm, c = self.params, self.client
        x0, h = prm["platform_x"], prm["platform_height"]
        self.walls = _room(c, -1.5, x0 + self.PLATFORM_DEPTH + 0.7, 2.5, 0.5)
        self.platform = _static_box(
            c,
            [self.PLATFORM_DEPTH / 2, self.PLATFORM_HALF_WIDTH, h / 2],
            [x0 + self.PLATFORM_DEPTH / 2, 0.0, h / 2],
            prm["platform_friction"],
            (0.6, 0.45, 0.3, 1),
        )
        centre = [x0 + prm["box_edge_offset"], 0.0, h + prm["box_size_z"] / 2]
        return _make_box(c, prm, (centre, (0.0, 0.0, 0.0, 1.0)))

    def _place_obstacles(self, rng: np.random.Generator, start: tuple[float, float, float]) -> None:
        """2-4 boxes/cylinders between start and platform, never blocking all paths.

        A corridor 1.0 m wide across the obstacle band stays free; obstacles keep 0.5 m from each
        other, 0.6 m from the start pose (the base can turn on the spot there and starts outside
        the policy's grown obstacles), 0.6 m from the stance in front of the box and 0.5 m from the
        point 1.5 m in front of the box (where the policy's base turns on the spot). They are
        0.45-0.6 m tall: above the laser plane (0.35 m), below the arms (0.66 m at home), so the
        base's footprint is the robot's footprint while it navigates (docs/simulator.md).
        """
        prm, c = self.params, self.client
        x0 = prm["platform_x"]
        corridor = rng.uniform(-1.0, 1.0)
        stance = np.array([x0 - 0.8, 0.0])
        via = np.array(
            [x0 + prm["box_edge_offset"] - 1.5, 0.0]
        )  # the policy's pose 1.5 m in front of the box
        placed: list[tuple[np.ndarray, float]] = []
        self.obstacles: list[int] = []
        for _ in range(4000):
            if len(placed) == prm["obstacle_count"]:
                break
            r = rng.uniform(0.1, 0.18)
            xy = np.array([rng.uniform(x0 - 1.9, x0 - 1.0), rng.uniform(-2.0, 2.0)])
            if (
                abs(xy[1] - corridor) < 0.5 + r
                or np.linalg.norm(xy - start[:2]) < START_CLEARANCE + r
                or np.linalg.norm(xy - stance) < 0.6 + r
                or np.linalg.norm(xy - via) < 0.5 + r
                or any(np.linalg.norm(xy - q) < 0.5 + r + rq for q, rq in placed)
            ):
                continue
            placed.append((xy, r))
        for xy, r in placed:
            height = float(rng.uniform(*OBSTACLE_HEIGHT))
            if rng.uniform() < 0.5:
                body = _static_box(
                    c, [r, r, height / 2], [xy[0], xy[1], height / 2], 0.5, (0.4, 0.5, 0.7, 1)
                )
            else:
                body = _static_cylinder(c, r, height, [xy[0], xy[1], height / 2], 0.5)
            self.obstacles.append(body)


def _make_box(client: int, prm: dict, pose) -> int:
    half = [prm["box_size_x"] / 2, prm["box_size_y"] / 2, prm["box_size_z"] / 2]
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    visual = p.createVisualShape(
        p.GEOM_BOX, halfExtents=half, rgbaColor=(0.8, 0.6, 0.3, 1), physicsClientId=client
    )
    body = p.createMultiBody(
        prm["box_mass"], shape, visual, pose[0], pose[1], physicsClientId=client
    )
    p.changeDynamics(
        body,
        -1,
        lateralFriction=1.0,
        rollingFriction=0.0,
        spinningFriction=0.0,
        physicsClientId=client,
    )
    return body


WORLDS = {"corner": CornerWorld, "platform": PlatformWorld}


def make_world(scenario: str, params: dict | None = None, gui: bool = False) -> World:
    """A world of the named scenario with parameter overrides."""
    if scenario not in WORLDS:
        raise ValueError(f"unknown scenario '{scenario}' (one of {', '.join(WORLDS)})")
    return WORLDS[scenario](params, gui)
