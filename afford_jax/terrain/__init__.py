"""Terrain: the scene's walkable surfaces (floors, treads, landings, ramps) as height maps.

``build_terrain(primitives)`` rasterises the walkable primitives of a scene into layered cells
and connects the surfaces a foot can step between (once per scene); ``task_terrain(layers,
start)`` keeps the region under a task's start as the height map the planner's kernel reads
(``terrain_height``); ``blockage`` says where along a path walkable ground ends and why.
"""

from afford_jax.terrain._map import (
    LAYERS,
    SWING_REACH,
    TaskTerrain,
    TerrainLayers,
    TerrainMap,
    blockage,
    build_terrain,
    empty_terrain,
    ground_below,
    task_terrain,
    terrain_height,
    terrain_height_np,
)

__all__ = [
    "LAYERS",
    "SWING_REACH",
    "TaskTerrain",
    "TerrainLayers",
    "TerrainMap",
    "blockage",
    "build_terrain",
    "empty_terrain",
    "ground_below",
    "task_terrain",
    "terrain_height",
    "terrain_height_np",
]
