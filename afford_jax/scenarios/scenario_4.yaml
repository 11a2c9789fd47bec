# Scenario 4: tables alternating left, right, left: alternating contacts with both hands.
name: scenario_4
description: tables alternating on both sides; alternating contacts with both hands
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
  - name: left_table_1
    center: [2.2, 0.72]     # x 1.5..2.9
    size: [1.4, 0.7]
    height: 0.74
  - name: right_table
    center: [3.8, -0.74]    # x 3.1..4.5
    size: [1.4, 0.7]
    height: 0.78
  - name: left_table_2
    center: [5.4, 0.72]     # x 4.7..6.1
    size: [1.4, 0.7]
    height: 0.72
