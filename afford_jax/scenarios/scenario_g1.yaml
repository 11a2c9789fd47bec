# Scenario G1: a hallway with tables at the Unitree G1's working height (the robot is 1.3 m
# tall; its pose model's demonstrations lean on tables 0.50-0.74 m high, 0.23-0.39 m from the
# path). A table on the left, then one on the right. `afford-jax plan scenario_g1 --robot g1`.
name: scenario_g1
description: tables at 0.60 m (left) and 0.55 m (right) for a 1.3 m humanoid
floor_z: 0.0
start: [0.5, 0.0]
heading_deg: 0.0
distances: [2.0, 4.0]
hallway:
  center: [3.5, 0.0]
  length: 7.5
  width: 2.6
  wall_height: 2.4
tables:
  - name: left_table
    center: [2.2, 0.6]      # spans x 1.3..3.1 (0.8..2.6 m along the path), lateral 0.30..0.90
    size: [1.8, 0.6]
    height: 0.60
  - name: right_table
    center: [4.3, -0.6]     # spans x 3.5..5.1 (3.0..4.6 m along the path), lateral -0.90..-0.30
    size: [1.6, 0.6]
    height: 0.55
