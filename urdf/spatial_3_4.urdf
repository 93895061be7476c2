<?xml version="1.0"?>
<!--
  A spatial 3 + 4 flexible macro-micro arm: urdf/spatial_6dof.urdf with a fourth micro joint
  (a wrist pitch micro_wrist, +-2.5 rad, 0.06 m before the tip), so that the micro is
  redundant for the 3-D tip position (docs/redundancy.md; test arm of mmm).

  The rest as in spatial_6dof.urdf:

  Macro: base yaw (z), shoulder pitch (y) 0.1 m above the base, two flexible aluminium tubes of
  0.5 m (upper arm, forearm) joined by an elbow pitch (y).  Micro: a rigid 3R arm at the macro
  tip: yaw (z) and pitch (y) at the same point, links 0.16 m and 0.12 m, elbow pitch (y).
  Tubes: outer diameter 20 mm, wall 1.5 mm, E = 70 GPa: I = 2.85e-9 m^4, EI = 199 N m^2 in both
  bending planes; rho = 2700 kg/m^3: rho_A = 0.235 kg/m.
-->
<robot name="spatial_3_4" xmlns:mmm="urn:mmm:1">
  <mmm:arm macro="yaw shoulder elbow" micro="micro_yaw micro_pitch micro_elbow micro_wrist"
           division_frame="macro_tip" tip_frame="tip"/>

  <link name="base_link">
    <inertial><mass value="2.0"/><inertia ixx="4e-3" ixy="0" ixz="0" iyy="4e-3" iyz="0" izz="4e-3"/></inertial>
  </link>
  <joint name="yaw" type="continuous">
    <parent link="base_link"/><child link="turret"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <link name="turret">
    <inertial><origin xyz="0 0 0.05"/><mass value="0.8"/><inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="5e-4"/></inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="turret"/><child link="upper_arm"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="30" velocity="2"/>
  </joint>
  <link name="upper_arm">
    <mmm:flexible EI="199" rho_A="0.235" modes="2" damping="0.02"/>
    <inertial><origin xyz="0.25 0 0"/><mass value="0.1175"/>
      <inertia ixx="1.1e-5" ixy="0" ixz="0" iyy="2.45e-3" iyz="0" izz="2.45e-3"/></inertial>
    <visual><origin xyz="0.25 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.01" length="0.5"/></geometry></visual>
  </link>
  <joint name="elbow_hub_mount" type="fixed">
    <parent link="upper_arm"/><child link="elbow_hub"/><origin xyz="0.5 0 0"/>
  </joint>
  <link name="elbow_hub">
    <inertial><mass value="0.3"/><inertia ixx="8e-5" ixy="0" ixz="0" iyy="8e-5" iyz="0" izz="8e-5"/></inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3.0" upper="3.0" effort="15" velocity="2"/>
  </joint>
  <link name="forearm">
    <mmm:flexible EI="199" rho_A="0.235" modes="2" damping="0.02"/>
    <inertial><origin xyz="0.25 0 0"/><mass value="0.1175"/>
      <inertia ixx="1.1e-5" ixy="0" ixz="0" iyy="2.45e-3" iyz="0" izz="2.45e-3"/></inertial>
    <visual><origin xyz="0.25 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.01" length="0.5"/></geometry></visual>
  </link>
  <joint name="macro_tip_mount" type="fixed">
    <parent link="forearm"/><child link="macro_tip"/><origin xyz="0.5 0 0"/>
  </joint>
  <link name="macro_tip">
    <inertial><mass value="0.15"/><inertia ixx="3e-5" ixy="0" ixz="0" iyy="3e-5" iyz="0" izz="3e-5"/></inertial>
  </link>
  <joint name="micro_yaw" type="continuous">
    <parent link="macro_tip"/><child link="micro_turret"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <link name="micro_turret">
    <inertial><mass value="0.05"/><inertia ixx="5e-6" ixy="0" ixz="0" iyy="5e-6" iyz="0" izz="5e-6"/></inertial>
  </link>
  <joint name="micro_pitch" type="revolute">
    <parent link="micro_turret"/><child link="micro_link1"/>
    <origin xyz="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.8" upper="2.8" effort="2" velocity="6"/>
  </joint>
  <link name="micro_link1">
    <inertial><origin xyz="0.08 0 0"/><mass value="0.04"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="8.5e-5" iyz="0" izz="8.5e-5"/></inertial>
    <visual><origin xyz="0.08 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.006" length="0.16"/></geometry></visual>
  </link>
  <joint name="micro_elbow" type="continuous">
    <parent link="micro_link1"/><child link="micro_link2"/>
    <origin xyz="0.16 0 0"/><axis xyz="0 1 0"/>
  </joint>
  <link name="micro_link2">
    <inertial><origin xyz="0.06 0 0"/><mass value="0.03"/><inertia ixx="8e-7" ixy="0" ixz="0" iyy="3.6e-5" iyz="0" izz="3.6e-5"/></inertial>
    <visual><origin xyz="0.06 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.005" length="0.12"/></geometry></visual>
  </link>
  <joint name="micro_wrist" type="revolute">
    <parent link="micro_link2"/><child link="micro_link3"/>
    <origin xyz="0.12 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="2" velocity="6"/>
  </joint>
  <link name="micro_link3">
    <inertial><origin xyz="0.03 0 0"/><mass value="0.02"/>
      <inertia ixx="4e-7" ixy="0" ixz="0" iyy="6e-6" iyz="0" izz="6e-6"/></inertial>
  </link>
  <joint name="tip_mount" type="fixed">
    <parent link="micro_link3"/><child link="tip"/><origin xyz="0.06 0 0"/>
  </joint>
  <link name="tip">
    <inertial><mass value="0.02"/><inertia ixx="8e-7" ixy="0" ixz="0" iyy="8e-7" iyz="0" izz="8e-7"/></inertial>
  </link>
</robot>
