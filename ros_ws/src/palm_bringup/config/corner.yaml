# The 'corner' scenario (palm paper): the one parameter file of every node. The bringup starts each
# node with it; by hand: ros2 run <package> <executable> --ros-args --params-file
# $(ros2 pkg prefix palm_bringup)/share/palm_bringup/config/corner.yaml
# Parameters, ranges and meanings: docs/simulator.md, docs/policy.md, docs/controller.md,
# docs/planner.md. The real-time factor is the simulator's own default (8x).
/**:
  ros__parameters:
    use_sim_time: true
    scenario: corner
    # The task, written once: every node reads the quantities it uses under these names.
    # Box and frictions are the palm planner's reference task (0.16 x 0.12 m, 0.5 kg, mu
    # wall/floor/palm 0.1/0.5/0.2). Deviation from the palm paper (docs/planner.md "Reaching the
    # start physically"): the box starts tilted 15 deg in the corner, resting on two low chocks
    # beside the palm's path, because no single-palm procedure tips a flat 16 x 12 cm box on this
    # floor; it is 0.34 m across (not 0.16) so the chocks (placed from the box: 2 cm inside its
    # sides, 0.64 of its bottom face's run from the wall, 0.13 m for this box) leave the 0.20 m
    # palm 3.75 cm of lateral margin. Other boxes: within palm_common.corner_box's supported
    # ranges (width 0.16-0.20, across 0.32-0.40, height 0.10-0.14 m, mass 0.3-0.8 kg); every node
    # refuses one outside them at start (docs/planner.md "Box sizes").
    box_size_x: 0.16
    box_size_y: 0.34
    box_size_z: 0.12
    box_mass: 0.5
    box_tilt: 0.2618
    box_wall_gap: 0.0
    box_chock_position: 0.64
    wall_x: 2.5
    wall_friction: 0.1
    floor_friction: 0.5
    palm_friction: 0.2
sim_bridge:
  ros__parameters:
    seed: 0
    start_distance: 2.25
refining_policy:
  ros__parameters:
    region_radius: 1.7
    standoff: 0.75
    reach_radius: 0.9
    front_angle: 3.141592653589793
    robot_half_width: 0.25
    # The single palm's touch (1.5 N kept by the corner guarded move) falls to about 0.85 N in a
    # PUSH's first instants, so the platform's 0.5 N release would end the contact; 0.2 N is 4
    # sigma of the sensor noise, and a contact is released only after contact_release_time below it.
    contact_release: 0.2
    # As on the platform: sim-time timeouts long enough for a process descheduled under load.
    sensor_timeout: 4.0
    controller_timeout: 10.0
    # guarded_move (base creeping, heading kept: the guarded move drives itself) is entered only
    # once the controller has reported the approach's turn-drive-turn at its goal: a base stopped
    # short by a stalled controller would otherwise resume its turn inside guarded_move.
    await_arrival: true
    # The guarded move's set phase lifts the arm to the approach height at its joint rate, which
    # takes up to about 25 s sim from a low start on a first edge target far off.
    timeout_guarded_move: 60.0
