"""One row of a node's parameter table, without rclpy, so the ROS-free cores can hold the tables.

Every node of the project declares its parameters from a tuple of `ParamSpec`s (name, default,
description, range or choices, read-only), and checks a value with the same spec at start and at
run time, so a range lives in exactly one place (`palm_common.params.ProjectNode.declare_table`
turns a table into descriptors and callbacks).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

Value = bool | int | float | str


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: default (optionally per scenario), valid range or choices, and meaning.

    The default's type is the parameter's type; a range (`low` and `high`, both or neither) is an
    integer range for an int default, else a float range. `live` False says a value set at run
    time takes effect later (the simulator: at its next reset), `target` where a node that builds
    a settings object puts the value (`"group.field"`; empty when the node reads it itself).
    """

    name: str
    default: Value
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False
    per_scenario: Mapping[str, Value] = field(default_factory=dict)
    live: bool = True
    target: str = ""

    def __post_init__(self) -> None:
        """A table whose own default breaks its range is a typo: refused when the table loads."""
        if (self.low is None) != (self.high is None):
            raise ValueError(f"{self.name}: give both low and high, or neither")
        for value in (self.default, *self.per_scenario.values()):
            reason = self.check(value)
            if type(value) is not type(self.default):
                reason = (
                    f"{self.name}: per-scenario {value!r} is not a {type(self.default).__name__}"
                )
            if reason:
                raise ValueError(f"default of {reason}")

    @property
    def is_float(self) -> bool:
        return isinstance(self.default, float)

    @property
    def is_int(self) -> bool:
        return isinstance(self.default, int) and not isinstance(self.default, bool)

    def default_for(self, scenario: str | None = None) -> Value:
        """The default in `scenario` (the plain default when it has none of its own)."""
        return self.per_scenario.get(scenario, self.default)

    def check(self, value: object) -> str | None:
        """Reason the value is invalid, or None; an integer is taken for a float."""
        kind = type(self.default)
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if type(value) is not kind:
            return f"{self.name}: expected {kind.__name__}, got {type(value).__name__}"
        if kind is float and not math.isfinite(value):
            return f"{self.name}: must be finite, got {value}"
        if self.choices and value not in self.choices:
            return f"{self.name}: must be one of {', '.join(self.choices)}, got '{value}'"
        if self.low is not None and value < self.low:
            return f"{self.name}: {value} is below the minimum {self.low}"
        if self.high is not None and value > self.high:
            return f"{self.name}: {value} is above the maximum {self.high}"
        return None

    def allowed(self) -> str:
        """What the parameter accepts, in words, for a refusal naming it."""
        if self.choices:
            return "one of " + ", ".join(self.choices)
        if self.low is not None and self.is_float:
            return f"a number in [{self.low:g}, {self.high:g}]"
        if self.low is not None and self.is_int:
            return f"an integer in [{int(self.low)}, {int(self.high)}]"
        kinds = {bool: "true or false", int: "an integer", float: "a number", str: "a string"}
        return kinds[type(self.default)]
