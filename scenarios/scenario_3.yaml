# Scenario 3: two tables facing each other on both sides: simultaneous contacts of both hands.
name: scenario_3
description: tables on both sides at the same place; simultaneous contacts with both hands
floor_z: 0.0
start: [0.5, 0.0]
heading_deg: 0.0
distances: [2.0, 4.0, 6.0]
hallway:
  center: [4.5, 0.0]
  length: 9.5
  width: 2.8
  wall_height: 2.4
tables:
  - name: left_table
    center: [2.8, 0.74]     # x 1.9..3.7, lateral 0.39..1.09
    size: [1.8, 0.7]
    height: 0.76
  - name: right_table
    center: [2.8, -0.74]
    size: [1.8, 0.7]
    height: 0.76
