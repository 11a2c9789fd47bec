"""``afford-jax show``: a plan as a figure like the paper's Fig. 5.

Selected poses of the robot along the path (links as lines from each link to its
parent), contact end effectors in red, support affordances in green, the scene
cloud in grey; a PNG (matplotlib, top and side views) or an interactive 3D view
(plotly) for notebooks.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from afford_jax.planner._plan import load_plan
from afford_jax.robot import Robot


def _skeletons(data: dict, every: int) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Per selected pose: line segments (S, 2, 3) of the robot, and its contact points (C, 3)."""
    robot = Robot.load(data["robot"]["name"])
    parent = np.asarray(robot.arrays.parent)
    poses = data["poses"]
    keep = sorted(set(range(0, len(poses), max(1, every))) | {len(poses) - 1}) if poses else []
    segs, contacts = [], []
    for i in keep:
        p = poses[i]
        fk = robot.fk(np.asarray([p["joints"]]), np.asarray([p["root"]]))[0][:, :3, 3]
        # Skip the URDF base link: it is a frame on the floor, not a body part.
        child = np.flatnonzero((parent >= 0) & (parent[np.maximum(parent, 0)] >= 0))
        segs.append(np.stack([fk[parent[child]], fk[child]], axis=1))
        contacts.append(np.asarray([c["position"] for c in p["contacts"].values()]).reshape(-1, 3))
    return segs, contacts


def _scene(data: dict, seed: int):
    """Scene cloud and support points of the plan's scene (a scenario name or a cloud file)."""
    from afford_jax.planner import perceive
    from afford_jax.report._scene_source import scene_points

    pts, seed = scene_points(data, seed)  # the plan's recorded scene source, when it has one
    env = perceive(pts, name=str(data["scene"]), lam=float(data["params"]["lam"]), seed=seed)
    return pts, np.concatenate([env.hand.points, env.foot.points[::4]])


def plot_plan(
    plan: str | Path | dict,
    path: str | Path | None = None,
    every: int = 3,
    seed: int = 0,
    max_cloud: int = 60_000,
):
    """The plan as a matplotlib figure (top view and side view); saved as PNG when ``path`` is given."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = plan if isinstance(plan, dict) else load_plan(plan)
    segs, contacts = _skeletons(data, every)
    cloud, support = _scene(data, seed)
    rng = np.random.default_rng(seed)
    if len(cloud) > max_cloud:
        cloud = cloud[rng.choice(len(cloud), max_cloud, replace=False)]
    fig, axes = plt.subplots(2, 1, figsize=(12, 7), gridspec_kw={"height_ratios": [1, 1]})
    for ax, (a, b), name in zip(axes, ((0, 1), (0, 2)), ("top view", "side view"), strict=True):
        ax.scatter(cloud[:, a], cloud[:, b], s=0.2, c="0.75", linewidths=0)
        ax.scatter(support[:, a], support[:, b], s=0.5, c="tab:green", linewidths=0)
        for s in segs:
            ax.plot(s[:, :, a].T, s[:, :, b].T, c="tab:blue", lw=0.8)
        for c in contacts:
            ax.scatter(c[:, a], c[:, b], s=14, c="tab:red", zorder=3)
        ax.set_aspect("equal")
        ax.set_title(
            f"{data['scene']}: {name}, {len(data['poses'])} poses ({'found' if data['found'] else 'not found'})"
        )
        ax.set_xlabel("xyz"[a] + " [m]")
        ax.set_ylabel("xyz"[b] + " [m]")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
        plt.close(fig)
    return fig


def interactive_plan(
    plan: str | Path | dict, every: int = 3, seed: int = 0, max_cloud: int = 40_000
):
    """The plan as an interactive plotly 3D figure (for notebooks)."""
    import plotly.graph_objects as go

    data = plan if isinstance(plan, dict) else load_plan(plan)
    segs, contacts = _skeletons(data, every)
    cloud, support = _scene(data, seed)
    cloud = cloud[:: max(1, len(cloud) // max_cloud)]
    fig = go.Figure()
    fig.add_scatter3d(
        x=cloud[:, 0],
        y=cloud[:, 1],
        z=cloud[:, 2],
        mode="markers",
        marker={"size": 1, "color": "lightgrey"},
        name="scene",
    )
    fig.add_scatter3d(
        x=support[:, 0],
        y=support[:, 1],
        z=support[:, 2],
        mode="markers",
        marker={"size": 1, "color": "green"},
        name="support",
    )
    for k, s in enumerate(segs):
        xs = np.full((len(s), 3, 3), np.nan)
        xs[:, :2] = s
        flat = xs.reshape(-1, 3)
        fig.add_scatter3d(
            x=flat[:, 0],
            y=flat[:, 1],
            z=flat[:, 2],
            mode="lines",
            line={"color": "royalblue"},
            name=f"pose {k}",
            showlegend=False,
        )
    c = np.concatenate(contacts) if contacts else np.zeros((0, 3))
    fig.add_scatter3d(
        x=c[:, 0],
        y=c[:, 1],
        z=c[:, 2],
        mode="markers",
        marker={"size": 4, "color": "red"},
        name="contacts",
    )
    fig.update_layout(scene={"aspectmode": "data"})
    return fig
