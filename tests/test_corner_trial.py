"""Full corner trial over DDS (sim_bridge + controller + palm_planner + refining_policy as
processes).

From the usual random start about 2.25 m from the box: approach_region (NURBS path),
approach_object (turn-drive-turns), guarded_move (the palm's face under the raised near edge of
the box, which rests tilted in the corner on the simulator's chocks: docs/planner.md "Reaching
the start physically"), plan_pickup (the wall measured by the laser, the plan from odometry and
encoders), execute_plan. Ground truth judges that the box ends on the palm alone; the palm's
touch must stay above the policy's contact release throughout the plan (a dip below it was the
guarded_move re-entry of seeds 11 and 13 in runs/final/corner, docs/policy.md "Corner trials"),
and the box estimate refined by the touch must be within 1.5 cm of the box (the platform's face
model, applied to the corner touch before session 4, put it 2.4-4.3 cm off).
"""

from __future__ import annotations

import sys
from collections import deque
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, WrenchStamped
from nav_msgs.msg import Odometry
from scipy.spatial.transform import Rotation

from palm_bringup.analysis import from_frame, to_frame
from palm_bringup.graph import scenario_parameters, start_graph
from palm_common.process import wait_until
from sim_bridge.world_params import chock_layout

sys.path.insert(0, str(Path(__file__).parent))  # the system-test helpers beside this file
from test_policy_trials import STREAM, Probe  # noqa: E402
from palm_common.angles import yaw_of

pytestmark = pytest.mark.ros
CORNER_STATES = [
    "approach_region",
    "approach_object",
    "guarded_move",
    "plan_pickup",
    "execute_plan",
]


def box_corners(world: dict, position, quaternion) -> np.ndarray:
    half = 0.5 * np.array([world["box_size_x"], world["box_size_y"], world["box_size_z"]])
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return np.asarray(position) + (signs * half) @ Rotation.from_quat(quaternion).as_matrix().T


def test_corner_trial_from_far_away_ends_with_the_box_on_the_palm(tmp_path):
    world = scenario_parameters("corner", "sim_bridge")
    weight = world["box_mass"] * 9.81
    chock_top = chock_layout(world).height + 0.001  # the box's bottom face above the chocks
    policy = scenario_parameters("corner", "refining_policy")
    with start_graph("corner", tmp_path, {"sim": {"seed": 3}}):
        probe = Probe()
        box, palm, plan_touch = [], {}, []

        def on_wrench(part: str, msg: WrenchStamped) -> None:
            palm[part] = -msg.wrench.force.z
            if len(palm) == 2 and probe.states[-1:] == ["execute_plan"]:
                plan_touch.append(sum(palm.values()))  # the palm's normal force while the plan runs

        odom, base, touched = deque(maxlen=1), deque(maxlen=1), []

        def planar(pose) -> np.ndarray:
            q = pose.orientation
            return np.array([pose.position.x, pose.position.y, yaw_of(q.x, q.y, q.z, q.w)])

        def on_estimate(msg: PoseWithCovarianceStamped) -> None:
            """The estimate's error in the true box frame (as the analysis measures it) while the
            planner plans: the box stands still and the touch has been fused."""
            if probe.states[-1:] == ["plan_pickup"] and odom and base and box:
                in_base = to_frame(
                    planar(odom[-1].pose.pose),
                    np.array([msg.pose.pose.position.x, msg.pose.pose.position.y]),
                )
                in_world = from_frame(planar(base[-1].pose), in_base)
                touched.append(to_frame(planar(box[-1].pose), in_world))

        probe.node.create_subscription(PoseStamped, "/sim/ground_truth/box", box.append, STREAM)
        probe.node.create_subscription(
            PoseStamped, "/sim/ground_truth/base", lambda m: base.append(m), STREAM
        )
        probe.node.create_subscription(Odometry, "/odom", lambda m: odom.append(m), STREAM)
        probe.node.create_subscription(
            PoseWithCovarianceStamped, "/object/estimate", on_estimate, STREAM
        )
        for part in ("heel", "tips"):
            probe.node.create_subscription(
                WrenchStamped, f"/palm/{part}/wrench", lambda m, k=part: on_wrench(k, m), STREAM
            )
        try:
            probe.start_trial()
            result = probe.wait_result(600.0)
            assert result["success"], result
            assert result["visited"] == CORNER_STATES, result["visited"]
            assert result["in_table_order"] and not result["violations"], result
            assert plan_touch and min(plan_touch) > policy["contact_release"], (
                len(plan_touch),
                min(plan_touch, default=None),
            )
            assert touched and np.linalg.norm(touched[-1]) < 0.015, touched[-1:]

            def on_palm_alone() -> bool:
                """Ground truth (evaluation only): clear of floor, chocks and wall; the palm
                carries it."""
                p, q = box[-1].pose.position, box[-1].pose.orientation
                corners = box_corners(world, (p.x, p.y, p.z), (q.x, q.y, q.z, q.w))
                return (
                    corners[:, 2].min() > chock_top + 0.005
                    and world["wall_x"] - corners[:, 0].max() > 0.005
                    and sum(palm.values()) > 0.8 * weight
                )

            assert wait_until(lambda: box and on_palm_alone(), 20.0), (box[-1:], palm)
        finally:
            probe.close()
