"""The corner table's rows (palm manipulation paper): the single palm under the leaning box's
edge, the /plan_pickup call from the measured configuration and the plan's execution, after the
navigation rows of states.py. The wall comes from the laser (corner_stages.wall_x_in_odom)."""

from __future__ import annotations

import math

import numpy as np

from refining_policy.approach_object import facing_frame, front_pose
from refining_policy.corner_stages import box_from_touch, near_edge_target, wall_x_in_odom
from refining_policy.policy.states import ApproachObject, ApproachRegion, Cycle, StateBehaviour
from refining_policy.policy.world import BASE_MODES, World
from refining_policy.state_table import Situation, State

#: sim s in plan_pickup to wait for a /plan_pickup server before failing
PLAN_SERVICE_WAIT = 5.0


def wall_ahead(world: World) -> float | None:
    """The wall plane along the heading in odom from the latest scan (None: no scan or no
    return ahead)."""
    scan = world.scan
    if scan is None:
        return None
    laser_x = float(world.kin.pose(scan.frame_id)[0][0]) if scan.frame_id else 0.0
    return wall_x_in_odom(
        scan.ranges, scan.angle_min, scan.angle_increment, scan.range_max, laser_x, world.robot
    )


class GuardedMove(StateBehaviour):
    """The palm's face under the box's near bottom edge, lifted until it touches."""

    def step(self, ctx: Cycle, situation: Situation) -> str:
        # As on the platform (BoxPoseState): the edge target goes out once the controller has left
        # the base modes.
        world = ctx.world
        if world.controller_mode not in BASE_MODES and world.scan is not None:
            wall = wall_ahead(world)
            if wall is None:
                return "no laser return from the wall ahead"
            yaw = front_pose(facing_frame(world.object(), ctx.cfg.approach), ctx.cfg["standoff"])[2]
            edge = near_edge_target(world.object()[:2], yaw, wall)
            ctx.send_target([edge[0], edge[1], 0.0], yaw)
        return super().step(ctx, situation)


class PlanPickup(StateBehaviour):
    """Give the planner the measured wall, then call /plan_pickup, while the guarded move keeps
    the touch; the requests go out once per trial, and re-entering waits for their answers."""

    def __init__(self, row: State) -> None:
        super().__init__(row)
        self.wall_request: int | None = None
        self.plan_request: int | None = None
        self.plan_called_at = 0.0  # wall time: the planner runs on wall time, not sim time

    def enter(self, ctx: Cycle, situation: Situation) -> None:
        """The palm touching the leaning box's near bottom edge and the wall from the laser give the
        box centre along the heading. The platform's face model does not apply here: the palm's
        face is under an edge, not on a face, and taking its normal's horizontal part for a face
        normal puts the estimate 2.4-4.3 cm off the box (docs/policy.md "The corner touch")."""
        world, cfg = ctx.world, ctx.cfg
        wall, touching = wall_ahead(world), world.touching()
        if wall is None or not touching:
            return
        yaw = world.robot[2]
        box = box_from_touch(
            touching[0][1], touching[0][2], wall, yaw, cfg["box_size_x"], cfg["box_size_z"]
        )
        if box is None:
            ctx.log(
                "touch: the palm's face is not under a leaning box's edge; estimate unchanged",
                "warning",
            )
            return
        world.estimator.update_along(
            np.array([math.cos(yaw), math.sin(yaw)]), box.centre_along, cfg["touch_sigma"]
        )
        ctx.log(
            f"touch: box tilt {math.degrees(box.tilt):.1f} deg, its centre "
            f"{(wall - box.centre_along) * 100:.1f} cm from the wall"
        )

    def step(self, ctx: Cycle, situation: Situation) -> str:
        failure = "" if ctx.trial.plan_ready else self._plan(ctx)
        return failure or super().step(ctx, situation)

    def _plan(self, ctx: Cycle) -> str:
        if self.plan_request is None:
            if not ctx.plan_service_ready:
                return (
                    ""
                    if ctx.t - ctx.trial.monitor.entered_at < PLAN_SERVICE_WAIT
                    else "/plan_pickup is not available"
                )
            wall = self._wall_sent(ctx)
            if wall is None or wall:
                return wall or ""
            self.plan_request, self.plan_called_at = ctx.call_plan(), ctx.wall
            return ""
        answer = ctx.answer(self.plan_request)
        if answer is None:
            if ctx.wall - self.plan_called_at > ctx.cfg["plan_timeout"]:
                return f"/plan_pickup gave no answer in {ctx.cfg['plan_timeout']:.0f} s"
            return ""
        if not answer.ok:
            return f"/plan_pickup failed: {answer.text}"
        ctx.log(f"plan: {answer.text}")
        ctx.trial.plan_ready = True
        return ""

    def _wall_sent(self, ctx: Cycle) -> str | None:
        """The planner's `wall_along_heading` set to the wall measured by the laser (the plane's
        coordinate along the heading in odom), once: '' when accepted, None while waiting, else why
        not."""
        world = ctx.world
        if self.wall_request is None:
            if world.scan is None:
                return None
            wall = wall_ahead(world)
            if wall is None:
                return "no laser return from the wall ahead"
            x, y, yaw = world.robot
            ctx.log(
                f"wall measured {wall - x * math.cos(yaw) - y * math.sin(yaw):.3f} m ahead "
                f"(along the heading {wall:.3f})"
            )
            self.wall_request = ctx.set_planner_wall(wall)
        answer = ctx.answer(self.wall_request)
        if answer is None:
            return None
        return "" if answer.ok else f"palm_planner refused wall_along_heading: {answer.text}"


#: the behaviour of each row of state_table.corner_table, by name
CORNER_STATES = {
    "approach_region": ApproachRegion,
    "approach_object": ApproachObject,
    "guarded_move": GuardedMove,
    "plan_pickup": PlanPickup,
    "execute_plan": StateBehaviour,
}
