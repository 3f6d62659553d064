# refining_policy node, platform scenario (bringup loads this, then palm_bringup's platform.yaml).
refining_policy:
  ros__parameters:
    scenario: platform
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
    # a base stopped inside the 5 cm by a stalled controller still had driving to do (seed 11,
    # docs/policy.md "A stop must be seen").
    await_arrival: true
    heading_tolerance: 0.05
    front_angle: 3.141592653589793
    # Obstacles are grown by the base's circumscribed radius (0.6 x 0.5 m base: 0.39 m) plus 3 cm,
    # so a path outside the grown obstacles cannot touch them whatever the heading.
    robot_half_width: 0.42
    # 4 s of sim time is 1.3 s wall at the trials' RTF 3: on the loaded 2-core machine the policy
    # process was descheduled long enough for 2 s (0.7 s wall) to end a trial as "no scan data".
    sensor_timeout: 4.0
    # Likewise for /controller/status (20 Hz sim): 3 s ended a trial in guarded_move at load 15,
    # and 5 s (1.7 s wall at 3x) 1-2 of 20 at load 13-19: the bags show the controller's output
    # silent for up to 4.2 s sim in session 2 and 6.5 s in session 3 (docs/policy.md).
    controller_timeout: 10.0
    # Under load (load average 15-28 from parallel trials) the controller runs a fraction of its
    # sim-time cycles and the arms move slower in sim time: reach and guarded moves that take
    # 5-15 s on a quiet machine took 20-35 s; 30 s ended 7 of 20 trials there (docs/policy.md).
    timeout_reach: 60.0
    timeout_guarded_move: 60.0
