# refining_policy node, corner scenario (bringup loads this, then palm_bringup's corner.yaml).
refining_policy:
  ros__parameters:
    scenario: corner
    region_radius: 2.5
    standoff: 0.75
    reach_radius: 0.9
    front_angle: 3.141592653589793
    robot_half_width: 0.25
    box_size_x: 0.16
    box_size_y: 0.16
    box_size_z: 0.12
    # execute_plan drives the base (PUSH at plan_base_speed 0.03 m/s, plus the force offset), and
    # the corner table's later domains include the at-pose predicates: loosened by the hysteresis
    # (x 1.5) these must still hold while the plan pushes (docs/policy.md, corner section).
    stopped_speed: 0.05
    pose_tolerance: 0.10
