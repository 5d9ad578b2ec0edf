<?xml version="1.0"?>
<!-- move_base for one robot, included inside the robot's namespace. nav:=ros runs Noetic's
     move_base (navfn + TrajectoryPlannerROS), nav:=lite NimbleNav's stand-in: both read the
     same YAML files unchanged. The node is named move_base_node as in the paper's graph; the
     action is still <ns>/move_base (move_base serves it on its public node handle). -->
<launch>
  <arg name="name" doc="the robot's namespace = frame prefix"/>
  <arg name="nav" default="lite"/>
  <arg name="machine" default=""/>
  <arg name="config_dir" default="$(find nimblenav)/config"/>
  <arg name="scan_topic" default="scan"/>
  <arg name="scan_frame" default="$(arg name)/base_scan"/>
  <!-- Parameter path of the laser observation source inside each costmap, as
       config/costmap_common_params.yaml declares it: pre-Hydro keys (observation_sources: scan),
       which costmap_2d converts into an obstacle layer; with a plugins list it would be
       obstacle_layer/scan. -->
  <arg name="scan_source" default="scan"/>
  <arg name="respawn_move_base" default="false"
       doc="true: roslaunch starts move_base_node again when it dies (a robot's watchdog; the dispatcher's respawn fault test)"/>

  <node pkg="$(eval 'move_base' if nav == 'ros' else 'nimblenav')" type="move_base" name="move_base_node"
        machine="$(arg machine)" respawn="$(arg respawn_move_base)">
    <rosparam file="$(arg config_dir)/move_base_params.yaml" command="load"/>
    <rosparam file="$(arg config_dir)/costmap_common_params.yaml" command="load" ns="global_costmap"/>
    <rosparam file="$(arg config_dir)/costmap_common_params.yaml" command="load" ns="local_costmap"/>
    <rosparam file="$(arg config_dir)/global_costmap_params.yaml" command="load"/>
    <rosparam file="$(arg config_dir)/local_costmap_params.yaml" command="load"/>
    <rosparam file="$(arg config_dir)/base_local_planner_params.yaml" command="load"/>
    <rosparam file="$(arg config_dir)/navfn_params.yaml" command="load"/>

    <!-- Frames carry the prefix (tf2 has no tf_prefix); the global frame is "map", no slash. -->
    <param name="global_costmap/global_frame" value="map"/>
    <param name="global_costmap/robot_base_frame" value="$(arg name)/base_footprint"/>
    <param name="local_costmap/global_frame" value="$(arg name)/odom"/>
    <param name="local_costmap/robot_base_frame" value="$(arg name)/base_footprint"/>
    <param name="global_costmap/$(arg scan_source)/sensor_frame" value="$(arg scan_frame)"/>
    <param name="global_costmap/$(arg scan_source)/topic" value="$(arg scan_topic)"/>
    <param name="local_costmap/$(arg scan_source)/sensor_frame" value="$(arg scan_frame)"/>
    <param name="local_costmap/$(arg scan_source)/topic" value="$(arg scan_topic)"/>

    <!-- One map for all: the static layer subscribes "map" relative to the robot's namespace. -->
    <remap from="map" to="/map"/>
    <!-- cmd_vel, odom stay relative: <ns>/cmd_vel, <ns>/odom (never TurtleBot3's absolute /cmd_vel) -->
  </node>
</launch>
