<?xml version='1.0' encoding='ASCII'?>
<!-- Passive planar 3-link manipulandum of the experiment (paper section 2): encoder1 and encoder2 place the handle centre, encoder3 turns the handlebar about it. Written by bimanual. -->
<robot name="manipulandum">
  <link name="manipulandum_base"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.2 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0001" ixy="0.0" ixz="0.0" iyy="0.007" iyz="0.0" izz="0.007"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.2 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0001" ixy="0.0" ixz="0.0" iyy="0.007" iyz="0.0" izz="0.007"/>
    </inertial>
  </link>
  <link name="handlebar">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0001" ixy="0.0" ixz="0.0" iyy="0.002" iyz="0.0" izz="0.002"/>
    </inertial>
  </link>
  <link name="handle"/>
  <joint name="encoder1" type="revolute">
    <parent link="manipulandum_base"/>
    <child link="link1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="0.0" velocity="20.0" lower="-3.141592653589793" upper="3.141592653589793"/>
  </joint>
  <joint name="encoder2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.4 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="0.0" velocity="20.0" lower="-3.141592653589793" upper="3.141592653589793"/>
  </joint>
  <joint name="encoder3" type="revolute">
    <parent link="link2"/>
    <child link="handlebar"/>
    <origin xyz="0.4 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="0.0" velocity="20.0" lower="-3.141592653589793" upper="3.141592653589793"/>
  </joint>
  <joint name="handle_joint" type="fixed">
    <parent link="handlebar"/>
    <child link="handle"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
  </joint>
</robot>
