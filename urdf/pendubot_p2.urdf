<?xml version="1.0"?>
<!-- Pendubot P-2 (Mechatronic Systems, Inc.) with the parameters of Eq. (2.1) of the seed.
     Planar, in the world x-z plane; gravity is -z. Joint axes are -y so that a positive angle
     lifts +x towards +z: theta1 is the angle of link 1 from the horizontal and theta2 the
     relative angle of link 2 (Fig. 2.1; the closed form is Eq. (4.16) with the alpha_j of
     Eq. (4.17), i.e. Eq. (3.3) with the actuator moved to the shoulder).
     Hanging straight down is (theta1, theta2) = (-pi/2, 0); upright is (pi/2, 0) (Sec. 2.2). -->
<robot name="pendubot_p2">
  <link name="base"/>
  <joint name="shoulder" type="revolute">
    <!-- active: the shoulder is driven by a DC motor (Sec. 2.3) -->
    <parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1e3" upper="1e3" effort="1e3" velocity="1e3"/>
  </joint>
  <link name="link1">
    <inertial>
      <!-- m1 = 1.0367 kg, d1 = 0.1206 m, I1 = 0.0031 kg m^2 about the COM (Eq. 2.1) -->
      <origin xyz="0.1206 0 0" rpy="0 0 0"/>
      <mass value="1.0367"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0031" iyz="0" izz="0.0031"/>
    </inertial>
    <visual>
      <!-- l1 = 0.1508 m (Eq. 2.1) -->
      <origin xyz="0.0754 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.01" length="0.1508"/></geometry>
    </visual>
  </link>
  <joint name="elbow" type="revolute">
    <!-- passive: effort 0 (only the shoulder is actuated, Sec. 2.3), at l1 = 0.1508 m -->
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0.1508 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1e3" upper="1e3" effort="0" velocity="1e3"/>
  </joint>
  <link name="link2">
    <inertial>
      <!-- m2 = 0.5549 kg, d2 = 0.1135 m, I2 = 0.0035 kg m^2 about the COM (Eq. 2.1) -->
      <origin xyz="0.1135 0 0" rpy="0 0 0"/>
      <mass value="0.5549"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0035" iyz="0" izz="0.0035"/>
    </inertial>
    <visual>
      <!-- l2 = 0.2667 m (Eq. 2.1) -->
      <origin xyz="0.13335 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.008" length="0.2667"/></geometry>
    </visual>
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="link2"/><child link="tip"/><origin xyz="0.2667 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
