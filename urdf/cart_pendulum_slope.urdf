<?xml version="1.0"?>
<!-- Inverted pendulum on a cart on an inclined plane, Sec. 4.5.1 of the seed, parameters of
     Eq. (4.41); closed form Eqs. (4.34)-(4.35). Planar, in the world x-z plane; gravity -z.
     s is the cart position along the slope, positive DOWNHILL (G_s = -gamma g sin psi, Eq. 4.34):
     the prismatic axis is (cos psi, 0, -sin psi) with the slope psi = pi/9 rad (Eq. 4.41).
     phi is the pendulum angle from the vertical, positive towards +x, i.e. clockwise in the
     x-z view (M_12 = beta cos(phi - psi) and G_phi = -beta g sin phi, Eq. 4.34): the revolute
     axis is +y (not the house -y) so that the seed's phi is the joint angle. The seed orders
     q = [phi, s] (Eq. 4.33); the sidecar's [seed] T permutes (s, phi). -->
<robot name="cart_pendulum_slope">
  <link name="ground"/>
  <joint name="slope" type="prismatic">
    <!-- active: u = [0, F] (Eq. 4.33); axis (cos(pi/9), 0, -sin(pi/9)) (Eq. 4.41) -->
    <parent link="ground"/><child link="cart"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0.9396926207859084 0 -0.3420201433256687"/>
    <limit lower="-1e3" upper="1e3" effort="1e3" velocity="1e3"/>
  </joint>
  <link name="cart">
    <inertial>
      <!-- cart mass M = 0.44 kg (Eq. 4.41); its rotational inertia never enters (it translates) -->
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.44"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 -0.3490658503988659 0"/>
      <geometry><box size="0.12 0.06 0.04"/></geometry>
    </visual>
  </link>
  <joint name="pendulum" type="revolute">
    <!-- passive: effort 0 (Eq. 4.33); axis +y so that phi > 0 tilts the mass towards +x -->
    <parent link="cart"/><child link="pole"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1e3" upper="1e3" effort="0" velocity="1e3"/>
  </joint>
  <link name="pole">
    <inertial>
      <!-- point mass m = 0.14 kg at l = L = 0.215 m (Eqs. 4.35, 4.41: alpha = m l^2); the 1e-12
           kg m^2 rotational inertia only keeps the URDF physically valid (relative effect 2e-10) -->
      <origin xyz="0 0 0.215" rpy="0 0 0"/>
      <mass value="0.14"/>
      <inertia ixx="1e-12" ixy="0" ixz="0" iyy="1e-12" iyz="0" izz="1e-12"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1075" rpy="0 0 0"/>
      <geometry><cylinder radius="0.005" length="0.215"/></geometry>
    </visual>
    <visual>
      <origin xyz="0 0 0.215" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </visual>
  </link>
</robot>
