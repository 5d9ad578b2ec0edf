# map_update.test's robot on maps/test/room.yaml (x, y in metres, yaw in radians, map frame).
robots:
  - name: turtle_0
    pose: [0.8, 1.0, 0.0]
