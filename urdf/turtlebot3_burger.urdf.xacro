<?xml version="1.0"?>
<!--
  TurtleBot3 Burger, written for NimbleNav from the published dimensions (ROBOTIS e-manual:
  138 x 178 x 192 mm, wheel radius 0.033 m, wheel separation 0.160 m; frame offsets as in
  turtlebot3_description's burger URDF). Simple primitives stand in for the meshes, so no
  turtlebot3 package is needed.

  One file for every robot (the paper's set-up): `prefix` is the robot's namespace, and every
  link and joint name carries "<prefix>/", because tf2 ignores tf_prefix and each robot's frames
  must be unique in the shared tf tree. Example:
    xacro turtlebot3_burger.urdf.xacro prefix:=turtle_0
  gives turtle_0/base_footprint -> turtle_0/base_link -> turtle_0/base_scan, ...

  `footprint:=false` leaves out base_footprint and its joint, for simulators (stage_ros) that
  publish base_footprint -> base_link themselves: two publishers of one transform fight.
-->
<robot name="turtlebot3_burger" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:arg name="prefix" default=""/>
  <xacro:arg name="footprint" default="true"/>

  <!-- "turtle_0" and "turtle_0/" both give "turtle_0/"; an empty prefix gives bare names. -->
  <xacro:property name="raw_prefix" value="$(arg prefix)"/>
  <xacro:property name="p" value="${raw_prefix.rstrip('/') + '/' if raw_prefix.strip('/') else ''}"/>

  <xacro:property name="wheel_radius" value="0.033"/>
  <xacro:property name="wheel_width" value="0.018"/>
  <xacro:property name="wheel_y" value="0.080"/>
  <xacro:property name="wheel_z" value="0.023"/>

  <material name="dark"><color rgba="0.3 0.3 0.3 1.0"/></material>
  <material name="light_black"><color rgba="0.4 0.4 0.4 1.0"/></material>
  <material name="plate"><color rgba="0.85 0.85 0.85 1.0"/></material>

  <xacro:macro name="box_inertia" params="m x y z">
    <inertia ixx="${m * (y * y + z * z) / 12.0}" ixy="0" ixz="0"
             iyy="${m * (x * x + z * z) / 12.0}" iyz="0" izz="${m * (x * x + y * y) / 12.0}"/>
  </xacro:macro>
  <xacro:macro name="cylinder_inertia" params="m r h">
    <inertia ixx="${m * (3 * r * r + h * h) / 12.0}" ixy="0" ixz="0"
             iyy="${m * (3 * r * r + h * h) / 12.0}" iyz="0" izz="${m * r * r / 2.0}"/>
  </xacro:macro>

  <xacro:if value="$(arg footprint)">
    <link name="${p}base_footprint"/>
    <joint name="${p}base_joint" type="fixed">
      <parent link="${p}base_footprint"/>
      <child link="${p}base_link"/>
      <origin xyz="0 0 0.010" rpy="0 0 0"/>
    </joint>
  </xacro:if>

  <!-- Body: three plates on a 0.140 m square, 0.143 m tall, centred 0.032 m behind the axle. -->
  <link name="${p}base_link">
    <visual>
      <origin xyz="-0.032 0 0.0715" rpy="0 0 0"/>
      <geometry><box size="0.140 0.140 0.143"/></geometry>
      <material name="plate"/>
    </visual>
    <collision>
      <origin xyz="-0.032 0 0.070" rpy="0 0 0"/>
      <geometry><box size="0.140 0.140 0.143"/></geometry>
    </collision>
    <inertial>
      <origin xyz="-0.032 0 0.070" rpy="0 0 0"/>
      <mass value="0.8257"/>
      <xacro:box_inertia m="0.8257" x="0.140" y="0.140" z="0.143"/>
    </inertial>
  </link>

  <xacro:macro name="wheel" params="side y">
    <joint name="${p}wheel_${side}_joint" type="continuous">
      <parent link="${p}base_link"/>
      <child link="${p}wheel_${side}_link"/>
      <origin xyz="0 ${y} ${wheel_z}" rpy="-1.5708 0 0"/>
      <axis xyz="0 0 1"/>
    </joint>
    <link name="${p}wheel_${side}_link">
      <visual>
        <geometry><cylinder radius="${wheel_radius}" length="${wheel_width}"/></geometry>
        <material name="dark"/>
      </visual>
      <collision>
        <geometry><cylinder radius="${wheel_radius}" length="${wheel_width}"/></geometry>
      </collision>
      <inertial>
        <mass value="0.0285"/>
        <xacro:cylinder_inertia m="0.0285" r="${wheel_radius}" h="${wheel_width}"/>
      </inertial>
    </link>
  </xacro:macro>
  <xacro:wheel side="left" y="${wheel_y}"/>
  <xacro:wheel side="right" y="${-wheel_y}"/>

  <joint name="${p}caster_back_joint" type="fixed">
    <parent link="${p}base_link"/>
    <child link="${p}caster_back_link"/>
    <origin xyz="-0.081 0 -0.004" rpy="-1.5708 0 0"/>
  </joint>
  <link name="${p}caster_back_link">
    <collision>
      <origin xyz="0 0.001 0" rpy="0 0 0"/>
      <geometry><box size="0.030 0.009 0.020"/></geometry>
    </collision>
    <inertial>
      <mass value="0.005"/>
      <xacro:box_inertia m="0.005" x="0.030" y="0.009" z="0.020"/>
    </inertial>
  </link>

  <joint name="${p}imu_joint" type="fixed">
    <parent link="${p}base_link"/>
    <child link="${p}imu_link"/>
    <origin xyz="-0.032 0 0.068" rpy="0 0 0"/>
  </joint>
  <link name="${p}imu_link"/>

  <!-- LDS-01 lidar on top: its frame is the scan's frame_id (<prefix>/base_scan). -->
  <joint name="${p}scan_joint" type="fixed">
    <parent link="${p}base_link"/>
    <child link="${p}base_scan"/>
    <origin xyz="-0.032 0 0.172" rpy="0 0 0"/>
  </joint>
  <link name="${p}base_scan">
    <visual>
      <origin xyz="0 0 -0.0065" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.040"/></geometry>
      <material name="light_black"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0065" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.0315"/></geometry>
    </collision>
    <inertial>
      <mass value="0.114"/>
      <xacro:cylinder_inertia m="0.114" r="0.055" h="0.0315"/>
    </inertial>
  </link>
</robot>
