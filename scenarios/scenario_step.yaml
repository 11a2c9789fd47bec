# A single 12 cm step onto a platform that runs to the end of the hallway, with a table on the
# platform's left: the feet step up, the root follows, the left hand leans on the table.
name: scenario_step
description: a 12 cm step onto a platform with a table on it
floor_z: 0.0
start: [0.5, 0.0]
heading_deg: 0.0
distances: [2.0, 4.0]
hallway:
  center: [3.5, 0.0]
  length: 7.0
  width: 2.4
  wall_height: 2.4
stairs:
  - start: [1.6, 0.0]      # the riser, 1.1 m along the path
    width: 2.4
    rise: 0.12
    steps: 0
    base_z: 0.12
    landing: 5.4
tables:
  - name: platform_table
    center: [3.0, 0.74]    # x 2.2..3.8 on the platform, lateral 0.39..1.09
    size: [1.6, 0.7]
    height: 0.75
    base_z: 0.12
