<?xml version="1.0"?>
<!-- paper6 exported by `arm model export-urdf`; units m, kg, kg·m², rad, N·m. -->
<robot name="paper6">
  <link name="base_link"/>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.67183" rpy="1.5707963267948966 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.35" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="waist" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.792526803190927" upper="2.792526803190927" velocity="3" effort="97.6"/>
    <dynamics damping="5.801821768" friction="24.7313845"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.068 0.006 0.2275" rpy="0 0 0"/>
      <mass value="17.4"/>
      <inertia ixx="0.13" ixy="0" ixz="0" iyy="0.524" iyz="0" izz="0.539"/>
    </inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <origin xyz="0 0 0.67183" rpy="1.5707963267948966 0 0"/>
    <parent link="link1"/>
    <child link="link2"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.7853981633974483" upper="3.9269908169872414" velocity="3" effort="186.4"/>
    <dynamics damping="9.496868642" friction="13.58469"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0 0.07 0.16415" rpy="-1.5707963267948966 0 0"/>
      <mass value="4.8"/>
      <inertia ixx="0.066" ixy="0" ixz="0" iyy="0.086" iyz="0" izz="0.0125"/>
    </inertial>
  </link>
  <joint name="elbow" type="revolute">
    <origin xyz="0.4318 0 0" rpy="0 0 0"/>
    <parent link="link2"/>
    <child link="link3"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.9269908169872414" upper="0.7853981633974483" velocity="3" effort="89.4"/>
    <dynamics damping="3.98042599" friction="7.0892316"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0 0 0.45080000000000003" rpy="1.5707963267948966 0 0"/>
      <mass value="0.82"/>
      <inertia ixx="0.0018" ixy="0" ixz="0" iyy="0.0013" iyz="0" izz="0.0018"/>
    </inertial>
  </link>
  <joint name="wrist_roll" type="revolute">
    <origin xyz="0.0203 0 0.15005" rpy="-1.5707963267948966 0 0"/>
    <parent link="link3"/>
    <child link="link4"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="5" effort="24.2"/>
    <dynamics damping="0.4116452297" friction="0.85160768"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
      <mass value="0.34"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0004" iyz="0" izz="0.0003"/>
    </inertial>
  </link>
  <joint name="wrist_pitch" type="revolute">
    <origin xyz="0 0 0.4318" rpy="1.5707963267948966 0 0"/>
    <parent link="link4"/>
    <child link="link5"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7453292519943295" upper="1.7453292519943295" velocity="5" effort="20.1"/>
    <dynamics damping="0.4272830209" friction="0.66600698"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0 0 0.032" rpy="0 0 0"/>
      <mass value="0.09"/>
      <inertia ixx="0.00015" ixy="0" ixz="0" iyy="0.00015" iyz="0" izz="4e-5"/>
    </inertial>
  </link>
  <joint name="wrist_yaw" type="revolute">
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <parent link="link5"/>
    <child link="link6"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.642575810304916" upper="4.642575810304916" velocity="5" effort="21.3"/>
    <dynamics damping="0.2158232533" friction="0.30367656"/>
  </joint>
  <link name="flange"/>
  <link name="tool0"/>
  <joint name="flange_joint" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="link6"/>
    <child link="flange"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="flange"/>
    <child link="tool0"/>
  </joint>
  <rbf_arm gravity="0 0 -9.81" coulomb_smoothing="0.01">
    <joint name="waist" armature="0.7840299686" coulomb_neg="27.2358285" qdd_max="15" inertia_exemption="carried over from paper6"/>
    <joint name="shoulder" armature="2.324814845" coulomb_neg="7.654865" qdd_max="15"/>
    <joint name="elbow" armature="0.5768733319" coulomb_neg="5.6391615" qdd_max="15" inertia_exemption="carried over from paper6"/>
    <joint name="wrist_roll" armature="0.1907906261" coulomb_neg="1.28501516" qdd_max="30"/>
    <joint name="wrist_pitch" armature="0.1707062917" coulomb_neg="1.0428835" qdd_max="30"/>
    <joint name="wrist_yaw" armature="0.1940645057" coulomb_neg="0.805203" qdd_max="30"/>
  </rbf_arm>
</robot>
