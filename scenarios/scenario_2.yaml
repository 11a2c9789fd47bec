# Scenario 2: two adjacent tables on the left, a long continuous contact opportunity.
# The tables stand 10 cm apart so that perception finds two table tops.
name: scenario_2
description: two adjacent tables on the left (10 cm gap), a long continuous contact opportunity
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
    center: [2.5, 0.73]     # x 1.7..3.3
    size: [1.6, 0.7]
    height: 0.75
  - name: left_table_2
    center: [4.2, 0.73]     # x 3.40..5.00
    size: [1.6, 0.7]
    height: 0.75
