# Two real TurtleBots, each running its own nodes (robot_state_publisher, fake_localization,
# move_base_node) on its own computer; map server, dispatcher and rviz stay on the ground station.
# See docs/multi_machine.md (ROS_MASTER_URI, ROS_IP, ssh keys, the env-loader).
#   roslaunch nimblenav multi_turtle.launch sim:=none robots:=.../config/robots/distributed.yaml
# Poses are where each robot stands at start-up (used for the simulator only; with sim:=none,
# localise each robot with set_initial_pose or rviz's 2D Pose Estimate).
robots:
  - name: turtle_0
    pose: [1.0, 1.0, 0.0]
    machine:
      address: 192.168.1.21
      user: ubuntu
      env_loader: /home/ubuntu/catkin_ws/src/nimblenav/launch/env_loader.sh
  - name: turtle_1
    pose: [3.5, 2.5, 3.1416]
    machine:
      address: 192.168.1.22
      user: ubuntu
      env_loader: /home/ubuntu/catkin_ws/src/nimblenav/launch/env_loader.sh
