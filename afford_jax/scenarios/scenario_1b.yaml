# Scenario 1b: contact opportunities out of the robot's reach. A table too far from the
# path (near edge 1.05 m) on the left and a shelf too high (top at 1.5 m) on the right.
name: scenario_1b
description: a table too far from the path and a shelf too high; a plan must not use them
floor_z: 0.0
start: [0.5, 0.0]
heading_deg: 0.0
distances: [2.0, 4.0, 6.0]
hallway:
  center: [4.5, 0.0]
  length: 9.5
  width: 3.4
  wall_height: 2.4
tables:
  - name: far_table
    center: [2.7, 1.35]     # lateral 1.05..1.65: out of arm's reach
    size: [1.8, 0.6]
    height: 0.75
  - name: high_shelf
    center: [4.6, -0.6]     # lateral -0.8..-0.4, top at 1.5 m: above the shoulder
    size: [1.6, 0.4]
    height: 1.5
    apron_height: 0.1
