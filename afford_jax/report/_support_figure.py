"""Figure: support affordances over the scene in green (the paper's Fig. 5, left pictures)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_support(
    support_points: np.ndarray,
    scene_points: np.ndarray | None = None,
    path: str | Path | None = None,
    expectation: np.ndarray | None = None,
    title: str = "support affordances",
    max_scene_points: int = 200_000,
    seed: int = 0,
):
    """Top view and 3D view: scene points in grey (if given), support points in green.

    ``expectation`` (N,) shades the green by E(Theta_Support). Writes a PNG to
    ``path`` when given; returns the matplotlib figure.
    """
    import matplotlib.pyplot as plt

    sp = np.asarray(support_points, dtype=np.float64).reshape(-1, 3)
    fig = plt.figure(figsize=(12, 5))
    ax_top = fig.add_subplot(1, 2, 1)
    ax_3d = fig.add_subplot(1, 2, 2, projection="3d")
    if scene_points is not None:
        sc = np.asarray(scene_points, dtype=np.float64).reshape(-1, 3)
        sc = sc[np.all(np.isfinite(sc), axis=1)]
        if len(sc) > max_scene_points:
            sc = sc[np.random.default_rng(seed).choice(len(sc), max_scene_points, replace=False)]
        ax_top.scatter(sc[:, 0], sc[:, 1], s=0.2, c="0.7", linewidths=0)
        ax_3d.scatter(sc[:, 0], sc[:, 1], sc[:, 2], s=0.2, c="0.7", linewidths=0)
    if expectation is not None and len(sp):
        e = np.clip(np.asarray(expectation, dtype=np.float64).reshape(-1), 0, 1)
        colors: np.ndarray | str = np.stack([0.1 * (1 - e), 0.35 + 0.5 * e, 0.1 * (1 - e)], axis=1)
    else:
        colors = "tab:green"
    order = np.argsort(sp[:, 2]) if len(sp) else slice(None)
    c_sorted = colors[order] if isinstance(colors, np.ndarray) else colors
    ax_top.scatter(sp[order, 0], sp[order, 1], s=0.5, c=c_sorted, linewidths=0)
    ax_3d.scatter(sp[:, 0], sp[:, 1], sp[:, 2], s=0.5, c=colors, linewidths=0)
    ax_top.set_aspect("equal")
    ax_top.set_xlabel("x [m]")
    ax_top.set_ylabel("y [m]")
    ax_top.set_title(f"{title}: top view ({len(sp)} points)")
    ax_3d.set_xlabel("x")
    ax_3d.set_ylabel("y")
    ax_3d.set_zlabel("z")
    ax_3d.set_title("3D")
    fig.tight_layout()
    if path is not None:
        fig.savefig(str(path), dpi=120)
    return fig
