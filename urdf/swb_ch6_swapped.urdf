<?xml version="1.0"?>
<!-- Synthetic-Wheel Biped of Chapter 6 of the seed, parameters of Table 6.1, closed form of
     Appendix B. This file: the OUTER leg is the stance leg, the INNER leg swings (after an odd number of leg
     interchanges; swb_ch6.urdf has the inner leg in stance).
     Planar, in the world x-z plane; gravity is -z. Joint axes are -y so that a positive angle
     turns +x towards +z. Coordinates (Eq. 6.2): theta = stance-leg angle from the downward
     vertical (passive), phi = torso angle relative to the stance leg, psi = swing-leg angle
     relative to the stance leg (both actuated). The torso points along the stance leg at phi = 0,
     so the upright posture is (theta, phi, psi) = (0, pi, 0) and alpha = theta + phi - pi
     (Eq. 6.5) is the torso angle from the vertical. The arc feet have radius R equal to the
     leg length, centred at the hip, so the hip stays at height R and rolls without slipping:
     x_hip = -R theta, the prismatic joint `rolling` mimicking `stance` with multiplier -R.
     Leg interchange (Eqs. 6.7-6.8) swaps the inner and outer legs between stance and swing:
     the other URDF of the pair holds the swapped parameters. -->
<robot name="swb_ch6_swapped">
  <link name="base"/>
  <joint name="rolling" type="prismatic">
    <!-- hip at height R = 0.635 m (Table 6.1); rolling without slip x_hip = -R theta -->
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
    <!-- passive: effort 0 (T = [0, tau2, tau3], Eq. 6.2) -->
    <parent link="hip"/><child link="stance_leg"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1e3" upper="1e3" effort="0" velocity="1e3"/>
  </joint>
  <link name="stance_leg">
    <!-- stance leg = the outer leg of Table 6.1: m = 3.64 kg, I = 0.128 kg m^2 about the
         COM, d = 0.355 m. Appendix B puts the COM at R - d = 0.280 m from the hip along the leg
         (G(1) has m_st (R - d_st) sin(theta), G(3) has m_sw (R - d_sw) sin(theta + psi)). -->
    <inertial>
      <origin xyz="0 0 -0.280" rpy="0 0 0"/>
      <mass value="3.64"/>
      <inertia ixx="0.128" ixy="0" ixz="0" iyy="0.128" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <!-- leg length 0.635 m (Table 6.1) -->
      <origin xyz="0 0 -0.3175" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.635"/></geometry>
    </visual>
    <visual>
      <!-- arc foot of radius R = 0.635 m and arc beta = 22.5 deg (Table 6.1), drawn as its chord
           2 R sin(beta/2) = 0.2478 m -->
      <origin xyz="0 0 -0.6228" rpy="0 0 0"/>
      <geometry><box size="0.2478 0.05 0.02"/></geometry>
    </visual>
  </link>
  <joint name="hip_torso" type="revolute">
    <!-- active (tau2, Eq. 6.2), relative to the stance leg, at the hip. (Pinocchio orders sibling
         joints by name: hip_torso < swing keeps the seed order theta, phi, psi.) -->
    <parent link="stance_leg"/><child link="torso_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1e3" upper="1e3" effort="1e3" velocity="1e3"/>
  </joint>
  <link name="torso_link">
    <!-- torso of Table 6.1: l_t = 0.457 m, m_t = 11.87 kg, I_t = 0.198 kg m^2, d_t = 0.307 m.
         Appendix B puts the COM at l_t - d_t = 0.150 m from the hip (G(2) = m_t (l_t - d_t)
         sin(theta + phi) g); it lies along -z of this link, i.e. above the hip at phi = pi. -->
    <inertial>
      <origin xyz="0 0 -0.150" rpy="0 0 0"/>
      <mass value="11.87"/>
      <inertia ixx="0.198" ixy="0" ixz="0" iyy="0.198" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2285" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.457"/></geometry>
    </visual>
    <visual>
      <origin xyz="0 0 -0.150" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
    </visual>
  </link>
  <joint name="torso_top_joint" type="fixed">
    <parent link="torso_link"/><child link="torso_top"/><origin xyz="0 0 -0.457" rpy="0 0 0"/>
  </joint>
  <link name="torso_top"/>
  <joint name="swing" type="revolute">
    <!-- active (tau3, Eq. 6.2), relative to the stance leg, at the hip -->
    <parent link="stance_leg"/><child link="swing_leg"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1e3" upper="1e3" effort="1e3" velocity="1e3"/>
  </joint>
  <link name="swing_leg">
    <!-- swing leg = the inner leg of Table 6.1: m = 1.64 kg, I = 0.094 kg m^2 about the
         COM, d = 0.285 m. Appendix B puts the COM at R - d = 0.350 m from the hip along the leg
         (G(1) has m_st (R - d_st) sin(theta), G(3) has m_sw (R - d_sw) sin(theta + psi)). -->
    <inertial>
      <origin xyz="0 0 -0.350" rpy="0 0 0"/>
      <mass value="1.64"/>
      <inertia ixx="0.094" ixy="0" ixz="0" iyy="0.094" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <!-- leg length 0.635 m (Table 6.1) -->
      <origin xyz="0 0 -0.3175" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.635"/></geometry>
    </visual>
    <visual>
      <!-- arc foot of radius R = 0.635 m and arc beta = 22.5 deg (Table 6.1), drawn as its chord
           2 R sin(beta/2) = 0.2478 m -->
      <origin xyz="0 0 -0.6228" rpy="0 0 0"/>
      <geometry><box size="0.2478 0.05 0.02"/></geometry>
    </visual>
  </link>
</robot>
