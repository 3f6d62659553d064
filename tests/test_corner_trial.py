"""Corner trial over DDS (sim_bridge + controller + palm_planner + refining_policy as processes).

What runs: the fine stages of the corner refining sequence from the palm plan's start (the
simulator's `start_wall_distance` option puts robot and box there: the box tilted, held by the
palm). The policy measures the wall with the laser, gives it to the planner, calls /plan_pickup
and has the controller execute the plan; ground truth judges that the box ends on the palm alone.
Not yet: the coarse stages from 2.25 m, because no physical procedure reaches that start from a
box standing flat in the corner (docs/planner.md, "Reaching the start physically").
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, WrenchStamped
from scipy.spatial.transform import Rotation

from palm_bringup.process import wait_until
from palm_planner.configuration import Solver, Task
from palm_planner.open_loop import sim_parameters
from palm_planner.planner import REFERENCE_START

sys.path.insert(0, str(Path(__file__).parent))  # the system-test helpers beside this file
from test_policy_trials import STREAM, Probe, running_graph  # noqa: E402

pytestmark = pytest.mark.ros
TASK = Task()
BOX_DEPTH = 0.16
WALL_X = 2.5


def box_corners(position, quaternion) -> np.ndarray:
    half = 0.5 * np.array([TASK.width, BOX_DEPTH, TASK.height])
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return np.asarray(position) + (signs * half) @ Rotation.from_quat(quaternion).as_matrix().T


def test_policy_plans_and_executes_the_pickup_from_the_plan_start(tmp_path):
    state = Solver(TASK).solve(REFERENCE_START)
    sim = {**sim_parameters(TASK, BOX_DEPTH, state), "real_time_factor": 2.0}
    # the base stands where the approach would stop it: the box centre this far ahead
    standoff = REFERENCE_START.distance - float(state.com[0])
    with running_graph("corner", tmp_path, sim=sim, policy={"standoff": round(standoff, 3)}, planner=True):
        probe = Probe()
        box, palm = [], {}
        probe.node.create_subscription(PoseStamped, "/sim/ground_truth/box", box.append, STREAM)
        for part in ("heel", "tips"):
            probe.node.create_subscription(WrenchStamped, f"/palm/{part}/wrench",
                                           lambda m, k=part: palm.__setitem__(k, -m.wrench.force.z), STREAM)
        try:
            probe.start_trial()
            result = probe.wait_result(180.0)
            assert result["success"], result
            assert result["visited"] == ["plan_pickup", "execute_plan"], result["visited"]
            assert result["in_table_order"] and not result["violations"], result

            def on_palm_alone() -> bool:
                """Ground truth (evaluation only): clear of floor and wall; the palm carries the box."""
                p, q = box[-1].pose.position, box[-1].pose.orientation
                corners = box_corners((p.x, p.y, p.z), (q.x, q.y, q.z, q.w))
                return (corners[:, 2].min() > 0.005 and WALL_X - corners[:, 0].max() > 0.005
                        and sum(palm.values()) > 0.8 * TASK.weight)

            assert wait_until(lambda: box and on_palm_alone(), 20.0), (box[-1:], palm)
        finally:
            probe.close()
