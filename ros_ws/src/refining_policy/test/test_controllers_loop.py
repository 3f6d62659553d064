"""The controller's cycle (no DDS): mode dispatch and the safety rules of docs/controller.md."""

import json
from pathlib import Path

import numpy as np
import pytest

from refining_policy.controllers_loop import ERROR, OK, ControlLoop, LoopSettings

URDF = Path(__file__).resolve().parents[2] / "sim_bridge" / "urdf" / "platform_robot.urdf"
CORNER_URDF = URDF.with_name("corner_robot.urdf")
DT = 0.01


@pytest.fixture
def loop():
    lp = ControlLoop(LoopSettings())
    lp.set_robot(URDF.read_text())
    return lp


def feed(lp, t, q=None, wrench=-3.0):
    q = np.full(lp.kin.dof, 0.1) if q is None else q
    lp.on_joint_state(lp.kin.joint_names, list(q), t)
    lp.on_odom(0.0, 0.0, 0.0, t)
    for palm in lp.kin.palms:
        for sensor in ("heel", "tips"):
            lp.on_wrench(palm.name, sensor, wrench, t)


def assert_holding(out, q):
    assert out.level == ERROR and out.v == 0.0 and out.w == 0.0
    assert np.allclose(out.joint_positions, q)


def test_no_description_is_an_error():
    out = ControlLoop(LoopSettings()).step(0.0, DT)
    assert out.level == ERROR and "robot_description" in out.message and out.joint_names == []


def test_unknown_mode_stops_and_says_why_until_a_known_mode(loop):
    feed(loop, 0.0)
    loop.set_mode("turn_drive_turn")
    loop.set_target("odom", (2.0, 1.0, 0.0), (0, 0, 0, 1))
    assert loop.step(0.0, DT).v != 0.0 or loop.step(0.01, DT).w != 0.0
    loop.set_mode("dance")
    out = loop.step(0.02, DT)
    assert_holding(out, np.full(loop.kin.dof, 0.1))
    assert "unknown mode 'dance'" in out.message
    loop.set_mode("hold")
    assert loop.step(0.03, DT).level == OK


def test_a_teleport_restarts_the_hold_from_where_the_joints_are(loop):
    """After a /sim/reset the joints jump to the start pose: holding the pose of the mode's
    entry (the lifted box of the last trial) would drive the arms back to it."""
    lifted = np.full(loop.kin.dof, 0.6)
    feed(loop, 0.0, lifted)
    loop.set_mode("hold")
    assert np.allclose(loop.step(0.0, DT).joint_positions, lifted)
    start = np.full(loop.kin.dof, 0.1)
    feed(loop, 0.01, start)
    out = loop.step(0.01, DT)
    assert out.level == OK and np.allclose(out.joint_positions, start)


def test_a_teleport_ends_a_running_arm_controller_in_hold(loop):
    """After a platform trial's success the controller is still in lift: after a reset it must
    not lift on from the new pose toward the old trial's target."""
    lifted = np.full(loop.kin.dof, 0.6)
    feed(loop, 0.0, lifted)
    loop.set_mode("lift")
    loop.set_target("odom", (0.6, 0.0, 1.1), (0, 0, 0, 1))
    loop.step(0.0, DT)
    start = np.full(loop.kin.dof, 0.1)
    for i in range(1, 20):
        feed(loop, i * DT, start)
        out = loop.step(i * DT, DT)
        assert np.allclose(out.joint_positions, start) and out.v == out.w == 0.0
    assert loop.mode == "hold" and out.values["mode"] == "hold"


def test_driven_joints_are_no_teleport(loop):
    """A joint at twice its speed limit over a stall of the stream keeps the held pose."""
    feed(loop, 0.0)
    loop.set_mode("hold")
    loop.step(0.0, DT)
    feed(loop, 0.5, np.full(loop.kin.dof, 0.1 + 2.5 * 0.5))  # 2.5 rad/s for 0.5 s
    assert np.allclose(loop.step(0.5, DT).joint_positions, 0.1)


@pytest.mark.parametrize(
    "frame,position,quat,reason",
    [
        ("map", (1, 0, 1), (0, 0, 0, 1), "frame 'map'"),
        ("odom", (float("nan"), 0, 1), (0, 0, 0, 1), "NaN"),
        ("base_link", (1, 0, 1), (0, 0, 0, 0), "zero quaternion"),
    ],
)
def test_bad_target_refused(loop, frame, position, quat, reason):
    feed(loop, 0.0)
    loop.set_mode("reach")
    loop.set_target(frame, position, quat)
    out = loop.step(0.0, DT)
    assert_holding(out, np.full(loop.kin.dof, 0.1))
    assert reason in out.values["reason"]


