"""``afford-jax show``: a plan as a figure like the paper's Fig. 5, with the body's clearance.

Selected poses of the robot along the path (every k-th, the last and the least clear one),
contact end effectors in red, support affordances in green, the scene cloud in grey.

* PNG (:func:`plot_plan`, matplotlib, top and side views): links as lines from each link to its
  parent; optionally the robot's collision spheres (``spheres=True``) as their outlines.
* HTML (:func:`interactive_plan`, plotly, for notebooks): the URDF's collision meshes placed by
  FK, one ``Mesh3d`` per drawn pose (each link decimated to at most ``max_faces`` triangles,
  so the file stays a few MB); optionally the spheres as low-poly balls.

The top view also draws a task's path through waypoints (rounded as planned, the waypoints
dashed) and a routed goal (a star).

Poses are coloured by their recorded ``"clearance"`` (metres from the body to the scene, the
hands and feet in contact apart; ``"clearance_link"`` names the closest link): bins below
:data:`LOW_CLEARANCE` stand out in red and drawn thicker. A pose without the record (``null``
when the collision test was off, absent in older plans) is drawn in grey.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np

from afford_jax.planner._plan import PlanJSON, PoseJSON, load_plan
from afford_jax.robot import Robot

LOW_CLEARANCE = 0.05
"""Poses closer than this to the scene (m) stand out."""
# Clearance bins (m): colour of [edges[i], edges[i+1]); below 0 the body touches the scene.
_EDGES = (-math.inf, 0.0, LOW_CLEARANCE, 0.10, 0.20, math.inf)
_BIN_COLOURS = ("#000000", "#d62728", "#ff7f0e", "#bcbd22", "#1f77b4")  # black, tab: red ... blue
_BIN_LABELS = ("< 0 (touching)", "0 - 0.05", "0.05 - 0.10", "0.10 - 0.20", ">= 0.20")
_UNKNOWN_COLOUR = "#808080"
_ICOSPHERE_SUBDIVISIONS = 1  # 80 triangles per sphere in the HTML view


def _selected(poses: list[PoseJSON], every: int) -> list[int]:
    """Indices of the drawn poses: every ``every``-th, the last, and the least clear one."""
    if not poses:
        return []
    keep = set(range(0, len(poses), max(1, every))) | {len(poses) - 1}
    clear = [(c, i) for i, (c, _) in enumerate(map(_clearance, poses)) if math.isfinite(c)]
    if clear:
        keep.add(min(clear)[1])
    return sorted(keep)


def _clearance(pose: PoseJSON) -> tuple[float, str | None]:
    """``(clearance in m or nan, closest link or None)`` of one plan pose (older plans: nan)."""
    value = pose.get("clearance")
    try:
        c = float(value) if value is not None else math.nan
    except (TypeError, ValueError):
        c = math.nan
    link = pose.get("clearance_link")
    return c, (str(link) if link is not None and math.isfinite(c) else None)


def clearance_colour(clearance: float) -> str:
    """Hex colour of a clearance (m) in the figures' bins; grey for nan (not recorded)."""
    if not math.isfinite(clearance):
        return _UNKNOWN_COLOUR
    for k in range(len(_BIN_COLOURS)):
        if clearance < _EDGES[k + 1]:
            return _BIN_COLOURS[k]
    return _BIN_COLOURS[-1]


class _Drawn:
    """The drawn poses of a plan: link transforms, skeleton, contacts and clearances."""

    def __init__(self, data: PlanJSON, every: int):
        self.robot = Robot.load(data["robot"]["name"])
        poses = data["poses"]
        self.index = _selected(poses, every)
        self.poses = [poses[i] for i in self.index]
        q = np.asarray([p["joints"] for p in self.poses], np.float64).reshape(-1, self.robot.n_q)
        root = np.asarray([p["root"] for p in self.poses], np.float64).reshape(-1, 7)
        self.fk = self.robot.fk(q, root)  # (K, n_links, 4, 4)
        parent = np.asarray(self.robot.arrays.parent)
        # Skip the URDF base link: it is a frame on the floor, not a body part.
        child = np.flatnonzero((parent >= 0) & (parent[np.maximum(parent, 0)] >= 0))
        pos = self.fk[:, :, :3, 3]
        self.segs = [np.stack([p[parent[child]], p[child]], axis=1) for p in pos]  # (S, 2, 3) each
        self.contacts = [
            np.asarray([c["position"] for c in p["contacts"].values()]).reshape(-1, 3)
            for p in self.poses
        ]
        rec = [_clearance(p) for p in self.poses]
        self.clearance = np.asarray([c for c, _ in rec], np.float64).reshape(-1)
        self.clearance_link = [link for _, link in rec]
        self.colour = [clearance_colour(c) for c in self.clearance]

    def label(self, k: int) -> str:
        """``pose 7 LFRF_2: clearance 0.123 m (arml_wri2)`` for drawn pose ``k``."""
        c, link = self.clearance[k], self.clearance_link[k]
        what = f"clearance {c:.3f} m" if math.isfinite(c) else "clearance not recorded"
        if link:
            what += f" ({link})"
        return f"pose {self.index[k]} {self.poses[k]['name']}: {what}"

    def spheres(self) -> tuple[np.ndarray, np.ndarray]:
        """World centres (K, Ns, 3) and radii (Ns,) of the robot's collision spheres."""
        from afford_jax.collision._spheres import robot_spheres

        s = robot_spheres(self.robot)
        link, c = np.asarray(s.link), np.asarray(s.center, np.float64)
        m = self.fk[:, link]  # (K, Ns, 4, 4)
        centres = np.einsum("knij,nj->kni", m[:, :, :3, :3], c) + m[:, :, :3, 3]
        return centres, np.asarray(s.radius, np.float64)


