"""PyBullet robot model: joints, diff-drive base, joint commands, wheel odometry (no rclpy).

Every call passes the instance's physicsClientId, so several simulators can live in one process.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

from palm_common.angles import yaw_of, yaw_quaternion

DT = 1.0 / 240.0  # fixed physics step [s]
ROBOT_GROUP = 4  # collision filter group of the robot's links; rays and vision skip it
WORLD_MASK = 1 | 2  # Bullet's default groups of dynamic and static bodies
# Fraction of a joint's position error its servo removes per step (PyBullet's positionGain): a
# time constant of about DT / 0.3 = 14 ms. Gain 1 jumps to each new target within one step, so
# position targets arriving at an uneven 100 Hz become a staircase whose jerks break the
# palms' frictional grip on a lifted box; 0.3 smooths them without visible lag or sag.
SERVO_POSITION_GAIN = 0.3


def connect(gui: bool = False) -> int:
    """A new physics client (DIRECT unless gui), with gravity and the fixed step."""
    client = p.connect(p.GUI if gui else p.DIRECT)
    if client < 0:
        raise RuntimeError("could not connect to PyBullet")
    return client


def configure(client: int, solver_iterations: int) -> None:
    """Gravity, fixed step, solver iterations and deterministic pair ordering, after every
    resetSimulation."""
    p.setGravity(0.0, 0.0, -9.81, physicsClientId=client)
    p.setTimeStep(DT, physicsClientId=client)
    p.setPhysicsEngineParameter(
        deterministicOverlappingPairs=1,
        numSolverIterations=solver_iterations,
        physicsClientId=client,
    )


def quaternion_yaw(q) -> float:
    """The heading of a PyBullet quaternion tuple (x, y, z, w)."""
    return yaw_of(*q)


def link_frame(client: int, body: int, link: int) -> tuple[tuple, tuple]:
    """World pose of a link's URDF frame (PyBullet reports the base by its centre of mass)."""
    if link >= 0:
        state = p.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=client)
        return state[4], state[5]
    com_pos, com_orn = p.getBasePositionAndOrientation(body, physicsClientId=client)
    local_pos, local_orn = p.getDynamicsInfo(body, -1, physicsClientId=client)[3:5]
    inv_pos, inv_orn = p.invertTransform(local_pos, local_orn)
    return p.multiplyTransforms(com_pos, com_orn, inv_pos, inv_orn)


@dataclass(frozen=True)
class Joint:
    """A movable joint of the URDF, with its limits."""

    index: int
    name: str
    lower: float
    upper: float
    effort: float
    velocity: float


