<?xml version="1.0"?>
<!--
  The two-link planar flexible arm of De Luca & Siciliano, "Closed-form dynamic model of planar
  multilink lightweight robots", IEEE Trans. SMC 21(4), 1991 (reference [6] of Luo, Zhang & Sun),
  used by mmm to validate its flexible dynamics (tests/test_dynamics.py, docs/dynamics.md).

  Both links: L = 0.5 m, rho_A = 0.2 kg/m (0.1 kg), EI = 1 N m^2, about z in the x-y plane.
  Hub inertias 0.1 kg m^2 at both joints (hub 1 on the base joint, hub 2 at the elbow with its
  1 kg mass), payload 0.1 kg with 5e-4 kg m^2 at the tip of link 2.
  Published clamped-mass mode frequencies: 0.48, 1.80 Hz (link 1), 2.18, 15.91 Hz (link 2).

  mmm needs a 2-joint micro arm: two massless 0.05 m sticks (joint3, joint4) carry the tip frame; the
  payload sits on joint3's axis, so with the joints locked it is exactly De Luca & Siciliano's tip
  load.  The massless micro makes this a frequency benchmark, not an arm to simulate.
  The links' own inertials are slender rods (m L^2 / 12), replaced by the distributed rho_A mass
  in the flexible model.
-->
<robot name="deluca_2link" xmlns:mmm="urn:mmm:1">
  <mmm:arm macro="joint1 joint2" micro="joint3 joint4" division_frame="link2_tip" tip_frame="tip"/>

  <link name="base_link"/>

  <joint name="joint1" type="continuous">
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="0 0 1"/>
  </joint>

  <link name="link1">
    <mmm:flexible EI="1.0" rho_A="0.2" modes="2"/>
    <inertial>
      <origin xyz="0.25 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1e-8" ixy="0" ixz="0" iyy="2.0833333e-3" iyz="0" izz="2.0833333e-3"/>
    </inertial>
  </link>

  <!-- hub 1: the base motor's rotor, on joint 1 at the link root -->
  <joint name="hub1_mount" type="fixed">
    <parent link="link1"/>
    <child link="hub1"/>
    <origin xyz="0 0 0"/>
  </joint>
  <link name="hub1">
    <inertial>
      <mass value="1e-6"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="0.1"/>
    </inertial>
  </link>

  <!-- hub 2: the elbow motor, 1 kg and 0.1 kg m^2, at the tip of link 1 -->
  <joint name="hub2_mount" type="fixed">
    <parent link="link1"/>
    <child link="hub2"/>
    <origin xyz="0.5 0 0"/>
  </joint>
  <link name="hub2">
    <inertial>
      <mass value="1.0"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="0.1"/>
    </inertial>
  </link>

  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>

  <link name="link2">
    <mmm:flexible EI="1.0" rho_A="0.2" modes="2"/>
    <inertial>
      <origin xyz="0.25 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1e-8" ixy="0" ixz="0" iyy="2.0833333e-3" iyz="0" izz="2.0833333e-3"/>
    </inertial>
  </link>

  <joint name="link2_tip_mount" type="fixed">
    <parent link="link2"/>
    <child link="link2_tip"/>
    <origin xyz="0.5 0 0"/>
  </joint>
  <link name="link2_tip"/>

  <joint name="joint3" type="continuous">
    <parent link="link2_tip"/>
    <child link="payload"/>
    <axis xyz="0 0 1"/>
  </joint>

  <!-- the payload: 0.1 kg, 5e-4 kg m^2, on joint 3's axis -->
  <link name="payload">
    <inertial>
      <mass value="0.1"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="5e-4"/>
    </inertial>
  </link>

  <joint name="joint4" type="continuous">
    <parent link="payload"/>
    <child link="pointer"/>
    <origin xyz="0.05 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="pointer"/>

  <joint name="pointer_mount" type="fixed">
    <parent link="pointer"/>
    <child link="tip"/>
    <origin xyz="0.05 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
