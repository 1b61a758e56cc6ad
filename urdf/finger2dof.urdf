<?xml version="1.0"?>
<!--
  finger2dof: planar two-link robotic finger sized like a human index finger.

  Used by fatimp_nd to reproduce the 2-DOF finger simulation of Azlan & Yamaura,
  "Adaptive Impedance Control for Unknown Time-Varying Environment Position and
  Stiffness". The paper's finger reference ([7]) gives no numbers; the values below are
  chosen and justified in docs/finger.md.

  Conventions
    * Both revolute joints rotate about +z; the finger moves in the xy plane.
      At q = 0 the finger is straight along the palm's +x axis.
    * Each link is a solid cylinder lying along its own +x axis, from the joint
      (x = 0) to the next joint (x = L); centre of mass at x = L/2.
    * Density 1100 kg/m^3 (soft tissue + bone): m = rho * pi * r^2 * L.
    * Inertia about the CoM (solid cylinder, axis = link x):
        ixx = m r^2 / 2,  iyy = izz = m (3 r^2 + L^2) / 12.
    * Joint damping and friction are 0: the controller's model assumes none.
    * Gravity is NOT part of a URDF; fatimp_nd applies it (along -y by default).
    * Primitives only (no meshes); collision geometry = visual geometry.

    proximal: L = 0.050 m, r = 0.009 m, m = 13.9958 g
    distal:   L = 0.040 m, r = 0.008 m, m =  8.8467 g
-->
<robot name="finger2dof">

  <material name="palm_grey">
    <color rgba="0.55 0.55 0.60 1.0"/>
  </material>
  <material name="skin_light">
    <color rgba="0.96 0.80 0.69 1.0"/>
  </material>
  <material name="skin_dark">
    <color rgba="0.88 0.68 0.56 1.0"/>
  </material>

  <!-- Fixed base (welded to the world). Massless: it never moves. -->
  <link name="palm">
    <visual>
      <origin xyz="-0.035 0 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.040 0.030 0.020"/>
      </geometry>
      <material name="palm_grey"/>
    </visual>
    <collision>
      <origin xyz="-0.035 0 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.040 0.030 0.020"/>
      </geometry>
    </collision>
  </link>

  <!-- Metacarpophalangeal joint (proximal), at the palm origin. -->
  <joint name="mcp" type="revolute">
    <parent link="palm"/>
    <child link="proximal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <!-- -120 deg .. +30 deg -->
    <limit lower="-2.0943951023931953" upper="0.5235987755982988" effort="5.0" velocity="20.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>

  <link name="proximal">
    <inertial>
      <origin xyz="0.025 0 0" rpy="0 0 0"/>
      <mass value="0.0139957952717"/>
      <inertia ixx="5.66829708504e-07" ixy="0" ixz="0"
               iyy="3.19920553586e-06" iyz="0"
               izz="3.19920553586e-06"/>
    </inertial>
    <visual>
      <origin xyz="0.025 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.009" length="0.050"/>
      </geometry>
      <material name="skin_light"/>
    </visual>
    <collision>
      <origin xyz="0.025 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.009" length="0.050"/>
      </geometry>
    </collision>
  </link>

  <!-- Interphalangeal joint (PIP; lumps PIP + DIP flexion), at the proximal tip. -->
  <joint name="pip" type="revolute">
    <parent link="proximal"/>
    <child link="distal"/>
    <origin xyz="0.050 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <!-- -10 deg .. +160 deg -->
    <limit lower="-0.17453292519943295" upper="2.792526803190927" effort="5.0" velocity="20.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>

  <link name="distal">
    <inertial>
      <origin xyz="0.020 0 0" rpy="0 0 0"/>
      <mass value="0.00884672491251"/>
      <inertia ixx="2.830951972e-07" ixy="0" ixz="0"
               iyy="1.32111092027e-06" iyz="0"
               izz="1.32111092027e-06"/>
    </inertial>
    <visual>
      <origin xyz="0.020 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.008" length="0.040"/>
      </geometry>
      <material name="skin_dark"/>
    </visual>
    <collision>
      <origin xyz="0.020 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.008" length="0.040"/>
      </geometry>
    </collision>
  </link>

  <!-- Fingertip contact point: massless frame at the distal end. -->
  <joint name="tip_fixed" type="fixed">
    <parent link="distal"/>
    <child link="tip"/>
    <origin xyz="0.040 0 0" rpy="0 0 0"/>
  </joint>

  <link name="tip"/>

</robot>
