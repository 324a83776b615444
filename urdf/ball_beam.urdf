<?xml version="1.0"?>
<!-- Ball and beam, Sec. 4.5.2 of the seed: Eq. (4.44) with the parameters of Eqs. (4.48), (4.52):
     ball mass M = 1 kg, ball inertia J_b = 0, beam inertia J = L^2 = 1 kg m^2, L = 1 m.
     Planar, in the world x-z plane; gravity -z; the beam angle theta turns +x towards +z
     (axis -y), so G_theta = g M r cos theta and G_r = g M sin theta (Eq. 4.44).
     The ball's centre moves along the beam axis (as in Eq. 4.44, which ignores the offset R of the
     centre above the beam). The ball rolls on the beam: its spin joint `ball_spin` (relative to
     the beam) mimics r with multiplier -1/R, R = 0.05 m (the seed gives no radius; R only
     matters when J_b > 0). With J_b = 0, as in Eq. (4.48), the rolling adds nothing; with
     J_b > 0 the rolling gives M_11 = M + J_b/R^2 (Eq. 4.44) but also M_12 = -J_b/R, which
     Eq. (4.44) neglects. The seed orders q = [r, theta] (Eq. 4.43); the sidecar permutes. -->
<robot name="ball_beam">
  <link name="base"/>
  <joint name="beam" type="revolute">
    <!-- active: u = [0, tau] (Eq. 4.43) -->
    <parent link="base"/><child link="beam_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1e3" upper="1e3" effort="1e3" velocity="1e3"/>
  </joint>
  <link name="beam_link">
    <inertial>
      <!-- J = L^2 = 1 kg m^2 about the pivot (Eq. 4.48, L = 1 m Eq. 4.52); the beam mass is not
           given and does not enter (its COM is on the pivot): 1 kg -->
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="1.0" iyz="0" izz="1.0"/>
    </inertial>
    <visual>
      <!-- beam of length 2L = 2 m (Sec. 4.5.2.1) -->
      <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.02 0.05 2.0"/></geometry>
    </visual>
  </link>
  <joint name="ball" type="prismatic">
    <!-- passive: effort 0; r along the beam (Eq. 4.43) -->
    <parent link="beam_link"/><child link="ball_centre"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-1e3" upper="1e3" effort="0" velocity="1e3"/>
  </joint>
  <link name="ball_centre"/>
  <joint name="ball_spin" type="revolute">
    <!-- rolling without slipping on the beam: spin = -r / R, R = 0.05 m -->
    <parent link="ball_centre"/><child link="ball_body"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1e6" upper="1e6" effort="0" velocity="1e6"/>
    <mimic joint="ball" multiplier="-20.0" offset="0"/>
  </joint>
  <link name="ball_body">
    <inertial>
      <!-- M = 1 kg, J_b = 0 (Eq. 4.48); the 1e-13 kg m^2 only keeps the URDF physically valid
           (J_b/R^2 = 4e-11 relative to M) -->
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="1e-13" ixy="0" ixz="0" iyy="1e-13" iyz="0" izz="1e-13"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </visual>
  </link>
</robot>
