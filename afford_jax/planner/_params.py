"""Planner parameters: what a sweep varies (traced) and what shapes kernels (static)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from afford_jax.planner._kernel import KernelParams


@dataclass(frozen=True)
class PlannerParams:
    """Parameters of Algorithms 1-3.

    Traced in the expansion kernel (a sweep over them does not recompile):
    ``max_cand_dist``, ``ik_tol``, ``ik_damping``, ``ik_pace``, ``collision_margin`` (its sign
    is static: a negative margin compiles the kernel without the collision test), ``max_turn_deg``.
    Host-side only: ``prune_thresh``, ``prune_period``, ``threads``, ``stall_iterations``, caps,
    ``corner_radius`` (the path's geometry).
    Static (shape the kernel): ``frontier``, ``lookahead``, ``max_candidates``, ``ik_iters``.
    Perception: ``lam``, ``field_cell``, ``max_rise``, ``max_incline_deg``, ``robot`` (its
    effectors' footprints and working heights; it also picks the pose model).
    """

    prune_thresh: float = 0.3
    """Paths whose travelled distance lags the best path's by more than this are dropped, metres."""
    prune_period: int = 10
    """Prune every this many iterations (Algorithm 1, line 7)."""
    max_cand_dist: float = 0.25
    """Radius of the support-affordance search around each contact end effector, metres."""
    lam: float = 0.5
    """Threshold on E(Theta_Support) for a sample to enter the support point cloud (Eq. 6)."""
    max_candidates: int = 8
    """Support candidates ranked and tried by IK per contact end effector (static)."""
    frontier: int = 1
    """Paths expanded per kernel call: 1 is exact mode (Algorithm 1 as written), > 1 a beam."""
    lookahead: int = 4
    """Exact mode: paths validated per kernel call, the popped one and the next best in the
    heap, whose expansions wait until they are popped (same search and plan; static)."""
    ik_tol: float = 1e-3
    """IK success: contact point within this distance of the support point, metres."""
    ik_damping: float = 0.02
    """Damping of the damped-least-squares IK step."""
    ik_iters: int = 24
    """IK iteration budget per candidate (static)."""
    ik_pace: float = 8.0
    """IK gives up on a candidate when even this many times its last step's progress over the
    steps left could not reach ik_tol: from the start if a limb joint is at a limit, after 8
    steps in any case (0: never; see afford_jax.robot.solve_limb_chains). The sequential
    reference uses the same rule."""
    threads: int = 0
    """Frontier mode: the paths of a frontier are split into up to this many kernel calls that
    run at once, one per thread, at least 8 paths each (0: one per CPU core; 1: one call). The
    plan does not depend on it; a sweep that plans cells side by side sets it to 1."""
    collision_margin: float = 0.02
    """Every validated pose keeps its body this far from the scene, metres (see
    afford_jax.collision); negative: no collision test."""
    field_cell: float = 0.03
    """Cell of the scene's distance field, metres (perception)."""
    max_rise: float = 0.2
    """Highest step up or down between walkable surfaces, metres (perception: afford_jax.terrain)."""
    max_incline_deg: float = 12.0
    """Steepest walkable slope, degrees (perception: afford_jax.terrain)."""
    corner_radius: float = 0.75
    """Radius of the arcs that round a path's corners at its waypoints, metres
    (afford_jax.path; shorter where the legs beside a corner are short)."""
    max_turn_deg: float = 30.0
    """Largest change of heading from one pose to the next along a turning path, degrees."""
    stall_iterations: int = 3000
    """The search ends as blocked when this many iterations pass without a pose farther
    along the path than the farthest so far."""
    successors: str = "observed"
    """Successor poses of a path: "observed" (bigrams seen in training) or "all" poses."""
    max_iterations: int = 20_000
    """Cap on Algorithm 1 iterations; the search ends with found=false past it."""
    max_heap: int = 200_000
    """Cap on the number of active paths."""
    max_time_s: float = 120.0
    """Wall-time cap of one search, seconds."""
    robot: str = "armar4"
    """The robot that plans: a shipped profile name (armar4, talos, g1) or a profile YAML; its
    pose model (``afford-jax poses --robot NAME``) and its palm and sole (perception)."""

    def __post_init__(self) -> None:
        checks = {
            "prune_thresh": self.prune_thresh >= 0 and math.isfinite(self.prune_thresh),
            "prune_period": isinstance(self.prune_period, int) and self.prune_period >= 1,
            "max_cand_dist": self.max_cand_dist > 0 and math.isfinite(self.max_cand_dist),
            "lam": 0.0 <= self.lam < 1.0,
            "max_candidates": isinstance(self.max_candidates, int) and self.max_candidates >= 1,
            "frontier": isinstance(self.frontier, int) and self.frontier >= 1,
            "lookahead": isinstance(self.lookahead, int) and self.lookahead >= 1,
            "ik_tol": self.ik_tol > 0,
            "ik_damping": self.ik_damping > 0,
            "ik_iters": isinstance(self.ik_iters, int) and self.ik_iters >= 1,
            "ik_pace": self.ik_pace >= 0 and math.isfinite(self.ik_pace),
            "threads": isinstance(self.threads, int) and self.threads >= 0,
            "collision_margin": math.isfinite(self.collision_margin),
            "field_cell": 0.005 <= self.field_cell <= 0.2,
            "max_rise": 0.0 <= self.max_rise <= 0.5,
            "max_incline_deg": 0.0 <= self.max_incline_deg <= 30.0,
            "corner_radius": 0.0 <= self.corner_radius <= 10.0,
            "max_turn_deg": 0.0 < self.max_turn_deg <= 90.0,
            "stall_iterations": isinstance(self.stall_iterations, int)
            and self.stall_iterations >= 1,
            "successors": self.successors in ("observed", "all"),
            "max_iterations": self.max_iterations >= 1,
            "max_heap": self.max_heap >= 1,
            "max_time_s": self.max_time_s > 0,
            "robot": isinstance(self.robot, str) and bool(self.robot),
        }
        bad = [name for name, ok in checks.items() if not ok]
        if bad:
            values = ", ".join(f"{n}={getattr(self, n)!r}" for n in bad)
            raise ValueError(f"invalid planner parameter(s): {values}")

    def replace(self, **changes) -> PlannerParams:
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ValueError(f"unknown planner parameter(s) {sorted(unknown)}")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def kernel_params(self) -> KernelParams:
        """The parameters the expansion kernel traces, as float32 scalars (a negative
        ``collision_margin`` turns the test off statically and traces 0)."""
        import jax.numpy as jnp

        from afford_jax.planner._kernel import KernelParams

        return KernelParams(
            max_cand_dist=jnp.float32(self.max_cand_dist),
            ik_tol=jnp.float32(self.ik_tol),
            ik_damping=jnp.float32(self.ik_damping),
            ik_pace=jnp.float32(self.ik_pace),
            margin=jnp.float32(max(self.collision_margin, 0.0)),
            max_turn=jnp.float32(math.radians(self.max_turn_deg)),
        )

    @property
    def index_cell_size(self) -> float:
        """Cell size of the support index a scene is perceived with, metres: the index answers
        radii up to its cell size, and 0.25 m covers the default ``max_cand_dist``."""
        return max(0.25, float(self.max_cand_dist))
