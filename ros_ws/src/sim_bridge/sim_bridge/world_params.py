"""The simulator's world parameters: one table of names, defaults, ranges and meanings.

The physics core reads its settings from a plain dict checked by `validate`; the ROS node
declares its parameters (descriptors, ranges) from the same table (`palm_common.param_spec`, the
project's one scheme) and refuses updates with the same check, so a range lives in exactly one
place.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from palm_common.corner_box import box_problem
from palm_common.param_spec import ParamSpec, Value

SCENARIOS = ("corner", "platform")


# what a description says of a parameter that takes effect at the next reset (live=False)
AT_RESET = " (applied at the next /sim/reset)"


def float_param(
    name: str,
    default: float,
    low: float,
    high: float,
    description: str,
    live: bool = True,
    **per_scenario: float,
) -> ParamSpec:
    """A float parameter; keyword arguments give per-scenario defaults."""
    return ParamSpec(
        name,
        float(default),
        description if live else description + AT_RESET,
        float(low),
        float(high),
        per_scenario={k: float(v) for k, v in per_scenario.items()},
        live=live,
    )


def int_param(
    name: str, default: int, low: int, high: int, description: str, live: bool = True
) -> ParamSpec:
    """An integer parameter."""
    return ParamSpec(
        name, int(default), description if live else description + AT_RESET, low, high, live=live
    )


WORLD_PARAMETERS: tuple[ParamSpec, ...] = (
    int_param(
        "seed",
        0,
        0,
        2**31 - 1,
        "Trial seed: start pose, obstacles, sensor noise (used at reset)",
        live=False,
    ),
    # start pose: a distance from the box, a bearing around it, a heading error towards it
    float_param(
        "start_distance",
        2.25,
        0.5,
        5.0,
        "Nominal start distance, base_link origin to box centre [m]",
        live=False,
    ),
    float_param(
        "start_distance_spread",
        0.1,
        0.0,
        1.0,
        "Half-width of the uniform start distance spread [m]",
        live=False,
    ),
    float_param(
        "start_bearing_spread",
        0.35,
        0.0,
        1.2,
        "Half-width of the start position's bearing around the box [rad]",
        live=False,
    ),
    float_param(
        "start_heading_spread",
        0.52,
        0.0,
        1.2,
        "Half-width of the start heading error from facing the box [rad]",
        live=False,
    ),
    # box and world geometry
    float_param(
        "box_size_x", 0.20, 0.05, 0.6, "Box size along world x [m]", live=False, platform=0.2032
    ),
    float_param(
        "box_size_y", 0.25, 0.05, 0.6, "Box size along world y [m]", live=False, platform=0.2032
    ),
    float_param("box_size_z", 0.30, 0.05, 0.6, "Box height [m]", live=False, platform=0.2794),
    float_param("box_mass", 0.5, 0.05, 5.0, "Box mass [kg]", live=False, platform=1.0),
    float_param(
        "wall_x",
        2.5,
        1.0,
        10.0,
        "corner: world x of the wall plane facing the robot [m]",
        live=False,
    ),
    float_param(
        "box_wall_gap",
        0.0,
        0.0,
        1.0,
        "corner: gap between the wall and the box's nearest point [m]",
        live=False,
    ),
    float_param(
        "box_tilt",
        0.0,
        -0.8,
        0.8,
        "corner: box start rotation about world y (positive leans its top to the wall) [rad]",
        live=False,
    ),
    float_param(
        "box_chock_position",
        0.0,
        0.0,
        0.9,
        "corner: > 0 puts two low static chocks under a box tilted in the corner (box_tilt > 0, "
        "box_wall_gap 0), so the box rests tilted by itself (the palm planner's start needs the "
        "box tilted; docs/simulator.md): their far top edges this fraction of the tilted bottom "
        "face's run from its foot at the wall to its near edge, their centres 2 cm inside the "
        "box's sides (chock_layout: placed from the box, whatever its size)",
        live=False,
    ),
    # corner: start from a palm plan's configuration (the box already on the palm) instead of far
    # away
    float_param(
        "start_wall_distance",
        0.0,
        0.0,
        3.0,
        "corner: > 0 starts the robot facing the wall, base_link this "
        "far from it, arm and palm at start_arm / start_palm (a palm plan's start; 0: the random "
        "start start_distance from the box)",
        live=False,
    ),
    float_param(
        "start_arm",
        0.0,
        -1.05,
        1.05,
        "corner: arm_joint at a start_wall_distance start [rad]",
        live=False,
    ),
    float_param(
        "start_palm",
        0.0,
        -1.57,
        1.57,
        "corner: palm_joint at a start_wall_distance start [rad]",
        live=False,
    ),
    float_param(
        "platform_x",
        2.5,
        1.5,
        6.0,
        "platform: world x of the platform's robot-facing edge [m]",
        live=False,
    ),
    float_param(
        "platform_height", 0.75, 0.3, 1.0, "platform: height of the platform top [m]", live=False
    ),
    float_param(
        "box_edge_offset",
        0.15,
        0.05,
        0.6,
        "platform: box centre's distance in from the platform edge [m]",
        live=False,
    ),
    int_param(
        "obstacle_count",
        3,
        2,
        4,
        "platform: number of floor obstacles between start and platform",
        live=False,
    ),
    # friction (PyBullet multiplies the two bodies' coefficients; the box has 1.0, so these are
    # pairwise)
    float_param("floor_friction", 0.5, 0.0, 2.0, "Box-floor friction coefficient", live=False),
    float_param(
        "wall_friction", 0.3, 0.0, 2.0, "corner: box-wall friction coefficient", live=False
    ),
    float_param(
        "palm_friction", 0.8, 0.0, 2.0, "Box-palm friction coefficient", live=False, platform=1.0
    ),
    float_param(
        "platform_friction",
        0.5,
        0.0,
        2.0,
        "platform: box-platform friction coefficient",
        live=False,
    ),
    # palm pads: the heel and tips sensor links are rubber pads, a compliant normal contact
    float_param(
        "palm_pad_stiffness",
        1500.0,
        50.0,
        1.0e6,
        "Normal stiffness of one palm pad (heel or tips) pressed flat on a face [N/m]",
        live=False,
    ),
    float_param(
        "palm_pad_damping",
        80.0,
        1.0,
        1.0e4,
        "Normal damping of one palm pad (heel or tips) pressed flat on a face [N s/m]",
        live=False,
    ),
    # physics solver: 30 is the lowest setting of 50/30/20/10 that keeps the wheels rolling what
    # they turn; palm forces, grasp and plans pass at 20 too (docs/simulator.md "Solver iterations")
    int_param(
        "solver_iterations",
        30,
        5,
        200,
        "PyBullet's constraint solver iterations per step "
        "(numSolverIterations: contacts, joint motors, palm pads); the step's cost grows with it, "
        'below 30 the wheels slip (docs/simulator.md "Solver iterations")',
        live=False,
    ),
    # base drive
    float_param("max_linear_speed", 0.5, 0.05, 2.0, "Base forward speed limit [m/s]"),
    float_param("max_angular_speed", 1.5, 0.1, 4.0, "Base turn rate limit [rad/s]"),
    float_param("max_linear_accel", 1.0, 0.1, 5.0, "Base forward acceleration limit [m/s^2]"),
    float_param("max_angular_accel", 3.0, 0.1, 10.0, "Base angular acceleration limit [rad/s^2]"),
    # odometry drift
    float_param(
        "odom_scale_error_left",
        0.01,
        -0.1,
        0.1,
        "Left wheel radius error seen by odometry (fraction)",
    ),
    float_param(
        "odom_scale_error_right",
        -0.005,
        -0.1,
        0.1,
        "Right wheel radius error seen by odometry (fraction)",
    ),
    float_param(
        "odom_noise",
        0.01,
        0.0,
        0.2,
        "Odometry wheel-angle noise [rad per sqrt(rad) of wheel rotation]",
    ),
    # laser
    int_param("scan_rays", 181, 3, 1081, "Laser rays per scan"),
    float_param("scan_fov", 4.712389, 0.1, 6.283185, "Laser field of view, centred ahead [rad]"),
    float_param("scan_range_min", 0.05, 0.0, 1.0, "Laser minimum range [m]"),
    float_param("scan_range_max", 10.0, 0.5, 30.0, "Laser maximum range [m]"),
    float_param("scan_noise", 0.005, 0.0, 0.5, "Laser range noise std [m]"),
    # vision
    float_param("detection_range", 6.0, 0.5, 20.0, "Camera's maximum detection distance [m]"),
    float_param("detection_fov", 2.4, 0.1, 6.283185, "Camera's horizontal field of view [rad]"),
    float_param(
        "detection_noise_base", 0.005, 0.0, 0.5, "Detection position noise std at zero distance [m]"
    ),
    float_param(
        "detection_noise_per_metre",
        0.02,
        0.0,
        0.5,
        "Growth of the position noise std with distance [m/m]",
    ),
    float_param(
        "detection_angle_noise_base",
        0.01,
        0.0,
        1.0,
        "Detection orientation noise std at zero distance [rad]",
    ),
    float_param(
        "detection_angle_noise_per_metre",
        0.02,
        0.0,
        1.0,
        "Growth of the orientation noise std with distance [rad/m]",
    ),
    # contact sensors
    float_param("wrench_noise", 0.05, 0.0, 5.0, "Palm force noise std per axis [N]"),
)


def defaults(scenario: str, specs: tuple[ParamSpec, ...] = WORLD_PARAMETERS) -> dict[str, Value]:
    """The default values of `specs` for a scenario."""
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario '{scenario}' (one of {', '.join(SCENARIOS)})")
    return {spec.name: spec.default_for(scenario) for spec in specs}


SPECS = {spec.name: spec for spec in WORLD_PARAMETERS}


def validate(values: dict[str, Value], scenario: str) -> str | None:
    """Reason a complete set of a scenario's world parameters is invalid, or None."""
    for name, value in values.items():
        spec = SPECS.get(name)
        if spec is None:
            return f"unknown parameter '{name}'"
        reason = spec.check(value)
        if reason:
            return reason
    if values["scan_range_min"] >= values["scan_range_max"]:
        return "scan_range_min must be below scan_range_max"
    if scenario == "corner" and values["box_chock_position"] > 0.0:
        problem = chock_problem(values)
        if problem:
            return problem
    if scenario == "platform" and values["box_edge_offset"] < values["box_size_x"] / 2 + 0.01:
        return "box_edge_offset must leave the whole box on the platform (>= box_size_x / 2 + 0.01)"
    return None


