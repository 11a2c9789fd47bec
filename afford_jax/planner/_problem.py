"""What a search needs, built once on the host: the perceived scene and the pose model."""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from afford_jax.affordance import (
    AffordanceParams,
    GridIndex,
    SupportCloud,
    build_index,
    support_affordances,
)
from afford_jax.collision import DistanceField, build_distance_field, isolated_points
from afford_jax.ngram import NgramModel, NgramTables, read_arpa
from afford_jax.posemodel import (
    PoseVocabulary,
    TranslationModel,
    load_default_model,
    load_translation_model,
    load_vocabulary,
)
from afford_jax.robot import Robot
from afford_jax.scene import (
    Levelling,
    Primitive,
    estimate_up,
    extract_primitives,
    find_floor,
    levelling,
)
from afford_jax.terrain import (
    TaskTerrain,
    TerrainLayers,
    build_terrain,
    ground_below,
    task_terrain,
)

START_POSE = "LFRF_1"


@dataclass(frozen=True)
class Environment:
    """A perceived scene: cloud, primitives, support affordances and their indices."""

    name: str
    points: np.ndarray = field(repr=False)
    """The registered scene cloud. Shape: (N, 3)."""
    primitives: list[Primitive] = field(repr=False)
    floor_z: float
    """Height of the floor primitive (the start's height)."""
    hand: SupportCloud = field(repr=False)
    foot: SupportCloud = field(repr=False)
    hand_index: GridIndex = field(repr=False)
    foot_index: GridIndex = field(repr=False)
    lam: float
    """Threshold the support clouds were filtered with."""
    stats: dict
    """Table I columns of the scene: affordance_s, sampling_size, point_cloud_s, index_s,
    support_points; the distance field's field_s, field_mb, field_cell."""
    distance: DistanceField = field(repr=False)
    """Distances to the scene points (channel 0) and to the points off horizontal support
    surfaces (channel 1), for the body's collision test."""
    field_points: np.ndarray = field(repr=False)
    """The scene points the field was built from (outliers removed). Shape: (M, 3)."""
    field_off_support: np.ndarray = field(repr=False)
    """Which of ``field_points`` lie off horizontal support surfaces. Shape: (M,)."""
    ground_noise: float = 0.0
    """Spread of the cloud's points about the floor plane (2.5 robust sigmas), metres."""
    terrain: TerrainLayers | None = field(default=None, repr=False)
    """The walkable surfaces (floors, treads, landings, ramps) and their connectivity."""
    levelling: Levelling | None = field(default=None, repr=False)
    """The rotation that levelled the input cloud (None: it was level, or not levelled):
    ``points``, primitives, supports and terrain are in the levelled frame; plans are
    written back in the input frame (afford_jax.scene.Levelling)."""

    def task_terrain(self, start_xy) -> TaskTerrain:
        """The walkable region under ``start_xy`` as the kernel's height map (cached per start)."""
        from afford_jax._identity_cache import derived

        layers = self.terrain
        if layers is None:
            raise ValueError("this environment has no terrain model (perceive builds one)")
        key = ("task_terrain", float(start_xy[0]), float(start_xy[1]))
        return derived(self, key, lambda: task_terrain(layers, np.asarray(start_xy, float)))


