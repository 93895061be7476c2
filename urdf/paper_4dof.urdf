<?xml version="1.0"?>
<!--
  The planar 2 + 2 flexible macro-micro manipulator of Luo, Zhang & Sun (2007), section 3.

  Base at the origin, all joints about z, links 0.5, 0.5, 0.16, 0.16 m along x.
  The paper gives no material data; the values below are our choice (see README, "The paper arm"):
  macro links: aluminium strips 500 x 30 x 3 mm standing on edge (thin side in the plane of motion),
    E = 70 GPa, I = 30 mm * (3 mm)^3 / 12 = 6.75e-11 m^4 -> EI = 4.725 N m^2,
    rho = 2700 kg/m^3 -> rho_A = 0.243 kg/m (0.1215 kg per link);
    clamped-free first frequency of a bare link 9.9 Hz; the whole arm with its hubs and micro,
    joints locked and stretched out (q = 0): 0.90, 5.4, 17.9 and 47.0 Hz
    (mmm.frequency_report(arm, arm.neutral(), modes=3); tests/dynamics/test_frequencies.py checks
    these against the code and an independent FEM; with the 2 modes per link below the fourth
    comes out at 60 Hz, 28 % high, and mmm.natural_frequencies drops it).
  hubs: elbow motor 0.25 kg, micro base motor 0.12 kg, wrist motor 0.06 kg, payload 0.02 kg.
  micro links: rigid aluminium tubes, 0.04 kg and 0.03 kg.
  Normalisation weights eps_max, alpha_max and joint costs/weights are left at their defaults (1).
-->
<robot name="paper_4dof" xmlns:mmm="urn:mmm:1">
  <mmm:arm macro="joint1 joint2" micro="joint3 joint4" division_frame="macro_tip" tip_frame="tip"/>

  <material name="strip"><color rgba="0.75 0.78 0.82 1"/></material>
  <material name="motor"><color rgba="0.15 0.15 0.18 1"/></material>
  <material name="micro"><color rgba="0.85 0.35 0.1 1"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 -0.03"/>
      <geometry><cylinder radius="0.04" length="0.04"/></geometry>
      <material name="motor"/>
    </visual>
  </link>

  <joint name="joint1" type="continuous">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="20" velocity="3"/>
  </joint>

  <link name="link1">
    <mmm:flexible EI="4.725" rho_A="0.243" modes="2" damping="0.02"/>
    <inertial>
      <origin xyz="0.25 0 0"/>
      <mass value="0.1215"/>
      <inertia ixx="9.2e-6" ixy="0" ixz="0" iyy="2.540e-3" iyz="0" izz="2.531e-3"/>
    </inertial>
    <visual>
      <origin xyz="0.25 0 0"/>
      <geometry><box size="0.5 0.003 0.03"/></geometry>
      <material name="strip"/>
    </visual>
  </link>

  <joint name="elbow_hub_mount" type="fixed">
    <parent link="link1"/>
    <child link="elbow_hub"/>
    <origin xyz="0.5 0 0"/>
  </joint>

  <link name="elbow_hub">
    <inertial>
      <mass value="0.25"/>
      <inertia ixx="7.24e-5" ixy="0" ixz="0" iyy="7.24e-5" iyz="0" izz="7.8e-5"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.025" length="0.04"/></geometry>
      <material name="motor"/>
    </visual>
  </link>

  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="10" velocity="3"/>
  </joint>

  <link name="link2">
    <mmm:flexible EI="4.725" rho_A="0.243" modes="2" damping="0.02"/>
    <inertial>
      <origin xyz="0.25 0 0"/>
      <mass value="0.1215"/>
      <inertia ixx="9.2e-6" ixy="0" ixz="0" iyy="2.540e-3" iyz="0" izz="2.531e-3"/>
    </inertial>
    <visual>
      <origin xyz="0.25 0 0"/>
      <geometry><box size="0.5 0.003 0.03"/></geometry>
      <material name="strip"/>
    </visual>
  </link>

  <joint name="macro_tip_mount" type="fixed">
    <parent link="link2"/>
    <child link="macro_tip"/>
    <origin xyz="0.5 0 0"/>
  </joint>

  <!-- the division point: end of the macro arm, base of the micro arm (its motor) -->
  <link name="macro_tip">
    <inertial>
      <mass value="0.12"/>
      <inertia ixx="2.1e-5" ixy="0" ixz="0" iyy="2.1e-5" iyz="0" izz="2.4e-5"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.02" length="0.03"/></geometry>
      <material name="motor"/>
    </visual>
  </link>

  <joint name="joint3" type="continuous">
    <parent link="macro_tip"/>
    <child link="link3"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="2" velocity="6"/>
  </joint>

  <link name="link3">
    <inertial>
      <origin xyz="0.08 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="8.53e-5" iyz="0" izz="8.53e-5"/>
    </inertial>
    <visual>
      <origin xyz="0.08 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.006" length="0.16"/></geometry>
      <material name="micro"/>
    </visual>
  </link>

  <joint name="wrist_hub_mount" type="fixed">
    <parent link="link3"/>
    <child link="wrist_hub"/>
    <origin xyz="0.16 0 0"/>
  </joint>

  <link name="wrist_hub">
    <inertial>
      <mass value="0.06"/>
      <inertia ixx="6.5e-6" ixy="0" ixz="0" iyy="6.5e-6" iyz="0" izz="6.75e-6"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.015" length="0.025"/></geometry>
      <material name="motor"/>
    </visual>
  </link>

  <joint name="joint4" type="continuous">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.16 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="1" velocity="6"/>
  </joint>

  <link name="link4">
    <inertial>
      <origin xyz="0.08 0 0"/>
      <mass value="0.03"/>
      <inertia ixx="8e-7" ixy="0" ixz="0" iyy="6.4e-5" iyz="0" izz="6.4e-5"/>
    </inertial>
    <visual>
      <origin xyz="0.08 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.005" length="0.16"/></geometry>
      <material name="micro"/>
    </visual>
  </link>

  <joint name="tip_mount" type="fixed">
    <parent link="link4"/>
    <child link="tip"/>
    <origin xyz="0.16 0 0"/>
  </joint>

  <!-- the tip: a small payload -->
  <link name="tip">
    <inertial>
      <mass value="0.02"/>
      <inertia ixx="8e-7" ixy="0" ixz="0" iyy="8e-7" iyz="0" izz="8e-7"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.012"/></geometry>
      <material name="micro"/>
    </visual>
  </link>
</robot>
