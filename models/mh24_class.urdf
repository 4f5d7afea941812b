<?xml version="1.0"?>
<!--
  A 6-joint, 24-kg-payload industrial arm of the Yaskawa MH-24 class, for dzlab's study
  `ffsgr-6dof` (seed 000, Section 4.2) and the chain benchmarks. NOT the manufacturer's data.

  Where the numbers come from:
  - kinematics: the public MH24 dimension drawing (S-L offset 150 mm, base to L axis 505 mm,
    lower arm 760 mm, U-axis offset 200 mm, forearm 795 mm, B to flange 100 mm; reach ~1.73 m);
  - joint ranges and speeds: the MH24 datasheet, rounded (S +-180 deg 197 deg/s, L +155/-105 deg
    190 deg/s, U +240/-85 deg 210 deg/s, R +-200 deg 410 deg/s, B +-150 deg 435 deg/s, T +-455 deg 700 deg/s);
  - masses: the datasheet's total (268 kg) split over base and links in proportions typical of
    this class (base 68 kg fixed; S 80, L 50, U 40, R 20, B 8, T 1.5 kg), plus a 12-kg grinding
    spindle on the flange;
  - inertias: uniform cylinders and boxes of the links' outer sizes about their centres of mass;
  - effort limits, damping and Coulomb friction: assumed, of the order of drives of this size
    (not published).
-->
<robot name="mh24_class">
  <link name="base_link">
    <!-- fixed to the floor; does not enter the dynamics -->
    <inertial>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <mass value="68.0"/>
      <inertia ixx="2.04" ixy="0" ixz="0" iyy="2.04" iyz="0" izz="3.06"/>
    </inertial>
  </link>
  <joint name="joint_1_s" type="revolute">
    <parent link="base_link"/>
    <child link="link_1_s"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="2500" velocity="3.4383"/>
    <dynamics damping="10.0" friction="20.0"/>
  </joint>
  <link name="link_1_s">
    <inertial>
      <origin xyz="0.05 0 0.1" rpy="0 0 0"/>
      <mass value="80.0"/>
      <inertia ixx="2.31667" ixy="0" ixz="0" iyy="2.31667" iyz="0" izz="2.5"/>
    </inertial>
  </link>
  <joint name="joint_2_l" type="revolute">
    <parent link="link_1_s"/>
    <child link="link_2_l"/>
    <origin xyz="0.15 0 0.205" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.8326" upper="2.70526" effort="2500" velocity="3.31613"/>
    <dynamics damping="10.0" friction="20.0"/>
  </joint>
  <link name="link_2_l">
    <inertial>
      <origin xyz="0 0 0.38" rpy="0 0 0"/>
      <mass value="50.0"/>
      <inertia ixx="2.66708" ixy="0" ixz="0" iyy="2.57333" iyz="0" izz="0.427083"/>
    </inertial>
  </link>
  <joint name="joint_3_u" type="revolute">
    <parent link="link_2_l"/>
    <child link="link_3_u"/>
    <origin xyz="0 0 0.76" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.48353" upper="4.18879" effort="1200" velocity="3.66519"/>
    <dynamics damping="5.0" friction="10.0"/>
  </joint>
  <link name="link_3_u">
    <inertial>
      <origin xyz="0.1 0 0.1" rpy="0 0 0"/>
      <mass value="40.0"/>
      <inertia ixx="0.508333" ixy="0" ixz="0" iyy="0.6" iyz="0" izz="0.508333"/>
    </inertial>
  </link>
  <joint name="joint_4_r" type="revolute">
    <parent link="link_3_u"/>
    <child link="link_4_r"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-3.49066" upper="3.49066" effort="160" velocity="7.15585"/>
    <dynamics damping="1.0" friction="2.0"/>
  </joint>
  <link name="link_4_r">
    <inertial>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <mass value="20.0"/>
      <inertia ixx="0.064" ixy="0" ixz="0" iyy="1.08538" iyz="0" izz="1.08538"/>
    </inertial>
  </link>
  <joint name="joint_5_b" type="revolute">
    <parent link="link_4_r"/>
    <child link="link_5_b"/>
    <origin xyz="0.795 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.61799" upper="2.61799" effort="160" velocity="7.59218"/>
    <dynamics damping="1.0" friction="2.0"/>
  </joint>
  <link name="link_5_b">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <mass value="8.0"/>
      <inertia ixx="0.03" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.025"/>
    </inertial>
  </link>
  <joint name="joint_6_t" type="revolute">
    <parent link="link_5_b"/>
    <child link="link_6_t"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-7.94125" upper="7.94125" effort="90" velocity="12.2173"/>
    <dynamics damping="0.5" friction="1.0"/>
  </joint>
  <link name="link_6_t">
    <inertial>
      <origin xyz="0.01 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.003" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/>
    </inertial>
  </link>
  <joint name="grinder_mount" type="fixed">
    <parent link="link_6_t"/>
    <child link="grinder"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="grinder">
    <!-- grinding spindle and disc, lumped into link_6_t by the loaders -->
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="12.0"/>
      <inertia ixx="0.0294" ixy="0" ixz="0" iyy="0.0547" iyz="0" izz="0.0547"/>
    </inertial>
  </link>
  <joint name="tool_tip" type="fixed">
    <parent link="grinder"/>
    <child link="tool0"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool0"/>
</robot>
