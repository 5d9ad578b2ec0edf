# Two Burgers for the simulated UAV loop (multi_turtle.launch uav:=... uav_simulate:=true): the
# simulated camera paints their markers at these poses, in the map frame of a capture taken from
# straight above the generated arena's centre (x, y in metres, yaw in radians).
robots:
  - name: turtle_0
    pose: [0.0, 0.0, 0.0]
  - name: turtle_1
    pose: [0.8, 0.8, 1.5708]
