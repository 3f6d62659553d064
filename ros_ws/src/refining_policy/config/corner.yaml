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
