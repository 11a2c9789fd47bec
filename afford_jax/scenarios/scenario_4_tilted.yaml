# Scenario 4 captured with a registration tilt: the scene of scenario_4.yaml, its cloud rotated
# about the path start by 2 deg of roll and 2 deg of pitch (about 2.8 deg from level in all), as a
# hand-held or head-mounted sensor's registration can leave it. The up direction has to be
# estimated from the cloud (or given) before planning.
name: scenario_4_tilted
description: scenario 4 captured with a 2 deg roll and 2 deg pitch registration tilt about the start
floor_z: 0.0
start: [0.5, 0.0]
heading_deg: 0.0
distances: [2.0, 4.0, 6.0]
capture_tilt_deg: [2.0, 2.0]   # roll about the path direction, pitch about its left axis, degrees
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
