# Two simulated TurtleBot3 Burgers on maps/test/room.yaml (x, y in metres, yaw in radians, map frame).
#   roslaunch nimblenav multi_turtle.launch robots:=$(rospack find nimblenav)/config/robots/two.yaml
robots:
  - name: turtle_0
    pose: [1.0, 1.0, 0.0]
  - name: turtle_1
    pose: [3.5, 2.5, 3.1416]