def test_stale_joint_states_and_wrench_hold(loop):
    feed(loop, 0.0)
    loop.set_mode("guarded_move")
    loop.set_target("base_link", (0.75, 0.0, 0.9), (0, 0, 0, 1))
    commanded = loop.step(0.1, DT)
    assert commanded.level == OK
    out = loop.step(0.7, DT)  # nothing for 0.7 s > input_timeout
    assert_holding(out, commanded.joint_positions)  # the last command, not the measured joints
    assert "stale /joint_states" in out.message
    loop.on_joint_state(loop.kin.joint_names, [0.1] * loop.kin.dof, 0.8)
    loop.on_odom(0.0, 0.0, 0.0, 0.8)
    out = loop.step(0.8, DT)
    assert out.level == ERROR and "wrench" in out.message
    assert_holding(out, commanded.joint_positions)
    feed(loop, 0.9)
    assert loop.step(0.9, DT).level == OK  # recovers by itself


def test_a_refused_cycle_does_not_restart_the_running_controller(loop):
    """Stale inputs under load hold the robot; the controller then goes on where it was (the
    guarded move keeps its touch latch, turn-drive-turn its phase) instead of starting over."""
    feed(loop, 0.0, wrench=-2.0)
    loop.set_mode("guarded_move")
    loop.set_target("base_link", (0.75, 0.0, 0.9), (0, 0, 0, 1))
    before = loop.step(0.0, DT).joint_positions
    assert loop.controllers["guarded_move"].touched == {"left_palm", "right_palm"}
    assert loop.step(0.7, DT).level == ERROR  # stale: held
    feed(loop, 0.8, wrench=0.0)  # back, with the touch dipping this sample
    after = loop.step(0.8, DT)
    # The touch latch survives the hold (restarted, the move would push on toward the box).
    assert after.level == OK and loop.controllers["guarded_move"].touched == {
        "left_palm",
        "right_palm",
    }
    assert np.abs(after.joint_positions - before).max() < loop.settings.max_joint_lead


def test_a_refused_cycle_leaves_the_corner_guarded_move_in_its_lift_phase():
    """Restarted in its lift phase, the corner guarded move went back to `set` and lowered the
    arm to the approach height: off the box's edge. After a hold it must go on lifting."""
    lp = ControlLoop(LoopSettings())
    lp.set_robot(CORNER_URDF.read_text())
    q, pose, t = np.zeros(lp.kin.dof), np.zeros(3), 0.0

    def feed_corner(force: float) -> None:
        lp.on_joint_state(lp.kin.joint_names, list(q), t)
        lp.on_odom(*pose, t)
        for sensor in ("heel", "tips"):
            lp.on_wrench("palm", sensor, -0.5 * force, t)

    lp.set_mode("guarded_move")
    lp.set_target("odom", (0.5, 0.0, 0.05), (0, 0, 0, 1))  # the box's edge ahead
    for _ in range(5000):  # a perfect robot: joints and base do what they are told
        feed_corner(0.0)
        out = lp.step(t, DT)
        q = np.array(out.joint_positions)
        pose += DT * np.array([out.v * np.cos(pose[2]), out.v * np.sin(pose[2]), out.w])
        t += DT
        if lp.corner_guard.phase == "lift":
            break
    assert lp.corner_guard.phase == "lift"
    arm = q[lp.kin.joint_names.index("arm_joint")]
    assert lp.step(t + 1.0, DT).level == ERROR  # stale inputs: held
    t += 1.1
    feed_corner(2.0)  # then back, touching
    out = lp.step(t, DT)
    assert out.level == OK and lp.corner_guard.phase == "lift"
    assert out.joint_positions[lp.kin.joint_names.index("arm_joint")] >= arm - 1e-3  # not lowered


def test_nan_joint_state_refused(loop):
    feed(loop, 0.0)
    q = [0.1] * loop.kin.dof
    q[3] = float("nan")
    loop.on_joint_state(loop.kin.joint_names, q, 0.05)
    out = loop.step(0.05, DT)
    assert out.level == ERROR and "NaN" in out.message


def test_commands_stay_within_urdf_limits(loop):
    q = np.clip(np.full(loop.kin.dof, 0.1), loop.kin.lower, loop.kin.upper)
    feed(loop, 0.0, q)
    loop.set_mode("reach")
    loop.set_target("base_link", (3.0, 0.0, 3.0), (0, 0, 0, 1))  # far out of reach
    for i in range(200):
        out = loop.step(i * DT, DT)
        assert out.level == OK
        assert np.all(out.joint_positions >= loop.kin.lower - 1e-12)
        assert np.all(out.joint_positions <= loop.kin.upper + 1e-12)
        assert np.all(np.abs(out.joint_positions - q) <= loop.settings.max_joint_lead + 1e-12)
        q = out.joint_positions
        feed(loop, (i + 1) * DT, q)
    assert out.values["converged"] is False


