# A shared pool of six goals on maps/test/room.yaml, for three or four robots (config/robots/four.yaml).
# Each goal goes to the idle robot with the shortest planned path (Hungarian method over
# make_plan lengths); goals are reassigned as robots finish, and a goal a robot cannot reach after
# max_attempts goes to another robot.
#   rosrun nimblenav goal_dispatcher _mission:=$(rospack find nimblenav)/config/missions/pool_room.yaml \
#       _agents:="[turtle_0, turtle_1, turtle_2]"
name: pool_room
goal_timeout_s: 90.0
max_attempts: 2
max_agents_per_goal: 0      # any robot may try a goal
pool:
  - {id: p0, x: 1.5, y: 1.0}
  - {id: p1, x: 2.3, y: 1.0}
  - {id: p2, x: 3.2, y: 1.0}
  - {id: p3, x: 1.5, y: 2.6}
  - {id: p4, x: 2.3, y: 2.6}
  - {id: p5, x: 3.2, y: 2.6, yaw: 3.1416}
