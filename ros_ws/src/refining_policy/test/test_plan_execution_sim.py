"""Corner robot over DDS with the simulator: /plan_pickup, then execute_plan keeps palm contact.

The simulator starts at the reference plan's start (sim parameters `start_wall_distance`,
`start_arm`, `start_palm`, `box_tilt`: the box tilted on the palm); the planner plans from the
measured odometry and joints; the test plays the policy (mode `execute_plan`) and judges by the
palm wrenches (every segment) and the ground-truth box (on the palm alone at the end).
"""

import os
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from palm_common.process import NodeProcess, isolated_environment, wait_until
from palm_planner.configuration import Solver, Task
from palm_planner.open_loop import sim_parameters
from palm_planner.planner import REFERENCE_START
from refining_policy.plan_execution import PlanGains, segments_from

sys.path.insert(0, str(Path(__file__).parent))  # the shared harness beside this file
from sim_harness import LATCHED, running  # noqa: E402

pytestmark = pytest.mark.ros
TASK = Task()
BOX_DEPTH = 0.16  # across the palm (the plane model does not need it)


def planned_start_parameters(task: Task = TASK, start=REFERENCE_START) -> dict:
    """Simulator parameters that place robot and box at a plan's start (the box on the palm)."""
    state = Solver(task).solve(start)
    assert state is not None, "the reference start must hold the box"
    return {**sim_parameters(task, BOX_DEPTH, state), "real_time_factor": 2.0}


def box_clearances(probe, wall_x: float = 2.5) -> tuple[float, float]:
    """Ground truth: lowest box corner above the floor, nearest corner's distance from the wall."""
    pos, rot = probe.truth["box"]
    half = 0.5 * np.array([TASK.width, BOX_DEPTH, TASK.height])
    corners = (
        pos
        + (np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half)
        @ rot.T
    )
    return float(corners[:, 2].min()), float(wall_x - corners[:, 0].max())


def plan_pickup(node, timeout: float = 90.0) -> Trigger.Response:
    """Call /plan_pickup, again while the planner has not yet received the robot's state, and
    again when an answer does not come (a response DDS dropped before the client's reader had
    matched: fastdds_streams.xml)."""
    client = node.create_client(Trigger, "/plan_pickup")
    assert client.wait_for_service(timeout_sec=30.0), "no /plan_pickup"
    answer = None

    def answered() -> bool:
        nonlocal answer
        future = client.call_async(Trigger.Request())
        if not wait_until(future.done, 30.0):
            return False
        answer = future.result()
        return answer.success or not answer.message.startswith("no state received")

    assert wait_until(answered, timeout, period=0.5), "/plan_pickup did not answer"
    return answer


@pytest.fixture(scope="module")
def probe(tmp_path_factory):
    log_dir = tmp_path_factory.mktemp("corner_plan")
    domain = int(os.environ["ROS_DOMAIN_ID"])
    planner = NodeProcess(
        "palm_planner",
        "palm_planner",
        env=isolated_environment(domain),
        log_path=log_dir / "planner.log",
        parameters={"use_sim_time": True, "wall_along_heading": REFERENCE_START.distance},
    )
    with running("corner", planned_start_parameters(), {}, domain, log_dir, ("palm",)) as p:
        try:
            planner.start()
            yield p
        finally:
            planner.stop()


def test_executing_the_plan_keeps_palm_contact_and_leaves_the_box_on_the_palm(probe):
    total = lambda: probe.forces.get("palm/heel", 0.0) + probe.forces.get("palm/tips", 0.0)  # noqa: E731
    # The placed box settles onto the palm: the palm carries part of its weight.
    assert wait_until(lambda: total() > 1.0 and "box" in probe.truth, 30.0), probe.forces
    answer = plan_pickup(probe)
    assert answer.success, answer.message
    assert "PUSH" in answer.message and "TILT-UP" in answer.message, answer.message

    plans: list = []
    probe.create_subscription(JointTrajectory, "/palm_planner/plan", plans.append, LATCHED)
    assert wait_until(lambda: plans, 10.0), "no /palm_planner/plan"
    plan = segments_from(
        list(plans[-1].joint_names), [list(pt.positions) for pt in plans[-1].points]
    )

    samples: list[tuple[int, float, float]] = []  # (segment, progress, palm normal force)
    lock = threading.Lock()

    def record(_key: str, _force: float) -> None:
        v = probe.values()
        if (
            v.get("mode") == "execute_plan"
            and v.get("converged") == "false"
            and "plan_segment" in v
        ):
            with lock:
                samples.append((int(v["plan_segment"]), float(v["plan_segment_progress"]), total()))

    probe.on_wrench = record
    try:
        probe.send_mode("execute_plan")
        assert wait_until(lambda: probe.mode_status("execute_plan", True), 120.0), probe.values()
    finally:
        probe.on_wrench = None
        probe.send_mode("hold")
    segments = len(plan)
    with lock:
        seen = sorted({s for s, _, _ in samples})
        mid = {k: [f for s, pr, f in samples if s == k and 0.0 < pr < 1.0] for k in range(segments)}
    assert seen == list(range(segments)), f"segments seen {seen} of {segments}"
    gains = PlanGains()
    for k, forces in mid.items():
        span = abs(plan[k].end[plan[k].coordinate] - plan[k].start[plan[k].coordinate])
        if span < (gains.distance_tolerance if plan[k].coordinate == 0 else gains.joint_tolerance):
            continue  # done on its first cycle (e.g. PUSH 0.2 cm): it has no middle
        assert forces, f"no samples inside segment {k} ({plan[k].action})"
        assert min(forces) > 0.5, f"palm contact lost in segment {k}: min {min(forces):.2f} N"
    # Held: the box rests on the palm alone, clear of floor and wall (ground truth catches up).
    on_palm = lambda: min(box_clearances(probe)) > 0.005 and total() > 0.8 * TASK.weight  # noqa: E731
    wait_until(on_palm, 20.0)
    floor, wall = box_clearances(probe)
    assert floor > 0.005 and wall > 0.005, (
        f"box {floor * 1000:.0f} mm above floor, {wall * 1000:.0f} mm off wall"
    )
    assert total() > 0.8 * TASK.weight, f"palm carries {total():.2f} N of {TASK.weight:.2f} N"
