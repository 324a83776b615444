<?xml version="1.0"?>
<!-- Acrobot of Sec. 4.4.2 of the seed, parameters of Eq. (4.25) (= Eq. 3.32 with I2 = 0.333).
     Planar, in the world x-z plane; gravity is -z. Joint axes are -y so that a positive angle
     lifts +x towards +z: theta1 is the angle of link 1 from the horizontal and theta2 the
     relative angle of link 2, as in Eq. (4.23) (G = g [a4 C1 + a5 C12, a5 C12]).
     Hanging straight down is (theta1, theta2) = (-pi/2, 0). -->
<robot name="acrobot_roa">
  <link name="base"/>
  <joint name="shoulder" type="revolute">
    <!-- passive: effort 0 (the Acrobot is actuated at the elbow only, Eq. 4.22) -->
    <parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1e3" upper="1e3" effort="0" velocity="1e3"/>
  </joint>
  <link name="link1">
    <inertial>
      <!-- m1 = 1 kg, d1 = 0.5 m, I1 = 0.083 kg m^2 about the COM (Eq. 4.25) -->
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.083" iyz="0" izz="0.083"/>
    </inertial>
    <visual>
      <!-- l1 = 1 m (Eq. 4.25) -->
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="1.0"/></geometry>
    </visual>
  </link>
  <joint name="elbow" type="revolute">
    <!-- active, at the end of link 1 (l1 = 1 m, Eq. 3.32) -->
    <parent link="link1"/><child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1e3" upper="1e3" effort="1e3" velocity="1e3"/>
  </joint>
  <link name="link2">
    <inertial>
      <!-- m2 = 1 kg, d2 = 1 m, I2 = 0.333 kg m^2 (Eq. 4.25; Eq. 3.32 has 0.33) -->
      <origin xyz="1.0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.333" iyz="0" izz="0.333"/>
    </inertial>
    <visual>
      <!-- l2 = 2 m (Eq. 4.25) -->
      <origin xyz="1.0 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="2.0"/></geometry>
    </visual>
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="link2"/><child link="tip"/><origin xyz="2.0 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
