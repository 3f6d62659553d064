"""The policy's parameters as data (its table of `ParamSpec`s) and the configuration the core runs
on, checked as a whole: a set of values that breaks the refining table or the approach
geometry is refused with the reason, so the node can refuse the parameter update that caused it."""

from __future__ import annotations

import math
from dataclasses import dataclass

from palm_common.corner_box import box_problem
from palm_common.param_spec import ParamSpec
from refining_policy.approach_object import ApproachParams
from refining_policy.estimator import EstimatorParams
from refining_policy.nurbs_path import PathParams
from refining_policy.occupancy import GridSpec
from refining_policy.state_table import TABLES, RefiningTable, Thresholds

SCENARIO_TEXT = "which refining table to run: platform or corner"
AWAIT_ARRIVAL_TEXT = (
    "a state needing a stopped base is entered only once the controller has also "
    "reported the turn-drive-turn goal reached (a base stopped by a stalled "
    "controller is not at its goal)"
)
# timeout_<state>: default (s sim), each in TIMEOUT_RANGE
TIMEOUTS = {
    "approach_region": 120.0,
    "approach_object": 90.0,
    "reach": 30.0,
    "guarded_move": 30.0,
    "comply": 20.0,
    "lift": 30.0,
    "plan_pickup": 30.0,
    "execute_plan": 120.0,
}
TIMEOUT_RANGE = (1.0, 3600.0)
# The node's parameter table (palm_common.param_spec); make_config checks the whole.
PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("scenario", "platform", SCENARIO_TEXT, choices=tuple(sorted(TABLES)), read_only=True),
    ParamSpec("rate", 10.0, "policy cycle and replanning rate (Hz, sim time)", 1.0, 50.0),
    ParamSpec(
        "region_radius",
        2.5,
        "Table III: approach_region runs farther than this from the object (m)",
        0.5,
        10.0,
    ),
    ParamSpec(
        "reach_radius", 0.7, "Table III: reach needs the base nearer than this (m)", 0.2, 3.0
    ),
    ParamSpec(
        "palm_radius",
        0.075,
        "Table III: guarded move needs each palm nearer than this to the centre "
        "of the box side face it grasps (m)",
        0.02,
        1.0,
    ),
    ParamSpec(
        "pose_tolerance",
        0.08,
        "base position error to the approach pose that counts as arrived (m)",
        0.005,
        0.5,
    ),
    ParamSpec(
        "heading_tolerance",
        0.1,
        "base heading error to the approach pose that counts as arrived (rad)",
        0.005,
        1.0,
    ),
    ParamSpec("lift_height", 0.10, "success: palms raised this much during lift (m)", 0.01, 0.5),
    ParamSpec(
        "hysteresis",
        0.5,
        "a state already entered is left only when a threshold is exceeded by "
        "this fraction (noise at a boundary is not a re-entry)",
        0.0,
        2.0,
    ),
    ParamSpec(
        "lift_margin",
        0.02,
        "lift target above lift_height, so the goal is reached inside it (m)",
        0.0,
        0.2,
    ),
    ParamSpec(
        "standoff", 0.6, "Table II: final base distance in front of the object (m)", 0.2, 2.0
    ),
    ParamSpec(
        "stopped_speed",
        0.02,
        "base speed (m/s, turning counted at robot_half_width) below which "
        "the base counts as stopped at the approach pose",
        0.001,
        0.5,
    ),
    ParamSpec(
        "stopped_time",
        0.5,
        "the base speed is the largest odometry speed over this window, so a "
        "turn reversing through zero is not a stop (s, sim)",
        0.0,
        10.0,
    ),
    ParamSpec(
        "stopped_max_gap",
        0.25,
        "odometry stamps further apart than this inside the stopped_time "
        "window (the policy stalled) leave the stop unseen: a state needing a stopped "
        "base is not entered on it (s, sim)",
        0.02,
        10.0,
    ),
    ParamSpec(
        "via_distance", 1.5, "Table II: first via point distance from the object (m)", 0.3, 5.0
    ),
    ParamSpec("far_radius", 1.8, "Table II: state 1 farther than this (m)", 0.4, 6.0),
    ParamSpec(
        "corridor_half_width",
        0.12,
        "Table II state 3: lateral half-width of the front corridor (m)",
        0.01,
        1.0,
    ),
    ParamSpec(
        "front_angle",
        math.pi,
        "object's front face normal in its own frame (rad)",
        -math.pi,
        math.pi,
    ),
    ParamSpec("grid_size", 10.0, "occupancy grid side, centred on the robot (m)", 1.0, 40.0),
    ParamSpec("grid_resolution", 0.05, "occupancy grid cell (m)", 0.01, 0.5),
    ParamSpec("robot_half_width", 0.35, "obstacles are grown by this (m)", 0.05, 1.5),
    ParamSpec("min_turn_radius", 0.4, "NURBS path minimum turning radius (m)", 0.05, 5.0),
    ParamSpec("box_size_x", 0.2032, "box size along its x (m)", 0.02, 1.0),
    ParamSpec("box_size_y", 0.2032, "box size along its y (m)", 0.02, 1.0),
    ParamSpec("box_size_z", 0.2794, "box height (m)", 0.02, 1.0),
    ParamSpec(
        "contact_threshold", 1.0, "normal force above which a sensor is in contact (N)", 0.05, 50.0
    ),
    ParamSpec(
        "contact_release", 0.5, "normal force below which a contact is released (N)", 0.0, 50.0
    ),
    ParamSpec(
        "contact_release_time",
        0.3,
        "a contact is released only after its force stayed below "
        "contact_release this long, so a dip of a few samples is not a loss (s, sim)",
        0.0,
        5.0,
    ),
    ParamSpec(
        "drift_per_metre", 0.02, "odometry drift std per metre travelled (m/sqrt(m))", 0.0, 1.0
    ),
    ParamSpec("touch_sigma", 0.005, "touch measurement std along a face normal (m)", 0.0005, 0.1),
    ParamSpec(
        "sensor_timeout",
        2.0,
        "a needed sensor stream silent this long ends the trial (s, sim)",
        0.05,
        30.0,
    ),
    ParamSpec(
        "detection_timeout",
        10.0,
        "no detection this long while navigating ends the trial "
        "(the box leaves the camera's view while the base turns) (s, sim)",
        0.1,
        120.0,
    ),
    ParamSpec(
        "controller_timeout",
        3.0,
        "/controller/status silent this long ends the trial (s, sim)",
        0.05,
        30.0,
    ),
    ParamSpec(
        "clock_timeout", 5.0, "sim time frozen this long (wall s) ends the trial", 0.5, 120.0
    ),
    ParamSpec(
        "controller_error_timeout",
        1.0,
        "a controller error status (a refused command the "
        "policy sends again, a refused plan, a failed controller) still "
        "reported this long ends the trial; stale-input errors get "
        "sensor_timeout (s, sim)",
        0.1,
        30.0,
    ),
    ParamSpec(
        "max_time_jump",
        30.0,
        "sim time advancing this much more than the simulator can in "
        "the wall time between two cycles (MAX_REAL_TIME_FACTOR) is a jump: it ends "
        "the trial, as sim time going back does (s, sim). Generous: under load the "
        "executor runs queued timer events before the /clock behind them, so the "
        "node's clock lags and then catches up by seconds (4.8 s seen at load 16)",
        0.1,
        600.0,
    ),
    ParamSpec(
        "odom_jump",
        0.1,
        "odometry moving this much more between two samples than the base "
        "can drive is a reset or a teleport: it ends the trial (m, turns counted at "
        "robot_half_width)",
        0.01,
        5.0,
    ),
    ParamSpec("plan_timeout", 30.0, "wall seconds to wait for /plan_pickup", 0.5, 600.0),
    *(
        ParamSpec(
            f"timeout_{state}", seconds, f"time limit of state {state} (s, sim)", *TIMEOUT_RANGE
        )
        for state, seconds in TIMEOUTS.items()
    ),
    ParamSpec("await_arrival", False, AWAIT_ARRIVAL_TEXT),
    ParamSpec("max_path_iterations", 40, "NURBS greedy repair iterations per cycle", 1, 500),
)


