"""What the policy knows of the robot and the box, from every input taken so far.

Odometry feeds the pose history (detections and scans are placed with the pose at their stamps),
the motion window (the stopped-base predicate) and the estimator's drift; /tf (with /tf_static)
places the palms; the palm sensors feed one `ContactSwitch` each, by their stamps;
/controller/status feeds the arrival watch and the controller's error, if it reports one. Inputs
are taken at the policy's cycle, so "seen" means taken at that cycle's sim time. Odometry that
jumps further than the base can drive (a /sim/reset zeroes it, a teleport moves it) is reported
in `jump`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.spatial.transform import Rotation

from refining_policy.approach_object import ArrivalWatch, facing_frame, front_pose
from refining_policy.base_control import MotionWindow
from refining_policy.controllers import box_in_base, palm_references, squeeze_frame
from refining_policy.estimator import EstimatorParams, ObjectEstimator, PoseHistory
from refining_policy.frames import FrameTree
from refining_policy.kinematics import Kinematics
from refining_policy.occupancy import Scan
from refining_policy.policy.config import Config
from refining_policy.policy.data import Inputs, OdomSample, ScanSample, TfSample
from refining_policy.state_table import ContactSwitch, Predicate, Situation
from palm_common.angles import wrap

#: the controller modes that drive the base to a pose or along a path
BASE_MODES = ("turn_drive_turn", "follow_path")
Pose = tuple[float, float, float]
PalmPose = tuple[str, np.ndarray, np.ndarray]  # name, centre, face normal
#: m/s (turning counted at the half width): faster than either base drives (0.5 m/s, the
#: controller's and the simulator's limit), for odometry samples a stall of this process spaced out
MAX_BASE_SPEED = 1.0
SENSOR_STREAMS = ("odom", "tf", "wrench", "scan", "detection")  # the simulator's, stamped
BASE_FRAME, ODOM_FRAME = "base_link", "odom"  # REP 105 (docs/conventions.md, "Frames")


def palm_face_distance(
    palms_base: dict[str, np.ndarray],
    centre_odom: np.ndarray,
    yaw: float,
    half_xy: tuple[float, float],
    robot: Pose,
) -> float:
    """Table III's palm distance: the largest distance of a palm centre from the centre of the box
    side face it grasps (base_link), small only when the palms are beside the box, not merely
    near it. Faces as the controller assigns them (controllers.palm_references)."""
    box = box_in_base(centre_odom, Rotation.from_euler("z", yaw).as_matrix(), robot, 0.0)
    a, _ = squeeze_frame(box)
    half = abs(a @ box.rotation[:, 0]) * half_xy[0] + abs(a @ box.rotation[:, 1]) * half_xy[1]
    faces = palm_references(dataclasses.replace(box, half_width=float(half)), 0.0)
    gaps = [
        float(np.linalg.norm(p - faces[name][0])) for name, p in palms_base.items() if name in faces
    ]
    return max(gaps, default=math.inf)


class World:
    """The robot (odometry, palm poses, palm contacts, laser, controller status) and the box
    estimate."""

    def __init__(self, estimator: EstimatorParams) -> None:
        self.kin: Kinematics | None = None
        self.estimator = ObjectEstimator(estimator)
        self.history = (
            PoseHistory()
        )  # by odometry stamp: detections and scans use the pose they were taken at
        self.motion = MotionWindow()  # odometry speeds by stamp, for the stopped-base predicate
        self.arrival = (
            ArrivalWatch()
        )  # the controller's report that the turn-drive-turn goal is reached
        self.switches: dict[str, ContactSwitch] = {}
        self.contacts: dict[str, bool] = {}
        self.robot: Pose | None = None
        self.frames = FrameTree()  # /tf_static and the newest /tf
        self._palms_base: list[PalmPose] = []  # at the stamp of the /tf that placed them
        self._palms_odom: list[PalmPose] = []  # the same instant's
        self.unplaced = ""  # why the last /tf taken placed no palms ('' when it did)
        self.scan: ScanSample | None = None
        self.status: dict[str, str] = {}
        self.seen: dict[str, float] = {}  # stream -> sim time of the cycle that last took from it
        self.fault: tuple[str, str] | None = (
            None  # (fault, reason) when the latest status is an error
        )
        self.fault_since = (
            math.inf
        )  # cycle time that error (or the first of a run of them) was taken
        self.faults: list[
            tuple[str, str]
        ] = []  # every error status of this cycle, also one that ended in it
        self.last_odom: OdomSample | None = None
        self.jump = ""  # why this cycle's odometry is discontinuous ('' when it is not)
        self.jump_from: OdomSample | None = None  # the sample before that discontinuity

    def set_robot(self, urdf: str) -> None:
        """Palms and the laser from the URDF; raises on a URDF that cannot be used."""
        self.kin = Kinematics(urdf)

    def set_static(self, sample: TfSample) -> None:
        """/tf_static: the fixed joints (each palm's face on its wrist among them)."""
        self.frames.update(sample.transforms)

    @property
    def sensors(self) -> list[str]:
        """The palm sensors ("<palm>/heel", "<palm>/tips") the URDF has."""
        return [
            f"{p.name}/{part}"
            for p in (self.kin.palms if self.kin else [])
            for part in ("heel", "tips")
        ]

    def new_trial(self, estimator: EstimatorParams) -> None:
        """A trial starts from nothing known of the box and no arrival reported."""
        self.estimator = ObjectEstimator(estimator)
        self.arrival = ArrivalWatch()

    def restart_time(self) -> None:
        """Sim time went back (a new simulator): what was seen at later times is forgotten, so no
        stream counts as recent and no pose is looked up by a stamp of the old clock."""
        self.history, self.motion = PoseHistory(), MotionWindow()
        self.seen, self.last_odom = {}, None

    def take(self, t: float, inputs: Inputs, cfg: Config) -> None:
        """Fold one cycle's inputs in: odometry first, so the history covers the stamps of the
        detections and the scan taken with it."""
        self.jump = ""
        for o in inputs.odom:
            self.jump = self.jump or self._odom_jump(o, cfg)
            pose = (o.x, o.y, o.yaw)
            self.motion.add(o.stamp, max(abs(o.v), abs(o.w) * cfg["robot_half_width"]))
            if self.robot is not None:
                d = math.hypot(pose[0] - self.robot[0], pose[1] - self.robot[1])
                self.estimator.predict_motion(d, abs(wrap(pose[2] - self.robot[2])))
            self.robot = pose
            self.history.add(o.stamp, pose)
            self.seen["odom"] = o.stamp
        if inputs.tf is not None:
            self.frames.update(inputs.tf.transforms)
            self._place_palms(inputs.tf.stamp)
        for w in inputs.wrenches:
            switch = self.switches.setdefault(w.sensor, ContactSwitch())
            self.contacts[w.sensor] = switch.update(
                w.force,
                w.stamp,
                cfg["contact_threshold"],
                cfg["contact_release"],
                cfg["contact_release_time"],
            )
            self.seen["wrench"] = max(w.stamp, self.seen.get("wrench", -math.inf))
        if inputs.scan is not None:
            self.scan, self.seen["scan"] = inputs.scan, inputs.scan.stamp
        for d in inputs.detections:
            self.seen["detection"] = d.stamp
            if self.robot is not None:
                self.estimator.update_vision(d.pose, d.cov, self.history.at(d.stamp))
        self.faults = []
        for values in inputs.status:
            self.status, self.seen["controller"] = values, t
            self.arrival.report(
                t, values.get("mode", ""), values.get("converged") == "true", cfg["stopped_time"]
            )
            fault = (values.get("fault", "input"), values["reason"]) if "reason" in values else None
            if fault is not None and fault not in self.faults:
                self.faults.append(fault)
            if fault is not None and self.fault is None:
                self.fault_since = t
            self.fault = fault

    def _place_palms(self, stamp: float) -> None:
        """Each palm's centre and face normal in base_link and in odom from the frames, both of
        one instant (odom -> base_link in /tf is /odom's pose at its stamp); /tf counts as seen
        only once it places every palm (a trial needs them from its first cycle)."""
        if self.kin is None:
            return
        try:
            in_base = []
            for palm in self.kin.palms:
                p, r = self.frames.pose(BASE_FRAME, palm.centre)
                in_base.append((palm.name, p, r[:, 2]))
            p_base, r_base = self.frames.pose(ODOM_FRAME, BASE_FRAME)
        except LookupError as exc:
            self.unplaced = str(exc)
            return
        self._palms_base, self.unplaced, self.seen["tf"] = in_base, "", stamp
        self._palms_odom = [(name, r_base @ p + p_base, r_base @ n) for name, p, n in in_base]

    def _odom_jump(self, o: OdomSample, cfg: Config) -> str:
        """Why odometry sample `o` cannot follow the previous one ('' if it can)."""
        last, self.last_odom = self.last_odom, o
        if last is None:
            return ""
        dt = o.stamp - last.stamp
        if dt < 0.0:
            return f"odometry stamp went back {-dt:.2f} s"
        moved = (
            math.hypot(o.x - last.x, o.y - last.y)
            + abs(wrap(o.yaw - last.yaw)) * cfg["robot_half_width"]
        )
        if moved > cfg["odom_jump"] + MAX_BASE_SPEED * dt:
            self.jump_from = last
            return (
                f"odometry jumped {moved:.2f} m in {dt:.2f} s, from ({last.x:.2f}, {last.y:.2f}) "
                f"to ({o.x:.2f}, {o.y:.2f}): the robot was reset or moved"
            )
        return ""

    def missing(self, names: tuple[str, ...], t: float, timeout: float) -> list[str]:
        """The streams among `names` not taken within `timeout` before t."""
        return [n for n in names if t - self.seen.get(n, -math.inf) > timeout]

    def why(self, name: str) -> str:
        """Why stream `name` taken is not usable, in brackets ('' when nothing is known)."""
        return f" ({self.unplaced})" if name == "tf" and self.unplaced else ""

    def stale(
        self, needs: tuple[str, ...], state: str, t: float, since: float, cfg: Config
    ) -> tuple[str, str] | None:
        """(failure name, reason) when the controller or a stream the state needs has gone quiet;
        a stream first needed now (scan, wrench) is timed from `since`, the trial's start."""
        if t - self.seen.get("controller", -math.inf) > cfg["controller_timeout"]:
            return (
                "controller_lost",
                f"no /controller/status for {t - self.seen.get('controller', -math.inf):.1f} s",
            )
        # A sensor stream is silent when the simulator's other streams moved on without it: its
        # age is taken against the newest stamp taken from any of them, not against this node's
        # clock, which lags and then catches up by seconds when this process falls behind (two
        # queued cycles run back to back, with nothing taken in between).
        now = self.newest_sensor_stamp(t)
        for name in needs:
            age = now - self.seen.get(name, since)
            if age > cfg["detection_timeout" if name == "detection" else "sensor_timeout"]:
                return (
                    "sensor_lost",
                    f"no {name} data for {age:.1f} s in state '{state}'{self.why(name)}",
                )
        return None

    def newest_sensor_stamp(self, t: float) -> float:
        """The newest stamp taken from any of the simulator's streams (`t` before any)."""
        return max((self.seen[n] for n in SENSOR_STREAMS if n in self.seen), default=t)

    # -- what the inputs say ------------------------------------------------------------------
    def object(self) -> Pose:
        """The box estimate's (x, y, yaw) in odom."""
        m = self.estimator.mean
        return float(m[0]), float(m[1]), float(m[3])

    @property
    def controller_mode(self) -> str:
        """The mode the controller last reported running ('' before any status)."""
        return self.status.get("mode", "")

    def palms_base(self) -> list[PalmPose]:
        """(name, centre, face normal) of each palm in base_link, from the newest /tf."""
        return self._palms_base

    def palms_odom(self) -> list[PalmPose]:
        """(name, centre, face normal) of each palm in odom, from the newest /tf."""
        return self._palms_odom

    def touching(self) -> list[PalmPose]:
        """The palms (odom) whose heel or tips is in contact."""
        return [
            palm
            for palm in self.palms_odom()
            if self.contacts.get(f"{palm[0]}/heel") or self.contacts.get(f"{palm[0]}/tips")
        ]

    def scan_in_robot_frame(self) -> Scan:
        """The latest scan with the laser where it was when the scan was taken, in the robot's frame
        now: under load a scan arrives a few tenths of a second late, and placed at the current pose
        while the base turned it rotated the obstacles in the grid by tens of degrees."""
        scan, kin, robot = self.scan, self.kin, self.robot
        sx, sy, syaw = 0.0, 0.0, 0.0
        if scan.frame_id and kin.model.existFrame(scan.frame_id):
            p, r = kin.pose(scan.frame_id)
            sx, sy, syaw = float(p[0]), float(p[1]), math.atan2(r[1, 0], r[0, 0])
        c, s = math.cos(robot[2]), math.sin(robot[2])
        then = self.history.at(scan.stamp) or robot
        dx, dy, dyaw = then[0] - robot[0], then[1] - robot[1], wrap(then[2] - robot[2])
        bx, by = c * dx + s * dy, -s * dx + c * dy
        cd, sd = math.cos(dyaw), math.sin(dyaw)
        return Scan(
            scan.ranges,
            scan.angle_min,
            scan.angle_increment,
            scan.range_min,
            scan.range_max,
            bx + cd * sx - sd * sy,
            by + sd * sx + cd * sy,
            dyaw + syaw,
        )

    def base_speed(self, cfg: Config, domain: tuple[Predicate, ...]) -> float:
        """Largest odometry speed over the last `stopped_time`, turning counted at the half width
        (m/s); a window the policy did not fully observe, or (`await_arrival`) a turn-drive-turn not
        reported at its goal, counts as moving until the current state's `domain` already needs a
        stopped base (MotionWindow, ArrivalWatch)."""
        entered = any(p.variable == "base_speed" for p in domain)
        if not entered and cfg["await_arrival"] and not self.arrival.arrived:
            return math.inf  # still being driven to its goal
        return self.motion.speed(cfg["stopped_time"], cfg["stopped_max_gap"], entered)

    def plan_progress(self, plan_ready: bool) -> float:
        """Fraction of the palm plan the controller reports executed (0 before it runs it)."""
        values = self.status
        if not plan_ready or values.get("mode") != "execute_plan":
            return 0.0
        if values.get("converged") == "true":
            return 1.0
        try:
            n = max(int(values["plan_segments"]), 1)
            return (int(values["plan_segment"]) + float(values["plan_segment_progress"])) / n
        except (KeyError, ValueError):
            return 0.0

    def situation(
        self,
        cfg: Config,
        domain: tuple[Predicate, ...],
        lift_start_z: float | None,
        plan_ready: bool,
    ) -> Situation:
        """Table III's variables now; `domain` is the current state's condition (empty before the
        first state)."""
        robot, obj = self.robot, self.object()
        front = front_pose(facing_frame(obj, cfg.approach), cfg["standoff"])
        palms_base, palms = self.palms_base(), self.palms_odom()
        d_palms = palm_face_distance(
            {n: p for n, p, _ in palms_base},
            self.estimator.mean[:3],
            obj[2],
            (cfg["box_size_x"] / 2, cfg["box_size_y"] / 2),
            robot,
        )
        names = [n for n, _, _ in palms]
        heel = all(self.contacts.get(f"{n}/heel", False) for n in names)
        tips = all(self.contacts.get(f"{n}/tips", False) for n in names)
        touching = all(
            self.contacts.get(f"{n}/heel", False) or self.contacts.get(f"{n}/tips", False)
            for n in names
        )
        lift = (
            0.0
            if lift_start_z is None
            else float(np.mean([p[2] for _, p, _ in palms])) - lift_start_z
        )
        return Situation(
            d_base=math.hypot(robot[0] - obj[0], robot[1] - obj[1]),
            pose_error=math.hypot(robot[0] - front[0], robot[1] - front[1]),
            heading_error=abs(wrap(robot[2] - front[2])),
            base_speed=self.base_speed(cfg, domain),
            d_palms=d_palms,
            c_palms=touching and bool(names),
            c_heel=heel and bool(names),
            c_tips=tips and bool(names),
            lift_height=lift,
            plan_ready=plan_ready,
            plan_progress=self.plan_progress(plan_ready),
        )
