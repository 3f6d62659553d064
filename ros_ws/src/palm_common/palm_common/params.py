"""The parameter conventions every node of the project follows, in one base class.

- One parameter table per node: a tuple of `ParamSpec`s (name, default, description, range or
  choices, read-only; `palm_common.param_spec`), declared by `ProjectNode.declare_table`, which
  makes the descriptors, checks the start values and, at run time, refuses in an on_set callback
  what the specs or the node's rule across its values refuse, and applies an accepted update in a
  post_set callback.
- Sim time by default: the simulator's /clock drives the graph, so a node started by hand
  (`ros2 run`, no parameters file) runs on sim time unless the user sets `use_sim_time` (the
  simulator itself, the clock, passes `sim_time_default=False`).
- An integer where a double is declared is taken as that double (`-p real_time_factor:=3`,
  `ros2 param set ... 3`), at start and at run time: users type numbers that way.
- A start value the node cannot run with (out of range, wrong type, not one of the choices, or
  refused by the node's own rule) raises `BadParameter`, whose one-line message names the
  parameter and what is allowed; `exit_on_bad_parameter` turns it into that line on stderr and
  exit code 2, with no traceback.

rclpy declares `use_sim_time` itself (its TimeSource, inside `Node.__init__`) and applies start
values while declaring; both read the values given at start from `Node._parameter_overrides`,
for which rclpy has no public accessor, so this class reads it too.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from palm_common.param_spec import ParamSpec, Value

__all__ = [
    "BAD_PARAMETER_EXIT",
    "BadParameter",
    "ParamSpec",
    "ProjectNode",
    "Value",
    "descriptor",
    "exit_on_bad_parameter",
]

USE_SIM_TIME = "use_sim_time"
BAD_PARAMETER_EXIT = 2  # as for a command-line usage error


class BadParameter(ValueError):
    """A start parameter value the node cannot run with; the message is one line for the user."""


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ROS descriptor of a spec: description, read-only, choices, range."""
    desc = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
    if spec.choices:
        desc.additional_constraints = "one of: " + ", ".join(spec.choices)
    if spec.low is not None and spec.is_float:
        desc.floating_point_range = [
            FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high), step=0.0)
        ]
    elif spec.low is not None and spec.is_int:
        desc.integer_range = [
            IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)
        ]
    return desc


# rclpy declares it in Node.__init__; the spec words its refusal
SIM_TIME_SPEC = ParamSpec(USE_SIM_TIME, False, "follow /clock instead of the system clock")


class ProjectNode(Node):
    """An rclpy Node with the project's parameter conventions (module docstring)."""

    def __init__(self, node_name: str, *, sim_time_default: bool = True, **kwargs) -> None:
        try:
            super().__init__(node_name, **kwargs)
        except (InvalidParameterValueException, InvalidParameterTypeException):
            given = self._parameter_overrides[USE_SIM_TIME].value
            raise BadParameter(_refusal(node_name, SIM_TIME_SPEC, given)) from None
        self.add_pre_set_parameters_callback(self._integers_as_doubles)
        if sim_time_default and USE_SIM_TIME not in self._parameter_overrides:
            self.set_parameters([Parameter(USE_SIM_TIME, value=True)])

    def declare_table(
        self,
        specs: Sequence[ParamSpec],
        *,
        scenario: str | None = None,
        check: Callable[[dict[str, Value]], str | None] | None = None,
        apply: Callable[[dict[str, Value]], None] | None = None,
    ) -> dict[str, Value]:
        """Declares a table of parameters and keeps it valid; returns the start values.

        Each spec is declared with its descriptor and its default (the `scenario`'s one where it
        has its own); a start value the spec refuses raises BadParameter naming what is allowed,
        and a reason `check` (the node's rule across the table's values) returns for the start
        values raises it with that reason. At run time an on_set callback refuses an update the
        specs or `check` refuse (on the table's values with the update), with the reason, and a
        post_set callback passes the table's accepted new values to `apply` (demo_nodes_py's
        split: validate in on_set, act in post_set).
        """
        table = {spec.name: spec for spec in specs}
        for spec in specs:
            default = spec.default_for(scenario)
            given = self._parameter_overrides.get(spec.name)
            if given is not None and spec.is_float and given.type_ == Parameter.Type.INTEGER:
                given = Parameter(spec.name, value=float(given.value))
                self._parameter_overrides[spec.name] = given
            try:
                value = self.declare_parameter(spec.name, default, descriptor(spec)).value
            except (InvalidParameterValueException, InvalidParameterTypeException):
                raise BadParameter(_refusal(self.get_name(), spec, given.value)) from None
            if spec.check(value):  # what a descriptor cannot say: choices, finite
                raise BadParameter(_refusal(self.get_name(), spec, value))
        values = self._table_values(table)
        reason = check(values) if check else None
        if reason:
            raise self.refuse_start(reason)

        def on_set(params: list[Parameter]) -> SetParametersResult:
            changes = {p.name: p.value for p in params if p.name in table}
            reason = next(filter(None, (table[n].check(v) for n, v in changes.items())), None)
            if reason is None and check and changes:
                reason = check({**self._table_values(table), **changes})
            return SetParametersResult(successful=reason is None, reason=reason or "")

        def post_set(params: list[Parameter]) -> None:
            changes = {p.name: p.value for p in params if p.name in table}
            if changes:
                apply(changes)

        self.add_on_set_parameters_callback(on_set)
        if apply:
            self.add_post_set_parameters_callback(post_set)
        return values

    def refuse_start(self, reason: str) -> BadParameter:
        """The error for start values that break the node's own checks (cross-parameter rules)."""
        return BadParameter(f"{self.get_name()}: {reason}")

    def _table_values(self, table: dict[str, ParamSpec]) -> dict[str, Value]:
        return {name: self.get_parameter(name).value for name in table}

    def _integers_as_doubles(self, params: list[Parameter]) -> list[Parameter]:
        """At run time: an integer set on a declared double becomes that double."""
        out = []
        for p in params:
            if (
                p.type_ == Parameter.Type.INTEGER
                and self.has_parameter(p.name)
                and self.describe_parameter(p.name).type == ParameterType.PARAMETER_DOUBLE
            ):
                p = Parameter(p.name, value=float(p.value))
            out.append(p)
        return out


def _refusal(node_name: str, spec: ParamSpec, value: object) -> str:
    """The one line that refuses a start value."""
    return f"{node_name}: parameter '{spec.name}' must be {spec.allowed()}, got {value!r}"


@contextmanager
def exit_on_bad_parameter(cleanup: Callable[[], object] = lambda: None) -> Iterator[None]:
    """Around a node's start: a BadParameter becomes its one line on stderr and exit code 2
    (after `cleanup`, e.g. rclpy's shutdown), instead of a traceback."""
    try:
        yield
    except BadParameter as error:
        cleanup()
        print(error, file=sys.stderr, flush=True)
        raise SystemExit(BAD_PARAMETER_EXIT) from None
