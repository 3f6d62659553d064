"""The refining policy's cycle without ROS: `PolicyCore.step(time, inputs) -> commands`.

Each cycle the core folds the inputs into its `World`, builds the `Situation`, lets the table
classify it (the deepest domain containing it, with hysteresis), reports re-entries, enters and
exits the scenario's state objects and steps the current one. A refusal the controller reports is
repaired by sending mode and target (and path) again. It ends a trial on success, on a state's
timeout, a stream's silence, a frozen clock, sim time going back or jumping, odometry jumping (a
reset or a teleport), a controller error that persists, a state's failure, or cancel.
"""

from __future__ import annotations

from dataclasses import dataclass

from refining_policy.policy.config import Config
from refining_policy.policy.corner import CORNER_STATES
from refining_policy.policy.data import Commands, Estimate, Inputs, TfSample
from refining_policy.policy.platform import PLATFORM_STATES
from refining_policy.policy.states import STARTING_NEEDS, Cycle, StateBehaviour, Trial
from refining_policy.policy.world import World
from refining_policy.state_table import RefinementMonitor

#: streams that must have been taken recently for a trial to start
START_NEEDS = ("odom", "tf", "detection", "controller")
#: controller faults (controllers_loop.FAULTS) that sending mode, target and path again repairs
REPAIRABLE = ("command", "reference")
#: faults bounded by `sensor_timeout` (a stream late under load, a reference on its way), not by
#: `controller_error_timeout`
PATIENT = ("input", "reference")
#: no simulator here runs faster than this many times real time (the physics peaks near 5x)
MAX_REAL_TIME_FACTOR = 20.0


@dataclass(frozen=True)
class Scenario:
    """A table's state objects by row name, whether the robot holds after success (the
    platform robot stays in lift holding the box; the corner robot, the box on its palm, holds),
    and the palms of the robot the table is for (docs/conventions.md, "Palms")."""

    states: dict[str, type[StateBehaviour]]
    hold_on_success: bool
    palms: tuple[str, ...]


SCENARIOS = {
    "platform": Scenario(PLATFORM_STATES, hold_on_success=False, palms=("left_palm", "right_palm")),
    "corner": Scenario(CORNER_STATES, hold_on_success=True, palms=("palm",)),
}


