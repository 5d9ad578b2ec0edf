<?xml version="1.0"?>
<!-- The one map server every robot shares: /map (latched), /map_metadata, /static_map.
     nav:=ros runs navigation's map_server, nav:=lite NimbleNav's stand-in (same interface). -->
<launch>
  <arg name="map" doc="map_server YAML file"/>
  <arg name="nav" default="lite" doc="ros | lite"/>
  <arg name="machine" default="" doc="roslaunch machine name; empty = this computer (the ground station)"/>
  <arg name="respawn" default="false" doc="true: roslaunch restarts the map server when it exits (it re-reads the map file)"/>
  <arg name="respawn_delay" default="0.0" doc="seconds roslaunch waits before that restart"/>

  <node pkg="$(eval 'map_server' if nav == 'ros' else 'nimblenav')" type="map_server" name="map_server"
        args="$(arg map)" machine="$(arg machine)" respawn="$(arg respawn)" respawn_delay="$(arg respawn_delay)">
    <!-- no leading slash: tf2 rejects "/map" (navigation issue #794) -->
    <param name="frame_id" value="map"/>
  </node>
</launch>
