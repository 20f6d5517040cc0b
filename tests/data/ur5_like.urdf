<?xml version="1.0"?>
<!-- A UR5-like arm written for mrrcal's tests (dimensions after Universal Robots'
     published UR5 parameters): axes y and z, origins with pitch quarter turns, a
     mounting plate (fixed joint with a small tilt) below the base, a camera branch
     off the forearm, a continuous last joint and two tool frames after it. -->
<robot name="ur5_like">
  <link name="world"/>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.0044" ixy="0" ixz="0" iyy="0.0044" iyz="0" izz="0.0072"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.04"/></geometry>
    </visual>
  </link>
  <link name="shoulder_link"/>
  <link name="upper_arm_link"/>
  <link name="forearm_link"/>
  <link name="camera_link"/>
  <link name="wrist_1_link"/>
  <link name="wrist_2_link"/>
  <link name="wrist_3_link"/>
  <link name="ee_link"/>
  <link name="tool0"/>

  <joint name="mount" type="fixed">
    <origin xyz="0.3 -0.2 0.75" rpy="0.01 -0.02 0.7"/>
    <parent link="world"/>
    <child link="base_link"/>
  </joint>
  <joint name="shoulder_pan_joint" type="revolute">
    <origin xyz="0 0 0.089159" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.15"/>
  </joint>
  <joint name="shoulder_lift_joint" type="revolute">
    <origin xyz="0 0.13585 0" rpy="0 1.5707963267948966 0"/>
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.05" upper="0.5" effort="150" velocity="3.15"/>
  </joint>
  <joint name="elbow_joint" type="revolute">
    <origin xyz="0 -0.1197 0.425" rpy="0 0 0"/>
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.8" upper="2.8" effort="150" velocity="3.15"/>
  </joint>
  <joint name="camera_joint" type="fixed">
    <origin xyz="0.05 0.02 0.2" rpy="1.2 0.3 -0.4"/>
    <parent link="forearm_link"/>
    <child link="camera_link"/>
  </joint>
  <joint name="wrist_1_joint" type="revolute">
    <origin xyz="0 0 0.39225" rpy="0 1.5707963267948966 0"/>
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.0" upper="3.0" effort="28" velocity="3.2"/>
  </joint>
  <joint name="wrist_2_joint" type="revolute">
    <origin xyz="0 0.093 0" rpy="0 0 0"/>
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="28" velocity="3.2"/>
  </joint>
  <joint name="wrist_3_joint" type="continuous">
    <origin xyz="0 0 0.09465" rpy="0 0 0"/>
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <axis xyz="0 1 0"/>
  </joint>
  <joint name="ee_fixed_joint" type="fixed">
    <origin xyz="0 0.0823 0" rpy="0 0 1.5707963267948966"/>
    <parent link="wrist_3_link"/>
    <child link="ee_link"/>
  </joint>
  <joint name="wrist_3_link-tool0_fixed_joint" type="fixed">
    <origin xyz="0 0.0823 0" rpy="-1.5707963267948966 0 0"/>
    <parent link="wrist_3_link"/>
    <child link="tool0"/>
  </joint>
</robot>
