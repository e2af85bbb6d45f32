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
  The fingers are two mirrored prismatic joints (opening 0.020 to 0.074 m); the arm model locks them
  at the opening in use. Masses, centres of mass and inertias are Interbotix's published ones (their
  rx200 description: each inertial origin turned rpy = (0, 0, pi/2) as there), with the gripper
  prop and bar. Collision geometry is made of primitives only.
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
      <origin xyz="-0.0354389 -0.00335861 0.0253408" rpy="0 0 1.5707963267948966"/>
      <mass value="0.766135"/>
      <inertia ixx="3.353e-3" ixy="-1.246e-4" ixz="1.106e-5" iyy="1.357e-3" iyz="2.103e-4" izz="4.111e-3"/>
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
      <origin xyz="-8.53644e-5 1.7369e-5 0.0132005" rpy="0 0 1.5707963267948966"/>
      <mass value="0.257774"/>
      <inertia ixx="2.663e-4" ixy="9e-10" ixz="5.11e-8" iyy="4.428e-4" iyz="4.416e-7" izz="4.711e-4"/>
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
      <origin xyz="0.0119513 -1.16923e-4 0.13943" rpy="0 0 1.5707963267948966"/>
      <mass value="0.297782"/>
      <inertia ixx="1.71e-3" ixy="-9.773e-7" ixz="2.0936e-6" iyy="1.631e-3" iyz="2.132e-4" izz="1.478e-4"/>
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
      <origin xyz="0.114745 -9.38376e-5 0" rpy="0 0 1.5707963267948966"/>
      <mass value="0.258863"/>
      <inertia ixx="1.055e-3" ixy="-1.8286e-6" ixz="0" iyy="6.421e-5" iyz="0" izz="1.076e-3"/>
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
      <origin xyz="0.04236 -1.0411e-5 0.010577" rpy="0 0 1.5707963267948966"/>
      <mass value="0.084957"/>
      <inertia ixx="3.082e-5" ixy="1.91e-8" ixz="2.3e-9" iyy="2.822e-5" iyz="2.5481e-6" izz="3.152e-5"/>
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
      <origin xyz="0.02163 0 0.01141" rpy="0 0 1.5707963267948966"/>
      <mass value="0.072885"/>
      <inertia ixx="2.537e-5" ixy="0" ixz="0" iyy="1.836e-5" iyz="4.34e-7" izz="1.674e-5"/>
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

  <!-- the gripper servo's horn (prop) and the finger carriage (bar), inertia only: their collision
       volume is the gripper_link's gripper_bar box. The prop turns with the gripper servo; it is
       fixed here (its 4 g matter, its spin does not). -->
  <joint name="gripper_prop" type="fixed">
    <parent link="ee_arm_link"/>
    <child link="gripper_prop_link"/>
    <origin xyz="0.0055 0 0" rpy="0 0 0"/>
  </joint>
  <link name="gripper_prop_link">
    <inertial>
      <origin xyz="8.46e-4 -1.933e-6 4.2e-5" rpy="0 0 1.5707963267948966"/>
      <mass value="0.00434"/>
      <inertia ixx="5.923e-7" ixy="0" ixz="3.195e-7" iyy="1.1156e-6" iyz="-4e-10" izz="5.743e-7"/>
    </inertial>
  </link>

  <joint name="gripper_bar" type="fixed">
    <parent link="ee_arm_link"/>
    <child link="gripper_bar_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="gripper_bar_link">
    <inertial>
      <origin xyz="0.009687 5.66e-7 0.004962" rpy="0 0 1.5707963267948966"/>
      <mass value="0.034199"/>
      <inertia ixx="7.4125e-6" ixy="-8e-10" ixz="-6e-10" iyy="2.843e-5" iyz="-1.3889e-6" izz="2.86e-5"/>
    </inertial>
  </link>

  <joint name="ee_bar" type="fixed">
    <parent link="ee_arm_link"/>
    <child link="fingers_link"/>
    <origin xyz="0.023 0 0" rpy="0 0 0"/>
  </joint>
  <link name="fingers_link"/>

  <!-- The fingers: two prismatic joints, mirrored (left along +y, right along -y of fingers_link),
       each joint value the distance of its finger's inner face from the centre line, so the opening
       is twice it. Interbotix publishes a travel of 0.015-0.037 m each (opening 0.030-0.074 m);
       the lower limit here is 0.010 m (opening 0.020 m) so that the fingers can close on the lab's
       25 mm blocks, which the report's arm grasped (a 30 mm stop could not pinch them). One gripper servo drives both; a model that moves them must keep them equal
       (the physics world ties them by an equality constraint). The arm model of rx200_opt.Robot locks
       them at the opening in use (0.060 m by default). Each finger link's origin is on its inner
       face; the pad (a box) lies outward of it. -->
  <joint name="left_finger" type="prismatic">
    <parent link="fingers_link"/>
    <child link="left_finger_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.010" upper="0.037" effort="5" velocity="1"/>
  </joint>
  <link name="left_finger_link">
    <inertial>
      <origin xyz="0.013816 0 0" rpy="3.141592653589793 3.141592653589793 1.5707963267948966"/>
      <mass value="0.016246"/>
      <inertia ixx="4.731e-6" ixy="-4.56e-7" ixz="0" iyy="1.5506e-6" iyz="0" izz="3.7467e-6"/>
    </inertial>
    <collision name="left_finger_pad">
      <origin xyz="0.0250 0.0040 0" rpy="0 0 0"/>
      <geometry><box size="0.0500 0.0080 0.0200"/></geometry>
    </collision>
  </link>

  <joint name="right_finger" type="prismatic">
    <parent link="fingers_link"/>
    <child link="right_finger_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.010" upper="0.037" effort="5" velocity="1"/>
  </joint>
  <link name="right_finger_link">
    <inertial>
      <origin xyz="0.013816 0 0" rpy="0 3.141592653589793 1.5707963267948966"/>
      <mass value="0.016246"/>
      <inertia ixx="4.731e-6" ixy="4.56e-7" ixz="0" iyy="1.5506e-6" iyz="0" izz="3.7467e-6"/>
    </inertial>
    <collision name="right_finger_pad">
      <origin xyz="0.0250 -0.0040 0" rpy="0 0 0"/>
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
