"""The paper's composite controllers for the two-palm robot (eqs. 2-5), built on the control basis.

Each controller is a small object: `reset` when its mode starts (it may remember where the palms
were), `step` once per control cycle with the current kinematics and palm forces, returning joint
velocities, whether it has converged, and its task errors for the status.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from refining_policy.control_basis import (
    Task,
    force_task,
    orientation_task,
    position_task,
    subject_to,
)
from refining_policy.kinematics import Kinematics, Palm

SQUEEZE_PALMS = ("left_palm", "right_palm")


@dataclass(frozen=True)
class ArmGains:
    """Gains and limits shared by the arm controllers (set from ROS parameters)."""

    position_gain: float = 1.5  # 1/s
    max_speed: float = 0.10  # m/s per control point
    orientation_gain: float = 1.5  # 1/s
    max_rate: float = 0.5  # rad/s
    force_gain: float = 0.002  # m/s per N (admittance through ~3 kN/m palm pads)
    max_force_speed: float = 0.03  # m/s
    comply_rotation_gain: float = 0.02  # rad/s per N of heel/tips imbalance
    damping: float = 0.01  # damped least squares
    contact_threshold: float = 1.0  # N
    guarded_force: float = 3.0  # N, pi_f reference while in contact: a flat palm's heel and
    # tips then carry 1.5 N each, clearly above contact_threshold
    guarded_speed: float = 0.01  # m/s, approach speed of the guarded move
    guarded_overshoot: float = 0.03  # m, pi_p goal inside the box face
    comply_force: float = 8.0  # N per palm
    lift_force: float = 25.0  # N per palm, inward squeeze
    lift_speed: float = 0.03  # m/s, palms' rise (friction creeps at higher speeds in the sim)
    lift_grip: float = 0.9  # fraction of lift_force every palm reaches before rising
    lift_tolerance: float = 0.01  # m
    reach_position_tolerance: float = 0.01  # m
    reach_angle_tolerance: float = np.deg2rad(3.0)  # rad


@dataclass(frozen=True)
class PalmForces:
    """Normal forces (N, positive pressing) on a palm's heel and fingertip sensors."""

    heel: float
    tips: float

    @property
    def total(self) -> float:
        return self.heel + self.tips

    @staticmethod
    def from_wrench_z(heel_force_z: float, tips_force_z: float) -> "PalmForces":
        """Sensor convention: pressing gives force.z < 0, so the normal force is -force.z."""
        return PalmForces(-heel_force_z, -tips_force_z)


@dataclass(frozen=True)
class BoxPose:
    """Box centre and orientation in base_link, and its half-width along the squeeze axis."""

    position: np.ndarray
    rotation: np.ndarray
    half_width: float


@dataclass(frozen=True)
class ArmResult:
    qdot: np.ndarray
    converged: bool
    errors: dict = field(default_factory=dict)


def squeeze_frame(box: BoxPose) -> tuple[np.ndarray, np.ndarray]:
    """(a, f): horizontal unit axes of the box, a toward the robot's left, f away from the robot.

    The box's yaw only matters modulo 90 deg: of its horizontal axes, the one closest to the
    robot's lateral axis is the squeeze axis.
    """
    (r00, r01, _), (r10, r11, _), _ = box.rotation.tolist()  # floats: no numpy per element
    axes = []
    for x, y in ((r00, r10), (r01, r11)):
        norm = max(math.sqrt(x * x + y * y), 1e-9)
        axes.append((x / norm, y / norm))
    ax, ay = max(axes, key=lambda v: abs(v[1]))
    if ay < 0:
        ax, ay = -ax, -ay
    return np.array([ax, ay, 0.0]), np.array(
        [ay, -ax, 0.0]
    )  # f = a x z: away from the robot as ay >= 0


