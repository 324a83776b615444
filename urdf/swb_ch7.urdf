<?xml version="1.0"?>
<!-- Synthetic-Wheel Biped of Chapter 7 of the seed (Sec. 7.3.1), parameters of Table 7.1 (both legs
     alike), closed form of Appendix B.
     Planar, in the world x-z plane; gravity is -z. Joint axes are -y so that a positive angle
     turns +x towards +z (counter-clockwise). Coordinates (Eq. 7.14): theta = stance-leg angle from
     the downward vertical (passive), phi = torso angle relative to the stance leg, psi = swing-leg
     angle relative to the stance leg (both actuated, tau2 and tau3). The torso points along the
     stance leg at phi = 0, so upright is phi = pi (b1 = pi, Eq. 7.21). The arc feet have radius R
     equal to the leg length (Table 7.1: R = l = 0.635 m), centred at the hip, so the hip stays at
     height R and rolls without slipping: x_hip = -R theta, the prismatic joint `rolling`
     mimicking `stance` with multiplier -R. The seed's coordinates are the URDF's (T = I). -->
<robot name="swb_ch7">
  <link name="base"/>
  <joint name="rolling" type="prismatic">
    <!-- hip at height R = 0.635 m (Table 7.1); rolling without slip x_hip = -R theta -->
    <parent link="base"/><child link="hip"/>
    <origin xyz="0 0 0.635" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-1e3" upper="1e3" effort="0" velocity="1e3"/>
    <mimic joint="stance" multiplier="-0.635" offset="0"/>
  </joint>
  <link name="hip"/>
  <joint name="contact_joint" type="fixed">
    <!-- the ground contact is directly below the hip (arc foot centred at the hip) -->
    <parent link="hip"/><child link="contact"/><origin xyz="0 0 -0.635" rpy="0 0 0"/>
  </joint>
  <link name="contact"/>
  <joint name="stance" type="revolute">
    <!-- passive: effort 0 (T = [0, tau2, tau3], Eq. 7.14) -->
    <parent link="hip"/><child link="stance_leg"/>
    <origin xyz="0 0 0.0000" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1e3" upper="1e3" effort="0" velocity="1e3"/>
  </joint>
  <link name="stance_leg">
    <inertial>
      <!-- stance leg of Table 7.1: m = 2.64 kg, I = 0.111 kg m^2 about the COM, d = 0.32 m; the COM is R - d = 0.315 m from the hip (Appendix B: G(1) has m_st (R - d_st) sin theta) -->
      <origin xyz="0 0 -0.3150" rpy="0 0 0"/>
      <mass value="2.64"/>
      <inertia ixx="0.111" ixy="0" ixz="0" iyy="0.111" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.3175" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.635"/></geometry>
    </visual>
    <visual>
      <!-- arc foot of radius R = 0.635 m and arc beta = 22.5 deg (Table 7.1), drawn as its chord
           2 R sin(beta/2) = 0.2478 m -->
      <origin xyz="0 0 -0.6225" rpy="0 0 0"/>
      <geometry><box size="0.2478 0.05 0.02"/></geometry>
    </visual>
  </link>
  <joint name="hip_torso" type="revolute">
    <!-- active (tau2, Eq. 7.14), relative to the stance leg, at the hip -->
    <parent link="stance_leg"/><child link="torso_link"/>
    <origin xyz="0 0 0.0000" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1e3" upper="1e3" effort="1e3" velocity="1e3"/>
  </joint>
  <link name="torso_link">
    <inertial>
      <!-- torso of Table 7.1: l_t = 0.457 m, m_t = 11.87 kg, I_t = 0.198 kg m^2, d_t = 0.307 m. Appendix B puts the COM at l_t - d_t = 0.150 m from the hip (G(2) = m_t (l_t - d_t) sin(theta + phi) g); it lies along -z of this link, i.e. above the hip at phi = pi -->
      <origin xyz="0 0 -0.1500" rpy="0 0 0"/>
      <mass value="11.87"/>
      <inertia ixx="0.198" ixy="0" ixz="0" iyy="0.198" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2285" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.457"/></geometry>
    </visual>
    <visual>
      <origin xyz="0 0 -0.1500" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
    </visual>
  </link>
  <joint name="torso_top_joint" type="fixed">
    <parent link="torso_link"/><child link="torso_top"/><origin xyz="0 0 -0.4570" rpy="0 0 0"/>
  </joint>
  <link name="torso_top"/>
  <joint name="swing" type="revolute">
    <!-- active (tau3, Eq. 7.14), relative to the stance leg, at the hip -->
    <parent link="stance_leg"/><child link="swing_leg"/>
    <origin xyz="0 0 0.0000" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1e3" upper="1e3" effort="1e3" velocity="1e3"/>
  </joint>
  <link name="swing_leg">
    <inertial>
      <!-- swing leg of Table 7.1: m = 2.64 kg, I = 0.111 kg m^2 about the COM, d = 0.32 m; the COM is R - d = 0.315 m from the hip (Appendix B: G(1) has m_st (R - d_st) sin theta) -->
      <origin xyz="0 0 -0.3150" rpy="0 0 0"/>
      <mass value="2.64"/>
      <inertia ixx="0.111" ixy="0" ixz="0" iyy="0.111" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.3175" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.635"/></geometry>
    </visual>
    <visual>
      <!-- arc foot of radius R = 0.635 m and arc beta = 22.5 deg (Table 7.1), drawn as its chord
           2 R sin(beta/2) = 0.2478 m -->
      <origin xyz="0 0 -0.6225" rpy="0 0 0"/>
      <geometry><box size="0.2478 0.05 0.02"/></geometry>
    </visual>
  </link>
  <joint name="swing_foot_joint" type="fixed">
    <parent link="swing_leg"/><child link="swing_foot"/><origin xyz="0 0 -0.6350" rpy="0 0 0"/>
  </joint>
  <link name="swing_foot"/>
</robot>