def defaults(scenario: str = "platform") -> dict:
    """Every parameter at its default, for tests and tools that run the core without a node."""
    return {**{spec.name: spec.default for spec in PARAMETERS}, "scenario": scenario}


@dataclass(frozen=True)
class Config:
    """Every parameter value by name (`cfg["standoff"]`) and the objects built from them."""

    values: dict
    table: RefiningTable
    approach: ApproachParams
    grid: GridSpec
    path: PathParams
    estimator: EstimatorParams

    def __getitem__(self, name: str):
        return self.values[name]


def make_config(values: dict) -> Config:
    """The configuration from a full set of parameter values; ValueError naming every problem."""
    v = dict(values)
    if v["scenario"] not in TABLES:
        raise ValueError(f"scenario must be one of {sorted(TABLES)}, got '{v['scenario']}'")
    table = TABLES[v["scenario"]](
        Thresholds(
            region_radius=v["region_radius"],
            reach_radius=v["reach_radius"],
            palm_radius=v["palm_radius"],
            pose_tolerance=v["pose_tolerance"],
            heading_tolerance=v["heading_tolerance"],
            lift_height=v["lift_height"],
            standoff=v["standoff"],
            stopped_speed=v["stopped_speed"],
        )
    ).check()
    approach = ApproachParams(
        far_radius=v["far_radius"],
        via_distance=v["via_distance"],
        standoff=v["standoff"],
        corridor_half_width=v["corridor_half_width"],
        front_angle=v["front_angle"],
    )
    problems = approach.problems()
    if v["contact_release"] > v["contact_threshold"]:
        problems.append("contact_release must not exceed contact_threshold")
    if v["grid_resolution"] * 4 > v["grid_size"]:
        problems.append("grid_resolution too coarse for grid_size")
    if v["scenario"] == "corner":  # the box the corner touch and estimate are made for
        box = box_problem({n: v[n] for n in ("box_size_x", "box_size_y", "box_size_z")})
        problems += [box] if box else []
    if problems:
        raise ValueError("; ".join(problems))
    return Config(
        v,
        table,
        approach,
        GridSpec(v["grid_size"], v["grid_resolution"]),
        PathParams(min_turn_radius=v["min_turn_radius"], max_iterations=v["max_path_iterations"]),
        EstimatorParams(drift_per_metre=v["drift_per_metre"], touch_sigma=v["touch_sigma"]),
    )