CHOCK_LENGTH = 0.02  # m, along the heading (towards the robot from its far top edge)
CHOCK_WIDTH = 0.025  # m, across
CHOCK_INSET = 0.02  # m, each chock's centre inside the box's side
CHOCK_UNDER_EDGE = 0.005  # m, the chock's near end at least this far inside the box's near edge


@dataclass(frozen=True)
class ChockLayout:
    """Where the corner box's two chocks go, from the box (`chock_layout`)."""

    distance: float  # m, the chocks' far top edges from the wall
    height: float  # m, 1 mm under the tilted box's bottom face there
    offset: float  # m, each chock centre's lateral distance from the box's centre line
    com_distance: float  # m, the box's centre of mass from the wall (the chocks must be beyond)
    edge_distance: float  # m, the box's raised near bottom edge from the wall


def chock_layout(values: dict[str, Value]) -> ChockLayout:
    """The chocks for the box of `values` (box_size_x/y/z, box_tilt, box_chock_position): the box
    leans on the wall with its foot box_size_z sin(tilt) from it and its bottom face rising from
    there at the tilt; the chocks hold that face at `box_chock_position` of its run, beyond the
    centre of mass, so the box rests tilted by itself whatever its size."""
    tilt, depth, height = values["box_tilt"], values["box_size_x"], values["box_size_z"]
    foot, run = height * math.sin(tilt), depth * math.cos(tilt)
    distance = foot + values["box_chock_position"] * run
    return ChockLayout(
        distance=distance,
        height=max((distance - foot) * math.tan(tilt) - 0.001, 0.001),
        offset=values["box_size_y"] / 2 - CHOCK_INSET,
        com_distance=(foot + run) / 2,
        edge_distance=foot + run,
    )


