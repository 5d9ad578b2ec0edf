<?xml version="1.0"?>
<!-- One TurtleBot3 Burger in namespace `name`: robot_state_publisher with the prefixed URDF,
     fake_localization and move_base (node move_base_node, action <name>/move_base).
     Every frame parameter carries the prefix explicitly: tf2 ignores tf_prefix, and no
     tf_prefix parameter is set anywhere (robot_state_publisher 1.15.2 would apply it again and
     double the prefix). `machine` places all of this robot's nodes on the robot's computer. -->
<launch>
  <arg name="name" doc="namespace and frame prefix, e.g. turtle_0"/>
  <arg name="nav" default="lite" doc="ros: Noetic's fake_localization + move_base; lite: NimbleNav's"/>
  <arg name="sim" default="lite" doc="lite | stage | none (what provides odom, scan and ground truth)"/>
  <arg name="machine" default="" doc="roslaunch machine name; empty = this computer"/>
  <arg name="x" default="0.0" doc="initial pose in map (documentation only: the simulator owns it)"/>
  <arg name="y" default="0.0"/>
  <arg name="yaw" default="0.0"/>
  <arg name="urdf" default="$(find nimblenav)/urdf/turtlebot3_burger.urdf.xacro"/>
  <arg name="xacro" default="xacro" doc="xacro executable (PyPI xacro, or Noetic's)"/>
  <arg name="config_dir" default="$(find nimblenav)/config"/>
  <arg name="respawn_move_base" default="false" doc="true: move_base_node is respawned when it dies"/>
  <arg name="state_publish_frequency" default="10.0"
       doc="robot_state_publisher publish_frequency, Hz: its wheel transforms on /tf (TurtleBot3 uses 50)"/>
  <!-- stage_ros publishes base_footprint -> base_link itself and names its laser base_scan, frame
       "/<ns>/base_laser_link" (leading slash: tf2 refuses it), so under stage scan_frame_fix
       relays base_scan to scan with the slash stripped; NimbleNav's simulator and the real
       LDS-01 give scan / base_scan directly. -->
  <arg name="scan_topic" default="scan"/>
  <arg name="scan_frame" default="$(eval name + ('/base_laser_link' if sim == 'stage' else '/base_scan'))"/>
  <!-- Real robots have no ground truth: fake_localization then follows their odometry. -->
  <arg name="ground_truth_topic" default="$(eval 'odom' if sim == 'none' else 'base_pose_ground_truth')"/>

  <arg name="_footprint" value="$(eval 'false' if sim == 'stage' else 'true')"/>

  <group ns="$(arg name)">
    <param name="robot_description"
           command="$(arg xacro) '$(arg urdf)' prefix:=$(arg name) footprint:=$(arg _footprint)"/>

    <!-- joint_states (relative) come from the simulator or the robot's driver -->
    <node pkg="robot_state_publisher" type="robot_state_publisher" name="robot_state_publisher"
          machine="$(arg machine)">
      <!-- the wheels' moving frames (rviz's robot model alone reads them): every robot's tf
           listeners receive them, so a fleet's tf traffic grows with this rate x N -->
      <param name="publish_frequency" value="$(arg state_publish_frequency)"/>
    </node>

    <node pkg="$(eval 'fake_localization' if nav == 'ros' else 'nimblenav')" type="fake_localization"
          name="fake_localization" machine="$(arg machine)">
      <param name="odom_frame_id" value="$(arg name)/odom"/>
      <param name="base_frame_id" value="$(arg name)/base_footprint"/>
      <param name="global_frame_id" value="map"/>
      <!-- a simulator sends odom -> base_footprint on the robot's own odom topic as well as on
           /tf, where every robot's transforms arrive: the stand-in reads the topic (the real
           node ignores this parameter) -->
      <param name="use_odom_topic" value="$(eval sim != 'none')"/>
      <remap if="$(eval ground_truth_topic != 'base_pose_ground_truth')"
             from="base_pose_ground_truth" to="$(arg ground_truth_topic)"/>
    </node>

    <node if="$(eval sim == 'stage')" pkg="nimblenav" type="scan_frame_fix" name="scan_frame_fix"
          machine="$(arg machine)"/>

    <include file="$(find nimblenav)/launch/include/navigation.launch">
      <arg name="name" value="$(arg name)"/>
      <arg name="nav" value="$(arg nav)"/>
      <arg name="machine" value="$(arg machine)"/>
      <arg name="config_dir" value="$(arg config_dir)"/>
      <arg name="scan_topic" value="$(arg scan_topic)"/>
      <arg name="scan_frame" value="$(arg scan_frame)"/>
      <arg name="respawn_move_base" value="$(arg respawn_move_base)"/>
    </include>
  </group>
</launch>
