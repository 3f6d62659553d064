"""The corner pickup's box comes from the task spec everywhere, inside a supported range.

A box outside palm_common.corner_box's ranges is refused by every node's core (the simulator's
chocked world, the policy's configuration) and by the planner node at start, with the same one
line naming the quantity, the range and why. A box other than the reference one, taller than the
laser plane, is placed, touched, estimated and planned from its task spec alone, in the physics
core: the chocks hold it at its 15 deg lean, the laser's wall is the wall (not the box's near
face, which gave the planner an invalid start), the touch gives the box's tilt and centre, and
the planner plans a pickup that ends with it on the palm (the trials execute such plans:
docs/planner.md "Box sizes").
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from palm_bringup.graph import scenario_file
from palm_common.corner_box import SUPPORTED, box_problem
from palm_planner.configuration import RobotConfig, Task
from palm_planner.open_loop import lift_until_touch
from palm_planner.planner import plan_pickup, start_holding
from refining_policy.controller_node import PARAMETERS as CONTROLLER_PARAMETERS
from refining_policy.controller_node import settings_from
from refining_policy.corner_stages import box_from_touch, wall_x_in_odom
from refining_policy.kinematics import Kinematics
from refining_policy.policy.config import defaults, make_config
from sim_bridge import world_params
from sim_bridge.worlds import CornerWorld

sys.path.insert(0, str(Path(__file__).parent))  # the system-test helpers beside this file
from test_by_hand import ros2_run  # noqa: E402

URDF = Path(__file__).resolve().parents[1] / "ros_ws/src/sim_bridge/urdf/corner_robot.urdf"
CONFIG = yaml.safe_load(scenario_file("corner").read_text())
TASK = CONFIG["/**"]["ros__parameters"]
#: a box inside the range but not the reference one: 3 cm wider, 2 cm taller and heavier; leaning,
#: its top is 0.18 m high, above the laser plane (0.17 m), so it hides the wall straight ahead
OTHER_BOX = {"box_size_x": 0.19, "box_size_z": 0.14, "box_mass": 0.7}
OUTSIDE = [
    ("box_size_x", 0.14),
    ("box_size_x", 0.25),
    ("box_size_y", 0.25),
    ("box_size_z", 0.08),
    ("box_size_z", 0.18),
    ("box_mass", 0.1),
    ("box_mass", 1.5),
    ("box_tilt", 0.5),
]


def sim_values(**changes: float) -> dict:
    """The simulator's world parameters for the corner task spec, with `changes`."""
    spec = {**CONFIG["/**"]["ros__parameters"], **CONFIG["sim_bridge"]["ros__parameters"]}
    values = world_params.defaults("corner")
    values.update({k: v for k, v in spec.items() if k in world_params.SPECS})
    return {**values, **changes}


def policy_values(**changes: float) -> dict:
    spec = {**CONFIG["/**"]["ros__parameters"], **CONFIG["refining_policy"]["ros__parameters"]}
    values = defaults("corner")
    return {**values, **{k: v for k, v in spec.items() if k in values}, **changes}


def test_the_task_spec_box_is_inside_the_supported_range():
    assert box_problem(TASK) == ""
    assert world_params.validate(sim_values(), "corner") is None
    make_config(policy_values())  # no ValueError


@pytest.mark.parametrize("name,value", OUTSIDE)
def test_a_box_outside_the_range_is_refused_with_the_reason(name, value):
    low, high, unit, why = SUPPORTED[name]
    reason = box_problem({name: value})
    assert reason.startswith(f"{name} {value:g} {unit} is outside the corner pickup's supported")
    assert f"{low:g}-{high:g} {unit}" in reason and why in reason and "\n" not in reason
    # the simulator's chocked corner world (its start and /sim/reset check) ...
    assert world_params.validate(sim_values(**{name: value}), "corner") == reason
    # ... but not a free-standing box, which is no pickup task (the physics tests' boxes)
    assert (
        world_params.validate(sim_values(box_chock_position=0.0, **{name: value}), "corner") is None
    )
    # the policy's configuration, for the box quantities it reads
    if name in ("box_size_x", "box_size_y", "box_size_z"):
        with pytest.raises(ValueError, match="supported range") as refused:
            make_config(policy_values(**{name: value}))
        assert reason in str(refused.value)
        make_config({**policy_values(**{name: value}), "scenario": "platform"})  # corner only


