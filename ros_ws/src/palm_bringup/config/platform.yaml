# The 'platform' scenario (refinement paper): the one parameter file of every node. The bringup starts each
# node with it; by hand: ros2 run <package> <executable> --ros-args --params-file
# $(ros2 pkg prefix palm_bringup)/share/palm_bringup/config/platform.yaml
# Parameters, ranges and meanings: docs/simulator.md, docs/policy.md, docs/controller.md,
# docs/planner.md. The real-time factor is the simulator's own default (8x).
/**:
  ros__parameters:
    use_sim_time: true
    scenario: platform
    # The task, written once: every node reads the quantities it uses under these names.
    # The refinement paper's 8 x 8 x 11 inch box on a raised platform.
    box_size_x: 0.2032
    box_size_y: 0.2032
    box_size_z: 0.2794
    box_mass: 1.0
    platform_x: 2.5
    platform_height: 0.75
    box_edge_offset: 0.15
    platform_friction: 0.5
    palm_friction: 1.0
sim_bridge:
  ros__parameters:
    seed: 0
    obstacle_count: 3
    palm_pad_stiffness: 1500.0
    palm_pad_damping: 80.0
    start_distance: 2.25
refining_policy:
  ros__parameters:
    # The simulator's floor obstacles lie 1.2-2.0 m from the box, inside the paper's 2.5 m: the
    # obstacle-aware approach_region runs until 1.7 m, 0.2 m before its path's goal (the via pose
    # 1.5 m in front, reached along the front axis), so turn-drive-turn (which ignores obstacles)
    # only covers the last 0.2-0.4 m to the via pose and the clear stretch in front of the box.
    # (At 1.6 m the path follower's 0.1 m goal tolerance could stop the base on the boundary.)
    region_radius: 1.7
    via_distance: 1.5
    far_radius: 1.8
    # The arms' home pose holds the palms 0.54 m ahead of the base: standing 0.8 m from the box
    # centre keeps them in front of it, so `reach` (not the base) brings them beside it.
    standoff: 0.8
    reach_radius: 0.9
    palm_radius: 0.075
    pose_tolerance: 0.05
    # reach begins only once the controller has reported the turn-drive-turn goal (2 cm) reached:
    # a base stopped inside the 5 cm by a stalled controller may still have driving to do
    # (docs/policy.md "A stop must be seen").
    await_arrival: true
    heading_tolerance: 0.05
    front_angle: 3.141592653589793
    # Obstacles are grown by the base's circumscribed radius (0.6 x 0.5 m base: 0.39 m) plus 3 cm,
    # so a path outside the grown obstacles cannot touch them whatever the heading.
    robot_half_width: 0.42
    # Sim-time timeouts long enough for a process descheduled on a loaded machine: at a high
    # real-time factor a wall-time stall of a fraction of a second is seconds of sim time, and
    # a silence of that length is not a lost stream (docs/policy.md).
    sensor_timeout: 4.0
    controller_timeout: 10.0
    # Reach and guarded moves take 5-15 s sim on a quiet machine and up to twice that when the
    # controller runs late under load (docs/policy.md).
    timeout_reach: 60.0
    timeout_guarded_move: 60.0