def perceive(
    points: np.ndarray,
    *,
    name: str = "cloud",
    lam: float = 0.5,
    cell_size: float = 0.25,
    seed: int = 0,
    primitives: list[Primitive] | None = None,
    field_cell: float = 0.03,
    max_rise: float = 0.2,
    max_incline_deg: float = 12.0,
    up=None,
    pivot_xy=None,
    affordance: AffordanceParams | None = None,
) -> Environment:
    """Primitives, support affordances for hands and feet, their grid indices, the walkable
    terrain (steps up to ``max_rise``, slopes up to ``max_incline_deg``) and the scene's
    distance field (cell ``field_cell``) over the body's height band above the walkable ground.

    Gravity: the cloud's up direction is estimated from its large near-horizontal planes
    (afford_jax.scene.estimate_up, within 15 degrees of +z) or given as ``up`` (3 numbers);
    a cloud tilted by more than :data:`LEVEL_DEADBAND_DEG` (or any given ``up`` other than
    +z) is rotated level about the point of its floor under ``pivot_xy`` (the path start; by
    default the floor's centre), its primitives are extracted again from the levelled cloud,
    and the rotation is kept in ``Environment.levelling``. ``up=False`` takes +z as it is.
    ``affordance``: the support affordance's parameters (default: the shipped ones, ARMAR-4's
    palm and sole; a robot's are :func:`robot_affordance`).
    """
    points = np.asarray(points, dtype=np.float64)
    t0 = time.perf_counter()
    prims = extract_primitives(points, seed=seed) if primitives is None else primitives
    extraction_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    points, level, level_stats = _level(points, prims, up, pivot_xy)
    level_stats["level_s"] = time.perf_counter() - t0
    if level is not None and primitives is None:
        # Primitives of the levelled cloud itself: the same voxels and planes a level capture
        # of the scene gives, and horizontal normals up even for tilts beyond 10 degrees.
        t0 = time.perf_counter()
        prims = extract_primitives(points, seed=seed)
        extraction_s += time.perf_counter() - t0
    elif level is not None:
        prims = [level.level_primitive(p) for p in prims]
    floor = find_floor(prims)  # raises ValueError when the cloud has no floor
    floor_z = float(floor.centroid[2])
    t0 = time.perf_counter()
    terrain = build_terrain(prims, max_rise=max_rise, max_incline_deg=max_incline_deg)
    # Hands work at a height above the ground the robot stands on: a table on a landing
    # counts from the landing.
    ground = ground_below(terrain, prims, floor_z)
    terrain_s = time.perf_counter() - t0
    hand = support_affordances(prims, "hand", lam=lam, params=affordance, ground_z=ground)
    foot = support_affordances(prims, "foot", lam=lam, params=affordance, ground_z=ground)
    t0 = time.perf_counter()
    # Bucketed shapes: scenes of similar size share the compiled expansion kernel.
    hand_index = build_index(hand.points, hand.expectation, cell_size=cell_size, bucket=True)
    foot_index = build_index(foot.points, foot.expectation, cell_size=cell_size, bucket=True)
    index_s = time.perf_counter() - t0
    # The body's band reaches above the highest ground of the floor's walkable region.
    top = _region_top(terrain, floor)
    noise = _ground_noise(points, floor_z)
    support = _on_support_surfaces(points, prims, noise)
    t0 = time.perf_counter()
    # Outliers: stray points would block the body anywhere. Isolated ones first, then those
    # off every surface though near one (a stray point 3 cm over the floor beside a foot).
    keep = ~isolated_points(points)
    keep[keep] = _on_a_surface(points[keep])
    dfield, fstats = build_distance_field(
        points[keep],
        cell=field_cell,
        z_range=(floor_z - _FIELD_BELOW, max(floor_z, top) + _FIELD_ABOVE),
        subsets=[np.ones(int(keep.sum()), bool), ~support[keep]],
        outliers=False,
    )
    fstats["field_s"] = time.perf_counter() - t0
    fstats["outliers_dropped"] = int(len(points) - keep.sum())
    stats = {
        "primitive_s": extraction_s,
        "primitives": len(prims),
        "affordance_s": hand.stats["affordance_s"] + foot.stats["affordance_s"],
        "sampling_size": int(hand.stats["sampling_size"] + foot.stats["sampling_size"]),
        "point_cloud_s": hand.stats["point_cloud_s"] + foot.stats["point_cloud_s"],
        "support_points": int(len(hand.points) + len(foot.points)),
        "index_s": index_s,
        "field_s": fstats["field_s"],
        "field_mb": fstats["field_mb"],
        "field_cell": fstats["cell"],
        "field_outliers": fstats["outliers_dropped"],
        "ground_noise": noise,
        "terrain_s": terrain_s,
        "terrain_cells": terrain.stats["terrain_cells"],
        **level_stats,
    }
    return Environment(
        name=name,
        points=points,
        primitives=prims,
        floor_z=floor_z,
        hand=hand,
        foot=foot,
        hand_index=hand_index,
        foot_index=foot_index,
        lam=lam,
        stats=stats,
        distance=dfield,
        field_points=points[keep],
        field_off_support=~support[keep],
        ground_noise=noise,
        terrain=terrain,
        levelling=level,
    )


