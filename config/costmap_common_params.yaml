# Costmap parameters shared by both costmaps: load this file twice, with ns="global_costmap" and
# ns="local_costmap" (navigation_stage / TurtleBot3 layout). TurtleBot3 Burger values
# (turtlebot3_navigation/param/costmap_common_params_burger.yaml). Pre-Hydro keys: costmap_2d
# turns them into static / obstacle / inflation layers. http://wiki.ros.org/costmap_2d
# Frame ids are unprefixed here; multi-robot launch files override sensor_frame (and the topic)
# with the robot's prefix, e.g. turtle_0/base_scan (tf2 ignores tf_prefix).

# Obstacle layer
obstacle_range: 3.0
raytrace_range: 3.5
map_type: costmap
observation_sources: scan
scan: {sensor_frame: base_scan, data_type: LaserScan, topic: scan, marking: true, clearing: true}

# Robot shape (metres, base_footprint frame)
footprint: [[-0.105, -0.105], [-0.105, 0.105], [0.041, 0.105], [0.041, -0.105]]
#robot_radius: 0.105

# Inflation layer
inflation_radius: 1.0
cost_scaling_factor: 3.0
