<?xml version="1.0"?>
<!-- rviz on the ground station with the fleet's config: one 2D Pose Estimate and one 2D Nav Goal
     tool per robot, on that robot's topics. Headless: LIBGL_ALWAYS_SOFTWARE=1 under Xvfb. -->
<launch>
  <arg name="config" default="$(find nimblenav)/rviz/multi_turtle.rviz"/>
  <node pkg="rviz" type="rviz" name="rviz" args="-d $(arg config)" required="false"/>
</launch>