class WheelOdometry:
    """Pose in `odom` integrated from wheel angle increments, with scale error and noise (drift).

    `covariance` is the pose's (x, y, yaw) covariance propagated from the wheel noise (the
    standard differential-drive error model), so /odom tells a fusing filter how far it has
    drifted; the scale errors are systematic and unknown to it, as on a real robot. It is kept as
    its six distinct entries in scalars: this runs every physics step, where numpy's 3x3 products
    cost several times the arithmetic.
    """

    NOISE_BLOCK = 480  # normals drawn at once (the same sequence as one draw at a time)

    def __init__(self, wheel_radius: float, wheel_separation: float, rng: np.random.Generator):
        self.radius = wheel_radius
        self.separation = wheel_separation
        self.rng = rng
        self._normals: list[float] = []
        self.x = self.y = self.yaw = 0.0
        self.linear = self.angular = 0.0
        # covariance entries: xx, xy, x-yaw, yy, y-yaw, yaw-yaw
        self._pxx = self._pxy = self._pxt = self._pyy = self._pyt = self._ptt = 0.0
        self.twist_variance = (0.0, 0.0)  # of linear [m^2/s^2] and angular [rad^2/s^2] velocity

    @property
    def covariance(self) -> np.ndarray:
        """The (x, y, yaw) pose covariance, 3 x 3."""
        return np.array(
            [
                [self._pxx, self._pxy, self._pxt],
                [self._pxy, self._pyy, self._pyt],
                [self._pxt, self._pyt, self._ptt],
            ]
        )

    def _normal(self) -> float:
        if not self._normals:
            self._normals = self.rng.standard_normal(self.NOISE_BLOCK).tolist()[::-1]
        return self._normals.pop()

    def update(self, d_left: float, d_right: float, dt: float, params: dict) -> None:
        """Integrate one step of wheel rotation [rad] as the odometry (wrongly) believes it."""
        noise = params["odom_noise"]
        # Variance of each wheel's rolled distance this step [m^2]: noise^2 per radian turned.
        var_left = (noise * self.radius) ** 2 * abs(d_left)
        var_right = (noise * self.radius) ** 2 * abs(d_right)
        if noise > 0.0:
            d_left += noise * math.sqrt(abs(d_left)) * self._normal()
            d_right += noise * math.sqrt(abs(d_right)) * self._normal()
        s_left = d_left * self.radius * (1.0 + params["odom_scale_error_left"])
        s_right = d_right * self.radius * (1.0 + params["odom_scale_error_right"])
        ds = 0.5 * (s_left + s_right)
        dyaw = (s_right - s_left) / self.separation
        mid = self.yaw + 0.5 * dyaw
        c, s = math.cos(mid), math.sin(mid)
        if var_left or var_right:
            self._propagate(ds, c, s, var_left, var_right)
        self.twist_variance = (
            0.25 * (var_left + var_right) / dt**2,
            (var_left + var_right) / (self.separation * dt) ** 2,
        )
        self.x += ds * c
        self.y += ds * s
        self.yaw = math.atan2(math.sin(self.yaw + dyaw), math.cos(self.yaw + dyaw))
        self.linear, self.angular = ds / dt, dyaw / dt

    def _propagate(self, ds: float, c: float, s: float, var_left: float, var_right: float) -> None:
        """P <- F P F^T + G Q G^T for the midpoint step, written out.

        F = [[1, 0, a], [0, 1, b], [0, 0, 1]] (a = -ds s, b = ds c) by the pose; G's rows
        (gx, gy, gt) by the two wheels, Q = diag(var_left, var_right).
        """
        a, b = -ds * s, ds * c
        k = ds / (2.0 * self.separation)
        gxl, gxr = 0.5 * c + k * s, 0.5 * c - k * s
        gyl, gyr = 0.5 * s - k * c, 0.5 * s + k * c
        gt = 1.0 / self.separation  # yaw row: (-gt, gt)
        pxx, pxy, pxt, pyy, pyt, ptt = (
            self._pxx,
            self._pxy,
            self._pxt,
            self._pyy,
            self._pyt,
            self._ptt,
        )
        # F P: rows x and y gain a (resp. b) times the yaw row
        xt = pxt + a * ptt
        yt = pyt + b * ptt
        self._pxx = pxx + a * pxt + a * xt + gxl * gxl * var_left + gxr * gxr * var_right
        self._pxy = pxy + b * pxt + a * yt + gxl * gyl * var_left + gxr * gyr * var_right
        self._pyy = pyy + b * pyt + b * yt + gyl * gyl * var_left + gyr * gyr * var_right
        self._pxt = xt - gt * (gxl * var_left - gxr * var_right)
        self._pyt = yt - gt * (gyl * var_left - gyr * var_right)
        self._ptt = ptt + gt * gt * (var_left + var_right)


def ramp(current: float, target: float, max_step: float) -> float:
    """Move `current` toward `target` by at most `max_step` (acceleration limit)."""
    return current + max(-max_step, min(max_step, target - current))


