<?xml version='1.0' encoding='ASCII'?>
<!-- left arm of subject 'default' (1.75 m, 70.0 kg, male), written by bimanual. Segment lengths, masses, centres of mass and inertias: de Leva P (1996) J Biomech 29:1223-1230, Table 4. -->
<robot name="default_left_arm">
  <link name="shoulder_base"/>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0.1634377771395749 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="1.897"/>
      <inertia ixx="0.003796940170664439" ixy="0.0" ixz="0.0" iyy="0.012354048444248478" iyz="0.0" izz="0.011005863951668377"/>
    </inertial>
  </link>
  <link name="forearm">
    <inertial>
      <origin xyz="0.12363067489948304 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="1.1340000000000001"/>
      <inertia ixx="0.0012129529491751716" ixy="0.0" ixz="0.0" iyy="0.006310901158142743" iyz="0.0" izz="0.005817882716742465"/>
    </inertial>
  </link>
  <link name="hand">
    <inertial>
      <origin xyz="0.06845002871912693 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.427"/>
      <inertia ixx="0.0005154774922542511" ixy="0.0" ixz="0.0" iyy="0.001264271212897933" iyz="0.0" izz="0.0008436371425492315"/>
    </inertial>
  </link>
  <link name="palm"/>
  <joint name="shoulder" type="revolute">
    <parent link="shoulder_base"/>
    <child link="upper_arm"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="120.0" velocity="10.0" lower="-0.7853981633974483" upper="2.356194490192345"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.28315623205054563 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="80.0" velocity="10.0" lower="-2.6179938779914944" upper="0.0"/>
  </joint>
  <joint name="wrist" type="revolute">
    <parent link="forearm"/>
    <child link="hand"/>
    <origin xyz="0.2702900631820792 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="20.0" velocity="10.0" lower="-1.3962634015954636" upper="1.3962634015954636"/>
  </joint>
  <joint name="palm_joint" type="fixed">
    <parent link="hand"/>
    <child link="palm"/>
    <origin xyz="0.05198736358414704 -0.015 0.0" rpy="0.0 -0.0 -1.5707963267948966"/>
  </joint>
</robot>
