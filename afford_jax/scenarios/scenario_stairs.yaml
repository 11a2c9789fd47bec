# A flight of five 15 cm steps (30 cm treads) up to a landing with a table on its left.
name: scenario_stairs
description: five 15 cm steps up to a landing with a table on it
floor_z: 0.0
start: [0.5, 0.0]
heading_deg: 0.0
distances: [4.0]
hallway:
  center: [4.0, 0.0]
  length: 8.0
  width: 2.4
  wall_height: 3.2
stairs:
  - start: [1.8, 0.0]      # the first riser, 1.3 m along the path; landing from 3.3 m, 0.75 m up
    width: 2.4
    rise: 0.15
    run: 0.3
    steps: 5
    landing: 4.0
tables:
  - name: landing_table
    center: [4.6, 0.74]    # x 3.8..5.4 on the landing, lateral 0.39..1.09
    size: [1.6, 0.7]
    height: 0.75
    base_z: 0.75