def test_arm_controllers_hand_over_the_commanded_joints_and_keep_their_memory(loop):
    # The measured joints lag the commands (a stale /joint_states): a new target or the next arm
    # controller must continue from the last command, not jump back to the measured joints.
    q_measured = np.full(loop.kin.dof, 0.1)
    feed(loop, 0.0, q_measured, wrench=-2.0)
    loop.set_mode("guarded_move")
    loop.set_target("base_link", (0.75, 0.0, 0.9), (0, 0, 0, 1))
    first = loop.step(0.0, DT).joint_positions
    loop.set_target("base_link", (0.751, 0.0, 0.9), (0, 0, 0, 1))  # the policy's refined estimate
    second = loop.step(0.01, DT).joint_positions
    lead = np.abs(second - q_measured).max()
    assert lead > np.abs(first - q_measured).max() > 0.0  # kept integrating: not restarted
    assert loop.controllers["guarded_move"].touched == {"left_palm", "right_palm"}  # latch kept
    loop.set_mode("lift")
    loop.set_target("base_link", (0.75, 0.0, 1.02), (0, 0, 0, 1))
    handed = loop.step(0.02, DT).joint_positions
    assert np.abs(handed - second).max() < lead  # continues from the command, not from q_measured


# --- recorded cycles: the cycle's arithmetic may be rewritten for speed, never its results -------
RECORDED = Path(__file__).resolve().parent / "data" / "controller_cycles.json"
RECORD_EVERY = 5  # cycles; every cycle feeds the next, so a difference shows in later records too


def _quaternion_z(yaw: float, roll: float = 0.0) -> tuple[float, float, float, float]:
    """`xyzw` of Rz(yaw) Rx(roll): a box estimate slightly off level."""
    cz, sz, cx, sx = np.cos(yaw / 2), np.sin(yaw / 2), np.cos(roll / 2), np.sin(roll / 2)
    return (cz * sx, sz * sx, sz * cx, cz * cx)


def _palm_force(mode: str, palm: int, i: int) -> tuple[float, float]:
    """(heel, tips) normal forces at cycle i: touches at different cycles per palm, imbalances."""
    phase = 0.7 * palm
    if mode == "guarded_move":
        on = max(0.0, 0.08 * (i - 30 - 25 * palm))
        return on * (1.0 + 0.3 * np.sin(0.2 * i + phase)), on * (1.0 - 0.2 * np.cos(0.15 * i))
    if mode == "comply":
        return 3.0 + 2.0 * np.sin(0.1 * i + phase), 1.0 + 0.05 * i * (1 + palm)
    if mode == "lift":
        f = min(13.5, 5.0 + 0.12 * i) + 0.3 * np.sin(0.3 * i + phase)
        return f, f * (1.0 + 0.02 * palm)
    if mode == "corner_guarded_move":
        return (0.0, 0.0) if i < 300 else (0.004 * (i - 300),) * 2
    return 2.5 + 0.1 * np.sin(0.05 * i + phase), 2.6


def _scenarios():
    """(name, urdf, mode, setup(loop), cycles, target per cycle or None)."""
    platform, corner = URDF.read_text(), CORNER_URDF.read_text()

    def box(loop, i=0):
        loop.set_target(
            "base_link",
            (0.72 + 0.0005 * np.sin(0.3 * i), 0.03, 0.88),
            _quaternion_z(0.3 + 0.002 * i, 0.04),
        )

    def goal(loop, i=0):
        loop.set_target("base_link", (0.72, 0.03, 1.0), (0, 0, 0, 1))

    arc = np.column_stack([np.linspace(0, 2, 40), 0.3 * np.sin(np.linspace(0, 3, 40))])
    plan = (
        ["palm_joint", "base_wall_distance", "arm_joint"],
        [[-0.43, 0.3, -0.32], [-0.43, 0.28, -0.32], [-0.43, 0.28, -0.28], [-0.35, 0.28, -0.28]],
    )
    return [
        ("hold", platform, "hold", box, 5, None),
        ("reach", platform, "reach", box, 120, box),
        ("guarded_move", platform, "guarded_move", box, 140, box),
        ("comply", platform, "comply", box, 100, box),
        ("lift", platform, "lift", goal, 150, None),
        (
            "follow_path",
            platform,
            "follow_path",
            lambda lp, i=0: lp.set_path(arc, "odom"),
            250,
            None,
        ),
        (
            "turn_drive_turn",
            platform,
            "turn_drive_turn",
            lambda lp, i=0: lp.set_target("odom", (1.0, 0.6, 0.0), _quaternion_z(-0.5)),
            400,
            None,
        ),
        (
            "corner_guarded_move",
            corner,
            "guarded_move",
            lambda lp, i=0: lp.set_target("odom", (0.57, 0.02, 0.05), _quaternion_z(0.05)),
            600,
            None,
        ),
        ("execute_plan", corner, "execute_plan", lambda lp, i=0: lp.set_plan(*plan), 300, None),
    ]


