<?xml version="1.0"?>
<!--
  SEIKO TT3000 SCARA, as modelled in Section 5 of Wang & Cheah (eq. 58).
  Joint 1 is prismatic along z and carries the whole arm; joints 2 and 3 are
  revolute about z. Link masses are point masses at the link ends (zero
  rotational inertia), so that Pinocchio's M(q) and V(q, qdot) equal eq. 58
  exactly. Every number here is an assumption: see ASSUMPTIONS.md.
    m1 = 15 kg (z carriage), m2 = 10 kg (at the end of link 2),
    m3 = 5 kg (at the end of link 3: link, wrist, force sensor, ball)
    a2 = 0.35 m, a3 = 0.30 m
-->
<robot name="tt3000">
  <material name="base_grey"><color rgba="0.35 0.35 0.38 1"/></material>
  <material name="carriage_blue"><color rgba="0.15 0.35 0.75 1"/></material>
  <material name="arm_orange"><color rgba="0.95 0.55 0.10 1"/></material>
  <material name="forearm_yellow"><color rgba="0.95 0.80 0.15 1"/></material>
  <material name="sensor_black"><color rgba="0.10 0.10 0.10 1"/></material>
  <material name="ball_steel"><color rgba="0.80 0.80 0.85 1"/></material>

  <link name="base">
    <visual>
      <origin xyz="0 0 0.30" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.60"/></geometry>
      <material name="base_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.015" rpy="0 0 0"/>
      <geometry><box size="0.30 0.30 0.03"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>

  <!-- Joint 1: prismatic z. q1 = 0 puts the arm at 0.55 m above the base plate. -->
  <joint name="joint1" type="prismatic">
    <parent link="base"/>
    <child link="carriage"/>
    <origin xyz="0 0 0.55" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.20" upper="0.05" effort="2000" velocity="0.5"/>
  </joint>

  <link name="carriage">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="15.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.18 0.18 0.10"/></geometry>
      <material name="carriage_blue"/>
    </visual>
  </link>

  <!-- Joint 2: revolute about z at the carriage. -->
  <joint name="joint2" type="revolute">
    <parent link="carriage"/>
    <child link="link2"/>
    <origin xyz="0 0 0.07" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96" upper="2.96" effort="300" velocity="3.0"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.35 0 0" rpy="0 0 0"/>
      <mass value="10.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.175 0 0" rpy="0 0 0"/>
      <geometry><box size="0.35 0.09 0.05"/></geometry>
      <material name="arm_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.06"/></geometry>
      <material name="arm_orange"/>
    </visual>
  </link>

  <!-- Joint 3: revolute about z at the end of link 2 (a2 = 0.35 m). -->
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.35 0 0.05" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.50" upper="2.50" effort="150" velocity="4.0"/>
  </joint>

  <link name="link3">
    <inertial>
      <origin xyz="0.30 0 0" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0 0" rpy="0 0 0"/>
      <geometry><box size="0.30 0.07 0.04"/></geometry>
      <material name="forearm_yellow"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.05"/></geometry>
      <material name="forearm_yellow"/>
    </visual>
  </link>

  <!-- Lord force sensor under the end of link 3 (a3 = 0.30 m), then the steel ball. -->
  <joint name="force_sensor_mount" type="fixed">
    <parent link="link3"/>
    <child link="force_sensor"/>
    <origin xyz="0.30 0 -0.05" rpy="0 0 0"/>
  </joint>

  <link name="force_sensor">
    <visual>
      <origin xyz="0 0 0.015" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.03"/></geometry>
      <material name="sensor_black"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.035" rpy="0 0 0"/>
      <geometry><cylinder radius="0.008" length="0.07"/></geometry>
      <material name="sensor_black"/>
    </visual>
  </link>

  <joint name="ball_tip_mount" type="fixed">
    <parent link="force_sensor"/>
    <child link="ball_tip"/>
    <origin xyz="0 0 -0.08" rpy="0 0 0"/>
  </joint>

  <link name="ball_tip">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
      <material name="ball_steel"/>
    </visual>
  </link>
</robot>
