# move_base (ROS Noetic) parameters, loaded at the move_base node's level.
# Read unchanged by the real move_base and by NimbleNav's stand-in (nimblenav/ros/move_base.py).
# Values: TurtleBot3's turtlebot3_navigation/param/move_base_params.yaml; planners as the paper
# (navfn + TrajectoryPlannerROS). http://wiki.ros.org/move_base
base_global_planner: navfn/NavfnROS
base_local_planner: base_local_planner/TrajectoryPlannerROS

shutdown_costmaps: false
# Rates
controller_frequency: 10.0
planner_frequency: 5.0
# Patience before recovery behaviours run
planner_patience: 5.0
controller_patience: 15.0
# Recovery
conservative_reset_dist: 3.0
oscillation_timeout: 10.0
oscillation_distance: 0.2