def palm_references(box: BoxPose, offset: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Reference (position, rotation) per palm: face centre `offset` outside the box side face.

    The palm's +z (pushing direction) points into the box, +x (heel to tips) away from the robot.
    """
    a, f = squeeze_frame(box)
    (a0, a1, a2), (f0, f1, f2) = a.tolist(), f.tolist()
    reach = box.half_width + offset
    refs = {}
    for name, side in (("left_palm", 1.0), ("right_palm", -1.0)):
        z0, z1, z2 = -side * a0, -side * a1, -side * a2
        y0, y1, y2 = z1 * f2 - z2 * f1, z2 * f0 - z0 * f2, z0 * f1 - z1 * f0  # y = z x f
        rot = np.array([[f0, y0, z0], [f1, y1, z1], [f2, y2, z2]])
        refs[name] = (
            box.position + np.array([side * a0 * reach, side * a1 * reach, side * a2 * reach]),
            rot,
        )
    return refs


def _palms(kin: Kinematics) -> list[Palm]:
    palms = {p.name: p for p in kin.palms}
    missing = [n for n in SQUEEZE_PALMS if n not in palms]
    if missing:
        raise ValueError(f"robot has no {', '.join(missing)} (needs heel and tips links)")
    return [palms[n] for n in SQUEEZE_PALMS]


def _frames(kin: Kinematics, palms: list[Palm]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Palm centres' positions (k x 3), rotations (k x 3 x 3) and Jacobians (k x 6 x n), stacked,
    so that each task is one batched expression over the palms (read-only)."""
    return kin.frames(tuple(p.centre for p in palms))


def _rows(array: np.ndarray, index: list[int]) -> np.ndarray:
    """array[index], without a fancy-indexing copy when the index takes every palm or none."""
    if len(index) == len(array):
        return array
    return array[:0] if not index else array[index]


def _normal_rows(rotations: np.ndarray, jacobians: np.ndarray) -> np.ndarray:
    """Per palm: the Jacobian row of its centre along its outward normal (+z)."""
    return (rotations[:, None, :, 2] @ jacobians[:, :3])[:, 0]


def _row_norms(rows: np.ndarray) -> list[float]:
    """np.linalg.norm of each row (its formula, sqrt of the dot product), as floats."""
    return [math.sqrt(r.dot(r)) for r in rows]


def _pose_tasks(
    pos: np.ndarray, rot: np.ndarray, jac: np.ndarray, refs, gains: ArmGains, max_speed: float
) -> tuple[Task, Task]:
    ptask = position_task(
        "pi_p", pos, jac[:, :3], np.array([r[0] for r in refs]), gains.position_gain, max_speed
    )
    rtask = orientation_task(
        "pi_r",
        rot,
        jac[:, 3:],
        np.array([r[1] for r in refs]),
        gains.orientation_gain,
        gains.max_rate,
    )
    return ptask, rtask


class Reach:
    """Eq. 2: pi_p(p_palm, x_object) ◁ pi_r(theta_palm, theta_object), both palms at once."""

    def __init__(self, gains: ArmGains, standoff: float) -> None:
        self.gains, self.standoff = gains, standoff

    def reset(self, kin: Kinematics) -> None:
        """Reach has no memory."""

    def step(self, kin: Kinematics, box: BoxPose, forces: dict[str, PalmForces]) -> ArmResult:
        palms = _palms(kin)
        targets = palm_references(box, self.standoff)
        refs = [targets[p.name] for p in palms]
        ptask, rtask = _pose_tasks(*_frames(kin, palms), refs, self.gains, self.gains.max_speed)
        # The tasks' errors are the reference minus the pose and the rotation errors, per palm.
        errors = {
            "position_error": max(_row_norms(ptask.error.reshape(-1, 3))),
            "orientation_error": max(_row_norms(rtask.error.reshape(-1, 3))),
        }
        converged = (
            errors["position_error"] < self.gains.reach_position_tolerance
            and errors["orientation_error"] < self.gains.reach_angle_tolerance
        )
        return ArmResult(subject_to(rtask, ptask, damping=self.gains.damping), converged, errors)


class GuardedMove:
    """Eq. 3: pi_p(p_palm, x_object) ◁ pi_f(p_palm, 0), then pi_r to keep the palms square.

    The force primitive acts on a palm from its first touch on (latched), so the palm rests on the
    face at a small reference force instead of chattering in and out of contact; before the
    touch it is absent and the position primitive approaches at `guarded_speed`.
    """

    def __init__(self, gains: ArmGains) -> None:
        self.gains = gains
        self.touched: set[str] = set()

    def reset(self, kin: Kinematics) -> None:
        self.touched = set()

    def step(self, kin: Kinematics, box: BoxPose, forces: dict[str, PalmForces]) -> ArmResult:
        g = self.gains
        palms = _palms(kin)
        self.touched |= {p.name for p in palms if forces[p.name].total > g.contact_threshold}
        inside = palm_references(box, -g.guarded_overshoot)
        refs = [inside[p.name] for p in palms]
        pos, rot, jac = _frames(kin, palms)
        free = [i for i, p in enumerate(palms) if p.name not in self.touched]
        touched_at = [i for i, p in enumerate(palms) if p.name in self.touched]
        touched = [palms[i] for i in touched_at]
        ptask = position_task(
            "pi_p",
            _rows(pos, free),
            _rows(jac, free)[:, :3],
            np.array([refs[i][0] for i in free]).reshape(-1, 3),
            g.position_gain,
            g.guarded_speed,
        )
        rows = (
            _normal_rows(_rows(rot, touched_at), _rows(jac, touched_at))
            if touched
            else np.zeros((0, kin.dof))
        )
        ftask = force_task(
            "pi_f",
            [forces[p.name].total for p in touched],
            [g.guarded_force] * len(touched),
            rows,
            g.force_gain,
            g.max_force_speed,
        )
        rtask = orientation_task(
            "pi_r", rot, jac[:, 3:], np.array([r[1] for r in refs]), g.orientation_gain, g.max_rate
        )
        errors = {
            "force_error": max(
                (abs(g.guarded_force - forces[p.name].total) for p in touched), default=0.0
            )
        }
        converged = len(self.touched) == len(palms) and all(
            forces[p.name].total > g.contact_threshold for p in palms
        )
        return ArmResult(subject_to(ftask, ptask, rtask, damping=g.damping), converged, errors)


class Comply:
    """Eq. 4: pi_r({f1, f2}, 0) ◁ pi_f(p_palm, f_int) ◁ pi_p(p_palm, x_line).

    pi_p keeps each palm centre on the line through its start position along its normal;
    pi_f presses along that line with `comply_force`; pi_r turns the palm about its y axis
    toward the less-loaded of heel and tips until both touch.
    """

    def __init__(self, gains: ArmGains) -> None:
        self.gains = gains
        self.lines: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def reset(self, kin: Kinematics) -> None:
        self.lines = {}
        for p in _palms(kin):
            x, rot = kin.pose(p.centre)
            self.lines[p.name] = (x, rot[:, :2].T)  # start point and the two tangential axes

    def step(self, kin: Kinematics, box: BoxPose, forces: dict[str, PalmForces]) -> ArmResult:
        g = self.gains
        palms = _palms(kin)
        pos, rot, jac = _frames(kin, palms)
        line = position_task(
            "pi_p",
            pos,
            jac[:, :3],
            np.array([self.lines[p.name][0] for p in palms]),
            g.position_gain,
            g.max_speed,
            axes=np.array([self.lines[p.name][1] for p in palms]),
        )
        press = force_task(
            "pi_f",
            [forces[p.name].total for p in palms],
            [g.comply_force] * 2,
            _normal_rows(rot, jac),
            g.force_gain,
            g.max_force_speed,
        )
        imbalance = np.array([forces[p.name].tips - forces[p.name].heel for p in palms])
        turn_rows = (rot[:, None, :, 1] @ jac[:, 3:])[:, 0]  # about each palm's y axis
        turn = Task(
            "pi_r_contacts",
            imbalance,
            turn_rows,
            np.minimum(np.maximum(g.comply_rotation_gain * imbalance, -g.max_rate), g.max_rate),
        )
        in_contact = all(
            forces[p.name].heel > g.contact_threshold and forces[p.name].tips > g.contact_threshold
            for p in palms
        )
        errors = {
            "force_error": float(np.abs(press.error).max()),
            "position_error": float(np.abs(line.error).max()),
        }
        return ArmResult(subject_to(line, press, turn, damping=g.damping), in_contact, errors)


class Lift:
    """Eq. 5: pi_p({p_l, p_r}, x_goal) ◁ pi_f({p_l, p_r}, {f_l, f_r}), palm orientations held.

    The palms' midpoint goes to the goal (the box centre's goal) with the palms' separation left
    to the superior squeeze, so the box is carried by friction at a constant grasp force. The
    midpoint waits at its start until every palm squeezes with `lift_grip` of `lift_force`
    (latched): lifting on comply's lighter press lets the box slip down the palms first.
    """

    def __init__(self, gains: ArmGains) -> None:
        self.gains = gains
        self.start: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.gripped = False

    def reset(self, kin: Kinematics) -> None:
        self.start = {p.name: kin.pose(p.centre) for p in _palms(kin)}
        self.gripped = False

    def step(self, kin: Kinematics, goal: np.ndarray, forces: dict[str, PalmForces]) -> ArmResult:
        g = self.gains
        palms = _palms(kin)
        pos, rot, jac = _frames(kin, palms)
        start = np.array([self.start[p.name][0] for p in palms])
        mid0 = start.sum(axis=0) / len(start)  # np.mean's own sum and division
        self.gripped = self.gripped or all(
            forces[p.name].total >= g.lift_grip * g.lift_force for p in palms
        )
        shift = goal - mid0 if self.gripped else np.zeros(3)
        refs = [(self.start[p.name][0] + shift, self.start[p.name][1]) for p in palms]
        ptask, rtask = _pose_tasks(pos, rot, jac, refs, g, g.lift_speed)
        squeeze = force_task(
            "pi_f",
            [forces[p.name].total for p in palms],
            [g.lift_force] * 2,
            _normal_rows(rot, jac),
            g.force_gain,
            g.max_force_speed,
        )
        mid = pos.sum(axis=0) / len(pos)
        err = _row_norms((goal - mid)[None])[0]
        held = all(forces[p.name].total > g.contact_threshold for p in palms)
        errors = {"position_error": err, "force_error": float(np.abs(squeeze.error).max())}
        return ArmResult(
            subject_to(squeeze, ptask, rtask, damping=g.damping),
            held and err < g.lift_tolerance,
            errors,
        )


def box_in_base(
    position_odom: np.ndarray,
    rotation_odom: np.ndarray,
    base_xy_yaw: tuple[float, float, float],
    half_width: float,
) -> BoxPose:
    """Express a box pose held in odom in base_link, from the planar odometry pose."""
    x, y, yaw = base_xy_yaw
    c, s = math.cos(yaw), math.sin(yaw)
    r_bo = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # the transpose of odom's Rz(yaw)
    return BoxPose(
        r_bo @ (np.asarray(position_odom) - [x, y, 0.0]), r_bo @ rotation_odom, half_width
    )
