"""Refining sequence of controllers (move-to-grasp): control-basis force/position controllers,
navigation and the refining-policy state machine."""
