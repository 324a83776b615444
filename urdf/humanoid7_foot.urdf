<?xml version="1.0"?>
<!-- humanoid7 (urdf/humanoid7.urdf, Chapter 5, Tables 5.1-5.2) with a finite foot, for the
     validation of planned safe falls in a contact engine (impctl safe-fall validate):

       * the passive z-x-z Euler joints alpha, beta, gamma sit at the middle of the foot's toe
         edge (frame foot_contact at the world origin), so the planner's point-foot model
         pivots about the point the real foot pivots about when it tips over its toes;
       * the foot is a massless box sole, 0.20 m wide (local x), 0.30 m long (local +y from
         the toe edge: at alpha = 90 deg, local -y points towards world +x, the direction of
         the seed's initial lean, Eq. 5.18) and 0.04 m high; its collision box is the sole;
       * the ankle (bottom of the shank) is 0.12 m behind the toe edge on top of the sole;
         above the ankle the robot is humanoid7 unchanged (same links, inertias, limits);
       * every link has a collision cylinder equal to its visual, so the first body to touch
         the floor can be reported. -->
<robot name="humanoid7_foot">
  <link name="world"/>
  <joint name="foot_contact_joint" type="fixed">
    <parent link="world"/><child link="foot_contact"/><origin xyz="0 0 0"/>
  </joint>
  <link name="foot_contact"/>
  <!-- passive z-x-z Euler angles at the foot contact (Table 5.1, link 1: alpha, beta, gamma) -->
  <joint name="alpha" type="revolute">
    <parent link="foot_contact"/><child link="euler_1"/><origin xyz="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-1000" upper="1000" effort="0" velocity="1000"/>
  </joint>
  <link name="euler_1"/>
  <joint name="beta" type="revolute">
    <parent link="euler_1"/><child link="euler_2"/><origin xyz="0 0 0"/>
    <axis xyz="1 0 0"/><limit lower="-1000" upper="1000" effort="0" velocity="1000"/>
  </joint>
  <link name="euler_2"/>
  <joint name="gamma" type="revolute">
    <parent link="euler_2"/><child link="foot"/><origin xyz="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-1000" upper="1000" effort="0" velocity="1000"/>
  </joint>
  <link name="foot">
    <!-- massless box sole: x in [-0.10, 0.10], y in [0, 0.30], z in [0, 0.04] m -->
    <visual><origin xyz="0 0.15 0.02"/><geometry><box size="0.2 0.3 0.04"/></geometry>
      <material name="foot"><color rgba="0.3 0.3 0.35 1"/></material></visual>
    <collision><origin xyz="0 0.15 0.02"/><geometry><box size="0.2 0.3 0.04"/></geometry></collision>
  </link>
  <joint name="ankle" type="fixed">
    <parent link="foot"/><child link="shank"/><origin xyz="0 0.12 0.04"/>
  </joint>
  <link name="shank">
    <!-- first link: m = 1 kg, L = 0.5 m, r = 0.1 m, COM at 0.25 m (Table 5.2) -->
    <inertial>
      <origin xyz="0 0 0.25"/><mass value="1.0"/>
      <inertia ixx="0.023333333333333334" ixy="0" ixz="0" iyy="0.023333333333333334" iyz="0" izz="0.005"/>
    </inertial>
    <visual><origin xyz="0 0 0.25"/><geometry><cylinder radius="0.1" length="0.5"/></geometry>
      <material name="leg"><color rgba="0.35 0.55 0.85 1"/></material></visual>
    <collision><origin xyz="0 0 0.25"/><geometry><cylinder radius="0.1" length="0.5"/></geometry></collision>
  </link>
  <joint name="knee" type="revolute">
    <!-- theta1, rotation about x2 (Table 5.1); locked at 0 in the sidecar (Sec. 5.2.1) -->
    <parent link="shank"/><child link="thigh"/><origin xyz="0 0 0.5"/>
    <axis xyz="1 0 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="8"/>
  </joint>
  <link name="thigh">
    <!-- second link: m = 1 kg, L = 0.5 m, r = 0.1 m, COM at 0.25 m (Table 5.2) -->
    <inertial>
      <origin xyz="0 0 0.25"/><mass value="1.0"/>
      <inertia ixx="0.023333333333333334" ixy="0" ixz="0" iyy="0.023333333333333334" iyz="0" izz="0.005"/>
    </inertial>
    <visual><origin xyz="0 0 0.25"/><geometry><cylinder radius="0.1" length="0.5"/></geometry>
      <material name="leg"><color rgba="0.35 0.55 0.85 1"/></material></visual>
    <collision><origin xyz="0 0 0.25"/><geometry><cylinder radius="0.1" length="0.5"/></geometry></collision>
  </link>
  <joint name="hip" type="revolute">
    <!-- theta2, rotation about x2 (Table 5.1: link 3, first dof) -->
    <parent link="thigh"/><child link="hip_yaw_link"/><origin xyz="0 0 0.5"/>
    <axis xyz="1 0 0"/><limit lower="-3.0" upper="3.0" effort="100" velocity="8"/>
  </joint>
  <link name="hip_yaw_link"/>
  <joint name="waist" type="revolute">
    <!-- theta3, rotation about z3 (Table 5.1: link 3, second dof) -->
    <parent link="hip_yaw_link"/><child link="torso"/><origin xyz="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-3.1416" upper="3.1416" effort="100" velocity="8"/>
  </joint>
  <link name="torso">
    <!-- third link: m = 4 kg, L = 0.8 m, r = 0.25 m, COM at 0.4 m (Table 5.2) -->
    <inertial>
      <origin xyz="0 0 0.4"/><mass value="4.0"/>
      <inertia ixx="0.27583333333333335" ixy="0" ixz="0" iyy="0.27583333333333335" iyz="0" izz="0.125"/>
    </inertial>
    <visual><origin xyz="0 0 0.4"/><geometry><cylinder radius="0.25" length="0.8"/></geometry>
      <material name="torso"><color rgba="0.85 0.55 0.3 1"/></material></visual>
    <collision><origin xyz="0 0 0.4"/><geometry><cylinder radius="0.25" length="0.8"/></geometry></collision>
  </link>
  <joint name="shoulder" type="revolute">
    <!-- theta4, rotation about y4 (Table 5.1: link 4), at the top of the torso (L3 = 0.8 m) -->
    <parent link="torso"/><child link="arms"/><origin xyz="0 0 0.8"/>
    <axis xyz="0 1 0"/><limit lower="-3.1416" upper="3.1416" effort="100" velocity="8"/>
  </joint>
  <link name="arms">
    <!-- fourth link: m = 2 kg, L = 0.3 m, r = 0.05 m, COM on the joint (distance 0), Table 5.2;
         the cylinder axis is x4 (across the shoulders) -->
    <inertial>
      <origin xyz="0 0 0"/><mass value="2.0"/>
      <inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.01625" iyz="0" izz="0.01625"/>
    </inertial>
    <visual><origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.05" length="0.3"/></geometry>
      <material name="arms"><color rgba="0.3 0.75 0.4 1"/></material></visual>
    <collision><origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.05" length="0.3"/></geometry></collision>
  </link>
</robot>
