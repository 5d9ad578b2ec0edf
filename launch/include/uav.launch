<?xml version="1.0"?>
<!-- The UAV half of the paper's loop: uav_bridge flies the vehicle and takes the picture,
     map_generator turns each capture into the fleet's live map (/map, /map_metadata, static_map,
     scaled by the capture's ground sample distance), marker_localizer sends each robot's
     initialpose from the markers in the same picture. Capture with
       rosservice call /uav_bridge/takeoff; rosservice call /uav_bridge/capture
     or set auto_capture_altitude. A second capture replaces the map for every robot.
     simulate:=true flies NimbleNav's fake ArduCopter with a simulated downward camera over a
     generated arena instead (no drone): then uav must be udpin:127.0.0.1:<port>. -->
<launch>
  <arg name="uav" doc="pymavlink connection string of the vehicle: udpin:0.0.0.0:14550, /dev/ttyACM0, tcp:HOST:5760"/>
  <arg name="robots" doc="robots YAML: names and rough poses, matched to the markers in the picture"/>
  <arg name="baud" default="115200"/>
  <arg name="camera_source" default="0" doc="uav_bridge ~camera_source: a device index, a path, or topic:NAME"/>
  <arg name="focal_px" default="0" doc="focal length in pixels at image_width (0: from focal_mm and sensor_width_mm)"/>
  <arg name="focal_mm" default="3.04"/>
  <arg name="sensor_width_mm" default="3.68"/>
  <arg name="image_width" default="3280"/>
  <arg name="image_height" default="2464"/>
  <arg name="takeoff_altitude" default="20.0"/>
  <arg name="auto_capture_altitude" default="0.0" doc="> 0: capture once on reaching this height (m)"/>
  <arg name="match" default="nearest" doc="markers to robots: nearest (rough poses) | colour (fleet colours)"/>
  <arg name="method" default="controlled"/>
  <arg name="checkpoint" default="" doc="U-Net weights for method:=unet (empty: the shipped checkpoint)"/>
  <arg name="map_rule" default="refined" doc="refined | paper"/>
  <arg name="sigma_rule" default="opencv" doc="opencv | paper"/>
  <arg name="out_dir" default="$(eval optenv('ROS_HOME', env('HOME') + '/.ros') + '/nimblenav')"/>
  <arg name="simulate" default="false" doc="true: fake vehicle + simulated camera over a generated arena"/>
  <arg name="scene_seed" default="0" doc="simulate: the generated arena's seed"/>

  <node pkg="nimblenav" type="uav_bridge" name="uav_bridge" output="screen">
    <param name="connection" value="$(arg uav)"/>
    <param name="baud" value="$(arg baud)"/>
    <param name="camera_source" value="$(eval 'topic:/sim_camera/image' if simulate else camera_source)"/>
    <param name="focal_px" value="$(arg focal_px)"/>
    <param name="focal_mm" value="$(arg focal_mm)"/>
    <param name="sensor_width_mm" value="$(arg sensor_width_mm)"/>
    <param name="image_width" value="$(arg image_width)"/>
    <param name="image_height" value="$(arg image_height)"/>
    <param name="takeoff_altitude" value="$(arg takeoff_altitude)"/>
    <param name="auto_capture_altitude" value="$(arg auto_capture_altitude)"/>
  </node>

  <node pkg="nimblenav" type="map_generator" name="map_generator" output="screen">
    <param name="image_topic" value="/uav_bridge/image"/>
    <param name="gsd_topic" value="/uav_bridge/gsd"/>
    <param name="method" value="$(arg method)"/>
    <param name="checkpoint" value="$(arg checkpoint)" if="$(eval method == 'unet')"/>
    <param name="map_rule" value="$(arg map_rule)" if="$(eval method == 'controlled')"/>
    <param name="sigma_rule" value="$(arg sigma_rule)" if="$(eval method == 'controlled')"/>
    <param name="fit" value="grow"/>
    <param name="clear_markers" value="true"/>
    <param name="output" value="$(arg out_dir)/uav_map"/>
    <param name="frame_id" value="map"/>
  </node>

  <node pkg="nimblenav" type="marker_localizer" name="marker_localizer" output="screen">
    <rosparam command="load" file="$(arg robots)" param="robots"/>
    <param name="match" value="$(arg match)"/>
    <param name="image_topic" value="/uav_bridge/image"/>
    <param name="gsd_topic" value="/uav_bridge/gsd"/>
    <param name="generator_ns" value="/map_generator"/>
    <!-- initial poses from the first capture; later ones only show the markers (the robots drive) -->
    <param name="once" value="true"/>
  </node>

  <group if="$(arg simulate)">
    <node pkg="nimblenav" type="fake_vehicle" name="fake_vehicle" output="screen">
      <param name="device" value="$(eval uav.replace('udpin:', 'udpout:'))"/>
      <param name="yaw" value="0.0"/>
    </node>
    <node pkg="nimblenav" type="sim_camera" name="sim_camera" output="screen">
      <param name="scene_seed" value="$(arg scene_seed)"/>
      <rosparam command="load" file="$(arg robots)" param="robots"/>
      <param name="focal_px" value="$(arg focal_px)"/>
      <param name="image_width" value="$(arg image_width)"/>
      <param name="image_height" value="$(arg image_height)"/>
    </node>
  </group>
</launch>
