# Global costmap (planner's): the shared static map plus scan obstacles, inflated.
# TurtleBot3 values (turtlebot3_navigation/param/global_costmap_params.yaml). robot_base_frame is
# overridden per robot by the launch files (turtle_<i>/base_footprint); global_frame map has no slash.
global_costmap:
  global_frame: map
  robot_base_frame: base_footprint

  update_frequency: 10.0
  publish_frequency: 10.0
  transform_tolerance: 0.5

  static_map: true
