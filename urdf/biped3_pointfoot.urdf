<?xml version="1.0"?>
<!-- Point-foot three-link biped of Sec. 7.3.2 of the seed: the Synthetic-Wheel Biped of Table 7.1
     with its arc feet replaced by point feet (Fig. 7.6). The seed gives no other parameters, so
     the links are those of Table 7.1 with the COM distances of Appendix B (leg COM R - d = 0.315 m
     from the hip, torso COM l_t - d_t = 0.150 m from the hip) and l_st = l_sw = 0.635 m.
     Fixed at the stance foot, a passive pivot. Planar, world x-z plane, gravity -z, joint axes -y
     (a positive angle turns +x towards +z). Coordinates as the SWB's (Eq. 7.14, Sec. 7.3.2): theta =
     angle of the hip-to-stance-foot direction from the downward vertical, so the hip is at
     l_st (-sin theta, cos theta) (Eq. 7.30); phi, psi relative to the stance leg, pointing along
     the hip-to-foot direction at zero (upright torso at phi = pi). T = I. -->
<robot name="biped3_pointfoot">
  <link name="ground"/>
  <joint name="stance" type="revolute">
    <!-- passive point-foot pivot: effort 0 (assumption A3, Sec. 7.2.1) -->
    <parent link="ground"/><child link="stance_leg"/>
    <origin xyz="0 0 0.0000" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1e3" upper="1e3" effort="0" velocity="1e3"/>
  </joint>
  <link name="stance_leg">
    <inertial>
      <!-- stance leg of Table 7.1 (Sec. 7.3.2 keeps the SWB's links): m = 2.64 kg, I = 0.111 kg m^2, COM d = 0.32 m from the foot, i.e. R - d = 0.315 m from the hip as on the SWB -->
      <origin xyz="0 0 0.3200" rpy="0 0 0"/>
      <mass value="2.64"/>
      <inertia ixx="0.111" ixy="0" ixz="0" iyy="0.111" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.3175" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.635"/></geometry>
    </visual>
    <visual>
      <origin xyz="0 0 0.0000" rpy="0 0 0"/>
      <geometry><sphere radius="0.025"/></geometry>
    </visual>
  </link>
  <joint name="hip_torso" type="revolute">
    <!-- active (tau2), at the hip, l_st = 0.635 m above the stance foot (Table 7.1) -->
    <parent link="stance_leg"/><child link="torso_link"/>
    <origin xyz="0 0 0.6350" rpy="0 0 0"/><axis xyz="0 -1 0"/>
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
    <!-- active (tau3), at the hip -->
    <parent link="stance_leg"/><child link="swing_leg"/>
    <origin xyz="0 0 0.6350" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1e3" upper="1e3" effort="1e3" velocity="1e3"/>
  </joint>
  <link name="swing_leg">
    <inertial>
      <!-- swing leg of Table 7.1: m = 2.64 kg, I = 0.111 kg m^2, COM 0.315 m from the hip (d = 0.32 m from the foot) -->
      <origin xyz="0 0 -0.3150" rpy="0 0 0"/>
      <mass value="2.64"/>
      <inertia ixx="0.111" ixy="0" ixz="0" iyy="0.111" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.3175" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.635"/></geometry>
    </visual>
    <visual>
      <origin xyz="0 0 -0.6350" rpy="0 0 0"/>
      <geometry><sphere radius="0.025"/></geometry>
    </visual>
  </link>
  <joint name="swing_foot_joint" type="fixed">
    <parent link="swing_leg"/><child link="swing_foot"/><origin xyz="0 0 -0.6350" rpy="0 0 0"/>
  </joint>
  <link name="swing_foot"/>
</robot>
