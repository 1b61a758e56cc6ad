<?xml version="1.0"?>
<!--
  slider1dof: a single prismatic joint along the world x axis carrying a 0.1 kg
  block whose "tip" frame is its centre. The task coordinate x of the tip is
  exactly the joint coordinate q, and the task-space inertia is exactly the
  mass, so it is the cleanest plant for 1-D closed-form (oracle) tests of the
  force-tracking laws (tests/test_baselines.py, configs/scenarios/oracle_*.toml).
  No damping, no friction; effort 200 N; travel +-0.2 m.
-->
<robot name="slider1dof">
  <link name="base"/>
  <link name="block">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
    <visual>
      <geometry><box size="0.02 0.02 0.02"/></geometry>
    </visual>
  </link>
  <joint name="slide" type="prismatic">
    <parent link="base"/>
    <child link="block"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.2" upper="0.2" effort="200" velocity="10"/>
  </joint>
  <link name="tip"/>
  <joint name="tip_joint" type="fixed">
    <parent link="block"/>
    <child link="tip"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
