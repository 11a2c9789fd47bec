"""Collision spheres against independent references.

Meshes are read here from the URDF's XML with open3d (the fitter uses trimesh), distances come
from open3d's raycasting scene or closed-form primitives, world positions from
pytorch-kinematics, adjacency from the URDF's joints.
"""

from __future__ import annotations

import importlib.util
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import jax
import numpy as np
import open3d as o3d
import pytest
import torch
from scipy.spatial.transform import Rotation

import afford_jax  # noqa: F401  (compilation cache)
from afford_jax import _quat
from afford_jax.collision import _spheres
from afford_jax.collision._spheres import (
    CHECKED_GROUPS,
    drop_overlapping_pairs,
    robot_spheres,
    sphere_centers,
)
from afford_jax.robot import EE_NAMES, Robot

TOL = 0.015


@pytest.fixture(scope="module", autouse=True)
def sphere_cache(tmp_path_factory):
    """Every fit of this module caches into a fresh folder (and none is taken from the
    in-process cache of fits that other test modules made)."""
    with pytest.MonkeyPatch.context() as mp:
        where = tmp_path_factory.mktemp("spheres")
        mp.setenv("AFFORD_JAX_SPHERE_CACHE", str(where))
        mp.setattr(_spheres, "_FITS", {})
        yield where


@pytest.fixture(scope="module")
def armar(robot, sphere_cache):
    # Built afresh through the disk cache: the robot's own in-memory copy may come from
    # another test module's fit.
    return _spheres._build(robot, 0.015, True)


@pytest.fixture(scope="module")
def talos(sphere_cache):
    robot = Robot.load("talos")
    return robot, robot_spheres(robot)


# ----- the URDF's collision geometry, read independently -----


def _package_file(uri: str, urdf_path: Path) -> Path:
    pkg, _, rest = uri[len("package://") :].partition("/")
    spec = importlib.util.find_spec(pkg.replace("-", "_"))
    if spec is not None and spec.submodule_search_locations:
        return Path(list(spec.submodule_search_locations)[0]) / rest
    return next(p for p in urdf_path.parents if p.name == pkg) / rest