def clearance_summary(data: PlanJSON) -> str:
    """One line on the plan's recorded clearances (the smallest, and how many poses are low)."""
    rec = [_clearance(p) for p in data["poses"]]
    known = [(c, link, i) for i, (c, link) in enumerate(rec) if math.isfinite(c)]
    if not known:
        return "clearance not recorded"
    c, link, i = min(known, key=lambda t: t[0])
    low = sum(1 for c_, _, _ in known if c_ < LOW_CLEARANCE)
    line = f"min clearance {c:.3f} m at pose {i} {data['poses'][i]['name']}"
    line += f" ({link})" if link else ""
    line += f"; {low} of {len(rec)} poses below {LOW_CLEARANCE:g} m"
    if len(known) < len(rec):
        line += f"; {len(rec) - len(known)} not recorded"
    return line


def _scene(data: PlanJSON, seed: int):
    """Scene cloud and support points of the plan's scene (a scenario name or a cloud file)."""
    from afford_jax.planner import perceive
    from afford_jax.report._scene_source import scene_points

    pts, seed = scene_points(data, seed)  # the plan's recorded scene source, when it has one
    env = perceive(pts, name=str(data["scene"]), lam=float(data["params"]["lam"]), seed=seed)
    return pts, np.concatenate([env.hand.points, env.foot.points[::4]])


