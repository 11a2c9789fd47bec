"""Cloud files: round trips through every format, non-finite points dropped and counted, bad files."""

from __future__ import annotations

import numpy as np
import open3d as o3d
import pytest

from afford_jax.scene import (
    CLOUD_SUFFIXES,
    extract_primitives,
    interactive_view,
    load_cloud,
    plot_cloud,
    plot_primitives,
    save_cloud,
)


@pytest.fixture(scope="module")
def cloud():
    return np.random.default_rng(0).uniform(-3, 3, (500, 3))


@pytest.mark.parametrize("suffix", CLOUD_SUFFIXES)
def test_round_trip(tmp_path, cloud, suffix):
    p = save_cloud(tmp_path / f"c{suffix}", cloud)
    got, info = load_cloud(p, return_info=True)
    # .xyz keeps 6 decimals and open3d's .pcd stores float32 (|x| <= 3: error <= 2e-7);
    # .ply (doubles) and .npy are exact.
    atol = 5e-7 if suffix in (".xyz", ".pcd") else 0.0
    np.testing.assert_allclose(got, cloud, atol=atol, rtol=0)
    assert info.n_read == 500 and info.n_dropped == 0


def test_ply_read_by_open3d_itself(tmp_path, cloud):
    # open3d is the reference reader for the files we write.
    p = save_cloud(tmp_path / "c.ply", cloud)
    ref = np.asarray(o3d.io.read_point_cloud(str(p)).points)
    np.testing.assert_array_equal(load_cloud(p), ref)


@pytest.mark.parametrize("suffix", [".npy", ".xyz", ".pcd"])
def test_non_finite_points_dropped_and_counted(tmp_path, cloud, suffix):
    bad = cloud.copy()
    bad[[3, 10, 42], [0, 1, 2]] = [np.nan, np.inf, -np.inf]
    p = tmp_path / f"bad{suffix}"
    if suffix == ".npy":
        np.save(p, bad)
    elif suffix == ".xyz":
        np.savetxt(p, bad)
    else:
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(bad))
        o3d.io.write_point_cloud(str(p), pcd, write_ascii=True)
    got, info = load_cloud(p, return_info=True)
    assert info.n_dropped == 3 and info.n_read == 500
    np.testing.assert_allclose(
        got, np.delete(cloud, [3, 10, 42], axis=0), atol=1e-6
    )  # ascii pcd: 6+ digits


def test_bad_files(tmp_path):
    with pytest.raises(ValueError, match="unsupported"):
        load_cloud(tmp_path / "c.obj")
    with pytest.raises(ValueError, match="does not exist"):
        load_cloud(tmp_path / "missing.ply")
    np.save(tmp_path / "empty.npy", np.zeros((0, 3)))
    with pytest.raises(ValueError, match="empty"):
        load_cloud(tmp_path / "empty.npy")
    np.save(tmp_path / "two.npy", np.zeros((2, 3)))
    with pytest.raises(ValueError, match="at least 3"):
        load_cloud(tmp_path / "two.npy")
    np.save(tmp_path / "nan.npy", np.full((10, 3), np.nan))
    with pytest.raises(ValueError, match="10 non-finite"):
        load_cloud(tmp_path / "nan.npy")
    np.save(tmp_path / "flat.npy", np.zeros((10, 2)))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        load_cloud(tmp_path / "flat.npy")
    (tmp_path / "junk.xyz").write_text("a b c\n")
    with pytest.raises(ValueError, match="x y z"):
        load_cloud(tmp_path / "junk.xyz")
    (tmp_path / "empty.ply").write_bytes(b"")
    with pytest.raises(ValueError, match="empty"):
        load_cloud(tmp_path / "empty.ply")
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        save_cloud(tmp_path / "x.ply", np.zeros((3, 2)))


def test_figures_write_png_and_html(tmp_path):
    rng = np.random.default_rng(0)
    pts = np.c_[rng.uniform(0, 2, (3000, 2)), np.zeros(3000)]
    prims = extract_primitives(pts, seed=0)
    plot_cloud(pts, tmp_path / "cloud.png")
    plot_primitives(prims, tmp_path / "prims.png", start=(0.0, 1.0), distance=2.0)
    for n in ("cloud.png", "prims.png"):
        assert (tmp_path / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    pytest.importorskip("plotly")  # the interactive view is optional
    fig = interactive_view(pts, prims, start=(0.0, 1.0), distance=2.0, html=tmp_path / "v.html")
    assert len(fig.data) == 1 + len(prims) + 1
    assert (tmp_path / "v.html").stat().st_size > 0
    with pytest.raises(ValueError, match="no primitives"):
        plot_primitives([])


# Files that cannot be read completely are errors naming the file (issue 22, item 1).


def test_truncated_binary_ply_is_an_error(tmp_path, cloud):
    p = save_cloud(tmp_path / "c.ply", cloud)
    data = p.read_bytes()
    cut = tmp_path / "half.ply"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match=r"half\.ply.*truncated.*500 vertex"):
        load_cloud(cut)


