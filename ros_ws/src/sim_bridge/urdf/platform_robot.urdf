<?xml version="1.0"?>
<!-- platform robot: differential-drive base, torso, two 6-joint arms ending in flat palms with
     heel and fingertip contact-sensing links (refinement paper, Robonaut on a mobile base).
     base_link origin on the ground between the wheels; x forward, y left, z up. At zero joint
     angles both arms point straight forward from the shoulders and the palm faces (+z of
     <side>_palm_link) point inward, toward each other; +x of the palm runs heel to tips. -->
<robot name="platform_robot">
  <material name="grey"><color rgba="0.55 0.55 0.6 1"/></material>
  <material name="dark"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="white"><color rgba="0.9 0.9 0.9 1"/></material>
  <material name="gold"><color rgba="0.85 0.65 0.2 1"/></material>
  <link name="base_link">
    <inertial><origin xyz="0 0 0.30"/><mass value="70.0"/><inertia ixx="3.55833" ixy="0" ixz="0" iyy="4.2" iyz="0" izz="3.55833"/></inertial>
    <visual><origin xyz="0 0 0.185"/><geometry><box size="0.6 0.5 0.25"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0.185"/><geometry><box size="0.6 0.5 0.25"/></geometry></collision>
    <visual><origin xyz="0 0 0.66"/><geometry><box size="0.2 0.3 0.70"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.66"/><geometry><box size="0.2 0.3 0.70"/></geometry></collision>
    <visual><origin xyz="0.02 0 1.2"/><geometry><box size="0.16 0.16 0.18"/></geometry><material name="gold"/></visual>
  </link>
  <link name="front_caster_link"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual><geometry><sphere radius="0.03"/></geometry><material name="dark"/></visual>
    <collision><geometry><sphere radius="0.029"/></geometry></collision>
    <contact><lateral_friction value="0.0"/><rolling_friction value="0.0"/><spinning_friction value="0.0"/></contact>
  </link>
  <joint name="front_caster_joint" type="fixed"><parent link="base_link"/><child link="front_caster_link"/><origin xyz="0.25 0 0.03"/></joint>
  <link name="rear_caster_link"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual><geometry><sphere radius="0.03"/></geometry><material name="dark"/></visual>
    <collision><geometry><sphere radius="0.029"/></geometry></collision>
    <contact><lateral_friction value="0.0"/><rolling_friction value="0.0"/><spinning_friction value="0.0"/></contact>
  </link>
  <joint name="rear_caster_joint" type="fixed"><parent link="base_link"/><child link="rear_caster_link"/><origin xyz="-0.25 0 0.03"/></joint>
  <!-- Wheel collisions are spheres of the wheel radius and the casters' collision spheres sit
       1 mm above the floor (docs/simulator.md "Wheels"): PyBullet turns a URDF cylinder into a
       convex hull that rolls about 2 % farther per turn than its radius says, and four rigid
       contacts at one height let the casters take the weight off the wheels. -->
  <link name="left_wheel_link">
    <inertial><mass value="1.5"/><inertia ixx="0.004" ixy="0" ixz="0" iyy="0.0075" iyz="0" izz="0.004"/></inertial>
    <visual><origin rpy="1.5707963 0 0"/><geometry><cylinder radius="0.1" length="0.06"/></geometry><material name="dark"/></visual>
    <collision><geometry><sphere radius="0.1"/></geometry></collision>
    <contact><lateral_friction value="2.0"/><rolling_friction value="0.0"/><spinning_friction value="0.0"/></contact>
  </link>
  <joint name="left_wheel_joint" type="continuous"><parent link="base_link"/><child link="left_wheel_link"/>
    <origin xyz="0 0.29 0.1"/><axis xyz="0 1 0"/><limit effort="60.0" velocity="15.0"/></joint>
  <link name="right_wheel_link">
    <inertial><mass value="1.5"/><inertia ixx="0.004" ixy="0" ixz="0" iyy="0.0075" iyz="0" izz="0.004"/></inertial>
    <visual><origin rpy="1.5707963 0 0"/><geometry><cylinder radius="0.1" length="0.06"/></geometry><material name="dark"/></visual>
    <collision><geometry><sphere radius="0.1"/></geometry></collision>
    <contact><lateral_friction value="2.0"/><rolling_friction value="0.0"/><spinning_friction value="0.0"/></contact>
  </link>
  <joint name="right_wheel_joint" type="continuous"><parent link="base_link"/><child link="right_wheel_link"/>
    <origin xyz="0 -0.29 0.1"/><axis xyz="0 1 0"/><limit effort="60.0" velocity="15.0"/></joint>
  <link name="laser_link"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial><visual><geometry><cylinder radius="0.03" length="0.05"/></geometry><material name="dark"/></visual></link>
  <joint name="laser_joint" type="fixed"><parent link="base_link"/><child link="laser_link"/><origin xyz="0.26 0 0.35"/></joint>
  <link name="camera_link"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
  <joint name="camera_joint" type="fixed"><parent link="base_link"/><child link="camera_link"/><origin xyz="0.1 0 1.2"/></joint>
  <link name="left_shoulder_pitch_link"><inertial><mass value="0.2"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
  <joint name="left_shoulder_pitch_joint" type="revolute"><parent link="base_link"/><child link="left_shoulder_pitch_link"/>
    <origin xyz="0.12 0.22 1.05"/><axis xyz="0 -1 0"/>
    <limit lower="-2.0" upper="1.6" effort="150.0" velocity="1.5"/><dynamics damping="1.0"/></joint>
  <link name="left_shoulder_roll_link"><inertial><mass value="0.2"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
  <joint name="left_shoulder_roll_joint" type="revolute"><parent link="left_shoulder_pitch_link"/><child link="left_shoulder_roll_link"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.9" upper="1.3" effort="100.0" velocity="1.5"/><dynamics damping="1.0"/></joint>
  <link name="left_upper_arm_link"><inertial><origin xyz="0.2 0 0"/><mass value="2.0"/><inertia ixx="0.00213333" ixy="0" ixz="0" iyy="0.0277333" iyz="0" izz="0.0277333"/></inertial>
    <visual><origin xyz="0.2 0 0" rpy="0 1.5707963 0"/><geometry><cylinder radius="0.045" length="0.4"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0.2 0 0" rpy="0 1.5707963 0"/><geometry><cylinder radius="0.04" length="0.34"/></geometry></collision></link>
  <joint name="left_shoulder_yaw_joint" type="revolute"><parent link="left_shoulder_roll_link"/><child link="left_upper_arm_link"/>
    <origin xyz="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-1.6" upper="1.6" effort="60.0" velocity="2.0"/><dynamics damping="1.0"/></joint>
  <link name="left_forearm_link"><inertial><origin xyz="0.2 0 0"/><mass value="1.5"/><inertia ixx="0.001225" ixy="0" ixz="0" iyy="0.0206125" iyz="0" izz="0.0206125"/></inertial>
    <visual><origin xyz="0.2 0 0" rpy="0 1.5707963 0"/><geometry><cylinder radius="0.038" length="0.4"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0.2 0 0" rpy="0 1.5707963 0"/><geometry><cylinder radius="0.033" length="0.34"/></geometry></collision></link>
  <joint name="left_elbow_joint" type="revolute"><parent link="left_upper_arm_link"/><child link="left_forearm_link"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-0.1" upper="2.6" effort="100.0" velocity="2.0"/><dynamics damping="1.0"/></joint>
  <link name="left_wrist_pitch_link"><inertial><mass value="0.2"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
  <joint name="left_wrist_pitch_joint" type="revolute"><parent link="left_forearm_link"/><child link="left_wrist_pitch_link"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1.6" upper="1.6" effort="40.0" velocity="2.5"/><dynamics damping="1.0"/></joint>
  <link name="left_wrist_link"><inertial><origin xyz="0.02 0 0"/><mass value="0.3"/><inertia ixx="2e-4" ixy="0" ixz="0" iyy="2e-4" iyz="0" izz="2e-4"/></inertial>
    <visual><origin xyz="0.02 0 0"/><geometry><box size="0.04 0.05 0.05"/></geometry><material name="gold"/></visual></link>
  <joint name="left_wrist_yaw_joint" type="revolute"><parent link="left_wrist_pitch_link"/><child link="left_wrist_link"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.6" upper="1.6" effort="40.0" velocity="2.5"/><dynamics damping="1.0"/></joint>
  <link name="left_palm_link"><inertial><mass value="0.05"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial></link>
  <joint name="left_palm_joint" type="fixed"><parent link="left_wrist_link"/><child link="left_palm_link"/>
    <origin xyz="0.14 0 0" rpy="1.5707963 0 0"/></joint>
  <link name="left_palm_heel_link"><inertial><origin xyz="0 0 -0.0075"/><mass value="0.25"/><inertia ixx="0.000304687" ixy="0" ixz="0" iyy="0.000213021" iyz="0" izz="0.000508333"/></inertial>
    <visual><origin xyz="0 0 -0.0075"/><geometry><box size="0.10 0.12 0.015"/></geometry><material name="gold"/></visual>
    <collision><origin xyz="0 0 -0.0075"/><geometry><box size="0.10 0.12 0.015"/></geometry></collision></link>
  <joint name="left_palm_heel_joint" type="fixed"><parent link="left_palm_link"/><child link="left_palm_heel_link"/><origin xyz="-0.05 0 0"/></joint>
  <link name="left_palm_tips_link"><inertial><origin xyz="0 0 -0.0075"/><mass value="0.25"/><inertia ixx="0.000304687" ixy="0" ixz="0" iyy="0.000213021" iyz="0" izz="0.000508333"/></inertial>
    <visual><origin xyz="0 0 -0.0075"/><geometry><box size="0.10 0.12 0.015"/></geometry><material name="gold"/></visual>
    <collision><origin xyz="0 0 -0.0075"/><geometry><box size="0.10 0.12 0.015"/></geometry></collision></link>
  <joint name="left_palm_tips_joint" type="fixed"><parent link="left_palm_link"/><child link="left_palm_tips_link"/><origin xyz="0.05 0 0"/></joint>
  <link name="right_shoulder_pitch_link"><inertial><mass value="0.2"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
  <joint name="right_shoulder_pitch_joint" type="revolute"><parent link="base_link"/><child link="right_shoulder_pitch_link"/>
    <origin xyz="0.12 -0.22 1.05"/><axis xyz="0 -1 0"/>
    <limit lower="-2.0" upper="1.6" effort="150.0" velocity="1.5"/><dynamics damping="1.0"/></joint>
  <link name="right_shoulder_roll_link"><inertial><mass value="0.2"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
  <joint name="right_shoulder_roll_joint" type="revolute"><parent link="right_shoulder_pitch_link"/><child link="right_shoulder_roll_link"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 -1"/>
    <limit lower="-0.9" upper="1.3" effort="100.0" velocity="1.5"/><dynamics damping="1.0"/></joint>
  <link name="right_upper_arm_link"><inertial><origin xyz="0.2 0 0"/><mass value="2.0"/><inertia ixx="0.00213333" ixy="0" ixz="0" iyy="0.0277333" iyz="0" izz="0.0277333"/></inertial>
    <visual><origin xyz="0.2 0 0" rpy="0 1.5707963 0"/><geometry><cylinder radius="0.045" length="0.4"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0.2 0 0" rpy="0 1.5707963 0"/><geometry><cylinder radius="0.04" length="0.34"/></geometry></collision></link>
  <joint name="right_shoulder_yaw_joint" type="revolute"><parent link="right_shoulder_roll_link"/><child link="right_upper_arm_link"/>
    <origin xyz="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-1.6" upper="1.6" effort="60.0" velocity="2.0"/><dynamics damping="1.0"/></joint>
  <link name="right_forearm_link"><inertial><origin xyz="0.2 0 0"/><mass value="1.5"/><inertia ixx="0.001225" ixy="0" ixz="0" iyy="0.0206125" iyz="0" izz="0.0206125"/></inertial>
    <visual><origin xyz="0.2 0 0" rpy="0 1.5707963 0"/><geometry><cylinder radius="0.038" length="0.4"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0.2 0 0" rpy="0 1.5707963 0"/><geometry><cylinder radius="0.033" length="0.34"/></geometry></collision></link>
  <joint name="right_elbow_joint" type="revolute"><parent link="right_upper_arm_link"/><child link="right_forearm_link"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-0.1" upper="2.6" effort="100.0" velocity="2.0"/><dynamics damping="1.0"/></joint>
  <link name="right_wrist_pitch_link"><inertial><mass value="0.2"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
  <joint name="right_wrist_pitch_joint" type="revolute"><parent link="right_forearm_link"/><child link="right_wrist_pitch_link"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1.6" upper="1.6" effort="40.0" velocity="2.5"/><dynamics damping="1.0"/></joint>
  <link name="right_wrist_link"><inertial><origin xyz="0.02 0 0"/><mass value="0.3"/><inertia ixx="2e-4" ixy="0" ixz="0" iyy="2e-4" iyz="0" izz="2e-4"/></inertial>
    <visual><origin xyz="0.02 0 0"/><geometry><box size="0.04 0.05 0.05"/></geometry><material name="gold"/></visual></link>
  <joint name="right_wrist_yaw_joint" type="revolute"><parent link="right_wrist_pitch_link"/><child link="right_wrist_link"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 -1"/>
    <limit lower="-1.6" upper="1.6" effort="40.0" velocity="2.5"/><dynamics damping="1.0"/></joint>
  <link name="right_palm_link"><inertial><mass value="0.05"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial></link>
  <joint name="right_palm_joint" type="fixed"><parent link="right_wrist_link"/><child link="right_palm_link"/>
    <origin xyz="0.14 0 0" rpy="-1.5707963 0 0"/></joint>
  <link name="right_palm_heel_link"><inertial><origin xyz="0 0 -0.0075"/><mass value="0.25"/><inertia ixx="0.000304687" ixy="0" ixz="0" iyy="0.000213021" iyz="0" izz="0.000508333"/></inertial>
    <visual><origin xyz="0 0 -0.0075"/><geometry><box size="0.10 0.12 0.015"/></geometry><material name="gold"/></visual>
    <collision><origin xyz="0 0 -0.0075"/><geometry><box size="0.10 0.12 0.015"/></geometry></collision></link>
  <joint name="right_palm_heel_joint" type="fixed"><parent link="right_palm_link"/><child link="right_palm_heel_link"/><origin xyz="-0.05 0 0"/></joint>
  <link name="right_palm_tips_link"><inertial><origin xyz="0 0 -0.0075"/><mass value="0.25"/><inertia ixx="0.000304687" ixy="0" ixz="0" iyy="0.000213021" iyz="0" izz="0.000508333"/></inertial>
    <visual><origin xyz="0 0 -0.0075"/><geometry><box size="0.10 0.12 0.015"/></geometry><material name="gold"/></visual>
    <collision><origin xyz="0 0 -0.0075"/><geometry><box size="0.10 0.12 0.015"/></geometry></collision></link>
  <joint name="right_palm_tips_joint" type="fixed"><parent link="right_palm_link"/><child link="right_palm_tips_link"/><origin xyz="0.05 0 0"/></joint>
</robot>