def test_chocks_are_placed_from_the_box():
    """The reference box's chocks where they were written before (0.13 m, 0.15 m across), and a
    wider, taller box's beyond its centre of mass, under its bottom face, inside its sides."""
    reference = world_params.chock_layout(sim_values())
    assert reference.distance == pytest.approx(0.13, abs=0.001)
    assert reference.offset == pytest.approx(0.15) and reference.height == pytest.approx(
        0.0255, abs=0.0005
    )
    for box in ({"box_size_x": 0.20, "box_size_z": 0.14}, {"box_size_x": 0.16, "box_size_z": 0.10}):
        chocks = world_params.chock_layout(sim_values(box_size_y=0.32, **box))
        assert chocks.com_distance < chocks.distance < chocks.edge_distance - 0.02
        assert chocks.offset + world_params.CHOCK_WIDTH / 2 < 0.16
        assert chocks.offset - world_params.CHOCK_WIDTH / 2 > 0.10 + 0.02  # palm half width


def test_the_plans_palm_force_is_the_spec_boxs_weight():
    """At the plan's end the palm carries the box alone: the controller keeps its weight, from
    the task spec's box_mass (a fixed 5 N pushed light boxes into the wall and let heavy ones
    down on it), unless plan_force sets one."""
    values = {spec.name: spec.default for spec in CONTROLLER_PARAMETERS}
    spec = {
        **CONFIG["/**"]["ros__parameters"],
        **CONFIG.get("controller", {}).get("ros__parameters", {}),
    }
    values.update({k: v for k, v in spec.items() if k in values})
    assert settings_from(values).plan.force_reference == pytest.approx(TASK["box_mass"] * 9.81)
    heavy = settings_from({**values, "box_mass": 0.8}).plan.force_reference
    assert heavy == pytest.approx(7.848)
    assert settings_from({**values, "plan_force": 5.0}).plan.force_reference == 5.0


@pytest.mark.ros
def test_the_planner_node_refuses_a_box_outside_the_range_at_start():
    out = ros2_run("palm_planner", "palm_planner", "-p", "box_size_x:=0.25")
    assert out.returncode == 2, out.stdout + out.stderr
    assert out.stderr.strip().splitlines()[-1] == "palm_planner: " + box_problem(
        {"box_size_x": 0.25}
    )


def test_another_box_is_touched_estimated_and_planned_from_its_task_spec():
    world = CornerWorld(sim_values(start_wall_distance=1.0, **OTHER_BOX))
    task = Task(
        OTHER_BOX["box_size_x"],
        OTHER_BOX["box_size_z"],
        OTHER_BOX["box_mass"],
        TASK["wall_friction"],
        TASK["floor_friction"],
        TASK["palm_friction"],
    )
    kin = Kinematics(URDF.read_text())
    try:
        world.step(240)
        tilt = 2 * math.asin(world.box_pose()[1][1])
        assert math.degrees(tilt) == pytest.approx(14.4, abs=0.5)  # on its chocks
        assert world.box_contacts()["chock"] > 0.5
        holding = start_holding(task, tilt, math.radians(-25.0), 0.04)
        world.set_robot_pose(TASK["wall_x"] - holding.distance, 0.0, 0.0)
        world.set_arm(holding.arm - math.radians(4.0), holding.palm)
        world.step(120)
        assert lift_until_touch(world) > 1.0
        # what the policy measures: the wall from the laser, the palm from the encoders
        names, positions = world.joint_states()[:2]
        kin.update(kin.positions_from(list(names), list(positions)))
        (x, y, _), _ = world.robot.base_pose()
        fov, rays = world.params["scan_fov"], world.params["scan_rays"]
        laser = float(kin.pose("laser_link")[0][0])
        wall = wall_x_in_odom(world.scan(), -fov / 2, fov / (rays - 1), 10.0, laser, (x, y, 0.0))
        assert wall == pytest.approx(TASK["wall_x"], abs=0.005)
        centre, rotation = kin.pose(kin.palms[0].centre)
        box = box_from_touch(
            centre + np.array([x, y, 0.0]),
            rotation[:, 2],
            wall,
            0.0,
            OTHER_BOX["box_size_x"],
            OTHER_BOX["box_size_z"],
        )
        assert box is not None
        assert math.degrees(box.tilt) == pytest.approx(math.degrees(tilt), abs=1.5)
        assert box.centre_along == pytest.approx(world.box_pose()[0][0], abs=0.01)
        joints = dict(zip(names, positions))
        plan = plan_pickup(task, RobotConfig(wall - x, joints["arm_joint"], joints["palm_joint"]))
        assert plan.success, plan.reason
        # the plan ends with the box on the palm alone, off the wall, in the planner's model
        assert plan.steps[-1].box[:, 0].min() > 0.005
    finally:
        world.close()
