<?xml version="1.0"?>
<!-- A KUKA-like six-axis arm on a linear track, written for mrrcal's tests
     (dimensions after the KR 6 R900 of ROS-Industrial's kuka_experimental):
     joint axes −z, y and −x (the −x axes lie along the previous frame's x, where
     PRY angles would be gimbal-locked), a prismatic track with limits in metres,
     and a flange and tool frame after the last joint. -->
<robot name="kuka_like">
  <link name="floor"/>
  <link name="carriage"/>
  <link name="base_link"/>
  <link name="link_1"/>
  <link name="link_2"/>
  <link name="link_3"/>
  <link name="link_4"/>
  <link name="link_5"/>
  <link name="link_6"/>
  <link name="flange"/>
  <link name="tool0"/>

  <joint name="track" type="prismatic">
    <origin xyz="0.5 0.1 0.05" rpy="0 0 0.25"/>
    <parent link="floor"/>
    <child link="carriage"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.0" upper="2.5" effort="1000" velocity="1.0"/>
  </joint>
  <joint name="carriage_plate" type="fixed">
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
    <parent link="carriage"/>
    <child link="base_link"/>
  </joint>
  <joint name="joint_a1" type="revolute">
    <origin xyz="0 0 0.400" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link_1"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="0" velocity="6.28"/>
  </joint>
  <joint name="joint_a2" type="revolute">
    <origin xyz="0.025 0 0" rpy="0 0 0"/>
    <parent link="link_1"/>
    <child link="link_2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.3161255787892263" upper="0.7853981633974483" effort="0" velocity="5.23"/>
  </joint>
  <joint name="joint_a3" type="revolute">
    <origin xyz="0.455 0 0" rpy="0 0 0"/>
    <parent link="link_2"/>
    <child link="link_3"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0943951023931953" upper="2.722713633111154" effort="0" velocity="6.28"/>
  </joint>
  <joint name="joint_a4" type="revolute">
    <origin xyz="0 0 0.035" rpy="0 0 0"/>
    <parent link="link_3"/>
    <child link="link_4"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-3.2288591161895095" upper="3.2288591161895095" effort="0" velocity="6.28"/>
  </joint>
  <joint name="joint_a5" type="revolute">
    <origin xyz="0.420 0 0" rpy="0 0 0"/>
    <parent link="link_4"/>
    <child link="link_5"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" effort="0" velocity="6.28"/>
  </joint>
  <joint name="joint_a6" type="revolute">
    <origin xyz="0.080 0 0" rpy="0 0 0"/>
    <parent link="link_5"/>
    <child link="link_6"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.1086523819801535" upper="6.1086523819801535" effort="0" velocity="6.28"/>
  </joint>
  <joint name="joint_a6-flange" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="link_6"/>
    <child link="flange"/>
  </joint>
  <joint name="flange-tool0" type="fixed">
    <origin xyz="0.02 0 0.01" rpy="0 1.5707963267948966 0"/>
    <parent link="flange"/>
    <child link="tool0"/>
  </joint>
</robot>