class Robot:
    """A URDF robot on a differential-drive base, with commandable arm joints.

    `mimic` maps a joint to (leader, multiplier): a stiff motor makes it follow every step. The
    leaders' state is read with the wheels' after each step (one getJointStates call), so joints
    are teleported only through `reset_joints`, which re-reads it.
    """

    WHEELS = ("left_wheel_joint", "right_wheel_joint")

    def __init__(
        self,
        client: int,
        urdf_path: str,
        pose: tuple[float, float, float],
        home: dict[str, float],
        mimic: dict[str, tuple[str, float]],
        wheel_radius: float,
        wheel_separation: float,
        rng: np.random.Generator,
    ):
        self.client = client
        x, y, yaw = pose
        self.body = p.loadURDF(
            urdf_path,
            [x, y, 0.0],
            yaw_quaternion(yaw),
            flags=p.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=client,
        )
        self.links: dict[str, int] = {}
        self.joints: dict[str, Joint] = {}
        for index in range(p.getNumJoints(self.body, physicsClientId=client)):
            info = p.getJointInfo(self.body, index, physicsClientId=client)
            self.links[info[12].decode()] = index
            if info[2] in (p.JOINT_REVOLUTE, p.JOINT_PRISMATIC):
                self.joints[info[1].decode()] = Joint(
                    index, info[1].decode(), info[8], info[9], info[10], info[11]
                )
        self.links[p.getBodyInfo(self.body, physicsClientId=client)[0].decode()] = -1
        for link in self.links.values():
            p.setCollisionFilterGroupMask(self.body, link, ROBOT_GROUP, -1, physicsClientId=client)
        self.mimic = mimic
        self.commandable = tuple(n for n in self.joints if n not in self.WHEELS and n not in mimic)
        self.names = tuple(self.joints)
        self.indices = [j.index for j in self.joints.values()]
        for name, value in home.items():
            p.resetJointState(self.body, self.joints[name].index, value, physicsClientId=client)
        for follower, (leader, multiplier) in mimic.items():
            p.resetJointState(
                self.body,
                self.joints[follower].index,
                multiplier * home.get(leader, 0.0),
                physicsClientId=client,
            )
        self.modes: dict[str, tuple[str, float]] = {}
        self._torques: dict[int, float] = {}  # joint index -> torque of the joints in effort mode
        self.hold({n: home.get(n, 0.0) for n in self.commandable})
        self.wheel_radius = wheel_radius
        self.wheel_separation = wheel_separation
        self.target_twist = (0.0, 0.0)
        self.twist = (0.0, 0.0)
        # Parking brake (_set_brake), capped at what the wheels' traction (friction 1.0) could hold
        self._brake_force = 9.81 * sum(
            p.getDynamicsInfo(self.body, link, physicsClientId=client)[0]
            for link in self.links.values()
        )
        self._brake: int | None = None
        self.odometry = WheelOdometry(wheel_radius, wheel_separation, rng)
        wheels = [self.joints[n] for n in self.WHEELS]
        self._wheel_indices = [j.index for j in wheels]
        self._wheel_forces = [j.effort for j in wheels]
        self._wheel_targets: tuple[float, float] | None = None  # last sent: motor targets persist
        # (follower index, multiplier, force) per mimic joint, in the order of their leaders below
        self._mimic_motors = [
            (self.joints[f].index, m, 10.0 * self.joints[f].effort) for f, (_, m) in mimic.items()
        ]
        self._read_indices = self._wheel_indices + [
            self.joints[leader].index for leader, _ in mimic.values()
        ]
        self._wheel_angles, self._leaders = self._read()

    # -- commands ---------------------------------------------------------------------------
    def command_base(self, linear: float, angular: float) -> None:
        """Target base twist (limited to the speed and acceleration limits while stepping)."""
        self.target_twist = (float(linear), float(angular))

    def hold(self, positions: dict[str, float]) -> None:
        for name, value in positions.items():
            self._set_mode(name, "position", value)

    def command_joints(self, names, positions=(), velocities=(), efforts=()) -> str | None:
        """Apply position, velocity or effort targets by name (docs/conventions.md).

        Returns the reason the whole command is refused (targets then unchanged), or None.
        """
        names = list(names)
        if not names:
            return "no joint names"
        if len(set(names)) != len(names):
            return "duplicate joint names"
        for label, values in (
            ("position", positions),
            ("velocity", velocities),
            ("effort", efforts),
        ):
            if len(values) and len(values) != len(names):
                return f"{len(names)} names but {len(values)} {label} values"
        if len(positions):
            mode, values = "position", positions
        elif len(velocities):
            mode, values = "velocity", velocities
        elif len(efforts):
            mode, values = "effort", efforts
        else:
            return "no position, velocity or effort values"
        for name, value in zip(names, values):
            if name not in self.joints:
                return f"unknown joint '{name}'"
            if name not in self.commandable:
                why = (
                    "driven by /cmd_vel" if name in self.WHEELS else f"mimics {self.mimic[name][0]}"
                )
                return f"joint '{name}' is not commandable ({why})"
            if not math.isfinite(value):
                return f"{mode} of '{name}' is not finite ({value})"
            joint = self.joints[name]
            if mode == "position" and not joint.lower <= value <= joint.upper:
                return (
                    f"position {value:.4g} of '{name}' outside "
                    f"[{joint.lower:.4g}, {joint.upper:.4g}]"
                )
            if mode == "velocity" and abs(value) > joint.velocity:
                return f"velocity {value:.4g} of '{name}' beyond its limit {joint.velocity:.4g}"
            if mode == "effort" and abs(value) > joint.effort:
                return f"effort {value:.4g} of '{name}' beyond its limit {joint.effort:.4g}"
        for name, value in zip(names, values):
            self._set_mode(name, mode, float(value))
        return None

    def _set_mode(self, name: str, mode: str, value: float) -> None:
        joint = self.joints[name]
        kw = dict(physicsClientId=self.client)
        if mode == "position":
            p.setJointMotorControl2(
                self.body,
                joint.index,
                p.POSITION_CONTROL,
                targetPosition=value,
                force=joint.effort,
                maxVelocity=joint.velocity,
                positionGain=SERVO_POSITION_GAIN,
                velocityGain=1.0,
                **kw,
            )
        elif mode == "velocity":
            p.setJointMotorControl2(
                self.body,
                joint.index,
                p.VELOCITY_CONTROL,
                targetVelocity=value,
                force=joint.effort,
                **kw,
            )
        else:  # torque control needs the default velocity motor off
            p.setJointMotorControl2(self.body, joint.index, p.VELOCITY_CONTROL, force=0.0, **kw)
        self.modes[name] = (mode, value)
        if mode == "effort":
            self._torques[joint.index] = value
        else:
            self._torques.pop(joint.index, None)

    def reset_joints(self, positions: dict[str, float]) -> None:
        """Teleport joints to positions at rest (motor targets unchanged)."""
        for name, value in positions.items():
            p.resetJointState(
                self.body, self.joints[name].index, value, 0.0, physicsClientId=self.client
            )
        self._wheel_angles, self._leaders = self._read()

    # -- stepping ---------------------------------------------------------------------------
    def before_step(self, params: dict) -> None:
        """Wheel speeds from the (limited) twist, torque targets, mimic joints."""
        v_target = max(
            -params["max_linear_speed"], min(params["max_linear_speed"], self.target_twist[0])
        )
        w_target = max(
            -params["max_angular_speed"], min(params["max_angular_speed"], self.target_twist[1])
        )
        v = ramp(self.twist[0], v_target, params["max_linear_accel"] * DT)
        w = ramp(self.twist[1], w_target, params["max_angular_accel"] * DT)
        self.twist = (v, w)
        self._set_brake(v_target == 0.0 and w_target == 0.0 and v == 0.0 and w == 0.0)
        half = 0.5 * self.wheel_separation * w
        targets = ((v - half) / self.wheel_radius, (v + half) / self.wheel_radius)
        if targets != self._wheel_targets:  # at a steady twist (or at rest) nothing to send
            p.setJointMotorControlArray(
                self.body,
                self._wheel_indices,
                p.VELOCITY_CONTROL,
                targetVelocities=targets,
                forces=self._wheel_forces,
                physicsClientId=self.client,
            )
            self._wheel_targets = targets
        for index, torque in self._torques.items():  # applied torques last one step
            p.setJointMotorControl2(
                self.body, index, p.TORQUE_CONTROL, force=torque, physicsClientId=self.client
            )
        for (index, multiplier, force), (q, qd) in zip(self._mimic_motors, self._leaders):
            p.setJointMotorControl2(
                self.body,
                index,
                p.POSITION_CONTROL,
                targetPosition=multiplier * q,
                targetVelocity=multiplier * qd,
                positionGain=1.0,
                velocityGain=1.0,
                force=force,
                physicsClientId=self.client,
            )

    def _set_brake(self, on: bool) -> None:
        """Holds the base where it came to rest while the command is zero, released by any other.

        Without it the idle base crept backwards 0.6 mm/s (corner) and 1.0 mm/s (platform) by ground
        truth under zero /cmd_vel, its wheels turning backwards with it: with the base pitched onto
        one caster (the other 2 mm up, docs/simulator.md "Wheels"), 30 solver iterations leave a
        residual that moves it a little every step. Locking the wheels in position let the base
        slide instead, velocity damping caught nothing (the drift is not in the step's velocity),
        friction anchors made it 4x worse; 100 iterations cut it to 2.5 mm per minute, level casters
        to 6.5 mm but let the wheels spin, and a brake capped at 5 N still let 6 mm through. A fixed
        constraint to the world capped at the wheels' traction holds it."""
        if on and self._brake is None:
            pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
            self._brake = p.createConstraint(
                self.body,
                -1,
                -1,
                -1,
                p.JOINT_FIXED,
                [0, 0, 0],
                [0, 0, 0],
                pos,
                [0, 0, 0, 1],
                orn,
                physicsClientId=self.client,
            )
            p.changeConstraint(self._brake, maxForce=self._brake_force, physicsClientId=self.client)
        elif not on and self._brake is not None:
            p.removeConstraint(self._brake, physicsClientId=self.client)
            self._brake = None

    def after_step(self, params: dict) -> None:
        """Odometry from the measured wheel rotation of this step; the mimic leaders' state."""
        (left, right), self._leaders = self._read()
        self.odometry.update(
            left - self._wheel_angles[0], right - self._wheel_angles[1], DT, params
        )
        self._wheel_angles = (left, right)

    def _read(self) -> tuple[tuple[float, float], list[tuple[float, float]]]:
        """Wheel angles and the mimic leaders' (position, velocity), in one call."""
        states = p.getJointStates(self.body, self._read_indices, physicsClientId=self.client)
        return (states[0][0], states[1][0]), [s[:2] for s in states[2:]]

    # -- readings ---------------------------------------------------------------------------
    def joint_states(self) -> tuple[tuple[str, ...], list[float], list[float], list[float]]:
        """Names, positions, velocities and applied motor efforts of every movable joint."""
        states = p.getJointStates(self.body, self.indices, physicsClientId=self.client)
        return self.names, [s[0] for s in states], [s[1] for s in states], [s[3] for s in states]

    def base_pose(self) -> tuple[tuple, tuple]:
        return link_frame(self.client, self.body, -1)

    def set_base_pose(self, x: float, y: float, yaw: float) -> None:
        """Teleport the base (base_link frame on the ground) and zero its velocity."""
        self._set_brake(False)  # it holds the old pose; the next step at rest sets it again
        local_pos, local_orn = p.getDynamicsInfo(self.body, -1, physicsClientId=self.client)[3:5]
        pos, orn = p.multiplyTransforms([x, y, 0.0], yaw_quaternion(yaw), local_pos, local_orn)
        p.resetBasePositionAndOrientation(self.body, pos, orn, physicsClientId=self.client)
        p.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0], physicsClientId=self.client)
