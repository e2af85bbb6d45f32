<?xml version="1.0"?>
<!--
  Trossen Robotics / Interbotix ReactorX-200 (RX-200), written for rx200-opt from the published
  geometry (Interbotix description and specification sheet). This file is the project's single
  source of truth for geometry, limits and inertia: code derives every number from it.

  Frames:
    world     the board frame of the ROB 550 report: origin on the board surface under the waist
              axis, +x to the robot's right, +y away from the robot, +z up. The robot faces +y at q = 0.
    base_link the Interbotix base frame (x forward), turned +90 deg about z from world.
    ee_grasp  the grasp point between the fingers, 0.172 m from the wrist_angle axis along the
              gripper (the report's calibrated d6); x along the approach, y along the finger travel.

  Joint names, axes and signs follow the Interbotix description (and so the servos and ROS).
  The fingers are fixed at a default opening (inner faces 0.060 m apart); the opening range is
  0.030 to 0.074 m (gripper_opening below). Collision geometry is made of primitives only.
-->
<robot name="rx200">
  <link name="world"/>

  <joint name="world_to_base" type="fixed">
    <parent link="world"/>
    <child link="base_link"/>
    <origin xyz="0 0 0" rpy="0 0 1.5707963267948966"/>
  </joint>

  <link name="base_link">
    <inertial>
      <origin xyz="-0.0100 0 0.0300" rpy="0 0 0"/>
      <mass value="0.766"/>
      <inertia ixx="0.00140" ixy="0" ixz="0" iyy="0.00150" iyz="0" izz="0.00250"/>
    </inertial>
    <collision name="base_body">
      <origin xyz="-0.0150 0 0.0320" rpy="0 0 0"/>
      <geometry><box size="0.1300 0.1100 0.0640"/></geometry>
    </collision>
  </link>

  <joint name="waist" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.06566" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141582653589793" upper="3.141582653589793" effort="8" velocity="3.141592653589793"/>
  </joint>

  <link name="shoulder_link">
    <inertial>
      <origin xyz="0 0 0.0120" rpy="0 0 0"/>
      <mass value="0.258"/>
      <inertia ixx="0.000140" ixy="0" ixz="0" iyy="0.000100" iyz="0" izz="0.000170"/>
    </inertial>
    <collision name="shoulder_body">
      <origin xyz="0 0 0.0160" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0340" length="0.0320"/></geometry>
    </collision>
  </link>

  <joint name="shoulder" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0.03891" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.8849555921538759" upper="1.9722220547535925" effort="18" velocity="1.0"/>
  </joint>

  <link name="upper_arm_link">
    <inertial>
      <origin xyz="0.0170 0 0.1000" rpy="0 0 0"/>
      <mass value="0.298"/>
      <inertia ixx="0.00110" ixy="0" ixz="-0.00010" iyy="0.00110" iyz="0" izz="0.000100"/>
    </inertial>
    <!-- along the segment from the shoulder axis to the elbow axis, (0.05, 0, 0.2) -->
    <collision name="upper_arm_body">
      <origin xyz="0.0250 0 0.1000" rpy="0 0.24497866312686414 0"/>
      <geometry><cylinder radius="0.0200" length="0.1500"/></geometry>
    </collision>
  </link>

  <joint name="elbow" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="0.05 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.8849555921538759" upper="1.6231562043547265" effort="13" velocity="3.141592653589793"/>
  </joint>

  <link name="forearm_link">
    <inertial>
      <origin xyz="0.1000 0 0" rpy="0 0 0"/>
      <mass value="0.259"/>
      <inertia ixx="0.000060" ixy="0" ixz="0" iyy="0.00100" iyz="0" izz="0.00100"/>
    </inertial>
    <collision name="forearm_body">
      <origin xyz="0.1000 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.0180" length="0.1500"/></geometry>
    </collision>
  </link>

  <!-- marker frame on the elbow axis (the same place as forearm_link), for lab scripts -->
  <joint name="elbow_marker" type="fixed">
    <parent link="forearm_link"/>
    <child link="elbow_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="elbow_link"/>

  <joint name="wrist_angle" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_link"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.7453292519943295" upper="2.1467549799530254" effort="5" velocity="3.141592653589793"/>
  </joint>

  <link name="wrist_link">
    <inertial>
      <origin xyz="0.0400 0 0.0100" rpy="0 0 0"/>
      <mass value="0.085"/>
      <inertia ixx="0.000030" ixy="0" ixz="0" iyy="0.000040" iyz="0" izz="0.000040"/>
    </inertial>
    <collision name="wrist_body">
      <origin xyz="0.0380 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.0180" length="0.0300"/></geometry>
    </collision>
  </link>

  <joint name="wrist_rotate" type="revolute">
    <parent link="wrist_link"/>
    <child link="gripper_link"/>
    <origin xyz="0.065 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.141582653589793" upper="3.141582653589793" effort="1" velocity="3.141592653589793"/>
  </joint>

  <link name="gripper_link">
    <inertial>
      <origin xyz="0.0300 0 0.0100" rpy="0 0 0"/>
      <mass value="0.073"/>
      <inertia ixx="0.000030" ixy="0" ixz="0" iyy="0.000030" iyz="0" izz="0.000030"/>
    </inertial>
    <!-- servo body and finger carriage between the wrist_rotate axis and the fingers -->
    <collision name="gripper_body">
      <origin xyz="0.0380 0 0" rpy="0 0 0"/>
      <geometry><box size="0.0500 0.0480 0.0400"/></geometry>
    </collision>
    <collision name="gripper_bar">
      <origin xyz="0.0600 0 0" rpy="0 0 0"/>
      <geometry><box size="0.0120 0.0900 0.0300"/></geometry>
    </collision>
  </link>

  <joint name="ee_arm" type="fixed">
    <parent link="gripper_link"/>
    <child link="ee_arm_link"/>
    <origin xyz="0.043 0 0" rpy="0 0 0"/>
  </joint>
  <link name="ee_arm_link"/>

  <joint name="ee_bar" type="fixed">
    <parent link="ee_arm_link"/>
    <child link="fingers_link"/>
    <origin xyz="0.023 0 0" rpy="0 0 0"/>
  </joint>
  <link name="fingers_link"/>

  <!-- fingers fixed at the default opening: inner faces at y = +-0.030 m -->
  <joint name="left_finger" type="fixed">
    <parent link="fingers_link"/>
    <child link="left_finger_link"/>
    <origin xyz="0 0.0340 0" rpy="0 0 0"/>
  </joint>
  <link name="left_finger_link">
    <inertial>
      <origin xyz="0.0250 0 0" rpy="0 0 0"/>
      <mass value="0.016"/>
      <inertia ixx="0.0000020" ixy="0" ixz="0" iyy="0.0000040" iyz="0" izz="0.0000040"/>
    </inertial>
    <collision name="left_finger_pad">
      <origin xyz="0.0250 0 0" rpy="0 0 0"/>
      <geometry><box size="0.0500 0.0080 0.0200"/></geometry>
    </collision>
  </link>

  <joint name="right_finger" type="fixed">
    <parent link="fingers_link"/>
    <child link="right_finger_link"/>
    <origin xyz="0 -0.0340 0" rpy="0 0 0"/>
  </joint>
  <link name="right_finger_link">
    <inertial>
      <origin xyz="0.0250 0 0" rpy="0 0 0"/>
      <mass value="0.016"/>
      <inertia ixx="0.0000020" ixy="0" ixz="0" iyy="0.0000040" iyz="0" izz="0.0000040"/>
    </inertial>
    <collision name="right_finger_pad">
      <origin xyz="0.0250 0 0" rpy="0 0 0"/>
      <geometry><box size="0.0500 0.0080 0.0200"/></geometry>
    </collision>
  </link>

  <joint name="ee_gripper" type="fixed">
    <parent link="fingers_link"/>
    <child link="ee_gripper_link"/>
    <origin xyz="0.027575 0 0" rpy="0 0 0"/>
  </joint>
  <link name="ee_gripper_link"/>

  <!-- the report's calibrated tool point: 0.065 + 0.043 + 0.023 + 0.041 = 0.172 m from wrist_angle -->
  <joint name="ee_grasp_joint" type="fixed">
    <parent link="fingers_link"/>
    <child link="ee_grasp"/>
    <origin xyz="0.041 0 0" rpy="0 0 0"/>
  </joint>
  <link name="ee_grasp"/>
</robot>
