"""Quasistatic multi-contact mechanics of the palm paper, the A* palm pickup planner and the
plan_pickup node."""
