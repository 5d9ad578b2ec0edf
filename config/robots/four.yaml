# Four simulated Burgers, one in each corner of maps/test/room.yaml, facing the centre.
robots:
  - name: turtle_0
    pose: [0.8, 0.8, 0.785]
  - name: turtle_1
    pose: [3.8, 0.8, 2.356]
  - name: turtle_2
    pose: [3.8, 2.8, -2.356]
  - name: turtle_3
    pose: [0.8, 2.8, -0.785]