def test_ply_header_promising_more_vertices_is_an_error(tmp_path, cloud):
    data = save_cloud(tmp_path / "c.ply", cloud).read_bytes()
    lying = tmp_path / "lying.ply"
    lying.write_bytes(data.replace(b"element vertex 500", b"element vertex 900", 1))
    with pytest.raises(ValueError, match=r"lying\.ply.*truncated.*900"):
        load_cloud(lying)
    fewer = tmp_path / "fewer.ply"
    fewer.write_bytes(data.replace(b"element vertex 500", b"element vertex 100", 1))
    with pytest.raises(ValueError, match=r"fewer\.ply.*more than its header"):
        load_cloud(fewer)


def test_ascii_ply_nan_rows_dropped_and_counted_and_short_file_refused(tmp_path, cloud):
    bad = cloud.copy()
    bad[[3, 10, 42], [0, 1, 2]] = [np.nan, np.inf, -np.inf]
    p = tmp_path / "nan.ply"
    header = "ply\nformat ascii 1.0\nelement vertex 500\n"
    header += "property float x\nproperty float y\nproperty float z\nend_header"
    np.savetxt(p, bad, fmt="%.7f", header=header, comments="")
    assert b"nan" in p.read_bytes()
    got, info = load_cloud(p, return_info=True)
    assert info.n_read == 500 and info.n_dropped == 3
    np.testing.assert_allclose(got, np.delete(cloud, [3, 10, 42], axis=0), atol=1e-5)
    lines = p.read_text().splitlines()
    short = tmp_path / "short.ply"
    short.write_text("\n".join(lines[:-100]) + "\n")
    with pytest.raises(ValueError, match=r"short\.ply.*truncated.*500 vertices"):
        load_cloud(short)
    garbled = tmp_path / "garbled.ply"
    garbled.write_text("\n".join([*lines[:20], "1.0 2.0", *lines[21:]]) + "\n")
    with pytest.raises(ValueError, match=r"garbled\.ply.*vertex line"):
        load_cloud(garbled)


def test_messages_name_what_is_wrong(tmp_path, cloud):
    (tmp_path / "adir.ply").mkdir()
    with pytest.raises(ValueError, match="is a folder"):
        load_cloud(tmp_path / "adir.ply")
    np.save(tmp_path / "x.npy", cloud)
    (tmp_path / "x.ply").write_bytes((tmp_path / "x.npy").read_bytes())
    with pytest.raises(ValueError, match=r"NumPy \.npy file.*rename it to end in '\.npy'"):
        load_cloud(tmp_path / "x.ply")
    save_cloud(tmp_path / "y.ply", cloud)
    (tmp_path / "y.npy").write_bytes((tmp_path / "y.ply").read_bytes())
    with pytest.raises(ValueError, match=r"PLY file.*rename it to end in '\.ply'"):
        load_cloud(tmp_path / "y.npy")
    np.save(tmp_path / "obj.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(ValueError, match="Python objects"):
        load_cloud(tmp_path / "obj.npy")
    np.save(tmp_path / "flat_empty.npy", np.zeros(0))
    with pytest.raises(ValueError, match="empty"):
        load_cloud(tmp_path / "flat_empty.npy")


def test_scene_limits_refuse_a_cloud_in_centimetres():
    from afford_jax.scene import check_cloud_limits

    rng = np.random.default_rng(0)
    room = np.c_[rng.uniform(0, 5, (20000, 2)), np.zeros(20000)]  # a 5 m floor, ~3.5 cm apart
    check_cloud_limits(room)
    with pytest.raises(ValueError, match=r"500 x 500 x 0 units.*centimetres"):
        check_cloud_limits(np.round(room * 100).astype(np.int64), "cm.npy")
    with pytest.raises(ValueError, match="kilometres"):
        check_cloud_limits(room / 1000)
    with pytest.raises(ValueError, match="apart"):
        check_cloud_limits(room[:50])
