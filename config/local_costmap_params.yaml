# Local costmap (controller's): a 3 x 3 m window rolling with the robot in the odom frame, scan
# obstacles only. TurtleBot3 values (turtlebot3_navigation/param/local_costmap_params.yaml).
# global_frame and robot_base_frame are overridden per robot (turtle_<i>/odom, turtle_<i>/base_footprint).
local_costmap:
  global_frame: odom
  robot_base_frame: base_footprint

  update_frequency: 10.0
  publish_frequency: 10.0
  transform_tolerance: 0.5

  static_map: false
  rolling_window: true
  width: 3
  height: 3
  resolution: 0.05
