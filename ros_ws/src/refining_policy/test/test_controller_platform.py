"""Platform robot over DDS with the simulator: reach, guarded move, comply, lift (in order).

The robot starts 0.75 m from the box, facing it; targets come from ground truth (the test plays
the policy), and ground truth judges the outcome.
"""

import os
import sys
from pathlib import Path

import numpy as np
import pytest

from palm_common.process import wait_until
from refining_policy.controllers_loop import LoopSettings

sys.path.insert(0, str(Path(__file__).parent))  # the shared harness beside this file
from sim_harness import running  # noqa: E402

pytestmark = pytest.mark.ros
SIM = {
    "start_distance": 0.75,
    "start_distance_spread": 0.0,
    "start_bearing_spread": 0.0,
    "start_heading_spread": 0.0,
    "real_time_factor": 2.0,
}
PALMS = ("left_palm", "right_palm")
ARM = LoopSettings().arm
GUARDED_FORCE = ARM.guarded_force
THRESHOLD = ARM.contact_threshold
STANDOFF = LoopSettings().reach_standoff


@pytest.fixture(scope="module")
def probe(tmp_path_factory):
    log_dir = tmp_path_factory.mktemp("platform")
    with running("platform", SIM, {}, int(os.environ["ROS_DOMAIN_ID"]), log_dir, PALMS) as p:
        wait_until(lambda: "box" in p.truth and "left_palm" in p.truth, 10.0)
        yield p


def box_target(probe):
    return probe.in_base("box")


def angle_between(r1, r2):
    return np.degrees(np.arccos(np.clip((np.trace(r1.T @ r2) - 1) / 2, -1, 1)))


def test_reach_within_1cm_3deg(probe):
    pos, rot = box_target(probe)
    probe.send_target("base_link", pos, rot)
    probe.send_mode("reach")
    assert wait_until(lambda: probe.mode_status("reach", True), 60.0), probe.values()
    wait_until(lambda: False, 1.0)  # let ground truth (50 Hz) catch up with the converged arms
    pb, _ = probe.in_base("box")
    for name, side in (("left_palm", 1.0), ("right_palm", -1.0)):
        p, r = probe.in_base(name)
        ref = pb + side * np.array([0.0, 0.1016 + STANDOFF, 0.0])
        assert np.linalg.norm(p - ref) < 0.01, (name, p, ref)
        ref_rot = np.column_stack([[1, 0, 0], [0, 0, 1] if side > 0 else [0, 0, -1], [0, -side, 0]])
        assert angle_between(r, ref_rot) < 3.0


@pytest.mark.slow
def test_guarded_move_stops_at_contact_with_bounded_force(probe):
    latest, peak = {}, dict.fromkeys(PALMS, 0.0)

    def record(key: str, force: float) -> None:  # the palm's normal force = heel + tips
        latest[key] = force
        palm = key.split("/")[0]
        peak[palm] = max(
            peak[palm], latest.get(f"{palm}/heel", 0.0) + latest.get(f"{palm}/tips", 0.0)
        )

    probe.on_wrench = record
    probe.send_mode("guarded_move")
    assert wait_until(lambda: probe.mode_status("guarded_move", True), 60.0), probe.values()
    wait_until(lambda: False, 2.0)  # it must stay put, not push in
    probe.on_wrench = None
    assert max(peak.values()) <= 2 * GUARDED_FORCE, peak
    for palm in PALMS:
        assert probe.forces[f"{palm}/heel"] + probe.forces[f"{palm}/tips"] > THRESHOLD, (
            palm,
            probe.forces,
        )


@pytest.mark.slow
def test_comply_heel_and_tips_in_contact(probe):
    probe.send_mode("comply")
    assert wait_until(lambda: probe.mode_status("comply", True), 60.0), probe.values()
    wait_until(lambda: False, 1.0)
    for palm in PALMS:
        for sensor in ("heel", "tips"):
            assert probe.forces[f"{palm}/{sensor}"] > THRESHOLD, probe.forces


@pytest.mark.slow
def test_lift_10cm_without_slip_and_hold_5s(probe):
    box0, _ = probe.in_base("box")
    rel0 = {palm: probe.in_base(palm)[0] - box0 for palm in PALMS}
    probe.send_target("base_link", box0 + [0.0, 0.0, 0.12])
    probe.send_mode("lift")
    assert wait_until(lambda: probe.mode_status("lift", True), 60.0), probe.values()
    start = probe.truth["box"][0][2]
    hold_ok = wait_until(lambda: False, 5.0 / SIM["real_time_factor"] * 1.2)  # >= 5 s of sim time
    assert not hold_ok
    box1, _ = probe.in_base("box")
    assert box1[2] - box0[2] >= 0.10, (box0, box1)
    assert abs(probe.truth["box"][0][2] - start) < 0.01
    for palm in PALMS:
        # Slip is motion along the face (base x and z); along the squeeze axis (y) the palm only
        # sinks further into its pad as the squeeze grows from comply's force to lift's.
        moved = (probe.in_base(palm)[0] - box1) - rel0[palm]
        assert np.linalg.norm(moved[[0, 2]]) < 0.01, (palm, moved)
