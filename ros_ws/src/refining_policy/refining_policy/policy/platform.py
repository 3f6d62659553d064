"""The platform table's rows (refinement paper, Table III): the two-palm reach, guarded move,
comply and lift, after the navigation rows of states.py."""

from __future__ import annotations

import math

import numpy as np

from refining_policy.estimator import TouchContact
from refining_policy.policy.states import ApproachObject, ApproachRegion, Cycle, StateBehaviour
from refining_policy.policy.world import BASE_MODES
from refining_policy.state_table import Situation, State


def touch_faces(ctx: Cycle, with_yaw: bool) -> None:
    """Fuse each palm in contact as a plane constraint: the box centre half its extent along the
    palm's normal behind the palm face; `with_yaw` also the flat palms' yaw (modulo 90 deg)."""
    world, cfg = ctx.world, ctx.cfg
    yaw = world.object()[2]
    half = np.array([cfg["box_size_x"], cfg["box_size_y"]]) / 2
    c, s = math.cos(yaw), math.sin(yaw)
    contacts = []
    for _, point, normal in world.touching():
        n = normal[:2] / max(np.linalg.norm(normal[:2]), 1e-9)
        extent = abs(c * n[0] + s * n[1]) * half[0] + abs(-s * n[0] + c * n[1]) * half[1]
        contacts.append(TouchContact(point, n, float(extent)))
    world.estimator.update_touch(contacts, with_yaw)


class BoxPoseState(StateBehaviour):
    """Reach, guarded move and comply: the controller's reference is the refined box pose."""

    def step(self, ctx: Cycle, situation: Situation) -> str:
        # The box pose goes out only once the controller has left the base modes: the mode and the
        # target travel on different topics, and a box pose that reaches a controller still in
        # turn_drive_turn restarts that toward the box (the base drives 3-5 cm, is no longer
        # stopped at the pose, and the trial flip-flops between approach_object and reach).
        world = ctx.world
        if world.controller_mode not in BASE_MODES:
            ctx.send_target(world.estimator.mean[:3], world.object()[2])
        return super().step(ctx, situation)


class Comply(BoxPoseState):
    """Entered on the first touch of both palms: that touch refines the box's position."""

    def enter(self, ctx: Cycle, situation: Situation) -> None:
        touch_faces(ctx, with_yaw=False)


class Lift(StateBehaviour):
    """Heel and tips of both palms pressed: the box is fused with its yaw, then lifted and
    carried."""

    def __init__(self, row: State) -> None:
        super().__init__(row)
        self.carried_from = np.zeros(
            3
        )  # palms' midpoint (odom) the carried box was last moved with

    def enter(self, ctx: Cycle, situation: Situation) -> None:
        touch_faces(ctx, with_yaw=True)
        palms = ctx.world.palms_odom()
        ctx.trial.lift_start_z = float(np.mean([p[2] for _, p, _ in palms]))
        self.carried_from = np.mean([p for _, p, _ in palms], axis=0)
        goal = self.carried_from + np.array(
            [0.0, 0.0, ctx.cfg["lift_height"] + ctx.cfg["lift_margin"]]
        )
        ctx.send_target(goal, ctx.world.object()[2])

    def step(self, ctx: Cycle, situation: Situation) -> str:
        mid = np.mean([p for _, p, _ in ctx.world.palms_odom()], axis=0)
        ctx.world.estimator.carry(mid - self.carried_from)  # the squeezed box rises with the palms
        self.carried_from = mid
        return super().step(ctx, situation)


#: the behaviour of each row of state_table.platform_table, by name
PLATFORM_STATES = {
    "approach_region": ApproachRegion,
    "approach_object": ApproachObject,
    "reach": BoxPoseState,
    "guarded_move": BoxPoseState,
    "comply": Comply,
    "lift": Lift,
}
