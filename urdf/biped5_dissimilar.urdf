<?xml version="1.0"?>
<!-- Five-dof point-foot biped with dissimilar leg links, Sec. 7.5.4 of the seed, parameters of
     Table 7.3 as labelled for the first step (l1 = l4 = 0.6 m, l2 = l5 = 0.4 m). For the second step
     the legs exchange roles (Table 7.3, 'j (2nd step)'): impctl.gait.five_dof.interchanged_robot
     builds that model from this file.
     Fixed at the stance foot, a passive pivot (assumptions A2-A3, Sec. 7.2.1); closed form of
     Appendix C. Planar, world x-z plane, gravity -z, joint axes -y: a positive angle turns +x
     towards +z, i.e. counter-clockwise, as the seed measures its joint angles (Sec. 7.2.1).
     The seed uses absolute link angles theta_j from the upward vertical, link j pointing from
     its joint along (-sin theta_j, cos theta_j) (Appendix C: G(j) = -g (...) sin theta_j). This
     URDF uses relative joints along the chain ankle - knee - hip(torso) - hip(swing thigh, whose
     motor sits on the torso, Sec. 7.4.1) - swing knee; the swing thigh hangs along -z of its
     frame so that q = 0 is standing straight with the legs together:
       theta1 = q1, theta2 = q1 + q2, theta3 = q1 + q2 + q3,
       theta4 = q1 + q2 + q3 + q4 + pi, theta5 = q1 + ... + q5 + pi
     (sidecar [seed] T, c). The relative-joint torques are the motor torques tau_2..tau_5. -->
<robot name="biped5_dissimilar">
  <link name="ground"/>
  <joint name="ankle" type="revolute">
    <!-- passive stance ankle: effort 0 (tau_1 = 0, Sec. 7.4.1) -->
    <parent link="ground"/><child link="shin_stance"/>
    <origin xyz="0 0 0.0000" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1e3" upper="1e3" effort="0" velocity="1e3"/>
  </joint>
  <link name="shin_stance">
    <inertial>
      <!-- link 1 (stance shin): l1 = 0.6 m, d1 = 0.3 m from the ankle, m1 = 2.0 kg, I1 = 0.06 kg m^2 (Table 7.3, 1st step) -->
      <origin xyz="0 0 0.3000" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.06" ixy="0" ixz="0" iyy="0.06" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.3000" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.6"/></geometry>
    </visual>
    <visual>
      <origin xyz="0 0 0.0000" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </visual>
  </link>
  <joint name="knee_stance" type="revolute">
    <!-- motor tau_2, at l1 = 0.6 m (Table 7.3, 1st step) -->
    <parent link="shin_stance"/><child link="thigh_stance"/>
    <origin xyz="0 0 0.6000" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1e3" upper="1e3" effort="1e3" velocity="1e3"/>
  </joint>
  <link name="thigh_stance">
    <inertial>
      <!-- link 2 (stance thigh): l2 = 0.4 m, d2 = 0.2 m from the knee, m2 = 2.0 kg, I2 = 0.027 kg m^2 (Table 7.3, 1st step) -->
      <origin xyz="0 0 0.2000" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.027" ixy="0" ixz="0" iyy="0.027" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.2000" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.4"/></geometry>
    </visual>
  </link>
  <joint name="hip_torso" type="revolute">
    <!-- motor tau_3, at the hip, l2 = 0.4 m above the knee (Table 7.3, 1st step) -->
    <parent link="thigh_stance"/><child link="torso"/>
    <origin xyz="0 0 0.4000" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1e3" upper="1e3" effort="1e3" velocity="1e3"/>
  </joint>
  <link name="torso">
    <inertial>
      <!-- link 3 (torso): l3 = 0.6 m, d3 = 0.3 m above the hip, m3 = 4.0 kg, I3 = 0.12 kg m^2 (Table 7.3, 1st step) -->
      <origin xyz="0 0 0.3000" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.12" ixy="0" ixz="0" iyy="0.12" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.3000" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.6"/></geometry>
    </visual>
    <visual>
      <origin xyz="0 0 0.3000" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
    </visual>
  </link>
  <joint name="torso_top_joint" type="fixed">
    <parent link="torso"/><child link="torso_top"/><origin xyz="0 0 0.6000" rpy="0 0 0"/>
  </joint>
  <link name="torso_top"/>
  <joint name="hip_swing" type="revolute">
    <!-- motor tau_4 on the torso (Sec. 7.4.1), at the hip -->
    <parent link="torso"/><child link="thigh_swing"/>
    <origin xyz="0 0 0.0000" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1e3" upper="1e3" effort="1e3" velocity="1e3"/>
  </joint>
  <link name="thigh_swing">
    <inertial>
      <!-- link 4 (swing thigh): l4 = 0.6 m, d4 = 0.3 m from the hip, m4 = 2.0 kg, I4 = 0.06 kg m^2 (Table 7.3, 1st step); it hangs along -z of its frame -->
      <origin xyz="0 0 -0.3000" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.06" ixy="0" ixz="0" iyy="0.06" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.3000" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.6"/></geometry>
    </visual>
  </link>
  <joint name="knee_swing" type="revolute">
    <!-- motor tau_5, at l4 = 0.6 m below the hip (Table 7.3, 1st step) -->
    <parent link="thigh_swing"/><child link="shin_swing"/>
    <origin xyz="0 0 -0.6000" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1e3" upper="1e3" effort="1e3" velocity="1e3"/>
  </joint>
  <link name="shin_swing">
    <inertial>
      <!-- link 5 (swing shin): l5 = 0.4 m, d5 = 0.2 m from the swing knee, m5 = 2.0 kg, I5 = 0.027 kg m^2 (Table 7.3, 1st step) -->
      <origin xyz="0 0 -0.2000" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.027" ixy="0" ixz="0" iyy="0.027" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2000" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.4"/></geometry>
    </visual>
    <visual>
      <origin xyz="0 0 -0.4000" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </visual>
  </link>
  <joint name="swing_foot_joint" type="fixed">
    <parent link="shin_swing"/><child link="swing_foot"/><origin xyz="0 0 -0.4000" rpy="0 0 0"/>
  </joint>
  <link name="swing_foot"/>
</robot>
