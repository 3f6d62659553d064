"""The paper's composite controllers for the two-palm robot (eqs. 2-5), built on the control basis.

Each controller is a small object: `reset` when its mode starts (it may remember where the palms
were), `step` once per control cycle with the current kinematics and palm forces, returning joint
velocities, whether it has converged, and its task errors for the status.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from refining_policy.control_basis import (
    Task, force_task, orientation_task, position_task, rotation_error, subject_to)
from refining_policy.kinematics import Kinematics, Palm

SQUEEZE_PALMS = ("left_palm", "right_palm")


@dataclass(frozen=True)
class ArmGains:
    """Gains and limits shared by the arm controllers (set from ROS parameters)."""

    position_gain: float = 1.5          # 1/s
    max_speed: float = 0.10             # m/s per control point
    orientation_gain: float = 1.5       # 1/s
    max_rate: float = 0.5               # rad/s
    force_gain: float = 0.002           # m/s per N (admittance through ~3 kN/m palm pads)
    max_force_speed: float = 0.03       # m/s
    comply_rotation_gain: float = 0.02  # rad/s per N of heel/tips imbalance
    damping: float = 0.01               # damped least squares
    contact_threshold: float = 1.0      # N
    guarded_force: float = 3.0          # N, pi_f reference while in contact: a flat palm's heel and
                                        # tips then carry 1.5 N each, clearly above contact_threshold
    guarded_speed: float = 0.01         # m/s, approach speed of the guarded move
    guarded_overshoot: float = 0.03     # m, pi_p goal inside the box face
    comply_force: float = 8.0           # N per palm
    lift_force: float = 25.0            # N per palm, inward squeeze
    lift_speed: float = 0.03            # m/s, palms' rise (friction creeps at higher speeds in the sim)
    lift_grip: float = 0.9              # fraction of lift_force every palm reaches before rising
    lift_tolerance: float = 0.01        # m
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
    axes = []
    for col in (0, 1):
        v = box.rotation[:, col].copy()
        v[2] = 0.0
        axes.append(v / max(np.linalg.norm(v), 1e-9))
    a = max(axes, key=lambda v: abs(v[1]))
    a = a if a[1] >= 0 else -a
    f = np.array([a[1], -a[0], 0.0])  # a x z
    return a, f if f[0] >= 0 else -f


def palm_references(box: BoxPose, offset: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Reference (position, rotation) per palm: face centre `offset` outside the box side face.

    The palm's +z (pushing direction) points into the box, +x (heel to tips) away from the robot.
    """
    a, f = squeeze_frame(box)
    refs = {}
    for name, side in (("left_palm", 1.0), ("right_palm", -1.0)):
        z = -side * a
        rot = np.column_stack([f, [z[1] * f[2] - z[2] * f[1], z[2] * f[0] - z[0] * f[2],
                                   z[0] * f[1] - z[1] * f[0]], z])  # y = z x f
        refs[name] = (box.position + side * a * (box.half_width + offset), rot)
    return refs


def _palms(kin: Kinematics) -> list[Palm]:
    palms = {p.name: p for p in kin.palms}
    missing = [n for n in SQUEEZE_PALMS if n not in palms]
    if missing:
        raise ValueError(f"robot has no {', '.join(missing)} (needs heel and tips links)")
    return [palms[n] for n in SQUEEZE_PALMS]


def _normal_rows(kin: Kinematics, palms: list[Palm]) -> tuple[np.ndarray, np.ndarray]:
    """Per palm: its outward normal (+z) and the Jacobian row of its centre along that normal."""
    normals, rows = [], []
    for p in palms:
        _, rot = kin.pose(p.centre)
        normals.append(rot[:, 2])
        rows.append(rot[:, 2] @ kin.jacobian(p.centre)[:3])
    return np.array(normals), np.array(rows)


def _pose_task(kin: Kinematics, palms: list[Palm], refs, gains: ArmGains,
               max_speed: float) -> tuple[Task, Task]:
    pos = [kin.pose(p.centre) for p in palms]
    jac = [kin.jacobian(p.centre) for p in palms]
    ptask = position_task("pi_p", np.array([x for x, _ in pos]), np.array([j[:3] for j in jac]),
                          np.array([r[0] for r in refs]), gains.position_gain, max_speed)
    rtask = orientation_task("pi_r", np.array([r for _, r in pos]), np.array([j[3:] for j in jac]),
                             np.array([r[1] for r in refs]), gains.orientation_gain, gains.max_rate)
    return ptask, rtask


