<?xml version="1.0"?>
<!-- Pendubot of Sec. 4.4.1 of the seed, parameters of Eq. (4.21).
     Planar, in the world x-z plane; gravity is -z. Joint axes are -y so that a positive angle
     lifts +x towards +z: theta1 is the angle of link 1 from the horizontal and theta2 the
     relative angle of link 2, as in Eq. (4.16) (G = g [a5 C12, a4 C1 + a5 C12]).
     The seed orders the coordinates q = [theta2, theta1] (Eq. 4.15): the sidecar's [seed] T
     permutes them. Upright equilibrium: (theta1, theta2) = (pi/2, 0) (Sec. 4.4.1.2). -->
<robot name="pendubot">
  <link name="base"/>
  <joint name="shoulder" type="revolute">
    <!-- active: the Pendubot is actuated at the shoulder, u = [0, tau1] (Eq. 4.15) -->
    <parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1e3" upper="1e3" effort="1e3" velocity="1e3"/>
  </joint>
  <link name="link1">
    <inertial>
      <!-- m1 = 1 kg, d1 = 1 m, I1 = 0.333 kg m^2 about the COM (Eq. 4.21, alpha1 of Eq. 4.17) -->
      <origin xyz="1.0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.333" iyz="0" izz="0.333"/>
    </inertial>
    <visual>
      <!-- l1 = 2 m (Eq. 4.21) -->
      <origin xyz="1.0 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="2.0"/></geometry>
    </visual>
  </link>
  <joint name="elbow" type="revolute">
    <!-- passive: effort 0; at the end of link 1 (l1 = 2 m, Eq. 4.21) -->
    <parent link="link1"/><child link="link2"/>
    <origin xyz="2.0 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1e3" upper="1e3" effort="0" velocity="1e3"/>
  </joint>
  <link name="link2">
    <inertial>
      <!-- m2 = 1 kg, d2 = 1 m, I2 = 0.333 kg m^2 (Eq. 4.21) -->
      <origin xyz="1.0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.333" iyz="0" izz="0.333"/>
    </inertial>
    <visual>
      <!-- l2 = 2 m (Eq. 4.21) -->
      <origin xyz="1.0 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="2.0"/></geometry>
    </visual>
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="link2"/><child link="tip"/><origin xyz="2.0 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