def plot_plan(
    plan: str | Path | PlanJSON,
    path: str | Path | None = None,
    every: int = 3,
    seed: int = 0,
    max_cloud: int = 60_000,
    spheres: bool = False,
):
    """The plan as a matplotlib figure (top view and side view); saved as PNG when ``path`` is given.

    Poses are coloured by clearance (colour bar); ``spheres=True`` also draws the robot's
    collision spheres at the drawn poses (their outlines in the pose's colour).
    """
    import matplotlib.pyplot as plt
    from matplotlib.collections import EllipseCollection
    from matplotlib.colors import BoundaryNorm, ListedColormap, to_rgba
    from matplotlib.lines import Line2D

    data = plan if isinstance(plan, dict) else load_plan(plan)
    drawn = _Drawn(data, every)
    cloud, support = _scene(data, seed)
    rng = np.random.default_rng(seed)
    if len(cloud) > max_cloud:
        cloud = cloud[rng.choice(len(cloud), max_cloud, replace=False)]
    balls = drawn.spheres() if spheres and drawn.index else None
    fig, axes = plt.subplots(2, 1, figsize=(12, 7.5), layout="constrained")
    low = [k for k in range(len(drawn.index)) if drawn.clearance[k] < LOW_CLEARANCE]
    order = [k for k in range(len(drawn.index)) if k not in low] + low  # low poses on top
    for ax, (a, b), name in zip(axes, ((0, 1), (0, 2)), ("top view", "side view"), strict=True):
        ax.scatter(cloud[:, a], cloud[:, b], s=0.2, c="0.75", linewidths=0)
        ax.scatter(support[:, a], support[:, b], s=0.5, c="tab:green", linewidths=0)
        for k in order:
            s, colour, z = drawn.segs[k], drawn.colour[k], 2 + (k in low)
            if balls is not None:
                ax.add_collection(
                    EllipseCollection(
                        2 * balls[1],
                        2 * balls[1],
                        np.zeros_like(balls[1]),
                        units="xy",
                        offsets=balls[0][k][:, [a, b]],
                        offset_transform=ax.transData,
                        facecolors=to_rgba(colour, 0.08),
                        edgecolors=to_rgba(colour, 0.5),
                        linewidths=0.3,
                        zorder=z,
                    )
                )
            ax.plot(s[:, :, a].T, s[:, :, b].T, c=colour, lw=1.6 if k in low else 0.8, zorder=z)
        for c in drawn.contacts:
            ax.scatter(c[:, a], c[:, b], s=14, c="tab:red", edgecolors="k", lw=0.4, zorder=4)
        if name == "top view":
            _draw_path(ax, data)
        ax.set_aspect("equal")
        ax.autoscale_view()
        ax.set_title(
            f"{data['scene']}: {name}, {len(data['poses'])} poses ({'found' if data['found'] else 'not found'})"
        )
        ax.set_xlabel("xyz"[a] + " [m]")
        ax.set_ylabel("xyz"[b] + " [m]")
    handles = [
        Line2D([], [], ls="", marker="o", mfc="tab:red", mec="k", label="contact"),
        Line2D([], [], ls="", marker="o", color="tab:green", ms=3, label="support"),
    ]
    if not np.all(np.isfinite(drawn.clearance)):
        handles.append(Line2D([], [], color=_UNKNOWN_COLOUR, label="clearance not recorded"))
    axes[0].legend(handles=handles, loc="upper left", fontsize=8)
    if np.any(np.isfinite(drawn.clearance)):
        bounds = [-0.05, 0.0, LOW_CLEARANCE, 0.10, 0.20, 0.30]  # _EDGES with finite ends
        cmap = ListedColormap(_BIN_COLOURS)
        bar = fig.colorbar(
            plt.cm.ScalarMappable(norm=BoundaryNorm(bounds, cmap.N), cmap=cmap),
            ax=list(axes),
            shrink=0.6,
            label="clearance [m]",
        )
        bar.set_ticks(list(0.5 * (np.asarray(bounds[1:]) + bounds[:-1])), labels=_BIN_LABELS)
    fig.suptitle(clearance_summary(data), fontsize=10)
    if path is not None:
        fig.savefig(path, dpi=120)
        plt.close(fig)
    return fig


def _draw_path(ax, data: PlanJSON) -> None:
    """The task's path (rounded, solid), its waypoints (dashed) and a routed goal (a star)."""
    path = data.get("path")
    if path is not None:
        from afford_jax.path import Path as GroundPath

        course = GroundPath.through(path["waypoints"], path["corner_radius"])
        xy, _ = course.frame(np.linspace(0.0, course.length, 200))
        w = np.asarray(path["waypoints"], float)
        ax.plot(w[:, 0], w[:, 1], ls="--", lw=0.7, c="tab:blue", zorder=1)
        ax.plot(xy[:, 0], xy[:, 1], lw=1.0, c="tab:blue", alpha=0.6, zorder=1)
    route = data.get("route")
    if route is not None:
        g = route["goal"]
        ax.scatter([g[0]], [g[1]], marker="*", s=90, c="tab:orange", edgecolors="k", zorder=5)


@functools.lru_cache(maxsize=4)
def _link_meshes(urdf_path: str, link_names: tuple[str, ...], max_faces: int):
    """Per link with collision geometry: ``(link index, vertices (V, 3) float32, faces (F, 3) int32)``.

    Every ``<collision>`` of the link in its frame, merged and decimated (quadric error,
    open3d) to at most ``max_faces`` triangles.
    """
    import open3d as o3d

    from afford_jax.collision import link_collision_meshes

    by_link = link_collision_meshes(urdf_path)
    out = []
    for li, name in enumerate(link_names):
        parts = by_link.get(name)
        if not parts:
            continue
        offset = np.cumsum([0] + [len(v) for v, _ in parts])
        v = np.concatenate([v for v, _ in parts])
        f = np.concatenate([f + o for (_, f), o in zip(parts, offset, strict=False)])
        if len(f) > max_faces:
            m = o3d.geometry.TriangleMesh(
                o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(f)
            )
            m = m.simplify_quadric_decimation(target_number_of_triangles=max_faces)
            m.remove_unreferenced_vertices()
            v, f = np.asarray(m.vertices), np.asarray(m.triangles)
        out.append((li, v.astype(np.float32), f.astype(np.int32)))
    return tuple(out)


def _pose_mesh(meshes, fk: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The link meshes placed by one pose's link transforms ``fk (n_links, 4, 4)``: (V, 3), (F, 3)."""
    vs, fs, n = [], [], 0
    for li, v, f in meshes:
        vs.append(v @ fk[li, :3, :3].T.astype(np.float32) + fk[li, :3, 3].astype(np.float32))
        fs.append(f + n)
        n += len(v)
    if not vs:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int32)
    return np.concatenate(vs), _small_index(np.concatenate(fs), n)


