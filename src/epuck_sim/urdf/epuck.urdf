<?xml version="1.0"?>
<!-- The e-puck (GCtronic/EPFL) at its real dimensions: body 70 mm across, about
     50 mm tall, wheels of radius 20.5 mm, 53 mm apart, on stepper motors
     (top speed about 0.13 m/s). The base link frame is the point midway
     between the wheels, at axle height, x forward. The robot rests on its two
     wheels and two frictionless sliders, as the real one rests on its rim.
     Top plate: a yellow disc on the centre and a magenta disc 22 mm ahead of
     it, at 51 mm above the floor: the markers the overhead tracker finds. -->
<robot name="epuck">
  <material name="body"><color rgba="0.78 0.80 0.76 1"/></material>
  <material name="tyre"><color rgba="0.25 0.25 0.25 1"/></material>
  <material name="yellow"><color rgba="1.0 0.85 0.0 1"/></material>
  <material name="magenta"><color rgba="0.85 0.0 0.85 1"/></material>

  <link name="base_link">
    <inertial>
      <!-- batteries low in the body: the centre of mass below the axle keeps it level -->
      <origin xyz="0 0 -0.010"/>
      <mass value="0.13"/>
      <inertia ixx="5.0e-5" iyy="5.0e-5" izz="8.0e-5" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0095"/>
      <geometry><cylinder radius="0.035" length="0.040"/></geometry>
      <material name="body"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.0300"/>
      <geometry><cylinder radius="0.016" length="0.001"/></geometry>
      <material name="yellow"/>
    </visual>
    <visual>
      <origin xyz="0.022 0 0.0300"/>
      <geometry><cylinder radius="0.009" length="0.001"/></geometry>
      <material name="magenta"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0095"/>
      <geometry><cylinder radius="0.035" length="0.040"/></geometry>
    </collision>
  </link>

  <link name="left_wheel">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1.1e-6" iyy="2.1e-6" izz="1.1e-6" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.0205" length="0.003"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.0205" length="0.003"/></geometry>
    </collision>
  </link>
  <joint name="left_wheel_joint" type="continuous">
    <parent link="base_link"/><child link="left_wheel"/>
    <origin xyz="0 0.0265 0"/>
    <axis xyz="0 1 0"/>
  </joint>

  <link name="right_wheel">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1.1e-6" iyy="2.1e-6" izz="1.1e-6" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.0205" length="0.003"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.0205" length="0.003"/></geometry>
    </collision>
  </link>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="base_link"/><child link="right_wheel"/>
    <origin xyz="0 -0.0265 0"/>
    <axis xyz="0 1 0"/>
  </joint>

  <link name="front_slider">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1e-8" iyy="1e-8" izz="1e-8" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <geometry><sphere radius="0.004"/></geometry>
    </collision>
  </link>
  <joint name="front_slider_joint" type="fixed">
    <parent link="base_link"/><child link="front_slider"/>
    <origin xyz="0.026 0 -0.0162"/>
  </joint>

  <link name="rear_slider">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1e-8" iyy="1e-8" izz="1e-8" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <geometry><sphere radius="0.004"/></geometry>
    </collision>
  </link>
  <joint name="rear_slider_joint" type="fixed">
    <parent link="base_link"/><child link="rear_slider"/>
    <origin xyz="-0.026 0 -0.0162"/>
  </joint>
</robot>
