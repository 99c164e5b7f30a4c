<?xml version="1.0"?>
<!-- The nominal UR5e for edgecut serve-sim (an arm in the air): kinematics from Universal
     Robots, "DH parameters for calculations of kinematics and dynamics" (UR5e: d1 0.1625,
     a2 -0.425, a3 -0.3922, d4 0.1333, d5 0.0997, d6 0.0996 m; link masses 3.761, 8.058,
     2.846, 1.37, 1.3, 0.365 kg), joint limits +-2 pi, 180 deg/s, 150 / 28 N m from the
     UR5e data sheet. Each link is a uniform cylinder from its joint to the next one (an
     approximation of the inertias). A real UR has factory-calibrated kinematics: on a real
     arm use the URDF of your robot's calibration (ur_calibration), not this one. -->
<robot name="ur5e_nominal">
  <link name="base_link">
    <inertial><origin xyz="0 0 0"/><mass value="4.0"/><inertia ixx="0.00443" ixy="0" ixz="0" iyy="0.00443" iyz="0" izz="0.0072"/></inertial>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/><child link="shoulder_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="150" velocity="3.14159265"/>
    <dynamics damping="0.0"/>
  </joint>
  <link name="shoulder_link">
    <inertial><origin xyz="0 0 0.08125"/><mass value="3.761"/><inertia ixx="0.0116611" ixy="0" ixz="0" iyy="0.0116611" iyz="0" izz="0.0067698"/></inertial>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/><child link="upper_arm_link"/>
    <origin xyz="0 0 0.1625" rpy="1.570796327 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="150" velocity="3.14159265"/>
    <dynamics damping="0.0"/>
  </joint>
  <link name="upper_arm_link">
    <inertial><origin xyz="-0.2125 0 0"/><mass value="8.058"/><inertia ixx="0.0117486" ixy="0" ixz="0" iyy="0.127164" iyz="0" izz="0.127164"/></inertial>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/><child link="forearm_link"/>
    <origin xyz="-0.425 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="150" velocity="3.14159265"/>
    <dynamics damping="0.0"/>
  </joint>
  <link name="forearm_link">
    <inertial><origin xyz="-0.1961 0 0"/><mass value="2.846"/><inertia ixx="0.0022768" ixy="0" ixz="0" iyy="0.0376196" iyz="0" izz="0.0376196"/></inertial>
  </link>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/><child link="wrist_1_link"/>
    <origin xyz="-0.3922 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="28" velocity="3.14159265"/>
    <dynamics damping="0.0"/>
  </joint>
  <link name="wrist_1_link">
    <inertial><origin xyz="0 0 0.06665"/><mass value="1.37"/><inertia ixx="0.0024975" ixy="0" ixz="0" iyy="0.0024975" iyz="0" izz="0.000937765"/></inertial>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/><child link="wrist_2_link"/>
    <origin xyz="0 0 0.1333" rpy="1.570796327 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="28" velocity="3.14159265"/>
    <dynamics damping="0.0"/>
  </joint>
  <link name="wrist_2_link">
    <inertial><origin xyz="0 0 0.04985"/><mass value="1.3"/><inertia ixx="0.00152177" ixy="0" ixz="0" iyy="0.00152177" iyz="0" izz="0.00088985"/></inertial>
  </link>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/><child link="wrist_3_link"/>
    <origin xyz="0 0 0.0997" rpy="-1.570796327 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="28" velocity="3.14159265"/>
    <dynamics damping="0.0"/>
  </joint>
  <link name="wrist_3_link">
    <inertial><origin xyz="0 0 0.0498"/><mass value="0.365"/><inertia ixx="0.000395178" ixy="0" ixz="0" iyy="0.000395178" iyz="0" izz="0.00018688"/></inertial>
  </link>
  <joint name="wrist_3_link-tool0_fixed_joint" type="fixed">
    <parent link="wrist_3_link"/><child link="tool0"/><origin xyz="0 0 0.0996" rpy="0 0 0"/>
  </joint>
  <link name="tool0"/>
</robot>
