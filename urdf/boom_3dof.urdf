<?xml version="1.0"?>
<!--
  A 3-joint flexible aluminium boom: the macro that carries a whole UR5 as its micro (issue 12).

  Base yaw (z); shoulder pitch (y) 0.3 m above the base; two flexible aluminium tubes, the
  upper boom 1.2 m and the fore boom 1.0 m, joined by an elbow pitch (y).  The division frame
  boom_tip sits at the fore boom's end.  Tubes: outer diameter 100 mm, wall 3 mm, E = 70 GPa:
  I = pi/64 (D^4 - d^4) = 1.077e-6 m^4, EI = 75400 N m^2 in both bending planes;
  rho = 2700 kg/m^3: rho_A = 2.47 kg/m.  Hubs: the elbow drive 4 kg, the tip flange 1.5 kg.

  Use with mmm.compose (the UR5 hangs from the tip, its shoulder-pan joint on boom_tip):

    mmm.compose("urdf/boom_3dof.urdf", "ur5", "boom_tip", "urdf/boom_ur5.toml",
                placement=pin.SE3(pin.utils.rotate("x", pi), [0, 0, 0.089159]), prefix="ur5_")
-->
<robot name="boom_3dof" xmlns:mmm="urn:mmm:1">
  <link name="boom_base">
    <inertial><mass value="20.0"/><inertia ixx="0.5" ixy="0" ixz="0" iyy="0.5" iyz="0" izz="0.5"/></inertial>
    <visual><geometry><cylinder radius="0.12" length="0.1"/></geometry></visual>
  </link>
  <joint name="boom_yaw" type="revolute">
    <parent link="boom_base"/><child link="boom_turret"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="400" velocity="1"/>
  </joint>
  <link name="boom_turret">
    <inertial><origin xyz="0 0 0.15"/><mass value="8.0"/><inertia ixx="0.08" ixy="0" ixz="0" iyy="0.08" iyz="0" izz="0.04"/></inertial>
    <visual><origin xyz="0 0 0.15"/><geometry><cylinder radius="0.08" length="0.3"/></geometry></visual>
  </link>
  <joint name="boom_shoulder" type="revolute">
    <parent link="boom_turret"/><child link="boom_upper"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="600" velocity="1"/>
  </joint>
  <link name="boom_upper">
    <mmm:flexible EI="75400" rho_A="2.47" modes="2" damping="0.02"/>
    <inertial><origin xyz="0.6 0 0"/><mass value="2.964"/>
      <inertia ixx="7.0e-3" ixy="0" ixz="0" iyy="0.356" iyz="0" izz="0.356"/></inertial>
    <visual><origin xyz="0.6 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.05" length="1.2"/></geometry></visual>
  </link>
  <joint name="boom_elbow_hub_mount" type="fixed">
    <parent link="boom_upper"/><child link="boom_elbow_hub"/><origin xyz="1.2 0 0"/>
  </joint>
  <link name="boom_elbow_hub">
    <inertial><mass value="4.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <joint name="boom_elbow" type="revolute">
    <parent link="boom_upper"/><child link="boom_fore"/>
    <origin xyz="1.2 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.8" upper="2.8" effort="300" velocity="1"/>
  </joint>
  <link name="boom_fore">
    <mmm:flexible EI="75400" rho_A="2.47" modes="2" damping="0.02"/>
    <inertial><origin xyz="0.5 0 0"/><mass value="2.47"/>
      <inertia ixx="5.8e-3" ixy="0" ixz="0" iyy="0.206" iyz="0" izz="0.206"/></inertial>
    <visual><origin xyz="0.5 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.05" length="1.0"/></geometry></visual>
  </link>
  <joint name="boom_tip_mount" type="fixed">
    <parent link="boom_fore"/><child link="boom_tip"/><origin xyz="1.0 0 0"/>
  </joint>
  <link name="boom_tip">
    <inertial><mass value="1.5"/><inertia ixx="3e-3" ixy="0" ixz="0" iyy="3e-3" iyz="0" izz="3e-3"/></inertial>
  </link>
</robot>
