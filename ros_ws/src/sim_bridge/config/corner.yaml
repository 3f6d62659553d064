# sim_bridge parameters for the corner scenario (palm paper). Every parameter, its range and
# meaning: docs/simulator.md. Box and frictions are the palm planner's reference task
# (palm_planner Task: 0.16 x 0.12 m, 0.5 kg, mu wall/floor/palm 0.1/0.5/0.2). Geometry, friction and start-pose values apply at /sim/reset.
sim_bridge:
  ros__parameters:
    scenario: corner
    seed: 0
    real_time_factor: 5.0
    clock_rate: 100.0
    joint_state_rate: 100.0
    odom_rate: 50.0
    scan_rate: 10.0
    detection_rate: 5.0
    wrench_rate: 50.0
    ground_truth_rate: 50.0
    wall_x: 2.5
    box_size_x: 0.16
    box_size_y: 0.16
    box_size_z: 0.12
    box_mass: 0.5
    box_wall_gap: 0.0
    box_tilt: 0.0
    wall_friction: 0.1
    floor_friction: 0.5
    palm_friction: 0.2
    start_distance: 2.25
