"""Routing to a goal: a 2-D route over the walkable ground round what blocks the straight line.

:func:`route_to_goal` builds a traversability grid on the task's terrain cells (the region of
walkable ground under the start, afford_jax.terrain): a cell is free when it is walkable and
no scene point at body height above the ground there (from :data:`BODY_BAND` above it to the
robot's height) lies within the half-width of the body without its arms
(:func:`body_half_width`, from the robot's collision spheres in the start pose) plus
``clearance`` (the collision margin) of it; the arms draw in or lean on what is beside them,
and the planner's collision test judges every pose. The edge of the walkable ground counts as
an obstacle (unseen floor often hides unseen faces). The shortest route between the start's and
the goal's cells over the free cells (8-connected, edges weighted by length and a penalty for
passing closer to obstacles than twice the arms' reach, so the route keeps to the middle of a
passage) comes from scipy's ``csgraph.dijkstra``; it is then shortened into waypoints by
keeping only the turns it needs: a waypoint is dropped while the straight line past it stays on
cells with room for the arms and :data:`CORNER_ROOM` more for the rounded corners to cut into,
else on cells with room for the arms, else on free cells (the roomier line where it reaches at
least half as far). The planner then walks the path through those waypoints, and its collision
test has the last word on the body.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from afford_jax.path._polyline import MIN_LEG

BODY_BAND = 0.1
"""Scene points lower than this above the walkable ground under them are ground, metres."""
CORNER_ROOM = 0.25
"""Extra distance from obstacles the shortened route keeps, where it can, metres."""
_NEAR_PENALTY = 4.0  # edge weight factor at the clearance boundary, falling to 1 at 2x away
# A goal cell that is not free moves to the nearest free one within this; the start's, within
# _START_SNAP (the planner tests the start pose itself; unseen floor often lies around it).
_SNAP = 0.4
_START_SNAP = 1.0


@dataclass(frozen=True)
class Route:
    """A route from a start to a goal, or why there is none."""

    goal: np.ndarray
    """Shape: (2,)."""
    waypoints: np.ndarray | None
    """The route's waypoints from the start to the goal (None: no route). Shape: (W, 2)."""
    reason: str | None = None
    length: float = math.nan
    """Length of the polyline through the waypoints, metres."""
    half_width: float = math.nan
    """The body's half-width the free cells keep from obstacles (plus ``clearance``), metres."""
    cell: float = math.nan
    seconds: float = 0.0
    cells: np.ndarray | None = field(default=None, repr=False)
    """The grid route's cell centres before shortening. Shape: (C, 2)."""

    def to_dict(self) -> dict:
        return {
            "goal": self.goal.tolist(),
            "waypoints": None if self.waypoints is None else self.waypoints.tolist(),
            "reason": self.reason,
            "length_m": None if not math.isfinite(self.length) else self.length,
            "half_width_m": None if not math.isfinite(self.half_width) else self.half_width,
            "grid_cell_m": None if not math.isfinite(self.cell) else self.cell,
            "routing_s": self.seconds,
        }


def body_half_width(model, arms: bool = True) -> float:
    """Half-width of the robot's body in the start pose: the largest sideways (or fore-and-aft)
    distance of its collision spheres (centre plus radius) from the root, facing along the
    path, metres; ``arms=False`` leaves out the arms' spheres (groups 1 and 2, the hands'
    chains: they hang beside the body, and lean on tables or draw in beside obstacles).
    Cached per model."""
    from afford_jax._identity_cache import derived

    def build() -> float:
        from afford_jax.collision import sphere_centers_np
        from afford_jax.planner import pose_spheres

        robot, vocab = model.robot, model.vocab
        spheres = pose_spheres(model)
        i = model.start_id
        root = robot.root_pose(np.array([0.0, 0.0, float(vocab.root_height[i])]), 0.0)
        c = sphere_centers_np(robot, spheres, np.asarray(vocab.q[i], np.float32), root)
        r = np.asarray(spheres.radius, float)
        keep = np.ones(len(r), bool) if arms else ~np.isin(np.asarray(spheres.group), (1, 2))
        reach = np.maximum(np.abs(c[:, 1] - root[1]), np.abs(c[:, 0] - root[0])) + r
        return float(np.max(reach[keep]))

    return derived(model, ("body_half_width", arms), build)


