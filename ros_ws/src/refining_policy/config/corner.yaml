# refining_policy node, corner scenario (bringup loads this, then palm_bringup's corner.yaml).
refining_policy:
  ros__parameters:
    scenario: corner
    region_radius: 1.7
    standoff: 0.75
    reach_radius: 0.9
    front_angle: 3.141592653589793
    robot_half_width: 0.25
    box_size_x: 0.16
    box_size_y: 0.34
    box_size_z: 0.12
    # The single palm's touch (1.5 N kept by the corner guarded move, ~0.85 N at its lowest in a PUSH's
    # first instants) dipped below the default 0.5 N release under heavy load, and the policy fell
    # back to guarded_move (docs/policy.md "Corner trials"); 0.2 N is 4 sigma of the sensor noise.
    contact_release: 0.2
    # (and, as on the platform, only after contact_release_time, 0.3 s, below it: docs/policy.md)
    # As on the platform (config/platform.yaml): sim-time timeouts long enough for a policy process
    # descheduled on a loaded machine; 2 s ended 1 of 20 corner trials as "no odom data for 2.4 s".
    sensor_timeout: 4.0
    controller_timeout: 10.0
    # guarded_move (base creeping, heading kept, no position: the guarded move drives itself) is
    # entered only once the controller has reported the approach's turn-drive-turn at its goal:
    # seed 10 (session 3) began it on a base the simulator had stopped under a stalled controller
    # 8 cm short, and the resumed turn (0.58 rad/s) left it again (docs/policy.md "Corner trials").
    await_arrival: true
    # The guarded move's set phase lifts the arm to the approach height at its joint rate; started
    # low and on a first edge target 0.6 m off it took 22 s sim, and 30 s ended 2 of 20 corner
    # trials in session 3's final run (load 13). As on the platform: 60 s.
    timeout_guarded_move: 60.0