def _collision_meshes(urdf_path: Path) -> dict[str, list[o3d.geometry.TriangleMesh]]:
    """Link -> its collision geometry as open3d meshes in the link frame."""
    out: dict[str, list] = {}
    for link in ET.parse(urdf_path).getroot().findall("link"):
        for col in link.findall("collision"):
            org = col.find("origin")
            org = {} if org is None else org.attrib
            xyz = [float(x) for x in org.get("xyz", "0 0 0").split()]
            rpy = [float(x) for x in org.get("rpy", "0 0 0").split()]
            shape = col.find("geometry")[0]
            if shape.tag == "mesh":
                m = o3d.io.read_triangle_mesh(str(_package_file(shape.get("filename"), urdf_path)))
                assert len(m.triangles) > 0, shape.get("filename")
                scale = np.array([float(x) for x in shape.get("scale", "1 1 1").split()])
                m.vertices = o3d.utility.Vector3dVector(np.asarray(m.vertices) * scale)
            elif shape.tag == "box":
                size = [float(x) for x in shape.get("size").split()]
                m = o3d.geometry.TriangleMesh.create_box(*size).translate(-np.asarray(size) / 2)
            elif shape.tag == "cylinder":
                r, h = float(shape.get("radius")), float(shape.get("length"))
                if r <= 0 or h <= 0:
                    continue
                m = o3d.geometry.TriangleMesh.create_cylinder(r, h, resolution=512)
            else:
                r = float(shape.get("radius"))
                if r <= 0:  # ARMAR-4 marks links without geometry by spheres of radius 0
                    continue
                m = o3d.geometry.TriangleMesh.create_sphere(r, resolution=100)
            t = np.eye(4)
            # URDF rpy: fixed axes x, y, z (scipy's lower-case "xyz" is extrinsic).
            t[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
            t[:3, 3] = xyz
            m.transform(t)
            out.setdefault(link.get("name"), []).append(m)
    return out


def _surface_points(meshes, n: int, seed: int) -> np.ndarray:
    """Vertices plus ``n`` area-uniform random surface points (numpy, fixed seed)."""
    rng = np.random.default_rng(seed)
    pts = []
    for m in meshes:
        v, f = np.asarray(m.vertices), np.asarray(m.triangles)
        a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
        area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
        k = rng.choice(len(f), size=n, p=area / area.sum())
        u, w = rng.random((2, n))
        flip = u + w > 1
        u, w = np.where(flip, 1 - u, u), np.where(flip, 1 - w, w)
        pts += [v, a[k] + u[:, None] * (b[k] - a[k]) + w[:, None] * (c[k] - a[k])]
    return np.concatenate(pts)


def _sphere_points(center, radius, n: int = 400) -> np.ndarray:
    """Fibonacci lattice of ``n`` points on each sphere. Shape: (k, n, 3)."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = np.pi * (1 + 5**0.5) * i
    d = np.stack([np.sqrt(1 - z**2) * np.cos(phi), np.sqrt(1 - z**2) * np.sin(phi), z], 1)
    return center[:, None] + radius[:, None, None] * d[None]


def _outside_distance(meshes, pts: np.ndarray) -> np.ndarray:
    """Distance from each point to the union of the closed meshes (0 inside). Shape: (P,)."""
    best = np.full(len(pts), np.inf)
    for m in meshes:
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(m))
        sd = scene.compute_signed_distance(o3d.core.Tensor(pts.astype(np.float32))).numpy()
        best = np.minimum(best, np.maximum(sd, 0.0))
    return best


def _closed(meshes) -> bool:
    for m in meshes:
        m = o3d.geometry.TriangleMesh(m)
        m.merge_close_vertices(1e-9)
        if not m.is_edge_manifold(allow_boundary_edges=False):
            return False
    return True


def _fit_errors(robot, spheres, n_points: int = 4000):
    """Per link: (coverage error, protrusion or None where a mesh is not closed)."""
    meshes = _collision_meshes(robot.urdf_path)
    names = np.array(spheres.link_names)
    center = np.asarray(spheres.center, np.float64)
    radius = np.asarray(spheres.radius, np.float64)
    out = {}
    for k, (link, ms) in enumerate(sorted(meshes.items())):
        sel = names == link
        assert sel.any(), f"link {link} has collision geometry but no sphere"
        pts = _surface_points(ms, n_points, seed=k)
        gap = np.linalg.norm(pts[:, None] - center[sel][None], axis=-1) - radius[sel][None]
        coverage = float(gap.min(axis=1).max())
        protrusion = None
        if _closed(ms):
            shell = _sphere_points(center[sel], radius[sel]).reshape(-1, 3)
            protrusion = float(_outside_distance(ms, shell).max())
        out[link] = (coverage, protrusion)
    return out


# ----- fit quality -----


@pytest.mark.slow
def test_armar4_spheres_cover_the_meshes_and_do_not_protrude(robot, armar):
    errors = _fit_errors(robot, armar)
    assert len(errors) == 62  # every link but world and the 6 marked by radius-0 spheres
    assert {n for n in armar.link_names} == set(errors)
    cover = max(c for c, _ in errors.values())
    protrude = max(p for _, p in errors.values())
    # The fit's bounds hold for every surface point; float32 centres and radii and open3d's
    # float32 distances move them by well under 1e-6 m.
    assert cover <= TOL + 1e-6, {k: v for k, v in errors.items() if v[0] > TOL}
    assert protrude <= TOL + 1e-6, {k: v for k, v in errors.items() if v[1] > TOL}
    assert 50 <= armar.n_spheres <= 250


@pytest.mark.slow
def test_armar4_swing_foot_2_4_cm_up_stays_clear_of_the_floor(robot, armar):
    root = robot.root_pose([0.0, 0.0, robot.neutral_root_height], 0.0)
    pos = np.asarray(sphere_centers(robot.arrays, armar, robot.neutral[None], root[None]))[0]
    low = pos[:, 2] - np.asarray(armar.radius)
    feet = np.asarray(armar.distal)[:, 2:].any(1)
    # Soles at z = 0 in the neutral pose: foot spheres reach at most the tolerance below them.
    assert feet.sum() >= 10 and -TOL - 1e-6 <= low[feet].min() < 0.0
    assert low[feet].min() + 0.024 > 0.0  # lifted 2.4 cm, no foot sphere reaches the floor
    assert low[~feet].min() > 0.05  # shins and knees are well above the floor


@pytest.mark.slow
def test_talos_fits(talos):
    robot, spheres = talos
    meshes = _collision_meshes(robot.urdf_path)
    assert set(spheres.link_names) == set(meshes)  # links without geometry get no spheres
    errors = _fit_errors(robot, spheres, n_points=1500)
    # As for ARMAR-4 (float32 rounding). Talos's open gripper meshes are fitted to the convex
    # hulls of their parts; their surface is covered all the same.
    assert max(c for c, _ in errors.values()) <= TOL + 1e-6
    closed = [p for _, p in errors.values() if p is not None]
    assert len(closed) >= 40 and max(closed) <= TOL + 1e-6
    assert spheres.n_spheres <= 450


# ----- cache and determinism -----


@pytest.mark.slow
def test_fit_is_deterministic_and_cached_on_disk(robot, armar, sphere_cache, monkeypatch):
    files = list(sphere_cache.glob("armar4-*.npz"))
    assert len(files) == 1
    fresh = _spheres.fit_spheres(robot, cache=False)  # no cache of any kind
    assert fresh[0] == armar.link_names
    assert np.array_equal(np.asarray(fresh[1], np.float32), np.asarray(armar.center))
    assert np.array_equal(np.asarray(fresh[2], np.float32), np.asarray(armar.radius))
    monkeypatch.setattr(_spheres, "_FITS", {})
    again = robot_spheres(Robot.load("armar4"))  # a new robot object: read from disk
    for field in ("link", "center", "radius", "group", "distal", "pairs"):
        assert np.array_equal(np.asarray(getattr(again, field)), np.asarray(getattr(armar, field)))


# ----- kinematics -----


@pytest.mark.slow
def test_sphere_centers_match_pytorch_kinematics(robot, pk_chain, armar):
    rng = np.random.default_rng(3)
    q = rng.uniform(robot.lower, robot.upper, (5, robot.n_q))
    names = pk_chain.get_joint_parameter_names()
    order = [robot.joint_names.index(n) for n in names]
    ref = pk_chain.forward_kinematics(torch.tensor(q[:, order]))
    root_ref = ref[robot.root_link].get_matrix().numpy()[0]
    root = np.concatenate([root_ref[:3, 3], _quat.from_matrix(root_ref[:3, :3])])
    # A root pose that is not the URDF's own: the world moves every centre the same way.
    shift = np.eye(4)
    shift[:3, :3] = Rotation.from_euler("z", 0.7).as_matrix()
    shift[:3, 3] = [1.0, -2.0, 0.3]
    root_t = shift @ root_ref
    root2 = np.concatenate([root_t[:3, 3], _quat.from_matrix(root_t[:3, :3])])
    center = np.asarray(armar.center, np.float64)
    want = np.empty((len(q), armar.n_spheres, 3))
    for s, link in enumerate(armar.link_names):
        m = ref[link].get_matrix().numpy()
        want[:, s] = m[:, :3, :3] @ center[s] + m[:, :3, 3]
    got = np.asarray(sphere_centers(robot.arrays, armar, q, np.tile(root, (len(q), 1))))
    # float32 FK over ~1.5 m of chain: ~1e-6 m; the stated bound is 1e-4 m.
    np.testing.assert_allclose(got, want, atol=1e-4)
    got2 = np.asarray(sphere_centers(robot.arrays, armar, q, np.tile(root2, (len(q), 1))))
    np.testing.assert_allclose(got2, want @ shift[:3, :3].T + shift[:3, 3], atol=1e-4)
    # The same inside a caller's jit, spheres traced; one compilation for new values.
    traces = []

    def f(spheres, q, root):
        traces.append(1)
        return sphere_centers(robot.arrays, spheres, q, root)

    jf = jax.jit(f)
    np.testing.assert_allclose(np.asarray(jf(armar, q, np.tile(root, (len(q), 1)))), got, atol=1e-6)
    jf(armar, q[::-1].copy(), np.tile(root, (len(q), 1)))
    assert len(traces) == 1
    assert sphere_centers(robot.arrays, armar, q[:0], np.zeros((0, 7))).shape == (
        0,
        armar.n_spheres,
        3,
    )


# ----- groups, distal spheres, pairs -----


def _expected_group(name: str) -> int:
    for prefix, g in (
        ("arml_", 1),
        ("handl_", 1),
        ("armr_", 2),
        ("handr_", 2),
        ("legl_", 3),
        ("legr_", 4),
    ):
        if name.startswith(prefix):
            return g
    return 0


@pytest.mark.slow
def test_armar4_groups_and_distal(armar):
    names = armar.link_names
    np.testing.assert_array_equal(np.asarray(armar.group), [_expected_group(n) for n in names])
    distal = np.asarray(armar.distal)
    for e, (hand, side) in enumerate(zip(("hand", "hand", "leg", "leg"), "lrlr", strict=True)):
        if hand == "hand":
            want = [n == f"arm{side}_wri2" or n.startswith(f"hand{side}_") for n in names]
        else:
            want = [n in {f"leg{side}_{p}" for p in ("ank2", "heel", "toe", "toe2")} for n in names]
        np.testing.assert_array_equal(distal[:, e], want, err_msg=EE_NAMES[e])


def _adjacent_links(urdf_path: Path) -> set[frozenset[str]]:
    """Link pairs joined directly, after merging links joined by fixed joints."""
    joints = ET.parse(urdf_path).getroot().findall("joint")
    parent = {
        j.find("child").get("link"): (j.find("parent").get("link"), j.get("type")) for j in joints
    }

    def body(link):
        while link in parent and parent[link][1] == "fixed":
            link = parent[link][0]
        return link

    links = set(parent) | {p for p, _ in parent.values()}
    out = set()
    for a in links:
        for b in links:
            ba, bb = body(a), body(b)
            if ba == bb or (ba in parent and body(parent[ba][0]) == bb):
                out.add(frozenset((a, b)))
    return out


def _neutral_world(robot, pk_chain, spheres) -> np.ndarray:
    names = pk_chain.get_joint_parameter_names()
    q = robot.neutral[[robot.joint_names.index(n) for n in names]]
    ref = pk_chain.forward_kinematics(torch.tensor(q[None]))
    c = np.asarray(spheres.center, np.float64)
    out = np.empty((spheres.n_spheres, 3))
    for s, link in enumerate(spheres.link_names):
        m = ref[link].get_matrix().numpy()[0]
        out[s] = m[:3, :3] @ c[s] + m[:3, 3]
    return out


@pytest.mark.slow
def test_self_pairs_follow_the_rule(robot, pk_chain, armar):
    pairs = np.asarray(armar.pairs)
    names = armar.link_names
    group = np.asarray(armar.group)
    r = np.asarray(armar.radius, np.float64)
    world = _neutral_world(robot, pk_chain, armar)
    adjacent = _adjacent_links(robot.urdf_path)
    got = {tuple(p) for p in pairs.tolist()}
    assert len(got) == len(pairs) and all(i < j for i, j in got)
    want = set()
    for i in range(armar.n_spheres):
        for j in range(i + 1, armar.n_spheres):
            gi, gj = sorted((int(group[i]), int(group[j])))
            if (gi, gj) not in CHECKED_GROUPS or frozenset((names[i], names[j])) in adjacent:
                continue
            # Overlap in the neutral pose (float64 reference); 1e-5 m keeps float32 ties out.
            gap = np.linalg.norm(world[i] - world[j]) - r[i] - r[j]
            if gap >= 1e-5:
                want.add((i, j))
            elif gap > -1e-5:
                got.discard((i, j))
    assert want <= got and len(got - want) == 0
    kinds = {tuple(sorted((int(group[i]), int(group[j])))) for i, j in got}
    assert {(0, 1), (0, 2), (1, 2), (1, 3), (2, 4), (3, 4)} <= kinds
    assert not kinds & {(0, 3), (0, 4), (1, 1), (3, 3)}


@pytest.mark.slow
def test_drop_overlapping_pairs(robot, armar):
    rng = np.random.default_rng(5)
    q = rng.uniform(
        robot.lower, robot.upper, (5, robot.n_q)
    )  # the batch of the FK test: no compile
    root = np.tile([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], (len(q), 1))
    pos = np.asarray(sphere_centers(robot.arrays, armar, q, root), np.float64)
    r = np.asarray(armar.radius, np.float64)
    pairs = np.asarray(armar.pairs)
    gap = np.linalg.norm(pos[:, pairs[:, 0]] - pos[:, pairs[:, 1]], axis=-1) - r[pairs].sum(1)
    hit = np.flatnonzero((gap < 0).any(1))[:2]  # random poses: limbs collide in most
    assert len(hit) == 2
    fewer = drop_overlapping_pairs(robot.arrays, armar, q[hit])
    kept = {tuple(p) for p in np.asarray(fewer.pairs).tolist()}
    assert kept == {
        tuple(p) for p, g in zip(pairs.tolist(), gap[hit].T, strict=True) if (g >= 0).all()
    }
    assert 0 < len(kept) < len(pairs)
    assert drop_overlapping_pairs(robot.arrays, armar, np.zeros((0, robot.n_q))) is armar
    with pytest.raises(ValueError, match="q_ok"):
        drop_overlapping_pairs(robot.arrays, armar, q[0])


# ----- primitives, scale, origins, package paths, a broken cache: a small robot -----

_URDF = """<robot name="tiny">
  <link name="pelvis"><collision><geometry><box size="0.12 0.08 0.05"/></geometry></collision></link>
  <link name="lh"><collision><origin xyz="0.05 0 0" rpy="0 1.5707963 0"/>
    <geometry><cylinder radius="0.02" length="0.1"/></geometry></collision></link>
  <link name="rh"><collision><origin xyz="0.05 0.01 0"/>
    <geometry><sphere radius="0.03"/></geometry></collision></link>
  <link name="lf"><collision><origin xyz="0 0 -0.05" rpy="0.3 0.2 0.1"/>
    <geometry><box size="0.08 0.04 0.02"/></geometry></collision></link>
  <link name="rf"><collision><origin xyz="0.02 0 -0.05" rpy="0 0 0.5"/>
    <geometry><mesh filename="package://tinypkg/meshes/foot.stl" scale="1 -1 2"/></geometry></collision>
    <collision><geometry><sphere radius="0"/></geometry></collision></link>
  <link name="marker"><collision><geometry><sphere radius="0.0"/></geometry></collision></link>
  <joint name="lh_j" type="revolute"><parent link="pelvis"/><child link="lh"/>
    <origin xyz="0 0.15 0.05"/><axis xyz="0 1 0"/><limit lower="-2" upper="2"/></joint>
  <joint name="rh_j" type="revolute"><parent link="pelvis"/><child link="rh"/>
    <origin xyz="0 -0.2 0.05"/><axis xyz="0 1 0"/><limit lower="-2" upper="2"/></joint>
  <joint name="lf_j" type="revolute"><parent link="pelvis"/><child link="lf"/>
    <origin xyz="0 0.06 -0.1"/><axis xyz="0 1 0"/><limit lower="-2" upper="2"/></joint>
  <joint name="rf_j" type="revolute"><parent link="pelvis"/><child link="rf"/>
    <origin xyz="0 -0.06 -0.1"/><axis xyz="0 1 0"/><limit lower="-2" upper="2"/></joint>
  <joint name="marker_j" type="fixed"><parent link="rf"/><child link="marker"/></joint>
</robot>
"""
_PROFILE = """name: tiny
urdf: {path: tinypkg/urdf/tiny.urdf}
root_link: pelvis
forward: [1, 0, 0]
end_effectors:
  LH: {link: lh, chain: [lh_j]}
  RH: {link: rh, chain: [rh_j]}
  LF: {link: lf, chain: [lf_j]}
  RF: {link: marker, chain: [rf_j]}
"""


def _write_foot(path: Path, size: float = 1.0) -> None:
    """A ring (not convex) off the origin, so that a mirroring scale shows."""
    import trimesh

    ring = trimesh.creation.annulus(r_min=0.01 * size, r_max=0.03 * size, height=0.015)
    ring.apply_translation([0.02, 0.03, 0.0])
    ring.export(path)


def _tiny(tmp_path: Path) -> Robot:
    (tmp_path / "tinypkg" / "urdf").mkdir(parents=True)
    (tmp_path / "tinypkg" / "meshes").mkdir()
    (tmp_path / "tinypkg" / "urdf" / "tiny.urdf").write_text(_URDF)
    _write_foot(tmp_path / "tinypkg" / "meshes" / "foot.stl")
    (tmp_path / "tiny.yaml").write_text(_PROFILE)
    return Robot.load(tmp_path / "tiny.yaml")


def _local(spheres, link):
    sel = np.array(spheres.link_names) == link
    return np.asarray(spheres.center, np.float64)[sel], np.asarray(spheres.radius, np.float64)[sel]


def _box_sdf(p, half):
    q = np.abs(p) - half
    return np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(q.max(-1), 0)


def _cylinder_sdf(p, r, half):  # axis z
    d = np.stack([np.linalg.norm(p[..., :2], axis=-1) - r, np.abs(p[..., 2]) - half], -1)
    return np.linalg.norm(np.maximum(d, 0), axis=-1) + np.minimum(d.max(-1), 0)


def _in_frame(p, xyz, rpy):
    """Points from a link frame into a collision origin's frame."""
    return (p - np.asarray(xyz)) @ Rotation.from_euler("xyz", rpy).as_matrix()


def test_primitives_meshes_origins_and_scale(tmp_path):
    robot = _tiny(tmp_path)
    spheres = robot_spheres(robot, cache=False)
    assert set(spheres.link_names) == {"pelvis", "lh", "rh", "lf", "rf"}  # radius 0: no geometry
    rng = np.random.default_rng(0)

    def check(link, sdf, surface):
        c, r = _local(spheres, link)
        # Coverage on the exact surface; protrusion on the spheres' own surface. The cylinder and
        # sphere are polygons within 1e-4 r of the true surface in the fit: 1e-5 m at most here.
        gap = np.linalg.norm(surface[:, None] - c[None], axis=-1) - r[None]
        assert gap.min(1).max() <= TOL + 1e-5, link
        assert sdf(_sphere_points(c, r).reshape(-1, 3)).max() <= TOL + 1e-5, link

    def box_surface(half, n=4000):
        p = rng.uniform(-half, half, (n, 3))
        axis = rng.integers(0, 3, n)
        p[np.arange(n), axis] = np.where(rng.random(n) < 0.5, -1, 1) * half[axis]
        return p

    half = np.array([0.06, 0.04, 0.025])
    check("pelvis", lambda p: _box_sdf(p, half), box_surface(half))
    half = np.array([0.04, 0.02, 0.01])
    xyz, rpy = [0, 0, -0.05], [0.3, 0.2, 0.1]
    rot = Rotation.from_euler("xyz", rpy).as_matrix()
    check("lf", lambda p: _box_sdf(_in_frame(p, xyz, rpy), half), box_surface(half) @ rot.T + xyz)
    xyz, rpy = [0.05, 0, 0], [0, 1.5707963, 0]
    rot = Rotation.from_euler("xyz", rpy).as_matrix()
    ang, z = rng.uniform(0, 2 * np.pi, 4000), rng.uniform(-0.05, 0.05, 4000)
    rr = np.sqrt(rng.uniform(0, 1, 4000)) * 0.02
    side = np.stack([0.02 * np.cos(ang), 0.02 * np.sin(ang), z], 1)
    cap = np.stack([rr * np.cos(ang), rr * np.sin(ang), np.sign(z) * 0.05], 1)
    check(
        "lh",
        lambda p: _cylinder_sdf(_in_frame(p, xyz, rpy), 0.02, 0.05),
        np.concatenate([side, cap]) @ rot.T + xyz,
    )
    d = rng.normal(size=(4000, 3))
    check(
        "rh",
        lambda p: np.linalg.norm(p - [0.05, 0.01, 0], axis=-1) - 0.03,
        0.03 * d / np.linalg.norm(d, axis=1, keepdims=True) + [0.05, 0.01, 0],
    )
    # The mirrored, stretched ring: distances from open3d on the reference mesh.
    (foot,) = _collision_meshes(robot.urdf_path)["rf"]
    c, r = _local(spheres, "rf")
    pts = _surface_points([foot], 4000, seed=1)
    # Mirrored to y < 0 and stretched to 3 cm high before the yaw about z.
    assert (
        np.ptp(pts[:, 2]) == pytest.approx(0.03) and _local(spheres, "rf")[0][:, 1].mean() < -0.01
    )
    gap = np.linalg.norm(pts[:, None] - c[None], axis=-1) - r[None]
    assert gap.min(1).max() <= TOL + 1e-6  # float32 rounding, as for ARMAR-4
    assert _outside_distance([foot], _sphere_points(c, r).reshape(-1, 3)).max() <= TOL + 1e-6
    # Groups from the chains; distal through the fixed joint: rf's spheres belong to RF's foot.
    group = dict(zip(spheres.link_names, np.asarray(spheres.group).tolist(), strict=True))
    assert group == {"pelvis": 0, "lh": 1, "rh": 2, "lf": 3, "rf": 4}
    distal = np.asarray(spheres.distal)
    for e, link in enumerate(("lh", "rh", "lf", "rf")):
        np.testing.assert_array_equal(distal[:, e], np.array(spheres.link_names) == link)


@pytest.mark.slow
def test_cache_key_follows_the_mesh_bytes_and_a_broken_cache_folder_warns(tmp_path, monkeypatch):
    robot = _tiny(tmp_path)
    where = tmp_path / "cache"
    monkeypatch.setenv("AFFORD_JAX_SPHERE_CACHE", str(where))
    monkeypatch.setattr(_spheres, "_FITS", {})
    first = robot_spheres(robot)
    assert len(list(where.glob("tiny-*.npz"))) == 1
    assert robot_spheres(robot) is first  # in-process, per robot
    _write_foot(tmp_path / "tinypkg" / "meshes" / "foot.stl", size=1.5)
    bigger = _spheres.fit_spheres(robot)
    assert len(list(where.glob("tiny-*.npz"))) == 2  # new mesh bytes, new key
    assert _spheres.fit_spheres(robot) is bigger  # in-process, per key
    rf = np.array(bigger[0]) == "rf"
    assert bigger[2][rf].max() > np.asarray(_local(first, "rf")[1]).max() + 0.002  # a wider ring

    def same(fit):
        return (
            fit[0] == bigger[0]
            and np.array_equal(fit[1], bigger[1])
            and np.array_equal(fit[2], bigger[2])
        )

    for broken in (tmp_path / "a_file", tmp_path / "a_file" / "below"):
        (tmp_path / "a_file").write_text("not a folder")
        monkeypatch.setenv("AFFORD_JAX_SPHERE_CACHE", str(broken))
        monkeypatch.setattr(_spheres, "_FITS", {})
        with pytest.warns(UserWarning, match="cannot write the sphere cache"):
            assert same(_spheres.fit_spheres(robot))
    # A corrupt cache file: a warning, a fit, and the file written again.
    monkeypatch.setenv("AFFORD_JAX_SPHERE_CACHE", str(where))
    for f in where.glob("tiny-*.npz"):
        f.write_bytes(b"garbage")
    monkeypatch.setattr(_spheres, "_FITS", {})
    with pytest.warns(UserWarning, match="unreadable"):
        assert same(_spheres.fit_spheres(robot))
    monkeypatch.setattr(_spheres, "_FITS", {})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert same(_spheres.fit_spheres(robot))  # read back from the rewritten file
    monkeypatch.setenv("AFFORD_JAX_SPHERE_CACHE", "off")
    monkeypatch.setattr(_spheres, "_FITS", {})
    assert same(_spheres.fit_spheres(robot)) and len(list(where.glob("*.npz"))) == 2


@pytest.mark.slow
def test_g1_fits(sphere_cache):
    robot = Robot.load("g1")
    spheres = robot_spheres(robot)
    meshes = _collision_meshes(robot.urdf_path)
    # The G1's rubber hands carry no collision geometry, so they get no spheres; its feet are
    # four 5 mm spheres each (the URDF's own).
    assert set(spheres.link_names) == set(meshes)
    assert "left_rubber_hand" not in spheres.link_names
    errors = _fit_errors(robot, spheres, n_points=1500)
    assert max(c for c, _ in errors.values()) <= TOL + 1e-6  # as for ARMAR-4 and Talos
    closed = [p for _, p in errors.values() if p is not None]
    assert closed and max(closed) <= TOL + 1e-6
