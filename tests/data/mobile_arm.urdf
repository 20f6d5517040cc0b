<?xml version="1.0" encoding="utf-8"?>
<!-- A made-up robot for mrrcal's tests: a torso on a lift, a head with a camera
     beside an arm with a continuous wrist, and a two-finger gripper (one finger
     mimics the other). Everything a kinematic import does not need is here too:
     materials with and without colour, empty textures, <gazebo>, <transmission>,
     <ros2_control>, unknown elements and attributes, package:// meshes that do not
     exist. -->
<robot name="mobile_arm" xmlns:gazebo="http://gazebosim.org/schema">
  <material name="grey"/>
  <material name="blue"><color rgba="0 0 0.8 1"/></material>
  <material name="skin"><texture/></material>
  <material name="wood"><color rgba="0.6 0.4 0.2 1"/><texture filename="package://mobile_arm/textures/wood.png"/></material>

  <link name="world"/>
  <link name="torso_base">
    <visual>
      <geometry><mesh filename="package://mobile_arm/meshes/base.dae" scale="1 1 1"/></geometry>
      <material name="grey"/>
    </visual>
    <collision><geometry><box size="0.5 0.5 0.3"/></geometry></collision>
  </link>
  <link name="torso">
    <inertial>
      <origin xyz="0 0 0.3" rpy="0 0 0"/>
      <mass value="12.0"/>
      <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>
    </inertial>
  </link>
  <link name="head"><visual><geometry><sphere radius="0.1"/></geometry><material name="skin"><texture/></material></visual></link>
  <link name="camera_link"/>
  <link name="camera_optical"/>
  <link name="arm_1_link"/>
  <link name="arm_2_link">
    <inertial>
      <origin xyz="0.15 0 0" rpy="0.3 0 0"/>
      <mass value="2.5"/>
    </inertial>
  </link>
  <link name="arm_3_link"/>
  <link name="arm_4_link">
    <inertial><origin xyz="0 0 0.05"/><mass value="1.0"/></inertial>
  </link>
  <link name="flange">
    <inertial><origin xyz="0 0.01 0.01"/><mass value="0.5"/></inertial>
  </link>
  <link name="tool_link">
    <inertial><origin xyz="0 0 0.1"/><mass value="0.2"/></inertial>
    <visual><material name="wood"/></visual>
  </link>
  <link name="finger_left"><inertial><mass value="0.05"/></inertial></link>
  <link name="finger_right"/>
  <link name="pallet"/>

  <joint name="world_joint" type="fixed">
    <origin xyz="1.2 -0.4 0.05" rpy="0 0 0.25"/>
    <parent link="world"/>
    <child link="torso_base"/>
  </joint>
  <joint name="pallet_joint" type="floating">
    <parent link="world"/>
    <child link="pallet"/>
  </joint>
  <joint name="torso_lift_joint" type="prismatic" unknown_attribute="ignored">
    <origin xyz="0 0 0.4"/>
    <parent link="torso_base"/>
    <child link="torso"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="0.35" effort="2000" velocity="0.07"/>
    <safety_controller k_velocity="20" soft_lower_limit="0.01" soft_upper_limit="0.34"/>
  </joint>
  <joint name="head_pan_joint" type="revolute">
    <origin xyz="0 0 0.8" rpy="0 0 0"/>
    <parent link="torso"/>
    <child link="head"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5707963267949" upper="1.5707963267949" effort="5" velocity="2"/>
  </joint>
  <joint name="head_camera_joint" type="fixed">
    <origin xyz="0.1 0 0.05" rpy="0 0.2 0"/>
    <parent link="head"/>
    <child link="camera_link"/>
  </joint>
  <joint name="camera_optical_joint" type="fixed">
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 -1.5707963267948966"/>
    <parent link="camera_link"/>
    <child link="camera_optical"/>
  </joint>
  <joint name="arm_1_joint" type="revolute">
    <origin xyz="0.2 0 0.55" rpy="0 0 3.141592653589793"/>
    <parent link="torso"/>
    <child link="arm_1_link"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="50" velocity="1.5"/>
    <dynamics damping="0.5" friction="0.1"/>
  </joint>
  <joint name="arm_2_joint" type="revolute">
    <origin xyz="0.05 0 0.12" rpy="1.5707963267948966 0 0"/>
    <parent link="arm_1_link"/>
    <child link="arm_2_link"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="50" velocity="1.5"/>
  </joint>
  <joint name="arm_3_joint" type="revolute">
    <origin xyz="0.35 0 0" rpy="0 0 0"/>
    <parent link="arm_2_link"/>
    <child link="arm_3_link"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-6.28318530718" upper="6.28318530718" effort="30" velocity="2"/>
  </joint>
  <joint name="arm_4_joint" type="continuous">
    <parent link="arm_3_link"/>
    <child link="arm_4_link"/>
    <axis xyz="1 0 0"/>
    <limit effort="10" velocity="3"/>
  </joint>
  <joint name="flange_joint" type="fixed">
    <origin xyz="0.3 0 0" rpy="0 1.5707963267948966 0"/>
    <parent link="arm_4_link"/>
    <child link="flange"/>
  </joint>
  <joint name="tool_mount_joint" type="fixed">
    <origin xyz="0 0 0.08" rpy="3.141592653589793 0 0"/>
    <parent link="flange"/>
    <child link="tool_link"/>
  </joint>
  <joint name="finger_left_joint" type="prismatic">
    <origin xyz="0 0.02 0.05"/>
    <parent link="flange"/>
    <child link="finger_left"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="20" velocity="0.1"/>
  </joint>
  <joint name="finger_right_joint" type="prismatic">
    <origin xyz="0 -0.02 0.05"/>
    <parent link="flange"/>
    <child link="finger_right"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.04" effort="20" velocity="0.1"/>
    <mimic joint="finger_left_joint" multiplier="1" offset="0"/>
  </joint>

  <transmission name="arm_1_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="arm_1_joint"><hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface></joint>
    <actuator name="arm_1_motor"><mechanicalReduction>100</mechanicalReduction></actuator>
  </transmission>
  <gazebo reference="arm_1_link"><material>Gazebo/Grey</material></gazebo>
  <gazebo><plugin name="ros_control" filename="libgazebo_ros_control.so"/></gazebo>
  <ros2_control name="mobile_arm" type="system">
    <hardware><plugin>mock_components/GenericSystem</plugin></hardware>
    <joint name="arm_1_joint"><command_interface name="position"/></joint>
  </ros2_control>
  <gazebo:extra note="namespaced element"/>
</robot>