def chock_problem(values: dict[str, Value]) -> str:
    """Why the chocked corner box of `values` cannot be built or picked up ('' if it can): the box
    tilted in the corner, the chocks beyond its centre of mass and under it, and the box inside
    the corner pickup's supported range (palm_common.corner_box)."""
    if not (values["box_tilt"] > 0.0 and values["box_wall_gap"] == 0.0):
        return (
            "box_chock_position needs the box tilted in the corner (box_tilt > 0, box_wall_gap 0)"
        )
    problem = box_problem(values)
    if problem:
        return problem
    chocks = chock_layout(values)
    if chocks.distance <= chocks.com_distance + 0.005:
        return (
            f"box_chock_position {values['box_chock_position']:g} puts the chocks "
            f"{chocks.distance:.3f} m from the wall, not beyond the box's centre of mass "
            f"({chocks.com_distance:.3f} m): the box would fall back flat"
        )
    if chocks.distance + CHOCK_LENGTH > chocks.edge_distance - CHOCK_UNDER_EDGE:
        return (
            f"box_chock_position {values['box_chock_position']:g} puts the chocks' near ends "
            f"{chocks.distance + CHOCK_LENGTH:.3f} m from the wall, past the box's near edge "
            f"({chocks.edge_distance:.3f} m)"
        )
    return ""
