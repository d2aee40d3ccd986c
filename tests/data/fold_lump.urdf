<?xml version="1.0"?>
<!-- A small arm for the URDF front end's tests (hand-written, not a real robot).
     Chain world -> tcp: j1 (revolute, z), j2 (prismatic, unnormalised axis 0 1 1),
     j3 (continuous, x). Fixed joints on the chain (mount, bracket, flange, tcp_joint)
     fold into the next chain joint or the tip; off the chain: a finger (revolute,
     held), its mimic twin, a sensor (fixed), a camera on a floating joint, and a
     pedestal hanging from the root (static). -->
<robot name="fold_lump">
  <link name="world"/>
  <joint name="mount" type="fixed">
    <parent link="world"/>
    <child link="base_link"/>
    <origin xyz="0.1 0.0 0.2" rpy="0.1 0.0 0.0"/>
  </joint>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.05"/>
      <mass value="5.0"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>
    </inertial>
  </link>
  <joint name="pedestal_joint" type="fixed">
    <parent link="world"/>
    <child link="pedestal"/>
    <origin xyz="0 0 -0.3"/>
  </joint>
  <link name="pedestal">
    <inertial>
      <mass value="20.0"/>
      <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>
    </inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.3" rpy="0 0.2 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="60" velocity="3"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.02 -0.01 0.15" rpy="0.3 0.1 -0.2"/>
      <mass value="2.0"/>
      <inertia ixx="0.03" ixy="0.001" ixz="-0.002" iyy="0.025" iyz="0.0015" izz="0.01"/>
    </inertial>
  </link>
  <joint name="bracket" type="fixed">
    <parent link="link1"/>
    <child link="bracket_link"/>
    <origin xyz="0.05 0.02 0.3" rpy="0.3 -0.2 0.5"/>
  </joint>
  <link name="bracket_link">
    <inertial>
      <origin xyz="0.01 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.0015"/>
    </inertial>
  </link>
  <joint name="j2" type="prismatic">
    <parent link="bracket_link"/>
    <child link="link2"/>
    <origin xyz="0 0.05 0.02" rpy="-0.4 0 0.1"/>
    <axis xyz="0 1 1"/>
    <limit lower="-0.2" upper="0.3" effort="200" velocity="0.5"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0 0.1 0.05"/>
      <mass value="1.5"/>
      <inertia ixx="0.02" ixy="0" ixz="0.001" iyy="0.004" iyz="0" izz="0.02"/>
    </inertial>
  </link>
  <joint name="sensor_mount" type="fixed">
    <parent link="link2"/>
    <child link="sensor"/>
    <origin xyz="0.04 0.0 0.1" rpy="0 0.7 0"/>
  </joint>
  <link name="sensor">
    <inertial>
      <origin xyz="0 0.01 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0002"/>
    </inertial>
  </link>
  <joint name="camera_mount" type="floating">
    <parent link="link2"/>
    <child link="camera"/>
    <origin xyz="-0.03 0.05 0.0"/>
  </joint>
  <link name="camera">
    <inertial>
      <origin xyz="0.01 0.0 0.02"/>
      <mass value="0.05"/>
      <inertia ixx="0.00001" ixy="0" ixz="0" iyy="0.00002" iyz="0" izz="0.00001"/>
    </inertial>
  </link>
  <joint name="j3" type="continuous">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0.25 0.1" rpy="0 0 0.3"/>
    <axis xyz="1 0 0"/>
    <limit effort="20" velocity="4"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.05 0 0.01"/>
      <mass value="1.0"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <joint name="flange" type="fixed">
    <parent link="link3"/>
    <child link="tool_link"/>
    <origin xyz="0.12 0 0" rpy="0 1.5707963267948966 0"/>
  </joint>
  <link name="tool_link">
    <inertial>
      <origin xyz="0 0 0.02"/>
      <mass value="0.2"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0001"/>
    </inertial>
  </link>
  <joint name="tcp_joint" type="fixed">
    <parent link="tool_link"/>
    <child link="tcp"/>
    <origin xyz="0 0 0.08" rpy="0 0 0.4"/>
  </joint>
  <link name="tcp"/>
  <joint name="finger" type="revolute">
    <parent link="tool_link"/>
    <child link="finger_link"/>
    <origin xyz="0.03 0 0.05"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="5" velocity="1"/>
  </joint>
  <link name="finger_link">
    <inertial>
      <origin xyz="0 0 0.04"/>
      <mass value="0.3"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.00005"/>
    </inertial>
  </link>
  <joint name="finger_twin" type="revolute">
    <parent link="tool_link"/>
    <child link="finger_twin_link"/>
    <origin xyz="-0.03 0 0.05"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="5" velocity="1"/>
    <mimic joint="finger" multiplier="-1" offset="0"/>
  </joint>
  <link name="finger_twin_link">
    <inertial>
      <origin xyz="0 0 0.04"/>
      <mass value="0.3"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.00005"/>
    </inertial>
  </link>
</robot>