def _jsonable(value):
    """12 significant digits: ample for the 1e-9 comparison, a quarter of the file's size saved."""
    return float(f"{value:.12g}") if isinstance(value, (float, np.floating)) else value


def run_recorded_scenarios() -> dict:
    """Every mode for a fixed sequence of cycles on a lagging plant (joints move 60 % of the way
    to their command with a small deterministic wobble, the base integrates its command), with
    one stale cycle in the middle; each cycle's command and status."""
    out = {}
    for name, urdf, mode, setup, cycles, retarget in _scenarios():
        lp = ControlLoop(LoopSettings())
        lp.set_robot(urdf)
        dof = lp.kin.dof
        q = np.clip(0.1 + 0.05 * np.sin(np.arange(dof)), lp.kin.lower, lp.kin.upper)
        if name.startswith("corner") or name == "execute_plan":
            q = np.array([-0.319, -0.436])[:dof]
        pose = np.array([0.02, -0.01, 0.03])
        lp.on_odom(*pose, 0.0)
        setup(lp)
        lp.set_mode(mode)
        records, t = [], 0.0
        for i in range(cycles):
            lp.on_joint_state(lp.kin.joint_names, list(q), t)
            lp.on_odom(*pose, t)
            for k, palm in enumerate(lp.kin.palms):
                heel, tips = _palm_force(name if name != "execute_plan" else mode, k, i)
                lp.on_wrench(palm.name, "heel", -heel, t)
                lp.on_wrench(palm.name, "tips", -tips, t)
            if retarget is not None:
                retarget(lp, i)
            if i == cycles // 2:
                records.append(_record(lp.step(t + 0.6, DT)))  # stale inputs: held
            res = lp.step(t, DT)
            if i % RECORD_EVERY == 0 or i == cycles - 1:
                records.append(_record(res))
            cmd = np.asarray(res.joint_positions, float)
            q = q + 0.6 * (cmd - q) + 2e-4 * np.sin(0.37 * i + np.arange(dof))
            pose = pose + DT * np.array([res.v * np.cos(pose[2]), res.v * np.sin(pose[2]), res.w])
            t += DT
        out[name] = records
    return out


def _record(res) -> dict:
    return {
        "q": [_jsonable(x) for x in res.joint_positions],
        "v": _jsonable(res.v),
        "w": _jsonable(res.w),
        "level": res.level,
        "message": res.message,
        "values": {k: _jsonable(v) for k, v in res.values.items()},
    }


def _assert_same(got, want, where: str) -> None:
    if isinstance(want, bool):  # a numpy bool would print differently in the node's status
        assert isinstance(got, bool) and got == want, f"{where}: {got!r} != {want!r}"
    elif isinstance(want, float) and isinstance(got, (float, int)) and not isinstance(got, bool):
        assert abs(got - want) <= 1e-9 * max(1.0, abs(want)), f"{where}: {got!r} != {want!r}"
    elif isinstance(want, list):
        assert len(got) == len(want), where
        for k, (g, w) in enumerate(zip(got, want)):
            _assert_same(g, w, f"{where}[{k}]")
    elif isinstance(want, dict):
        assert sorted(got) == sorted(want), where
        for k in want:
            _assert_same(got[k], want[k], f"{where}.{k}")
    else:
        assert got == want, f"{where}: {got!r} != {want!r}"


def test_cycles_match_the_recorded_outputs():
    """Commands and status of every mode agree with those recorded before the cycle was made cheaper
    (docs/controller.md, "Measured"), within 1e-9; record again with `python <this file>`."""
    recorded = json.loads(RECORDED.read_text())
    got = run_recorded_scenarios()
    assert sorted(got) == sorted(recorded)
    for name, records in recorded.items():
        _assert_same(got[name], records, name)


if __name__ == "__main__":
    RECORDED.parent.mkdir(exist_ok=True)
    RECORDED.write_text(json.dumps(run_recorded_scenarios(), separators=(",", ":")) + "\n")
