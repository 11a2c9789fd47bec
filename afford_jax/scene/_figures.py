"""Figures: the scene cloud (paper Fig. 3) and its primitives with the path (Fig. 4).

Static figures are matplotlib PNGs (Agg, no display needed); the interactive view
is a plotly figure that renders inline in a notebook (``fig.show()``) or as a
self-contained HTML file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from afford_jax.scene._primitive import Primitive


def _subsample(points: np.ndarray, max_points: int, seed: int) -> np.ndarray:
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {pts.shape}")
    if pts.shape[0] > max_points:
        pts = pts[np.random.default_rng(seed).choice(pts.shape[0], max_points, replace=False)]
    return pts


def _path_xyz(start, heading_deg: float, distance: float, z: float) -> np.ndarray:
    h = np.radians(heading_deg)
    s = np.array([start[0], start[1], z])
    return np.stack([s, s + distance * np.array([np.cos(h), np.sin(h), 0.0])])


def _set_equal(ax, pts: np.ndarray) -> None:
    lo, hi = pts.min(0), pts.max(0)
    ax.set_box_aspect(tuple(np.maximum(hi - lo, 1e-3)))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])


def plot_cloud(
    points,
    path: str | Path | None = None,
    *,
    max_points: int = 60_000,
    seed: int = 0,
    title: str = "",
):
    """3-D scatter of a cloud coloured by height; saved as PNG when ``path`` is given. Returns the figure."""
    import matplotlib.pyplot as plt

    pts = _subsample(points, max_points, seed)
    fig = plt.figure(figsize=(10, 5))
    ax = fig.add_subplot(projection="3d")
    ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], c=pts[:, 2], s=0.3, cmap="viridis", linewidths=0)
    _set_equal(ax, pts)
    ax.view_init(elev=35, azim=-120)
    ax.locator_params(axis="z", nbins=3)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(title or f"registered cloud ({np.asarray(points).shape[0]:,} points)")
    if path is not None:
        fig.savefig(path, dpi=120, bbox_inches="tight")
    return fig


def plot_primitives(
    primitives: list[Primitive],
    path: str | Path | None = None,
    *,
    start=None,
    heading_deg: float = 0.0,
    distance: float | None = None,
    title: str = "",
):
    """Boundary polygons of the primitives (horizontal ones shaded by height, others grey) and the
    optional straight path from ``start`` along ``heading_deg`` for ``distance``. Returns the figure."""
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    if not primitives:
        raise ValueError("no primitives to plot")
    fig = plt.figure(figsize=(10, 5))
    ax = fig.add_subplot(projection="3d")
    cmap = plt.get_cmap("tab20")
    allp = []
    for i, p in enumerate(primitives):
        poly = p.boundary_world()
        allp.append(poly)
        horizontal = abs(p.normal[2]) > 0.9
        # Large horizontal patches (floors) are see-through so that tables and the path stay visible.
        color = (
            (*cmap(i % 20)[:3], 0.3 if p.area > 5.0 else 0.9)
            if horizontal
            else (0.6, 0.6, 0.6, 0.25)
        )
        ax.add_collection3d(
            Poly3DCollection([poly], facecolors=[color], edgecolors="k", linewidths=0.4)
        )
    if start is not None and distance is not None:
        z = min(float(p.boundary_world()[:, 2].min()) for p in primitives)
        line = _path_xyz(start, heading_deg, distance, z + 0.01)
        ax.plot(line[:, 0], line[:, 1], line[:, 2], "r-", lw=2.5)
        ax.scatter(*line[0], c="r", s=25)
        allp.append(line)
    _set_equal(ax, np.concatenate(allp))
    ax.view_init(elev=35, azim=-120)
    ax.locator_params(axis="z", nbins=3)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(title or f"{len(primitives)} planar primitives")
    if path is not None:
        fig.savefig(path, dpi=120, bbox_inches="tight")
    return fig


def save_scene_figures(
    scenario, points, primitives: list[Primitive], out_dir: str | Path
) -> list[Path]:
    """Write ``<name>_cloud.png`` and ``<name>_primitives.png`` (longest path drawn) into ``out_dir``."""
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{scenario.name}_cloud.png", out / f"{scenario.name}_primitives.png"]
    f1 = plot_cloud(points, paths[0], title=f"{scenario.name}: registered cloud")
    f2 = plot_primitives(
        primitives,
        paths[1],
        start=scenario.start,
        heading_deg=scenario.heading_deg,
        distance=max(scenario.distances),
        title=f"{scenario.name}: primitives and path",
    )
    plt.close(f1)
    plt.close(f2)
    return paths


def interactive_view(
    points=None,
    primitives: list[Primitive] | None = None,
    *,
    start=None,
    heading_deg: float = 0.0,
    distance: float | None = None,
    max_points: int = 40_000,
    seed: int = 0,
    html: str | Path | None = None,
):
    """A plotly 3-D figure of the cloud and the primitive polygons (``fig.show()`` in a notebook).

    With ``html`` the figure is also written as a self-contained HTML file (plotly.js embedded).
    """
    try:
        import plotly.graph_objects as go
    except ImportError as e:  # plotly is optional: only this view needs it
        raise ValueError("interactive_view needs plotly (pip install plotly)") from e

    fig = go.Figure()
    if points is not None:
        pts = _subsample(points, max_points, seed)
        fig.add_trace(
            go.Scatter3d(
                x=pts[:, 0],
                y=pts[:, 1],
                z=pts[:, 2],
                mode="markers",
                name="cloud",
                marker={"size": 1, "color": pts[:, 2], "colorscale": "Viridis"},
            )
        )
    for i, p in enumerate(primitives or []):
        poly = p.boundary_world()
        k = poly.shape[0]
        # Fan triangulation of the (convex or star-shaped) boundary around its centroid.
        verts = np.vstack([p.centroid, poly])
        tri = np.array([(0, 1 + j, 1 + (j + 1) % k) for j in range(k)])
        fig.add_trace(
            go.Mesh3d(
                x=verts[:, 0],
                y=verts[:, 1],
                z=verts[:, 2],
                i=tri[:, 0],
                j=tri[:, 1],
                k=tri[:, 2],
                opacity=0.5,
                name=f"primitive {i} ({p.area:.2f} m^2)",
                showlegend=True,
            )
        )
    if start is not None and distance is not None:
        line = _path_xyz(start, heading_deg, distance, 0.01)
        fig.add_trace(
            go.Scatter3d(
                x=line[:, 0],
                y=line[:, 1],
                z=line[:, 2],
                mode="lines",
                name="path",
                line={"width": 6, "color": "red"},
            )
        )
    fig.update_layout(scene={"aspectmode": "data"}, margin={"l": 0, "r": 0, "t": 30, "b": 0})
    if html is not None:
        fig.write_html(str(html), include_plotlyjs=True)
    return fig
