<?xml version="1.0"?>
<!-- A two-link planar arm, links 1.0 and 0.8 m, masses 2.0 and 1.2 kg as thin rods (centres
     of mass halfway, m l^2/12 about them): the planar model {model: planar, links: [1.0, 0.8],
     masses: [2.0, 1.2]} with gravity [0, -9.81, 0] (the arm moves in the x-y plane). -->
<robot name="planar_2r">
  <link name="base_link"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.16666666666666666" iyz="0" izz="0.16666666666666666"/>
    </inertial>
  </link>
  <joint name="joint1" type="continuous">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.064" iyz="0" izz="0.064"/>
    </inertial>
  </link>
  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="tip"/>
  <joint name="tip" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="0.8 0 0"/>
  </joint>
</robot>
