<?xml version="1.0"?>
<!--
  The XL-330 pendulum bench of data/xl330-pendulum/ (Rhoban/bam's test bench) as a rigid body:
  a point mass of 0.49 kg at 0.10 m from the servo axis (the logs' `mass` and `length`), angle 0
  hanging down, the axis along +y so that gravity (-z) gives the torque -m g l sin q.
  The servo itself (motor, gearbox armature, friction) is NOT here: the compensation study
  (scenarios/servo/compensation/) uses this file as the controllers' nominal model (m l^2, m g l)
  and takes the identified servo model as its plant.
-->
<robot name="xl330_pendulum">
  <link name="base_link">
    <!-- the servo's body, fixed to the bench: does not enter the dynamics -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.018"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <joint name="servo" type="revolute">
    <parent link="base_link"/>
    <child link="pendulum"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="0.6" velocity="10.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="pendulum">
    <!-- point mass: the load of the logs; the bar's own inertia is not stated by the bench -->
    <inertial>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <mass value="0.49"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
</robot>
