# An L-shaped corridor, 1.8 m wide, that turns left by 90 degrees, with a table against the
# inside wall just before the corner. The room is closed; a solid block fills the inside of
# the L.
name: scenario_corner
description: an L-shaped corridor turning left, a table at the inside corner
floor_z: 0.0
start: [0.9, 0.0]
heading_deg: 0.0
distances: [6.0]
path:
  - [4.5, 0.0]             # the corner, on the corridor's centre line
  - [4.5, 2.8]             # 6.08 m along the path with the corner rounded (radius 0.75)
hallway:                   # the room: x -0.3..5.4, y -0.9..4.5
  center: [2.55, 1.8]
  length: 5.7
  width: 5.4
  end_walls: true
boxes:
  - center: [1.65, 2.7, 1.2]   # the inside of the L: x -0.3..3.6, y 0.9..4.5
    size: [3.9, 3.6, 2.4]
tables:
  - name: corner_table
    center: [2.9, 0.6]     # x 2.3..3.5, lateral 0.3..0.9 (against the block)
    size: [1.2, 0.6]
    height: 0.75
