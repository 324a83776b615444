<?xml version="1.0"?>
<!-- Seven-dof 3-D humanoid of Chapter 5 of the seed (Tables 5.1 and 5.2). Figure 5.1 is
     missing from the seed; the geometry below is impctl's reconstruction (README, "humanoid7"):

       * The foot is a point contact with the floor at the world origin (frame foot_contact);
         link 1 (shank) is attached to it through three passive rotations, z-x-z Euler angles
         alpha, beta, gamma (Table 5.1), realised as three revolute joints with massless
         intermediate links. At alpha = beta = gamma = 0 every link axis points up (+z).
       * Link 1 (shank, 1 kg, 0.5 m), knee theta1 about x2 (locked at 0: six-dof model),
         link 2 (thigh, 1 kg, 0.5 m), hip theta2 about x2 (pitch), then theta3 about z3 (torso
         yaw), link 3 (torso, 4 kg, 0.8 m), and at the top of the torso theta4 about y4:
         link 4 (2 kg, 0.3 m, COM on the joint axis, Table 5.2 "distance 0") is a bar along x4
         across the shoulders (arms), swinging in the frontal plane.
       * Links are solid cylinders (Table 5.2 radius), COM at "distance from C.M." from the
         proximal joint along the link axis. Inertias are those of solid cylinders:
         axial m r^2 / 2, transverse m (3 r^2 + L^2) / 12.
       * Velocity and effort limits are impctl's choice (the seed states none): 8 rad/s and
         100 N m for the actuated joints, used only to report Remark 5.5.1's concern.
     The seed's q0 = (90, 10, 0, -10, 0, 0) deg (Eq. 5.18) then has the legs leaning 10 deg
     towards world +x with the torso upright: psi = 0, phi = 6.9 deg. -->
<robot name="humanoid7">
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
    <parent link="euler_2"/><child link="shank"/><origin xyz="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-1000" upper="1000" effort="0" velocity="1000"/>
  </joint>
  <link name="shank">
    <!-- first link: m = 1 kg, L = 0.5 m, r = 0.1 m, COM at 0.25 m (Table 5.2) -->
    <inertial>
      <origin xyz="0 0 0.25"/><mass value="1.0"/>
      <inertia ixx="0.023333333333333334" ixy="0" ixz="0" iyy="0.023333333333333334" iyz="0" izz="0.005"/>
    </inertial>
    <visual><origin xyz="0 0 0.25"/><geometry><cylinder radius="0.1" length="0.5"/></geometry>
      <material name="leg"><color rgba="0.35 0.55 0.85 1"/></material></visual>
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
  </link>
</robot>
