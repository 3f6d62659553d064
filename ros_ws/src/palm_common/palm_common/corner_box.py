"""The boxes the corner pickup supports, in one place: every node of the corner scenario (the
simulator's chocked world, the planner, the policy) refuses a box outside these ranges at start,
with the same one-line reason, instead of failing a trial later.

The ranges are what the robot and the task's geometry allow and what the trials cover
(docs/planner.md "Box sizes"): the box leans 15 deg in the corner on two chocks, the palm
(0.20 m wide, 0.24 m long, its contact point put 3.3 cm high before the lift) goes under the
box's raised near edge between the chocks and lifts it onto itself.
"""

from __future__ import annotations

from collections.abc import Mapping

#: name: (low, high, unit, why the limits), inclusive
SUPPORTED: dict[str, tuple[float, float, str, str]] = {
    "box_size_x": (
        0.16,
        0.20,
        "m",
        "below it the raised near edge (box_size_x sin(tilt)) is within 7 mm of the palm's "
        "approach height (3.3 cm, the lowest its tips clear the floor at), and fewer touches "
        "have a plan; above it the trials do not cover",
    ),
    "box_size_y": (
        0.32,
        0.40,
        "m",
        "the chocks sit 2 cm inside the box's sides and must leave the 0.20 m palm 2.75 cm on "
        "each side; above it the trials do not cover",
    ),
    "box_size_z": (
        0.10,
        0.14,
        "m",
        "taller than about 0.9 box_size_x the planner finds plans from fewer touches; outside "
        "it the trials do not cover",
    ),
    "box_mass": (
        0.3,
        0.8,
        "kg",
        "lighter, the guarded move's 1.5 N touch lifts the box off its chocks; outside it the "
        "trials do not cover",
    ),
    "box_tilt": (
        0.24,
        0.28,
        "rad",
        "the chocks, the guarded move and the planned starts are made for the 15 deg lean",
    ),
}


def box_problem(values: Mapping[str, float]) -> str:
    """Why the box in `values` (any of SUPPORTED's names; others ignored) is outside the corner
    pickup's supported range, in one line ('' when it is inside)."""
    for name, (low, high, unit, why) in SUPPORTED.items():
        value = values.get(name)
        if value is not None and not low <= value <= high:
            return (
                f"{name} {value:g} {unit} is outside the corner pickup's supported range "
                f"{low:g}-{high:g} {unit}: {why} (palm_common.corner_box)"
            )
    return ""
