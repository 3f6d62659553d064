<?xml version="1.0"?>
<!-- corner robot: differential-drive base with a parallel-arm palm manipulator (palm paper).
     base_link origin on the ground between the wheels; x forward, y left, z up.
     The parallel linkage is modelled as arm_joint, arm_coupler_joint (mimic, multiplier -1:
     the coupler stays parallel to the base) and palm_joint on the coupler, so palm_joint is the
     palm's absolute pitch from horizontal (positive tilts the tips up). -->
<robot name="corner_robot">
  <material name="grey"><color rgba="0.5 0.5 0.55 1"/></material>
  <material name="dark"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="orange"><color rgba="0.9 0.5 0.1 1"/></material>

  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.09"/>
      <mass value="25.0"/>
      <inertia ixx="0.2175" ixy="0" ixz="0" iyy="0.3" iyz="0" izz="0.4575"/>
    </inertial>
    <visual><origin xyz="0 0 0.09"/><geometry><box size="0.36 0.30 0.12"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0.09"/><geometry><box size="0.36 0.30 0.12"/></geometry></collision>
    <!-- shoulder mount from the chassis top (z = 0.15) up to the shoulder axis (z = 0.22) -->
    <visual><origin xyz="0.12 0 0.185"/><geometry><box size="0.06 0.10 0.07"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0.12 0 0.185"/><geometry><box size="0.06 0.10 0.07"/></geometry></collision>
  </link>

  <!-- frictionless casters, front and back: the visual touches the ground, the collision is 1 mm above it -->
  <link name="front_caster_link">
    <inertial><mass value="0.1"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
    <visual><geometry><sphere radius="0.015"/></geometry><material name="dark"/></visual>
    <collision><geometry><sphere radius="0.014"/></geometry></collision>
    <contact><lateral_friction value="0.0"/><rolling_friction value="0.0"/><spinning_friction value="0.0"/></contact>
  </link>
  <joint name="front_caster_joint" type="fixed">
    <parent link="base_link"/><child link="front_caster_link"/><origin xyz="0.15 0 0.015"/>
  </joint>
  <link name="rear_caster_link">
    <inertial><mass value="0.1"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
    <visual><geometry><sphere radius="0.015"/></geometry><material name="dark"/></visual>
    <collision><geometry><sphere radius="0.014"/></geometry></collision>
    <contact><lateral_friction value="0.0"/><rolling_friction value="0.0"/><spinning_friction value="0.0"/></contact>
  </link>
  <joint name="rear_caster_joint" type="fixed">
    <parent link="base_link"/><child link="rear_caster_link"/><origin xyz="-0.15 0 0.015"/>
  </joint>

  <!-- Wheel collisions are spheres of the wheel radius and the casters' collision spheres sit
       1 mm above the floor (docs/simulator.md "Wheels"): PyBullet turns a URDF cylinder into a
       convex hull that rolls about 2 % farther per turn than its radius says, and four rigid
       contacts at one height let the casters take the weight off the wheels. -->
  <link name="left_wheel_link">
    <inertial><mass value="0.5"/><inertia ixx="3.8e-4" ixy="0" ixz="0" iyy="6.25e-4" iyz="0" izz="3.8e-4"/></inertial>
    <visual><origin rpy="1.5707963 0 0"/><geometry><cylinder radius="0.05" length="0.04"/></geometry><material name="dark"/></visual>
    <collision><geometry><sphere radius="0.05"/></geometry></collision>
    <contact><lateral_friction value="2.0"/><rolling_friction value="0.0"/><spinning_friction value="0.0"/></contact>
  </link>
  <joint name="left_wheel_joint" type="continuous">
    <parent link="base_link"/><child link="left_wheel_link"/><origin xyz="0 0.17 0.05"/>
    <axis xyz="0 1 0"/><limit effort="20.0" velocity="20.0"/>
  </joint>
  <link name="right_wheel_link">
    <inertial><mass value="0.5"/><inertia ixx="3.8e-4" ixy="0" ixz="0" iyy="6.25e-4" iyz="0" izz="3.8e-4"/></inertial>
    <visual><origin rpy="1.5707963 0 0"/><geometry><cylinder radius="0.05" length="0.04"/></geometry><material name="dark"/></visual>
    <collision><geometry><sphere radius="0.05"/></geometry></collision>
    <contact><lateral_friction value="2.0"/><rolling_friction value="0.0"/><spinning_friction value="0.0"/></contact>
  </link>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="base_link"/><child link="right_wheel_link"/><origin xyz="0 -0.17 0.05"/>
    <axis xyz="0 1 0"/><limit effort="20.0" velocity="20.0"/>
  </joint>

  <!-- laser scanner on the shoulder mount, above the chassis -->
  <link name="laser_link">
    <inertial><mass value="0.1"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
    <visual><geometry><cylinder radius="0.025" length="0.03"/></geometry><material name="dark"/></visual>
  </link>
  <joint name="laser_joint" type="fixed">
    <parent link="base_link"/><child link="laser_link"/><origin xyz="0.05 0 0.17"/>
  </joint>
  <link name="camera_link">
    <inertial><mass value="0.05"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
    <visual><geometry><box size="0.03 0.08 0.03"/></geometry><material name="dark"/></visual>
  </link>
  <joint name="camera_joint" type="fixed">
    <parent link="base_link"/><child link="camera_link"/><origin xyz="0.0 0 0.40"/>
  </joint>

  <!-- arm: 0.30 m from the shoulder to the palm pivot; visual only (the palm is the contact surface) -->
  <link name="arm_link">
    <inertial><origin xyz="0.15 0 0"/><mass value="1.0"/><inertia ixx="1e-3" ixy="0" ixz="0" iyy="7.6e-3" iyz="0" izz="7.6e-3"/></inertial>
    <visual><origin xyz="0.15 0.115 0"/><geometry><box size="0.30 0.02 0.03"/></geometry><material name="orange"/></visual>
    <visual><origin xyz="0.15 -0.115 0"/><geometry><box size="0.30 0.02 0.03"/></geometry><material name="orange"/></visual>
  </link>
  <joint name="arm_joint" type="revolute">
    <parent link="base_link"/><child link="arm_link"/><origin xyz="0.12 0 0.22"/>
    <axis xyz="0 -1 0"/><limit lower="-1.05" upper="1.05" effort="60.0" velocity="1.0"/>
    <dynamics damping="0.5"/>
  </joint>
  <!-- coupler inertia 3e-3 (not 1e-4): with 1e-4 Bullet's multibody solver could not enforce the
       palm_joint motor (the palm fell at 0.8 rad/s under a velocity target; position targets sagged
       3 deg under a 0.5 kg box). It stands for the parallelogram's second bar. -->
  <link name="arm_coupler_link">
    <inertial><mass value="0.1"/><inertia ixx="3e-3" ixy="0" ixz="0" iyy="3e-3" iyz="0" izz="3e-3"/></inertial>
    <visual><origin rpy="1.5707963 0 0"/><geometry><cylinder radius="0.015" length="0.25"/></geometry><material name="orange"/></visual>
  </link>
  <joint name="arm_coupler_joint" type="revolute">
    <parent link="arm_link"/><child link="arm_coupler_link"/><origin xyz="0.30 0 0"/>
    <axis xyz="0 -1 0"/><limit lower="-1.05" upper="1.05" effort="60.0" velocity="1.0"/>
    <mimic joint="arm_joint" multiplier="-1" offset="0"/>
  </joint>

  <!-- palm: the pivot at the heel; palm_link at the face centre, +z the face normal.
       sim_bridge.worlds.corner_urdf(offset) derives a variant with the pivot `offset` along the
       plate (on a bracket of that length on the level coupler, so at palm 0 the plate stays put):
       the palm paper's TILT-UP-first plan needs the pivot at the middle (docs/planner.md). -->
  <link name="palm_pivot_link">
    <inertial><mass value="0.05"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
  </link>
  <joint name="palm_joint" type="revolute">
    <parent link="arm_coupler_link"/><child link="palm_pivot_link"/><origin xyz="0 0 0"/>
    <axis xyz="0 -1 0"/><limit lower="-1.57" upper="1.57" effort="30.0" velocity="1.5"/>
    <dynamics damping="0.2"/>
  </joint>
  <link name="palm_link">
    <inertial><mass value="0.05"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
  </link>
  <joint name="palm_face_joint" type="fixed">
    <parent link="palm_pivot_link"/><child link="palm_link"/><origin xyz="0.12 0 0"/>
  </joint>
  <link name="palm_heel_link">
    <inertial><origin xyz="0 0 -0.006"/><mass value="0.3"/><inertia ixx="1e-3" ixy="0" ixz="0" iyy="3.6e-4" iyz="0" izz="1.36e-3"/></inertial>
    <visual><origin xyz="0 0 -0.006"/><geometry><box size="0.12 0.20 0.012"/></geometry><material name="orange"/></visual>
    <collision><origin xyz="0 0 -0.006"/><geometry><box size="0.12 0.20 0.012"/></geometry></collision>
  </link>
  <joint name="palm_heel_joint" type="fixed">
    <parent link="palm_link"/><child link="palm_heel_link"/><origin xyz="-0.06 0 0"/>
  </joint>
  <link name="palm_tips_link">
    <inertial><origin xyz="0 0 -0.006"/><mass value="0.3"/><inertia ixx="1e-3" ixy="0" ixz="0" iyy="3.6e-4" iyz="0" izz="1.36e-3"/></inertial>
    <visual><origin xyz="0 0 -0.006"/><geometry><box size="0.12 0.20 0.012"/></geometry><material name="orange"/></visual>
    <collision><origin xyz="0 0 -0.006"/><geometry><box size="0.12 0.20 0.012"/></geometry></collision>
  </link>
  <joint name="palm_tips_joint" type="fixed">
    <parent link="palm_link"/><child link="palm_tips_link"/><origin xyz="0.06 0 0"/>
  </joint>
</robot>
