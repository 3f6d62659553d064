# sim_bridge parameters for the platform scenario (refinement paper). Every parameter, its range
# and meaning: docs/simulator.md. Geometry, friction and start-pose values apply at /sim/reset.
sim_bridge:
  ros__parameters:
    scenario: platform
    seed: 0
    box_size_x: 0.2032
    box_size_y: 0.2032
    box_size_z: 0.2794
    box_mass: 1.0
    platform_x: 2.5
    platform_height: 0.75
    box_edge_offset: 0.15
    obstacle_count: 3
    platform_friction: 0.5
    palm_friction: 1.0
    palm_pad_stiffness: 1500.0
    palm_pad_damping: 80.0
    start_distance: 2.25