def _pose_errors(kin: Kinematics, palms: list[Palm], refs) -> dict:
    pos = [kin.pose(p.centre) for p in palms]
    return {"position_error": max(float(np.linalg.norm(r[0] - x)) for (x, _), r in zip(pos, refs)),
            "orientation_error": max(float(np.linalg.norm(rotation_error(rot, r[1])))
                                     for (_, rot), r in zip(pos, refs))}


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
        ptask, rtask = _pose_task(kin, palms, refs, self.gains, self.gains.max_speed)
        errors = _pose_errors(kin, palms, refs)
        converged = (errors["position_error"] < self.gains.reach_position_tolerance
                     and errors["orientation_error"] < self.gains.reach_angle_tolerance)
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
        pos = [kin.pose(p.centre) for p in palms]
        jac = [kin.jacobian(p.centre) for p in palms]
        free = [i for i, p in enumerate(palms) if p.name not in self.touched]
        ptask = position_task("pi_p", np.array([pos[i][0] for i in free]).reshape(-1, 3),
                              np.array([jac[i][:3] for i in free]).reshape(-1, 3, kin.dof),
                              np.array([refs[i][0] for i in free]).reshape(-1, 3),
                              g.position_gain, g.guarded_speed)
        touched = [p for p in palms if p.name in self.touched]
        _, rows = _normal_rows(kin, touched) if touched else (None, np.zeros((0, kin.dof)))
        ftask = force_task("pi_f", [forces[p.name].total for p in touched],
                           [g.guarded_force] * len(touched), rows, g.force_gain, g.max_force_speed)
        rtask = orientation_task("pi_r", np.array([r for _, r in pos]), np.array([j[3:] for j in jac]),
                                 np.array([r[1] for r in refs]), g.orientation_gain, g.max_rate)
        errors = {"force_error": max((abs(g.guarded_force - forces[p.name].total) for p in touched),
                                     default=0.0)}
        converged = len(self.touched) == len(palms) and all(
            forces[p.name].total > g.contact_threshold for p in palms)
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
        pos = [kin.pose(p.centre) for p in palms]
        jac = [kin.jacobian(p.centre) for p in palms]
        line = position_task("pi_p", np.array([x for x, _ in pos]), np.array([j[:3] for j in jac]),
                             np.array([self.lines[p.name][0] for p in palms]), g.position_gain,
                             g.max_speed, axes=np.array([self.lines[p.name][1] for p in palms]))
        _, rows = _normal_rows(kin, palms)
        press = force_task("pi_f", [forces[p.name].total for p in palms], [g.comply_force] * 2,
                           rows, g.force_gain, g.max_force_speed)
        imbalance = np.array([forces[p.name].tips - forces[p.name].heel for p in palms])
        turn_rows = np.array([rot[:, 1] @ j[3:] for (_, rot), j in zip(pos, jac)])
        turn = Task("pi_r_contacts", imbalance, turn_rows,
                    np.clip(g.comply_rotation_gain * imbalance, -g.max_rate, g.max_rate))
        in_contact = all(forces[p.name].heel > g.contact_threshold
                         and forces[p.name].tips > g.contact_threshold for p in palms)
        errors = {"force_error": float(np.max(np.abs(press.error))),
                  "position_error": float(np.max(np.abs(line.error)))}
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
        mid0 = np.mean([self.start[p.name][0] for p in palms], axis=0)
        self.gripped = self.gripped or all(forces[p.name].total >= g.lift_grip * g.lift_force for p in palms)
        shift = goal - mid0 if self.gripped else np.zeros(3)
        refs = [(self.start[p.name][0] + shift, self.start[p.name][1]) for p in palms]
        ptask, rtask = _pose_task(kin, palms, refs, g, g.lift_speed)
        _, rows = _normal_rows(kin, palms)
        squeeze = force_task("pi_f", [forces[p.name].total for p in palms], [g.lift_force] * 2,
                             rows, g.force_gain, g.max_force_speed)
        mid = np.mean([kin.pose(p.centre)[0] for p in palms], axis=0)
        err = float(np.linalg.norm(goal - mid))
        held = all(forces[p.name].total > g.contact_threshold for p in palms)
        errors = {"position_error": err, "force_error": float(np.max(np.abs(squeeze.error)))}
        return ArmResult(subject_to(squeeze, ptask, rtask, damping=g.damping),
                         held and err < g.lift_tolerance, errors)


def box_in_base(position_odom: np.ndarray, rotation_odom: np.ndarray, base_xy_yaw: tuple[float, float, float],
                half_width: float) -> BoxPose:
    """Express a box pose held in odom in base_link, from the planar odometry pose."""
    x, y, yaw = base_xy_yaw
    c, s = np.cos(yaw), np.sin(yaw)
    r_ob = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return BoxPose(r_ob.T @ (np.asarray(position_odom) - [x, y, 0.0]), r_ob.T @ rotation_odom, half_width)

