# Scenario 1a: one table along the left side of the hallway. Walking 2, 4 and 6 m,
# the left hand sees a contact phase (table), then a non-contact phase beyond it.
name: scenario_1a
description: one table on the left; the same hand has contact and non-contact phases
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
    center: [2.7, 0.73]     # spans x 1.8..3.6 (1.3..3.1 m along the path), lateral 0.38..1.08
    size: [1.8, 0.7]
    height: 0.75