def free_cells(env, terrain, half_width: float, height: float) -> np.ndarray:
    """Distance of each terrain cell to the nearest obstacle cell (inf where none; NaN where
    the cell is not walkable), metres. Shape: (ny, nx)."""
    from scipy import ndimage

    lay = terrain.layers
    ny, nx = lay.shape
    pts = np.asarray(env.field_points, float)
    ij = lay.cell_of(pts[:, :2])
    inside = (ij[:, 0] >= 0) & (ij[:, 0] < nx) & (ij[:, 1] >= 0) & (ij[:, 1] < ny)
    pts, ij = pts[inside], ij[inside]
    ground = terrain.height[ij[:, 1], ij[:, 0]]
    # Over cells without walkable ground, the start's height stands in (a wall's foot).
    ground = np.where(np.isfinite(ground), ground, terrain.start_z)
    up = pts[:, 2] - ground
    hit = (up > BODY_BAND) & (up < height)
    blocked = np.zeros((ny, nx), bool)
    blocked[ij[hit, 1], ij[hit, 0]] = True
    # The edge of the walkable ground counts as an obstacle too: the body keeps over ground the
    # sensor saw. Floor it did not see often hides what stands on it (the far faces of a crate
    # lie in the crate's shadow), and the collision test cannot meet faces nobody saw.
    walkable = np.isfinite(terrain.height)
    blocked |= ~walkable & ndimage.binary_dilation(walkable)
    if not blocked.any():
        dist = np.full((ny, nx), np.inf)
    else:
        dist = ndimage.distance_transform_edt(~blocked) * lay.cell
    return np.where(walkable, dist, np.nan)


