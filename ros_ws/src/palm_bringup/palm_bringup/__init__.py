"""Bringup for palm pickup: starts the node graph of a scenario as child processes, records a bag,
runs a trial and prints its summary."""
