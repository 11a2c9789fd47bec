"""The synthetic demonstrator: a straight walk in end-effector space, with hand supports.

SYNTHETIC DATA. The paper learns from 137 human motions of the KIT Whole-Body
Human Motion Database; those recordings are not shipped here. Instead this
module generates walks of a simple, human-like demonstrator and the rest of
the pipeline (segmentation, clustering, classification, n-gram and translation
models) runs on them exactly as it would on recorded motions. What it assumes:

- the walk runs along +x from the origin, heading fixed, on a flat floor (z = 0) or over
  a step or a flight of stairs (``Hallway.ground``): every foot lands with its whole sole on
  one level (a tread holds one foot, ``step over``, or both, ``step to``), a swing clears the
  tread edges it passes, and the pelvis rides its walking height above the ground the pose
  stands on (:func:`pose_ground`, the planner's rule: the highest ground under the feet);
- the demonstrator starts and stops in the robot's neutral stance (``LFRF_1``),
  lowers the pelvis to a walking height, and steps foot by foot: single support
  while one foot swings (minimum-jerk forward motion, sinusoidal lift), then a
  double-support phase; the pelvis advances with the feet and sways over the
  stance foot;
- hands hang and swing opposite to the legs; when a table or rail lies within
  the arm's reach (``BodyModel.reachable``, crouching down to ``CROUCH_MAX`` if
  need be) the demonstrator places the hand on it as a foot lands, keeps
  it there while it stays within reach (up to a few steps), lets go as a foot
  lifts and grasps again further on; with surfaces on both sides both hands
  do so, each on its own side;
- contact ground truth: a foot touches the floor while it is not swinging, a
  hand touches a surface between its touch-down and release times.

Targets are world positions of the robot profile's contact points; the joint
trajectories come from the robot's IK (``_kinematics.solve_limbs``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from afford_jax.posemodel._hallway import Hallway
from afford_jax.posemodel._support import EE_NAMES, mirror_masks, mirror_points
from afford_jax.terrain import SWING_REACH

LH, RH, LF, RF = (EE_NAMES.index(n) for n in ("LH", "RH", "LF", "RF"))
# Deepest crouch below the neutral root height (m): the robot's knees leave little room to
# lift a swinging foot below it (a 6 cm lift fits down to ~0.18 m, 3 cm to ~0.21 m).
CROUCH_MAX = 0.20
# The foot lift the legs allow at a crouch ``c`` below the neutral root height: LIFT_ROOM - c
# (9 cm at 0.14 m, 4 cm at the deepest crouch).
LIFT_ROOM = 0.23
# The sole around a foot's contact point (m, along the walking direction) and the room kept
# to a tread's edge when a foot lands; a swing keeps the sole this far above the ground.
FOOT_BACK = 0.115
FOOT_FRONT = 0.115
EDGE_ROOM = 0.03
SOLE_CLEARANCE = 0.02
# A level segment shorter than this is a tread (one stance on it, centred).
TREAD_MAX = 0.6
# Share of stair walks stepping over (one foot per tread, the human gait); the others step
# to (both feet on each tread). 1: with half of them stepping to, the paper's hallways took
# many more search iterations and lost hand contacts (docs/measurements.md, "Stair
# demonstrations").
STEP_OVER = 1.0
# Deepest crouch on stairs: the stance leg also reaches down a riser.
STAIR_CROUCH = (0.12, 0.19)


@dataclass(frozen=True)
class BodyModel:
    """What the demonstrator needs to know about the body it drives (taken from the robot)."""

    neutral_ee_rel: np.ndarray  # (4, 3) contact points of the neutral pose, heading-aligned frame
    neutral_root_height: float  # root link height above the floor in the neutral pose
    # reachable(hand_index, points_rel_root (N, 3)) -> (N,) bool, points relative to the root link.
    reachable: Callable[[int, np.ndarray], np.ndarray]
    # foot_reach(dx (N,)) -> (lo, hi) (N,): the root's least and greatest height above a foot
    # contact point ``dx`` ahead of it (walks over uneven ground need it).
    foot_reach: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None
    # The demonstrator's size against ARMAR-4's (the profile's ``demo_scale``): strides,
    # crouches, sway, soles and the hallways' heights, reaches and stairs are scaled by it
    # (1: as drawn); a swing's lift clears the floor and is not.
    scale: float = 1.0


@dataclass(frozen=True)
class DemoTargets:
    """One synthetic demonstration in end-effector space (world frame, heading +x)."""

    name: str
    t: np.ndarray  # frame times (s). Shape: (T,)
    root_pos: np.ndarray  # root link origin. Shape: (T, 3)
    ee: np.ndarray  # contact point targets, EE_NAMES order. Shape: (T, 4, 3)
    contact: np.ndarray  # ground-truth contact states. Shape: (T, 4)
    hallway: Hallway
    ground: np.ndarray | None = None  # height of the ground each frame's pose stands on. (T,)

    def mirrored(self, name: str) -> DemoTargets:
        """The left/right mirror image (y -> -y, left and right swapped)."""
        root = self.root_pos.copy()
        root[:, 1] *= -1.0
        return DemoTargets(
            name,
            self.t,
            root,
            mirror_points(self.ee),
            mirror_masks(self.contact),
            self.hallway.mirrored(),
            self.ground,
        )


def _minjerk(s: np.ndarray) -> np.ndarray:
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def pose_ground(hallway: Hallway, foot_x: np.ndarray, contact: np.ndarray) -> np.ndarray:
    """Height of the ground a pose stands on, per frame: the planner's placement rule.

    foot_x: (T, 2) the feet's contact points along the path; contact: (T, 2) which feet
    support. A supporting foot counts the ground under its contact point, a swing foot the
    highest ground within ``SWING_REACH`` of it (``afford_jax.planner``'s
    ``place_on_terrain``). Returns (T,).
    """
    under = hallway.ground_at(foot_x)
    near = hallway.ground_max_near(foot_x, SWING_REACH)
    return np.where(contact, under, near).max(axis=1)


def sole_clearance(d: DemoTargets, foot_z: np.ndarray, scale: float = 1.0) -> float:
    """Least height of a sole above the ground under it over a walk (m; < 0: into a tread).

    foot_z: (2,) the feet's contact points above their soles (the neutral stance's); scale:
    the demonstrator's (``BodyModel.scale``, the sole's length).
    """
    h = d.hallway
    back, front = FOOT_BACK * scale, FOOT_FRONT * scale
    least = np.inf
    for j, foot in enumerate((LF, RF)):
        x = d.ee[:, foot, 0] + 0.5 * (front - back)
        under = h.ground_max_near(x, 0.5 * (front + back))
        least = min(least, float((d.ee[:, foot, 2] - foot_z[j] - under).min()))
    return least


def _footholds(
    hallway: Hallway, stride: float, mode: str, x_end: float, scale: float = 1.0
) -> list[float]:
    """Landing positions along the path of the walk's steps (the feet alternate).

    On the flat a step lands one stride ahead of the stance foot. Over a change of level a
    landing keeps the whole sole on one level segment, ``EDGE_ROOM`` from its ends: a foot
    never skips a tread; on a tread it stands at the centre. ``"over"``: each foot goes to
    the next tread; ``"to"``: the trailing foot joins the leading one on its tread.
    """
    seg = hallway.segments()
    starts = seg[1:, 0]
    back, front = FOOT_BACK * scale, FOOT_FRONT * scale

    def index(x):
        return int(np.searchsorted(starts, x, side="right"))

    def place(i, cand):
        x0, x1, _ = seg[i]
        if x1 - x0 < TREAD_MAX:
            return 0.5 * (x0 + x1) + 0.5 * (back - front)
        lo, hi = x0 + back + EDGE_ROOM, x1 - front - EDGE_ROOM
        return float(np.clip(cand, lo, hi))

    out: list[float] = []
    swing_x, stance_x = 0.0, 0.0
    for _ in range(200):  # bounded: a hallway is at most a few metres
        i_s, i_w = index(stance_x), index(swing_x)
        short = seg[i_s, 1] - seg[i_s, 0] < TREAD_MAX
        cand = stance_x + stride
        if mode == "to" and i_w < i_s and short:
            x = stance_x  # join the leading foot on its tread
        elif short:
            x = place(min(i_s + 1, len(seg) - 1), cand)
        else:
            i_c = min(index(cand), i_s + 1)
            x = place(i_c, cand)
            if x < stance_x + 0.08 and i_c == i_s and i_s + 1 < len(seg):
                x = place(i_s + 1, cand)  # too near the edge ahead: onto the next level
        if x > x_end:
            break
        out.append(float(x))
        swing_x, stance_x = stance_x, x
    return out


def generate_walk(
    rng: np.random.Generator, hallway: Hallway, body: BodyModel, name: str, rate_hz: float = 30.0
) -> DemoTargets:
    """Generate one demonstration through ``hallway`` (see the module docstring)."""
    dt = 1.0 / rate_hz
    n0 = body.neutral_ee_rel
    h0 = body.neutral_root_height
    foot_z = n0[[LF, RF], 2]
    half_width = 0.5 * abs(n0[LF, 1] - n0[RF, 1])
    # Per-motion style: stride, timing, stance width, pelvis height, swing height.
    # Short, careful steps (a hallway walk, supports or not): a hand placed at one foot's
    # touch-down stays within reach through the other foot's step.
    sc = body.scale  # the demonstrator's size: strides, crouches and lifts scale with it
    stride = float(rng.uniform(0.18, 0.26)) * sc
    # Phase boundaries on the frame grid: a swing's first frame is clearly off the floor.
    t_single = dt * round(float(rng.uniform(0.45, 0.6)) / dt)
    t_double = dt * max(2, round(float(rng.uniform(0.12, 0.2)) / dt))
    width = half_width * float(rng.uniform(0.95, 1.15))
    walk_h = h0 - float(rng.uniform(0.06, 0.14)) * sc
    lift = float(rng.uniform(0.06, 0.10))  # clears the floor: not scaled
    sway = float(rng.uniform(0.01, 0.03)) * sc
    t_stand0, t_stand1, t_settle = (dt * round(float(rng.uniform(0.4, 0.7)) / dt) for _ in range(3))
    first = LF if rng.uniform() < 0.5 else RF
    if hallway.ground:
        # Stairs: a deeper crouch (the stance leg reaches down a riser), one gait per walk.
        walk_h = h0 - float(rng.uniform(*STAIR_CROUCH)) * sc
        mode = "over" if rng.uniform() < STEP_OVER else "to"
        landings = _footholds(hallway, stride, mode, hallway.length - 0.3, sc)
    else:
        # Footsteps: the swing foot goes one stride ahead of the stance foot.
        n_steps = max(2, int((hallway.length - 0.3) // stride))
        landings = [stride * (k + 1) for k in range(n_steps)]
    feet_x = {LF: 0.0, RF: 0.0}
    feet_y = {LF: n0[LF, 1], RF: n0[RF, 1]}
    steps = []  # (foot, t_start, x_from, x_to, y_from, y_to)
    t = t_stand0 + t_settle
    swing = first
    for k in range(len(landings) + 1):
        other = RF if swing == LF else LF
        if hallway.ground:
            x_to = landings[k] if k < len(landings) else feet_x[other]
        else:  # the same arithmetic as the landings above (kept bit for bit)
            x_to = feet_x[other] + (stride if k < len(landings) else 0.0)
        y_to = width if swing == LF else -width
        steps.append((swing, t, feet_x[swing], x_to, feet_y[swing], y_to))
        feet_x[swing], feet_y[swing] = x_to, y_to
        t += t_single + t_double
        swing = other
    t_walk_end = t
    t_total = t_walk_end + t_settle + t_stand1
    times = np.arange(int(np.ceil(t_total / dt)) + 1) * dt
    T = len(times)

    ee = np.zeros((T, 4, 3))
    contact = np.ones((T, 4), dtype=bool)
    contact[:, [LH, RH]] = False
    # Feet: piecewise, each step moves one foot; between steps both rest.
    ground_of = hallway.ground_at
    for foot in (LF, RF):
        ee[:, foot] = [0.0, n0[foot, 1], foot_z[foot - LF] + float(ground_of(0.0))]
    # Phase boundaries lie on the frame grid; a tolerance keeps rounding from labelling the
    # landing frame (foot down, at rest) or the lift-off frame as swinging.
    eps = 1e-6 * dt
    swings = []  # (foot, swing frames, lift profile, base height, lift) for the final heights
    for foot, t0, xa, xb, ya, yb in steps:
        after = times >= t0 + t_single - eps
        during = (times > t0 + eps) & ~after
        s = np.clip((times - t0) / t_single, 0.0, 1.0)
        m = _minjerk(s)
        ee[during, foot, 0] = xa + (xb - xa) * m[during]
        ee[during, foot, 1] = ya + (yb - ya) * m[during]
        ee[during, foot, 2] = foot_z[foot - LF] + lift * np.sin(np.pi * s[during])
        # Lift profile sqrt(sin(pi s)): the foot clears the floor from the first swing frame
        # even where a crouch leaves only a few centimetres of lift.
        prof = np.sqrt(np.sin(np.pi * s[during]))
        za, zb = float(ground_of(xa)), float(ground_of(xb))
        # Up a riser the foot rises early, down one it moves out first and lowers late.
        if zb > za:
            mz = _minjerk(np.clip(s[during] / 0.6, 0.0, 1.0))
        elif zb < za:
            mz = _minjerk(np.clip((s[during] - 0.4) / 0.6, 0.0, 1.0))
        else:
            mz = np.zeros(int(during.sum()))
        base = za + (zb - za) * mz
        step_lift = lift
        if hallway.ground:
            # Enough lift for the sole to clear every level under it along the swing.
            x = ee[during, foot, 0] + 0.5 * (FOOT_FRONT - FOOT_BACK) * sc
            under = hallway.ground_max_near(x, 0.5 * (FOOT_FRONT + FOOT_BACK) * sc)
            need = (under + SOLE_CLEARANCE - base) / np.maximum(prof, 0.2)
            step_lift = max(lift, float(need.max(initial=0.0)))
        swings.append((foot, during, prof, base, step_lift))
        ee[after, foot, :2] = [xb, yb]
        ee[after, foot, 2] = foot_z[foot - LF] + zb
        contact[during, foot] = False
    # The ground each frame's pose stands on, and the pelvis's path over it (a 0.4 s blend).
    ground = pose_ground(hallway, ee[:, [LF, RF], 0], contact[:, [LF, RF]])
    ground_s = _blend(ground, int(round(0.4 / dt))) if hallway.ground else ground

    # Pelvis: forward through the feet's midpoint at each double support; sway over the stance foot.
    knot_t = [0.0, t_stand0 + t_settle]
    knot_x = [0.0, 0.0]
    for _, t0, *_ in steps:
        mid = t0 + t_single + 0.5 * t_double
        knot_t.append(mid)
        knot_x.append(float(np.interp(mid, times, 0.5 * (ee[:, LF, 0] + ee[:, RF, 0]))))
    knot_t.append(t_total)
    knot_x.append(knot_x[-1])
    root = np.zeros((T, 3))
    root[:, 0] = np.interp(times, knot_t, knot_x)
    for foot, t0, *_ in steps:
        s = np.clip((times - t0) / t_single, 0.0, 1.0)
        stance_side = -1.0 if foot == LF else 1.0  # the other foot carries the body
        root[:, 1] += stance_side * sway * np.sin(np.pi * s)
    # Lower to the walking height after the first stance, raise again before the last one.
    down = np.clip((times - t_stand0) / t_settle, 0.0, 1.0)
    up = np.clip((times - t_walk_end) / t_settle, 0.0, 1.0)
    base_z = h0 + (walk_h - h0) * (_minjerk(down) - _minjerk(up))
    root[:, 2] = base_z

    # Hand supports: planned first, because the demonstrator crouches to reach a surface.
    # Grasps from the first steps to the last one (the closing step lets go).
    walk_window = (t_stand0 + t_settle + 0.2, t_walk_end)
    lands: dict[int, list[int]] = {f: [] for f in (LF, RF)}  # first contact after each swing
    lifts: dict[int, list[int]] = {f: [] for f in (LF, RF)}  # first swing frame, per foot
    for foot, t0, *_ in steps:
        k_lift = int(np.argmax((times > t0) & ~contact[:, foot]))
        k_land = k_lift + int(np.argmax(contact[k_lift:, foot]))
        lifts[foot].append(k_lift)
        lands[foot].append(k_land)
    # Gait coupling: each hand re-grasps while its own-side foot swings (the hands alternate);
    # some demonstrators move both hands together, with the first swing foot.
    together = rng.uniform() < 0.25
    coupled = (first, first) if together else (LF, RF)
    holds = []
    for i in range(2):
        holds += _plan_hand(
            rng,
            i,
            hallway,
            body,
            times,
            root,
            ground_s,
            walk_window,
            h0,
            lands[coupled[i]],
            lifts[coupled[i]],
        )
    # Crouch: the pelvis goes down before the first grasp of a surface and stays down while
    # the hand keeps using it (one level per surface, no bobbing between grasps).
    for ep in holds:
        t_a, t_b = times[ep["on"]] - 0.5, times[ep["off"]] + 0.6
        w = np.interp(times, [t_a - 0.4, t_a, t_b, t_b + 0.4], [0.0, 1.0, 1.0, 0.0])
        root[:, 2] = np.minimum(root[:, 2], base_z + w * (ep["h"] - base_z))
    # A crouched leg lifts its foot less (keeps the swing within the robot's knee range, so
    # the robot's foot really leaves the floor and comes down at the landing frame).
    room = np.maximum(LIFT_ROOM - (h0 - root[:, 2]), 0.0)
    for foot, during, prof, base, step_lift in swings:
        if hallway.ground:
            ee[during, foot, 2] = foot_z[foot - LF] + base + step_lift * prof
        else:
            ee[during, foot, 2] = foot_z[foot - LF] + np.minimum(lift, room[during]) * prof
    root[:, 2] += ground_s  # from here on the pelvis in the world
    if hallway.ground:
        _fit_pelvis(body, root, ee, contact)
    kept = []
    for ep in holds:
        # The other hand's crouch may move this one out of reach: skip that grasp.
        idx = np.arange(ep["on"], ep["off"] + 1)
        if body.reachable(ep["i"], ep["target"][None] - root[idx]).all():
            kept.append(ep)

    # Hands at rest: hanging, slightly bent, swinging against the legs.
    settle = (_minjerk(down) - _minjerk(up))[:, None]
    bend = (root[:, 2] - h0)[:, None] * np.array([0.0, 0.0, 1.0]) + np.array(
        [0.0, 0.0, 0.04]
    ) * settle
    rest = np.zeros((T, 2, 3))
    for i, (hand, foot, other) in enumerate(((LH, LF, RF), (RH, RF, LF))):
        swing_x = np.clip(0.25 * (ee[:, other, 0] - ee[:, foot, 0]), -0.07, 0.07)
        rest[:, i] = root * [1.0, 1.0, 0.0] + n0[hand] + bend
        rest[:, i, 0] += swing_x
    ee[:, LH], ee[:, RH] = rest[:, 0], rest[:, 1]
    for i in range(2):
        _write_hand([ep for ep in kept if ep["i"] == i], times, rest[:, i], ee, contact)
    return DemoTargets(name, times, root, ee, contact, hallway, ground)


# Kept inside the legs' reach (m): the root's height above a foot contact point.
REACH_MARGIN = 0.01


def _fit_pelvis(body: BodyModel, root: np.ndarray, ee: np.ndarray, contact: np.ndarray) -> None:
    """Keep the pelvis where both legs reach their feet (writes ``root`` and swing feet).

    The pelvis goes as near its walking height above the ground as the legs allow
    (``BodyModel.foot_reach``: a stance leg on the tread below reaches only so far down, a
    swing leg lifts its foot only so far up); where no height serves both, the stance feet
    win and the swing foot lifts less.
    """
    if body.foot_reach is None:
        raise ValueError("walks over uneven ground need BodyModel.foot_reach")
    feet = ee[:, [LF, RF]]
    lo, hi = body.foot_reach(feet[..., 0] - root[:, None, 0])  # (T, 2)
    z_lo = (feet[..., 2] + lo).max(axis=1) + REACH_MARGIN
    z_hi = (feet[..., 2] + hi).min(axis=1) - REACH_MARGIN
    stance = contact[:, [LF, RF]]
    z_hi_stance = np.where(stance, feet[..., 2] + hi, np.inf).min(axis=1) - REACH_MARGIN
    z = np.where(z_lo <= z_hi, np.clip(root[:, 2], z_lo, z_hi), np.minimum(root[:, 2], z_hi_stance))
    root[:, 2] = z
    for j, foot in enumerate((LF, RF)):
        swing = ~stance[:, j]
        ee[swing, foot, 2] = np.minimum(ee[swing, foot, 2], z[swing] - lo[swing, j] - REACH_MARGIN)


def _blend(x: np.ndarray, width: int) -> np.ndarray:
    """Moving average of ``x`` over ``width`` frames (edges held): a smooth change of level."""
    if width < 2:
        return x.copy()
    pad = np.pad(x, (width // 2, width - 1 - width // 2), mode="edge")
    return np.convolve(pad, np.full(width, 1.0 / width), mode="valid")


def _plan_hand(rng, i, hallway, body, times, root, ground, window, h0, lands, lifts) -> list[dict]:
    """Grasps of hand ``i`` (0 = LH, 1 = RH): one per stride of its coupled foot.

    The hand touches down on a surface beside it as the coupled foot lands, keeps it through
    the double support, the other foot's step and the next double support, and lets go as
    the coupled foot lifts off; it moves forward while that foot swings and grasps again as
    it lands. ``lands`` / ``lifts`` are the coupled foot's landing / first swing frames. A
    grasp needs a spot on a surface of the hand's side that stays within reach for the whole
    hold (at the crouch the surface asks for); the demonstrator uses every one.
    """
    side = 1 if i == 0 else -1
    crouch_max = CROUCH_MAX * body.scale
    surfaces = [s for s in hallway.surfaces if s.side == side]
    out: list[dict] = []
    if not surfaces:
        return out
    # Per surface: where across it the hand goes, and the crouch that brings it level; when
    # the hand does not reach it there, the demonstrator reaches further onto a table or
    # crouches deeper (in 3 cm steps, to CROUCH_MAX) and keeps the first level that works
    # for that surface (no bobbing).
    style = {}
    for s in surfaces:
        if s.kind == "table":
            # Near the edge by preference, further onto the table where that is out of reach.
            d = float(rng.uniform(0.02, 0.06))
            ys = [side * (s.near_edge + dd) for dd in (d, d + 0.06, d + 0.12)]
        else:
            ys = [0.5 * (s.y0 + s.y1)]
        # Crouch heights count from the ground by the surface (its highest level).
        z_g = float(hallway.ground_max_near(0.5 * (s.x0 + s.x1), 0.5 * (s.x1 - s.x0)))
        h = float(np.clip(s.z - z_g + rng.uniform(-0.1, -0.04), h0 - crouch_max, h0 - 0.04))
        deeper = np.arange(h - 0.03, h0 - crouch_max - 1e-9, -0.03).tolist()
        style[s] = [(y, hh) for hh in [h, *deeper, h0 - crouch_max] for y in ys]
    bias = float(rng.uniform(-0.03, 0.03))  # how far ahead within the reachable span
    lifts = np.asarray(lifts)
    for k_on in lands:
        if times[k_on] < window[0]:
            continue
        later = lifts[lifts > k_on]
        if not len(later) or times[later[0] - 1] > window[1]:
            break
        k_off = int(later[0]) - 1
        idx = np.arange(k_on, k_off + 1)
        best = None
        for s in surfaces:
            x = root[k_on, 0] + np.arange(-0.3, 0.7, 0.02)
            x = x[(x >= s.x0 + 0.05) & (x <= s.x1 - 0.05)]
            if len(x) == 0:
                continue
            for j, (y, h) in enumerate(style[s]):  # noqa: B007 (j is kept below)
                rel = np.empty((len(x), len(idx), 3))
                rel[..., 0] = x[:, None] - root[idx, 0]
                rel[..., 1] = y - root[idx, 1]
                rel[..., 2] = s.z - (ground[idx] + min(h, float(root[idx, 2].min())))
                ok = body.reachable(i, rel.reshape(-1, 3)).reshape(len(x), len(idx)).all(axis=1)
                if ok.any():
                    break
            else:
                continue
            good = x[ok]
            # The middle of the span that stays within reach (nudged by the style bias).
            xc = float(np.clip(0.5 * (good.min() + good.max()) + bias, good.min(), good.max()))
            xc = float(good[np.argmin(np.abs(good - xc))])
            if best is None or len(good) > best[2]:
                best = (np.array([xc, y, s.z]), h, len(good), s, j)
        if best is None:
            continue
        s_best, j = best[3], best[4]
        style[s_best] = style[s_best][j:]  # this crouch level from now on
        out.append({"i": i, "on": int(k_on), "off": k_off, "target": best[0], "h": best[1]})
    return out


def _write_hand(eps, times, rest, ee, contact) -> None:
    """Reach, hold, move on and release of one hand's grasps (writes ``ee``, ``contact``).

    Between two grasps close in time the hand moves straight from one spot to the next
    (constant speed, a small lift); before the first and after the last of a series it
    reaches from and returns to its resting place. Touch-down is not at rest.
    """
    if not eps:
        return
    hand = LH if eps[0]["i"] == 0 else RH
    dt = times[1] - times[0]
    eps = sorted(eps, key=lambda e: e["on"])

    def move(k_a, k_b, a, b):
        # Frames strictly between k_a and k_b; a, b: (3,) or per-frame (T, 3) endpoints.
        mask = np.zeros(len(times), dtype=bool)
        mask[k_a + 1 : k_b] = True
        if not mask.any():
            return
        s = (times[mask] - times[k_a]) / (times[k_b] - times[k_a])
        a_m = a[mask] if np.ndim(a) == 2 else a
        b_m = b[mask] if np.ndim(b) == 2 else b
        path = (1.0 - s[:, None]) * a_m + s[:, None] * b_m
        path[:, 2] += 0.05 * np.sin(np.pi * s)
        ee[mask, hand] = path

    reach = int(round(0.2 / dt))
    for j, ep in enumerate(eps):
        held = np.arange(ep["on"], ep["off"] + 1)
        ee[held, hand] = ep["target"]
        contact[held, hand] = True
        prev = eps[j - 1] if j else None
        if prev is not None and times[ep["on"]] - times[prev["off"]] <= 1.0:
            move(prev["off"], ep["on"], prev["target"], ep["target"])
        else:
            if prev is not None:
                move(prev["off"], prev["off"] + reach, prev["target"], rest)
            move(max(ep["on"] - reach, 0), ep["on"], rest, ep["target"])
    last = eps[-1]
    move(last["off"], min(last["off"] + reach, len(times) - 1), last["target"], rest)