class PolicyCore:
    """Sequences the controllers of a refining table from coarse to fine, one trial at a time."""

    def __init__(self, cfg: Config) -> None:
        self.scenario = SCENARIOS[cfg["scenario"]]
        self.cfg = cfg
        self.world = World(cfg.estimator)
        self.trial: Trial | None = None  # the running trial, or the last one once it has ended
        self.running = False
        self.state_name = "idle"
        self.path_info = ""
        self._requests = 0
        self._clock: tuple[float, float] | None = None  # (sim time, wall time it was first seen)
        self._last_cycle: tuple[float, float] | None = (
            None  # (sim time, wall time) of the last step
        )
        self.robot_problem = ""  # why the last /robot_description was refused ('' if none was)

    def configure(self, cfg: Config) -> None:
        """New parameter values; a running trial goes on with them (and the rows they define)."""
        self.cfg = cfg
        self.world.estimator.params = cfg.estimator
        if self.running:
            self.trial.monitor.table = cfg.table
            for state, row in zip(self.trial.states, cfg.table.states):
                state.row = row

    def set_robot(self, urdf: str) -> str:
        """Use the robot description (the first usable one only); '' or why it cannot be used.

        A robot whose palms are not the scenario's is refused: the table would run on it and fail
        late (the platform table on the corner robot timed out in reach). Until a usable one
        arrives, a start is refused with the reason."""
        if self.world.kin is not None:
            return ""
        try:
            self.world.set_robot(urdf)
        except Exception as exc:  # noqa: BLE001 - any URDF problem is reported, not fatal
            self.robot_problem = f"cannot use /robot_description: {exc}"
            return self.robot_problem
        palms = tuple(p.name for p in self.world.kin.palms)
        if sorted(palms) != sorted(self.scenario.palms):
            self.world.kin = None
            robot = next(
                (name for name, sc in SCENARIOS.items() if sorted(sc.palms) == sorted(palms)), None
            )
            self.robot_problem = (
                f"/robot_description has palms {', '.join(palms) or 'none'}"
                + (f" (the {robot} robot)" if robot else "")
                + f", but scenario '{self.cfg['scenario']}' needs "
                + f"{', '.join(self.scenario.palms)}: start the "
                'policy with the scenario\'s parameters file (README, "By hand")'
            )
            return self.robot_problem
        self.robot_problem = ""
        return ""

    def set_static_transforms(self, sample: TfSample) -> None:
        """/tf_static (latched): the fixed joints between the moving links /tf gives."""
        self.world.set_static(sample)

    # -- trials -------------------------------------------------------------------------------
    def start(self, t: float, inputs: Inputs | None = None) -> tuple[bool, str]:
        """Start a trial at sim time t, or refuse with the reason.

        `inputs`, what arrived since the last cycle, are taken first: the trial starts from
        where the robot is now, so a /sim/reset just before the start is no odometry jump of
        the trial."""
        if inputs is not None and not self.running:
            self.world.take(t, inputs, self.cfg)
        missing = self.world.missing(START_NEEDS, t, self.cfg["sensor_timeout"])
        if self.running:
            return False, "a trial is already running (cancel it first)"
        if self.robot_problem:
            return False, self.robot_problem
        if missing:
            return False, "no recent data on: " + ", ".join(n + self.world.why(n) for n in missing)
        if self.world.kin is None:
            return False, "no /robot_description received yet"
        table = self.cfg.table
        self.world.new_trial(self.cfg.estimator)
        self.trial = Trial(
            RefinementMonitor(table),
            t,
            [self.scenario.states[row.name](row) for row in table.states],
            odom_before=self.world.last_odom,
        )
        self.running = True
        return True, f"trial started ({self.cfg['scenario']})"

    def cancel(self, t: float) -> tuple[bool, str, Commands]:
        out = Commands()
        if not self.running:
            return False, "no trial is running", out
        self._finish(t, out, False, "cancelled", "cancelled by /refining_policy/cancel")
        return True, "trial cancelled; robot stopped", out

    def watch_clock(self, t: float, wall: float) -> Commands:
        """Called on wall time: sim time that stops (the simulator died) would freeze the
        sim-time cycle, so a trial ends after `clock_timeout` wall seconds of it."""
        out = Commands()
        if self._clock is None or t != self._clock[0]:
            self._clock = (t, wall)
        elif self.running and wall - self._clock[1] > self.cfg["clock_timeout"]:
            self._finish(
                t,
                out,
                False,
                "clock_lost",
                f"sim time frozen for {wall - self._clock[1]:.1f} s (wall)",
            )
        return out

    def diagnostics(self) -> tuple[str, str, dict[str, str]]:
        """(level: ok, warn or error; message; values) for /diagnostics."""
        failed = self.state_name not in (
            "idle",
            "succeeded",
            *(s.name for s in self.cfg.table.states),
        )
        violations = self.trial.monitor.violations if self.trial else []
        level = "error" if failed else ("warn" if violations else "ok")
        message = self.state_name + (
            f"; {len(violations)} refinement violations" if violations else ""
        )
        return (
            level,
            message,
            {
                "state": self.state_name,
                "running": str(self.running).lower(),
                "estimate_sigma": f"{self.world.estimator.position_sigma:.4f}",
                "path": self.path_info,
            },
        )

    # -- the cycle ----------------------------------------------------------------------------
    def step(self, t: float, inputs: Inputs) -> Commands:
        """One cycle at sim time t with the inputs taken for it."""
        out = Commands()
        jump = self._time_jump(t, inputs.wall_time)
        self.world.take(t, inputs, self.cfg)
        trial = self.trial
        if not self.running:
            return out
        # A jump from the last odometry of before the trial (a /sim/reset just before the
        # start, whose first samples came after it) is where the trial starts from.
        odom_jump = self.world.jump if self.world.jump_from is not trial.odom_before else ""
        if jump or odom_jump:
            outcome = ("clock_jump", jump) if jump else ("odom_jump", odom_jump)
            self._finish(t, out, False, *outcome)
            return out
        trial.answers.update((a.request, a) for a in inputs.answers)
        cycle = Cycle(
            t,
            inputs.wall_time,
            self.cfg,
            self.world,
            trial,
            out,
            self._next_request,
            inputs.plan_service_ready,
        )
        self._cycle(cycle)
        if cycle.path_info is not None:
            self.path_info = cycle.path_info
        return out

    def _time_jump(self, t: float, wall: float) -> str:
        """Why sim time t cannot follow the last cycle's ('' if it can): it went back (a new
        simulator), or it advanced more than the simulator can in the wall time between them."""
        last, self._last_cycle = self._last_cycle, (t, wall)
        if last is None:
            return ""
        if t < last[0]:
            self.world.restart_time()
            return f"sim time went back from {last[0]:.2f} to {t:.2f} s"
        if t - last[0] > self.cfg["max_time_jump"] + MAX_REAL_TIME_FACTOR * (wall - last[1]):
            return f"sim time jumped {t - last[0]:.2f} s in {wall - last[1]:.2f} s of wall time"
        return ""

    def _controller_fault(self, ctx: Cycle) -> str:
        """Logs each error the controller reported this cycle (once per run of it); the reason to
        end the trial when the latest one has lasted longer than its bound, else ''."""
        world, trial, cfg = ctx.world, ctx.trial, ctx.cfg
        for fault, reason in world.faults:
            if reason != trial.fault_logged:
                ctx.log(
                    f"controller error ({fault}): {reason}"
                    + ("; sending mode and target again" if fault in REPAIRABLE else ""),
                    "warning",
                )
                trial.fault_logged = reason
        if world.fault is None:
            trial.fault_logged = ""
            return ""
        fault, reason = world.fault
        lasted = ctx.t - max(world.fault_since, trial.started)
        if lasted > cfg["sensor_timeout" if fault in PATIENT else "controller_error_timeout"]:
            return f"controller {fault} error for {lasted:.1f} s: {reason}"
        return ""

    def _repair(self, ctx: Cycle) -> None:
        """Send the last target and path again (the state sent the mode): a refused target stays
        refused in the controller until a valid one arrives, and most states send theirs once."""
        trial, out = ctx.trial, ctx.out
        trial.sent_target = out.target or trial.sent_target
        trial.sent_path = out.path or trial.sent_path
        fault = ctx.world.fault
        if fault is None or fault[0] not in REPAIRABLE:
            return
        if out.target is None and trial.sent_target is not None:
            out.target = trial.sent_target
            ctx.world.arrival.target_sent(ctx.t)  # the controller restarts toward it
        if out.path is None and trial.sent_path is not None:
            out.path = trial.sent_path

    def _cycle(self, ctx: Cycle) -> None:
        trial, world, cfg, t = ctx.trial, ctx.world, ctx.cfg, ctx.t
        table, monitor = cfg.table, trial.monitor
        current = trial.states[monitor.current] if monitor.current is not None else None
        name = current.name if current else "starting"
        stale = world.stale(
            current.needs if current else STARTING_NEEDS, name, t, trial.started, cfg
        )
        # Silence ends the trial only when a later cycle still finds it after newer data of the
        # other streams came in. A starved process runs its queued cycles back to back with
        # nothing taken in between, and after a stall DDS hands over one stream's backlog a
        # moment after another's (benchmarks/stream_stall.py): neither is the stream gone. A
        # stream really gone (the controller killed) is found at the next delivery.
        newest = world.newest_sensor_stamp(t)
        if stale and trial.silent_at is not None and newest > trial.silent_at:
            self._finish(t, ctx.out, False, *stale)
            return
        if stale is None:
            trial.silent_at = None
        elif trial.silent_at is None:
            trial.silent_at = newest
        fault = self._controller_fault(ctx)
        if fault:
            self._finish(t, ctx.out, False, "controller_error", fault)
            return
        if stale or world.estimator.mean is None:
            return  # the first detection after start is at most a camera period away
        situation = world.situation(
            cfg, current.refines if current else (), trial.lift_start_z, trial.plan_ready
        )
        index = table.classify(situation, monitor.current, cfg["hysteresis"])
        violation = monitor.observe(index, t)
        if violation is not None:
            ctx.log(f"refinement violated: {violation}", "warning")
        state = trial.states[index]
        if state is not current:
            if current is not None:
                trial.sigma_at_exit[current.name] = world.estimator.position_sigma
                current.exit(ctx)
            ctx.log(
                f"state {state.name} (d_base {situation.d_base:.2f} m, "
                f"sigma {world.estimator.position_sigma * 100:.1f} cm)"
            )
            state.enter(ctx, situation)
            self._publish_state(ctx.out, state.name)
        if index == len(trial.states) - 1 and state.reached(situation, cfg["hysteresis"]):
            self._finish(t, ctx.out, True, "succeeded", "")
            return
        if t - monitor.entered_at > state.timeout(cfg):
            self._finish(
                t,
                ctx.out,
                False,
                "timeout",
                f"state '{state.name}' exceeded {state.timeout(cfg):.1f} s",
            )
            return
        failure = state.step(ctx, situation)
        if failure:
            self._finish(t, ctx.out, False, "plan_failed", failure)
            return
        self._repair(ctx)
        ctx.out.estimate = Estimate(world.estimator.mean.copy(), world.estimator.cov.copy())

    def _next_request(self) -> int:
        self._requests += 1
        return self._requests

    def _publish_state(self, out: Commands, name: str) -> None:
        self.state_name = name
        out.states.append(name)

    def _finish(self, t: float, out: Commands, success: bool, outcome: str, reason: str) -> None:
        """End the trial: stop the robot unless it holds a lifted box, report the result."""
        trial = self.trial
        monitor = trial.monitor
        last = trial.states[monitor.current].name if monitor.current is not None else "starting"
        monitor.close(t)
        trial.sigma_at_exit.setdefault(last, self.world.estimator.position_sigma)
        self.running = False
        if not success or self.scenario.hold_on_success:
            out.mode, out.stop_base = "hold", True
        out.result = {
            "success": success,
            "outcome": outcome,
            "scenario": self.cfg["scenario"],
            "failure_state": None if success else last,
            "reason": reason,
            "duration": t - trial.started,
            "durations": monitor.durations,
            "visited": monitor.visited,
            "in_table_order": monitor.in_table_order(),
            "violations": [str(v) for v in monitor.violations],
            "sigma_at_exit": trial.sigma_at_exit,
        }
        self._publish_state(out, "succeeded" if success else outcome)
        # a user's cancel is no failure: INFO, as a success; every other end is an ERROR
        out.logs.append(
            (
                "info" if success or outcome == "cancelled" else "error",
                f"trial {outcome}" + (f" in {last}: {reason}" if reason else ""),
            )
        )