def route_to_goal(env, start_xy, goal, params, model, clearance: float | None = None) -> Route:
    """The route from ``start_xy`` to ``goal`` (levelled frame) over free cells (module
    docstring); ``Route.waypoints`` None with the reason when there is none. ``clearance``
    defaults to the planner's ``collision_margin`` (0 when the test is off)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    t0 = time.perf_counter()
    start = np.asarray(start_xy, float).reshape(-1)
    goal = np.asarray(goal, float).reshape(-1)
    if goal.shape != (2,) or not np.all(np.isfinite(goal)):
        raise ValueError(f"goal must be two finite numbers X Y, got {goal.tolist()}")
    if np.linalg.norm(goal - start) < 0.05:
        raise ValueError(f"goal {goal.tolist()} is the start")
    terrain = env.task_terrain(start)
    if clearance is None:
        clearance = max(0.0, float(params.collision_margin))
    # Free: the body without its arms keeps clear; the route prefers room for the arms too.
    half = body_half_width(model, arms=False) + float(clearance)
    roomy = body_half_width(model) + float(clearance)
    none = lambda why: Route(goal, None, why, half_width=half, seconds=time.perf_counter() - t0)  # noqa: E731
    if env.terrain is None or terrain.component < 0:
        return none(f"no walkable ground under the start ({start[0]:.2f}, {start[1]:.2f})")
    lay = terrain.layers
    height = float(np.max(model.vocab.root_height)) + 0.8  # the head above the root
    dist = free_cells(env, terrain, half, height)
    free = np.nan_to_num(dist, nan=-1.0) >= half
    ny, nx = free.shape

    def snap(p, what, within=_SNAP):
        c = lay.cell_of(p)
        ok = np.argwhere(free)  # (iy, ix)
        if len(ok) == 0:
            return None, f"no walkable ground keeps {half:.2f} m from obstacles"
        d = np.hypot(ok[:, 1] - c[0], ok[:, 0] - c[1]) * lay.cell
        k = int(np.argmin(d))
        if d[k] > within:
            return None, (
                f"the {what} ({p[0]:.2f}, {p[1]:.2f}) is not on walkable ground of the start's "
                f"region with {half:.2f} m clear of obstacles (nearest such ground {d[k]:.2f} m away)"
            )
        return (int(ok[k, 0]), int(ok[k, 1])), None

    s_cell, why = snap(start, "start", _START_SNAP)
    if s_cell is None:
        return none(why)
    g_cell, why = snap(goal, "goal")
    if g_cell is None:
        return none(why)
    idx = np.full((ny, nx), -1, np.int64)
    idx[free] = np.arange(int(free.sum()))
    # Edge weight: length, times a penalty that grows from twice the arms' reach in towards
    # the clearance boundary.
    near = np.where(free, np.clip((2.0 * roomy - dist) / (2.0 * roomy - half), 0.0, 1.0), 0.0)
    rows, cols, wts = [], [], []
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):  # each undirected neighbour pair once
        here = (slice(0, ny - dy), slice(max(0, -dx), nx - max(0, dx)))
        there = (slice(dy, ny), slice(max(0, dx), nx + min(0, dx)))
        both = free[here] & free[there]
        w = lay.cell * math.hypot(dx, dy)
        w = w * (1.0 + 0.5 * (_NEAR_PENALTY - 1.0) * (near[here] + near[there]))
        rows.append(idx[here][both])
        cols.append(idx[there][both])
        wts.append(w[both])
    n = int(free.sum())
    graph = coo_matrix(
        (np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    ).tocsr()
    src, dst = idx[s_cell], idx[g_cell]
    cost, pred = dijkstra(graph, directed=False, indices=src, return_predecessors=True)
    if not np.isfinite(cost[dst]):
        return none(
            f"the goal ({goal[0]:.2f}, {goal[1]:.2f}) cannot be reached from the start over "
            f"walkable ground that keeps {half:.2f} m from obstacles (walls or obstacles enclose it)"
        )
    chain = [dst]
    while chain[-1] != src:
        chain.append(pred[chain[-1]])
    cells = np.argwhere(free)[np.array(chain[::-1])]  # (C, 2) as (iy, ix)
    centres = lay.origin + cells[:, ::-1] * lay.cell
    # Shortened on the roomiest cells that reach far enough: room for the arms and the rounded
    # corners' inset, room for the arms, then the free cells.
    clear = np.nan_to_num(dist, nan=-1.0)
    masks = [clear >= roomy + CORNER_ROOM, clear >= roomy, free]
    pts = _shorten(np.vstack([start, centres[1:-1], goal]), masks, lay)
    length = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
    return Route(
        goal, pts, None, length=length, half_width=half, cell=lay.cell,
        seconds=time.perf_counter() - t0, cells=centres,
    )  # fmt: skip


def _visible(a: np.ndarray, b: np.ndarray, mask: np.ndarray, lay) -> bool:
    n = max(2, int(np.ceil(np.linalg.norm(b - a) / (0.5 * lay.cell))) + 1)
    p = a + np.linspace(0, 1, n)[:, None] * (b - a)
    c = lay.cell_of(p)
    ny, nx = mask.shape
    ok = (c[:, 0] >= 0) & (c[:, 0] < nx) & (c[:, 1] >= 0) & (c[:, 1] < ny)
    return bool(ok.all() and mask[c[:, 1], c[:, 0]].all())


def _shorten(pts: np.ndarray, masks: list[np.ndarray], lay) -> np.ndarray:
    """Waypoints of the grid route ``pts``: from each kept point, the farthest later point seen
    along the cells of the strictest of ``masks`` (strictest first, the free cells last) whose
    line reaches at least half as far as the free cells' line."""
    out = [pts[0]]
    i = 0
    while i < len(pts) - 1:
        reach: list[int] = []
        for mask in masks[::-1]:  # the free cells first: the others reach no farther
            top = reach[-1] if reach else len(pts) - 1
            j_mask = i + 1
            for j in range(top, i, -1):
                if _visible(pts[i], pts[j], mask, lay):
                    j_mask = j
                    break
            reach.append(j_mask)
        j_free = reach[0]
        j = next(jm for jm in reach[::-1] if (jm - i) * 2 >= (j_free - i))
        if np.linalg.norm(pts[j] - out[-1]) >= MIN_LEG or j == len(pts) - 1:
            out.append(pts[j])
        i = j
    if len(out) > 2 and np.linalg.norm(out[-1] - out[-2]) < MIN_LEG:
        del out[-2]  # the goal replaces a kept point right beside it
    return np.array(out)