def _small_index(f: np.ndarray, n_vertices: int) -> np.ndarray:
    """Faces as uint16 when the vertices allow it: plotly stores them in half the bytes."""
    return f.astype(np.uint16) if n_vertices <= np.iinfo(np.uint16).max else f


def _balls(centres: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Low-poly spheres at ``centres (Ns, 3)`` with ``radii (Ns,)``, as one mesh: (V, 3), (F, 3)."""
    import trimesh

    ico = trimesh.creation.icosphere(subdivisions=_ICOSPHERE_SUBDIVISIONS)
    uv, uf = np.asarray(ico.vertices), np.asarray(ico.faces)
    v = centres[:, None] + radii[:, None, None] * uv[None]
    f = uf[None] + (len(uv) * np.arange(len(radii)))[:, None, None]
    return v.reshape(-1, 3).astype(np.float32), _small_index(f.reshape(-1, 3), len(v) * len(uv))


def _add_mesh(fig, v: np.ndarray, f: np.ndarray, **style) -> None:
    """A plotly Mesh3d trace of vertices (V, 3) and triangles (F, 3)."""
    fig.add_mesh3d(
        x=v[:, 0], y=v[:, 1], z=v[:, 2], i=f[:, 0], j=f[:, 1], k=f[:, 2], **style
    )  # fmt: skip


def interactive_plan(
    plan: str | Path | PlanJSON,
    every: int = 3,
    seed: int = 0,
    max_cloud: int = 40_000,
    spheres: bool = False,
    meshes: bool = True,
    max_faces: int = 200,
):
    """The plan as an interactive plotly 3D figure (for notebooks).

    The robot at every ``every``-th pose (and the last) as its URDF collision meshes (one
    ``Mesh3d`` trace per pose, named with its clearance, coloured like :func:`plot_plan`; each
    link at most ``max_faces`` triangles), or as sticks with ``meshes=False``; ``spheres=True``
    adds the collision spheres (one more ``Mesh3d`` per pose, toggled with it in the legend).
    """
    import plotly.graph_objects as go

    if max_faces < 4:
        raise ValueError(f"interactive_plan: max_faces must be >= 4, got {max_faces}")
    data = plan if isinstance(plan, dict) else load_plan(plan)
    drawn = _Drawn(data, every)
    cloud, support = _scene(data, seed)
    # float32: sub-micrometre at these ranges, half the bytes in the HTML.
    cloud = cloud[:: max(1, len(cloud) // max_cloud)].astype(np.float32)
    support = support.astype(np.float32)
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
    robot = drawn.robot
    link_meshes = (
        _link_meshes(str(robot.urdf_path), tuple(robot.link_names), int(max_faces))
        if meshes
        else ()
    )
    balls = drawn.spheres() if spheres and drawn.index else None
    for k, s in enumerate(drawn.segs):
        label, group = drawn.label(k), f"pose {drawn.index[k]}"
        if meshes:
            _add_mesh(
                fig,
                *_pose_mesh(link_meshes, drawn.fk[k]),
                color=drawn.colour[k],
                flatshading=True,
                name=label,
                legendgroup=group,
                showlegend=True,
                hovertemplate=label + "<extra></extra>",
            )
        else:
            xs = np.full((len(s), 3, 3), np.nan)
            xs[:, :2] = s
            flat = xs.reshape(-1, 3)
            fig.add_scatter3d(
                x=flat[:, 0],
                y=flat[:, 1],
                z=flat[:, 2],
                mode="lines",
                line={"color": drawn.colour[k]},
                name=label,
                legendgroup=group,
            )
        if balls is not None:
            _add_mesh(
                fig,
                *_balls(balls[0][k], balls[1]),
                color=drawn.colour[k],
                opacity=0.25,
                name=f"{group} spheres",
                legendgroup=group,
                showlegend=False,
                hoverinfo="skip",
            )
    c = np.concatenate(drawn.contacts) if drawn.contacts else np.zeros((0, 3))
    fig.add_scatter3d(
        x=c[:, 0],
        y=c[:, 1],
        z=c[:, 2],
        mode="markers",
        marker={"size": 4, "color": "red"},
        name="contacts",
    )
    fig.update_layout(
        scene={"aspectmode": "data"},
        title={"text": f"{data['scene']}: {clearance_summary(data)}", "font": {"size": 13}},
    )
    return fig
