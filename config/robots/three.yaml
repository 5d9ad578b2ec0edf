# Three simulated TurtleBot3 Burgers in the corners of maps/test/room.yaml, facing its middle
# (the pool mission config/missions/pool_room.yaml shares six goals among them).
#   roslaunch nimblenav multi_turtle.launch robots:=$(rospack find nimblenav)/config/robots/three.yaml
robots:
  - name: turtle_0
    pose: [0.8, 0.8, 0.785]
  - name: turtle_1
    pose: [3.8, 0.8, 2.356]
  - name: turtle_2
    pose: [3.8, 2.8, -2.356]
