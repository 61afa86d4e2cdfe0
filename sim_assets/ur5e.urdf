<?xml version="1.0"?>
<!-- Universal Robots UR5e as a URDF without meshes: the same arm as sim_assets/ur5e.yaml (the test
     suite holds the two to the same arm model). Link names and joint frames follow Universal
     Robots' ROS description (UniversalRobots/Universal_Robots_ROS2_Description: shoulder_link ...
     wrist_3_link, flange, tool0; joint origins from UR's DH parameters), rooted at `base`, the
     controller's base frame (= base_link_inertia there; their base_link is this turned 180 deg about z).
     Sources of the numbers: see sim_assets/ur5e.yaml. The inertials' rpy turns each link frame
     into its DH frame's orientation, in which the tensors are given. -->
<robot name="ur5e">
  <link name="base"/>
  <link name="base_link_inertia">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="4.0"/>
      <inertia ixx="0.00443333156" ixy="0" ixz="0" iyy="0.00443333156" iyz="0" izz="0.0072"/></inertial>
  </link>
  <link name="shoulder_link">
    <inertial><origin xyz="0 -0.00193 -0.02561" rpy="1.570796326794897 0 0"/><mass value="3.761"/>
      <inertia ixx="0.00700210" ixy="0.00000073" ixz="-0.00001053" iyy="0.00648091" iyz="0.00049994" izz="0.00657286"/></inertial>
  </link>
  <link name="upper_arm_link">
    <inertial><origin xyz="-0.2125 0 0.11336" rpy="0 0 0"/><mass value="8.058"/>
      <inertia ixx="0.01505885" ixy="-0.00005400" ixz="0.00000563" iyy="0.33388086" iyz="-0.00000181" izz="0.33247207"/></inertial>
  </link>
  <link name="forearm_link">
    <inertial><origin xyz="-0.2422 0 0.0265" rpy="0 0 0"/><mass value="2.846"/>
      <inertia ixx="0.00399632" ixy="-0.00001365" ixz="0.00137272" iyy="0.07879254" iyz="-0.00000660" izz="0.07848510"/></inertial>
  </link>
  <link name="wrist_1_link">
    <inertial><origin xyz="0 -0.01634 -0.0018" rpy="1.570796326794897 0 0"/><mass value="1.370"/>
      <inertia ixx="0.00165491" ixy="-0.00000282" ixz="-0.00000438" iyy="0.00135962" iyz="0.00010157" izz="0.00126279"/></inertial>
  </link>
  <link name="wrist_2_link">
    <inertial><origin xyz="0 0.01634 -0.0018" rpy="-1.570796326794897 0 0"/><mass value="1.300"/>
      <inertia ixx="0.00135617" ixy="-0.00000274" ixz="0.00000444" iyy="0.00127827" iyz="-0.00005048" izz="0.00096614"/></inertial>
  </link>
  <link name="wrist_3_link">
    <inertial><origin xyz="0 0 -0.001159" rpy="0 0 0"/><mass value="0.365"/>
      <inertia ixx="0.00018694" ixy="0.00000006" ixz="-0.00000017" iyy="0.00018908" iyz="-0.00000092" izz="0.00025756"/></inertial>
  </link>
  <link name="flange"/>
  <link name="tool0"/>

  <joint name="base-base_link_inertia" type="fixed">
    <parent link="base"/><child link="base_link_inertia"/><origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link_inertia"/><child link="shoulder_link"/>
    <origin xyz="0 0 0.1625" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.14159"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/><child link="upper_arm_link"/>
    <origin xyz="0 0 0" rpy="1.570796326794897 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.14159"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/><child link="forearm_link"/>
    <origin xyz="-0.425 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.14159"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/><child link="wrist_1_link"/>
    <origin xyz="-0.3922 0 0.1333" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.14159"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/><child link="wrist_2_link"/>
    <origin xyz="0 -0.0997 0" rpy="1.570796326794897 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.14159"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/><child link="wrist_3_link"/>
    <origin xyz="0 0.0996 0" rpy="1.570796326794897 3.141592653589793 3.141592653589793"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.14159"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="wrist_3-flange" type="fixed">
    <parent link="wrist_3_link"/><child link="flange"/><origin xyz="0 0 0" rpy="0 -1.570796326794897 -1.570796326794897"/>
  </joint>
  <joint name="flange-tool0" type="fixed">
    <parent link="flange"/><child link="tool0"/><origin xyz="0 0 0" rpy="1.570796326794897 0 1.570796326794897"/>
  </joint>
</robot>
