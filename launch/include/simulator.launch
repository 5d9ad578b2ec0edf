<?xml version="1.0"?>
<!-- The simulated world, ONE node for every robot (as stage_ros is):
       sim:=lite   NimbleNav's simulator (pkg nimblenav, type simulator)
       sim:=stage  stage_ros's stageros on a generated world (-u: topics and frames named after
                   the models, i.e. the robots' namespaces), through nimblenav's `stage`, which
                   keeps it paced to real time without a display (its GUI on a private Xvfb)
       sim:=none   nothing: real robots bring their own drivers (odom, scan, joint_states, tf).
     Per robot, either simulator gives <ns>/odom, <ns>/base_pose_ground_truth, a laser scan,
     tf <ns>/odom -> <ns>/base_footprint and subscribes <ns>/cmd_vel. -->
<launch>
  <arg name="sim" default="lite" doc="lite | stage | none"/>
  <arg name="map" doc="map_server YAML (documentation: the lite simulator reads the served /map)"/>
  <arg name="robots" doc="YAML list of {name, x, y, yaw}: the robots and their initial poses"/>
  <arg name="stage_world" default="" doc="stage .world file (sim:=stage)"/>
  <arg name="stage_gui" default="false"/>
  <arg name="step_rate" default="10.0" doc="sim:=lite: world steps and /clock messages per simulated second (Stage: 10)"/>
  <arg name="ground_truth_rate" default="10.0" doc="sim:=lite: base_pose_ground_truth per robot, Hz (Stage: 10)"/>
  <arg name="odom_rate" default="10.0" doc="sim:=lite: odom and its tf per robot, Hz (Stage: 10; TurtleBot3's Gazebo: 30)"/>
  <arg name="joint_states_rate" default="10.0" doc="sim:=lite: joint_states per robot, Hz (robot_state_publisher sends wheel tf at 10)"/>

  <node if="$(eval sim == 'lite')" pkg="nimblenav" type="simulator" name="simulator">
    <!-- its world is the served /map (latched) or /static_map: the map every robot shares -->
    <rosparam param="robots" subst_value="true">$(arg robots)</rosparam>
    <!-- Stage's rate (interval_sim 100 ms): each ground-truth message becomes one map -> odom
         from that robot's fake_localization, which every robot's tf listeners receive -->
    <param name="ground_truth_rate" value="$(arg ground_truth_rate)"/>
    <!-- Stage's step (interval_sim 100 ms): each step is one /clock message, and under sim time
         every sleeping thread of every node (rospy's timers and rates) wakes on each -->
    <param name="step_rate" value="$(arg step_rate)"/>
    <!-- odometry at Stage's rate too: its tf (all robots in one message) reaches every robot's
         tf listeners, the one N-squared stream left (issue 18: 16 robots on 2 cores) -->
    <param name="odom_rate" value="$(arg odom_rate)"/>
    <param name="joint_states_rate" value="$(arg joint_states_rate)"/>
  </node>

  <node if="$(eval sim == 'stage')" pkg="nimblenav" type="stage" name="stageros"
        args="$(eval ('' if stage_gui else '-g ') + '-u ' + stage_world)">
    <param name="base_watchdog_timeout" value="0.2"/>
  </node>
</launch>
