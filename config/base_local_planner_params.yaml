# base_local_planner/TrajectoryPlannerROS for a TurtleBot3 Burger (diff drive).
# Velocity and acceleration limits from the Burger's DWA file (dwa_local_planner_params_burger.yaml:
# 0.22 m/s, 2.75 rad/s, acc 2.5 m/s^2 and 3.2 rad/s^2; hardware limit 2.84 rad/s); in-place minimum
# and holonomic_robot false from turtlebot3_navigation/param/base_local_planner_params.yaml.
# Noetic names (max_vel_theta, acc_lim_theta, min_in_place_vel_theta); the code defaults are the
# real planner's. http://wiki.ros.org/base_local_planner
TrajectoryPlannerROS:
  # Robot configuration
  max_vel_x: 0.22
  min_vel_x: 0.05
  max_vel_theta: 2.75
  min_vel_theta: -2.75
  min_in_place_vel_theta: 0.6
  escape_vel: -0.1
  acc_lim_x: 2.5
  acc_lim_y: 0.0
  acc_lim_theta: 3.2
  holonomic_robot: false

  # Goal tolerance
  xy_goal_tolerance: 0.10
  yaw_goal_tolerance: 0.17
  latch_xy_goal_tolerance: false

  # Forward simulation
  sim_time: 1.5
  sim_granularity: 0.025
  vx_samples: 6
  vtheta_samples: 20

  # Trajectory scoring
  meter_scoring: false
  path_distance_bias: 0.6
  goal_distance_bias: 0.8
  occdist_scale: 0.01
  heading_lookahead: 0.325
  dwa: true

  # Oscillation prevention
  oscillation_reset_dist: 0.05
