"""The synthetic demonstrator: a straight walk in end-effector space, with hand supports.

SYNTHETIC DATA. The paper learns from 137 human motions of the KIT Whole-Body
Human Motion Database; those recordings are not shipped here. Instead this
module generates walks of a simple, human-like demonstrator and the rest of
the pipeline (segmentation, clustering, classification, n-gram and translation
models) runs on them exactly as it would on recorded motions. What it assumes:

- the walk runs along +x from the origin on a flat floor (z = 0), heading fixed;
- the demonstrator starts and stops in the robot's neutral stance (``LFRF_1``),
  lowers the pelvis to a walking height, and steps foot by foot: single support
  while one foot swings (minimum-jerk forward motion, sinusoidal lift), then a
  double-support phase; the pelvis advances with the feet and sways over the
  stance foot;
- hands hang and swing opposite to the legs; when a table or rail lies within
  the arm's reach (``BodyModel.reachable``) the demonstrator almost always
  (probability 0.85-1 per motion) places the hand on it as a foot lands, keeps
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

LH, RH, LF, RF = (EE_NAMES.index(n) for n in ("LH", "RH", "LF", "RF"))


@dataclass(frozen=True)
class BodyModel:
    """What the demonstrator needs to know about the body it drives (taken from the robot)."""

    neutral_ee_rel: np.ndarray  # (4, 3) contact points of the neutral pose, heading-aligned frame
    neutral_root_height: float  # root link height above the floor in the neutral pose
    # reachable(hand_index, points_rel_root (N, 3)) -> (N,) bool, points relative to the root link.
    reachable: Callable[[int, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class DemoTargets:
    """One synthetic demonstration in end-effector space (world frame, heading +x)."""

    name: str
    t: np.ndarray  # frame times (s). Shape: (T,)
    root_pos: np.ndarray  # root link origin. Shape: (T, 3)
    ee: np.ndarray  # contact point targets, EE_NAMES order. Shape: (T, 4, 3)
    contact: np.ndarray  # ground-truth contact states. Shape: (T, 4)
    hallway: Hallway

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
        )


def _minjerk(s: np.ndarray) -> np.ndarray:
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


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
    stride = float(rng.uniform(0.25, 0.45))
    # Phase boundaries on the frame grid: a swing's first frame is clearly off the floor.
    t_single = dt * round(float(rng.uniform(0.45, 0.6)) / dt)
    t_double = dt * max(2, round(float(rng.uniform(0.12, 0.2)) / dt))
    width = half_width * float(rng.uniform(0.95, 1.15))
    walk_h = h0 - float(rng.uniform(0.06, 0.16))
    lift = float(rng.uniform(0.06, 0.11))
    sway = float(rng.uniform(0.01, 0.03))
    t_stand0, t_stand1, t_settle = (dt * round(float(rng.uniform(0.4, 0.7)) / dt) for _ in range(3))
    first = LF if rng.uniform() < 0.5 else RF

    # Footsteps: the swing foot goes one stride ahead of the stance foot; the last closes up.
    n_steps = max(2, int((hallway.length - 0.3) // stride))
    feet_x = {LF: 0.0, RF: 0.0}
    feet_y = {LF: n0[LF, 1], RF: n0[RF, 1]}
    steps = []  # (foot, t_start, x_from, x_to, y_from, y_to)
    t = t_stand0 + t_settle
    swing = first
    for k in range(n_steps + 1):
        other = RF if swing == LF else LF
        x_to = feet_x[other] + (stride if k < n_steps else 0.0)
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
    for foot in (LF, RF):
        ee[:, foot] = [0.0, n0[foot, 1], foot_z[foot - LF]]
    for foot, t0, xa, xb, ya, yb in steps:
        after = times >= t0 + t_single
        during = (times > t0) & ~after
        s = np.clip((times - t0) / t_single, 0.0, 1.0)
        m = _minjerk(s)
        ee[during, foot, 0] = xa + (xb - xa) * m[during]
        ee[during, foot, 1] = ya + (yb - ya) * m[during]
        ee[during, foot, 2] = foot_z[foot - LF] + lift * np.sin(np.pi * s[during])
        ee[after, foot, :2] = [xb, yb]
        contact[during, foot] = False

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
    walk_window = (t_stand0 + t_settle + 0.2, t_walk_end - 0.3)
    p_use = float(rng.uniform(0.85, 1.0))
    feet = contact[:, [LF, RF]]
    # Hands touch down and let go together with a foot (no extra support phase in between):
    # first frames of a foot contact or a swing, and last frames before one.
    lands = np.flatnonzero((feet[1:] & ~feet[:-1]).any(axis=1)) + 1
    lifts = np.flatnonzero((feet[:-1] & ~feet[1:]).any(axis=1))
    ons, offs = np.union1d(lands, lifts + 1), np.union1d(lifts, lands - 1)
    episodes = []
    for i in range(2):
        episodes += _plan_hand(
            rng, i, hallway, body, times, root, walk_window, p_use, h0, ons, offs
        )
    for ep in episodes:
        w = np.interp(
            times,
            [
                times[ep["on"]] - ep["reach"],
                times[ep["on"]],
                times[ep["off"]],
                times[ep["off"]] + ep["back"],
            ],
            [0.0, 1.0, 1.0, 0.0],
        )
        root[:, 2] = np.minimum(root[:, 2], base_z + w * (ep["h"] - base_z))
    kept = []
    for ep in episodes:
        # The other hand's crouch may move this one out of reach: let go at an earlier lift-off.
        idx = np.arange(ep["on"], ep["off"] + 1)
        ok = body.reachable(ep["i"], ep["target"][None] - root[idx])
        if not ok.all():
            last = ep["on"] + int(np.argmin(ok)) - 2
            earlier = offs[offs <= last]
            ep["off"] = int(earlier[-1]) if len(earlier) else ep["on"]
        if ep["off"] - ep["on"] >= int(0.3 / dt):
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
    for ep in kept:
        _write_hand(ep, times, rest[:, ep["i"]], ee, contact)
    return DemoTargets(name, times, root, ee, contact, hallway)


def _plan_hand(rng, i, hallway, body, times, root, window, p_use, h0, ons, offs) -> list[dict]:
    """Hand-support episodes of hand ``i`` (0 = LH, 1 = RH) with their crouch heights.

    As soon as the hand is free and a surface beside it is within reach, the hand goes
    down (with probability ``p_use``), as far ahead as it reaches; it stays while the
    surface stays within reach (up to a few steps), lets go and grasps again further on.
    Touch-down and release snap to a foot event close by (``ons`` / ``offs``: frames where
    a hand can touch down / let go together with a foot), as a walker times them.
    """
    side = 1 if i == 0 else -1
    surfaces = [s for s in hallway.surfaces if s.side == side]
    dt = times[1] - times[0]
    out: list[dict] = []
    free_from = window[0]  # the hand is back at rest (or idle) from this time on
    ahead = np.arange(0.6, 0.0, -0.02)  # candidate forward offsets of the hand (m)
    while surfaces:
        reach = float(rng.uniform(0.12, 0.25))
        k_on = int(np.searchsorted(times, free_from + reach))
        # Touch down with a foot event when one comes soon.
        soon = ons[(ons >= k_on) & (ons <= k_on + int(0.2 / dt))]
        if len(soon):
            k_on = int(soon[0])
        t_on = times[min(k_on, len(times) - 1)]
        if t_on + 0.5 > window[1]:
            break
        if rng.uniform() > p_use:
            free_from = t_on
            continue
        hold = float(rng.uniform(1.5, 4.0))
        idx = np.flatnonzero((times >= t_on) & (times <= min(t_on + hold, window[1])))
        best = None
        for _ in range(4):  # a few tries at a reachable spot on a surface beside the hand
            surf = surfaces[int(rng.integers(len(surfaces)))]
            if surf.kind == "table":
                y = side * (surf.near_edge + float(rng.uniform(0.02, 0.08)))
            else:
                y = 0.5 * (surf.y0 + surf.y1)
            # Crouch so that the surface is about level with the root (within the leg's comfort).
            h = float(np.clip(surf.z + rng.uniform(-0.02, 0.04), h0 - 0.2, h0 - 0.04))
            # Where on the surface the hand stays within reach longest as the body walks on.
            x = root[k_on, 0] + ahead - float(rng.uniform(0.0, 0.04))
            x = x[(x >= surf.x0 + 0.05) & (x <= surf.x1 - 0.05)]
            if len(x) == 0:
                continue
            rel = np.stack(
                [x[:, None] - root[idx, 0], np.broadcast_to(y - root[idx, 1], (len(x), len(idx)))],
                axis=-1,
            )
            rel = np.concatenate([rel, np.full((*rel.shape[:2], 1), surf.z - h)], axis=-1)
            ok = body.reachable(i, rel.reshape(-1, 3)).reshape(rel.shape[:2])
            run = np.where(ok.all(axis=1), len(idx), np.argmin(ok, axis=1))
            j = int(np.argmax(run))
            if run[j] > 0 and (best is None or run[j] > best[2]):
                best = (np.array([x[j], y, surf.z]), h, int(run[j]))
        if best is None:
            free_from += 0.1
            continue
        target, h, run = best
        # Let go while still within reach (a few frames' margin), with a foot event when one
        # came shortly before.
        last = int(idx[0] + run - 2)
        recent = offs[(offs <= last) & (offs >= last - int(0.2 / dt))]
        k_off = int(recent[-1]) if len(recent) else last
        if k_off - k_on < int(0.3 / dt):
            free_from += 0.1
            continue
        ep = {"i": i, "on": int(k_on), "off": k_off, "target": target, "h": h}
        ep["reach"] = reach
        ep["back"] = float(rng.uniform(0.12, 0.25))
        out.append(ep)
        free_from = times[ep["off"]] + ep["back"]
    return out


def _write_hand(ep, times, rest, ee, contact) -> None:
    """Reach, hold and release of one episode (writes ``ee`` and ``contact`` in place).

    The approach runs at constant speed with a small lift, so touch-down is not at rest.
    """
    hand = LH if ep["i"] == 0 else RH
    t_on, t_off, target = times[ep["on"]], times[ep["off"]], ep["target"]
    s_in = np.clip((times - (t_on - ep["reach"])) / ep["reach"], 0.0, 1.0)
    s_out = np.clip((times - t_off) / ep["back"], 0.0, 1.0)
    app = (times > t_on - ep["reach"]) & (times < t_on)
    ret = (times > t_off) & (times < t_off + ep["back"])
    for mask, s, a, b in ((app, s_in, rest, target), (ret, s_out, target, rest)):
        a_m = a[mask] if a.ndim == 2 else a
        b_m = b[mask] if b.ndim == 2 else b
        path = (1.0 - s[mask, None]) * a_m + s[mask, None] * b_m
        path[:, 2] += 0.05 * np.sin(np.pi * s[mask])
        ee[mask, hand] = path
    held = np.arange(ep["on"], ep["off"] + 1)
    ee[held, hand] = target
    contact[held, hand] = True