def check_robot(robot: str) -> None:
    """Raise ``ValueError`` unless ``robot`` names a profile with a shipped pose model: the
    message lists the profiles, or names the command that builds the missing model."""
    from afford_jax.posemodel._vocabulary import DATA_DIR
    from afford_jax.robot import load_profile

    name = load_profile(robot).name
    missing = [
        f.name
        for f in (
            DATA_DIR / f"{name}_vocabulary.npz",
            DATA_DIR / f"{name}_translation.npz",
            DATA_DIR / f"{name}_5gram.arpa",
        )
        if not f.exists()
    ]
    if missing:
        have = sorted(
            p.name.removesuffix("_vocabulary.npz") for p in DATA_DIR.glob("*_vocabulary.npz")
        )
        raise ValueError(
            f"robot {name!r} has no pose model (missing {', '.join(missing)} in {DATA_DIR}; "
            f"available: {have}); build it with `afford-jax poses --robot {robot}`"
        )


@functools.lru_cache(maxsize=8)
def robot_affordance(robot: str = "armar4") -> AffordanceParams | None:
    """The support affordance's parameters for ``robot``'s palm and sole (its profile's
    ``affordance``), or None where they are the shipped ones (ARMAR-4's)."""
    from afford_jax.robot import load_profile

    over = load_profile(robot).affordance
    return AffordanceParams.load().with_effectors(over) if over else None


LEVEL_DEADBAND_DEG = 0.2
"""An estimated tilt below this is left as it is (the floor's height changes by under 2 cm
over 5 m there, which the terrain model follows), degrees."""


def _level(points: np.ndarray, prims: list[Primitive], up, pivot_xy):
    """The cloud levelled (see :func:`perceive`), the Levelling or None, and the stats:
    ``up`` (3,), ``tilt_deg``, ``levelled``."""
    if up is False:
        return points, None, {"up": [0.0, 0.0, 1.0], "tilt_deg": 0.0, "levelled": False}
    given = up is not None
    if given:
        up = np.asarray(up, dtype=float).reshape(-1)
        lv = levelling(up)  # ValueError for a bad vector
    else:
        est = estimate_up(prims)  # ValueError naming the tolerance when no plane qualifies
        up, lv = est.up, levelling(est.up)
    tilt = float(lv.tilt_deg)
    stats = {"up": [float(v) for v in lv.up], "tilt_deg": tilt}
    if tilt < (1e-9 if given else LEVEL_DEADBAND_DEG):
        return points, None, {**stats, "levelled": False}
    # Pivot on the floor: under the path start when given, so the start stays where it is.
    cos_h = np.cos(np.radians(15.0))
    floors = [
        p for p in prims if abs(float(np.asarray(p.normal) @ lv.up)) >= cos_h and p.area >= 1.0
    ]
    floor = min(floors, key=lambda p: float(p.centroid @ lv.up)) if floors else None
    c = floor.centroid if floor is not None else points.mean(axis=0)
    if pivot_xy is not None:
        x, y = float(pivot_xy[0]), float(pivot_xy[1])
        n = lv.up
        c = np.array([x, y, c[2] - (n[0] * (x - c[0]) + n[1] * (y - c[1])) / n[2]])
    lv = levelling(up, c)
    return lv.level_points(points), lv, {**stats, "levelled": True}


