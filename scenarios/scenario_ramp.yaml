# A ramp rising at 8 degrees over 2.5 m (0.35 m up) to a platform that runs on.
name: scenario_ramp
description: an 8 degree ramp up to a platform
floor_z: 0.0
start: [0.5, 0.0]
heading_deg: 0.0
distances: [4.0]
hallway:
  center: [4.25, 0.0]
  length: 9.0
  width: 2.4
  wall_height: 2.4
ramps:
  - center: [3.238, 0.0, 0.174]   # x 2.0..4.48 (1.5..3.98 m along the path), 0 to 0.348 m up
    size: [2.5, 2.4, 0.1]
    slope_deg: 8.0
stairs:
  - start: [4.476, 0.0]
    width: 2.4
    steps: 0
    base_z: 0.348
    landing: 4.2
