<?xml version="1.0"?>
<!--
  Clearpath Jackal built from primitive shapes with its published dimensions:
  wheelbase 0.262 m, track 0.376 m, wheel radius 0.098 m (width 0.04 m), chassis box
  0.42 x 0.31 x 0.184 m, 17 kg in total (chassis 15 kg + 4 x 0.5 kg wheels).
  The base frame sits on the wheel axles; the chassis box bottom is 0.0345 m below the
  axles, i.e. 0.0635 m ground clearance, as in Clearpath's jackal.urdf.xacro.
  Inertias are those of solid boxes / cylinders of these sizes and masses.
  Wheels are drawn as 0.04 m wide cylinders but collide as spheres of the wheel radius: one
  smooth contact point per wheel (a cylinder's rim makes 1-2 points that jump on heightfield
  triangles) and about twice the simulation speed; on the ground both touch at the same point.
-->
<robot name="jackal">
  <material name="dark"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="yellow"><color rgba="0.95 0.75 0.05 1"/></material>

  <link name="base_link">
    <inertial>
      <origin xyz="0.012 0.002 0.0325" rpy="0 0 0"/>
      <mass value="15.0"/>
      <inertia ixx="0.1624" ixy="0" ixz="0" iyy="0.2628" iyz="0" izz="0.3406"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0575" rpy="0 0 0"/>
      <geometry><box size="0.42 0.31 0.184"/></geometry>
      <material name="yellow"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0575" rpy="0 0 0"/>
      <geometry><box size="0.42 0.31 0.184"/></geometry>
    </collision>
  </link>

  <link name="front_left_wheel">
    <inertial><mass value="0.5"/><inertia ixx="0.0013" ixy="0" ixz="0" iyy="0.0024" iyz="0" izz="0.0013"/></inertial>
    <visual><origin rpy="1.5707963 0 0"/><geometry><cylinder radius="0.098" length="0.04"/></geometry><material name="dark"/></visual>
    <collision><geometry><sphere radius="0.098"/></geometry></collision>
  </link>
  <link name="front_right_wheel">
    <inertial><mass value="0.5"/><inertia ixx="0.0013" ixy="0" ixz="0" iyy="0.0024" iyz="0" izz="0.0013"/></inertial>
    <visual><origin rpy="1.5707963 0 0"/><geometry><cylinder radius="0.098" length="0.04"/></geometry><material name="dark"/></visual>
    <collision><geometry><sphere radius="0.098"/></geometry></collision>
  </link>
  <link name="rear_left_wheel">
    <inertial><mass value="0.5"/><inertia ixx="0.0013" ixy="0" ixz="0" iyy="0.0024" iyz="0" izz="0.0013"/></inertial>
    <visual><origin rpy="1.5707963 0 0"/><geometry><cylinder radius="0.098" length="0.04"/></geometry><material name="dark"/></visual>
    <collision><geometry><sphere radius="0.098"/></geometry></collision>
  </link>
  <link name="rear_right_wheel">
    <inertial><mass value="0.5"/><inertia ixx="0.0013" ixy="0" ixz="0" iyy="0.0024" iyz="0" izz="0.0013"/></inertial>
    <visual><origin rpy="1.5707963 0 0"/><geometry><cylinder radius="0.098" length="0.04"/></geometry><material name="dark"/></visual>
    <collision><geometry><sphere radius="0.098"/></geometry></collision>
  </link>

  <joint name="front_left_wheel_joint" type="continuous">
    <parent link="base_link"/><child link="front_left_wheel"/>
    <origin xyz="0.131 0.188 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
  </joint>
  <joint name="front_right_wheel_joint" type="continuous">
    <parent link="base_link"/><child link="front_right_wheel"/>
    <origin xyz="0.131 -0.188 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
  </joint>
  <joint name="rear_left_wheel_joint" type="continuous">
    <parent link="base_link"/><child link="rear_left_wheel"/>
    <origin xyz="-0.131 0.188 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
  </joint>
  <joint name="rear_right_wheel_joint" type="continuous">
    <parent link="base_link"/><child link="rear_right_wheel"/>
    <origin xyz="-0.131 -0.188 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
  </joint>
</robot>
