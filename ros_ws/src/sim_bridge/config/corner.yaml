# sim_bridge parameters for the corner scenario (palm paper). Every parameter, its range and
# meaning: docs/simulator.md. Box and frictions are the palm planner's reference task
# (palm_planner Task: 0.16 x 0.12 m, 0.5 kg, mu wall/floor/palm 0.1/0.5/0.2). Geometry, friction and start-pose values apply at /sim/reset.
# Deviation from the palm paper (docs/planner.md "Reaching the start physically"): the box starts
# tilted 15 deg in the corner, resting on two low chocks beside the palm's path, because no single-
# palm procedure tips a flat 16 x 12 cm box on this floor; it is 0.34 m across (not 0.16) so the
# chocks (0.1375-0.1625 m off its centre line) leave the 0.20 m palm 3.75 cm of lateral margin.
sim_bridge:
  ros__parameters:
    scenario: corner
    seed: 0
    wall_x: 2.5
    box_size_x: 0.16
    box_size_y: 0.34
    box_size_z: 0.12
    box_mass: 0.5
    box_wall_gap: 0.0
    box_tilt: 0.2618
    box_chock_distance: 0.13
    box_chock_offset: 0.15
    wall_friction: 0.1
    floor_friction: 0.5
    palm_friction: 0.2
    start_distance: 2.25