def _region_top(terrain: TerrainLayers, floor: Primitive) -> float:
    """Highest walkable height connected to the floor primitive (its centroid's cell)."""
    lab = terrain.label
    ij = terrain.cell_of(floor.centroid[:2])
    ny, nx = terrain.shape
    if not (0 <= ij[0] < nx and 0 <= ij[1] < ny):
        return float(floor.centroid[2])
    comp = lab[ij[1], ij[0], 0]
    if comp < 0:
        return float(floor.centroid[2])
    return float(np.max(terrain.height[lab == comp]))


# A point lies on a surface when at least this many other points lie within the radius below
# (a surface seen at the cloud's spacing s has about pi (r / s)^2 there; 3 cm: about 7 at 1 cm).
_SURFACE_NEIGHBOURS = 3
_SURFACE_RADIUS = 0.02


def _on_a_surface(points: np.ndarray) -> np.ndarray:
    """Which points have ``_SURFACE_NEIGHBOURS`` others within ``_SURFACE_RADIUS`` (scaled up
    with the cloud's spacing for sparse clouds). Shape: (N,)."""
    from scipy.spatial import cKDTree

    from afford_jax.scene import cloud_spacing

    if len(points) == 0:
        return np.zeros(0, bool)
    radius = max(_SURFACE_RADIUS, 2.0 * cloud_spacing(points))
    tree = cKDTree(points)
    n = tree.query_ball_point(points, radius, return_length=True, workers=-1)
    return n > _SURFACE_NEIGHBOURS


# The distance field covers the body's height band: from a little below the floor (steps
# down) to above the head of a standing humanoid.
_FIELD_BELOW = 0.3
_FIELD_ABOVE = 2.3
# Support surfaces: primitives within this angle of horizontal; the points from _RIM below to
# _NOISE above their planes (at least the ground's noise), inside their boundaries grown by _RIM.
_SUPPORT_DEG = 15.0
_RIM = 0.04
_NOISE = 0.015


def _ground_noise(points: np.ndarray, floor_z: float) -> float:
    """2.5 robust sigmas (1.4826 x median absolute deviation) of the heights of the points
    within 0.1 m of the floor, capped at 0.1 m: how far the sensor scatters the ground."""
    h = points[:, 2] - floor_z
    near = np.abs(h[np.abs(h) < 0.1])
    if len(near) == 0:
        return 0.0
    return float(min(0.1, 2.5 * 1.4826 * np.median(near)))


def _near_inliers(points: np.ndarray, prims: list[Primitive], noise: float) -> np.ndarray:
    """Inliers of the horizontal primitives and the points within ``_RIM`` of one, at most
    ``_NOISE`` above it (both at least ``noise``). Shape: (N,)."""
    from scipy.spatial import cKDTree

    inlier = np.zeros(len(points), bool)
    cos_h = np.cos(np.radians(_SUPPORT_DEG))
    for p in prims:
        if p.inliers is not None and abs(float(p.normal[2])) >= cos_h:
            inlier[np.asarray(p.inliers)] = True
    if not inlier.any():
        return inlier
    top = points[inlier]
    rest = np.flatnonzero(~inlier)
    d, i = cKDTree(top).query(points[rest], distance_upper_bound=max(_RIM, noise), workers=-1)
    near = np.isfinite(d)
    near[near] = points[rest[near], 2] <= top[i[near], 2] + max(_NOISE, noise)
    inlier[rest[near]] = True
    return inlier


