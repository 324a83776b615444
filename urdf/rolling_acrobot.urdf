<?xml version="1.0"?>
<!-- Rolling Acrobot of Sec. 4.4.3 of the seed, parameters of Eq. (4.30).
     Planar, in the world x-z plane; gravity is -z; joint axes -y so that a positive angle turns
     +x towards +z (counter-clockwise, as in Fig. 4.8).
     Geometry that reproduces Eqs. (4.27)-(4.28) exactly: link 1 ends in an arc foot of radius
     R = l1 centred on the elbow, so the elbow rides at height l1 and moves horizontally by
     x = -l1 theta1 when the foot rolls without slipping (the prismatic joint `roll` mimics
     theta1 with multiplier -R = -l1). Link 1's COM lies l1 - d1 below the elbow at theta1 = 0
     (gamma3 = m1 l1 (l1 - d1), gamma5 = m1 (l1 - d1)); link 2's COM lies l2 - d2 from the elbow
     (gamma4 = m2 l1 (l2 - d2), gamma6 = m2 (l2 - d2)), pointing down at theta1 + theta2 = 0.
     theta2 is relative; the upright equilibrium is (theta1, theta2) = (0, pi) (Sec. 4.4.3.1).
     NOTE d2 = .05 m as printed in Eq. (4.30), although link 2 is 1 m long (SEED-GUIDE: suspicious;
     kept as printed): link 2's COM is 0.95 m from the elbow. -->
<robot name="rolling_acrobot">
  <link name="ground"/>
  <joint name="roll" type="prismatic">
    <!-- rolling without slipping: x_elbow = -R theta1, R = l1 = 1 m (Eqs. 4.27-4.28, 4.30);
         the elbow rides at height l1 = 1 m -->
    <parent link="ground"/><child link="hub"/>
    <origin xyz="0 0 1.0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-1e3" upper="1e3" effort="0" velocity="1e3"/>
    <mimic joint="foot" multiplier="-1.0" offset="0"/>
  </joint>
  <link name="hub"/>
  <joint name="foot" type="revolute">
    <!-- passive rolling contact: effort 0 (u = [0, tau2], Eq. 4.26) -->
    <parent link="hub"/><child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1e3" upper="1e3" effort="0" velocity="1e3"/>
  </joint>
  <link name="link1">
    <inertial>
      <!-- m1 = 1 kg, I1 = 0.083 kg m^2; COM l1 - d1 = 0.5 m below the elbow (Eq. 4.30) -->
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.083" ixy="0" ixz="0" iyy="0.083" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <!-- the arc foot, radius R = l1 = 1 m, centred on the elbow -->
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="1.0" length="0.02"/></geometry>
    </visual>
    <visual>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="1.0"/></geometry>
    </visual>
  </link>
  <joint name="elbow" type="revolute">
    <!-- active, at the centre of the foot arc (Fig. 4.8) -->
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1e3" upper="1e3" effort="1e3" velocity="1e3"/>
  </joint>
  <link name="link2">
    <inertial>
      <!-- m2 = 2 kg, I2 = 0.167 kg m^2; COM l2 - d2 = 1 - 0.05 = 0.95 m from the elbow (Eq. 4.30) -->
      <origin xyz="0 0 -0.95" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.167" ixy="0" ixz="0" iyy="0.167" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <!-- l2 = 1 m (Eq. 4.30) -->
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="1.0"/></geometry>
    </visual>
    <visual>
      <origin xyz="0 0 -0.95" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
    </visual>
  </link>
</robot>
