"""The refining policy's cycle without ROS: `PolicyCore.step(time, inputs) -> commands`.

Each cycle the core folds the inputs into its `World`, builds the `Situation`, lets the table
classify it (the deepest domain containing it, with hysteresis), reports re-entries, enters and
exits the scenario's state objects and steps the current one. It ends a trial on success, on a
state's timeout, a stream's silence, a frozen clock, a state's failure, or cancel.
"""
from __future__ import annotations

from dataclasses import dataclass

from refining_policy.policy.config import Config
from refining_policy.policy.corner import CORNER_STATES
from refining_policy.policy.data import Commands, Estimate, Inputs
from refining_policy.policy.platform import PLATFORM_STATES
from refining_policy.policy.states import STARTING_NEEDS, Cycle, StateBehaviour, Trial
from refining_policy.policy.world import World
from refining_policy.state_table import RefinementMonitor

#: streams that must have been taken recently for a trial to start
START_NEEDS = ("odom", "joint_states", "detection", "controller")


@dataclass(frozen=True)
class Scenario:
    """A table's state objects by row name, and whether the robot holds after success (the
    platform robot stays in lift holding the box; the corner robot, the box on its palm, holds)."""

    states: dict[str, type[StateBehaviour]]
    hold_on_success: bool


SCENARIOS = {"platform": Scenario(PLATFORM_STATES, hold_on_success=False),
             "corner": Scenario(CORNER_STATES, hold_on_success=True)}


class PolicyCore:
    """Sequences the controllers of a refining table from coarse to fine, one trial at a time."""

    def __init__(self, cfg: Config) -> None:
        self.scenario = SCENARIOS[cfg["scenario"]]
        self.cfg = cfg
        self.world = World(cfg.estimator)
        self.trial: Trial | None = None   # the running trial, or the last one once it has ended
        self.running = False
        self.state_name = "idle"
        self.path_info = ""
        self._requests = 0
        self._clock: tuple[float, float] | None = None   # (sim time, wall time it was first seen)

    def configure(self, cfg: Config) -> None:
        """New parameter values; a running trial goes on with them (and the rows they define)."""
        self.cfg = cfg
        self.world.estimator.params = cfg.estimator
        if self.running:
            self.trial.monitor.table = cfg.table
            for state, row in zip(self.trial.states, cfg.table.states):
                state.row = row

    def set_robot(self, urdf: str) -> str:
        """Use the robot description (the first one only); '' or why it cannot be used."""
        if self.world.kin is not None:
            return ""
        try:
            self.world.set_robot(urdf)
        except Exception as exc:  # noqa: BLE001 - any URDF problem is reported, not fatal
            return f"cannot use /robot_description: {exc}"
        return ""

    # -- trials -------------------------------------------------------------------------------
    def start(self, t: float) -> tuple[bool, str]:
        """Start a trial at sim time t, or refuse with the reason."""
        missing = self.world.missing(START_NEEDS, t, self.cfg["sensor_timeout"])
        if self.running:
            return False, "a trial is already running (cancel it first)"
        if missing:
            return False, "no recent data on: " + ", ".join(missing)
        if self.world.kin is None:
            return False, "no /robot_description received yet"
        table = self.cfg.table
        self.world.new_trial(self.cfg.estimator)
        self.trial = Trial(RefinementMonitor(table), t, [self.scenario.states[row.name](row) for row in table.states])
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
            self._finish(t, out, False, "clock_lost", f"sim time frozen for {wall - self._clock[1]:.1f} s (wall)")
        return out

    def diagnostics(self) -> tuple[str, str, dict[str, str]]:
        """(level: ok, warn or error; message; values) for /diagnostics."""
        failed = self.state_name not in ("idle", "succeeded", *(s.name for s in self.cfg.table.states))
        violations = self.trial.monitor.violations if self.trial else []
        level = "error" if failed else ("warn" if violations else "ok")
        message = self.state_name + (f"; {len(violations)} refinement violations" if violations else "")
        return level, message, {"state": self.state_name, "running": str(self.running).lower(),
                                "estimate_sigma": f"{self.world.estimator.position_sigma:.4f}",
                                "path": self.path_info}

    # -- the cycle ----------------------------------------------------------------------------
    def step(self, t: float, inputs: Inputs) -> Commands:
        """One cycle at sim time t with the inputs taken for it."""
        out = Commands()
        self.world.take(t, inputs, self.cfg)
        trial = self.trial
        if not self.running:
            return out
        trial.answers.update((a.request, a) for a in inputs.answers)
        cycle = Cycle(t, inputs.wall_time, self.cfg, self.world, trial, out, self._next_request,
                      inputs.plan_service_ready)
        self._cycle(cycle)
        if cycle.path_info is not None:
            self.path_info = cycle.path_info
        return out

    def _cycle(self, ctx: Cycle) -> None:
        trial, world, cfg, t = ctx.trial, ctx.world, ctx.cfg, ctx.t
        table, monitor = cfg.table, trial.monitor
        current = trial.states[monitor.current] if monitor.current is not None else None
        name = current.name if current else "starting"
        stale = world.stale(current.needs if current else STARTING_NEEDS, name, t, trial.started, cfg)
        # Silence ends the trial only when the next cycle still finds it: one cycle's silence is
        # as likely this process or DDS delivery stalled under load; a stream really gone (the
        # controller killed) is found one cycle later.
        if stale and trial.stale_last_cycle:
            self._finish(t, ctx.out, False, *stale)
            return
        trial.stale_last_cycle = stale is not None
        if stale or world.estimator.mean is None:
            return  # the first detection after start is at most a camera period away
        situation = world.situation(cfg, current.refines if current else (), trial.lift_start_z, trial.plan_ready)
        index = table.classify(situation, monitor.current, cfg["hysteresis"])
        violation = monitor.observe(index, t)
        if violation is not None:
            ctx.log(f"refinement violated: {violation}", "warning")
        state = trial.states[index]
        if state is not current:
            if current is not None:
                trial.sigma_at_exit[current.name] = world.estimator.position_sigma
                current.exit(ctx)
            ctx.log(f"state {state.name} (d_base {situation.d_base:.2f} m, "
                    f"sigma {world.estimator.position_sigma * 100:.1f} cm)")
            state.enter(ctx, situation)
            self._publish_state(ctx.out, state.name)
        if index == len(trial.states) - 1 and state.reached(situation, cfg["hysteresis"]):
            self._finish(t, ctx.out, True, "succeeded", "")
            return
        if t - monitor.entered_at > state.timeout(cfg):
            self._finish(t, ctx.out, False, "timeout", f"state '{state.name}' exceeded {state.timeout(cfg):.1f} s")
            return
        failure = state.step(ctx, situation)
        if failure:
            self._finish(t, ctx.out, False, "plan_failed", failure)
            return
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
            "success": success, "outcome": outcome, "scenario": self.cfg["scenario"],
            "failure_state": None if success else last, "reason": reason,
            "duration": t - trial.started, "durations": monitor.durations,
            "visited": monitor.visited, "in_table_order": monitor.in_table_order(),
            "violations": [str(v) for v in monitor.violations], "sigma_at_exit": trial.sigma_at_exit,
        }
        self._publish_state(out, "succeeded" if success else outcome)
        out.logs.append(("info" if success else "error",
                         f"trial {outcome}" + (f" in {last}: {reason}" if reason else "")))
