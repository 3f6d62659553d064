"""Corner guarded move over DDS with the simulator, then /plan_pickup from the contact it makes.

The simulator's corner world as configured (palm_bringup/config/corner.yaml: the box tilted 15 deg
in the corner on its chocks); the robot starts facing the wall 0.85 m from it, arm and palm at home.
The test plays the policy: mode guarded_move with the box's near bottom edge as the target, then
asks the planner for a plan from the measured configuration.
"""

import math
import os
import sys
import threading
from pathlib import Path

import pytest
import yaml

from palm_common.process import NodeProcess, isolated_environment, wait_until
from refining_policy.corner_stages import CornerGuardGains

sys.path.insert(0, str(Path(__file__).parent))  # the shared harness beside this file
from sim_harness import running  # noqa: E402
from test_plan_execution_sim import plan_pickup  # noqa: E402

pytestmark = [
    pytest.mark.ros,
    pytest.mark.slow,
]  # 60-90 s; the full corner trial covers it in the fast suite
CONFIG = (
    Path(__file__).resolve().parents[2] / "palm_bringup" / "config" / "corner.yaml"
)  # the task spec
START = 0.85  # m, base_link from the wall


def corner_world() -> dict:
    """The simulator's corner parameters from the scenario file (the world the trials use)."""
    config = yaml.safe_load(CONFIG.read_text())
    return {**config["/**"]["ros__parameters"], **config["sim_bridge"]["ros__parameters"]}


def box_tilt(probe) -> float:
    """Ground truth: the box's rotation about world y (rad)."""
    rot = probe.truth["box"][1]
    return math.atan2(rot[0, 2], rot[2, 2])


def test_guarded_move_touches_the_raised_edge_without_pushing_and_the_planner_plans_from_there(
    tmp_path,
):
    world = {**corner_world(), "real_time_factor": 2.0, "start_wall_distance": START}
    h, w, tilt = world["box_size_z"], world["box_size_x"], world["box_tilt"]
    edge = h * math.sin(tilt) + w * math.cos(tilt)  # near bottom edge from the wall
    domain = int(os.environ["ROS_DOMAIN_ID"])
    planner = NodeProcess(
        "palm_planner",
        "palm_planner",
        env=isolated_environment(domain),
        log_path=tmp_path / "planner.log",
        parameters={"use_sim_time": True, "wall_along_heading": START},
    )
    with running("corner", world, {}, domain, tmp_path, ("palm",)) as probe:
        try:
            planner.start()
            assert wait_until(lambda: "box" in probe.truth, 30.0)
            tilt_before = box_tilt(probe)
            assert abs(tilt_before - tilt) < math.radians(1.5), math.degrees(
                tilt_before
            )  # on its chocks
            peak = [0.0]
            lock = threading.Lock()

            def record(_key: str, _force: float) -> None:
                with lock:
                    peak[0] = max(
                        peak[0],
                        probe.forces.get("palm/heel", 0.0) + probe.forces.get("palm/tips", 0.0),
                    )

            probe.on_wrench = record
            probe.send_target(
                "odom", (START - edge, 0.0, 0.0)
            )  # odom starts at the start, facing +x
            probe.send_mode("guarded_move")
            assert wait_until(lambda: probe.mode_status("guarded_move", True), 120.0), (
                probe.values()
            )
            probe.send_mode("hold")
            probe.on_wrench = None
            gains = CornerGuardGains()
            assert peak[0] < gains.force_reference + 1.5, f"peak palm force {peak[0]:.2f} N"
            assert abs(box_tilt(probe) - tilt_before) < math.radians(1.0), (
                "the guarded move moved the box"
            )
            answer = plan_pickup(probe)
            assert answer.success, answer.message
            assert "TILT-UP" in answer.message, answer.message
        finally:
            probe.on_wrench = None
            planner.stop()