def _on_support_surfaces(points: np.ndarray, prims: list[Primitive], noise: float) -> np.ndarray:
    """Which points lie on a horizontal support surface (floor, table tops, treads) or its rim.

    A point lies on one when it is within ``_RIM`` below to ``_NOISE`` above the plane of a
    primitive within ``_SUPPORT_DEG`` of horizontal (both at least the ground's ``noise``) and
    inside its boundary polygon grown by ``_RIM``, or near the primitive's own inliers
    (:func:`_near_inliers`, for patches whose polygon leaves parts of the surface out): the
    surface, the sensor's scatter about it and the top's edge faces, where a hand leaning near
    the edge touches the top. Shape: (N,).
    """
    import shapely
    from shapely.geometry import Polygon

    out = _near_inliers(points, prims, noise)
    cos_h = np.cos(np.radians(_SUPPORT_DEG))
    below, above = max(_RIM, noise), max(_NOISE, noise)
    for p in prims:
        if abs(float(p.normal[2])) < cos_h or len(p.boundary) < 3:
            continue
        rel = points - p.centroid
        dz = rel @ (p.normal if p.normal[2] > 0 else -p.normal)
        cand = np.flatnonzero((dz >= -below) & (dz <= above))
        if len(cand) == 0:
            continue
        uv = rel[cand] @ p.basis.T
        region = Polygon(p.boundary).buffer(_RIM)
        out[cand[shapely.contains_xy(region, uv[:, 0], uv[:, 1])]] = True
    return out


@dataclass(frozen=True)
class PoseModel:
    """Robot, configuration poses, n-gram model (as tables) and translation model."""

    robot: Robot
    vocab: PoseVocabulary
    ngram: NgramModel
    tables: NgramTables
    translation: TranslationModel
    successors_observed: np.ndarray
    """Poses that followed each pose in training (bigram seen), -1 padded. Shape: (P, S)."""
    start_id: int
    """Id of LFRF_1, where every plan starts and ends."""

    @functools.cached_property
    def names(self) -> list[str]:
        """Pose names in vocabulary order (built once per model; do not modify)."""
        return [str(n) for n in self.vocab.names]

    def successors(self, mode: str) -> np.ndarray:
        if mode == "observed":
            return self.successors_observed
        p = len(self.vocab.names)
        return np.tile(np.arange(p, dtype=np.int32), (p, 1))


def _observed_successors(model: NgramModel, names: list[str]) -> np.ndarray:
    ids = {n: i for i, n in enumerate(names)}
    follow: list[list[int]] = [[] for _ in names]
    for a, b in model.logp[1] if model.order >= 2 else {}:  # listed bigrams = seen in training
        if a in ids and b in ids:
            follow[ids[a]].append(ids[b])
    if not any(follow):  # a unigram model lists no transitions: every pose may follow
        return np.tile(np.arange(len(names), dtype=np.int32), (len(names), 1))
    width = max(len(f) for f in follow)
    width = 1 << (width - 1).bit_length()  # bucket to a power of two: a handful of shapes
    out = np.full((len(names), width), -1, dtype=np.int32)
    for i, f in enumerate(follow):
        out[i, : len(f)] = sorted(f)
    return out


def load_pose_model(
    robot: str | Robot = "armar4", model: str | Path | NgramModel | None = None
) -> PoseModel:
    """The shipped vocabulary and translation model of ``robot``, with the default or a given n-gram model.

    A model whose vocabulary lacks some configuration pose raises ``ValueError`` naming them.
    """
    robot = robot if isinstance(robot, Robot) else Robot.load(robot)
    vocab = load_vocabulary(robot.name)
    if model is None:
        ngram = load_default_model(robot.name)
    elif isinstance(model, NgramModel):
        ngram = model
    else:
        ngram = read_arpa(model)
    names = list(vocab.names)
    if START_POSE not in names:
        raise ValueError(f"pose vocabulary of {robot.name} has no {START_POSE}")
    tables = ngram.to_tables(names)  # ValueError when the model does not know every pose
    return PoseModel(
        robot=robot,
        vocab=vocab,
        ngram=ngram,
        tables=tables,
        translation=load_translation_model(robot.name),
        successors_observed=_observed_successors(ngram, names),
        start_id=names.index(START_POSE),
    )
