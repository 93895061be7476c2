<?xml version="1.0"?>
<!--
  A small rigid 3-DOF micro arm, to be mounted on a macro arm with mmm.compose.

  Root link micro_base (the division point: its motor housing), yaw (z) and pitch (y) about the
  same point, an upper link of 0.12 m along x, an elbow pitch (y) and a forelink of 0.10 m to the
  tip frame micro_tip.  Reach from the division point: [0.02, 0.22] m.  Aluminium tubes and small
  servo motors; masses in kg.
-->
<robot name="micro_3dof" xmlns:mmm="urn:mmm:1">
  <mmm:arm tip_frame="micro_tip"/>
  <mmm:joint name="micro_yaw" cost="1.0" weight="1.0"/>
  <mmm:joint name="micro_pitch" cost="1.0" weight="1.0"/>
  <mmm:joint name="micro_elbow" cost="1.0" weight="1.0"/>

  <material name="micro_orange"><color rgba="0.85 0.35 0.1 1"/></material>
  <material name="micro_dark"><color rgba="0.15 0.15 0.18 1"/></material>

  <link name="micro_base">
    <inertial><mass value="0.25"/><inertia ixx="6e-5" ixy="0" ixz="0" iyy="6e-5" iyz="0" izz="6e-5"/></inertial>
    <visual><geometry><cylinder radius="0.03" length="0.04"/></geometry><material name="micro_dark"/></visual>
  </link>
  <joint name="micro_yaw" type="continuous">
    <parent link="micro_base"/><child link="micro_turret"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit effort="5" velocity="6"/>
  </joint>
  <link name="micro_turret">
    <inertial><mass value="0.08"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
    <visual><geometry><sphere radius="0.022"/></geometry><material name="micro_dark"/></visual>
  </link>
  <joint name="micro_pitch" type="revolute">
    <parent link="micro_turret"/><child link="micro_link1"/>
    <origin xyz="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.8" upper="2.8" effort="5" velocity="6"/>
  </joint>
  <link name="micro_link1">
    <inertial><origin xyz="0.06 0 0"/><mass value="0.06"/><inertia ixx="1.5e-6" ixy="0" ixz="0" iyy="7.3e-5" iyz="0" izz="7.3e-5"/></inertial>
    <visual><origin xyz="0.06 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.008" length="0.12"/></geometry><material name="micro_orange"/></visual>
  </link>
  <joint name="micro_elbow" type="revolute">
    <parent link="micro_link1"/><child link="micro_link2"/>
    <origin xyz="0.12 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.9" upper="2.9" effort="3" velocity="6"/>
  </joint>
  <link name="micro_link2">
    <inertial><origin xyz="0.05 0 0"/><mass value="0.04"/><inertia ixx="8e-7" ixy="0" ixz="0" iyy="3.4e-5" iyz="0" izz="3.4e-5"/></inertial>
    <visual><origin xyz="0.05 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.006" length="0.10"/></geometry><material name="micro_orange"/></visual>
  </link>
  <joint name="micro_tip_mount" type="fixed">
    <parent link="micro_link2"/><child link="micro_tip"/><origin xyz="0.10 0 0"/>
  </joint>
  <link name="micro_tip">
    <inertial><mass value="0.02"/><inertia ixx="8e-7" ixy="0" ixz="0" iyy="8e-7" iyz="0" izz="8e-7"/></inertial>
    <visual><geometry><sphere radius="0.01"/></geometry><material name="micro_orange"/></visual>
  </link>
</robot>
