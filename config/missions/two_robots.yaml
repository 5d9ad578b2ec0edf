# Two robots, each with its own waypoints, on maps/test/room.yaml (robots from config/robots/two.yaml:
# turtle_0 starts at (1.0, 1.0), turtle_1 at (3.5, 2.5)). Coordinates in metres in the map frame,
# yaw in radians.
#   rosrun nimblenav goal_dispatcher _mission:=$(rospack find nimblenav)/config/missions/two_robots.yaml \
#       _agents:="[turtle_0, turtle_1]"
name: two_robots
frame_id: map
goal_timeout_s: 90.0        # the dispatcher's own limit per goal (move_base may stay ACTIVE for ever)
max_attempts: 2             # tries on one robot before another robot takes the goal
reassign_waypoints: true    # a robot's waypoint goes to the other robot if its own cannot reach it
agents: [turtle_0, turtle_1]
waypoints:
  turtle_0:
    - {id: t0_a, x: 2.0, y: 1.0, yaw: 0.0}
    - {id: t0_b, x: 3.0, y: 1.2, yaw: 1.5708}
  turtle_1:
    - {id: t1_a, x: 2.5, y: 2.5, yaw: 3.1416}
    - {id: t1_b, x: 1.5, y: 2.4, yaw: -1.5708}
